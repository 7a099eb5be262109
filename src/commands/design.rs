//! `twsbr design`: gains, discretization and certificates for a spec, and with
//! `--certificates DIR` the proof files the independent checker re-checks.

use std::path::Path;

use super::output::prepare_output_dir;
use super::{Outcome, load_spec, print_json};

/// Runs `twsbr design [SPEC] [--json] [--certificates DIR [--force]]`: exit 0 when the design
/// is complete, every certificate holds and every relied-on certificate is proven; 1 when
/// not (the report is still printed); 2 for an invalid spec or a certificate directory that
/// may not be written.
pub fn run(
    path: Option<&Path>,
    as_json: bool,
    certificates: Option<&Path>,
    force: bool,
) -> Outcome {
    let spec = match load_spec(path) {
        Ok(spec) => spec,
        Err(outcome) => return outcome,
    };
    let directory = match certificates
        .map(|dir| prepare_output_dir(dir, force))
        .transpose()
    {
        Ok(directory) => directory,
        Err(error) => {
            eprintln!("error: {error}");
            return Outcome::InvalidInput;
        }
    };
    let mut report = design::design(&spec);
    // The ultimate bounds need the firmware's proven error bounds: codegen's, so they are
    // added here, where both crates are in reach (design may not call codegen).
    if report.failures.is_empty() {
        report
            .certificates
            .extend(codegen::ultimate::ultimate_bounds(&spec, &report));
    }
    if as_json {
        match serde_json::to_value(&report) {
            Ok(value) => {
                if print_json(&value) != Outcome::Success {
                    return Outcome::Failed;
                }
            }
            Err(error) => {
                eprintln!("error: cannot write the report as JSON: {error}");
                return Outcome::Failed;
            }
        }
    } else {
        print!("{}", design::report::render_text(&report));
    }
    if let Some(directory) = directory {
        let files: Result<Vec<(String, String)>, serde_json::Error> = report
            .certificates
            .iter()
            .filter(|c| c.rigorous.holds)
            .filter_map(|c| c.proof.as_ref().map(|proof| (c, proof)))
            .map(|(c, proof)| {
                serde_json::to_string_pretty(proof)
                    .map(|text| (format!("{}.json", c.name), text + "\n"))
            })
            .collect();
        let written = files
            .map_err(|e| e.to_string())
            .and_then(|files| directory.write(&files).map_err(|e| e.to_string()));
        match written {
            Ok(paths) => {
                for path in paths {
                    eprintln!("wrote {}", path.display());
                }
            }
            Err(error) => {
                eprintln!("error: cannot write the certificate files: {error}");
                return Outcome::Failed;
            }
        }
    }
    if report.complete() {
        Outcome::Success
    } else {
        Outcome::Failed
    }
}
