//! Tests of `linalg::lyap_continuous` and `linalg::lyap_discrete`.

use design::linalg::{LinalgError, MAX_KRONECKER_DIM, lyap_continuous, lyap_discrete};
use nalgebra::DMatrix;

fn m(rows: usize, cols: usize, data: &[f64]) -> DMatrix<f64> {
    DMatrix::from_row_slice(rows, cols, data)
}

struct Rng(u64);
impl Rng {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    }
}

#[test]
fn scalar_closed_forms() {
    // 2a x + q = 0 → x = −q/(2a);  a² x − x + q = 0 → x = q/(1 − a²)
    let l = lyap_continuous(&m(1, 1, &[-2.0]), &m(1, 1, &[3.0])).unwrap();
    assert!((l.x[(0, 0)] - 0.75).abs() < 1e-15);
    let l = lyap_discrete(&m(1, 1, &[0.5]), &m(1, 1, &[3.0])).unwrap();
    assert!((l.x[(0, 0)] - 4.0).abs() < 1e-14);
}

#[test]
fn damped_oscillator_gramian_closed_form() {
    // A = [[0, 1], [−k, −c]] (mass-spring-damper), Q = I.
    let (k, c) = (2.0_f64, 3.0_f64);
    let a = m(2, 2, &[0.0, 1.0, -k, -c]);
    let l = lyap_continuous(&a, &DMatrix::identity(2, 2)).unwrap();
    // Solving the 3 scalar equations of AᵀX + XA + I = 0 by hand:
    //   −2k x12 + 1 = 0                → x12 = 1/(2k)
    //   2 x12 − 2c x22 + 1 = 0         → x22 = (1 + 1/k)/(2c)
    //   x11 − c x12 − k x22 = 0        → x11 = c/(2k) + k(1 + 1/k)/(2c)
    let x12 = 1.0 / (2.0 * k);
    let x22 = (1.0 + 1.0 / k) / (2.0 * c);
    let x11 = c * x12 + k * x22;
    let exact = m(2, 2, &[x11, x12, x12, x22]);
    assert!((&l.x - exact).amax() < 1e-14, "{}", l.x);
    assert!(l.residual_relative < 1e-15);
}

#[test]
fn random_stable_systems_have_small_residual_and_pd_solution() {
    let mut rng = Rng(2024);
    for n in 1..=8 {
        let a0 = DMatrix::from_fn(n, n, |_, _| rng.next());
        // Shift to make it stable (continuous) / contractive (discrete).
        let shift = a0.norm() + 0.1;
        let ac = &a0 - DMatrix::identity(n, n) * shift;
        let ad = &a0 / (a0.norm() * 1.1);
        let q = DMatrix::identity(n, n);
        let lc = lyap_continuous(&ac, &q).unwrap();
        let ld = lyap_discrete(&ad, &q).unwrap();
        assert!(lc.residual_relative < 1e-13, "{}", lc.residual_relative);
        assert!(ld.residual_relative < 1e-13, "{}", ld.residual_relative);
        for x in [&lc.x, &ld.x] {
            assert_eq!(x, &x.transpose());
            assert!(
                x.clone().cholesky().is_some(),
                "solution must be positive definite"
            );
        }
        // Independent recomputation of the residuals.
        let rc = ac.transpose() * &lc.x + &lc.x * &ac + &q;
        let rd = ad.transpose() * &ld.x * &ad - &ld.x + &q;
        assert!(rc.amax() < 1e-11 * lc.x.amax().max(1.0));
        assert!(rd.amax() < 1e-11 * ld.x.amax().max(1.0));
    }
}

#[test]
fn unstable_but_nonsingular_case_is_solved() {
    // λ = {1, 2}: no λᵢ + λⱼ = 0, so a unique (indefinite) solution exists.
    let a = m(2, 2, &[1.0, 1.0, 0.0, 2.0]);
    let l = lyap_continuous(&a, &DMatrix::identity(2, 2)).unwrap();
    assert!(l.residual_relative < 1e-14);
    assert!(l.x[(0, 0)] < 0.0);
}

#[test]
fn singular_operators_are_errors() {
    // Robot open loop: eigenvalues ±8.58, 0, 0 → λᵢ + λⱼ = 0.
    let a = m(
        4,
        4,
        &[
            0.0, 1.0, 0.0, 0.0, 73.61502, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, -19.64601, 0.0, 0.0,
            0.0,
        ],
    );
    assert!(matches!(
        lyap_continuous(&a, &DMatrix::identity(4, 4)),
        Err(LinalgError::Singular { .. })
    ));
    // Discrete: eigenvalue 1 → λᵢλⱼ = 1.
    assert!(matches!(
        lyap_discrete(&m(2, 2, &[1.0, 1.0, 0.0, 0.5]), &DMatrix::identity(2, 2)),
        Err(LinalgError::Singular { .. })
    ));
}

#[test]
fn bad_inputs_are_errors() {
    let a = m(2, 2, &[-1.0, 0.0, 0.0, -2.0]);
    assert!(matches!(
        lyap_continuous(&a, &m(2, 2, &[1.0, 1.0, 0.0, 1.0])),
        Err(LinalgError::NotSymmetric { .. })
    ));
    assert!(matches!(
        lyap_continuous(&a, &DMatrix::identity(3, 3)),
        Err(LinalgError::DimensionMismatch { .. })
    ));
    assert!(matches!(
        lyap_discrete(&a, &m(2, 2, &[f64::NAN, 0.0, 0.0, 1.0])),
        Err(LinalgError::NonFinite { .. })
    ));
    let big = MAX_KRONECKER_DIM + 1;
    assert!(matches!(
        lyap_continuous(
            &(-DMatrix::<f64>::identity(big, big)),
            &DMatrix::identity(big, big)
        ),
        Err(LinalgError::TooLarge { .. })
    ));
}
