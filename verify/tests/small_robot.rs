//! Issue 12's small robot (0.9 kg body, L = 9 cm, R = 35 mm, 0.25 N·m per wheel, 250 Hz)
//! with the paper's backstepping and sliding-mode gains carried over: design's certificate
//! of the implemented loop must fail for both laws (`tests/cli_design.rs` runs the fixture
//! and requires exit 1), and the float reference on the nonlinear plant must agree, law by
//! law, that the loop does not balance. The verdict is confirmed, not assumed: a law design
//! certifies here and verify sees fall would be the failure this test exists to catch.

use design::DesignReport;
use model_spec::Spec;
use verify::report::{ControllerSetup, run_case};
use verify::{ControllerKind, RunOptions, SensorOptions};

/// The fixture, relative to the workspace root.
const FIXTURE: &str = "tests/fixtures/design/small_robot_paper_gains.toml";

fn small_robot() -> (Spec, DesignReport) {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("..")
        .join(FIXTURE);
    let spec = Spec::load(&path).unwrap_or_else(|error| panic!("{FIXTURE}: {error}"));
    let design = design::design(&spec);
    (spec, design)
}

#[test]
fn design_rejects_both_laws_and_the_float_reference_confirms_neither_balances() {
    let (spec, design) = small_robot();
    let scenario = spec
        .scenarios
        .iter()
        .find(|s| s.name == "tilt_5deg")
        .expect("the fixture has tilt_5deg");
    // Noise-free sensors: the loop's own dynamics, not the noise, decide.
    let ideal = RunOptions {
        sensors: SensorOptions::ideal(),
        ..RunOptions::default()
    };
    for (kind, law) in [
        (ControllerKind::Backstepping, "backstepping"),
        (ControllerKind::SlidingMode, "sliding_mode"),
    ] {
        let name = format!("{law}.implemented.decay");
        let certificate = design
            .certificates
            .iter()
            .find(|c| c.name == name)
            .unwrap_or_else(|| panic!("design reports no {name}"));
        assert!(
            !certificate.holds,
            "{name} holds on the small robot: {}",
            certificate.detail
        );
        let entry = run_case(
            &spec,
            &design,
            ControllerSetup::nominal(kind),
            scenario,
            1,
            &ideal,
        )
        .expect("the case runs");
        let m = &entry.metrics;
        assert!(
            !entry.verdict.pass,
            "{law}: design says the implemented loop is unstable, but the float reference passes tilt_5deg: {m:?}"
        );
        // Not a near miss of a pass criterion: it falls, or it never settles within 1°.
        assert!(
            !m.upright || m.pitch_settling_time.is_none(),
            "{law}: {m:?}"
        );
        eprintln!(
            "{law}: {} ({}), upright {}, max |theta| {:.1} deg, settled {:?}",
            name,
            certificate.detail.chars().take(90).collect::<String>(),
            m.upright,
            m.max_abs_theta.to_degrees(),
            m.pitch_settling_time
        );
    }
}
