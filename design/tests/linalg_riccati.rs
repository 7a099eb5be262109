//! Tests of the Riccati solvers, LQR and the steady-state Kalman filter against closed forms
//! and independent computations.

use design::linalg::{
    Complex, LinalgError, care, dare, dlqr, eigenvalues, kalman_steady, lqr, match_poles,
};
use nalgebra::DMatrix;

fn m(rows: usize, cols: usize, data: &[f64]) -> DMatrix<f64> {
    DMatrix::from_row_slice(rows, cols, data)
}

fn s(v: f64) -> DMatrix<f64> {
    m(1, 1, &[v])
}

struct Rng(u64);
impl Rng {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    }
    fn matrix(&mut self, r: usize, c: usize) -> DMatrix<f64> {
        DMatrix::from_fn(r, c, |_, _| self.next())
    }
}

/// Scalar DARE closed form: b²x² − (a²r − r + qb²)x − qr = 0, positive root.
fn scalar_dare(a: f64, b: f64, q: f64, r: f64) -> f64 {
    let beta = a * a * r - r + q * b * b;
    (beta + (beta * beta + 4.0 * b * b * q * r).sqrt()) / (2.0 * b * b)
}

#[test]
fn scalar_care_closed_form() {
    for (a, b, q, r) in [
        (1.0, 1.0, 1.0, 1.0),
        (-2.0, 0.5, 3.0, 0.1),
        (5.0, 2.0, 0.0, 1.0),
        (0.0, 1.0, 4.0, 2.0),
    ] {
        let ric = care(&s(a), &s(b), &s(q), &s(r)).unwrap();
        let exact = r * (a + (a * a + b * b * q / r).sqrt()) / (b * b);
        assert!(
            (ric.x[(0, 0)] - exact).abs() <= 1e-13 * exact.abs().max(1.0),
            "{a} {b} {q} {r}"
        );
        assert!(ric.residual_relative <= 1e-14);
        // K = b x / r and the closed loop a − bK = −sqrt(a² + b²q/r)
        let k = b * exact / r;
        assert!((ric.gain[(0, 0)] - k).abs() <= 1e-13 * k.abs().max(1.0));
        assert!(ric.closed_loop_poles[0].re < 0.0);
    }
}

#[test]
fn double_integrator_lqr_is_one_sqrt3() {
    let a = m(2, 2, &[0.0, 1.0, 0.0, 0.0]);
    let b = m(2, 1, &[0.0, 1.0]);
    let (k, x) = lqr(&a, &b, &DMatrix::identity(2, 2), &s(1.0)).unwrap();
    let r3 = 3.0_f64.sqrt();
    assert!((k[(0, 0)] - 1.0).abs() < 1e-13, "{k}");
    assert!((k[(0, 1)] - r3).abs() < 1e-13, "{k}");
    let x_exact = m(2, 2, &[r3, 1.0, 1.0, r3]);
    assert!((&x - x_exact).amax() < 1e-13, "{x}");
}

#[test]
fn scalar_dare_closed_form() {
    for (a, b, q, r) in [
        (1.0, 1.0, 1.0, 1.0),
        (1.2, 0.3, 2.0, 0.5),
        (0.5, 1.0, 0.0, 1.0),
        (-3.0, 2.0, 1.0, 10.0),
        (0.0, 1.0, 1.0, 1.0),
    ] {
        let ric = dare(&s(a), &s(b), &s(q), &s(r)).unwrap();
        let exact = scalar_dare(a, b, q, r);
        assert!(
            (ric.x[(0, 0)] - exact).abs() <= 1e-13 * exact.abs().max(1.0),
            "{a} {b} {q} {r}: {} vs {exact}",
            ric.x[(0, 0)]
        );
        assert!(ric.residual_relative <= 1e-14);
        assert!(ric.closed_loop_poles[0].norm() < 1.0);
    }
}

/// Riccati difference equation iterated to its fixed point: an independent (slow) DARE solver.
fn value_iteration(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
) -> DMatrix<f64> {
    let mut x = q.clone();
    for _ in 0..20_000 {
        let s = r + b.transpose() * &x * b;
        let k = s.lu().solve(&(b.transpose() * &x * a)).unwrap();
        let next = a.transpose() * &x * a - a.transpose() * &x * b * k + q;
        let next = (&next + next.transpose()) * 0.5;
        if (&next - &x).norm() <= 1e-15 * next.norm() {
            return next;
        }
        x = next;
    }
    x
}

#[test]
fn random_4x4_dare_residual_and_independent_check() {
    let mut rng = Rng(0x5eed);
    for trial in 0..10 {
        let a = rng.matrix(4, 4) * 1.5;
        let b = rng.matrix(4, 2);
        let q = DMatrix::identity(4, 4);
        let r = DMatrix::identity(2, 2);
        let ric = dare(&a, &b, &q, &r).unwrap();
        assert!(
            ric.residual_relative <= 1e-9,
            "trial {trial}: {}",
            ric.residual_relative
        );
        let rho = ric
            .closed_loop_poles
            .iter()
            .map(|z| z.norm())
            .fold(0.0, f64::max);
        assert!(rho < 1.0);
        let x_vi = value_iteration(&a, &b, &q, &r);
        let rel = (&ric.x - &x_vi).norm() / x_vi.norm();
        assert!(
            rel < 1e-9,
            "trial {trial}: rel diff to value iteration {rel}"
        );
        assert_eq!(ric.x, ric.x.transpose());
        let (k, x) = dlqr(&a, &b, &q, &r).unwrap();
        assert_eq!(k, ric.gain);
        assert_eq!(x, ric.x);
    }
}

#[test]
fn random_care_matches_hamiltonian_stable_eigenvalues() {
    // Independent check: the LQR closed-loop poles are the stable eigenvalues of the
    // Hamiltonian [[A, −BR⁻¹Bᵀ], [−Q, −Aᵀ]] (computed here by plain QR, not the sign function).
    let mut rng = Rng(77);
    for n in 2..=6 {
        let a = rng.matrix(n, n) * 2.0;
        let b = rng.matrix(n, 1 + n % 2);
        let q = {
            let c = rng.matrix(n, n);
            c.transpose() * c + DMatrix::identity(n, n) * 0.1
        };
        let r = DMatrix::identity(b.ncols(), b.ncols()) * 0.5;
        let ric = care(&a, &b, &q, &r).unwrap();
        assert!(
            ric.residual_relative <= 1e-12,
            "n={n}: {}",
            ric.residual_relative
        );
        let g = &b * r.clone().try_inverse().unwrap() * b.transpose();
        let mut h = DMatrix::zeros(2 * n, 2 * n);
        h.view_mut((0, 0), (n, n)).copy_from(&a);
        h.view_mut((0, n), (n, n)).copy_from(&(-&g));
        h.view_mut((n, 0), (n, n)).copy_from(&(-&q));
        h.view_mut((n, n), (n, n)).copy_from(&(-a.transpose()));
        let stable: Vec<Complex<f64>> = eigenvalues(&h)
            .unwrap()
            .into_iter()
            .filter(|z| z.re < 0.0)
            .collect();
        assert_eq!(stable.len(), n);
        let d = match_poles(&ric.closed_loop_poles, &stable);
        assert!(d < 1e-8, "n={n}: {d}");
        // X ⪰ 0 for Q ≻ 0
        assert!(ric.x.clone().cholesky().is_some());
    }
}

#[test]
fn unstabilizable_pairs_are_errors() {
    // Unstable mode (eigenvalue 1) that the input cannot reach.
    let a = m(2, 2, &[1.0, 0.0, 0.0, -1.0]);
    let b = m(2, 1, &[0.0, 1.0]);
    let q = DMatrix::identity(2, 2);
    let r = s(1.0);
    let e = care(&a, &b, &q, &r).unwrap_err();
    assert!(
        matches!(
            e,
            LinalgError::NoStabilizingSolution { .. } | LinalgError::NotConverged { .. }
        ),
        "{e}"
    );
    let ad = m(2, 2, &[1.5, 0.0, 0.0, 0.5]);
    let e = dare(&ad, &b, &q, &r).unwrap_err();
    assert!(
        matches!(
            e,
            LinalgError::NoStabilizingSolution { .. } | LinalgError::NotConverged { .. }
        ),
        "{e}"
    );
}

#[test]
fn invalid_weights_are_errors() {
    let a = m(2, 2, &[0.0, 1.0, 0.0, 0.0]);
    let b = m(2, 1, &[0.0, 1.0]);
    let q = DMatrix::identity(2, 2);
    assert!(matches!(
        care(&a, &b, &q, &s(0.0)),
        Err(LinalgError::NotPositiveDefinite { .. })
    ));
    assert!(matches!(
        dare(&a, &b, &q, &s(-1.0)),
        Err(LinalgError::NotPositiveDefinite { .. })
    ));
    assert!(matches!(
        lqr(&a, &b, &m(2, 2, &[1.0, 0.0, 0.0, -1.0]), &s(1.0)),
        Err(LinalgError::NotPositiveSemidefinite { .. })
    ));
    assert!(matches!(
        care(&a, &b, &m(2, 2, &[1.0, 2.0, 0.0, 1.0]), &s(1.0)),
        Err(LinalgError::NotSymmetric { .. })
    ));
    assert!(matches!(
        dare(&a, &b, &q, &DMatrix::identity(2, 2)),
        Err(LinalgError::DimensionMismatch { .. })
    ));
    assert!(matches!(
        dlqr(&a, &m(2, 1, &[0.0, f64::NAN]), &q, &s(1.0)),
        Err(LinalgError::NonFinite { .. })
    ));
}

#[test]
fn scalar_kalman_closed_form() {
    for (a, c, q, r) in [
        (0.9, 1.0, 0.1, 0.5),
        (1.0, 2.0, 1.0, 1.0),
        (1.3, 0.5, 0.2, 0.05),
    ] {
        let kf = kalman_steady(&s(a), &s(c), &s(q), &s(r)).unwrap();
        let p = scalar_dare(a, c, q, r); // the dual DARE is the same scalar equation
        let l = p * c / (c * c * p + r);
        let p_post = p * r / (c * c * p + r);
        assert!((kf.p_prior[(0, 0)] - p).abs() < 1e-13 * p);
        assert!((kf.gain[(0, 0)] - l).abs() < 1e-13 * l);
        assert!((kf.p_posterior[(0, 0)] - p_post).abs() < 1e-13 * p_post);
        // steady state: P⁻ = a² P⁺ + q
        assert!((a * a * p_post + q - p).abs() < 1e-13 * p);
        assert!(kf.residual <= 1e-14);
        assert!(kf.error_poles[0].norm() < 1.0);
    }
}

#[test]
fn kalman_covariances_are_consistent_in_2d() {
    // Position/velocity model, position measured.
    let ts = 0.01;
    let a = m(2, 2, &[1.0, ts, 0.0, 1.0]);
    let c = m(1, 2, &[1.0, 0.0]);
    let q = m(2, 2, &[1e-6, 0.0, 0.0, 1e-4]);
    let r = s(1e-3);
    let kf = kalman_steady(&a, &c, &q, &r).unwrap();
    assert_eq!(kf.gain.shape(), (2, 1));
    // P⁻ = A P⁺ Aᵀ + Q and P⁺ = (I − LC) P⁻
    let pred = &a * &kf.p_posterior * a.transpose() + &q;
    assert!((&pred - &kf.p_prior).amax() < 1e-12 * kf.p_prior.amax());
    let upd = (DMatrix::identity(2, 2) - &kf.gain * &c) * &kf.p_prior;
    assert!((&upd - &kf.p_posterior).amax() < 1e-12 * kf.p_prior.amax());
    assert!(kf.error_poles.iter().all(|z| z.norm() < 1.0));
    // Undetectable: unstable mode invisible to C.
    let a_bad = m(2, 2, &[1.1, 0.0, 0.0, 0.5]);
    let c_bad = m(1, 2, &[0.0, 1.0]);
    assert!(kalman_steady(&a_bad, &c_bad, &DMatrix::identity(2, 2), &s(1.0)).is_err());
}
