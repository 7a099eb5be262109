//! The interval matrix exponential and ZOH against exact values: closed forms (the double
//! integrator, diagonal matrices, a rotation, one that needs squarings) and random matrices,
//! each compared with an exact rational Taylor reference whose truncation error is bounded.
//! The enclosure must contain the exact value and, for the closed forms, be tight.

use design::linalg::expm;
use design::rigorous::expm::{expm_enclosure, zoh_enclosure};
use design::rigorous::interval_matrix::IntervalMatrix;
use model_spec::interval::Interval;
use nalgebra::DMatrix;
use num_bigint::BigInt;
use num_rational::BigRational;
use num_traits::{One, Signed, Zero};
use proptest::prelude::*;

type Q = BigRational;

fn rational(x: f64) -> Q {
    Q::from_float(x).unwrap_or_else(|| panic!("{x} is not finite"))
}

/// e^X exactly up to a truncation error at most `tail` in every entry (‖X‖∞ ≤ 2.5 assumed).
fn reference(x: &DMatrix<f64>) -> (Vec<Vec<Q>>, Q) {
    let n = x.nrows();
    let xq: Vec<Vec<Q>> = (0..n)
        .map(|i| (0..n).map(|j| rational(x[(i, j)])).collect())
        .collect();
    let mut term: Vec<Vec<Q>> = (0..n)
        .map(|i| {
            (0..n)
                .map(|j| if i == j { Q::one() } else { Q::zero() })
                .collect()
        })
        .collect();
    let mut sum = term.clone();
    let terms = 40;
    for k in 1..=terms {
        let divisor = Q::from_integer(BigInt::from(k));
        term = (0..n)
            .map(|i| {
                (0..n)
                    .map(|j| (0..n).fold(Q::zero(), |s, l| s + &term[i][l] * &xq[l][j]) / &divisor)
                    .collect()
            })
            .collect();
        for i in 0..n {
            for j in 0..n {
                sum[i][j] += &term[i][j];
            }
        }
    }
    // |tail| ≤ Σ_{k>N} ‖X‖^k/k! ≤ 2·‖X‖^{N+1}/(N+1)! for ‖X‖ ≤ (N+2)/2.
    let norm = (0..n)
        .map(|i| (0..n).fold(Q::zero(), |s, j| s + xq[i][j].abs()))
        .max()
        .unwrap_or_else(Q::zero);
    let mut tail = Q::from_integer(BigInt::from(2));
    for k in 1..=terms + 1 {
        tail = tail * &norm / Q::from_integer(BigInt::from(k));
    }
    (sum, tail)
}

/// Whether every exact entry ± tail lies in the enclosure.
fn encloses(enclosure: &IntervalMatrix, exact: &[Vec<Q>], tail: &Q) -> bool {
    exact.iter().enumerate().all(|(i, row)| {
        row.iter().enumerate().all(|(j, value)| {
            let entry = enclosure.get(i, j);
            rational(entry.lo) <= value - tail && value + tail <= rational(entry.hi)
        })
    })
}

fn check_closed_form(x: DMatrix<f64>, max_width: f64) {
    let enclosure =
        expm_enclosure(&IntervalMatrix::from_points(&x)).unwrap_or_else(|error| panic!("{error}"));
    let (exact, tail) = reference(&x);
    assert!(
        encloses(&enclosure, &exact, &tail),
        "the enclosure misses e^X for {x}"
    );
    assert!(
        enclosure.max_width() <= max_width,
        "width {} > {max_width} for {x}",
        enclosure.max_width()
    );
}

#[test]
fn the_double_integrator_is_enclosed_exactly() {
    let t = 0.37;
    let x = DMatrix::from_row_slice(2, 2, &[0.0, t, 0.0, 0.0]);
    let enclosure =
        expm_enclosure(&IntervalMatrix::from_points(&x)).unwrap_or_else(|error| panic!("{error}"));
    // e^X = [[1, t], [0, 1]]: nilpotent, so the series ends and no entry widens.
    assert_eq!(enclosure.get(0, 0), Interval::point(1.0));
    assert_eq!(enclosure.get(0, 1), Interval::point(t));
    assert_eq!(enclosure.get(1, 0), Interval::point(0.0));
    assert_eq!(enclosure.get(1, 1), Interval::point(1.0));
}

#[test]
fn a_diagonal_matrix_gives_tight_enclosures_of_the_exponentials() {
    check_closed_form(
        DMatrix::from_diagonal(&nalgebra::DVector::from_vec(vec![-0.2, 0.05, 0.3])),
        1e-12,
    );
}

#[test]
fn a_rotation_gives_tight_enclosures_of_cos_and_sin() {
    let angle = 0.45;
    check_closed_form(
        DMatrix::from_row_slice(2, 2, &[0.0, angle, -angle, 0.0]),
        1e-12,
    );
}

#[test]
fn a_matrix_that_needs_squarings_is_still_enclosed() {
    check_closed_form(
        DMatrix::from_row_slice(2, 2, &[-1.3, 0.9, -0.6, 0.4]),
        1e-12,
    );
}

#[test]
fn the_zoh_of_the_double_integrator_is_exact() {
    let a = IntervalMatrix::from_points(&DMatrix::from_row_slice(2, 2, &[0.0, 1.0, 0.0, 0.0]));
    let b = IntervalMatrix::from_points(&DMatrix::from_row_slice(2, 1, &[0.0, 1.0]));
    let ts = 0.5;
    let (ad, bd) = zoh_enclosure(&a, &b, ts).unwrap_or_else(|error| panic!("{error}"));
    // Ad = [[1, Ts], [0, 1]], Bd = [Ts²/2, Ts], all exact in binary.
    assert_eq!(ad.get(0, 1), Interval::point(ts));
    assert_eq!(ad.get(1, 0), Interval::point(0.0));
    assert_eq!(bd.get(0, 0), Interval::point(ts * ts / 2.0));
    assert_eq!(bd.get(1, 0), Interval::point(ts));
}

#[test]
fn a_structural_zero_column_stays_an_exact_unit_column() {
    // x1 feeds nothing: column 1 of A is zero, so column 1 of e^A is exactly e_1.
    let a = DMatrix::from_row_slice(3, 3, &[0.3, 0.0, 1.1, -0.7, 0.0, 0.2, 0.5, 0.0, -0.4]);
    let enclosure = expm_enclosure(&IntervalMatrix::from_points(&(a * 4.0)))
        .unwrap_or_else(|error| panic!("{error}"));
    for i in 0..3 {
        let expected = if i == 1 { 1.0 } else { 0.0 };
        assert_eq!(
            enclosure.get(i, 1),
            Interval::point(expected),
            "entry ({i}, 1)"
        );
    }
}

#[test]
fn bad_input_is_an_error_not_a_panic() {
    let square = IntervalMatrix::from_points(&DMatrix::zeros(2, 2));
    let column = IntervalMatrix::from_points(&DMatrix::zeros(2, 1));
    assert!(expm_enclosure(&column).is_err());
    assert!(zoh_enclosure(&square, &column, 0.0).is_err());
    assert!(zoh_enclosure(&square, &column, f64::NAN).is_err());
    let unbounded = IntervalMatrix::from_fn(1, 1, |_, _| Interval::ENTIRE);
    assert!(expm_enclosure(&unbounded).is_err());
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(32))]

    #[test]
    fn the_enclosure_contains_the_exact_exponential_and_the_f64_expm(
        entries in proptest::collection::vec(-0.8f64..0.8, 9)
    ) {
        let x = DMatrix::from_row_slice(3, 3, &entries);
        let enclosure = expm_enclosure(&IntervalMatrix::from_points(&x))
            .map_err(|e| TestCaseError::fail(e.to_string()))?;
        let (exact, tail) = reference(&x);
        prop_assert!(encloses(&enclosure, &exact, &tail), "misses e^X for {}", x);
        let approximate = expm(&x).map_err(|e| TestCaseError::fail(e.to_string()))?;
        prop_assert!(enclosure.contains(&approximate), "misses the f64 expm for {}", x);
        prop_assert!(enclosure.max_width() <= 1e-12, "width {}", enclosure.max_width());
    }
}
