//! The metrics on synthetic time series, where the answers are known.

use model_spec::Spec;
use model_spec::spec::Scenario;
use verify::metrics::{compare, judge, metrics};
use verify::{Run, Termination, TimeSeries};

fn scenario(name: &str) -> Scenario {
    let spec = Spec::bundled().expect("validates");
    spec.scenarios
        .into_iter()
        .find(|s| s.name == name)
        .expect("the scenario exists")
}

/// A run sampled every 10 ms from `theta(t)`, `x(t)` and the wheel torques.
fn synthetic(
    duration: f64,
    theta: impl Fn(f64) -> f64,
    x: impl Fn(f64) -> f64,
    torque: impl Fn(f64) -> f64,
) -> Run {
    let ts = 0.01;
    let n = (duration / ts).round() as usize;
    let mut series = TimeSeries::default();
    for k in 0..=n {
        let t = k as f64 * ts;
        series.t.push(t);
        series.theta.push(theta(t));
        series.theta_dot.push(0.0);
        series.x.push(x(t));
        series.x_dot.push(0.0);
        series.delta.push(0.0);
        series.delta_dot.push(0.0);
        series.cl.push(torque(t));
        series.cr.push(torque(t));
        series.saturated.push(torque(t).abs() >= 2.5);
        series.theta_hat.push(f64::NAN);
        series.x_hat.push(f64::NAN);
        series.theta_ref.push(f64::NAN);
        series.position_torque.push(f64::NAN);
    }
    Run {
        scenario: "synthetic".into(),
        controller: "synthetic".into(),
        seed: 0,
        ts,
        biases: Default::default(),
        termination: Termination::Completed,
        series,
    }
}

#[test]
fn pitch_settling_overshoot_torque_and_saturation() {
    let tilt = scenario("tilt_5deg");
    let five = 5f64.to_radians();
    // Linear decay to −2° at 1 s, then back to 0 at 2 s; saturated over the first 0.5 s.
    let theta = |t: f64| {
        if t < 1.0 {
            five - t * (five + 2f64.to_radians())
        } else if t < 2.0 {
            -2f64.to_radians() * (2.0 - t)
        } else {
            0.0
        }
    };
    let run = synthetic(
        tilt.duration,
        theta,
        |_| 0.0,
        |t| if t < 0.5 { 2.5 } else { 0.1 },
    );
    let m = metrics(&run, &tilt, 2);
    // |θ| ≤ 1° from 1.5 s on (on the way back from −2°).
    let settle = m.pitch_settling_time.expect("settles");
    assert!((settle - 1.5).abs() < 0.011, "{settle}");
    let overshoot = m.pitch_overshoot.expect("starts outside the band");
    assert!((overshoot - 2f64.to_radians()).abs() < 1e-3, "{overshoot}");
    assert!((m.max_abs_theta - five).abs() < 1e-12);
    assert_eq!(m.peak_wheel_torque, 2.5);
    assert_eq!(m.peak_total_torque, 5.0);
    assert!(
        (m.saturation_time - 0.5).abs() < 1e-9,
        "{}",
        m.saturation_time
    );
    assert!(m.upright && m.completed);
    assert_eq!(m.final_position_error, Some(0.0));
    let verdict = judge(&m, &tilt.pass, &run.termination);
    assert!(verdict.pass, "{:?}", verdict.failures);
}

#[test]
fn position_metrics_and_failures() {
    // The spec's scenario with a 5 cm position band (the numbers below are built for it).
    let mut goto = scenario("goto_3m").clone();
    goto.pass.final_position_error = Some(0.05);
    // Reaches 3.2 m at 5 s, back to 3.03 m at 8 s; within 5 cm of 3 m from 5 + 0.15·3/0.17 s.
    let x = |t: f64| {
        if t < 5.0 {
            3.2 * t / 5.0
        } else if t < 8.0 {
            3.2 - 0.17 * (t - 5.0) / 3.0
        } else {
            3.03
        }
    };
    let run = synthetic(goto.duration, |_| 0.0, x, |_| 0.0);
    let m = metrics(&run, &goto, 2);
    assert_eq!(m.position_reference, Some(3.0));
    let settle = m.position_settling_time.expect("settles");
    assert!((settle - (5.0 + 0.45 / 0.17)).abs() < 0.011, "{settle}");
    assert!((m.position_overshoot.expect("travels") - 0.2).abs() < 1e-9);
    assert!((m.final_position_error.expect("completed") - 0.03).abs() < 1e-9);
    assert!(judge(&m, &goto.pass, &run.termination).pass);

    let short = synthetic(goto.duration, |_| 0.0, |t| 2.9 * t / 15.0, |_| 0.0);
    let verdict = judge(&metrics(&short, &goto, 2), &goto.pass, &short.termination);
    assert!(!verdict.pass);
    assert!(
        verdict
            .failures
            .iter()
            .any(|f| f.contains("final position error")),
        "{:?}",
        verdict.failures
    );

    let mut fallen = synthetic(2.0, |t| t, |_| 0.0, |_| 0.0);
    fallen.termination = Termination::Fallen { t: 2.0 };
    let m = metrics(&fallen, &goto, 2);
    assert!(!m.upright && m.pitch_settling_time.is_none());
    let verdict = judge(&m, &goto.pass, &fallen.termination);
    assert!(
        verdict.failures.iter().any(|f| f.contains("fell")),
        "{:?}",
        verdict.failures
    );
}

#[test]
fn free_motion_has_no_position_reference() {
    let motion = scenario("forward_backward");
    let run = synthetic(motion.duration, |_| 0.0, |t| t, |_| 0.0);
    let m = metrics(&run, &motion, 2);
    assert_eq!(m.position_reference, None);
    assert_eq!(m.final_position_error, None);
}

#[test]
fn comparison_reports_the_largest_differences() {
    let a = synthetic(1.0, |t| t, |t| 2.0 * t, |_| 1.0);
    let b = synthetic(
        1.0,
        |t| t + 0.001 * t,
        |t| 2.0 * t - 0.01,
        |t| 1.0 + 0.5 * t,
    );
    let c = compare(&a, &b);
    assert!(c.same_length);
    assert!((c.max_dtheta - 0.001).abs() < 1e-12);
    assert!((c.max_dx - 0.01).abs() < 1e-12);
    assert!((c.max_dtorque - 0.5).abs() < 1e-12);
    let tilt = scenario("tilt_5deg");
    assert!(c.within(&tilt.pass), "0.057 deg < 0.1 deg");
    let shorter = synthetic(0.5, |t| t, |t| 2.0 * t, |_| 1.0);
    let c = compare(&a, &shorter);
    assert!(!c.same_length && !c.within(&tilt.pass));
    assert_eq!(c.samples, shorter.series.len());
}
