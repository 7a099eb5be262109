//! One module per subcommand, and what they share: loading a spec, output-directory
//! refusals, and exit codes.

pub mod check;
pub mod check_certificates;
pub mod design;
pub mod generate;
pub mod output;
pub mod pil;
pub mod verify;

use std::path::Path;
use std::process::ExitCode;

use model_spec::Spec;

/// How a command ended; each maps to one exit code.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Outcome {
    /// Everything asked for was done and held: exit 0.
    Success,
    /// Something failed (a certificate, a verification, an I/O error): exit 1.
    Failed,
    /// The input was invalid: exit 2.
    InvalidInput,
}

impl Outcome {
    /// The process exit code.
    pub fn exit_code(self) -> ExitCode {
        match self {
            Outcome::Success => ExitCode::SUCCESS,
            Outcome::Failed => ExitCode::from(1),
            Outcome::InvalidInput => ExitCode::from(2),
        }
    }
}

/// Loads the spec at `path`, or the bundled one; prints the diagnostics on failure.
pub fn load_spec(path: Option<&Path>) -> Result<Spec, Outcome> {
    let loaded = match path {
        Some(path) => Spec::load(path),
        None => Spec::bundled(),
    };
    loaded.map_err(|diagnostics| {
        eprint!("{diagnostics}");
        eprintln!(
            "error: the spec has {} problem{}",
            diagnostics.len(),
            if diagnostics.len() == 1 { "" } else { "s" }
        );
        Outcome::InvalidInput
    })
}

/// Reports an output-directory error: a refusal is the user's input (exit 2), an I/O error
/// a failure (exit 1).
pub fn directory_refused(error: &::verify::directory::DirectoryError) -> Outcome {
    eprintln!("error: {error}");
    if error.is_refusal() {
        Outcome::InvalidInput
    } else {
        Outcome::Failed
    }
}

/// Prints a value as pretty JSON on stdout.
pub fn print_json(value: &serde_json::Value) -> Outcome {
    match serde_json::to_string_pretty(value) {
        Ok(text) => {
            println!("{text}");
            Outcome::Success
        }
        Err(error) => {
            eprintln!("error: cannot write JSON: {error}");
            Outcome::Failed
        }
    }
}
