//! End-to-end tests of `twsbr pil` that need no simulator: the PIL runs the committed
//! firmware copy, so a spec it was not generated from is refused before any tool runs
//! (exit 2, with the command that regenerates the copy), and an invalid spec is a
//! diagnostic (exit 2). The simulator run itself is `.ci/run`'s `pil` step.

use std::path::Path;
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

fn scratch_spec(name: &str, text: &str) -> std::path::PathBuf {
    let path =
        std::env::temp_dir().join(format!("twsbr-cli-pil-{}-{name}.toml", std::process::id()));
    if let Err(error) = std::fs::write(&path, text) {
        panic!("cannot write {}: {error}", path.display());
    }
    path
}

fn bundled_text() -> String {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("model-spec/robots/asac2011.toml");
    match std::fs::read_to_string(&path) {
        Ok(text) => text,
        Err(error) => panic!("cannot read {}: {error}", path.display()),
    }
}

#[test]
fn a_spec_the_committed_firmware_was_not_generated_from_is_refused() {
    let text = bundled_text();
    let heavier = text.replace("Mb = { value = 7.0,", "Mb = { value = 8.0,");
    assert_ne!(
        text, heavier,
        "the bundled spec no longer has `Mb = {{ value = 7.0,`"
    );
    let spec = scratch_spec("heavy", &heavier);
    let output = twsbr(&["pil", &spec.display().to_string()]);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(2), "stderr:\n{stderr}");
    assert!(stderr.contains("SHA-256"), "stderr:\n{stderr}");
    assert!(
        stderr.contains("--out generated/asac2011"),
        "names the command that regenerates the copy:\n{stderr}"
    );
    assert!(
        !stderr.contains("checking the tools"),
        "refused before any tool runs:\n{stderr}"
    );
    let _ = std::fs::remove_file(spec);
}

#[test]
fn an_invalid_spec_is_a_diagnostic() {
    let text = bundled_text().replace("Mb = { value = 7.0,", "Mb = { value = -7.0,");
    let spec = scratch_spec("negative-mass", &text);
    let output = twsbr(&["pil", &spec.display().to_string()]);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(2), "stderr:\n{stderr}");
    assert!(stderr.contains("error:"), "stderr:\n{stderr}");
    assert!(
        stderr.contains("parameters.Mb"),
        "names the field:\n{stderr}"
    );
    let _ = std::fs::remove_file(spec);
}
