//! Output directories that never cost a user a file: `twsbr verify --report DIR` and
//! `twsbr generate --out DIR` write through [`OutputDirectory`].
//!
//! A command writes only into a directory that is absent, empty, or carries its own marker
//! ([`MARKER`], written by an earlier run of the same command, listing every file it wrote
//! with its SHA-256). Anything else is refused ([`DirectoryError::Foreign`]) unless the
//! user forces it, and even then:
//!
//! - a file the tool did not write is never overwritten or deleted
//!   ([`DirectoryError::WouldOverwrite`]);
//! - a file the tool wrote but that changed since is overwritten only when forced;
//! - files of an earlier run of the same command that this run does not write again are
//!   removed only if they are unchanged.
//!
//! The output is written whole into a staging directory beside `DIR` first
//! ([`OutputDirectory::staging`]); [`OutputDirectory::commit`] checks every file it would
//! replace before it moves anything, then renames the staging directory into place (`DIR`
//! absent) or each staged file over its old version, and writes the marker last. A run
//! that fails before the commit leaves `DIR` as it was.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// The marker file a command leaves in its output directory.
pub const MARKER: &str = ".twsbr-output";

/// How many unknown entries a refusal names.
const ENTRIES_SHOWN: usize = 8;

/// Why a command may not write into a directory, or could not.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum DirectoryError {
    /// The path exists and is not a directory.
    #[error("{}: exists and is not a directory", .directory.display())]
    NotADirectory {
        /// The path given.
        directory: PathBuf,
    },
    /// The directory holds entries the command did not write, and writing was not forced.
    #[error(
        "{}: the directory is not empty and was not written by `twsbr {command}` (no {MARKER} of it): {}\n  give a new or empty directory, or --force to write beside these entries (twsbr never overwrites or deletes a file it did not write)",
        .directory.display(), list(.entries, *.more)
    )]
    Foreign {
        /// The directory.
        directory: PathBuf,
        /// The command that refuses.
        command: String,
        /// Its first unknown entries (directories end in `/`).
        entries: Vec<String>,
        /// How many more there are.
        more: usize,
    },
    /// Writing would replace a file the tool did not write, or one it wrote that changed
    /// since (without `--force`).
    #[error("{}: {reason}; twsbr does not overwrite it: move it away or choose another directory", .path.display())]
    WouldOverwrite {
        /// The file.
        path: PathBuf,
        /// Why it is not the tool's to replace.
        reason: String,
    },
    /// A file-system operation failed.
    #[error("{}: {message}", .path.display())]
    Io {
        /// The path it failed on.
        path: PathBuf,
        /// The error.
        message: String,
    },
}

impl DirectoryError {
    /// Whether the error is the user's input (a directory the command may not write into:
    /// exit 2) rather than a failure to write (exit 1).
    pub fn is_refusal(&self) -> bool {
        !matches!(self, DirectoryError::Io { .. })
    }
}

fn list(entries: &[String], more: usize) -> String {
    let mut text = entries.join(", ");
    if more > 0 {
        text.push_str(&format!(" and {more} more"));
    }
    text
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> DirectoryError + '_ {
    move |error| DirectoryError::Io {
        path: path.to_path_buf(),
        message: error.to_string(),
    }
}

/// The marker's content: which command wrote the directory, and every file it wrote.
#[derive(Clone, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
struct Marker {
    /// Always "twsbr".
    written_by: String,
    /// The subcommand (`verify`, `generate`).
    command: String,
    /// What the marker means, for a person who finds it.
    note: String,
    /// Each file written, relative to the directory (`/`-separated), with its SHA-256.
    files: BTreeMap<String, String>,
}

/// What a directory holds, from the tool's point of view.
#[derive(Debug, Default)]
struct Inspection {
    /// The directory exists.
    exists: bool,
    /// Its marker, when it has one that parses.
    marker: Option<Marker>,
    /// Entries other than the marker, top level, sorted (directories end in `/`); a
    /// marker file that is not the tool's counts as an entry.
    entries: Vec<String>,
    /// A file named like the marker that is not one.
    foreign_marker: bool,
}

impl Inspection {
    fn of(directory: &Path) -> Result<Inspection, DirectoryError> {
        let metadata = match std::fs::symlink_metadata(directory) {
            Ok(metadata) => metadata,
            Err(error) if error.kind() == std::io::ErrorKind::NotFound => {
                return Ok(Inspection::default());
            }
            Err(error) => return Err(io(directory)(error)),
        };
        if !metadata.is_dir() {
            return Err(DirectoryError::NotADirectory {
                directory: directory.to_path_buf(),
            });
        }
        let mut entries = Vec::new();
        for entry in std::fs::read_dir(directory).map_err(io(directory))? {
            let entry = entry.map_err(io(directory))?;
            let name = entry.file_name().to_string_lossy().into_owned();
            if name == MARKER {
                continue;
            }
            let is_dir = entry.file_type().map(|t| t.is_dir()).unwrap_or(false);
            entries.push(if is_dir { format!("{name}/") } else { name });
        }
        let marker_path = directory.join(MARKER);
        let marker = std::fs::read_to_string(&marker_path)
            .ok()
            .and_then(|text| serde_json::from_str::<Marker>(&text).ok())
            .filter(|marker| marker.written_by == "twsbr");
        let foreign_marker = marker.is_none() && std::fs::symlink_metadata(&marker_path).is_ok();
        if foreign_marker {
            entries.push(MARKER.to_string());
        }
        entries.sort();
        Ok(Inspection {
            exists: true,
            marker,
            entries,
            foreign_marker,
        })
    }

    /// The marker's files that still hold what the tool wrote.
    fn unchanged_files(&self, directory: &Path) -> BTreeMap<String, String> {
        let Some(marker) = &self.marker else {
            return BTreeMap::new();
        };
        marker
            .files
            .iter()
            .filter(|(relative, hash)| {
                file_sha256(&directory.join(relative)).is_some_and(|now| now == **hash)
            })
            .map(|(relative, hash)| (relative.clone(), hash.clone()))
            .collect()
    }
}

/// The SHA-256 of a regular file, or `None` when it is not one.
fn file_sha256(path: &Path) -> Option<String> {
    let metadata = std::fs::symlink_metadata(path).ok()?;
    if !metadata.is_file() {
        return None;
    }
    std::fs::read(path)
        .ok()
        .map(|bytes| crate::fixed::sha256_hex(&bytes))
}

/// Every regular file below `root`, relative and `/`-separated, sorted.
fn files_below(root: &Path) -> Result<Vec<String>, DirectoryError> {
    let mut out = Vec::new();
    let mut pending = vec![PathBuf::new()];
    while let Some(relative) = pending.pop() {
        let directory = root.join(&relative);
        for entry in std::fs::read_dir(&directory).map_err(io(&directory))? {
            let entry = entry.map_err(io(&directory))?;
            let path = relative.join(entry.file_name());
            if entry.file_type().map_err(io(&directory))?.is_dir() {
                pending.push(path);
            } else {
                out.push(
                    path.components()
                        .map(|c| c.as_os_str().to_string_lossy().into_owned())
                        .collect::<Vec<_>>()
                        .join("/"),
                );
            }
        }
    }
    out.sort();
    Ok(out)
}

/// A directory a command has been allowed to write its output into.
#[derive(Clone, Debug)]
pub struct OutputDirectory {
    /// The directory as the user gave it (for messages and returned paths).
    directory: PathBuf,
    /// The same, absolute (for the staging sibling).
    absolute: PathBuf,
    /// The subcommand writing it.
    command: String,
    /// Whether `--force` was given.
    force: bool,
}

impl OutputDirectory {
    /// Checks that `twsbr <command>` may write into `directory` (see the module doc); the
    /// refusal names the directory and what is in it.
    pub fn claim(
        directory: &Path,
        command: &str,
        force: bool,
    ) -> Result<OutputDirectory, DirectoryError> {
        let inspection = Inspection::of(directory)?;
        let own = inspection
            .marker
            .as_ref()
            .is_some_and(|marker| marker.command == command);
        if inspection.exists && !own && !force && !inspection.entries.is_empty() {
            let more = inspection.entries.len().saturating_sub(ENTRIES_SHOWN);
            let mut entries = inspection.entries;
            entries.truncate(ENTRIES_SHOWN);
            return Err(DirectoryError::Foreign {
                directory: directory.to_path_buf(),
                command: command.to_string(),
                entries,
                more,
            });
        }
        let absolute = if inspection.exists {
            std::fs::canonicalize(directory).map_err(io(directory))?
        } else {
            std::path::absolute(directory).map_err(io(directory))?
        };
        if absolute.file_name().is_none() || absolute.parent().is_none() {
            return Err(DirectoryError::Io {
                path: directory.to_path_buf(),
                message: "cannot write into the root of a file system or a path ending in `..`"
                    .into(),
            });
        }
        Ok(OutputDirectory {
            directory: directory.to_path_buf(),
            absolute,
            command: command.to_string(),
            force,
        })
    }

    /// The directory as given.
    pub fn path(&self) -> &Path {
        &self.directory
    }

    /// A fresh, empty staging directory beside the output directory, for the whole output
    /// (the caller writes into it, then calls [`commit`](Self::commit)).
    pub fn staging(&self) -> Result<PathBuf, DirectoryError> {
        let (Some(parent), Some(name)) = (self.absolute.parent(), self.absolute.file_name()) else {
            return Err(DirectoryError::Io {
                path: self.directory.clone(),
                message: "no parent directory".into(),
            });
        };
        std::fs::create_dir_all(parent).map_err(io(parent))?;
        let staging = parent.join(format!(
            ".{}.twsbr-partial-{}",
            name.to_string_lossy(),
            std::process::id()
        ));
        if staging.exists() {
            // A leftover of an interrupted run of this process id: the tool's own.
            std::fs::remove_dir_all(&staging).map_err(io(&staging))?;
        }
        std::fs::create_dir(&staging).map_err(io(&staging))?;
        Ok(staging)
    }

    /// Moves every file of `staging` into the output directory (see the module doc) and
    /// removes `staging`; returns the files written, under the directory as given. On an
    /// error nothing has been moved unless the error is [`DirectoryError::Io`] during the
    /// moves themselves.
    pub fn commit(&self, staging: &Path) -> Result<Vec<PathBuf>, DirectoryError> {
        let outcome = self.commit_files(staging);
        if staging.exists() {
            let _ = std::fs::remove_dir_all(staging);
        }
        outcome
    }

    /// Removes a staging directory after a failed write.
    pub fn discard(&self, staging: &Path) {
        let _ = std::fs::remove_dir_all(staging);
    }

    fn commit_files(&self, staging: &Path) -> Result<Vec<PathBuf>, DirectoryError> {
        let target = &self.absolute;
        // Look again: the directory may have changed while the output was made.
        let inspection = Inspection::of(target)?;
        let own = inspection
            .marker
            .as_ref()
            .is_some_and(|marker| marker.command == self.command);
        if inspection.exists && !own && !self.force && !inspection.entries.is_empty() {
            return Err(
                OutputDirectory::claim(&self.directory, &self.command, false)
                    .err()
                    .unwrap_or(DirectoryError::Io {
                        path: self.directory.clone(),
                        message: "the directory changed while the output was written".into(),
                    }),
            );
        }
        if inspection.foreign_marker {
            return Err(DirectoryError::WouldOverwrite {
                path: self.directory.join(MARKER),
                reason: "exists and is not a twsbr marker".into(),
            });
        }
        let written_by_tool: BTreeMap<String, String> = inspection
            .marker
            .as_ref()
            .map(|m| m.files.clone())
            .unwrap_or_default();
        let unchanged = inspection.unchanged_files(target);
        let files: Vec<String> = files_below(staging)?
            .into_iter()
            .filter(|f| f != MARKER)
            .collect();
        let mut hashes = BTreeMap::new();
        for relative in &files {
            let staged = staging.join(relative);
            let hash = file_sha256(&staged).ok_or_else(|| DirectoryError::Io {
                path: staged.clone(),
                message: "cannot read the staged file".into(),
            })?;
            hashes.insert(relative.clone(), hash);
            self.check_replaceable(relative, &written_by_tool, &unchanged)?;
        }
        if !inspection.exists {
            write_marker(staging, &self.command, &hashes)?;
            std::fs::rename(staging, target).map_err(io(&self.directory))?;
        } else {
            for relative in &files {
                let destination = target.join(relative);
                if let Some(parent) = destination.parent() {
                    std::fs::create_dir_all(parent).map_err(io(parent))?;
                }
                std::fs::rename(staging.join(relative), &destination).map_err(io(&destination))?;
            }
            let mut kept = BTreeMap::new();
            for (relative, hash) in &unchanged {
                if hashes.contains_key(relative) {
                    continue;
                }
                if own {
                    // An earlier run's file this run does not write again, unchanged.
                    let stale = target.join(relative);
                    std::fs::remove_file(&stale).map_err(io(&stale))?;
                } else {
                    kept.insert(relative.clone(), hash.clone());
                }
            }
            kept.extend(hashes);
            write_marker(target, &self.command, &kept)?;
        }
        Ok(files.iter().map(|f| self.directory.join(f)).collect())
    }

    /// Whether the file at `relative` may be replaced: absent, or written by the tool and
    /// unchanged, or written by the tool and changed with `--force`.
    fn check_replaceable(
        &self,
        relative: &str,
        written_by_tool: &BTreeMap<String, String>,
        unchanged: &BTreeMap<String, String>,
    ) -> Result<(), DirectoryError> {
        let destination = self.absolute.join(relative);
        // Every directory on the way must be a directory (not a user's file).
        let mut on_the_way = self.absolute.clone();
        let parts: Vec<&str> = relative.split('/').collect();
        for part in &parts[..parts.len().saturating_sub(1)] {
            on_the_way.push(part);
            if std::fs::symlink_metadata(&on_the_way).is_ok_and(|m| !m.is_dir()) {
                return Err(DirectoryError::WouldOverwrite {
                    path: self.shown(&on_the_way),
                    reason: "exists, is not a directory, and was not written by twsbr".into(),
                });
            }
        }
        let Ok(metadata) = std::fs::symlink_metadata(&destination) else {
            return Ok(());
        };
        if unchanged.contains_key(relative) {
            return Ok(());
        }
        if metadata.is_file() && written_by_tool.contains_key(relative) {
            return if self.force {
                Ok(())
            } else {
                Err(DirectoryError::WouldOverwrite {
                    path: self.shown(&destination),
                    reason: "changed since twsbr wrote it (--force overwrites it)".into(),
                })
            };
        }
        Err(DirectoryError::WouldOverwrite {
            path: self.shown(&destination),
            reason: "exists and was not written by twsbr".into(),
        })
    }

    /// A path under the absolute directory, shown under the directory as given.
    fn shown(&self, path: &Path) -> PathBuf {
        path.strip_prefix(&self.absolute)
            .map_or_else(|_| path.to_path_buf(), |r| self.directory.join(r))
    }
}

/// Writes the marker into `directory` (through a temporary file and a rename).
fn write_marker(
    directory: &Path,
    command: &str,
    files: &BTreeMap<String, String>,
) -> Result<(), DirectoryError> {
    let marker = Marker {
        written_by: "twsbr".into(),
        command: command.into(),
        note: format!(
            "This directory was written by `twsbr {command}`. twsbr replaces only the files listed here (and removes those of them it no longer writes, if unchanged); it never touches any other file."
        ),
        files: files.clone(),
    };
    let text = serde_json::to_string_pretty(&marker).map_err(|e| DirectoryError::Io {
        path: directory.join(MARKER),
        message: e.to_string(),
    })?;
    let temporary = directory.join(format!("{MARKER}.partial-{}", std::process::id()));
    std::fs::write(&temporary, text + "\n").map_err(io(&temporary))?;
    let path = directory.join(MARKER);
    std::fs::rename(&temporary, &path).map_err(io(&path))
}
