//! Tests of `linalg::expm` and `linalg::zoh` against closed forms.

use design::linalg::{LinalgError, expm, zoh};
use nalgebra::DMatrix;

fn m(rows: usize, cols: usize, data: &[f64]) -> DMatrix<f64> {
    DMatrix::from_row_slice(rows, cols, data)
}

fn max_abs_diff(a: &DMatrix<f64>, b: &DMatrix<f64>) -> f64 {
    (a - b).amax()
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
fn zoh_of_double_integrator_is_exact() {
    let a = m(2, 2, &[0.0, 1.0, 0.0, 0.0]);
    let b = m(2, 1, &[0.0, 1.0]);
    for ts in [1e-4, 0.005, 0.01, 0.1, 1.0, 3.0] {
        let (ad, bd) = zoh(&a, &b, ts).unwrap();
        let ad_exact = m(2, 2, &[1.0, ts, 0.0, 1.0]);
        let bd_exact = m(2, 1, &[ts * ts / 2.0, ts]);
        assert!(max_abs_diff(&ad, &ad_exact) <= 1e-14, "ts={ts}: {ad}");
        assert!(max_abs_diff(&bd, &bd_exact) <= 1e-14, "ts={ts}: {bd}");
    }
}

#[test]
fn zoh_of_first_order_lag() {
    // ẋ = −a x + b u  →  A_d = e^{−aT}, B_d = b(1 − e^{−aT})/a
    let (a, b, ts) = (2.0_f64, 3.0_f64, 0.05_f64);
    let (ad, bd) = zoh(&m(1, 1, &[-a]), &m(1, 1, &[b]), ts).unwrap();
    assert!((ad[(0, 0)] - (-a * ts).exp()).abs() < 1e-15);
    assert!((bd[(0, 0)] - b * (1.0 - (-a * ts).exp()) / a).abs() < 1e-15);
}

#[test]
fn zoh_of_singular_a_with_oscillator() {
    // Undamped oscillator ẍ = −w² x + u: A_d = [[cos, sin/w], [−w sin, cos]],
    // B_d = [(1 − cos)/w², sin/w].
    let w = 3.0_f64;
    let ts = 0.2_f64;
    let (ad, bd) = zoh(
        &m(2, 2, &[0.0, 1.0, -w * w, 0.0]),
        &m(2, 1, &[0.0, 1.0]),
        ts,
    )
    .unwrap();
    let (s, co) = (w * ts).sin_cos();
    let ad_exact = m(2, 2, &[co, s / w, -w * s, co]);
    let bd_exact = m(2, 1, &[(1.0 - co) / (w * w), s / w]);
    assert!(max_abs_diff(&ad, &ad_exact) < 1e-14);
    assert!(max_abs_diff(&bd, &bd_exact) < 1e-14);
}

#[test]
fn expm_of_rotation_generator() {
    for theta in [1e-3, 0.3, 1.0, 2.0, 10.0, 100.0] {
        let e = expm(&m(2, 2, &[0.0, -theta, theta, 0.0])).unwrap();
        let (s, co) = f64::sin_cos(theta);
        let exact = m(2, 2, &[co, -s, s, co]);
        // scaling and squaring loses ~ (number of squarings)·ε on a rotation
        assert!(
            max_abs_diff(&e, &exact) < 1e-15 * theta.max(1.0) * 20.0,
            "θ={theta}: {e}"
        );
    }
}

#[test]
fn expm_of_nilpotent_matrix_is_the_finite_series() {
    let n = m(
        4,
        4,
        &[
            0.0, 2.0, -1.0, 3.0, 0.0, 0.0, 4.0, 0.5, 0.0, 0.0, 0.0, -2.0, 0.0, 0.0, 0.0, 0.0,
        ],
    );
    let n2 = &n * &n;
    let n3 = &n2 * &n;
    let exact = DMatrix::identity(4, 4) + &n + &n2 / 2.0 + &n3 / 6.0;
    let e = expm(&n).unwrap();
    assert!(
        max_abs_diff(&e, &exact) < 1e-13 * exact.amax(),
        "{e}\n{exact}"
    );
}

#[test]
fn expm_of_diagonalisable_matrix() {
    // A = V diag(λ) V⁻¹ → e^A = V diag(e^λ) V⁻¹
    let v = m(3, 3, &[1.0, 2.0, 0.0, 0.0, 1.0, 1.0, 1.0, 0.0, 3.0]);
    let v_inv = v.clone().try_inverse().unwrap();
    let lam = [-4.0, 0.5, 2.0];
    let d = DMatrix::from_diagonal(&nalgebra::DVector::from_row_slice(&lam));
    let ed = DMatrix::from_diagonal(&nalgebra::DVector::from_iterator(
        3,
        lam.iter().map(|l| f64::exp(*l)),
    ));
    let a = &v * d * &v_inv;
    let exact = &v * ed * &v_inv;
    let e = expm(&a).unwrap();
    assert!(max_abs_diff(&e, &exact) < 1e-13 * exact.amax());
}

#[test]
fn expm_every_pade_degree_and_scaling() {
    // Norms hitting each of the degree 3, 5, 7, 9 branches and the scaled degree-13 branch;
    // compared with the exact exponential of a scaled diagonal-plus-nilpotent block.
    for scale in [1e-3, 0.1, 0.5, 1.5, 4.0, 40.0] {
        let a = m(2, 2, &[-scale, scale, 0.0, -scale]);
        // e^{[[−s, s],[0, −s]]} = e^{−s} [[1, s],[0, 1]]
        let f = (-scale).exp();
        let exact = m(2, 2, &[f, scale * f, 0.0, f]);
        let e = expm(&a).unwrap();
        assert!(
            max_abs_diff(&e, &exact) < 1e-14 * (1.0 + scale),
            "s={scale}: {e}"
        );
    }
}

#[test]
fn expm_agrees_with_nalgebra() {
    let mut rng = Rng(99);
    for n in 1..=6 {
        for scale in [0.01, 0.5, 3.0, 20.0] {
            let a = DMatrix::from_fn(n, n, |_, _| rng.next() * scale);
            let ours = expm(&a).unwrap();
            let theirs = a.exp();
            let rel = max_abs_diff(&ours, &theirs) / theirs.amax();
            assert!(rel < 1e-11, "n={n} scale={scale} rel={rel}");
        }
    }
}

#[test]
fn bad_inputs_are_errors() {
    let a = m(2, 2, &[0.0, 1.0, 0.0, 0.0]);
    let b = m(2, 1, &[0.0, 1.0]);
    for ts in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        assert!(matches!(
            zoh(&a, &b, ts),
            Err(LinalgError::InvalidSampleTime { .. })
        ));
    }
    assert!(matches!(
        zoh(&a, &m(3, 1, &[0.0, 1.0, 2.0]), 0.1),
        Err(LinalgError::DimensionMismatch { .. })
    ));
    assert!(matches!(
        expm(&m(1, 2, &[0.0, 1.0])),
        Err(LinalgError::NotSquare { .. })
    ));
    assert!(matches!(
        expm(&m(1, 1, &[f64::NAN])),
        Err(LinalgError::NonFinite { .. })
    ));
    assert!(matches!(
        expm(&m(1, 1, &[1e6])),
        Err(LinalgError::Overflow { .. })
    ));
    assert!(matches!(
        expm(&m(2, 2, &[1e300, 1e300, 1e300, 1e300])),
        Err(LinalgError::Overflow { .. })
    ));
    // A huge but very stable matrix underflows to zero without error.
    let e = expm(&m(1, 1, &[-1e6])).unwrap();
    assert_eq!(e[(0, 0)], 0.0);
}
