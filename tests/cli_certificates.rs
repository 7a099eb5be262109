//! End-to-end tests of `twsbr design --certificates DIR` and `twsbr check-certificates DIR`:
//! the bundled spec's proofs are written and accepted by the independent checker, the output
//! directory rule holds, and the checker's fixtures are what design writes today.
//!
//! `UPDATE_FIXTURES=1 cargo test --test cli_certificates` rewrites the checker's fixtures in
//! `design/certcheck/tests/fixtures/`: the accepted files, and the deliberately wrong ones
//! (P with one entry perturbed by 1 %, ρ below the spectral radius, Ad and Bd from half the
//! sample time).

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use design::rigorous::exact::Dyadic;
use design::rigorous::interval_matrix::IntervalMatrix;
use design::rigorous::proof::{CertificateFile, EnclosureRecord, exact};
use model_spec::Spec;

fn twsbr(arguments: &[&str]) -> Output {
    match Command::new(env!("CARGO_BIN_EXE_twsbr"))
        .args(arguments)
        .output()
    {
        Ok(output) => output,
        Err(error) => panic!("cannot run twsbr: {error}"),
    }
}

/// A fresh, absent directory under cargo's scratch space.
fn scratch(name: &str) -> PathBuf {
    let directory = Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    if directory.exists()
        && let Err(error) = std::fs::remove_dir_all(&directory)
    {
        panic!("cannot clear {}: {error}", directory.display());
    }
    directory
}

fn text(output: &Output) -> String {
    format!(
        "exit {:?}\nstdout:\n{}\nstderr:\n{}",
        output.status.code(),
        String::from_utf8_lossy(&output.stdout),
        String::from_utf8_lossy(&output.stderr)
    )
}

#[test]
fn design_writes_certificates_that_the_independent_checker_accepts() {
    let directory = scratch("certificates_accepted");
    let shown = directory.display().to_string();
    let output = twsbr(&["design", "--certificates", &shown]);
    assert_eq!(output.status.code(), Some(0), "{}", text(&output));
    assert!(directory.join(".twsbr-output").is_file());
    let check = twsbr(&["check-certificates", &shown]);
    assert_eq!(check.status.code(), Some(0), "{}", text(&check));
    let stdout = String::from_utf8_lossy(&check.stdout);
    // Every file design wrote is accepted: the balance loop's five and the implemented
    // loops' proven decays.
    let written = std::fs::read_dir(&directory)
        .map(|entries| {
            entries
                .filter_map(Result::ok)
                .filter(|e| e.path().extension().is_some_and(|x| x == "json"))
                .count()
        })
        .unwrap_or(0);
    assert!(written >= 7, "{written} certificate files");
    assert!(
        stdout.contains(&format!("{written} accepted, 0 rejected")),
        "{stdout}"
    );
    // A directory twsbr wrote may be written again.
    let again = twsbr(&["design", "--certificates", &shown]);
    assert_eq!(again.status.code(), Some(0), "{}", text(&again));
}

#[test]
fn a_directory_twsbr_did_not_write_is_refused_with_exit_2_and_left_alone() {
    let directory = scratch("certificates_foreign");
    if let Err(error) = std::fs::create_dir_all(&directory)
        .and_then(|()| std::fs::write(directory.join("notes.txt"), "mine"))
    {
        panic!("cannot set up {}: {error}", directory.display());
    }
    let shown = directory.display().to_string();
    let output = twsbr(&["design", "--certificates", &shown]);
    assert_eq!(output.status.code(), Some(2), "{}", text(&output));
    assert!(String::from_utf8_lossy(&output.stderr).contains("--force"));
    assert!(!directory.join(".twsbr-output").exists());
    let forced = twsbr(&["design", "--certificates", &shown, "--force"]);
    assert_eq!(forced.status.code(), Some(0), "{}", text(&forced));
    assert_eq!(
        std::fs::read_to_string(directory.join("notes.txt"))
            .ok()
            .as_deref(),
        Some("mine")
    );
}

#[test]
fn check_certificates_on_a_directory_without_certificates_exits_2() {
    let directory = scratch("certificates_none");
    if let Err(error) = std::fs::create_dir_all(&directory) {
        panic!("cannot create {}: {error}", directory.display());
    }
    let output = twsbr(&["check-certificates", &directory.display().to_string()]);
    assert_eq!(output.status.code(), Some(2), "{}", text(&output));
}

/// The nearest f64 of a `p/q` text (for perturbing a fixture; exactness is not needed).
fn approximate(text: &str) -> f64 {
    let mut parts = text.split('/');
    let numerator: f64 = parts
        .next()
        .and_then(|p| p.parse().ok())
        .unwrap_or(f64::NAN);
    let denominator: f64 = parts
        .next()
        .map_or(Some(1.0), |q| q.parse().ok())
        .unwrap_or(f64::NAN);
    numerator / denominator
}

/// The deliberately wrong certificates, each derived from the nominal decay certificate.
fn wrong_certificates(
    spec: &Spec,
    decay: &CertificateFile,
) -> Vec<(&'static str, CertificateFile)> {
    let mut perturbed = decay.clone();
    let entry = approximate(&perturbed.p[0][1]) * 1.01;
    perturbed.p[0][1] = exact(entry);
    perturbed.p[1][0] = exact(entry);

    let mut slow = decay.clone();
    let rho = 0.985;
    let rho_squared = Dyadic::from_f64(rho).map(|r| r.mul(&r).to_rational_string());
    slow.rho = Some(exact(rho));
    for condition in &mut slow.conditions {
        if condition.rho_squared.is_some() {
            condition.rho_squared = rho_squared.clone();
        }
    }

    let mut wrong_ts = decay.clone();
    // At half the sample time the loop contracts less per step than P was certified for.
    let ts = spec.target.sample_time * 0.5;
    let plant = design::plant::LinearPlant::upright(spec)
        .unwrap_or_else(|error| panic!("{error}"))
        .subsystem(&spec.balance_subsystem());
    let discrete = plant
        .discretize(ts)
        .unwrap_or_else(|error| panic!("{error}"));
    let enclosure = discrete.enclosure.unwrap_or_else(|error| panic!("{error}"));
    let gain: Vec<f64> = decay.loops[0].gain.lo[0]
        .iter()
        .map(|g| approximate(g))
        .collect();
    let gain =
        IntervalMatrix::from_points(&nalgebra::DMatrix::from_row_slice(1, gain.len(), &gain));
    let closed = enclosure
        .ad
        .sub(&enclosure.bd.mul(&gain).unwrap_or_else(|| panic!("shapes")))
        .unwrap_or_else(|| panic!("shapes"));
    wrong_ts.discretizations[0].ts = exact(ts);
    wrong_ts.discretizations[0].ad = EnclosureRecord::of(&enclosure.ad);
    wrong_ts.discretizations[0].bd = EnclosureRecord::of(&enclosure.bd);
    wrong_ts.loops[0].a = EnclosureRecord::of(&enclosure.ad);
    wrong_ts.loops[0].b = EnclosureRecord::of(&enclosure.bd);
    wrong_ts.loops[0].closed_loop = EnclosureRecord::of(&closed);
    vec![
        ("p_entry_perturbed_1pct", perturbed),
        ("rho_below_spectral_radius", slow),
        ("ad_from_half_the_sample_time", wrong_ts),
    ]
}

fn json(file: &CertificateFile) -> String {
    serde_json::to_string_pretty(file).unwrap_or_else(|error| panic!("{error}")) + "\n"
}

#[test]
fn the_checker_fixtures_are_what_design_writes_today() {
    let spec = Spec::bundled().unwrap_or_else(|diagnostics| panic!("{diagnostics}"));
    let report = design::design(&spec);
    let fixtures = Path::new(env!("CARGO_MANIFEST_DIR")).join("design/certcheck/tests/fixtures");
    let update = std::env::var_os("UPDATE_FIXTURES").is_some();
    let mut expected: Vec<(PathBuf, String)> = report
        .certificates
        .iter()
        .filter(|c| c.rigorous.holds)
        .filter_map(|c| c.proof.as_ref().map(|p| (c, p)))
        .map(|(c, p)| {
            (
                fixtures.join("accepted").join(format!("{}.json", c.name)),
                json(p),
            )
        })
        .collect();
    let decay = report
        .certificates
        .iter()
        .find(|c| c.name == "pole_placement.decay")
        .and_then(|c| c.proof.as_deref())
        .unwrap_or_else(|| panic!("no proof of pole_placement.decay"));
    for (name, file) in wrong_certificates(&spec, decay) {
        expected.push((
            fixtures.join("rejected").join(format!("{name}.json")),
            json(&file),
        ));
    }
    for (path, content) in expected {
        if update {
            if let Err(error) = std::fs::write(&path, &content) {
                panic!("cannot write {}: {error}", path.display());
            }
            continue;
        }
        let committed = std::fs::read_to_string(&path).unwrap_or_default();
        assert!(
            committed == content,
            "{} is stale; refresh the fixtures with: UPDATE_FIXTURES=1 cargo test --test cli_certificates",
            path.display()
        );
    }
}
