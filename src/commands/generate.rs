//! `twsbr generate`: write a standalone `no_std` firmware crate for a spec.

use std::path::Path;

use super::{Outcome, load_spec};

/// Runs `twsbr generate [SPEC] --out DIR`: exit 0 when the crate is written, 1 when the
/// design does not certify or the firmware cannot be compiled, 2 for an invalid spec.
pub fn run(path: Option<&Path>, out: &Path) -> Outcome {
    let spec = match load_spec(path) {
        Ok(spec) => spec,
        Err(outcome) => return outcome,
    };
    let generated = match codegen::generate::generate(&spec) {
        Ok(generated) => generated,
        Err(error) => {
            eprintln!("error: {error}");
            return Outcome::Failed;
        }
    };
    match generated.write_crate(out) {
        Ok(files) => {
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
        Err(error) => {
            eprintln!("error: {error}");
            Outcome::Failed
        }
    }
}
