//! End-to-end tests of `twsbr verify`'s input handling: a spec the linked firmware was not
//! generated from, and an invalid spec, both exit 2 with a clear message before anything
//! runs. (The full suite on the bundled spec is `cargo run --release -- verify`; its checks
//! are tested in `verify/tests/`.)

use std::process::{Command, Output};

fn twsbr(arguments: &[&str]) -> Output {
    match Command::new(env!("CARGO_BIN_EXE_twsbr"))
        .args(arguments)
        .output()
    {
        Ok(output) => output,
        Err(error) => panic!("cannot run twsbr: {error}"),
    }
}

fn scratch(name: &str) -> std::path::PathBuf {
    let directory = std::env::temp_dir().join(format!("twsbr-cli-verify-{}", std::process::id()));
    if let Err(error) = std::fs::create_dir_all(&directory) {
        panic!("cannot create {}: {error}", directory.display());
    }
    directory.join(name)
}

#[test]
fn another_spec_than_the_linked_firmware_exits_2() {
    let bundled = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/model-spec/robots/asac2011.toml"
    ))
    .unwrap_or_default();
    // A valid spec with one gain changed: the linked firmware does not implement it.
    let edited = bundled.replacen("kp = 9.1", "kp = 9.2", 1);
    assert_ne!(edited, bundled, "the bundled spec has the PID gain");
    let path = scratch("edited.toml");
    if let Err(error) = std::fs::write(&path, edited) {
        panic!("cannot write {}: {error}", path.display());
    }
    let report = scratch("report-not-written");
    let output = twsbr(&[
        "verify",
        &path.display().to_string(),
        "--report",
        &report.display().to_string(),
    ]);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("not generated from this spec"), "{stderr}");
    assert!(
        stderr.contains("model-spec/robots/asac2011.toml"),
        "{stderr}"
    );
    assert!(stderr.contains("twsbr generate"), "{stderr}");
    assert!(!report.exists(), "no report for refused input");
}

#[test]
fn an_invalid_spec_exits_2_with_diagnostics() {
    let path = scratch("invalid.toml");
    if let Err(error) = std::fs::write(&path, "[robot]\nname = 3\n") {
        panic!("cannot write {}: {error}", path.display());
    }
    let output = twsbr(&["verify", &path.display().to_string()]);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("invalid.toml:"), "{stderr}");
    assert!(stderr.contains(": error: "), "{stderr}");
}
