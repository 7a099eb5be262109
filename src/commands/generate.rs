//! `twsbr generate`: write a standalone `no_std` firmware crate, or the C99 modules, for a
//! spec.
//!
//! The output directory must be new, empty, or one `twsbr generate` wrote before (its
//! `.twsbr-output` marker); `--force` writes beside other files. Either way no file twsbr
//! did not write is overwritten or removed ([`verify::directory`]), and the output is written
//! whole into a staging directory first.

use std::path::Path;

use verify::directory::{DirectoryError, OutputDirectory};

use super::{Outcome, directory_refused, load_spec};

/// The output language of `twsbr generate`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Language {
    /// A standalone `no_std` crate (`Cargo.toml`, `src/lib.rs`).
    Rust,
    /// C99 modules: `<robot>.h`, `<robot>.c` and the runtime `fx.h`.
    C,
}

/// Runs `twsbr generate [SPEC] --out DIR [--lang rust|c] [--force]`: exit 0 when the files
/// are written, 1 when the design does not certify or the firmware cannot be compiled, 2 for
/// an invalid spec or an output directory that is not the tool's.
pub fn run(path: Option<&Path>, out: &Path, language: Language, force: bool) -> Outcome {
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
    let written = directory.staging().and_then(|staging| {
        let staged = match language {
            Language::Rust => generated.write_crate(&staging),
            Language::C => generated.write_c(&staging),
        };
        match staged {
            Ok(_) => directory.commit(&staging),
            Err(message) => {
                directory.discard(&staging);
                Err(DirectoryError::Io {
                    path: out.to_path_buf(),
                    message,
                })
            }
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
    match language {
        Language::Rust => println!(
            "\nbuild it with: (cd {} && cargo build --release)",
            out.display()
        ),
        Language::C => println!(
            "\nadd the .c to your firmware's build and {} to its include path (C99: <stdint.h> and <stdbool.h>)",
            out.display()
        ),
    }
    Outcome::Success
}
