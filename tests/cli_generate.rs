//! End-to-end tests of `twsbr generate`: a changed parameter gives different firmware that
//! still builds with a plain `cargo build`; a spec that does not certify or does not
//! validate writes nothing and exits 1 or 2.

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
    let out = out.display().to_string();
    match spec {
        Some(spec) => twsbr(&["generate", &spec.display().to_string(), "--out", &out]),
        None => twsbr(&["generate", "--out", &out]),
    }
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
fn lang_c_writes_a_header_a_source_and_the_runtime_that_build_warning_free() {
    let out = scratch("lang-c");
    let output = twsbr(&[
        "generate",
        "--lang",
        "c",
        "--out",
        &out.display().to_string(),
    ]);
    assert_eq!(
        output.status.code(),
        Some(0),
        "generate --lang c failed:\n{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let mut written: Vec<String> = std::fs::read_dir(&out)
        .map(|entries| {
            entries
                .filter_map(|e| e.ok().map(|e| e.file_name().to_string_lossy().into_owned()))
                .collect()
        })
        .unwrap_or_default();
    written.sort();
    assert_eq!(written, ["asac2011.c", "asac2011.h", "fx.h"]);
    let header = std::fs::read_to_string(out.join("asac2011.h")).unwrap_or_default();
    assert!(header.contains("void pole_placement_step(pole_placement_state *state"));
    let build = Command::new("cc")
        .args([
            "-std=c99",
            "-Wall",
            "-Wextra",
            "-Wconversion",
            "-Wsign-conversion",
            "-pedantic",
            "-Werror",
            "-c",
            "asac2011.c",
            "-o",
            "asac2011.o",
        ])
        .current_dir(&out)
        .output();
    match build {
        Ok(build) => assert!(
            build.status.success(),
            "the generated C does not build:\n{}",
            String::from_utf8_lossy(&build.stderr)
        ),
        Err(error) => panic!("cannot run cc: {error}"),
    }
}
