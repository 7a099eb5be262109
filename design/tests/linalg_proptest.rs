//! Property tests: random systems through the Riccati, pole-placement, Lyapunov and
//! discretisation routines.

use design::linalg::{
    Complex, LinalgError, ackermann, care, controllability, dare, eigenvalues, expm,
    lyap_continuous, match_poles, zoh,
};
use nalgebra::DMatrix;
use proptest::prelude::*;

fn matrix(rows: usize, cols: usize, scale: f64) -> impl Strategy<Value = DMatrix<f64>> {
    prop::collection::vec(-1.0..1.0_f64, rows * cols)
        .prop_map(move |v| DMatrix::from_vec(rows, cols, v) * scale)
}

fn system() -> impl Strategy<Value = (DMatrix<f64>, DMatrix<f64>)> {
    (1usize..=5, 1usize..=2).prop_flat_map(|(n, m)| (matrix(n, n, 2.0), matrix(n, m, 1.0)))
}

/// A conjugate-closed set of `n` stable poles, pairwise at least 0.5 apart: slot `i` has real
/// part in `−(1 + i) ± 0.25`, and a complex pair shares one slot.
fn poles(n: usize) -> impl Strategy<Value = Vec<Complex<f64>>> {
    prop::collection::vec((-0.25..0.25_f64, 0.5..2.5_f64, any::<bool>()), n).prop_map(move |raw| {
        let mut out = Vec::with_capacity(n);
        for (slot, (jitter, im, complex)) in raw.into_iter().enumerate() {
            if out.len() == n {
                break;
            }
            let re = -(1.0 + slot as f64) + jitter;
            if complex && out.len() + 2 <= n {
                out.push(Complex::new(re, im));
                out.push(Complex::new(re, -im));
            } else {
                out.push(Complex::new(re, 0.0));
            }
        }
        out
    })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn care_and_dare_solve_random_controllable_systems((a, b) in system()) {
        let n = a.nrows();
        let ctrb = controllability(&a, &b).unwrap();
        prop_assume!(ctrb.is_full_rank() && ctrb.condition_number < 1e6);
        let q = DMatrix::identity(n, n);
        let r = DMatrix::identity(b.ncols(), b.ncols());
        let c = care(&a, &b, &q, &r).unwrap();
        prop_assert!(c.residual_relative <= 1e-10, "care residual {}", c.residual_relative);
        prop_assert!(c.closed_loop_poles.iter().all(|z| z.re < 0.0));
        let (ad, bd) = zoh(&a, &b, 0.05).unwrap();
        let d = dare(&ad, &bd, &q, &r).unwrap();
        prop_assert!(d.residual_relative <= 1e-10, "dare residual {}", d.residual_relative);
        prop_assert!(d.closed_loop_poles.iter().all(|z| z.norm() < 1.0));
    }

    #[test]
    fn ackermann_places_random_poles(
        (a, b, p) in (1usize..=4).prop_flat_map(|n| (matrix(n, n, 2.0), matrix(n, 1, 1.0), poles(n)))
    ) {
        // Well-conditioned instances must succeed and be verified independently.
        let ctrb = controllability(&a, &b).unwrap();
        prop_assume!(ctrb.is_full_rank() && ctrb.condition_number < 1e3);
        let pp = ackermann(&a, &b, &p).unwrap();
        let e = eigenvalues(&(&a - &b * &pp.k)).unwrap();
        let scale = p.iter().map(|z| z.norm()).fold(1.0, f64::max);
        prop_assert!(match_poles(&e, &p) <= 1e-6 * scale, "{:?} vs {:?}", e, p);
    }

    #[test]
    fn ackermann_never_returns_unverified_poles(
        (a, b, p) in (1usize..=6).prop_flat_map(|n| (matrix(n, n, 2.0), matrix(n, 1, 1.0), poles(n)))
    ) {
        // Any instance, however ill-conditioned: a gain is returned only if it is verified.
        match ackermann(&a, &b, &p) {
            Ok(pp) => {
                let e = eigenvalues(&(&a - &b * &pp.k)).unwrap();
                let scale = p.iter().map(|z| z.norm()).fold(1.0, f64::max);
                prop_assert!(match_poles(&e, &p) <= 1e-6 * scale);
            }
            Err(e) => prop_assert!(
                matches!(
                    e,
                    LinalgError::PolePlacementInaccurate { .. }
                        | LinalgError::UncontrollablePair { .. }
                        | LinalgError::Singular { .. }
                ),
                "{e}"
            ),
        }
    }

    #[test]
    fn lyapunov_of_random_stable_matrix((a, _) in system()) {
        let n = a.nrows();
        let shift = a.norm() + 0.1;
        let stable = &a - DMatrix::identity(n, n) * shift;
        let l = lyap_continuous(&stable, &DMatrix::identity(n, n)).unwrap();
        prop_assert!(l.residual_relative <= 1e-13);
        prop_assert!(l.x.clone().cholesky().is_some());
    }

    #[test]
    fn expm_inverse_and_semigroup((a, _) in system()) {
        let n = a.nrows();
        let e = expm(&a).unwrap();
        let e_neg = expm(&(-&a)).unwrap();
        let e_half = expm(&(&a * 0.5)).unwrap();
        let ident = DMatrix::<f64>::identity(n, n);
        let scale = e.norm() * e_neg.norm();
        prop_assert!((&e * &e_neg - &ident).amax() <= 1e-12 * scale);
        prop_assert!((&e_half * &e_half - &e).amax() <= 1e-12 * e.norm().max(1.0));
    }
}

/// Entries that stress validation and overflow paths.
fn nasty() -> impl Strategy<Value = f64> {
    prop_oneof![
        4 => -3.0..3.0_f64,
        1 => Just(0.0),
        1 => Just(1e300),
        1 => Just(-1e-300),
        1 => Just(1e150),
        1 => Just(f64::NAN),
        1 => Just(f64::INFINITY),
    ]
}

fn nasty_matrix(rows: usize, cols: usize) -> impl Strategy<Value = DMatrix<f64>> {
    prop::collection::vec(nasty(), rows * cols).prop_map(move |v| DMatrix::from_vec(rows, cols, v))
}

fn all_finite(m: &DMatrix<f64>) -> bool {
    m.iter().all(|v| v.is_finite())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    /// Arbitrary (often invalid) input never panics, and every `Ok` carries finite numbers.
    #[test]
    fn hostile_input_gives_errors_not_panics(
        (a, b, q, r, ts) in (0usize..=4, 0usize..=2).prop_flat_map(|(n, m)| (
            nasty_matrix(n, n),
            nasty_matrix(n, m),
            nasty_matrix(n, n),
            nasty_matrix(m, m),
            nasty(),
        ))
    ) {
        let n = a.nrows();
        if let Ok(e) = eigenvalues(&a) {
            prop_assert!(e.iter().all(|z| z.re.is_finite() && z.im.is_finite()));
        }
        if let Ok(e) = expm(&a) {
            prop_assert!(all_finite(&e));
        }
        if let Ok((ad, bd)) = zoh(&a, &b, ts) {
            prop_assert!(all_finite(&ad) && all_finite(&bd));
        }
        if let Ok(c) = controllability(&a, &b) {
            prop_assert!(c.rank <= n);
        }
        let q_sym = (&q + q.transpose()) * 0.5;
        let r_sym = (&r + r.transpose()) * 0.5;
        if let Ok(l) = lyap_continuous(&a, &q_sym) {
            prop_assert!(all_finite(&l.x));
        }
        if let Ok(ric) = care(&a, &b, &q_sym, &r_sym) {
            prop_assert!(all_finite(&ric.x) && ric.residual_relative <= 1e-10);
        }
        if let Ok(ric) = dare(&a, &b, &q_sym, &r_sym) {
            prop_assert!(all_finite(&ric.x) && ric.residual_relative <= 1e-10);
        }
        let poles: Vec<Complex<f64>> = (0..n).map(|i| Complex::new(-1.0 - i as f64, 0.0)).collect();
        if b.ncols() == 1
            && let Ok(pp) = ackermann(&a, &b, &poles)
        {
            prop_assert!(all_finite(&pp.k) && pp.max_pole_error.is_finite());
        }
    }
}
