//! Soundness and tightness of interval arithmetic.
//!
//! Exact checks use fused multiply-add and two-sum, whose results reveal the
//! sign of an exact real residual, so "the true real result is inside" is
//! tested without trusting any rounding.

use std::f64::consts::{FRAC_PI_2, FRAC_PI_4, PI};

use model_spec::interval::{Interval, IntervalError};
use proptest::prelude::*;

fn iv(lo: f64, hi: f64) -> Interval {
    Interval::new(lo, hi).unwrap_or(Interval::ENTIRE)
}

/// The exact error `e` with `a + b = s + e` (Knuth's two-sum).
fn two_sum(a: f64, b: f64) -> (f64, f64) {
    let s = a + b;
    let b_virtual = s - a;
    let a_virtual = s - b_virtual;
    (s, (a - a_virtual) + (b - b_virtual))
}

/// Whether the exact real `a + b` lies in `result` (for moderate values).
fn exact_sum_inside(a: f64, b: f64, result: Interval) -> bool {
    let (s, e) = two_sum(a, b);
    // lo <= s + e  <=>  lo - s <= e, and lo - s is exact because lo and s
    // are within a factor of two of each other.
    (result.lo - s) <= e && e <= (result.hi - s)
}

#[test]
fn constructors_and_queries() {
    assert_eq!(Interval::new(2.0, 1.0), None);
    assert_eq!(Interval::new(f64::NAN, 1.0), None);
    assert_eq!(Interval::new(1.0, 1.0), Some(Interval::point(1.0)));
    assert_eq!(Interval::point(f64::NAN), Interval::ENTIRE);
    assert_eq!(Interval::symmetric(-2.0), iv(-2.0, 2.0));
    let x = iv(-1.0, 3.0);
    assert_eq!(x.width(), 4.0);
    assert_eq!(x.mid(), 1.0);
    assert_eq!(x.mag(), 3.0);
    assert!(x.contains(-1.0) && x.contains(3.0) && !x.contains(3.5) && !x.contains(f64::NAN));
    assert!(x.contains_interval(iv(0.0, 1.0)) && !x.contains_interval(iv(0.0, 4.0)));
    assert_eq!(x.hull(iv(5.0, 6.0)), iv(-1.0, 6.0));
    assert_eq!(x.intersect(iv(2.0, 6.0)), Some(iv(2.0, 3.0)));
    assert_eq!(x.intersect(iv(4.0, 6.0)), None);
    assert_eq!(x.bisect(), (iv(-1.0, 1.0), iv(1.0, 3.0)));
    assert!(x.is_finite() && !Interval::ENTIRE.is_finite());
    assert_eq!(Interval::ENTIRE.mid(), 0.0);
    assert!(iv(5.0, f64::INFINITY).mid().is_finite());
    let tiny = Interval::point(f64::from_bits(1));
    assert!(tiny.contains(tiny.mid()));
}

#[test]
fn split_covers_exactly() {
    let x = iv(-1.0, 2.0);
    let pieces = x.split(3);
    assert_eq!(pieces, vec![iv(-1.0, 0.0), iv(0.0, 1.0), iv(1.0, 2.0)]);
    assert_eq!(x.split(0), vec![x]);
    assert_eq!(Interval::ENTIRE.split(4), vec![Interval::ENTIRE]);
    let huge = iv(-f64::MAX, f64::MAX).split(7);
    assert_eq!(huge.len(), 7);
    assert_eq!(huge.first().map(|p| p.lo), Some(-f64::MAX));
    assert_eq!(huge.last().map(|p| p.hi), Some(f64::MAX));
    assert!(huge.windows(2).all(|w| w[0].hi == w[1].lo));
    assert!(huge.iter().all(|p| p.lo <= p.hi && p.is_finite()));
}

#[test]
fn arithmetic_rounds_outward() {
    let (a, b) = (Interval::point(0.1), Interval::point(0.2));
    assert!(exact_sum_inside(0.1, 0.2, a + b));
    assert!(exact_sum_inside(0.1, -0.2, a - b));
    // lo <= 0.1*0.2 <= hi checked by the sign of exact fused residuals.
    let product = a * b;
    assert!(0.1f64.mul_add(0.2, -product.lo) >= 0.0);
    assert!(0.1f64.mul_add(0.2, -product.hi) <= 0.0);
    let third = Interval::point(1.0).div(Interval::point(3.0));
    let Ok(third) = third else {
        panic!("{third:?}");
    };
    assert!(third.lo.mul_add(3.0, -1.0) <= 0.0 && third.hi.mul_add(3.0, -1.0) >= 0.0);
    assert!(third.lo < third.hi);
    let root = Interval::point(2.0).sqrt();
    let Ok(root) = root else {
        panic!("{root:?}");
    };
    assert!(root.lo.mul_add(root.lo, -2.0) <= 0.0 && root.hi.mul_add(root.hi, -2.0) >= 0.0);
    // Overflow rounds to infinity rather than wrapping or saturating low.
    let big = Interval::point(f64::MAX);
    assert_eq!((big + big).hi, f64::INFINITY);
    assert_eq!((big + big).lo, f64::MAX);
    // inf - inf and 0 * inf are handled without NaN.
    assert_eq!(Interval::ENTIRE - Interval::ENTIRE, Interval::ENTIRE);
    let unbounded = iv(0.0, f64::INFINITY) * iv(0.0, 1.0);
    assert!(unbounded.contains(0.0) && unbounded.hi == f64::INFINITY && !unbounded.lo.is_nan());
}

#[test]
fn powers_are_tight_and_sound() {
    let square = iv(-2.0, 3.0).powi(2);
    assert!(matches!(square, Ok(s) if s.lo == 0.0 && s.contains(9.0) && s.hi < 9.0 + 1e-12));
    let cube = iv(-3.0, 2.0).powi(3);
    assert!(
        matches!(cube, Ok(c) if c.contains(-27.0) && c.contains(8.0) && c.width() < 35.0 + 1e-12)
    );
    let negative_base = iv(-2.0, -1.0).powi(2);
    assert!(matches!(negative_base, Ok(s) if s.contains(1.0) && s.contains(4.0) && s.lo > 0.99));
    let reciprocal = iv(2.0, 4.0).powi(-1);
    assert!(
        matches!(reciprocal, Ok(r) if r.contains(0.25) && r.contains(0.5) && r.width() < 0.25 + 1e-12)
    );
    assert_eq!(iv(-5.0, 5.0).powi(0), Ok(Interval::point(1.0)));
    assert!(matches!(
        iv(-1.0, 1.0).powi(-2),
        Err(IntervalError::DivisionByZero { .. })
    ));
    // 0.1^3 exactly: lo <= 0.1*0.1*0.1 <= hi via an exact residual chain.
    let cube = Interval::point(0.1).powi(3);
    let Ok(cube) = cube else {
        panic!("{cube:?}");
    };
    let square_hi = 0.1f64 * 0.1;
    let square_err = 0.1f64.mul_add(0.1, -square_hi); // 0.1^2 = square_hi + square_err
    // 0.1^3 = square_hi*0.1 + square_err*0.1; compare against the bounds.
    let residual_lo = square_hi.mul_add(0.1, -cube.lo) + square_err * 0.1;
    let residual_hi = square_hi.mul_add(0.1, -cube.hi) + square_err * 0.1;
    assert!(residual_lo >= 0.0 && residual_hi <= 0.0);
    assert!(iv(-1.0, 1.0).powi(i32::MIN).is_err());
    assert!(matches!(iv(2.0, 3.0).powi(i32::MAX), Ok(p) if p.hi == f64::INFINITY));
}

#[test]
fn division_and_sqrt_errors() {
    assert!(matches!(
        iv(1.0, 2.0).div(iv(-1.0, 1.0)),
        Err(IntervalError::DivisionByZero { .. })
    ));
    assert!(matches!(
        iv(1.0, 2.0).div(iv(0.0, 1.0)),
        Err(IntervalError::DivisionByZero { .. })
    ));
    assert!(
        matches!(iv(1.0, 2.0).div(iv(-4.0, -2.0)), Ok(q) if q.contains(-1.0) && q.contains(-0.25))
    );
    assert!(matches!(
        iv(-1.0, 4.0).sqrt(),
        Err(IntervalError::SqrtOfNegative { .. })
    ));
    assert!(
        matches!(iv(4.0, 9.0).sqrt(), Ok(r) if r.contains(2.0) && r.contains(3.0) && r.width() < 1.0 + 1e-12)
    );
    let malformed = Interval { lo: 1.0, hi: 0.0 };
    assert!(matches!(
        malformed.sqrt(),
        Err(IntervalError::InvalidOperand { .. })
    ));
    let message = iv(1.0, 2.0).div(iv(-1.0, 1.0)).err().map(|e| e.to_string());
    assert_eq!(
        message.as_deref(),
        Some("division by an interval containing zero: [-1.0, 1.0]")
    );
}

#[test]
fn piecewise_functions_are_exact() {
    let x = iv(-3.0, 2.0);
    assert_eq!(x.abs(), iv(0.0, 3.0));
    assert_eq!(iv(-3.0, -2.0).abs(), iv(2.0, 3.0));
    assert_eq!(x.min(iv(0.0, 1.0)), iv(-3.0, 1.0));
    assert_eq!(x.max(iv(0.0, 1.0)), iv(0.0, 2.0));
    assert_eq!(x.clamp(iv(-1.0, -1.0), iv(1.0, 1.0)), iv(-1.0, 1.0));
    assert_eq!(x.sat(iv(0.5, 1.0)), iv(-1.0, 1.0));
    // lo > hi: clamp is min(max(x, lo), hi) = hi.
    assert_eq!(
        Interval::point(0.0).clamp(iv(2.0, 2.0), iv(1.0, 1.0)),
        iv(1.0, 1.0)
    );
}

#[test]
fn sin_and_cos_find_extrema() {
    // Maxima inside: bounds reach exactly +-1.
    assert_eq!(iv(0.0, PI).sin().hi, 1.0);
    assert_eq!(iv(FRAC_PI_4, 3.0 * FRAC_PI_4).sin().hi, 1.0);
    assert_eq!(iv(4.0, 5.0).sin().lo, -1.0);
    assert_eq!(iv(-0.1, 0.1).cos().hi, 1.0);
    assert_eq!(iv(3.0, 3.5).cos().lo, -1.0);
    assert_eq!(Interval::point(FRAC_PI_2).sin().hi, 1.0);
    // Monotone pieces are tight (within a few ulps of the endpoint values).
    let s = iv(0.1, 0.2).sin();
    assert!(s.contains(0.1f64.sin()) && s.contains(0.2f64.sin()));
    assert!(s.width() < 0.2f64.sin() - 0.1f64.sin() + 1e-15);
    let c = iv(0.1, 0.2).cos();
    assert!(c.hi < 1.0 && c.width() < 0.1f64.cos() - 0.2f64.cos() + 1e-15);
    // Just past the maximum: monotone again, not rounded up to 1.
    let past = iv(FRAC_PI_2 + 1e-7, 2.0).sin();
    assert!(past.hi < 1.0 && past.contains((FRAC_PI_2 + 1e-7).sin()));
    // Wide, unbounded or huge arguments give the full range.
    for x in [iv(0.0, 7.0), Interval::ENTIRE, iv(1e10, 1e10 + 1.0)] {
        assert_eq!(x.sin(), iv(-1.0, 1.0));
        assert_eq!(x.cos(), iv(-1.0, 1.0));
    }
    // Far from zero the extremum search is still right.
    let k = 1000.0;
    let around_max = iv(
        FRAC_PI_2 + 2.0 * PI * k - 0.01,
        FRAC_PI_2 + 2.0 * PI * k + 0.01,
    );
    assert_eq!(around_max.sin().hi, 1.0);
    assert!(around_max.sin().lo > 0.99);
}

#[test]
fn tan_rejects_poles() {
    assert!(
        matches!(iv(-1.0, 1.0).tan(), Ok(t) if t.contains(1.0f64.tan()) && t.contains(-(1.0f64.tan())))
    );
    assert!(
        matches!(iv(2.0, 4.0).tan(), Ok(t) if t.contains(2.0f64.tan()) && t.contains(4.0f64.tan()))
    );
    for x in [
        iv(1.0, 2.0),
        Interval::point(FRAC_PI_2),
        iv(0.0, 4.0),
        Interval::ENTIRE,
        iv(-2.0, -1.0),
    ] {
        assert!(matches!(x.tan(), Err(IntervalError::TanPole { .. })), "{x}");
    }
}

#[test]
fn atan2_policy() {
    let full = |r: Result<Interval, IntervalError>| matches!(r, Ok(a) if a.lo <= -PI && a.hi >= PI && a.lo > -PI - 1e-15 && a.hi < PI + 1e-15);
    // Branch cut (negative x axis) and origin: the full range.
    assert!(full(iv(-1.0, 1.0).atan2(iv(-2.0, -1.0))));
    assert!(full(iv(0.0, 1.0).atan2(iv(-2.0, -1.0))));
    assert!(full(iv(-1.0, 1.0).atan2(iv(-1.0, 1.0))));
    assert!(full(iv(-1.0, 1.0).atan2(iv(0.0, 1.0))));
    assert!(full(Interval::point(0.0).atan2(Interval::point(0.0))));
    // Right half plane: tight around +-pi/4.
    let right = iv(-1.0, 1.0).atan2(iv(1.0, 2.0));
    assert!(
        matches!(right, Ok(a) if a.contains(FRAC_PI_4) && a.contains(-FRAC_PI_4) && a.width() < FRAC_PI_2 + 1e-14)
    );
    // Second quadrant: continuous, corners give the range.
    let second = iv(1.0, 2.0).atan2(iv(-2.0, -1.0));
    assert!(
        matches!(second, Ok(a) if a.contains(1.0f64.atan2(-1.0)) && a.contains(2.0f64.atan2(-1.0)) && a.contains(1.0f64.atan2(-2.0)) && a.hi < PI)
    );
    // Upper half plane straddling x = 0.
    let upper = iv(1.0, 2.0).atan2(iv(-1.0, 1.0));
    assert!(
        matches!(upper, Ok(a) if a.contains(FRAC_PI_2) && a.contains(1.0f64.atan2(1.0)) && a.contains(1.0f64.atan2(-1.0)))
    );
    // Unbounded boxes use the limits.
    let corner = iv(1.0, f64::INFINITY).atan2(iv(1.0, f64::INFINITY));
    assert!(matches!(corner, Ok(a) if a.contains(0.0) && a.contains(FRAC_PI_2)));
}

/// An interval in [-8, 8] (sometimes a point, sometimes touching zero).
fn interval_strategy() -> impl Strategy<Value = Interval> {
    prop_oneof![
        (-8.0..8.0f64, 0.0..8.0f64).prop_map(|(lo, w)| iv(lo, lo + w)),
        (-8.0..8.0f64).prop_map(Interval::point),
        (0.0..8.0f64).prop_map(|hi| iv(0.0, hi)),
        (-8.0..8.0f64, 0.0..1e-6f64).prop_map(|(lo, w)| iv(lo, lo + w)),
    ]
}

/// Points of `x` to test: endpoints, midpoint and an interior fraction.
fn samples(x: Interval, t: f64) -> [f64; 4] {
    let inner = (x.lo + t * (x.hi - x.lo)).clamp(x.lo, x.hi);
    [x.lo, x.hi, x.mid(), inner]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(4000))]

    #[test]
    fn every_operation_encloses_pointwise_results(
        x in interval_strategy(),
        y in interval_strategy(),
        t in 0.0..1.0f64,
        u in 0.0..1.0f64,
        n in -4i32..6,
    ) {
        for a in samples(x, t) {
            prop_assert!((-x).contains(-a));
            prop_assert!(x.abs().contains(a.abs()));
            prop_assert!(x.sin().contains(a.sin()), "sin {x} at {a}");
            prop_assert!(x.cos().contains(a.cos()), "cos {x} at {a}");
            if let Ok(r) = x.tan() {
                prop_assert!(r.contains(a.tan()), "tan {x} at {a}");
            }
            if let Ok(r) = x.sqrt() {
                prop_assert!(r.contains(a.sqrt()));
                prop_assert!(r.lo.max(0.0).mul_add(r.lo.max(0.0), -a) <= 0.0);
            }
            match x.powi(n) {
                Ok(r) => prop_assert!(r.contains(a.powi(n)), "{x}^{n} at {a}"),
                Err(_) => prop_assert!(n < 0 && (x.contains(0.0) || x.mag() < 1e-300)),
            }
            for b in samples(y, u) {
                prop_assert!((x + y).contains(a + b));
                prop_assert!(exact_sum_inside(a, b, x + y));
                prop_assert!((x - y).contains(a - b));
                prop_assert!(exact_sum_inside(a, -b, x - y));
                let product = x * y;
                prop_assert!(a.mul_add(b, -product.lo) >= 0.0 && a.mul_add(b, -product.hi) <= 0.0);
                match x.div(y) {
                    Ok(q) => {
                        prop_assert!(q.contains(a / b), "{x}/{y} at {a}/{b}");
                        // lo <= a/b <= hi  <=>  lo*b - a has the right sign.
                        let (lo_res, hi_res) = (q.lo.mul_add(b, -a), q.hi.mul_add(b, -a));
                        if b > 0.0 {
                            prop_assert!(lo_res <= 0.0 && hi_res >= 0.0);
                        } else {
                            prop_assert!(lo_res >= 0.0 && hi_res <= 0.0);
                        }
                    }
                    Err(_) => prop_assert!(y.contains(0.0)),
                }
                prop_assert!(x.min(y).contains(a.min(b)));
                prop_assert!(x.max(y).contains(a.max(b)));
                prop_assert!(x.sat(y).contains(a.max(-b).min(b)));
                prop_assert!(x.clamp(y, x).contains(a.max(b).min(a)));
                let angle = x.atan2(y);
                prop_assert!(matches!(angle, Ok(r) if r.contains(a.atan2(b))), "atan2 {x} {y} at {a} {b}: {angle:?}");
                prop_assert!(x.hull(y).contains(a) && x.hull(y).contains(b));
            }
        }
        let (left, right) = x.bisect();
        prop_assert!(left.hi == right.lo && left.lo == x.lo && right.hi == x.hi);
        let pieces = x.split(5);
        prop_assert!(pieces.windows(2).all(|w| w[0].hi == w[1].lo));
        prop_assert!(pieces.first().map(|p| p.lo) == Some(x.lo) && pieces.last().map(|p| p.hi) == Some(x.hi));
    }

    #[test]
    fn trig_extrema_match_dense_sampling(lo in -20.0..20.0f64, width in 0.0..7.0f64) {
        let x = iv(lo, lo + width);
        let (sin, cos) = (x.sin(), x.cos());
        let steps = 2000;
        let (mut sin_lo, mut sin_hi, mut cos_lo, mut cos_hi) = (1.0f64, -1.0f64, 1.0f64, -1.0f64);
        for i in 0..=steps {
            let a = (lo + width * f64::from(i) / f64::from(steps)).min(x.hi);
            prop_assert!(sin.contains(a.sin()) && cos.contains(a.cos()));
            sin_lo = sin_lo.min(a.sin());
            sin_hi = sin_hi.max(a.sin());
            cos_lo = cos_lo.min(a.cos());
            cos_hi = cos_hi.max(a.cos());
        }
        // Tightness: dense sampling comes within the sampling resolution.
        let slack = (width / f64::from(steps)).powi(2) + 1e-9;
        prop_assert!(sin.lo >= sin_lo - slack && sin.hi <= sin_hi + slack, "sin {x} = {sin}");
        prop_assert!(cos.lo >= cos_lo - slack && cos.hi <= cos_hi + slack, "cos {x} = {cos}");
    }
}
