//! The suite catches real firmware bugs: each mutant of the committed firmware fails
//! `verify`'s back-to-back checks where the unmutated copy passes them.

use std::sync::OnceLock;

use design::DesignReport;
use model_spec::Spec;
use verify::fixed::Firmware;
use verify::suite::{BackToBack, back_to_back};
use verify::{ControllerKind, RunOptions};

verify::firmware_adapter!(
    Original,
    verify_faults::original,
    spec_sha256 = verify_faults::SPEC_SHA256
);
verify::firmware_adapter!(
    InitShift,
    verify_faults::init_shift,
    spec_sha256 = verify_faults::SPEC_SHA256
);
verify::firmware_adapter!(
    PositionShift,
    verify_faults::position_shift,
    spec_sha256 = verify_faults::SPEC_SHA256
);
verify::firmware_adapter!(
    RateGainSign,
    verify_faults::rate_gain_sign,
    spec_sha256 = verify_faults::SPEC_SHA256
);

fn bundled() -> &'static (Spec, DesignReport) {
    static SETUP: OnceLock<(Spec, DesignReport)> = OnceLock::new();
    SETUP.get_or_init(|| {
        let spec = Spec::bundled().expect("the bundled spec validates");
        let design = design::design(&spec);
        (spec, design)
    })
}

fn pair(firmware: &dyn Firmware, kind: ControllerKind, scenario: &str) -> BackToBack {
    let (spec, design) = bundled();
    let scenario = spec
        .scenarios
        .iter()
        .find(|s| s.name == scenario)
        .expect("the bundled spec has the scenario");
    back_to_back(
        firmware,
        spec,
        design,
        kind,
        scenario,
        1,
        &RunOptions::default(),
    )
    .expect("the pair runs")
}

/// The mutant fails verify's checks on `scenario` where the unmutated copy passes them all:
/// the unmutated pair passes (both sides meet the scenario's criteria and the operating
/// region, and the firmware stays within the deviation limit of the float reference), the
/// mutant's pair does not.
fn assert_caught(mutant: &dyn Firmware, kind: ControllerKind, scenario: &str) {
    let original = pair(&Original, kind, scenario);
    let mutant = pair(mutant, kind, scenario);
    println!(
        "{kind} on {scenario}: original passed={} dtheta={:.3} deg; mutant passed={} dtheta={:.3} deg, failures {:?}",
        original.passed,
        original.deviation.theta_deg,
        mutant.passed,
        mutant.deviation.theta_deg,
        mutant.failures
    );
    assert!(
        original.passed,
        "the unmutated firmware must pass every check: {:?}",
        original.failures
    );
    assert!(!mutant.passed, "the mutant was not caught");
}

#[test]
fn wrong_shift_on_the_initial_pitch_is_caught() {
    assert_caught(&InitShift, ControllerKind::Backstepping, "tilt_20deg");
}

#[test]
fn wrong_shift_on_the_position_torque_is_caught() {
    assert_caught(&PositionShift, ControllerKind::SlidingMode, "goto_3m");
}

#[test]
fn wrong_sign_on_the_pitch_rate_gain_is_caught() {
    assert_caught(&RateGainSign, ControllerKind::PolePlacement, "tilt_5deg");
}
