//! `twsbr design`: gains, discretization and certificates for a spec.

use std::path::Path;

use super::{Outcome, load_spec, print_json};

/// Runs `twsbr design [SPEC] [--json]`: exit 0 when the design is complete and every
/// certificate holds, 1 when not (the report is still printed), 2 for an invalid spec.
pub fn run(path: Option<&Path>, as_json: bool) -> Outcome {
    let spec = match load_spec(path) {
        Ok(spec) => spec,
        Err(outcome) => return outcome,
    };
    let report = design::design(&spec);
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
    if report.complete() {
        Outcome::Success
    } else {
        Outcome::Failed
    }
}
