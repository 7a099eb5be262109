//! `twsbr verify`: the fixed-point firmware of a spec against the float reference in closed
//! loop, for any valid spec.
//!
//! The firmware is the code codegen emits for the spec, compiled by rustc: the command
//! generates it, builds the spec's runner (the firmware crate and a thin crate that links it
//! with `verify`'s suite, cached under `target/twsbr/`, see [`crate::cache`]) and runs it
//! with the options. The report directory is checked before anything is built; the runner
//! writes it whole or not at all, and never over a file twsbr did not write.

use std::io::IsTerminal;
use std::path::{Path, PathBuf};

use verify::command::Options;
use verify::directory::OutputDirectory;

use super::{Outcome, directory_refused, load_spec};
use crate::cache;

/// Runs `twsbr verify [SPEC] [OPTIONS]`: exit 0 when every check passes, 1 when one fails
/// or the firmware cannot be generated or built, 2 for invalid input (the spec, the report
/// directory).
pub fn run(path: Option<&Path>, options: &Options) -> Outcome {
    let spec = match load_spec(path) {
        Ok(spec) => spec,
        Err(outcome) => return outcome,
    };
    // Refuse a report directory that is not the tool's before anything is built.
    if let Err(error) = OutputDirectory::claim(&options.report, "verify", options.force) {
        return directory_refused(&error);
    }
    let show_progress = !options.json && std::io::stderr().is_terminal();
    // A design that does not certify or a module that cannot be lowered fails (exit 1),
    // as in `twsbr generate`; so does a build.
    let runner = match cache::cached_runner(&spec, show_progress) {
        Ok(runner) => runner,
        Err(error) => {
            eprintln!("error: {error}");
            return Outcome::Failed;
        }
    };
    match (runner.timings.codegen, runner.timings.build) {
        (None, None) => eprintln!(
            "twsbr verify: runner cached ({})",
            runner.directory.display()
        ),
        (codegen, build) => eprintln!(
            "twsbr verify: firmware generated in {}, runner built in {} ({})",
            codegen.map_or("— (cached)".to_string(), |d| format!(
                "{:.1} s",
                d.as_secs_f64()
            )),
            build.map_or("—".to_string(), |d| format!("{:.1} s", d.as_secs_f64())),
            runner.directory.display()
        ),
    }
    // The runner reads the spec again (and refuses it if it changed since).
    let spec_path = path.map_or_else(
        || PathBuf::from(model_spec::spec::BUNDLED_SPEC_PATH),
        Path::to_path_buf,
    );
    let status = std::process::Command::new(&runner.binary)
        .arg(&spec_path)
        .args(options.to_args())
        .status();
    match status.map(|s| s.code()) {
        Ok(Some(0)) => Outcome::Success,
        Ok(Some(2)) => Outcome::InvalidInput,
        Ok(Some(1)) => Outcome::Failed,
        Ok(other) => {
            eprintln!(
                "error: the runner {} ended abnormally ({})",
                runner.binary.display(),
                other.map_or("killed by a signal".to_string(), |c| format!("exit {c}"))
            );
            Outcome::Failed
        }
        Err(error) => {
            eprintln!("error: cannot run {}: {error}", runner.binary.display());
            Outcome::Failed
        }
    }
}
