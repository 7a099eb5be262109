//! `twsbr verify`: the fixed-point firmware against the float reference in closed loop.
//!
//! The firmware is linked at build time from the bundled spec (the `generated` crate), so a
//! spec whose content differs from it is refused (exit 2) rather than compared with the
//! wrong firmware. The report directory (Markdown, JSON, figures) is written whole or not
//! at all; `--json` prints the same JSON on stdout.

use std::io::IsTerminal;
use std::path::Path;

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use verify::suite::{SuiteOptions, run_count, run_suite};

use super::{Outcome, load_spec};

/// The report directory when `--report` is not given.
pub const DEFAULT_REPORT_DIR: &str = "target/twsbr-verify";

/// Runs `twsbr verify [SPEC] [--report DIR] [--monte-carlo N] [--json]`: exit 0 when every
/// check passes, 1 when one fails (the report is still written), 2 for invalid input.
pub fn run(path: Option<&Path>, directory: &Path, monte_carlo: usize, as_json: bool) -> Outcome {
    let spec = match load_spec(path) {
        Ok(spec) => spec,
        Err(outcome) => return outcome,
    };
    if let Err(message) = verify::fixed::check_linked(&spec.source.text, &spec.source.path) {
        eprintln!("error: {message}");
        return Outcome::InvalidInput;
    }
    let design = design::design(&spec);
    let options = SuiteOptions {
        monte_carlo,
        ..SuiteOptions::default()
    };
    let bar = ProgressBar::with_draw_target(
        Some(run_count(&spec, &options)),
        if as_json || !std::io::stderr().is_terminal() {
            ProgressDrawTarget::hidden()
        } else {
            ProgressDrawTarget::stderr()
        },
    );
    if let Ok(style) = ProgressStyle::with_template("{msg} [{bar:40}] {pos}/{len} runs ({eta})") {
        bar.set_style(style);
    }
    bar.set_message("verify");
    let result = run_suite::<verify::Linked>(&spec, &design, &options, &|| bar.inc(1));
    bar.finish_and_clear();
    let result = match result {
        Ok(result) => result,
        Err(error) => {
            eprintln!("error: verify could not run: {error}");
            return Outcome::Failed;
        }
    };
    let written = verify::output::write_report(&result, directory);
    if as_json {
        match serde_json::to_string_pretty(&result) {
            Ok(text) => println!("{text}"),
            Err(error) => {
                eprintln!("error: cannot write JSON: {error}");
                return Outcome::Failed;
            }
        }
    }
    let written = match written {
        Ok(files) => files,
        Err(error) => {
            eprintln!("error: cannot write the report: {error}");
            return Outcome::Failed;
        }
    };
    if !as_json {
        let pairs = result.runs.len();
        let passed = result.runs.iter().filter(|r| r.passed).count();
        println!(
            "twsbr verify: {} ({passed}/{pairs} back-to-back pairs pass, {} Monte Carlo draws)",
            if result.passed { "PASS" } else { "FAIL" },
            result.monte_carlo.runs
        );
        for failure in &result.failures {
            println!("  FAIL {failure}");
        }
        println!(
            "report: {} ({} files)",
            directory.join("report.md").display(),
            written.len()
        );
    }
    if result.passed {
        Outcome::Success
    } else {
        Outcome::Failed
    }
}
