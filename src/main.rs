//! The `twsbr` command line: `check`, `design`, `check-certificates`, `generate`, `verify`
//! and `pil`.
//!
//! Exit codes are part of the interface: 0 when the command did what was asked and every
//! check held, 1 when something failed (a certificate, a verification), 2 for invalid
//! input (a spec that does not validate, a bad command line).

mod cache;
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
        /// Write each rigorous proof as a certificate file into this directory (absent, empty,
        /// or written by twsbr before).
        #[arg(long, value_name = "DIR")]
        certificates: Option<PathBuf>,
        /// Write the certificate files even into a directory twsbr did not write (no file
        /// there is deleted).
        #[arg(long, requires = "certificates")]
        force: bool,
    },
    /// Re-check the certificate files of a directory with the independent checker.
    CheckCertificates {
        /// The directory `design --certificates` wrote.
        dir: PathBuf,
    },
    /// Generate the firmware for a spec: a standalone no_std crate, or C99 modules.
    Generate {
        /// The spec (TOML). Defaults to the bundled spec.
        spec: Option<PathBuf>,
        /// The directory to write the crate (or the C files) into: new, empty, or written by
        /// an earlier `twsbr generate`.
        #[arg(long)]
        out: PathBuf,
        /// The output language: `rust` (a crate) or `c` (`<robot>.h`, `<robot>.c`, `fx.h`).
        #[arg(long, value_enum, default_value_t = commands::generate::Language::Rust)]
        lang: commands::generate::Language,
        /// Write into a directory that holds other files (they are left alone: twsbr never
        /// overwrites or deletes a file it did not write).
        #[arg(long)]
        force: bool,
    },
    /// Processor-in-the-loop: run the spec's generated firmware on a simulated 16-bit MCU
    /// (MSP430), check it bit for bit against the host, measure its cost, estimate the HCS12X.
    /// The firmware is the spec's cached firmware crate (target/twsbr/).
    Pil {
        /// The spec (TOML). Defaults to the bundled spec.
        spec: Option<PathBuf>,
        /// Print the results as JSON.
        #[arg(long)]
        json: bool,
        /// Test vectors per controller (1 to 65535; the runner's default, 10000, when not
        /// given).
        #[arg(long, value_parser = clap::value_parser!(u16).range(1..))]
        vectors: Option<u16>,
        /// `c` also runs the firmware's C (clang for MSP430, and the host's `cc`) beside the
        /// Rust: bit-exact with it on the host and on the MSP430, and its cycles.
        #[arg(long, value_enum, default_value = "rust")]
        lang: commands::generate::Language,
    },
    /// Run the spec's fixed-point firmware against the float reference in closed loop:
    /// every controller on every scenario, the paper's claims, Monte Carlo; exit 1 if a
    /// check fails. The firmware is generated and built for the spec (cached in
    /// target/twsbr/).
    Verify {
        /// The spec (TOML). Defaults to the bundled spec.
        spec: Option<PathBuf>,
        /// The report, the Monte Carlo draws and the output format.
        #[command(flatten)]
        options: verify::command::Options,
    },
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let outcome = match cli.command {
        Command::Check { spec, json } => commands::check::run(spec.as_deref(), json),
        Command::Design {
            spec,
            json,
            certificates,
            force,
        } => commands::design::run(spec.as_deref(), json, certificates.as_deref(), force),
        Command::CheckCertificates { dir } => commands::check_certificates::run(&dir),
        Command::Generate {
            spec,
            out,
            lang,
            force,
        } => commands::generate::run(spec.as_deref(), &out, lang, force),
        Command::Pil {
            spec,
            json,
            vectors,
            lang,
        } => commands::pil::run(spec.as_deref(), json, vectors, lang),
        Command::Verify { spec, options } => commands::verify::run(spec.as_deref(), &options),
    };
    outcome.exit_code()
}
