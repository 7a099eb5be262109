//! The notes' end-to-end check: a continuous-time Lyapunov LMI for the robot's
//! pole-placement loop, against clarabel's Python build (objective 36.7965).

use design::lmi::{AffineMatrix, AffineScalar, LmiProblem, LmiStatus, SolveOptions};
use nalgebra::{Complex, DMatrix, DVector};

/// Coefficients `[c₀, c₁, …, c_{n−1}]` of `det(sI − A) = sⁿ + c_{n−1}sⁿ⁻¹ + … + c₀`
/// (Faddeev–LeVerrier).
fn char_poly(a: &DMatrix<f64>) -> Vec<f64> {
    let n = a.nrows();
    let mut coeffs = vec![0.0; n];
    let mut m = DMatrix::zeros(n, n);
    let mut c_prev = 1.0; // c_n
    for k in 1..=n {
        m = a * &m + DMatrix::identity(n, n) * c_prev;
        let c = -(a * &m).trace() / k as f64;
        coeffs[n - k] = c;
        c_prev = c;
    }
    coeffs
}

/// The robot's linearised model (states: tilt, tilt rate, position, velocity).
fn robot() -> (DMatrix<f64>, DVector<f64>) {
    let a = DMatrix::from_row_slice(
        4,
        4,
        &[
            0.0, 1.0, 0.0, 0.0, //
            73.61502, 0.0, 0.0, 0.0, //
            0.0, 0.0, 0.0, 1.0, //
            -19.64601, 0.0, 0.0, 0.0,
        ],
    );
    let b = DVector::from_vec(vec![0.0, -16.99083, 0.0, 6.32014]);
    (a, b)
}

/// State feedback `u = −K·x` placing the closed-loop poles at −4 ± 2i, −1 ± i, by
/// matching characteristic-polynomial coefficients: for a single input they are affine
/// in `K`, so one linear solve gives `K`.
fn place(a: &DMatrix<f64>, b: &DVector<f64>) -> DMatrix<f64> {
    // (s² + 8s + 20)(s² + 2s + 2) = s⁴ + 10s³ + 38s² + 56s + 40.
    let desired = [40.0, 56.0, 38.0, 10.0];
    let n = a.nrows();
    let c0 = char_poly(a);
    let mut m = DMatrix::zeros(n, n);
    for i in 0..n {
        let mut k = DMatrix::zeros(1, n);
        k[(0, i)] = 1.0;
        let ci = char_poly(&(a - b * &k));
        for r in 0..n {
            m[(r, i)] = ci[r] - c0[r];
        }
    }
    let rhs = DVector::from_iterator(n, (0..n).map(|r| desired[r] - c0[r]));
    let k = m.lu().solve(&rhs).expect("the pair (A, B) is controllable");
    let k = DMatrix::from_row_slice(1, n, k.as_slice());
    // Verify affinity held and the poles are where they should be.
    let closed = char_poly(&(a - b * &k));
    for (got, want) in closed.iter().zip(desired) {
        assert!((got - want).abs() < 1e-8 * want, "char poly {closed:?}");
    }
    let acl = (a - b * &k).map(|x| Complex::new(x, 0.0));
    for pole in [Complex::new(-4.0, 2.0), Complex::new(-1.0, 1.0)] {
        let shifted = DMatrix::from_diagonal_element(n, n, pole) - &acl;
        assert!(shifted.determinant().norm() < 1e-8, "{pole} is not a pole");
    }
    k
}

#[test]
fn lyapunov_lmi_matches_clarabel_python() {
    let (a, b) = robot();
    let k = place(&a, &b);
    let acl = &a - &b * &k;
    let n = 4;

    let mut p = LmiProblem::new();
    let pv = p.add_symmetric("P", n);
    let identity = AffineMatrix::identity(n);
    p.require_psd("P ⪰ I", pv.expr().sub(&identity).unwrap())
        .unwrap();
    // −(A_clᵀP + P·A_cl) − 1e-3·I ⪰ 0.
    let decay = pv
        .expr()
        .right_mul(&acl)
        .unwrap()
        .he()
        .unwrap()
        .scale(-1.0)
        .sub(&identity.scale(1e-3))
        .unwrap();
    p.require_psd("A_clᵀP + P·A_cl ⪯ −1e-3·I", decay).unwrap();
    p.minimize(AffineScalar::trace(&pv)).unwrap();

    let sol = p.solve(&SolveOptions::default()).unwrap();
    eprintln!(
        "K = {k}objective = {:.6}, iterations = {}, time = {:.3} ms, status = {}",
        sol.objective,
        sol.iterations,
        sol.solve_time * 1e3,
        sol.message
    );
    assert_eq!(sol.status, LmiStatus::Solved, "{}", sol.message);
    let reference = 36.7965;
    assert!(
        ((sol.objective - reference) / reference).abs() < 1e-3,
        "objective {} vs clarabel-python {reference}",
        sol.objective
    );
    let pval = sol.value_of_symmetric(&pv);
    assert!((pval.trace() - sol.objective).abs() < 1e-9);
    for c in sol.check(&p) {
        eprintln!("  {}: margin {:e}", c.name, c.margin);
        assert!(c.satisfied(1e-7), "`{}` margin {}", c.name, c.margin);
    }
    // The decay margin, recomputed by hand from P.
    let lyap = acl.transpose() * &pval + &pval * &acl;
    let top = nalgebra::SymmetricEigen::new(lyap).eigenvalues.max();
    assert!(top <= -1e-3 + 1e-7, "max eig of A_clᵀP + P·A_cl = {top}");
}
