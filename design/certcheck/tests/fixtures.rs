//! Data-driven checks of the checker: every file in `tests/fixtures/accepted/` (the bundled
//! spec's certificates as `twsbr design --certificates` writes them) is accepted, and every
//! file in `tests/fixtures/rejected/` (deliberately wrong certificates) is rejected with each
//! line of its `.expect` file in the verdict (the failing condition and pivot).

use std::path::{Path, PathBuf};

fn fixtures(kind: &str) -> Vec<PathBuf> {
    let directory = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures")
        .join(kind);
    match certcheck::certificate_files(&directory) {
        Ok(files) => files,
        Err(error) => panic!("{error}"),
    }
}

fn verdict_text(path: &Path) -> (bool, String) {
    match certcheck::check_file(path) {
        Ok(verdict) => (
            verdict.accepted(),
            verdict.render(&path.display().to_string()),
        ),
        Err(error) => panic!("{} cannot be checked: {error}", path.display()),
    }
}

#[test]
fn every_bundled_certificate_file_is_accepted() {
    let files = fixtures("accepted");
    assert!(
        files.len() >= 5,
        "expected the bundled certificates, found {files:?}"
    );
    for path in files {
        let (accepted, text) = verdict_text(&path);
        assert!(accepted, "{text}");
    }
}

#[test]
fn every_wrong_certificate_is_rejected_with_the_failing_pivot_named() {
    let files = fixtures("rejected");
    assert!(
        files.len() >= 3,
        "expected the rejection fixtures, found {files:?}"
    );
    for path in files {
        let (accepted, text) = verdict_text(&path);
        assert!(!accepted, "{} was accepted:\n{text}", path.display());
        let expect = path.with_extension("expect");
        let expected = std::fs::read_to_string(&expect)
            .unwrap_or_else(|error| panic!("{}: {error}", expect.display()));
        let lines: Vec<&str> = expected.lines().filter(|l| !l.trim().is_empty()).collect();
        assert!(!lines.is_empty(), "{} is empty", expect.display());
        for line in lines {
            assert!(
                text.contains(line),
                "{}: the verdict lacks {line:?}:\n{text}",
                path.display()
            );
        }
    }
}

#[test]
fn malformed_files_are_errors_with_a_location_not_verdicts() {
    let cases = [
        ("{\"format\": ", "1:"),
        ("{\"format\": \"twsbr-certificate/0\"}", "missing field"),
    ];
    for (text, expected) in cases {
        match certcheck::check_text("bad.json", text) {
            Ok(verdict) => panic!("{text:?} gave a verdict: {verdict:?}"),
            Err(error) => {
                let message = error.to_string();
                assert!(message.starts_with("bad.json:"), "{message}");
                assert!(message.contains(expected), "{message}");
            }
        }
    }
}
