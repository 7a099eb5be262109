//! `<law>.implemented.robust`: one common P for the implemented loop at the nominal point and
//! every vertex of the parameter box, reported for every declared law of every bundled
//! robot with the verdict the certificate computes, and a failing certificate with a reason
//! (not a panic) on a box far too wide.

use std::path::Path;

use design::certificates::Certificate;
use design::certificates::decay::DecayOptions;
use design::implemented::{LoopGains, PitchLaw, certify};
use model_spec::Spec;

fn bundled_robots() -> Vec<Spec> {
    let directory = Path::new(env!("CARGO_MANIFEST_DIR")).join("../model-spec/robots");
    let mut paths: Vec<_> = match std::fs::read_dir(&directory) {
        Ok(entries) => entries
            .filter_map(|entry| entry.ok().map(|e| e.path()))
            .filter(|path| path.extension().is_some_and(|ext| ext == "toml"))
            .collect(),
        Err(error) => panic!("cannot list {}: {error}", directory.display()),
    };
    paths.sort();
    assert!(paths.len() >= 2, "bundled robots: {paths:?}");
    paths
        .iter()
        .map(|path| match Spec::load(path) {
            Ok(spec) => spec,
            Err(diagnostics) => panic!("{} must validate:\n{diagnostics}", path.display()),
        })
        .collect()
}

/// The gains the implemented loop takes, from a design of the spec.
fn loop_gains(report: &design::DesignReport) -> LoopGains {
    let Some(kalman) = &report.kalman else {
        panic!("no Kalman design: {:?}", report.failures);
    };
    design::loop_gains(kalman, report.controllers.pole_placement.as_ref())
}

/// The spec with every declared uncertainty multiplied by `factor`.
fn widened(spec: &Spec, factor: f64) -> Spec {
    let mut spec = spec.clone();
    for parameter in spec.parameters.values_mut() {
        if let Some(spread) = parameter.uncertainty.as_mut() {
            *spread *= factor;
        }
    }
    spec
}

fn assert_honest(certificate: &Certificate, context: &str) {
    if certificate.holds {
        // Held means proven, as `.implemented.decay` is judged.
        assert!(
            certificate.rigorous.holds,
            "{context}: holds but not proven: {}",
            certificate.rigorous.detail
        );
        assert!(certificate.margin >= 0.0, "{context}");
        assert!(certificate.value.is_some_and(|rho| rho < 1.0), "{context}");
    } else {
        assert!(!certificate.detail.is_empty(), "{context}: no reason");
        assert!(certificate.value.is_none(), "{context}");
    }
}

#[test]
fn every_declared_law_reports_its_robust_certificate_with_the_computed_verdict() {
    let options = DecayOptions::default();
    for spec in bundled_robots() {
        let report = design::design(&spec);
        let gains = loop_gains(&report);
        let laws = PitchLaw::declared(&spec);
        assert!(!laws.is_empty(), "{}", spec.source.path);
        for law in laws {
            let name = format!("{}.implemented.robust", law.name());
            let context = format!("{}: {name}", spec.source.path);
            let found: Vec<&Certificate> = report
                .certificates
                .iter()
                .filter(|c| c.name == name)
                .collect();
            assert_eq!(found.len(), 1, "{context}: reported {} times", found.len());
            let reported = found[0];
            assert!(reported.reported_only, "{context}");
            assert!(!reported.relied_on, "{context}");
            assert_honest(reported, &context);
            // The verdict is the certificate's own: computed again, it is the same.
            let direct = certify::robust_certificate(&spec, &gains, law, &options).certificate;
            assert_eq!(direct.name, name);
            assert_eq!(direct.holds, reported.holds, "{context}: {}", direct.detail);
            assert_eq!(direct.rigorous.holds, reported.rigorous.holds, "{context}");
            assert_eq!(direct.detail, reported.detail, "{context}");
            // A failing robust certificate does not make the design incomplete.
            if !reported.holds {
                assert!(
                    report.failing_reported_only().contains(&name.as_str()),
                    "{context}"
                );
            }
        }
        let deciding_ok = report.failures.is_empty()
            && report
                .certificates
                .iter()
                .all(|c| c.holds || c.reported_only)
            && report.unproven_relied_on().is_empty();
        assert_eq!(report.complete(), deciding_ok, "{}", spec.source.path);
    }
}

#[test]
fn a_box_far_too_wide_fails_with_a_reason() {
    let Ok(spec) = Spec::bundled() else {
        panic!("the bundled spec must validate");
    };
    let report = design::design(&spec);
    let gains = loop_gains(&report);
    let options = DecayOptions::default();
    // Nine times the declared spreads: the masses and L ±90 %, R ±18 mm.
    let wide = widened(&spec, 9.0);
    for law in PitchLaw::declared(&wide) {
        let certificate = certify::robust_certificate(&wide, &gains, law, &options).certificate;
        let context = format!("{} on a ±90 % box", certificate.name);
        assert_eq!(
            certificate.name,
            format!("{}.implemented.robust", law.name())
        );
        assert!(!certificate.holds, "{context}: {}", certificate.detail);
        assert_honest(&certificate, &context);
        assert!(
            certificate.detail.contains("no common P")
                || certificate.detail.contains("unstable")
                || certificate.detail.contains("cannot build"),
            "{context}: the reason is not named: {}",
            certificate.detail
        );
    }
}

#[test]
fn a_spec_without_uncertainty_says_so() {
    let Ok(spec) = Spec::bundled() else {
        panic!("the bundled spec must validate");
    };
    let report = design::design(&spec);
    let gains = loop_gains(&report);
    let exact = widened(&spec, 0.0);
    let mut exact = exact;
    for parameter in exact.parameters.values_mut() {
        parameter.uncertainty = None;
    }
    for law in PitchLaw::declared(&exact) {
        let certificate =
            certify::robust_certificate(&exact, &gains, law, &DecayOptions::default()).certificate;
        assert!(!certificate.holds);
        assert!(
            certificate.detail.contains("no parameter uncertainty"),
            "{}",
            certificate.detail
        );
    }
}
