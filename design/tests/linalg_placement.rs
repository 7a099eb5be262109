//! Tests of `linalg::ackermann` and the controllability / observability analysis.

use design::linalg::{
    Complex, LinalgError, ackermann, controllability, controllability_matrix, eigenvalues,
    match_poles, observability, observability_matrix,
};
use nalgebra::DMatrix;

fn c(re: f64, im: f64) -> Complex<f64> {
    Complex::new(re, im)
}

fn m(rows: usize, cols: usize, data: &[f64]) -> DMatrix<f64> {
    DMatrix::from_row_slice(rows, cols, data)
}

#[test]
fn double_integrator_textbook_gain() {
    // A − BK = [[0, 1], [−k₁, −k₂]] → s² + k₂s + k₁ = s² + 2s + 2 → K = [2, 2].
    let a = m(2, 2, &[0.0, 1.0, 0.0, 0.0]);
    let b = m(2, 1, &[0.0, 1.0]);
    let pp = ackermann(&a, &b, &[c(-1.0, 1.0), c(-1.0, -1.0)]).unwrap();
    assert!((pp.k[(0, 0)] - 2.0).abs() < 1e-14, "{}", pp.k);
    assert!((pp.k[(0, 1)] - 2.0).abs() < 1e-14, "{}", pp.k);
    assert_eq!(pp.k.shape(), (1, 2));
    assert!(pp.max_pole_error < 1e-14);
}

#[test]
fn third_order_ogata_example() {
    // Ogata, Modern Control Engineering: A in controllable canonical form with
    // det(sI − A) = s³ + 6s² + 5s + 1, poles −2 ± 4j, −10 → φ(s) = s³ + 14s² + 60s + 200,
    // so K = [200 − 1, 60 − 5, 14 − 6] = [199, 55, 8].
    let a = m(3, 3, &[0.0, 1.0, 0.0, 0.0, 0.0, 1.0, -1.0, -5.0, -6.0]);
    let b = m(3, 1, &[0.0, 0.0, 1.0]);
    let pp = ackermann(&a, &b, &[c(-2.0, 4.0), c(-2.0, -4.0), c(-10.0, 0.0)]).unwrap();
    let expected = [199.0, 55.0, 8.0];
    for (j, e) in expected.iter().enumerate() {
        assert!((pp.k[(0, j)] - e).abs() < 1e-11, "{}", pp.k);
    }
    assert!(pp.max_pole_error < 1e-10);
}

#[test]
fn non_canonical_coordinates_match_canonical_gain() {
    // The same plant after a state transformation x = T z: K_z = K_x·T.
    let a = m(3, 3, &[0.0, 1.0, 0.0, 0.0, 0.0, 1.0, -1.0, -5.0, -6.0]);
    let b = m(3, 1, &[0.0, 0.0, 1.0]);
    let t = m(3, 3, &[2.0, 1.0, 0.0, 0.0, 1.0, -1.0, 1.0, 0.0, 3.0]);
    let t_inv = t.clone().try_inverse().unwrap();
    let az = &t_inv * &a * &t;
    let bz = &t_inv * &b;
    let poles = [c(-2.0, 4.0), c(-2.0, -4.0), c(-10.0, 0.0)];
    let kx = ackermann(&a, &b, &poles).unwrap().k;
    let kz = ackermann(&az, &bz, &poles).unwrap().k;
    assert!((&kx * &t - &kz).amax() < 1e-10, "{kz} vs {}", &kx * &t);
}

#[test]
fn repeated_poles_are_accepted_with_multiplicity_aware_tolerance() {
    // All three poles at −3: φ(s) = (s + 3)³ = s³ + 9s² + 27s + 27 → K = [26, 22, 3].
    let a = m(3, 3, &[0.0, 1.0, 0.0, 0.0, 0.0, 1.0, -1.0, -5.0, -6.0]);
    let b = m(3, 1, &[0.0, 0.0, 1.0]);
    let pp = ackermann(&a, &b, &[c(-3.0, 0.0); 3]).unwrap();
    for (j, e) in [26.0, 22.0, 3.0].iter().enumerate() {
        assert!((pp.k[(0, j)] - e).abs() < 1e-12);
    }
    // The triple pole is a 3×3 Jordan block; its computed eigenvalues scatter by O(ε^{1/3}).
    assert!(pp.max_pole_error < 1e-4, "{}", pp.max_pole_error);
}

#[test]
fn uncontrollable_pair_is_an_error() {
    let a = m(2, 2, &[0.0, 1.0, 0.0, 0.0]);
    let zero = m(2, 1, &[0.0, 0.0]);
    match ackermann(&a, &zero, &[c(-1.0, 0.0), c(-2.0, 0.0)]) {
        Err(LinalgError::UncontrollablePair { rank, n, .. }) => {
            assert_eq!(rank, 0);
            assert_eq!(n, 2);
        }
        other => panic!("expected UncontrollablePair, got {other:?}"),
    }
    // Decoupled second mode with no input: rank 1.
    let a = m(2, 2, &[-1.0, 0.0, 0.0, 2.0]);
    let b = m(2, 1, &[1.0, 0.0]);
    assert!(matches!(
        ackermann(&a, &b, &[c(-1.0, 0.0), c(-2.0, 0.0)]),
        Err(LinalgError::UncontrollablePair { rank: 1, n: 2, .. })
    ));
}

#[test]
fn non_conjugate_poles_are_an_error() {
    let a = m(2, 2, &[0.0, 1.0, 0.0, 0.0]);
    let b = m(2, 1, &[0.0, 1.0]);
    assert!(matches!(
        ackermann(&a, &b, &[c(-1.0, 1.0), c(-2.0, 0.0)]),
        Err(LinalgError::NotConjugateClosed { .. })
    ));
    assert!(matches!(
        ackermann(&a, &b, &[c(-1.0, 1.0), c(-1.0, 1.0)]),
        Err(LinalgError::NotConjugateClosed { .. })
    ));
    assert!(matches!(
        ackermann(&a, &b, &[c(-1.0, 1.0), c(-1.1, -1.0)]),
        Err(LinalgError::NotConjugateClosed { .. })
    ));
}

#[test]
fn other_bad_inputs_are_errors() {
    let a = m(2, 2, &[0.0, 1.0, 0.0, 0.0]);
    let b = m(2, 1, &[0.0, 1.0]);
    assert!(matches!(
        ackermann(&a, &b, &[c(-1.0, 0.0)]),
        Err(LinalgError::WrongPoleCount {
            expected: 2,
            found: 1
        })
    ));
    assert!(matches!(
        ackermann(
            &a,
            &m(2, 2, &[1.0, 0.0, 0.0, 1.0]),
            &[c(-1.0, 0.0), c(-2.0, 0.0)]
        ),
        Err(LinalgError::DimensionMismatch { .. })
    ));
    assert!(matches!(
        ackermann(&a, &b, &[c(f64::NAN, 0.0), c(-2.0, 0.0)]),
        Err(LinalgError::NonFinite { .. })
    ));
    assert!(matches!(
        ackermann(
            &m(2, 2, &[0.0, f64::INFINITY, 0.0, 0.0]),
            &b,
            &[c(-1.0, 0.0), c(-2.0, 0.0)]
        ),
        Err(LinalgError::NonFinite { .. })
    ));
}

#[test]
fn nearly_uncontrollable_pair_fails_the_residual_check_or_rank_test() {
    // The second mode is reachable only through a 1e-13 coupling: rank is numerically 2 or
    // less, and in any case the placement cannot be trusted — it must not silently succeed
    // with wrong poles.
    let a = m(2, 2, &[-1.0, 0.0, 0.0, 2.0]);
    let b = m(2, 1, &[1.0, 1e-13]);
    let poles = [c(-5.0, 0.0), c(-6.0, 0.0)];
    match ackermann(&a, &b, &poles) {
        Ok(pp) => {
            let e = eigenvalues(&(&a - &b * &pp.k)).unwrap();
            assert!(match_poles(&e, &poles) <= 6e-6);
        }
        Err(
            LinalgError::UncontrollablePair { .. } | LinalgError::PolePlacementInaccurate { .. },
        ) => {}
        Err(other) => panic!("unexpected error {other:?}"),
    }
}

#[test]
fn controllability_of_double_integrator() {
    let a = m(2, 2, &[0.0, 1.0, 0.0, 0.0]);
    let b = m(2, 1, &[0.0, 1.0]);
    let ctrb = controllability_matrix(&a, &b).unwrap();
    assert_eq!(ctrb, m(2, 2, &[0.0, 1.0, 1.0, 0.0]));
    let info = controllability(&a, &b).unwrap();
    assert_eq!(info.rank, 2);
    assert!(info.is_full_rank());
    assert!((info.condition_number - 1.0).abs() < 1e-14);
    assert_eq!(info.singular_values.len(), 2);
}

#[test]
fn rank_and_duality() {
    let a = m(3, 3, &[-1.0, 0.0, 0.0, 0.0, -2.0, 0.0, 0.0, 0.0, -3.0]);
    let b = m(3, 2, &[1.0, 0.0, 0.0, 1.0, 0.0, 0.0]);
    let info = controllability(&a, &b).unwrap();
    assert_eq!(info.rank, 2);
    assert!(!info.is_full_rank());
    assert_eq!(info.condition_number, f64::INFINITY);
    assert!(info.singular_values.windows(2).all(|w| w[0] >= w[1]));
    let ct = b.transpose();
    assert_eq!(observability(&a, &ct).unwrap().rank, 2);
    let obsv = observability_matrix(&a.transpose(), &ct).unwrap();
    let ctrb = controllability_matrix(&a, &b).unwrap();
    assert_eq!(obsv.shape(), (6, 3));
    // 𝒪(Aᵀ, Bᵀ) = 𝒞(A, B)ᵀ up to block ordering of the rows (here identical by construction).
    assert_eq!(obsv, ctrb.transpose());
    assert!(matches!(
        observability(&a, &m(1, 2, &[1.0, 0.0])),
        Err(LinalgError::DimensionMismatch { .. })
    ));
    assert!(matches!(
        controllability(&a, &DMatrix::zeros(3, 0)),
        Err(LinalgError::Empty { .. })
    ));
}
