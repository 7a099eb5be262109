//! The rigorous proofs of the bundled spec's certificates: the acceptance figures of issue 14.

use design::design;
use model_spec::Spec;

fn bundled_report() -> design::DesignReport {
    let spec = match Spec::bundled() {
        Ok(spec) => spec,
        Err(diagnostics) => panic!("the bundled spec must validate:\n{diagnostics}"),
    };
    design(&spec)
}

#[test]
fn every_lmi_certificate_of_the_bundled_spec_is_proven() {
    let report = bundled_report();
    for certificate in &report.certificates {
        println!(
            "{}: holds {} value {:?} rigorous {:?}",
            certificate.name, certificate.holds, certificate.value, certificate.rigorous
        );
    }
    // The reported-only certificates (`<law>.implemented.robust`) are tested in
    // `implemented_robust.rs`: on the bundled box no common P exists.
    for certificate in report.certificates.iter().filter(|c| !c.reported_only) {
        assert!(
            certificate.rigorous.holds,
            "{} is not proven: {}",
            certificate.name, certificate.rigorous.detail
        );
    }
    // The laws with an integrator converge to a line of equilibria: their proof is the
    // rigorous reduction on the loop opened at the total torque, not a whole-loop P.
    for name in ["pid.implemented.decay", "backstepping.implemented.decay"] {
        let Some(certificate) = report.certificates.iter().find(|c| c.name == name) else {
            panic!("the bundled spec has no {name}");
        };
        assert!(
            certificate.detail.contains("line of equilibria"),
            "{name}: {}",
            certificate.detail
        );
    }
}

/// The loop the reduction opens at the total torque is the same loop: A_ol + B_ol·K
/// overlaps the closed loop's own enclosure in every entry (both contain the exact
/// linearization), tightly, for every declared law. (The gains here are arbitrary: the
/// identity is algebraic.)
#[test]
fn the_loop_opened_at_the_total_torque_recombines_to_the_closed_loop() {
    use design::implemented::{ImplementedLoop, LoopGains, PitchLaw, Scope};
    let spec = match Spec::bundled() {
        Ok(spec) => spec,
        Err(diagnostics) => panic!("the bundled spec must validate:\n{diagnostics}"),
    };
    let gains = LoopGains {
        kalman: [0.02, -0.005],
        pole_placement: Some(vec![-20.0, -3.0, -1.0, -2.0]),
    };
    for law in PitchLaw::declared(&spec) {
        let built = match ImplementedLoop::build(&spec, &gains, law, Scope::Full) {
            Ok(built) => built,
            Err(error) => panic!("{law:?}: {error}"),
        };
        let (direct, open) = match (&built.closed_loop_enclosure, &built.open_loop_enclosure) {
            (Ok(direct), Ok(open)) => (direct, open),
            (direct, open) => panic!(
                "{law:?}: {:?} / {:?}",
                direct.as_ref().err(),
                open.as_ref().err()
            ),
        };
        let Some(recombined) = open.b.mul(&open.gain).and_then(|bk| open.a.add(&bk)) else {
            panic!("{law:?}: the opened loop's shapes do not fit");
        };
        let n = direct.nrows();
        assert_eq!((recombined.nrows(), recombined.ncols()), (n, n), "{law:?}");
        for i in 0..n {
            for j in 0..n {
                let (a, b) = (recombined.get(i, j), direct.get(i, j));
                assert!(
                    a.lo <= b.hi && b.lo <= a.hi,
                    "{law:?} ({i}, {j}): {a:?} and {b:?} are disjoint"
                );
                assert!(
                    a.hi - a.lo <= 1e-9 * a.mid().abs().max(1.0),
                    "{law:?} ({i}, {j}): {a:?} is wide"
                );
            }
        }
    }
}
