//! The 0.1° fixed-vs-float criterion is achievable: a float reference whose only change
//! is rounding its wheel torques to the firmware's torque LSB (2^-TORQUE_FRAC N·m) stays
//! within it on every scenario with the spec's noisy sensors. So a firmware that fails the
//! criterion differs from its reference by more than output quantization. With noise-free
//! sensors the same rounding shifts the quantizers' limit cycles and deviates several times
//! more (printed, not asserted: that is why the suite compares with noise).

mod common;

use model_spec::spec::Operation;
use verify::report::ControllerSetup;
use verify::{
    Controller, ControllerKind, FloatController, Plant, RunOptions, SensorReadings, WheelTorques,
    compare, run_scenario,
};

/// The float reference with its torques rounded to `lsb`.
struct Rounded {
    inner: FloatController,
    lsb: f64,
}

impl Controller for Rounded {
    fn name(&self) -> &str {
        "rounded"
    }
    fn reset(&mut self) {
        self.inner.reset();
    }
    fn step(&mut self, sensors: &SensorReadings, command: &Operation) -> WheelTorques {
        let torques = self.inner.step(sensors, command);
        let round = |t: f64| (t / self.lsb).round() * self.lsb;
        WheelTorques {
            left: round(torques.left),
            right: round(torques.right),
        }
    }
}

fn worst_deviation_deg(kind: ControllerKind, options: &RunOptions) -> (f64, String) {
    let (spec, design) = common::bundled();
    let lsb = 2f64.powi(-generated::balancer::TORQUE_FRAC);
    let mut worst = (0.0f64, String::new());
    for scenario in &spec.scenarios {
        let mut plant = Plant::from_spec(spec).expect("plant");
        let build = || {
            ControllerSetup::nominal(kind)
                .build(spec, design)
                .expect("builds")
        };
        let mut float = build();
        let reference =
            run_scenario(spec, &mut plant, &mut float, scenario, 1, options).expect("runs");
        let mut rounded = Rounded {
            inner: build(),
            lsb,
        };
        let run = run_scenario(spec, &mut plant, &mut rounded, scenario, 1, options).expect("runs");
        let deviation = compare(&reference, &run).max_dtheta.to_degrees();
        if deviation > worst.0 {
            worst = (deviation, scenario.name.clone());
        }
    }
    worst
}

#[test]
fn torque_rounding_alone_stays_within_the_criterion() {
    let (spec, _) = common::bundled();
    let criterion = spec
        .scenarios
        .iter()
        .map(|s| s.pass.max_theta_deviation.to_degrees())
        .fold(f64::INFINITY, f64::min);
    for kind in ControllerKind::PAPER {
        let (noisy, at) = worst_deviation_deg(kind, &RunOptions::default());
        let (ideal, ideal_at) = worst_deviation_deg(kind, &common::ideal());
        println!(
            "{kind}: torque rounding alone deviates {noisy:.4}° ({at}) with noisy sensors, {ideal:.4}° ({ideal_at}) with ideal ones"
        );
        assert!(
            noisy < criterion,
            "{kind}: {noisy}° on {at} >= {criterion}°"
        );
    }
}
