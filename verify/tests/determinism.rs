//! A run is a function of its seed: the same seed reproduces it bit for bit, another seed
//! draws other biases and noise.

mod common;

use verify::report::ControllerSetup;
use verify::{ControllerKind, Plant, RunOptions, compare, run_scenario};

#[test]
fn same_seed_same_run_other_seed_other_run() {
    let (spec, design) = common::bundled();
    let scenario = common::scenario("push_while_standing");
    let options = RunOptions::default();
    let mut plant = Plant::from_spec(spec).expect("plant");
    let mut controller = ControllerSetup::nominal(ControllerKind::SlidingMode)
        .build(spec, design)
        .expect("controller");
    let first =
        run_scenario(spec, &mut plant, &mut controller, scenario, 42, &options).expect("runs");
    // The same controller and plant objects, reused: reset makes them fresh.
    let again =
        run_scenario(spec, &mut plant, &mut controller, scenario, 42, &options).expect("runs");
    assert_eq!(first, again);
    let same = compare(&first, &again);
    assert_eq!(
        (same.max_dtheta, same.max_dx, same.max_dtorque),
        (0.0, 0.0, 0.0)
    );
    assert!(same.same_length && same.within(&scenario.pass));

    let other =
        run_scenario(spec, &mut plant, &mut controller, scenario, 43, &options).expect("runs");
    assert_ne!(first.biases, other.biases);
    let different = compare(&first, &other);
    assert!(different.max_dtheta > 0.0 && different.max_dtorque > 0.0);
    assert_eq!(different.samples, first.series.len());

    // Ideal sensors draw nothing: every seed gives the same run.
    let ideal = common::ideal();
    let a = run_scenario(spec, &mut plant, &mut controller, scenario, 1, &ideal).expect("runs");
    let b = run_scenario(spec, &mut plant, &mut controller, scenario, 2, &ideal).expect("runs");
    assert_eq!(a.series, b.series);
}

#[test]
fn matrix_is_deterministic_in_parallel() {
    let (spec, design) = common::bundled();
    let setups = [ControllerSetup::nominal(ControllerKind::Pid)];
    let options = RunOptions::default();
    let first = verify::report::run_matrix(spec, design, &setups, &[5, 6], &options);
    let second = verify::report::run_matrix(spec, design, &setups, &[5, 6], &options);
    assert_eq!(first.len(), 2 * spec.scenarios.len());
    assert_eq!(first, second);
}
