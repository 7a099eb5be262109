//! The project rule for writing into a directory the user names: only into an absent or
//! empty directory, or one that twsbr wrote before (it holds the marker `.twsbr-output`);
//! anything else is invalid input unless `--force` is given. Nothing a user wrote is ever
//! deleted: the marker lists the files twsbr wrote, and only those are replaced or removed.

use std::path::{Path, PathBuf};

/// The marker file twsbr leaves in every directory it writes.
pub const MARKER: &str = ".twsbr-output";

/// Why a directory may not be written.
#[derive(Debug, thiserror::Error)]
pub enum OutputDirError {
    /// The path exists and is not a directory.
    #[error("{0}: exists and is not a directory")]
    NotADirectory(String),
    /// The directory holds files twsbr did not write.
    #[error(
        "{0}: the directory is not empty and was not written by twsbr (no {MARKER} marker); choose another directory or pass --force to write into it (no file of yours is deleted)"
    )]
    Foreign(String),
    /// An I/O error.
    #[error("{path}: {message}")]
    Io {
        /// The path.
        path: String,
        /// What failed.
        message: String,
    },
}

fn io_error(path: &Path, error: std::io::Error) -> OutputDirError {
    OutputDirError::Io {
        path: path.display().to_string(),
        message: error.to_string(),
    }
}

/// A directory that may be written, with the files twsbr wrote there last time.
#[derive(Debug)]
pub struct OutputDir {
    path: PathBuf,
    previous: Vec<String>,
}

/// Checks the rule for `path` (creating it when absent) and returns the directory to write.
pub fn prepare_output_dir(path: &Path, force: bool) -> Result<OutputDir, OutputDirError> {
    if !path.exists() {
        std::fs::create_dir_all(path).map_err(|e| io_error(path, e))?;
        return Ok(OutputDir {
            path: path.to_path_buf(),
            previous: Vec::new(),
        });
    }
    if !path.is_dir() {
        return Err(OutputDirError::NotADirectory(path.display().to_string()));
    }
    let marker = path.join(MARKER);
    let previous: Vec<String> = match std::fs::read_to_string(&marker) {
        Ok(text) => text
            .lines()
            .map(str::trim)
            .filter(|name| !name.is_empty() && !name.contains(['/', '\\']) && *name != "..")
            .map(String::from)
            .collect(),
        Err(_) => {
            let empty = std::fs::read_dir(path)
                .map_err(|e| io_error(path, e))?
                .next()
                .is_none();
            if !empty && !force {
                return Err(OutputDirError::Foreign(path.display().to_string()));
            }
            Vec::new()
        }
    };
    Ok(OutputDir {
        path: path.to_path_buf(),
        previous,
    })
}

impl OutputDir {
    /// Writes `files` (name, content), removes the files twsbr wrote there before that are
    /// not among them, and records the new list in the marker.
    pub fn write(&self, files: &[(String, String)]) -> Result<Vec<PathBuf>, OutputDirError> {
        let mut written = Vec::new();
        for (name, content) in files {
            let target = self.path.join(name);
            std::fs::write(&target, content).map_err(|e| io_error(&target, e))?;
            written.push(target);
        }
        for stale in &self.previous {
            if !files.iter().any(|(name, _)| name == stale) {
                let target = self.path.join(stale);
                if target.is_file() {
                    std::fs::remove_file(&target).map_err(|e| io_error(&target, e))?;
                }
            }
        }
        let names: Vec<&str> = files.iter().map(|(name, _)| name.as_str()).collect();
        let marker = self.path.join(MARKER);
        std::fs::write(&marker, names.join("\n") + "\n").map_err(|e| io_error(&marker, e))?;
        Ok(written)
    }
}
