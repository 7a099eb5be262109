//! End-to-end tests of `twsbr design`: every bundled robot (`model-spec/robots/*.toml`)
//! checks and designs completely (exit 0), and every spec in `tests/fixtures/design/` cannot
//! be designed and says why (exit 1).
//!
//! Each fixture states what the report must contain in `# expect: TEXT` header lines.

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

/// The `.toml` files of a directory of the workspace, sorted.
fn specs_in(relative: &str) -> Vec<PathBuf> {
    let directory = Path::new(env!("CARGO_MANIFEST_DIR")).join(relative);
    let mut paths: Vec<PathBuf> = match std::fs::read_dir(&directory) {
        Ok(entries) => entries
            .filter_map(|entry| entry.ok().map(|e| e.path()))
            .filter(|path| path.extension().is_some_and(|ext| ext == "toml"))
            .collect(),
        Err(error) => panic!("cannot list {}: {error}", directory.display()),
    };
    paths.sort();
    paths
}

fn fixtures() -> Vec<PathBuf> {
    specs_in("tests/fixtures/design")
}

fn expectations(path: &Path) -> Vec<String> {
    let text = std::fs::read_to_string(path).unwrap_or_default();
    text.lines()
        .filter_map(|line| line.strip_prefix("# expect: "))
        .map(str::to_string)
        .collect()
}

#[test]
fn every_bundled_robot_checks_and_designs_completely_and_exits_0() {
    let robots = specs_in("model-spec/robots");
    assert!(robots.len() >= 2, "bundled robots: {robots:?}");
    for robot in &robots {
        let path = robot.display().to_string();
        let check = twsbr(&["check", &path]);
        assert_eq!(
            check.status.code(),
            Some(0),
            "{path}: check stderr:\n{}",
            String::from_utf8_lossy(&check.stderr)
        );
        let output = twsbr(&["design", &path]);
        let stdout = String::from_utf8_lossy(&output.stdout);
        assert_eq!(
            output.status.code(),
            Some(0),
            "{path}: stdout:\n{stdout}\nstderr:\n{}",
            String::from_utf8_lossy(&output.stderr)
        );
        assert!(
            stdout.contains("design complete: every certificate"),
            "{path}"
        );
        // Only a reported-only certificate (`<law>.implemented.robust`, which does not decide
        // the exit code) may fail.
        let failing: Vec<&str> = stdout
            .lines()
            .filter(|line| line.contains("[FAILS ]") && !line.contains("(reported only"))
            .collect();
        assert!(failing.is_empty(), "{path}: {failing:?}");
        // Every certificate is proven, none only f64-checked: the implemented loops too, the
        // laws with an integrator by the reduction to their line of equilibria.
        let unproven: Vec<&str> = stdout
            .lines()
            .filter(|line| line.contains("f64-checked") && !line.contains("(reported only"))
            .collect();
        assert!(unproven.is_empty(), "{path}: {unproven:?}\n{stdout}");
        for law in ["pole_placement", "pid", "backstepping", "sliding_mode"] {
            assert!(
                stdout.contains(&format!("[HOLDS ] {law}.implemented.decay")),
                "{path}: {stdout}"
            );
        }
        assert!(stdout.contains("proven (relied on)"), "{path}: {stdout}");
    }
}

#[test]
fn the_default_spec_is_the_paper_robot() {
    let output = twsbr(&["design"]);
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert_eq!(output.status.code(), Some(0), "{stdout}");
    assert!(
        stdout.contains("design of model-spec/robots/asac2011.toml"),
        "{stdout}"
    );
}

#[test]
fn the_json_report_has_the_documented_keys() {
    let output = twsbr(&["design", "--json"]);
    assert_eq!(output.status.code(), Some(0));
    let report: serde_json::Value = match serde_json::from_slice(&output.stdout) {
        Ok(value) => value,
        Err(error) => panic!("design --json is not JSON: {error}"),
    };
    for pointer in [
        "/linearization/A",
        "/linearization/B",
        "/discrete/Ad",
        "/discrete/Bd",
        "/discrete/Ts",
        "/controllers/pole_placement/K",
        "/controllers/pole_placement/requested_poles",
        "/controllers/pole_placement/closed_loop_poles",
        "/kalman/gain",
        "/certificates",
        "/audit",
    ] {
        assert!(report.pointer(pointer).is_some(), "missing {pointer}");
    }
    let a = report
        .pointer("/linearization/A")
        .and_then(|a| a.as_array())
        .map_or(0, Vec::len);
    assert_eq!(a, 6, "A is row-major, one row per state");
    let poles = report
        .pointer("/controllers/pole_placement/closed_loop_poles/0")
        .and_then(|p| p.as_array())
        .map_or(0, Vec::len);
    assert_eq!(poles, 2, "poles are [re, im] pairs");
    let certificates = report
        .pointer("/certificates")
        .and_then(|c| c.as_array())
        .cloned()
        .unwrap_or_default();
    assert!(!certificates.is_empty());
    for certificate in certificates {
        for key in [
            "name",
            "holds",
            "margin",
            "detail",
            "relied_on",
            "rigorous/holds",
            "rigorous/rho_proven",
            "rigorous/margin_proven",
            "rigorous/method",
        ] {
            assert!(
                certificate.pointer(&format!("/{key}")).is_some(),
                "certificate without {key}: {certificate}"
            );
        }
    }
}

#[test]
fn specs_that_cannot_be_designed_report_why_and_exit_1() {
    let paths = fixtures();
    assert!(
        paths.len() >= 3,
        "expected the design failure fixtures, found {}",
        paths.len()
    );
    for path in paths {
        let expected = expectations(&path);
        assert!(
            !expected.is_empty(),
            "{} has no `# expect:` line",
            path.display()
        );
        let shown = path.display().to_string();
        let output = twsbr(&["design", &shown]);
        let stdout = String::from_utf8_lossy(&output.stdout);
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert_eq!(
            output.status.code(),
            Some(1),
            "{shown}: stdout:\n{stdout}\nstderr:\n{stderr}"
        );
        assert!(!stderr.contains("panicked"), "{shown} panicked:\n{stderr}");
        for line in expected {
            assert!(
                stdout.contains(&line),
                "{shown}: the report lacks `{line}`:\n{stdout}"
            );
        }
    }
}
