//! The unsaturated closed-loop identities the nonlinear checks rely on, at random states of
//! the bundled robot: `V̇2 = −k1·e1² − k2·e2²` for backstepping and `Ṡ = −k·sat(S)` for
//! sliding mode, both computed from the generic derivative formulas on the spec's own
//! expression of `θ̈` (not from the closed forms).

use std::sync::OnceLock;

use design::nonlinear::{PitchPlant, backstepping_point, sliding_point};
use model_spec::Spec;
use proptest::prelude::*;

type Setup = (
    PitchPlant,
    model_spec::spec::Backstepping,
    model_spec::spec::SlidingMode,
);

/// The bundled plant and gains, built once for all cases.
fn setup() -> Option<&'static Setup> {
    static SETUP: OnceLock<Option<Setup>> = OnceLock::new();
    SETUP
        .get_or_init(|| {
            let spec = Spec::bundled().ok()?;
            let plant = PitchPlant::from_spec(&spec).ok()?;
            Some((
                plant,
                spec.controllers.backstepping.clone()?,
                spec.controllers.sliding_mode.clone()?,
            ))
        })
        .as_ref()
}

#[test]
fn the_bundled_spec_sets_up() {
    assert!(setup().is_some());
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    #[test]
    fn unsaturated_backstepping_gives_the_closed_form(
        theta in -0.6..0.6f64,
        rate in -6.0..6.0f64,
        z1 in -0.2..0.2f64,
    ) {
        let Some((plant, gains, _)) = setup() else {
            return Err(TestCaseError::fail("setup failed"));
        };
        let point = backstepping_point(plant, gains, theta, rate, z1, false)
            .map_err(TestCaseError::fail)?;
        let closed = -gains.k1 * point.e1 * point.e1 - gains.k2 * point.e2 * point.e2;
        // The generic formula cancels terms of size |c1·z1·e1|, |e2·θ̈|, ...
        let scale = 1.0
            + (gains.c1 * z1 * point.e1).abs()
            + (point.e1 * rate).abs()
            + (point.e2 * (gains.k1 * rate)).abs()
            + (point.e2 * gains.c1 * point.e1).abs()
            + (point.e2 * (point.torque * 20.0 + 100.0)).abs();
        prop_assert!(
            (point.v2_dot - closed).abs() <= 1e-12 * scale,
            "V̇2 = {} vs −k1e1² − k2e2² = {closed}", point.v2_dot
        );
        prop_assert_eq!(point.torque, point.torque_demand);
    }

    #[test]
    fn unsaturated_sliding_mode_gives_the_closed_form(
        theta in -0.6..0.6f64,
        rate in -6.0..6.0f64,
    ) {
        let Some((plant, _, gains)) = setup() else {
            return Err(TestCaseError::fail("setup failed"));
        };
        let point = sliding_point(plant, gains, theta, rate, false)
            .map_err(TestCaseError::fail)?;
        let sat = point.s.clamp(-gains.sat_limit, gains.sat_limit);
        let closed = -gains.k * sat;
        let scale = 1.0 + rate.abs() + (gains.tau * (point.torque * 20.0 + 100.0)).abs();
        prop_assert!(
            (point.s_dot - closed).abs() <= 1e-12 * scale,
            "Ṡ = {} vs −k·sat(S) = {closed}", point.s_dot
        );
    }

    #[test]
    fn saturation_only_changes_the_torque_when_it_exceeds_the_limit(
        theta in -0.6..0.6f64,
        rate in -6.0..6.0f64,
        z1 in -0.2..0.2f64,
    ) {
        let Some((plant, gains, sliding)) = setup() else {
            return Err(TestCaseError::fail("setup failed"));
        };
        let [lo, hi] = plant.torque_range();
        let bs = backstepping_point(plant, gains, theta, rate, z1, true)
            .map_err(TestCaseError::fail)?;
        prop_assert_eq!(bs.torque, bs.torque_demand.clamp(lo, hi));
        let sm = sliding_point(plant, sliding, theta, rate, true)
            .map_err(TestCaseError::fail)?;
        prop_assert_eq!(sm.torque, sm.torque_demand.clamp(lo, hi));
        // θ̈ = f + g·C from the split agrees with the spec's expression.
        let split = plant.drift(theta, rate).map_err(TestCaseError::fail)?
            + plant.input_gain(theta, rate).map_err(TestCaseError::fail)? * sm.torque;
        let full = plant.accel(theta, rate, sm.torque).map_err(TestCaseError::fail)?;
        prop_assert!((split - full).abs() <= 1e-12 * (1.0 + full.abs() + split.abs()));
    }
}
