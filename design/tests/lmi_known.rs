//! Tiny LMIs with closed-form optima, solved through clarabel's PSD cone.

use design::lmi::{AffineMatrix, AffineScalar, LmiProblem, LmiStatus, SolveOptions};
use nalgebra::{DMatrix, DVector};

/// Asserts a solved status and that every constraint re-verifies to solver tolerance.
fn assert_certified(problem: &LmiProblem, sol: &design::lmi::LmiSolution) {
    assert_eq!(sol.status, LmiStatus::Solved, "{}", sol.message);
    for c in sol.check(problem) {
        assert!(
            c.satisfied(1e-7),
            "constraint `{}` margin {}",
            c.name,
            c.margin
        );
    }
}

#[test]
fn minimize_t_with_two_by_two_lmi() {
    // [[t, 1], [1, t]] ⪰ 0  ⇔  t ≥ 1.
    let mut p = LmiProblem::new();
    let t = p.add_scalar("t");
    let off = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, 1.0, 0.0]);
    let lmi = t
        .times_identity(2)
        .add(&AffineMatrix::constant(off))
        .unwrap();
    p.require_psd("[[t,1],[1,t]] ⪰ 0", lmi).unwrap();
    p.minimize(t.expr()).unwrap();
    let sol = p.solve(&SolveOptions::default()).unwrap();
    assert_certified(&p, &sol);
    assert!((sol.objective - 1.0).abs() < 1e-6, "{}", sol.objective);
    assert!((sol.value_of_scalar(&t) - 1.0).abs() < 1e-6);
}

#[test]
fn trace_of_psd_majorant_is_sum_of_positive_eigenvalues() {
    // min tr X  s.t.  X ⪰ M, X ⪰ 0  has optimum X = M₊, value Σ max(λᵢ, 0).
    // M = Q·diag(3, −2, 0.5)·Qᵀ with an explicit rotation Q.
    let (c, s) = (0.6, 0.8);
    let q = DMatrix::from_row_slice(3, 3, &[c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0]);
    let m = &q * DMatrix::from_diagonal(&DVector::from_vec(vec![3.0, -2.0, 0.5])) * q.transpose();
    let mut p = LmiProblem::new();
    let x = p.add_symmetric("X", 3);
    p.require_psd(
        "X − M ⪰ 0",
        x.expr().sub(&AffineMatrix::constant(m.clone())).unwrap(),
    )
    .unwrap();
    p.require_psd("X ⪰ 0", x.expr()).unwrap();
    p.minimize(AffineScalar::trace(&x)).unwrap();
    let sol = p.solve(&SolveOptions::default()).unwrap();
    assert_certified(&p, &sol);
    assert!((sol.objective - 3.5).abs() < 1e-6, "{}", sol.objective);
    let m_plus =
        &q * DMatrix::from_diagonal(&DVector::from_vec(vec![3.0, 0.0, 0.5])) * q.transpose();
    assert!((sol.value_of_symmetric(&x) - m_plus).amax() < 1e-5);
}

#[test]
fn spectral_norm_ball_maximizes_to_nuclear_norm() {
    // max ⟨G, Y⟩ s.t. [[I, Y], [Yᵀ, I]] ⪰ 0 (‖Y‖₂ ≤ 1) equals ‖G‖_* = Σσᵢ(G).
    // G = R₂·[diag(3, 1) | 0]·R₃ᵀ with rotations, so ‖G‖_* = 4.
    let r2 = DMatrix::from_row_slice(2, 2, &[0.8, -0.6, 0.6, 0.8]);
    let r3 = DMatrix::from_row_slice(3, 3, &[1.0, 0.0, 0.0, 0.0, 0.28, -0.96, 0.0, 0.96, 0.28]);
    let sigma = DMatrix::from_row_slice(2, 3, &[3.0, 0.0, 0.0, 0.0, 1.0, 0.0]);
    let g = &r2 * sigma * r3.transpose();
    let mut p = LmiProblem::new();
    let y = p.add_matrix("Y", 2, 3);
    let lmi = AffineMatrix::block(vec![
        vec![AffineMatrix::identity(2), y.expr()],
        vec![y.expr().transpose(), AffineMatrix::identity(3)],
    ])
    .unwrap();
    p.require_psd("‖Y‖ ≤ 1", lmi).unwrap();
    p.maximize(y.expr().dot(&g).unwrap()).unwrap();
    let sol = p.solve(&SolveOptions::default()).unwrap();
    assert_certified(&p, &sol);
    assert!((sol.objective - 4.0).abs() < 1e-6, "{}", sol.objective);
    // The maximiser is the polar factor U·Vᵀ of G. It sits on the boundary of the cone
    // where the arguments converge like √gap, so only ~1e-4 accuracy is expected.
    let polar =
        &r2 * DMatrix::from_row_slice(2, 3, &[1.0, 0.0, 0.0, 0.0, 1.0, 0.0]) * r3.transpose();
    let err = (sol.value_of_matrix(&y) - polar).amax();
    assert!(err < 1e-3, "maximiser error {err}");
}

#[test]
fn scalar_constraints_and_equalities() {
    // min a + 2b  s.t.  a + b = 3, b ≥ 0.5, [[a, 0], [0, b]] ⪰ 0  →  a = 2.5, b = 0.5.
    let mut p = LmiProblem::new();
    let a = p.add_scalar("a");
    let b = p.add_scalar("b");
    let sum = a.expr().add(&b.expr()).sub(&AffineScalar::constant(3.0));
    p.require_zero("a + b = 3", sum).unwrap();
    p.require_nonneg("b ≥ 0.5", b.expr().sub(&AffineScalar::constant(0.5)))
        .unwrap();
    let e0 = DMatrix::from_row_slice(2, 2, &[1.0, 0.0, 0.0, 0.0]);
    let e1 = DMatrix::from_row_slice(2, 2, &[0.0, 0.0, 0.0, 1.0]);
    p.require_psd("diag(a, b) ⪰ 0", a.times(&e0).add(&b.times(&e1)).unwrap())
        .unwrap();
    p.minimize(a.expr().add(&b.expr().scale(2.0))).unwrap();
    let sol = p.solve(&SolveOptions::default()).unwrap();
    assert_certified(&p, &sol);
    assert!((sol.objective - 3.5).abs() < 1e-6, "{}", sol.objective);
    assert!((sol.value_of_scalar(&a) - 2.5).abs() < 1e-6);
    assert!((sol.value_of_scalar(&b) - 0.5).abs() < 1e-6);
}
