//! End-to-end tests of `twsbr generate`: a changed parameter gives different firmware that
//! still builds with a plain `cargo build`; a spec that does not certify or does not
//! validate writes nothing and exits 1 or 2; a directory holding a user's file is refused
//! (or, forced, written beside it), and a user's file is never overwritten.

use std::path::{Path, PathBuf};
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

fn scratch(name: &str) -> PathBuf {
    let directory =
        std::env::temp_dir().join(format!("twsbr-cli-generate-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&directory);
    if let Err(error) = std::fs::create_dir_all(&directory) {
        panic!("cannot create {}: {error}", directory.display());
    }
    directory
}

fn bundled_text() -> String {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("model-spec/robots/asac2011.toml");
    std::fs::read_to_string(path).unwrap_or_default()
}

fn generate(spec: Option<&Path>, out: &Path) -> Output {
    generate_forced(spec, out, false)
}

fn generate_forced(spec: Option<&Path>, out: &Path, force: bool) -> Output {
    let mut arguments = vec!["generate".to_string()];
    arguments.extend(spec.map(|s| s.display().to_string()));
    arguments.extend(["--out".to_string(), out.display().to_string()]);
    if force {
        arguments.push("--force".into());
    }
    let arguments: Vec<&str> = arguments.iter().map(String::as_str).collect();
    twsbr(&arguments)
}

fn read(path: &Path) -> String {
    std::fs::read_to_string(path).unwrap_or_default()
}

#[test]
fn a_heavier_body_gives_different_firmware_that_builds() {
    let root = scratch("mass");
    let bundled_out = root.join("bundled");
    let heavy_out = root.join("heavy");
    let heavy_spec = root.join("heavy.toml");
    let text = bundled_text();
    let heavier = text.replace("Mb = { value = 7.0,", "Mb = { value = 8.0,");
    assert_ne!(
        text, heavier,
        "the bundled spec no longer has `Mb = {{ value = 7.0,`"
    );
    if let Err(error) = std::fs::write(&heavy_spec, heavier) {
        panic!("cannot write the spec copy: {error}");
    }
    for (spec, out) in [
        (None, &bundled_out),
        (Some(heavy_spec.as_path()), &heavy_out),
    ] {
        let output = generate(spec, out);
        assert_eq!(
            output.status.code(),
            Some(0),
            "generate failed:\n{}",
            String::from_utf8_lossy(&output.stderr)
        );
    }
    let read = |dir: &Path| std::fs::read_to_string(dir.join("src/lib.rs")).unwrap_or_default();
    let (bundled, heavy) = (read(&bundled_out), read(&heavy_out));
    assert!(!bundled.is_empty() && !heavy.is_empty());
    assert_ne!(
        bundled, heavy,
        "a different body mass must give different firmware"
    );
    let build = Command::new(env!("CARGO"))
        .args(["build", "--offline", "--quiet"])
        .current_dir(&heavy_out)
        .env_remove("CARGO_TARGET_DIR")
        .output();
    match build {
        Ok(build) => assert!(
            build.status.success(),
            "the generated crate does not build:\n{}",
            String::from_utf8_lossy(&build.stderr)
        ),
        Err(error) => panic!("cannot run cargo: {error}"),
    }
    let _ = std::fs::remove_dir_all(&root);
}

#[test]
fn an_uncertified_design_writes_nothing_and_exits_1() {
    let root = scratch("uncertified");
    let spec =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/design/infeasible_lmi.toml");
    let out = root.join("out");
    let output = generate(Some(&spec), &out);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("does not certify"), "{stderr}");
    assert!(stderr.contains("pid.decay"), "{stderr}");
    assert!(
        !out.exists(),
        "nothing may be written for an uncertified design"
    );
    let _ = std::fs::remove_dir_all(&root);
}

#[test]
fn an_invalid_spec_writes_nothing_and_exits_2() {
    let root = scratch("invalid");
    let spec =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/invalid/mass_not_positive.toml");
    let out = root.join("out");
    let output = generate(Some(&spec), &out);
    assert_eq!(output.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&output.stderr).contains("a mass must be > 0"));
    assert!(!out.exists());
    let _ = std::fs::remove_dir_all(&root);
}

#[test]
fn a_users_file_in_the_output_directory_survives() {
    let root = scratch("users-file");
    let out = root.join("crate");
    let notes = out.join("notes.txt");
    std::fs::create_dir_all(&out).expect("writable");
    std::fs::write(&notes, "my notes").expect("writable");

    let output = generate(None, &out);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains(&out.display().to_string()), "{stderr}");
    assert!(stderr.contains("notes.txt"), "{stderr}");
    assert!(stderr.contains("--force"), "{stderr}");
    assert!(!out.join("Cargo.toml").exists());

    let output = generate_forced(None, &out, true);
    assert_eq!(
        output.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    assert!(read(&out.join("src/lib.rs")).contains("generated by twsbr"));
    assert_eq!(read(&notes), "my notes");

    // The tool's own directory now: a second run needs no --force and leaves what a build
    // put beside the crate alone.
    std::fs::write(out.join("Cargo.lock"), "# a build's lock file").expect("writable");
    let output = generate(None, &out);
    assert_eq!(
        output.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    assert_eq!(read(&notes), "my notes");
    assert_eq!(read(&out.join("Cargo.lock")), "# a build's lock file");
    let _ = std::fs::remove_dir_all(&root);
}

#[test]
fn a_hand_written_library_is_never_overwritten_even_when_forced() {
    let root = scratch("hand-written");
    let out = root.join("crate");
    let library = out.join("src/lib.rs");
    std::fs::create_dir_all(out.join("src")).expect("writable");
    std::fs::write(&library, "//! My own firmware.").expect("writable");
    let output = generate_forced(None, &out, true);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("src/lib.rs"), "{stderr}");
    assert!(stderr.contains("was not written by twsbr"), "{stderr}");
    assert_eq!(read(&library), "//! My own firmware.");
    assert!(!out.join("Cargo.toml").exists(), "nothing is written");
    let _ = std::fs::remove_dir_all(&root);
}
