//! The integrator: fourth-order convergence on a smooth case, and the open-loop unstable
//! pole: with no torque a small lean grows like cosh(√a21·t), a21 = 73.6 1/s² being the
//! linearization's pitch stiffness.

mod common;

use verify::Plant;

/// The state after `duration` in `steps` RK4 steps from `start` with a constant input.
fn integrate(
    plant: &mut Plant,
    start: &[f64],
    input: &[f64],
    duration: f64,
    steps: usize,
) -> Vec<f64> {
    let mut state = start.to_vec();
    plant
        .integrate(&mut state, input, duration, steps)
        .expect("the plant evaluates");
    state
}

fn distance(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

#[test]
fn rk4_converges_with_order_four() {
    let (spec, _) = common::bundled();
    let mut plant = Plant::from_spec(spec).expect("compiles");
    let start = [0.2, -0.5, 0.1, 0.3, 0.0, 0.4];
    let input = [0.3, 0.1];
    let duration = 0.5;
    let reference = integrate(&mut plant, &start, &input, duration, 4096);
    let errors: Vec<f64> = [8, 16, 32, 64]
        .iter()
        .map(|&steps| {
            distance(
                &integrate(&mut plant, &start, &input, duration, steps),
                &reference,
            )
        })
        .collect();
    for pair in errors.windows(2) {
        let order = (pair[0] / pair[1]).log2();
        assert!(
            (3.7..4.3).contains(&order),
            "observed order {order} from {errors:?}"
        );
    }
    // At the simulator's 1 ms step the error over 0.5 s is far below anything measured.
    let fine = distance(
        &integrate(&mut plant, &start, &input, duration, 500),
        &reference,
    );
    assert!(fine < 1e-9, "{fine}");
}

#[test]
fn open_loop_lean_grows_with_the_unstable_pole() {
    let (spec, _) = common::bundled();
    let linear = spec.linearize_upright().expect("linearizes");
    let a21 = linear.a[1][0];
    assert!((a21 - 73.61502).abs() < 1e-4, "{a21}");
    let lambda = a21.sqrt();
    let mut plant = Plant::from_spec(spec).expect("compiles");
    let theta0 = 1e-6;
    let mut state = vec![0.0; spec.states.len()];
    state[0] = theta0;
    let input = vec![0.0; spec.inputs.len()];
    let dt = 0.01;
    for k in 1..=80 {
        plant
            .integrate(&mut state, &input, dt, 10)
            .expect("evaluates");
        let t = k as f64 * dt;
        let expected = theta0 * (lambda * t).cosh();
        let relative = (state[0] - expected).abs() / expected;
        // Still linear: θ stays below 1e-3 rad, where sin θ − θ is 1e-10 relative.
        assert!(relative < 1e-6, "t = {t}: {} vs {expected}", state[0]);
    }
    // The growth rate at the end is the pole itself: d ln θ / dt → √a21.
    let mut later = state.clone();
    plant
        .integrate(&mut later, &input, 0.01, 10)
        .expect("evaluates");
    let rate = (later[0] / state[0]).ln() / 0.01;
    assert!((rate - lambda).abs() < 1e-3 * lambda, "{rate} vs {lambda}");
    // With no torque the base moves the other way (a41 < 0, erratum 3).
    assert!(state[3] < 0.0, "x_dot = {}", state[3]);
}
