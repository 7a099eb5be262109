//! The affine-expression algebra agrees with plain matrix algebra on evaluated values.

use design::lmi::{AffineMatrix, AffineScalar, LmiProblem, LmiSolution, LmiStatus};
use nalgebra::DMatrix;
use proptest::prelude::*;

/// A solution object carrying arbitrary unknown values (its fields are public).
fn at(values: Vec<f64>) -> LmiSolution {
    LmiSolution {
        status: LmiStatus::Solved,
        message: String::new(),
        objective: 0.0,
        iterations: 0,
        solve_time: 0.0,
        values,
        primal_residual: 0.0,
        dual_residual: 0.0,
    }
}

/// A matrix of the given shape with entries from `data` (cycled).
fn mat(rows: usize, cols: usize, data: &[f64]) -> DMatrix<f64> {
    DMatrix::from_fn(rows, cols, |i, j| data[(i * cols + j) % data.len()])
}

proptest! {
    #[test]
    fn operations_commute_with_evaluation(
        values in prop::collection::vec(-3.0..3.0f64, 16),
        data in prop::collection::vec(-2.0..2.0f64, 1..20),
        w in -2.0..2.0f64,
    ) {
        let mut p = LmiProblem::new();
        let x = p.add_symmetric("X", 3);   // 6 unknowns
        let y = p.add_matrix("Y", 3, 2);   // 6 unknowns
        let t = p.add_scalar("t");         // 1 unknown
        prop_assert_eq!(p.num_unknowns(), 13);
        let sol = at(values);
        let (xv, yv, tv) = (sol.value_of_symmetric(&x), sol.value_of_matrix(&y), sol.value_of_scalar(&t));
        prop_assert!((&xv - xv.transpose()).amax() == 0.0);
        prop_assert_eq!(sol.evaluate(&x.expr()), xv.clone());
        prop_assert_eq!(sol.evaluate(&y.expr()), yv.clone());

        let l = mat(2, 3, &data);
        let r = mat(2, 4, &data);
        let c = mat(3, 3, &data);
        let e = x.expr().left_mul(&l).unwrap();                       // 2×3
        prop_assert!((sol.evaluate(&e) - &l * &xv).amax() < 1e-12);
        let e = y.expr().right_mul(&r).unwrap();                      // 3×4
        prop_assert!((sol.evaluate(&e) - &yv * &r).amax() < 1e-12);
        let e = x.expr().add(&t.times(&c)).unwrap().scale(w).sub(&AffineMatrix::constant(c.clone())).unwrap();
        prop_assert!((sol.evaluate(&e) - ((&xv + &c * tv) * w - &c)).amax() < 1e-12);
        prop_assert!((sol.evaluate(&y.expr().transpose()) - yv.transpose()).amax() == 0.0);
        let he = x.expr().right_mul(&c).unwrap().he().unwrap();
        prop_assert!((sol.evaluate(&he) - (&xv * &c + c.transpose() * &xv)).amax() < 1e-12);

        let blk = AffineMatrix::block(vec![
            vec![x.expr(), y.expr()],
            vec![y.expr().transpose(), t.times_identity(2)],
        ]).unwrap();
        let bv = sol.evaluate(&blk);
        prop_assert_eq!(bv.shape(), (5, 5));
        prop_assert_eq!(bv.view((0, 0), (3, 3)).into_owned(), xv.clone());
        prop_assert_eq!(bv.view((0, 3), (3, 2)).into_owned(), yv.clone());
        prop_assert_eq!(bv.view((3, 0), (2, 3)).into_owned(), yv.transpose());
        prop_assert_eq!(bv.view((3, 3), (2, 2)).into_owned(), DMatrix::identity(2, 2) * tv);

        let g = mat(3, 2, &data);
        let s = y.expr().dot(&g).unwrap().add(&AffineScalar::trace(&x).scale(w)).add(&t.expr());
        let want = g.dot(&yv) + w * xv.trace() + tv;
        prop_assert!((sol.evaluate_scalar(&s) - want).abs() < 1e-12);
        prop_assert!((sol.evaluate_scalar(&x.expr().entry(0, 2).unwrap()) - xv[(0, 2)]).abs() == 0.0);
    }
}

#[test]
fn check_reports_min_eigenvalue_of_each_constraint() {
    let mut p = LmiProblem::new();
    let x = p.add_symmetric("X", 2);
    let t = p.add_scalar("t");
    p.require_psd("X", x.expr()).unwrap();
    p.require_nonneg("t", t.expr()).unwrap();
    p.require_zero("t − 1", t.expr().sub(&AffineScalar::constant(1.0)))
        .unwrap();
    // X = [[2, 1], [1, 2]] (eigenvalues 1, 3), t = 0.25.
    let sol = at(vec![2.0, 1.0, 2.0, 0.25]);
    let checks = sol.check(&p);
    assert_eq!(checks.len(), 3);
    assert!((checks[0].margin - 1.0).abs() < 1e-14);
    assert!((checks[1].margin - 0.25).abs() < 1e-14);
    assert!((checks[2].margin + 0.75).abs() < 1e-14);
    assert!(checks[0].satisfied(0.0) && checks[1].satisfied(0.0) && !checks[2].satisfied(1e-3));
    // Non-finite values give a NaN margin, never a panic, and never count as satisfied.
    let checks = at(vec![f64::NAN; 4]).check(&p);
    assert!(
        checks
            .iter()
            .all(|c| c.margin.is_nan() && !c.satisfied(1.0))
    );
}
