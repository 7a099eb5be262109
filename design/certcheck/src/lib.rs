//! The independent checker of twsbr's certificate files (`twsbr design --certificates DIR`).
//!
//! Each file claims matrix inequalities about a Lyapunov matrix P and interval enclosures of
//! closed loops. The checker re-derives and re-proves them in exact rational arithmetic
//! (`num-rational`'s `BigRational`) with code of its own: it depends on neither `design`,
//! `nalgebra` nor the solver, and reads the file format from its own description
//! ([`format`]). What it checks is listed in [`checks`]; a file is accepted only when every
//! check passes, and each rejection names the failing condition and LDLᵀ pivot.

pub mod checks;
pub mod format;
pub mod rational;

use std::path::{Path, PathBuf};

pub use checks::{Verdict, check};

/// The marker file twsbr writes into every output directory; never a certificate.
pub const MARKER: &str = ".twsbr-output";

/// Why a file could not be checked at all (invalid input, not a rejection).
#[derive(Debug, thiserror::Error)]
pub enum CheckError {
    /// The file could not be read.
    #[error("{path}: cannot read: {message}")]
    Read {
        /// The file.
        path: String,
        /// Why.
        message: String,
    },
    /// The JSON is malformed or does not have the format's shape.
    #[error("{path}:{line}:{column}: error: {message}")]
    Json {
        /// The file.
        path: String,
        /// 1-based line.
        line: usize,
        /// 1-based column.
        column: usize,
        /// What is wrong.
        message: String,
    },
    /// A number is not a rational.
    #[error("{field}: not a rational number: {text:?}")]
    Number {
        /// Which field.
        field: String,
        /// The text.
        text: String,
    },
    /// A matrix has the wrong shape, or an index is out of range.
    #[error("{field}: {message}")]
    Shape {
        /// Which field.
        field: String,
        /// What is wrong.
        message: String,
    },
    /// The format tag is not the one this checker reads.
    #[error("format {found:?}: this checker reads {expected:?}")]
    Format {
        /// The file's tag.
        found: String,
        /// The supported one.
        expected: &'static str,
    },
}

/// Checks one certificate given as JSON text; `path` only names it in errors.
pub fn check_text(path: &str, text: &str) -> Result<Verdict, CheckError> {
    let certificate: format::TextCertificate =
        serde_json::from_str(text).map_err(|error| CheckError::Json {
            path: path.into(),
            line: error.line(),
            column: error.column(),
            message: error.to_string(),
        })?;
    check(&certificate).map_err(|error| match error {
        CheckError::Number { field, text } => CheckError::Number {
            field: format!("{path}: {field}"),
            text,
        },
        CheckError::Shape { field, message } => CheckError::Shape {
            field: format!("{path}: {field}"),
            message,
        },
        other => other,
    })
}

/// Checks one certificate file.
pub fn check_file(path: &Path) -> Result<Verdict, CheckError> {
    let shown = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|error| CheckError::Read {
        path: shown.clone(),
        message: error.to_string(),
    })?;
    check_text(&shown, &text)
}

/// The certificate files of a directory (every `*.json`), sorted.
pub fn certificate_files(directory: &Path) -> Result<Vec<PathBuf>, CheckError> {
    let entries = std::fs::read_dir(directory).map_err(|error| CheckError::Read {
        path: directory.display().to_string(),
        message: error.to_string(),
    })?;
    let mut files: Vec<PathBuf> = entries
        .filter_map(|entry| entry.ok().map(|e| e.path()))
        .filter(|path| path.extension().is_some_and(|ext| ext == "json"))
        .collect();
    files.sort();
    Ok(files)
}
