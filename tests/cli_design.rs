//! End-to-end tests of `twsbr design`: every bundled robot (`model-spec/robots/*.toml`)
//! checks and designs completely (exit 0), and every spec in `tests/fixtures/design/` cannot
//! be designed and says why (exit 1).
//!
//! Each fixture states what the report must contain in `# expect: TEXT` header lines.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use model_spec::spec::Pole;
use model_spec::spec::synthesis::monic_coefficients;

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
    // `<law>.ultimate_bound` for every law, reported only; where it holds, its bound is
    // a positive number of degrees, the same as its value.
    for law in ["pole_placement", "pid", "backstepping", "sliding_mode"] {
        let name = format!("{law}.ultimate_bound");
        let Some(bound) = certificates.iter().find(|c| c["name"] == name.as_str()) else {
            panic!("no {name} in {certificates:?}");
        };
        assert_eq!(bound["reported_only"], true, "{bound}");
        if bound["holds"] == true {
            let degrees = bound["theta_bound_deg"].as_f64();
            assert!(degrees.is_some_and(|d| d > 0.0), "{bound}");
            assert_eq!(bound["value"].as_f64(), degrees, "{bound}");
        }
    }
    let holding = ["pole_placement", "sliding_mode"].map(|law| {
        certificates
            .iter()
            .any(|c| c["name"] == format!("{law}.ultimate_bound").as_str() && c["holds"] == true)
    });
    assert_eq!(
        holding,
        [true, true],
        "the bundled robot's linear-loop laws are bounded"
    );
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

/// The monic polynomial `[1, a_{n−1}, …, a_0]` of poles given as `{re, im}` in the report.
fn polynomial_of(poles: &[serde_json::Value]) -> Vec<f64> {
    let poles: Vec<Pole> = poles
        .iter()
        .map(|pole| Pole {
            re: pole["re"].as_f64().unwrap_or(f64::NAN),
            im: pole["im"].as_f64().unwrap_or(f64::NAN),
        })
        .collect();
    std::iter::once(1.0)
        .chain(monic_coefficients(&poles))
        .collect()
}

#[test]
fn the_second_robot_designs_its_gains_from_poles_and_they_place_them() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("model-spec/robots/pocket.toml");
    let output = twsbr(&["design", &path.display().to_string(), "--json"]);
    assert_eq!(
        output.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let report: serde_json::Value = match serde_json::from_slice(&output.stdout) {
        Ok(report) => report,
        Err(error) => panic!("no JSON report: {error}"),
    };
    let synthesized = report["controllers"]["synthesized"]
        .as_array()
        .cloned()
        .unwrap_or_default();
    let by_name = |name: &str| {
        synthesized
            .iter()
            .find(|s| s["controller"] == name)
            .cloned()
            .unwrap_or_else(|| panic!("no designed {name} gains in {synthesized:?}"))
    };
    let gain = |entry: &serde_json::Value, key: &str| {
        entry["gains"]
            .as_array()
            .and_then(|gains| gains.iter().find(|g| g[0] == key))
            .and_then(|g| g[1].as_f64())
            .unwrap_or_else(|| panic!("no {key} in {entry}"))
    };
    let close = |got: f64, want: f64| (got - want).abs() <= 1e-9 * want.abs().max(1.0);
    // Backstepping: s³ + (k1 + k2)s² + (k1·k2 + 1 + c1)s + c1·k2 is the poles' polynomial.
    let backstepping = by_name("backstepping");
    let (k1, k2, c1) = (
        gain(&backstepping, "k1"),
        gain(&backstepping, "k2"),
        gain(&backstepping, "c1"),
    );
    let want = polynomial_of(backstepping["poles"].as_array().map_or(&[][..], |p| p));
    let got = [1.0, k1 + k2, k1 * k2 + 1.0 + c1, c1 * k2];
    assert!(
        got.iter().zip(&want).all(|(g, w)| close(*g, *w)),
        "{got:?} vs {want:?}"
    );
    // Sliding mode: (τs + 1)(s + k) = τ·(s² + (k + 1/τ)s + k/τ).
    let sliding = by_name("sliding_mode");
    let (tau, k) = (gain(&sliding, "tau"), gain(&sliding, "k"));
    let want = polynomial_of(sliding["poles"].as_array().map_or(&[][..], |p| p));
    let got = [1.0, k + 1.0 / tau, k / tau];
    assert!(
        got.iter().zip(&want).all(|(g, w)| close(*g, *w)),
        "{got:?} vs {want:?}"
    );
    // Yaw: design's own analysis of the yaw PD (its closed loop from kp and kd) finds the
    // poles asked for.
    let yaw = by_name("yaw");
    let achieved = report["controllers"]["yaw"]["closed_loop_poles"]
        .as_array()
        .cloned()
        .unwrap_or_default();
    let requested = yaw["poles"].as_array().cloned().unwrap_or_default();
    assert_eq!(achieved.len(), requested.len(), "{achieved:?}");
    for pole in &requested {
        let (re, im) = (
            pole["re"].as_f64().unwrap_or(f64::NAN),
            pole["im"].as_f64().unwrap_or(f64::NAN),
        );
        assert!(
            achieved
                .iter()
                .any(|a| (a[0].as_f64().unwrap_or(f64::NAN) - re).abs() < 1e-6
                    && (a[1].as_f64().unwrap_or(f64::NAN).abs() - im.abs()).abs() < 1e-3),
            "yaw pole {pole} not among {achieved:?}"
        );
    }
    // PID: design's loop runs the designed kp, kd and the PID's own position gains (with
    // the ki given), and its sampled closed loop has poles near the four asked for (the
    // zero-order hold moves them a little) and the conserved one at 0.
    let pid = by_name("pid");
    let loop_gain: Vec<f64> = report["controllers"]["pid"]["K"]
        .as_array()
        .map(|k| k.iter().map(|v| v.as_f64().unwrap_or(f64::NAN)).collect())
        .unwrap_or_default();
    let designed = [
        -gain(&pid, "kp"),
        -gain(&pid, "kd"),
        -gain(&pid, "position.kp"),
        -gain(&pid, "position.kd"),
    ];
    assert!(
        loop_gain.len() == 5 && designed.iter().zip(&loop_gain).all(|(d, k)| close(*d, *k)),
        "{loop_gain:?} vs {designed:?}"
    );
    let achieved = report["controllers"]["pid"]["closed_loop_poles"]
        .as_array()
        .cloned()
        .unwrap_or_default();
    let pole_of = |p: &serde_json::Value| {
        (
            p[0].as_f64().unwrap_or(f64::NAN),
            p[1].as_f64().unwrap_or(f64::NAN),
        )
    };
    let mut wanted: Vec<(f64, f64)> = pid["poles"]
        .as_array()
        .map(|poles| {
            poles
                .iter()
                .map(|p| {
                    (
                        p["re"].as_f64().unwrap_or(f64::NAN),
                        p["im"].as_f64().unwrap_or(f64::NAN),
                    )
                })
                .collect()
        })
        .unwrap_or_default();
    wanted.push((0.0, 0.0));
    for (re, im) in &wanted {
        let size = re.hypot(*im).max(1.0);
        assert!(
            achieved
                .iter()
                .map(pole_of)
                .any(|(a, b)| (a - re).hypot(b - im) <= 0.1 * size),
            "PID pole {re}{im:+}j not among {achieved:?}"
        );
    }
    // Position: backstepping and sliding mode each got their own designed gains.
    let position = by_name("position");
    for law in ["backstepping", "sliding_mode"] {
        assert!(gain(&position, &format!("{law}.kp")) > 0.0, "{position}");
        assert!(gain(&position, &format!("{law}.kd")) > 0.0, "{position}");
    }
    // The certificates are of these gains, and hold.
    let lyapunov = report["certificates"]
        .as_array()
        .and_then(|list| list.iter().find(|c| c["name"] == "backstepping_lyapunov"))
        .cloned()
        .unwrap_or_default();
    assert_eq!(lyapunov["holds"], true, "{lyapunov}");
    assert!(
        lyapunov["detail"]
            .as_str()
            .is_some_and(|d| d.contains(&format!("k1 = {k1}"))),
        "{lyapunov}"
    );
}
