//! The `twsbr` command line: `check`, `design`, and the stages still to come.
//!
//! Exit codes are part of the interface: 0 when the command did what was asked and every
//! check held, 1 when something failed (a certificate, a verification), 2 for invalid
//! input (a spec that does not validate, a bad command line).

mod commands;

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};

/// Two-wheeled self-balancing robot: from a declarative model to verified fixed-point firmware.
#[derive(Parser)]
#[command(name = "twsbr", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

/// The subcommands.
#[derive(Subcommand)]
enum Command {
    /// Validate a spec; print its summary and its linearization at the upright equilibrium.
    Check {
        /// The spec (TOML). Defaults to the bundled model-spec/robots/asac2011.toml.
        spec: Option<PathBuf>,
        /// Print the summary as JSON.
        #[arg(long)]
        json: bool,
    },
    /// Design gains, discretize, and certify: the report, and exit 1 if a certificate fails.
    Design {
        /// The spec (TOML). Defaults to the bundled spec.
        spec: Option<PathBuf>,
        /// Print the report as JSON.
        #[arg(long)]
        json: bool,
    },
    /// Generate a standalone no_std firmware crate for a spec.
    Generate {
        /// The spec (TOML). Defaults to the bundled spec.
        spec: Option<PathBuf>,
        /// The directory to write the crate into.
        #[arg(long)]
        out: PathBuf,
    },
    /// Run the verify suite (not built yet: issue 5).
    Verify {
        /// The spec (TOML). Defaults to the bundled spec.
        spec: Option<PathBuf>,
    },
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let outcome = match cli.command {
        Command::Check { spec, json } => commands::check::run(spec.as_deref(), json),
        Command::Design { spec, json } => commands::design::run(spec.as_deref(), json),
        Command::Generate { spec, out } => commands::generate::run(spec.as_deref(), &out),
        Command::Verify { .. } => {
            eprintln!(
                "twsbr verify: not built yet (issue 5). `twsbr check`, `twsbr design` and `twsbr generate` work."
            );
            commands::Outcome::Failed
        }
    };
    outcome.exit_code()
}
