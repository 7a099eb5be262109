//! The verify command itself, over a firmware given at run time: what a per-spec runner's
//! `main` runs ([`main`]), and the options `twsbr verify` passes on to it ([`Options`]).
//!
//! `twsbr verify SPEC` generates the firmware of SPEC, builds a small runner crate that
//! links it with this crate through [`firmware_adapter!`](crate::firmware_adapter), and
//! runs it as `RUNNER SPEC OPTIONS`. The runner validates the spec again, refuses a spec
//! whose SHA-256 is not the one its firmware was generated from, checks the report
//! directory ([`crate::directory`]), designs, runs the suite with a progress bar on a
//! terminal, writes the report and prints the verdict (or the JSON with `--json`).

use std::ffi::OsString;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use clap::Parser;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use model_spec::Spec;

use crate::directory::{DirectoryError, OutputDirectory};
use crate::fixed::{Firmware, check_spec};
use crate::suite::{SuiteOptions, run_count, run_suite};
use crate::wobble::{FirmwareErrorSource, check_ultimate_bounds};

/// The report directory when `--report` is not given.
pub const DEFAULT_REPORT_DIR: &str = "target/twsbr-verify";

/// The options of `twsbr verify` besides the spec, shared by the CLI and the runner.
#[derive(Clone, Debug, PartialEq, Eq, clap::Args)]
pub struct Options {
    /// The report directory (Markdown, JSON, figures). It must be new, empty or an earlier
    /// report of `twsbr verify`.
    #[arg(long, default_value = DEFAULT_REPORT_DIR)]
    pub report: PathBuf,
    /// Monte Carlo draws (at most 10^6).
    #[arg(long, default_value_t = 1000, value_parser = clap::value_parser!(u32).range(0..=1_000_000))]
    pub monte_carlo: u32,
    /// Print the result as JSON on stdout.
    #[arg(long)]
    pub json: bool,
    /// Write the report into a directory that holds other files (they are left alone:
    /// twsbr never overwrites or deletes a file it did not write).
    #[arg(long)]
    pub force: bool,
}

impl Options {
    /// The options as command-line arguments, for the runner.
    pub fn to_args(&self) -> Vec<OsString> {
        let mut args: Vec<OsString> = vec![
            "--report".into(),
            self.report.clone().into_os_string(),
            "--monte-carlo".into(),
            self.monte_carlo.to_string().into(),
        ];
        if self.json {
            args.push("--json".into());
        }
        if self.force {
            args.push("--force".into());
        }
        args
    }
}

/// The runner's command line: the spec and the options.
#[derive(Clone, Debug, Parser)]
#[command(
    name = "twsbr-verify-runner",
    about = "twsbr verify for the one spec this runner's firmware was generated from (built and run by `twsbr verify`)"
)]
pub struct Arguments {
    /// The spec (TOML): the one this runner's firmware was generated from.
    pub spec: PathBuf,
    /// The options.
    #[command(flatten)]
    pub options: Options,
}

/// How the command ended; each maps to one exit code.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Exit {
    /// Every check passed: exit 0.
    Passed,
    /// A check failed, or the suite could not run or be written: exit 1.
    Failed,
    /// Invalid input (the spec, the report directory): exit 2.
    InvalidInput,
}

impl Exit {
    /// A directory the command may not write into is invalid input; a failure to write
    /// into it is a failure.
    pub fn of_directory_error(error: &DirectoryError) -> Exit {
        if error.is_refusal() {
            Exit::InvalidInput
        } else {
            Exit::Failed
        }
    }

    /// The process exit code.
    pub fn code(self) -> u8 {
        match self {
            Exit::Passed => 0,
            Exit::Failed => 1,
            Exit::InvalidInput => 2,
        }
    }
}

/// A runner's `main`: parses the command line (usage errors exit 2) and runs [`run`].
/// `error_sources` are the firmware's proven error bounds, which the runner's writer
/// (twsbr, with codegen) computed for the ultimate bounds.
pub fn main(firmware: &dyn Firmware, error_sources: &[FirmwareErrorSource]) -> ExitCode {
    let arguments = Arguments::parse();
    ExitCode::from(run(firmware, &arguments.spec, &arguments.options, error_sources).code())
}

/// Loads a spec, printing its diagnostics on failure.
fn load(path: &Path) -> Option<Spec> {
    match Spec::load(path) {
        Ok(spec) => Some(spec),
        Err(diagnostics) => {
            eprint!("{diagnostics}");
            eprintln!(
                "error: the spec has {} problem{}",
                diagnostics.len(),
                if diagnostics.len() == 1 { "" } else { "s" }
            );
            None
        }
    }
}

/// `twsbr verify` on the spec at `path` with `firmware`: exit 0 when every check passes, 1
/// when one fails (the report is still written), 2 for invalid input (the spec does not
/// validate or is not the firmware's, the report directory is not the tool's).
pub fn run(
    firmware: &dyn Firmware,
    path: &Path,
    options: &Options,
    error_sources: &[FirmwareErrorSource],
) -> Exit {
    let Some(spec) = load(path) else {
        return Exit::InvalidInput;
    };
    if let Err(message) = check_spec(firmware, &spec.source.text, &spec.source.path) {
        eprintln!("error: {message}");
        return Exit::InvalidInput;
    }
    let directory = match OutputDirectory::claim(&options.report, "verify", options.force) {
        Ok(directory) => directory,
        Err(error) => {
            eprintln!("error: {error}");
            return Exit::of_directory_error(&error);
        }
    };
    let started = Instant::now();
    let design = design::design(&spec);
    let suite_options = SuiteOptions {
        monte_carlo: options.monte_carlo as usize,
        ..SuiteOptions::default()
    };
    let bar = ProgressBar::with_draw_target(
        Some(run_count(&spec, &suite_options)),
        if options.json || !std::io::stderr().is_terminal() {
            ProgressDrawTarget::hidden()
        } else {
            ProgressDrawTarget::stderr()
        },
    );
    if let Ok(style) = ProgressStyle::with_template("{msg} [{bar:40}] {pos}/{len} runs ({eta})") {
        bar.set_style(style);
    }
    // The scenarios, the claims and erratum 1 run first, then Monte Carlo: the message
    // names the phase the bar is in.
    let scenario_runs = run_count(&spec, &suite_options)
        - crate::monte_carlo::run_count(
            crate::ControllerKind::declared(&spec).len(),
            suite_options.monte_carlo,
        );
    bar.set_message("verify: scenarios");
    let monte_carlo_message = format!("verify: Monte Carlo ({} draws)", options.monte_carlo);
    let result = run_suite(firmware, &spec, &design, &suite_options, &|| {
        bar.inc(1);
        if bar.position() == scenario_runs {
            bar.set_message(monte_carlo_message.clone());
        }
    });
    bar.finish_and_clear();
    let mut result = match result {
        Ok(result) => result,
        Err(error) => {
            eprintln!("error: verify could not run: {error}");
            return Exit::Failed;
        }
    };
    match check_ultimate_bounds(firmware, &spec, &design, error_sources) {
        Ok(checks) => {
            for check in checks.iter().filter(|check| !check.holds) {
                result.failures.push(format!(
                    "{}.ultimate_bound: the noise-free wobble {} exceeds the bound {}",
                    check.law,
                    check
                        .theta_measured_deg
                        .map_or("(the run fell)".into(), |m| format!("{m:.4}°")),
                    check
                        .theta_bound_deg
                        .map_or("—".into(), |b| format!("{b:.4}°"))
                ));
            }
            result.ultimate_bounds = checks;
            result.passed = result.failures.is_empty();
        }
        Err(error) => {
            eprintln!("error: the noise-free runs could not run: {error}");
            return Exit::Failed;
        }
    }
    let written = crate::output::write_report(&result, &design.certificates, &directory);
    if options.json {
        match serde_json::to_string_pretty(&result) {
            Ok(text) => println!("{text}"),
            Err(error) => {
                eprintln!("error: cannot write JSON: {error}");
                return Exit::Failed;
            }
        }
    }
    let written = match written {
        Ok(files) => files,
        Err(error) => {
            eprintln!("error: cannot write the report: {error}");
            return Exit::of_directory_error(&error);
        }
    };
    if !options.json {
        let pairs = result.runs.len();
        let passed = result.runs.iter().filter(|r| r.passed).count();
        println!(
            "twsbr verify: {} ({passed}/{pairs} back-to-back pairs pass, {} Monte Carlo draws; {:.1} s)",
            if result.passed { "PASS" } else { "FAIL" },
            result.monte_carlo.runs,
            started.elapsed().as_secs_f64()
        );
        for check in &result.ultimate_bounds {
            println!(
                "  {}.ultimate_bound: {}, the firmware's noise-free wobble {}{}",
                check.law,
                check
                    .theta_bound_deg
                    .map_or("no bound".into(), |b| format!("bound |θ| ≤ {b:.4}°")),
                check
                    .theta_measured_deg
                    .map_or("— (fell)".into(), |m| format!("{m:.4}°")),
                check
                    .ratio
                    .map_or(String::new(), |r| format!(" (bound/wobble {r:.1})"))
            );
        }
        for failure in &result.failures {
            println!("  FAIL {failure}");
        }
        println!(
            "report: {} ({} files)",
            options.report.join("report.md").display(),
            written.len()
        );
    }
    if result.passed {
        Exit::Passed
    } else {
        Exit::Failed
    }
}
