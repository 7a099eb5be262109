//! The design of the bundled spec: the acceptance figures of the design stage.

use design::design;
use design::linalg::{Complex, match_poles};
use model_spec::Spec;

fn bundled_report() -> design::DesignReport {
    let spec = match Spec::bundled() {
        Ok(spec) => spec,
        Err(diagnostics) => panic!("the bundled spec must validate:\n{diagnostics}"),
    };
    design(&spec)
}

fn complex(pairs: &[[f64; 2]]) -> Vec<Complex<f64>> {
    pairs
        .iter()
        .map(|[re, im]| Complex::new(*re, *im))
        .collect()
}

#[test]
fn pole_placement_places_the_requested_poles_to_1e_6() {
    let report = bundled_report();
    let Some(pp) = report.controllers.pole_placement.as_ref() else {
        panic!("no pole placement design; failures: {:?}", report.failures);
    };
    let error = match_poles(
        &complex(&pp.closed_loop_poles),
        &complex(&pp.requested_poles),
    );
    assert!(
        error < 1e-6,
        "eig(A - BK) misses the requested poles by {error}"
    );
    assert_eq!(pp.requested_poles.len(), 4);
}

#[test]
fn every_certificate_holds_on_the_bundled_spec() {
    let report = bundled_report();
    assert!(
        report.failures.is_empty(),
        "design steps failed: {:?}",
        report.failures
    );
    assert!(!report.certificates.is_empty());
    // The reported-only certificates (`<law>.implemented.robust`) do not decide the
    // verdict; `implemented_robust.rs` tests them.
    for certificate in report.certificates.iter().filter(|c| !c.reported_only) {
        assert!(
            certificate.holds,
            "{} does not hold: {}",
            certificate.name, certificate.detail
        );
        assert!(
            certificate.margin >= 0.0,
            "{} has margin {}",
            certificate.name,
            certificate.margin
        );
    }
    assert!(report.complete());
}

#[test]
fn the_expected_certificates_are_all_there() {
    let report = bundled_report();
    let names: Vec<&str> = report
        .certificates
        .iter()
        .map(|c| c.name.as_str())
        .collect();
    for expected in [
        "pole_placement.decay",
        "pole_placement.decay.quantized_i16",
        "pole_placement.saturation_region",
        "pole_placement.robust",
        "pid.decay",
    ] {
        assert!(
            names.contains(&expected),
            "missing certificate {expected}; have {names:?}"
        );
    }
}

#[test]
fn the_saturation_certificate_reports_a_certified_pitch_angle() {
    let report = bundled_report();
    let Some(saturation) = report
        .certificates
        .iter()
        .find(|c| c.name == "pole_placement.saturation_region")
    else {
        panic!("no saturation certificate");
    };
    let Some(degrees) = saturation.value else {
        panic!(
            "the saturation certificate gives no angle: {}",
            saturation.detail
        );
    };
    assert!(
        degrees > 0.5 && degrees < 90.0,
        "certified pitch angle {degrees} deg is not plausible"
    );
}

#[test]
fn the_audit_flags_kopt_with_the_poles_it_achieves() {
    let report = bundled_report();
    let Some(entry) = report
        .audit
        .iter()
        .find(|e| e.name == "pole_placement.published_gain")
    else {
        panic!("Kopt was not audited");
    };
    assert!(entry.flagged, "Kopt should be flagged: {}", entry.detail);
    assert!(entry.stable, "Kopt still stabilizes the model (erratum 2)");
    assert_eq!(entry.achieved_poles.len(), 4);
    assert!(entry.max_pole_error > 0.1);
    // The achieved poles really are eig(A - B*Kopt): their product is det(A - B*Kopt).
    let achieved = complex(&entry.achieved_poles);
    let product = achieved
        .iter()
        .fold(Complex::new(1.0, 0.0), |acc, p| acc * p);
    let a = [
        [0.0, 1.0, 0.0, 0.0],
        [73.61502, 0.0, 0.0, 0.0],
        [0.0, 0.0, 0.0, 1.0],
        [-19.64601, 0.0, 0.0, 0.0],
    ];
    let b = [0.0, -16.99083, 0.0, 6.32014];
    let k = &entry.published_gain;
    let closed = nalgebra::Matrix4::from_fn(|i, j| a[i][j] - b[i] * k[j]);
    let determinant = closed.determinant();
    assert!(
        (product.re - determinant).abs() < 1e-3 * determinant.abs(),
        "{product} vs det {determinant}"
    );
}

#[test]
fn the_kalman_gain_comes_from_a_dare_with_a_tiny_residual() {
    let report = bundled_report();
    let Some(kalman) = report.kalman.as_ref() else {
        panic!("no Kalman design")
    };
    assert_eq!(kalman.gain.len(), 2);
    assert!(
        kalman.dare_residual <= 1e-9,
        "DARE residual {}",
        kalman.dare_residual
    );
    assert!(kalman.gain[0] > 0.0 && kalman.gain[0] < 1.0);
}
