//! The balancing robot's linearised model: pole placement, the paper's published gain,
//! discretisation and discrete LQR. Run with `--nocapture` to see the numbers.

use design::linalg::{
    Complex, ackermann, controllability, dare, dlqr, eigenvalues, lqr, match_poles, zoh,
};
use nalgebra::DMatrix;

/// Continuous model, states (θ, θ̇, x, ẋ).
fn robot() -> (DMatrix<f64>, DMatrix<f64>) {
    let a = DMatrix::from_row_slice(
        4,
        4,
        &[
            0.0, 1.0, 0.0, 0.0, 73.61502, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, -19.64601, 0.0, 0.0,
            0.0,
        ],
    );
    let b = DMatrix::from_row_slice(4, 1, &[0.0, -16.99083, 0.0, 6.32014]);
    (a, b)
}

fn requested() -> [Complex<f64>; 4] {
    [
        Complex::new(-4.0, 2.0),
        Complex::new(-4.0, -2.0),
        Complex::new(-1.0, 1.0),
        Complex::new(-1.0, -1.0),
    ]
}

#[test]
fn ackermann_places_the_requested_poles() {
    let (a, b) = robot();
    let info = controllability(&a, &b).unwrap();
    assert!(info.is_full_rank());
    let pp = ackermann(&a, &b, &requested()).unwrap();
    println!(
        "controllability condition number: {:.4e}",
        info.condition_number
    );
    println!("Ackermann K = {:?}", pp.k.as_slice());
    println!("achieved poles = {:?}", pp.achieved_poles);
    println!("max pole error = {:e}", pp.max_pole_error);
    // Independent recomputation of the closed-loop spectrum.
    let closed = &a - &b * &pp.k;
    let eig = eigenvalues(&closed).unwrap();
    assert!(match_poles(&eig, &requested()) < 1e-6);
    assert!(pp.max_pole_error < 1e-6);
    // Closed-loop characteristic polynomial check: φ(s) = (s² + 8s + 20)(s² + 2s + 2)
    // = s⁴ + 10s³ + 38s² + 56s + 40; compare trace and determinant of A − BK.
    assert!((closed.trace() + 10.0).abs() < 1e-9);
    assert!((closed.determinant() - 40.0).abs() < 1e-8);
}

#[test]
fn published_gain_does_not_place_those_poles() {
    let (a, b) = robot();
    let k_opt = DMatrix::from_row_slice(1, 4, &[-8.4209, -1.1898, -0.4371, -0.6119]);
    let achieved = eigenvalues(&(&a - &b * &k_opt)).unwrap();
    let d = match_poles(&achieved, &requested());
    println!("Kopt achieved poles = {achieved:?}");
    println!("Kopt distance to requested poles = {d}");
    assert!(
        d > 0.1,
        "the published gain unexpectedly places the poles: {achieved:?}"
    );
}

#[test]
fn discretised_robot_dare_and_lqr() {
    let (a, b) = robot();
    let ts = 0.01;
    let (ad, bd) = zoh(&a, &b, ts).unwrap();
    let q = DMatrix::identity(4, 4);
    let r = DMatrix::identity(1, 1);
    let ric = dare(&ad, &bd, &q, &r).unwrap();
    println!(
        "robot DARE (Ts = {ts}): residual {:e}, {} doublings, {} refinements, K = {:?}",
        ric.residual_relative,
        ric.iterations,
        ric.refinement_steps,
        ric.gain.as_slice()
    );
    assert!(ric.residual_relative <= 1e-9);
    assert!(ric.closed_loop_poles.iter().all(|z| z.norm() < 1.0));
    let (kd, _) = dlqr(&ad, &bd, &q, &r).unwrap();
    assert!(kd.iter().all(|v| v.is_finite()));
    let (kc, _) = lqr(&a, &b, &q, &r).unwrap();
    println!(
        "robot continuous LQR (Q = I, R = 1): K = {:?}",
        kc.as_slice()
    );
    // The cart position x does not enter the dynamics (zero column of A), so the (x, x) entry
    // of the CARE reads (BᵀX)ₓ²/r = qₓₓ: the position gain is exactly ±√(q/r) = ±1.
    assert!((kc[(0, 2)].abs() - 1.0).abs() < 1e-12, "{kc}");
    // As Ts → 0, dlqr(Ad, Bd, Q·Ts, R·Ts) → lqr(A, B, Q, R) with first-order convergence.
    let gap = |ts: f64| {
        let (ad, bd) = zoh(&a, &b, ts).unwrap();
        let (kd, _) = dlqr(&ad, &bd, &(&q * ts), &(&r * ts)).unwrap();
        (&kd - &kc).norm() / kc.norm()
    };
    let (g1, g2) = (gap(1e-2), gap(1e-3));
    println!("‖K_d(Q·Ts, R·Ts) − K_c‖/‖K_c‖: Ts=1e-2 → {g1:e}, Ts=1e-3 → {g2:e}");
    assert!(g2 < 0.02 && g2 < 0.2 * g1, "{g1} {g2}");
}
