//! End-to-end tests of `twsbr verify`: any valid spec is verified on its merits through its
//! cached runner (a second run builds nothing), the runner refuses a spec other than its
//! own, a runner that does not build fails with cargo's output and leaves no entry, an
//! invalid spec exits 2, and a report directory holding a user's file is refused (or,
//! forced, written beside it) without the file ever being lost. The full suite with
//! 1000 draws on the bundled spec is `cargo run --release -- verify`; its checks are tested
//! in `verify/tests/`.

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

/// A fresh scratch directory outside the repository.
fn scratch(name: &str) -> PathBuf {
    let directory =
        std::env::temp_dir().join(format!("twsbr-cli-verify-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&directory);
    if let Err(error) = std::fs::create_dir_all(&directory) {
        panic!("cannot create {}: {error}", directory.display());
    }
    directory
}

fn bundled_text() -> String {
    std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/model-spec/robots/asac2011.toml"
    ))
    .unwrap_or_default()
}

fn code_and_stderr(output: &Output) -> (Option<i32>, String) {
    (
        output.status.code(),
        String::from_utf8_lossy(&output.stderr).into_owned(),
    )
}

/// The runner directory a run names on stderr (`... (DIR)` after "runner cached" or
/// "runner built in").
fn runner_directory(stderr: &str) -> PathBuf {
    let line = stderr
        .lines()
        .find(|l| l.contains("runner cached (") || l.contains("runner built in"))
        .unwrap_or_else(|| panic!("no runner line in:\n{stderr}"));
    let start = line.rfind('(').map_or(0, |i| i + 1);
    PathBuf::from(line[start..].trim_end_matches(')'))
}

fn binary_of(runner: &Path) -> PathBuf {
    runner.join("bin").join(format!(
        "twsbr-verify-runner{}",
        std::env::consts::EXE_SUFFIX
    ))
}

#[test]
fn a_foreign_spec_is_verified_on_its_merits_and_its_runner_is_cached() {
    let root = scratch("foreign");
    // A copy of the bundled spec outside the repository, with a heavier body.
    let text = bundled_text().replace("Mb = { value = 7.0,", "Mb = { value = 7.5,");
    assert!(
        text.contains("Mb = { value = 7.5,"),
        "the bundled spec has Mb = 7.0"
    );
    let spec = root.join("heavier.toml");
    std::fs::write(&spec, &text).expect("writable");
    let report = root.join("report");
    let arguments = [
        "verify",
        spec.to_str().expect("utf-8 path"),
        "--report",
        report.to_str().expect("utf-8 path"),
        "--monte-carlo",
        "10",
        "--json",
    ];
    let first = twsbr(&arguments);
    let (code, stderr) = code_and_stderr(&first);
    // Pass or fail, but never "not the linked firmware".
    assert!(matches!(code, Some(0 | 1)), "exit {code:?}:\n{stderr}");
    let json: serde_json::Value =
        serde_json::from_slice(&first.stdout).expect("the result as JSON");
    assert_eq!(json["passed"], serde_json::Value::Bool(code == Some(0)));
    assert_eq!(json["spec"], spec.to_str().expect("utf-8 path"));
    assert_eq!(json["monte_carlo"]["runs"], 10);
    assert!(report.join("report.md").is_file());
    // Every law's ultimate bound beside its noise-free wobble: the wobble was measured (the
    // robot stood), and no bound that holds is exceeded by it.
    let bounds = json["ultimate_bounds"]
        .as_array()
        .cloned()
        .unwrap_or_default();
    assert_eq!(bounds.len(), 4, "{}", json["ultimate_bounds"]);
    for check in &bounds {
        let wobble = check["theta_measured_deg"].as_f64();
        assert!(wobble.is_some_and(|w| w > 0.0 && w < 5.0), "{check}");
        assert_eq!(check["holds"], true, "{check}");
        if let Some(bound) = check["theta_bound_deg"].as_f64() {
            assert!(wobble.is_some_and(|w| w <= bound), "{check}");
        }
    }
    let bounded = bounds
        .iter()
        .filter(|c| c["theta_bound_deg"].is_f64())
        .count();
    assert!(
        bounded >= 2,
        "pole placement and sliding mode have a bound: {bounds:?}"
    );
    let runner = runner_directory(&stderr);
    let binary = binary_of(&runner);
    let built = std::fs::metadata(&binary)
        .and_then(|m| m.modified())
        .expect("the runner's binary");

    // The second run on the unchanged spec starts no cargo and rebuilds nothing.
    let second = twsbr(&arguments);
    let (again, stderr) = code_and_stderr(&second);
    assert_eq!(again, code, "{stderr}");
    assert!(stderr.contains("runner cached"), "{stderr}");
    assert!(!stderr.contains("building the runner"), "{stderr}");
    assert_eq!(runner_directory(&stderr), runner);
    let unchanged = std::fs::metadata(&binary)
        .and_then(|m| m.modified())
        .expect("the runner's binary");
    assert_eq!(built, unchanged, "the binary was rebuilt");
    let _ = std::fs::remove_dir_all(&root);
}

#[test]
fn a_runner_refuses_a_spec_other_than_its_own() {
    let root = scratch("other");
    let report = root.join("report");
    let output = twsbr(&[
        "verify",
        "--report",
        report.to_str().expect("utf-8 path"),
        "--monte-carlo",
        "0",
    ]);
    let (code, stderr) = code_and_stderr(&output);
    assert!(matches!(code, Some(0 | 1)), "exit {code:?}:\n{stderr}");
    let binary = binary_of(&runner_directory(&stderr));
    // The bundled spec's runner, handed a spec with one gain changed.
    let edited = bundled_text().replacen("kp = 9.1", "kp = 9.2", 1);
    assert_ne!(edited, bundled_text(), "the bundled spec has the PID gain");
    let spec = root.join("edited.toml");
    std::fs::write(&spec, edited).expect("writable");
    let refused_report = root.join("not-written");
    let output = Command::new(&binary)
        .arg(&spec)
        .args(["--report", refused_report.to_str().expect("utf-8 path")])
        .output()
        .expect("the runner runs");
    let (code, stderr) = code_and_stderr(&output);
    assert_eq!(code, Some(2), "{stderr}");
    assert!(
        stderr.contains("this firmware was not generated from this spec"),
        "{stderr}"
    );
    assert!(stderr.contains("twsbr verify"), "{stderr}");
    assert!(!refused_report.exists(), "no report for refused input");
    let _ = std::fs::remove_dir_all(&root);
}

#[test]
fn a_users_file_in_the_report_directory_survives() {
    let root = scratch("users-file");
    let report = root.join("report");
    let notes = report.join("notes.txt");
    std::fs::create_dir_all(&report).expect("writable");
    std::fs::write(&notes, "my notes").expect("writable");
    let run = |force: bool| {
        let mut arguments = vec![
            "verify",
            "--report",
            report.to_str().expect("utf-8 path"),
            "--monte-carlo",
            "0",
        ];
        if force {
            arguments.push("--force");
        }
        code_and_stderr(&twsbr(&arguments))
    };
    // Refused before anything is built or run.
    let (code, stderr) = run(false);
    assert_eq!(code, Some(2), "{stderr}");
    assert!(stderr.contains(&report.display().to_string()), "{stderr}");
    assert!(stderr.contains("notes.txt"), "{stderr}");
    assert!(stderr.contains("--force"), "{stderr}");
    assert!(!stderr.contains("runner"), "{stderr}");
    assert!(!report.join("report.md").exists());
    // Forced: written beside the user's file.
    let (code, stderr) = run(true);
    assert!(matches!(code, Some(0 | 1)), "exit {code:?}:\n{stderr}");
    assert!(report.join("report.md").is_file());
    assert!(report.join(".twsbr-output").is_file());
    // The tool's own directory now: a second run needs no --force.
    let (code, stderr) = run(false);
    assert!(matches!(code, Some(0 | 1)), "exit {code:?}:\n{stderr}");
    assert_eq!(
        std::fs::read_to_string(&notes).unwrap_or_default(),
        "my notes"
    );
    let _ = std::fs::remove_dir_all(&root);
}

#[test]
fn a_runner_that_does_not_build_fails_with_cargos_output_and_leaves_no_entry() {
    let root = scratch("broken");
    let text = bundled_text().replace("Mb = { value = 7.0,", "Mb = { value = 7.25,");
    let spec = root.join("broken.toml");
    std::fs::write(&spec, &text).expect("writable");
    let report = root.join("report");
    let arguments = [
        "verify",
        spec.to_str().expect("utf-8 path"),
        "--report",
        report.to_str().expect("utf-8 path"),
        "--monte-carlo",
        "0",
    ];
    let (code, stderr) = code_and_stderr(&twsbr(&arguments));
    assert!(matches!(code, Some(0 | 1)), "exit {code:?}:\n{stderr}");
    // Break this spec's cached firmware crate and drop its runner: the next run rebuilds
    // the runner from the broken crate.
    let runner = runner_directory(&stderr);
    let entry = runner.parent().expect("the entry").to_path_buf();
    let library = entry.join("firmware/src/lib.rs");
    let source = std::fs::read_to_string(&library).expect("the cached firmware");
    std::fs::write(
        &library,
        format!("{source}\ncompile_error!(\"injected fault\");\n"),
    )
    .expect("writable");
    std::fs::remove_dir_all(&runner).expect("the runner is the cache's");
    let (code, stderr) = code_and_stderr(&twsbr(&arguments));
    assert_eq!(code, Some(1), "{stderr}");
    assert!(
        stderr.contains("injected fault"),
        "cargo's output is passed through:\n{stderr}"
    );
    assert!(
        stderr.contains("building the runner crate twsbr-verify-runner-"),
        "{stderr}"
    );
    let log = stderr
        .split("log: ")
        .nth(1)
        .and_then(|rest| rest.split(';').next())
        .map(PathBuf::from)
        .unwrap_or_else(|| panic!("no log named in:\n{stderr}"));
    assert!(
        std::fs::read_to_string(&log)
            .unwrap_or_default()
            .contains("injected fault"),
        "{}",
        log.display()
    );
    assert!(!runner.exists(), "no half-written runner entry");
    // The cache's own entry, broken on purpose: remove it.
    let _ = std::fs::remove_dir_all(&entry);
    let _ = std::fs::remove_dir_all(&root);
}

#[test]
fn an_invalid_spec_exits_2_with_diagnostics() {
    let root = scratch("invalid");
    let path = root.join("invalid.toml");
    std::fs::write(&path, "[robot]\nname = 3\n").expect("writable");
    let output = twsbr(&["verify", path.to_str().expect("utf-8 path")]);
    let (code, stderr) = code_and_stderr(&output);
    assert_eq!(code, Some(2), "{stderr}");
    assert!(stderr.contains("invalid.toml:"), "{stderr}");
    assert!(stderr.contains(": error: "), "{stderr}");
    let _ = std::fs::remove_dir_all(&root);
}

/// Two runs on one new spec at once (two terminals, two test threads) make its cache entry
/// once: the second waits on the entry's lock and finds the runner built, and both verify.
#[test]
fn two_runs_on_one_new_spec_at_once_share_one_runner() {
    let root = scratch("concurrent");
    // A spec no other test uses, so that its entry is new (the key hashes the text).
    let text = format!(
        "{}\n# concurrent runs {}\n",
        bundled_text(),
        std::process::id()
    );
    let spec = root.join("concurrent.toml");
    std::fs::write(&spec, &text).expect("writable");
    let run = |name: &str| {
        let report = root.join(name);
        let spec = spec.to_str().expect("utf-8 path").to_string();
        let report = report.to_str().expect("utf-8 path").to_string();
        std::thread::spawn(move || {
            twsbr(&["verify", &spec, "--report", &report, "--monte-carlo", "0"])
        })
    };
    let (first, second) = (run("first"), run("second"));
    let outputs = [first, second].map(|t| t.join().expect("a run thread"));
    let mut runners = Vec::new();
    for output in &outputs {
        let (code, stderr) = code_and_stderr(output);
        assert!(matches!(code, Some(0 | 1)), "exit {code:?}:\n{stderr}");
        runners.push(runner_directory(&stderr));
    }
    assert_eq!(runners[0], runners[1], "one entry for one spec");
    let _ = std::fs::remove_dir_all(&root);
}

#[test]
fn the_small_robot_with_designed_gains_passes_design_and_verify() {
    // Issue 12: with the paper's gains this robot fails at design (its fixture in
    // tests/fixtures/design/ and verify/tests/small_robot.rs); with the gains design
    // computes from poles, design certifies both laws' implemented loops and the firmware
    // passes verify.
    let fixture = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures/robots/small_robot_designed_gains.toml");
    let path = fixture.to_str().expect("utf-8 path");
    let design = twsbr(&["design", path, "--json"]);
    let (code, stderr) = code_and_stderr(&design);
    assert_eq!(code, Some(0), "{stderr}");
    let report: serde_json::Value =
        serde_json::from_slice(&design.stdout).expect("the design as JSON");
    for law in ["backstepping", "sliding_mode"] {
        let name = format!("{law}.implemented.decay");
        let certificate = report["certificates"]
            .as_array()
            .and_then(|list| list.iter().find(|c| c["name"] == name.as_str()))
            .unwrap_or_else(|| panic!("no {name}"));
        assert_eq!(certificate["holds"], true, "{certificate}");
        let designed = report["controllers"]["synthesized"]
            .as_array()
            .and_then(|list| list.iter().find(|s| s["controller"] == "position"))
            .unwrap_or_else(|| panic!("no designed position gains"));
        let has_gain = |key: String| {
            designed["gains"]
                .as_array()
                .is_some_and(|gains| gains.iter().any(|g| g[0] == key.as_str()))
        };
        assert!(
            has_gain(format!("{law}.kp")) && has_gain(format!("{law}.kd")),
            "{designed}"
        );
    }
    let root = scratch("small-designed");
    let report = root.join("report");
    let verify = twsbr(&[
        "verify",
        path,
        "--report",
        report.to_str().expect("utf-8 path"),
        "--monte-carlo",
        "100",
        "--json",
    ]);
    let (code, stderr) = code_and_stderr(&verify);
    assert_eq!(code, Some(0), "{stderr}");
    let json: serde_json::Value =
        serde_json::from_slice(&verify.stdout).expect("the result as JSON");
    assert_eq!(json["passed"], true, "{json}");
    let upright = json["monte_carlo"]["upright_fraction"]
        .as_f64()
        .unwrap_or_else(|| panic!("no upright fraction in {}", json["monte_carlo"]));
    assert!(upright >= 0.99, "{upright}");
    let _ = std::fs::remove_dir_all(&root);
}
