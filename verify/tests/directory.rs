//! Output directories never cost a user a file (`verify::directory`): each case prepares a
//! directory, writes an output into it through `OutputDirectory`, and checks what was
//! refused, what was written and that every file the tool did not write is untouched.

use std::path::{Path, PathBuf};

use verify::directory::{DirectoryError, MARKER, OutputDirectory};

/// A fresh scratch directory for one case.
fn scratch(case: &str) -> PathBuf {
    let base = std::env::temp_dir().join(format!("twsbr-directory-{}-{case}", std::process::id()));
    let _ = std::fs::remove_dir_all(&base);
    std::fs::create_dir_all(&base).expect("scratch directory");
    base
}

fn write(path: &Path, text: &str) {
    if let Some(parent) = path.parent() {
        std::fs::create_dir_all(parent).expect("parent");
    }
    std::fs::write(path, text).expect("writable");
}

fn read(path: &Path) -> String {
    std::fs::read_to_string(path).unwrap_or_default()
}

/// Writes `files` (relative path, text) as the output of `command` into `directory`.
fn output(
    directory: &Path,
    command: &str,
    force: bool,
    files: &[(&str, &str)],
) -> Result<Vec<PathBuf>, DirectoryError> {
    let claimed = OutputDirectory::claim(directory, command, force)?;
    let staging = claimed.staging()?;
    for (relative, text) in files {
        write(&staging.join(relative), text);
    }
    claimed.commit(&staging)
}

const REPORT: &[(&str, &str)] = &[("report.md", "# report 1"), ("figures/a.svg", "<svg/>")];

#[test]
fn a_new_directory_is_written_whole_with_the_marker() {
    let base = scratch("new");
    let directory = base.join("out");
    let files = output(&directory, "verify", false, REPORT).expect("written");
    assert_eq!(
        files,
        vec![directory.join("figures/a.svg"), directory.join("report.md")]
    );
    assert_eq!(read(&directory.join("report.md")), "# report 1");
    let marker = read(&directory.join(MARKER));
    assert!(marker.contains("\"command\": \"verify\""), "{marker}");
    assert!(marker.contains("figures/a.svg"), "{marker}");
    // No staging directory is left beside it.
    let leftovers: Vec<String> = std::fs::read_dir(&base)
        .expect("readable")
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(leftovers, vec!["out".to_string()]);
    let _ = std::fs::remove_dir_all(&base);
}

#[test]
fn an_empty_directory_is_written() {
    let base = scratch("empty");
    output(&base, "verify", false, REPORT).expect("written");
    assert_eq!(read(&base.join("report.md")), "# report 1");
    let _ = std::fs::remove_dir_all(&base);
}

#[test]
fn a_second_run_replaces_its_own_files_and_removes_the_stale_ones() {
    let base = scratch("second");
    output(&base, "verify", false, REPORT).expect("first run");
    // A file the user added beside the report survives; `figures/a.svg` is no longer
    // written and, unchanged, is removed.
    write(&base.join("notes.txt"), "mine");
    output(&base, "verify", false, &[("report.md", "# report 2")]).expect("second run");
    assert_eq!(read(&base.join("report.md")), "# report 2");
    assert!(!base.join("figures/a.svg").exists());
    assert_eq!(read(&base.join("notes.txt")), "mine");
    let marker = read(&base.join(MARKER));
    assert!(!marker.contains("a.svg"), "{marker}");
    assert!(!marker.contains("notes.txt"), "{marker}");
    let _ = std::fs::remove_dir_all(&base);
}

#[test]
fn a_directory_with_a_users_file_is_refused_and_forced_writes_beside_it() {
    let base = scratch("foreign");
    write(&base.join("notes.txt"), "mine");
    std::fs::create_dir_all(base.join("data")).expect("dir");
    let error = output(&base, "verify", false, REPORT).expect_err("refused");
    assert!(error.is_refusal());
    let message = error.to_string();
    assert!(message.contains(&base.display().to_string()), "{message}");
    assert!(
        message.contains("notes.txt") && message.contains("data/"),
        "{message}"
    );
    assert!(message.contains("--force"), "{message}");
    assert!(!base.join("report.md").exists());
    assert!(!base.join(MARKER).exists());

    output(&base, "verify", true, REPORT).expect("forced");
    assert_eq!(read(&base.join("report.md")), "# report 1");
    assert_eq!(read(&base.join("notes.txt")), "mine");
    // Now the directory carries the marker: the next run needs no --force, and still
    // leaves the user's file alone.
    output(&base, "verify", false, REPORT).expect("own directory");
    assert_eq!(read(&base.join("notes.txt")), "mine");
    let _ = std::fs::remove_dir_all(&base);
}

#[test]
fn a_users_file_is_never_overwritten_even_when_forced() {
    let base = scratch("collision");
    write(&base.join("report.md"), "my own report");
    for force in [false, true] {
        let error = output(&base, "verify", force, REPORT).expect_err("refused");
        assert!(error.is_refusal(), "{error}");
        assert_eq!(read(&base.join("report.md")), "my own report");
        // Nothing was moved in: the refusal comes before the first rename.
        assert!(!base.join("figures").exists(), "force = {force}");
    }
    let error = output(&base, "verify", true, REPORT).expect_err("refused");
    assert!(
        error.to_string().contains("was not written by twsbr"),
        "{error}"
    );
    let _ = std::fs::remove_dir_all(&base);
}

#[test]
fn a_file_the_tool_wrote_and_the_user_edited_is_replaced_only_when_forced() {
    let base = scratch("edited");
    output(&base, "verify", false, REPORT).expect("first run");
    write(&base.join("report.md"), "# report 1, with my notes");
    let error = output(&base, "verify", false, REPORT).expect_err("refused");
    assert!(error.to_string().contains("changed since"), "{error}");
    assert_eq!(read(&base.join("report.md")), "# report 1, with my notes");
    output(&base, "verify", true, &[("report.md", "# report 2")]).expect("forced");
    assert_eq!(read(&base.join("report.md")), "# report 2");
    let _ = std::fs::remove_dir_all(&base);
}

#[test]
fn another_commands_directory_needs_force_and_keeps_its_files() {
    let base = scratch("other-command");
    output(&base, "generate", false, &[("Cargo.toml", "[package]")]).expect("generate");
    let error = output(&base, "verify", false, REPORT).expect_err("refused");
    assert!(error.to_string().contains("Cargo.toml"), "{error}");
    output(&base, "verify", true, REPORT).expect("forced");
    assert_eq!(read(&base.join("Cargo.toml")), "[package]");
    let _ = std::fs::remove_dir_all(&base);
}

#[test]
fn what_is_not_a_directory_or_not_a_marker_is_refused() {
    let base = scratch("odd");
    let file = base.join("a-file");
    write(&file, "mine");
    let error = output(&file, "verify", true, REPORT).expect_err("refused");
    assert!(
        matches!(error, DirectoryError::NotADirectory { .. }),
        "{error}"
    );
    assert_eq!(read(&file), "mine");

    // A user's file where the output needs a directory.
    let blocked = base.join("blocked");
    write(&blocked.join("figures"), "mine");
    let error = output(&blocked, "verify", true, REPORT).expect_err("refused");
    assert!(error.is_refusal(), "{error}");
    assert_eq!(read(&blocked.join("figures")), "mine");
    assert!(!blocked.join("report.md").exists());

    // A file named like the marker that is not one.
    let named = base.join("named");
    write(&named.join(MARKER), "my notes");
    let error = output(&named, "verify", true, REPORT).expect_err("refused");
    assert!(error.is_refusal(), "{error}");
    assert_eq!(read(&named.join(MARKER)), "my notes");
    let _ = std::fs::remove_dir_all(&base);
}
