//! Infeasible and unbounded LMIs are statuses, never panics.

use design::lmi::{AffineMatrix, AffineScalar, LmiProblem, LmiStatus, SolveOptions};
use nalgebra::DMatrix;

#[test]
fn p_above_and_below_identity_is_infeasible() {
    let mut p = LmiProblem::new();
    let x = p.add_symmetric("P", 3);
    let i3 = AffineMatrix::identity(3);
    p.require_psd("P ⪰ I", x.expr().sub(&i3).unwrap()).unwrap();
    p.require_psd("P ⪯ −I", x.expr().scale(-1.0).sub(&i3).unwrap())
        .unwrap();
    p.minimize(AffineScalar::trace(&x)).unwrap();
    let sol = p.solve(&SolveOptions::default()).unwrap();
    assert_eq!(sol.status, LmiStatus::Infeasible, "{}", sol.message);
    assert!(sol.status.is_infeasible() && !sol.status.is_solved());
    // The re-verification must not claim the "values" satisfy the constraints.
    assert!(sol.check(&p).iter().any(|c| !c.satisfied(1e-7)));
}

#[test]
fn lyapunov_lmi_of_unstable_open_loop_is_infeasible() {
    // The robot's open loop has an eigenvalue at +√73.6: no P ≻ 0 with AᵀP + PA ≺ 0.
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
    let mut p = LmiProblem::new();
    let x = p.add_symmetric("P", 4);
    let i4 = AffineMatrix::identity(4);
    p.require_psd("P ⪰ I", x.expr().sub(&i4).unwrap()).unwrap();
    let decay = x.expr().right_mul(&a).unwrap().he().unwrap().scale(-1.0);
    p.require_psd("AᵀP + PA ⪯ −1e-3·I", decay.sub(&i4.scale(1e-3)).unwrap())
        .unwrap();
    p.minimize(AffineScalar::trace(&x)).unwrap();
    let sol = p.solve(&SolveOptions::default()).unwrap();
    assert_eq!(sol.status, LmiStatus::Infeasible, "{}", sol.message);
}

#[test]
fn unbounded_objective_is_a_status() {
    // max t  s.t.  [[t, 0], [0, 1]] ⪰ 0.
    let mut p = LmiProblem::new();
    let t = p.add_scalar("t");
    let e0 = DMatrix::from_row_slice(2, 2, &[1.0, 0.0, 0.0, 0.0]);
    let e1 = DMatrix::from_row_slice(2, 2, &[0.0, 0.0, 0.0, 1.0]);
    p.require_psd(
        "diag(t, 1) ⪰ 0",
        t.times(&e0).add(&AffineMatrix::constant(e1)).unwrap(),
    )
    .unwrap();
    p.maximize(t.expr()).unwrap();
    let sol = p.solve(&SolveOptions::default()).unwrap();
    assert_eq!(sol.status, LmiStatus::Unbounded, "{}", sol.message);
}

#[test]
fn iteration_limit_is_a_status() {
    let mut p = LmiProblem::new();
    let t = p.add_scalar("t");
    let off = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, 1.0, 0.0]);
    p.require_psd(
        "lmi",
        t.times_identity(2)
            .add(&AffineMatrix::constant(off))
            .unwrap(),
    )
    .unwrap();
    p.minimize(t.expr()).unwrap();
    let options = SolveOptions {
        max_iter: 1,
        ..SolveOptions::default()
    };
    let sol = p.solve(&options).unwrap();
    assert_eq!(sol.status, LmiStatus::MaxIterations, "{}", sol.message);
}
