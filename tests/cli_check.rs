//! `twsbr check` end to end: the catalogue of invalid specs, the bundled spec, and bad input.
//!
//! Every `tests/fixtures/invalid/*.toml` is the bundled spec with one defect (a few carry
//! several). Its leading comment lines state what the validator must report, one line per
//! diagnostic:
//!
//! ```text
//! # expect: LINE:COL: FIELD: MESSAGE-SUBSTRING
//! ```
//!
//! LINE and COL are 1-based positions in the fixture itself. The test runs
//! `twsbr check <fixture>` and requires exit code 2, an empty stdout, no panic, each
//! expectation as a line `<path>:LINE:COL: error: FIELD: ...MESSAGE-SUBSTRING...` on
//! stderr, and no diagnostic beyond the expected ones (so a cascade of follow-on errors
//! from one defect fails the test too).

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// Fixtures directory, relative to the package root (the test's working directory).
const FIXTURES: &str = "tests/fixtures/invalid";

/// The catalogue must keep at least this many fixtures.
const MIN_FIXTURES: usize = 30;

/// One `# expect:` line of a fixture.
#[derive(Debug)]
struct Expectation {
    line: usize,
    column: usize,
    field: String,
    message: String,
}

/// Runs the `twsbr` binary from the package root, so relative paths are as passed.
fn twsbr(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_twsbr"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .unwrap_or_else(|error| panic!("cannot run twsbr {args:?}: {error}"))
}

/// Every fixture, as a path relative to the package root, sorted.
fn fixtures() -> Vec<PathBuf> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join(FIXTURES);
    let mut paths: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap_or_else(|error| panic!("cannot list {}: {error}", dir.display()))
        .map(|entry| entry.expect("directory entry").path())
        .filter(|path| path.extension().is_some_and(|ext| ext == "toml"))
        .map(|path| Path::new(FIXTURES).join(path.file_name().expect("file name")))
        .collect();
    paths.sort();
    paths
}

/// The `# expect:` lines of the fixture's leading comment block.
fn expectations(text: &str) -> Result<Vec<Expectation>, String> {
    text.lines()
        .take_while(|line| line.starts_with('#'))
        .filter_map(|line| line.strip_prefix("# expect:"))
        .map(|spec| {
            let spec = spec.trim_start();
            let parse = || -> Option<Expectation> {
                let (position, rest) = spec.split_once(": ")?;
                let (field, message) = rest.split_once(": ")?;
                let (line, column) = position.split_once(':')?;
                Some(Expectation {
                    line: line.parse().ok()?,
                    column: column.parse().ok()?,
                    field: field.to_string(),
                    message: message.trim().to_string(),
                })
            };
            parse().ok_or_else(|| format!("malformed expectation `# expect: {spec}`"))
        })
        .collect()
}

/// Checks one fixture; returns what went wrong, if anything.
fn check_fixture(path: &Path) -> Result<(), String> {
    let absolute = Path::new(env!("CARGO_MANIFEST_DIR")).join(path);
    let text =
        std::fs::read_to_string(&absolute).map_err(|error| format!("cannot read: {error}"))?;
    let expected = expectations(&text)?;
    if expected.is_empty() {
        return Err("no `# expect:` line".into());
    }
    if let Some(empty) = expected
        .iter()
        .find(|e| e.message.is_empty() || e.field.is_empty())
    {
        return Err(format!(
            "expectation with an empty field or message: {empty:?}"
        ));
    }
    let shown = path.to_str().ok_or("path is not UTF-8")?;
    let output = twsbr(&["check", shown]);
    let stdout = String::from_utf8_lossy(&output.stdout);
    let stderr = String::from_utf8_lossy(&output.stderr);
    let mut problems = Vec::new();
    if output.status.code() != Some(2) {
        problems.push(format!(
            "exit status {:?}, expected 2",
            output.status.code()
        ));
    }
    if !stdout.is_empty() {
        problems.push(format!("stdout is not empty:\n{stdout}"));
    }
    if stderr.contains("panicked") {
        problems.push("twsbr panicked".into());
    }
    for expectation in &expected {
        let prefix = format!(
            "{shown}:{}:{}: error: {}: ",
            expectation.line, expectation.column, expectation.field
        );
        let found = stderr
            .lines()
            .filter_map(|line| line.strip_prefix(&prefix))
            .any(|message| message.contains(&expectation.message));
        if !found {
            problems.push(format!(
                "missing diagnostic `{prefix}...{}...`",
                expectation.message
            ));
        }
    }
    let diagnostics = stderr
        .lines()
        .filter(|line| line.starts_with(&format!("{shown}:")) && line.contains(": error: "))
        .count();
    if diagnostics != expected.len() {
        problems.push(format!(
            "{diagnostics} diagnostics reported, {} expected",
            expected.len()
        ));
    }
    if problems.is_empty() {
        Ok(())
    } else {
        Err(format!("{}\n--- stderr:\n{stderr}", problems.join("\n")))
    }
}

#[test]
fn every_invalid_fixture_is_reported_as_expected() {
    let paths = fixtures();
    assert!(
        paths.len() >= MIN_FIXTURES,
        "{} fixtures in {FIXTURES}, at least {MIN_FIXTURES} expected",
        paths.len()
    );
    let failures: Vec<String> = paths
        .iter()
        .filter_map(|path| {
            check_fixture(path)
                .err()
                .map(|why| format!("=== {}\n{why}", path.display()))
        })
        .collect();
    assert!(
        failures.is_empty(),
        "{} of {} fixtures failed:\n{}",
        failures.len(),
        paths.len(),
        failures.join("\n")
    );
}

#[test]
fn expectation_lines_parse() {
    let text = "# defect: demo\n# expect: 12:5: parameters.Mb.value: a mass must be > 0\n[robot]\n";
    let parsed = expectations(text).expect("well-formed");
    assert_eq!(parsed.len(), 1);
    assert_eq!((parsed[0].line, parsed[0].column), (12, 5));
    assert_eq!(parsed[0].field, "parameters.Mb.value");
    assert_eq!(parsed[0].message, "a mass must be > 0");
    assert!(expectations("# expect: 12 parameters\n").is_err());
    assert!(
        expectations("[robot]\n# expect: 1:1: a: b\n")
            .expect("ok")
            .is_empty()
    );
}

#[test]
fn bundled_spec_checks_and_prints_the_a_matrix() {
    let output = twsbr(&["check"]);
    let stdout = String::from_utf8_lossy(&output.stdout);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(0), "stderr:\n{stderr}");
    let after_a = stdout
        .split_once("\nA =\n")
        .map(|(_, rest)| rest)
        .unwrap_or_else(|| panic!("no `A =` block in:\n{stdout}"));
    let rows: Vec<&str> = after_a
        .lines()
        .take_while(|line| line.trim_start().starts_with('['))
        .collect();
    assert_eq!(rows.len(), 6, "A should have one row per state:\n{stdout}");
    assert!(
        rows[1].contains("73.61502"),
        "d(theta_dot)/d(theta) missing:\n{stdout}"
    );
    assert!(
        rows[3].contains("-19.64601"),
        "d(x_dot)/d(theta) missing:\n{stdout}"
    );
}

#[test]
fn bundled_spec_checks_as_json() {
    let output = twsbr(&["check", "--json"]);
    assert_eq!(
        output.status.code(),
        Some(0),
        "stderr:\n{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let json: serde_json::Value = serde_json::from_slice(&output.stdout).expect("stdout is JSON");
    let states = json["states"].as_array().expect("`states` is an array");
    let inputs = json["inputs"].as_array().expect("`inputs` is an array");
    let parameters = json["parameters"]
        .as_array()
        .expect("`parameters` is an array");
    assert_eq!(states.len(), 6);
    assert_eq!(inputs.len(), 2);
    assert_eq!(parameters.len(), 7);
    assert_eq!(states[0]["name"], "theta");
    assert_eq!(inputs[0]["name"], "C");
    let matrix = |key: &str, columns: usize| -> Vec<Vec<f64>> {
        let rows = json["linearization"][key]
            .as_array()
            .unwrap_or_else(|| panic!("`linearization.{key}` is an array"));
        assert_eq!(rows.len(), states.len(), "{key} has one row per state");
        rows.iter()
            .map(|row| {
                let row = row
                    .as_array()
                    .unwrap_or_else(|| panic!("{key} rows are arrays"));
                assert_eq!(row.len(), columns, "{key} row length");
                row.iter()
                    .map(|v| {
                        v.as_f64()
                            .unwrap_or_else(|| panic!("{key} entries are numbers"))
                    })
                    .collect()
            })
            .collect()
    };
    let a = matrix("A", states.len());
    let b = matrix("B", inputs.len());
    // Row-major: row = the derivative, column = the variable.
    assert_eq!(a[0][1], 1.0, "d(theta)/dt = theta_dot");
    assert!((a[1][0] - 73.61502).abs() < 1e-4, "A[1][0] = {}", a[1][0]);
    assert_eq!(a[4][5], 1.0, "d(delta)/dt = delta_dot");
    assert!((b[1][0] + 16.99083).abs() < 1e-4, "B[1][0] = {}", b[1][0]);
}

#[test]
fn nonexistent_spec_is_invalid_input() {
    let missing = "tests/fixtures/no_such_spec.toml";
    let output = twsbr(&["check", missing]);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(2), "stderr:\n{stderr}");
    assert!(output.stdout.is_empty());
    assert!(
        stderr.contains(&format!(
            "{missing}:1:1: error: (file): cannot read the spec"
        )),
        "stderr:\n{stderr}"
    );
    assert!(!stderr.contains("panicked"), "stderr:\n{stderr}");
}

#[test]
fn bad_command_line_flag_is_invalid_input() {
    let output = twsbr(&["check", "--no-such-flag"]);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(2), "stderr:\n{stderr}");
    assert!(output.stdout.is_empty());
    assert!(stderr.contains("--no-such-flag"), "stderr:\n{stderr}");
}
