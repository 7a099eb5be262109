//! End-to-end tests of `twsbr pil`: a copy of the bundled spec outside the repository with
//! a mass and the sample time changed runs through the whole PIL (its own firmware, generated into the cache;
//! its own plant, baselines and vector ranges) and passes or fails on its merits, never
//! exit 2: every output bit-exact and the perturbation caught, the cost targets whatever
//! they measure (at 200 vectors per controller, to keep the simulations short, about 2
//! minutes once built; the full 10 000-vector run on the bundled spec is `.ci/run`'s `pil`
//! step), with the firmware's C beside it (`--lang c`: bit-exact with the Rust on the host, on
//! the MSP430 and on the AVR); an invalid spec is a diagnostic (exit 2).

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
fn a_copy_of_the_bundled_spec_with_another_mass_and_rate_runs_its_own_firmware() {
    let text = bundled_text();
    // 7.5 kg, not a round 8: at this mass `K_THETA_DOT` is held with 31 fractional bits,
    // where a fixed 2^16 perturbation step changed no output and the check failed.
    // At 6 ms the recorded replay of the 6 s tilt_5deg is 1000 samples (10 000 bytes of
    // flash). At 4 ms its 1500 samples no longer fit beside the Balancer with the
    // accelerometer-bias observer: the Rust image overflowed the MSP430's flash by 1886 bytes
    // (the runner refuses it with that reason).
    let mut heavier = text.clone();
    for (bundled, copy) in [
        ("Mb = { value = 7.0,", "Mb = { value = 7.5,"),
        ("sample_time = 0.005 #", "sample_time = 0.006 #"),
    ] {
        assert!(
            text.contains(bundled),
            "the bundled spec no longer has `{bundled}`"
        );
        heavier = heavier.replace(bundled, copy);
    }
    let spec = scratch_spec("heavy", &heavier);
    let output = twsbr(&[
        "pil",
        &spec.display().to_string(),
        "--json",
        "--vectors",
        "200",
        "--lang",
        "c",
    ]);
    let stderr = String::from_utf8_lossy(&output.stderr);
    let stdout = String::from_utf8_lossy(&output.stdout);
    let _ = std::fs::remove_file(&spec);
    assert!(
        matches!(output.status.code(), Some(0 | 1)),
        "passes or fails on its merits, never invalid input: {:?}\nstderr:\n{stderr}",
        output.status.code()
    );
    let report: serde_json::Value = match serde_json::from_str(&stdout) {
        Ok(report) => report,
        Err(error) => panic!("no JSON report ({error}); stderr:\n{stderr}\nstdout:\n{stdout}"),
    };
    let sha = codegen::generate::sha256_hex(&heavier);
    assert_eq!(
        report["spec_sha256"],
        sha.as_str(),
        "the spec's own firmware"
    );
    assert_eq!(
        report["runner"]["spec_sha256"],
        sha.as_str(),
        "the runner ran the spec's own firmware"
    );
    // What must hold whatever the robot: every output bit-exact with the host, the
    // perturbed build caught, the closed loop recorded from the spec's own scenario.
    // With `--lang c` the firmware's C runs beside it: bit-exact with the Rust on the host
    // and on the MSP430, its cycles measured on the same vectors.
    let controllers = report["controllers"]
        .as_array()
        .cloned()
        .unwrap_or_default();
    assert!(controllers.len() > 10, "{controllers:?}");
    for controller in &controllers {
        assert_eq!(controller["bit_exact"], true, "{controller}");
        assert_eq!(controller["c_bit_exact"]["host"], true, "{controller}");
        assert_eq!(
            controller["c_bit_exact"]["msp430_clang"], true,
            "{controller}"
        );
        assert_eq!(controller["c_bit_exact"]["avr_gcc"], true, "{controller}");
        assert!(
            controller["c_cycles_per_step"]
                .as_f64()
                .is_some_and(|c| c > 0.0),
            "{controller}"
        );
    }
    assert_eq!(report["runner"]["perturbation"]["detected"], true);
    assert_eq!(report["runner"]["replay"]["scenario"], "tilt_5deg");
    // The scenario's 6 s at the copy's 6 ms: the copy's own rate sets the replay.
    assert!(
        report["runner"]["replay"]["samples"]
            .as_u64()
            .is_some_and(|samples| samples == 1000),
        "{}",
        report["runner"]["replay"]
    );
    // The cost targets are the robot's merits: a failed run names only targets.
    let passed = report["passed"] == true;
    assert_eq!(passed, output.status.code() == Some(0), "stderr:\n{stderr}");
    for error in report["runner"]["errors"].as_array().into_iter().flatten() {
        let error = error.as_str().unwrap_or_default();
        assert!(error.contains(": target "), "not a cost target: {error}");
    }
    for failure in report["c_failures"].as_array().into_iter().flatten() {
        let failure = failure.as_str().unwrap_or_default();
        assert!(
            failure.contains("times the Rust's"),
            "not a cost target: {failure}"
        );
    }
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
