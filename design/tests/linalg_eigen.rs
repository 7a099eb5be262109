//! Tests of `linalg::eigenvalues`, `spectral_*` and `match_poles` against known spectra.

use design::linalg::{
    Complex, LinalgError, eigenvalues, match_poles, spectral_abscissa, spectral_radius,
};
use nalgebra::DMatrix;

fn c(re: f64, im: f64) -> Complex<f64> {
    Complex::new(re, im)
}

fn m(rows: usize, cols: usize, data: &[f64]) -> DMatrix<f64> {
    DMatrix::from_row_slice(rows, cols, data)
}

/// Deterministic xorshift generator for reproducible "random" matrices.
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

#[test]
fn diagonal_and_triangular() {
    let a = m(3, 3, &[3.0, 1.0, 2.0, 0.0, -1.0, 5.0, 0.0, 0.0, 2.0]);
    let e = eigenvalues(&a).unwrap();
    assert_eq!(e.len(), 3);
    assert!(match_poles(&e, &[c(-1.0, 0.0), c(2.0, 0.0), c(3.0, 0.0)]) < 1e-14);
    // sorted by real part
    assert!(e[0].re < e[1].re && e[1].re < e[2].re);
}

#[test]
fn rotation_generator_has_exact_conjugate_pair() {
    let w = 2.5;
    let a = m(2, 2, &[0.0, -w, w, 0.0]);
    let e = eigenvalues(&a).unwrap();
    assert!(match_poles(&e, &[c(0.0, w), c(0.0, -w)]) < 1e-14);
    assert_eq!(e[0].re, e[1].re);
    assert_eq!(e[0].im, -e[1].im);
    assert!(
        e[0].im < 0.0,
        "sorted by imaginary part within equal real parts"
    );
}

#[test]
fn companion_matrix_of_known_polynomial() {
    // (s−1)(s−2)(s−3)(s−4) = s⁴ − 10s³ + 35s² − 50s + 24
    let a = m(
        4,
        4,
        &[
            0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, -24.0, 50.0, -35.0, 10.0,
        ],
    );
    let e = eigenvalues(&a).unwrap();
    let expected = [c(1.0, 0.0), c(2.0, 0.0), c(3.0, 0.0), c(4.0, 0.0)];
    assert!(match_poles(&e, &expected) < 1e-10, "{e:?}");
}

#[test]
fn complex_and_real_mixed_5x5() {
    // Block diagonal with a known spectrum, hidden by an orthogonal-ish similarity.
    let d = m(
        5,
        5,
        &[
            -1.0, 3.0, 0.0, 0.0, 0.0, -3.0, -1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 2.0, 0.0, 0.0, 0.0, 0.0,
            0.0, 0.5, 4.0, 0.0, 0.0, 0.0, -1.0, 0.5,
        ],
    );
    let mut rng = Rng(0x1234_5678);
    let t = rng.matrix(5, 5) + DMatrix::identity(5, 5) * 3.0;
    let t_inv = t.clone().try_inverse().unwrap();
    let a = &t * d * t_inv;
    let e = eigenvalues(&a).unwrap();
    let expected = [
        c(-1.0, 3.0),
        c(-1.0, -3.0),
        c(2.0, 0.0),
        c(0.5, 2.0),
        c(0.5, -2.0),
    ];
    assert!(match_poles(&e, &expected) < 1e-10, "{e:?}");
}

#[test]
fn cyclic_shift_matrix_that_stalls_plain_qr() {
    // 11×11 companion matrix of s¹¹ − c (ones on the subdiagonal, c in the top-right corner):
    // the classic case where unshifted/standard-shift QR stalls (nalgebra issue #611).
    let n = 11;
    let cval = 1.774_809_211_101_797_7;
    let mut a = DMatrix::<f64>::zeros(n, n);
    a[(0, n - 1)] = cval;
    for i in 1..n {
        a[(i, i - 1)] = 1.0;
    }
    let e = eigenvalues(&a).unwrap();
    let r = cval.powf(1.0 / n as f64);
    let expected: Vec<Complex<f64>> = (0..n)
        .map(|k| Complex::from_polar(r, 2.0 * std::f64::consts::PI * k as f64 / n as f64))
        .collect();
    assert!(match_poles(&e, &expected) < 1e-12, "{e:?}");
}

#[test]
fn robot_open_loop_spectrum() {
    let a = m(
        4,
        4,
        &[
            0.0, 1.0, 0.0, 0.0, 73.61502, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, -19.64601, 0.0, 0.0,
            0.0,
        ],
    );
    let e = eigenvalues(&a).unwrap();
    let s = 73.61502_f64.sqrt();
    // The double eigenvalue 0 is a 2×2 Jordan block: rounding moves it by O(√ε·scale).
    assert!(match_poles(&e, &[c(-s, 0.0), c(0.0, 0.0), c(0.0, 0.0), c(s, 0.0)]) < 1e-6);
    assert!((spectral_abscissa(&a).unwrap() - s).abs() < 1e-12);
    assert!((spectral_radius(&a).unwrap() - s).abs() < 1e-12);
}

#[test]
fn agrees_with_nalgebra_schur_on_random_matrices() {
    let mut rng = Rng(0xdead_beef);
    for n in 1..=8 {
        for _ in 0..5 {
            let a = rng.matrix(n, n) * 3.0;
            let ours = eigenvalues(&a).unwrap();
            let theirs: Vec<Complex<f64>> = a.complex_eigenvalues().iter().copied().collect();
            let d = match_poles(&ours, &theirs);
            assert!(d < 1e-9, "n={n} d={d} ours={ours:?} theirs={theirs:?}");
            // trace and determinant as independent invariants
            let sum: Complex<f64> = ours.iter().sum();
            let prod: Complex<f64> = ours.iter().product();
            assert!((sum.re - a.trace()).abs() < 1e-10 * (1.0 + a.norm()));
            assert!(sum.im.abs() < 1e-10 * (1.0 + a.norm()));
            let det = a.determinant();
            assert!(
                (prod.re - det).abs() < 1e-9 * (1.0 + det.abs()),
                "{prod} vs {det}"
            );
        }
    }
}

#[test]
fn badly_scaled_matrix_is_balanced() {
    // Similar to diag(1, 2, 3) through a wildly scaled diagonal similarity.
    let base = m(3, 3, &[1.0, 1.0, 1.0, 0.0, 2.0, 1.0, 0.0, 0.0, 3.0]);
    let d = DMatrix::from_diagonal(&nalgebra::DVector::from_vec(vec![1e-8, 1.0, 1e8]));
    let d_inv = DMatrix::from_diagonal(&nalgebra::DVector::from_vec(vec![1e8, 1.0, 1e-8]));
    let a = &d * base * d_inv;
    let e = eigenvalues(&a).unwrap();
    assert!(
        match_poles(&e, &[c(1.0, 0.0), c(2.0, 0.0), c(3.0, 0.0)]) < 1e-12,
        "{e:?}"
    );
}

#[test]
fn zero_and_scalar_matrices() {
    let e = eigenvalues(&DMatrix::zeros(3, 3)).unwrap();
    assert!(e.iter().all(|z| z.norm() == 0.0));
    let e = eigenvalues(&m(1, 1, &[-7.5])).unwrap();
    assert_eq!(e, vec![c(-7.5, 0.0)]);
}

#[test]
fn bad_inputs_are_errors() {
    assert!(matches!(
        eigenvalues(&DMatrix::zeros(2, 3)),
        Err(LinalgError::NotSquare {
            rows: 2,
            cols: 3,
            ..
        })
    ));
    assert!(matches!(
        eigenvalues(&DMatrix::zeros(0, 0)),
        Err(LinalgError::Empty { .. })
    ));
    assert!(matches!(
        eigenvalues(&m(2, 2, &[1.0, f64::NAN, 0.0, 1.0])),
        Err(LinalgError::NonFinite { .. })
    ));
    assert!(matches!(
        eigenvalues(&m(2, 2, &[1.0, f64::INFINITY, 0.0, 1.0])),
        Err(LinalgError::NonFinite { .. })
    ));
}

#[test]
fn match_poles_pairs_conjugates_and_multiplicities() {
    let a = [c(-1.0, 1.0), c(-1.0, -1.0), c(-2.0, 0.0)];
    let b = [c(-2.0, 0.0), c(-1.0, -1.0), c(-1.0, 1.0)];
    assert_eq!(match_poles(&a, &b), 0.0);
    // A greedy nearest-neighbour pairing would give 2.0 here; the best pairing gives 1.0.
    let a = [c(0.0, 0.0), c(1.0, 0.0)];
    let b = [c(1.0, 0.0), c(2.0, 0.0)];
    assert!((match_poles(&a, &b) - 1.0).abs() < 1e-15);
    // Multiplicities matter: {1, 1, 2} vs {1, 2, 2}.
    let a = [c(1.0, 0.0), c(1.0, 0.0), c(2.0, 0.0)];
    let b = [c(1.0, 0.0), c(2.0, 0.0), c(2.0, 0.0)];
    assert!((match_poles(&a, &b) - 1.0).abs() < 1e-15);
    // Conjugate error: +i vs −i is a distance of 2.
    assert!((match_poles(&[c(0.0, 1.0)], &[c(0.0, -1.0)]) - 2.0).abs() < 1e-15);
}

#[test]
fn match_poles_degenerate_inputs() {
    assert_eq!(match_poles(&[], &[]), 0.0);
    assert_eq!(match_poles(&[c(1.0, 0.0)], &[]), f64::INFINITY);
    assert_eq!(
        match_poles(&[c(f64::NAN, 0.0)], &[c(1.0, 0.0)]),
        f64::INFINITY
    );
}

fn brute_force(a: &[Complex<f64>], b: &[Complex<f64>]) -> f64 {
    fn rec(a: &[Complex<f64>], b: &[Complex<f64>], used: &mut Vec<bool>, i: usize) -> f64 {
        if i == a.len() {
            return 0.0;
        }
        let mut best = f64::INFINITY;
        for j in 0..b.len() {
            if !used[j] {
                used[j] = true;
                let d = (a[i] - b[j]).norm().max(rec(a, b, used, i + 1));
                used[j] = false;
                best = best.min(d);
            }
        }
        best
    }
    rec(a, b, &mut vec![false; b.len()], 0)
}

#[test]
fn match_poles_equals_brute_force() {
    let mut rng = Rng(42);
    for n in 1..=6 {
        for _ in 0..20 {
            let a: Vec<Complex<f64>> = (0..n).map(|_| c(rng.next(), rng.next())).collect();
            let b: Vec<Complex<f64>> = (0..n).map(|_| c(rng.next(), rng.next())).collect();
            assert_eq!(match_poles(&a, &b), brute_force(&a, &b));
        }
    }
}
