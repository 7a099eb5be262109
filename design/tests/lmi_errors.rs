//! Problem-building mistakes are `LmiError`s, not panics.

use design::lmi::{AffineMatrix, AffineScalar, LmiError, LmiProblem, SolveOptions};
use nalgebra::DMatrix;

#[test]
fn non_square_psd_constraint() {
    let mut p = LmiProblem::new();
    let y = p.add_matrix("Y", 2, 3);
    let err = p.require_psd("Y ⪰ 0", y.expr()).unwrap_err();
    assert!(
        matches!(
            err,
            LmiError::NotSquare {
                rows: 2,
                cols: 3,
                ..
            }
        ),
        "{err}"
    );
}

#[test]
fn asymmetric_constant_or_coefficient() {
    let mut p = LmiProblem::new();
    let t = p.add_scalar("t");
    let skew = DMatrix::from_row_slice(2, 2, &[1.0, 2.0, 0.0, 1.0]);
    let err = p
        .require_psd("constant", AffineMatrix::constant(skew.clone()))
        .unwrap_err();
    assert!(
        matches!(err, LmiError::NotSymmetric { ref part, .. } if part == "constant term"),
        "{err}"
    );
    let err = p.require_psd("coefficient", t.times(&skew)).unwrap_err();
    assert!(
        matches!(err, LmiError::NotSymmetric { ref part, .. } if part.contains('t')),
        "{err}"
    );
    // P·A alone is not symmetric; He(P·A) is.
    let x = p.add_symmetric("P", 2);
    let a = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, -2.0, -3.0]);
    let pa = x.expr().right_mul(&a).unwrap();
    assert!(matches!(
        p.require_psd("PA", pa.clone()),
        Err(LmiError::NotSymmetric { .. })
    ));
    p.require_psd("He(PA)", pa.he().unwrap().scale(-1.0))
        .unwrap();
    // Asymmetry below 1e-12 relative is accepted (and symmetrised).
    let nearly = DMatrix::from_row_slice(2, 2, &[1.0, 0.5, 0.5 + 1e-14, 1.0]);
    p.require_psd("nearly", AffineMatrix::constant(nearly))
        .unwrap();
}

#[test]
fn dimension_mismatches() {
    let mut p = LmiProblem::new();
    let x = p.add_symmetric("X", 2);
    let three = AffineMatrix::identity(3);
    assert!(matches!(
        x.expr().add(&three),
        Err(LmiError::DimensionMismatch { .. })
    ));
    assert!(matches!(
        x.expr().sub(&three),
        Err(LmiError::DimensionMismatch { .. })
    ));
    assert!(matches!(
        x.expr().left_mul(&DMatrix::zeros(2, 3)),
        Err(LmiError::DimensionMismatch { .. })
    ));
    assert!(matches!(
        x.expr().right_mul(&DMatrix::zeros(3, 2)),
        Err(LmiError::DimensionMismatch { .. })
    ));
    assert!(matches!(
        x.expr().dot(&DMatrix::zeros(3, 3)),
        Err(LmiError::DimensionMismatch { .. })
    ));
    assert!(matches!(
        AffineMatrix::zeros(2, 3).trace(),
        Err(LmiError::DimensionMismatch { .. })
    ));
    assert!(matches!(
        AffineMatrix::zeros(2, 3).he(),
        Err(LmiError::DimensionMismatch { .. })
    ));
    assert!(matches!(
        x.expr().entry(2, 0),
        Err(LmiError::DimensionMismatch { .. })
    ));
    // Left/right products that fit are fine, rectangular results included.
    let r = x.expr().left_mul(&DMatrix::zeros(3, 2)).unwrap();
    assert_eq!(r.shape(), (3, 2));
}

#[test]
fn block_layout_errors() {
    let a = AffineMatrix::zeros(2, 2);
    let b = AffineMatrix::zeros(2, 3);
    let c = AffineMatrix::zeros(3, 2);
    assert!(matches!(
        AffineMatrix::block(vec![]),
        Err(LmiError::BadBlockLayout(_))
    ));
    assert!(matches!(
        AffineMatrix::block(vec![vec![]]),
        Err(LmiError::BadBlockLayout(_))
    ));
    assert!(matches!(
        AffineMatrix::block(vec![vec![a.clone(), b.clone()], vec![c.clone()]]),
        Err(LmiError::BadBlockLayout(_))
    ));
    // Height mismatch within a block row, width mismatch within a block column.
    assert!(matches!(
        AffineMatrix::block(vec![vec![a.clone(), c.clone()]]),
        Err(LmiError::DimensionMismatch { .. })
    ));
    assert!(matches!(
        AffineMatrix::block(vec![vec![a.clone()], vec![b.clone()]]),
        Err(LmiError::DimensionMismatch { .. })
    ));
    let ok = AffineMatrix::block(vec![vec![a, b], vec![c, AffineMatrix::zeros(3, 3)]]).unwrap();
    assert_eq!(ok.shape(), (5, 5));
}

#[test]
fn variables_of_another_problem_and_bad_numbers() {
    let mut big = LmiProblem::new();
    let foreign = big.add_symmetric("Q", 3);
    let mut small = LmiProblem::new();
    let _t = small.add_scalar("t");
    assert!(matches!(
        small.require_psd("foreign", foreign.expr()),
        Err(LmiError::UnknownVariable { count: 1, .. })
    ));
    assert!(matches!(
        small.minimize(AffineScalar::trace(&foreign)),
        Err(LmiError::UnknownVariable { .. })
    ));
    assert!(matches!(
        small.require_nonneg("nan", AffineScalar::constant(f64::NAN)),
        Err(LmiError::NonFinite(_))
    ));
    assert!(matches!(
        small.require_psd("empty", AffineMatrix::zeros(0, 0)),
        Err(LmiError::EmptyConstraint(_))
    ));
    assert!(matches!(
        LmiProblem::new().solve(&SolveOptions::default()),
        Err(LmiError::NoUnknowns)
    ));
}

#[test]
fn invalid_solve_options() {
    let mut p = LmiProblem::new();
    let t = p.add_scalar("t");
    p.require_nonneg("t ≥ 0", t.expr()).unwrap();
    p.minimize(t.expr()).unwrap();
    let bad = SolveOptions {
        tol_feas: -1.0,
        ..SolveOptions::default()
    };
    let err = p.solve(&bad).unwrap_err();
    assert!(matches!(err, LmiError::InvalidOptions(_)), "{err}");
    let bad = SolveOptions {
        time_limit: Some(f64::NAN),
        ..SolveOptions::default()
    };
    assert!(matches!(p.solve(&bad), Err(LmiError::InvalidOptions(_))));
    // A finite time limit is fine.
    let ok = SolveOptions {
        time_limit: Some(10.0),
        ..SolveOptions::default()
    };
    assert!(p.solve(&ok).unwrap().status.is_solved());
}
