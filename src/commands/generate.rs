//! `twsbr generate`: write a standalone `no_std` firmware crate for a spec.
//!
//! The output directory must be new, empty, or one `twsbr generate` wrote before (its
//! `.twsbr-output` marker); `--force` writes beside other files. Either way no file twsbr
//! did not write is overwritten or removed ([`verify::directory`]), and the crate is written
//! whole into a staging directory first.

use std::path::Path;

use verify::directory::{DirectoryError, OutputDirectory};

use super::{Outcome, directory_refused, load_spec};

/// Runs `twsbr generate [SPEC] --out DIR [--force]`: exit 0 when the crate is written, 1
/// when the design does not certify or the firmware cannot be compiled, 2 for an invalid
/// spec or an output directory that is not the tool's.
pub fn run(path: Option<&Path>, out: &Path, force: bool) -> Outcome {
    let spec = match load_spec(path) {
        Ok(spec) => spec,
        Err(outcome) => return outcome,
    };
    let directory = match OutputDirectory::claim(out, "generate", force) {
        Ok(directory) => directory,
        Err(error) => return directory_refused(&error),
    };
    let generated = match codegen::generate::generate(&spec) {
        Ok(generated) => generated,
        Err(error) => {
            eprintln!("error: {error}");
            return Outcome::Failed;
        }
    };
    let written = directory
        .staging()
        .and_then(|staging| match generated.write_crate(&staging) {
            Ok(_) => directory.commit(&staging),
            Err(message) => {
                directory.discard(&staging);
                Err(DirectoryError::Io {
                    path: out.to_path_buf(),
                    message,
                })
            }
        });
    let files = match written {
        Ok(files) => files,
        Err(error) => return directory_refused(&error),
    };
    for file in files {
        println!("wrote {}", file.display());
    }
    println!("\nmodules (state RAM, worst output error bound):");
    for module in &generated.modules {
        let outputs: Vec<String> = module
            .outputs()
            .iter()
            .map(|o| format!("{} {} ±{:.3e}", o.name, o.format, o.error_bound))
            .collect();
        println!(
            "  {:<16} {:>3} B state  {}",
            module.program().name,
            module.ram_bytes(),
            outputs.join(", ")
        );
    }
    if let Some(certificate) = &generated.quantized_certificate {
        let verdict = if certificate.holds { "holds" } else { "FAILS" };
        println!("\n{}: {verdict} ({})", certificate.name, certificate.detail);
    }
    println!(
        "\nbuild it with: (cd {} && cargo build --release)",
        out.display()
    );
    Outcome::Success
}
