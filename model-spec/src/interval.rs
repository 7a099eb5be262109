//! Sound closed real intervals with outward rounding.
//!
//! Every operation returns an interval that contains the exact real result of
//! the operation applied to every pair (or tuple) of reals in its operands,
//! and also the `f64` result that the scalar evaluator computes for floats in
//! the operands. Correctly rounded IEEE operations (`+ - * / sqrt`) are widened
//! by one ulp per bound; library transcendental functions, which are accurate
//! to about one ulp but not correctly rounded, are widened by two.
//!
//! Bounds may be infinite (an unbounded interval), never NaN: any NaN that
//! would appear in a bound (e.g. from `inf - inf`) widens that bound to the
//! corresponding infinity, which is always sound.

use std::f64::consts::{FRAC_PI_2, PI};
use std::fmt;
use std::ops::{Add, Mul, Neg, Sub};

/// A closed real interval `[lo, hi]` with `lo <= hi`.
///
/// The fields are public for convenient reading and pattern matching;
/// construct through [`Interval::new`] (or the other constructors) to keep the
/// invariant `lo <= hi`, neither NaN.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Interval {
    /// Lower bound (may be `-inf`).
    pub lo: f64,
    /// Upper bound (may be `+inf`).
    pub hi: f64,
}

/// Why an interval operation has no sound finite enclosure.
#[derive(Clone, Copy, Debug, PartialEq, thiserror::Error)]
pub enum IntervalError {
    /// The divisor interval contains zero.
    #[error("division by an interval containing zero: {divisor}")]
    DivisionByZero {
        /// The offending divisor.
        divisor: Interval,
    },
    /// `sqrt` of an interval reaching below zero.
    #[error("sqrt of an interval reaching below zero: {arg}")]
    SqrtOfNegative {
        /// The offending argument.
        arg: Interval,
    },
    /// `tan` of an interval that may contain a pole (an odd multiple of pi/2),
    /// or that is too wide or too large in magnitude to rule one out.
    #[error("tan of an interval that may contain a pole: {arg}")]
    TanPole {
        /// The offending argument.
        arg: Interval,
    },
    /// An operand has a NaN bound or `lo > hi` (only possible by writing the
    /// public fields directly).
    #[error("invalid interval operand: {operand}")]
    InvalidOperand {
        /// The malformed operand.
        operand: Interval,
    },
}

/// Beyond this magnitude, locating multiples of pi in `f64` is too imprecise
/// to be useful, so trigonometric functions give up (sin/cos return [-1, 1]).
const TRIG_ARGUMENT_LIMIT: f64 = 1e9;

/// Ulps by which results of library (not correctly rounded) functions widen.
const LIBM_ULPS: u32 = 2;

fn down(x: f64) -> f64 {
    if x.is_nan() {
        f64::NEG_INFINITY
    } else {
        x.next_down()
    }
}

fn up(x: f64) -> f64 {
    if x.is_nan() {
        f64::INFINITY
    } else {
        x.next_up()
    }
}

fn down_ulps(mut x: f64, ulps: u32) -> f64 {
    for _ in 0..ulps {
        x = down(x);
    }
    x
}

fn up_ulps(mut x: f64, ulps: u32) -> f64 {
    for _ in 0..ulps {
        x = up(x);
    }
    x
}

/// Product with the interval convention `0 * inf = 0` (an infinite bound
/// stands for arbitrarily large reals, and zero times any real is zero).
fn mul_bound(a: f64, b: f64) -> f64 {
    if a == 0.0 || b == 0.0 { 0.0 } else { a * b }
}

/// `a^n` for `a >= 0`, rounded up (each partial product rounded up).
fn pow_nonneg_up(a: f64, n: u32) -> f64 {
    let mut result = 1.0;
    let mut base = a;
    let mut exponent = n;
    while exponent > 0 {
        if exponent & 1 == 1 {
            result = up(mul_bound(result, base));
        }
        exponent >>= 1;
        if exponent > 0 {
            base = up(mul_bound(base, base));
        }
    }
    result
}

/// `a^n` for `a >= 0`, rounded down (never below zero).
fn pow_nonneg_down(a: f64, n: u32) -> f64 {
    let mut result: f64 = 1.0;
    let mut base = a;
    let mut exponent = n;
    while exponent > 0 {
        if exponent & 1 == 1 {
            result = down(mul_bound(result, base)).max(0.0);
        }
        exponent >>= 1;
        if exponent > 0 {
            base = down(mul_bound(base, base)).max(0.0);
        }
    }
    result
}

/// Whether `[lo, hi]` may contain `offset + k * period` for some integer `k`.
/// Conservative: answers `true` when floating-point error makes it unsure.
/// Requires finite bounds of moderate magnitude (see [`TRIG_ARGUMENT_LIMIT`]).
fn may_contain_lattice_point(lo: f64, hi: f64, offset: f64, period: f64) -> bool {
    let t_lo = (lo - offset) / period;
    let t_hi = (hi - offset) / period;
    // The computed t values are off by a few ulps of |t| plus the error of the
    // f64 approximations of pi; this margin dwarfs both.
    let margin = 1e-9 + 1e-13 * t_lo.abs().max(t_hi.abs());
    (t_lo - margin).ceil() <= (t_hi + margin).floor()
}

impl Interval {
    /// The whole real line `[-inf, inf]`.
    pub const ENTIRE: Interval = Interval {
        lo: f64::NEG_INFINITY,
        hi: f64::INFINITY,
    };

    /// `[lo, hi]`, or `None` if either bound is NaN or `lo > hi`.
    pub fn new(lo: f64, hi: f64) -> Option<Interval> {
        (lo <= hi).then_some(Interval { lo, hi })
    }

    /// The degenerate interval `[x, x]`; a NaN `x` gives [`Interval::ENTIRE`]
    /// (nothing is known about it).
    pub fn point(x: f64) -> Interval {
        if x.is_nan() {
            Interval::ENTIRE
        } else {
            Interval { lo: x, hi: x }
        }
    }

    /// `[-|r|, |r|]`; a NaN `r` gives [`Interval::ENTIRE`].
    pub fn symmetric(r: f64) -> Interval {
        if r.is_nan() {
            Interval::ENTIRE
        } else {
            Interval {
                lo: -r.abs(),
                hi: r.abs(),
            }
        }
    }

    /// Builds `[lo, hi]` from bounds that are already rounded outward,
    /// replacing NaN bounds by the matching infinity.
    fn from_rounded(lo: f64, hi: f64) -> Interval {
        let lo = if lo.is_nan() { f64::NEG_INFINITY } else { lo };
        let hi = if hi.is_nan() { f64::INFINITY } else { hi };
        if lo <= hi {
            Interval { lo, hi }
        } else {
            Interval::ENTIRE
        }
    }

    /// Rounds nearest-rounded bounds of a correctly rounded operation outward.
    fn outward(lo: f64, hi: f64) -> Interval {
        Interval::from_rounded(down(lo), up(hi))
    }

    /// Rounds bounds computed by a library function outward by [`LIBM_ULPS`].
    fn outward_libm(lo: f64, hi: f64) -> Interval {
        Interval::from_rounded(down_ulps(lo, LIBM_ULPS), up_ulps(hi, LIBM_ULPS))
    }

    fn is_valid(self) -> bool {
        self.lo <= self.hi
    }

    fn check(self) -> Result<Interval, IntervalError> {
        if self.is_valid() {
            Ok(self)
        } else {
            Err(IntervalError::InvalidOperand { operand: self })
        }
    }

    /// `hi - lo` (rounded to nearest; `inf` for unbounded intervals).
    pub fn width(self) -> f64 {
        self.hi - self.lo
    }

    /// A point inside the interval near its middle: finite whenever the
    /// interval contains a finite number (`0` for [`Interval::ENTIRE`]).
    pub fn mid(self) -> f64 {
        let lo = self.lo.max(-f64::MAX);
        let hi = self.hi.min(f64::MAX);
        // Halving first avoids overflow; clamping repairs subnormal rounding.
        (lo / 2.0 + hi / 2.0).clamp(lo.min(hi), hi.max(lo))
    }

    /// Whether `x` lies in the interval (`false` for NaN).
    pub fn contains(self, x: f64) -> bool {
        self.lo <= x && x <= self.hi
    }

    /// Whether `other` is a subset of `self`.
    pub fn contains_interval(self, other: Interval) -> bool {
        self.lo <= other.lo && other.hi <= self.hi
    }

    /// The smallest interval containing both.
    pub fn hull(self, other: Interval) -> Interval {
        Interval {
            lo: self.lo.min(other.lo),
            hi: self.hi.max(other.hi),
        }
    }

    /// The common part, or `None` if disjoint.
    pub fn intersect(self, other: Interval) -> Option<Interval> {
        Interval::new(self.lo.max(other.lo), self.hi.min(other.hi))
    }

    /// The magnitude `max |x|` over the interval.
    pub fn mag(self) -> f64 {
        self.lo.abs().max(self.hi.abs())
    }

    /// Whether both bounds are finite.
    pub fn is_finite(self) -> bool {
        self.lo.is_finite() && self.hi.is_finite()
    }

    /// Splits at [`Interval::mid`] into two halves sharing the midpoint.
    pub fn bisect(self) -> (Interval, Interval) {
        let m = self.mid();
        (
            Interval::from_rounded(self.lo, m),
            Interval::from_rounded(m, self.hi),
        )
    }

    /// Splits into `n` (at least one) consecutive pieces of nearly equal width
    /// whose union is exactly `self`; neighbours share an endpoint.
    /// An unbounded interval is returned whole.
    pub fn split(self, n: usize) -> Vec<Interval> {
        let n = n.max(1);
        if n == 1 || !self.is_finite() || !self.is_valid() {
            return vec![self];
        }
        let width = self.width();
        let mut pieces = Vec::with_capacity(n);
        let mut start = self.lo;
        for i in 1..=n {
            let end = if i == n {
                self.hi
            } else if width.is_finite() {
                // Multiplying before dividing keeps simple splits exact.
                (self.lo + width * i as f64 / n as f64).clamp(start, self.hi)
            } else {
                // The width overflows; a convex combination cannot.
                let t = i as f64 / n as f64;
                (self.lo * (1.0 - t) + self.hi * t).clamp(start, self.hi)
            };
            pieces.push(Interval { lo: start, hi: end });
            start = end;
        }
        pieces
    }

    /// Quotient `self / other`; fails if `other` contains zero.
    // Fallible, so deliberately not `std::ops::Div`.
    #[allow(clippy::should_implement_trait)]
    pub fn div(self, other: Interval) -> Result<Interval, IntervalError> {
        let (a, b) = (self.check()?, other.check()?);
        if b.contains(0.0) {
            return Err(IntervalError::DivisionByZero { divisor: b });
        }
        let corners = [a.lo / b.lo, a.lo / b.hi, a.hi / b.lo, a.hi / b.hi];
        if corners.iter().any(|c| c.is_nan()) {
            // Only `inf / inf`: give up precision, keep soundness.
            return Ok(Interval::ENTIRE);
        }
        let lo = corners.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = corners.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        Ok(Interval::outward(lo, hi))
    }

    /// Integer power. Even powers are tight around zero (`[-2,3]^2 = [0,9]`);
    /// `x^0 = 1` for every `x`; negative powers divide one by the positive
    /// power and so fail if the interval contains zero.
    pub fn powi(self, n: i32) -> Result<Interval, IntervalError> {
        let x = self.check()?;
        if n == 0 {
            return Ok(Interval::point(1.0));
        }
        let magnitude = n.unsigned_abs();
        let positive = if magnitude % 2 == 1 {
            // Odd power: increasing, and odd-symmetric.
            let signed_down = |v: f64| {
                if v >= 0.0 {
                    pow_nonneg_down(v, magnitude)
                } else {
                    -pow_nonneg_up(-v, magnitude)
                }
            };
            let signed_up = |v: f64| {
                if v >= 0.0 {
                    pow_nonneg_up(v, magnitude)
                } else {
                    -pow_nonneg_down(-v, magnitude)
                }
            };
            Interval::from_rounded(signed_down(x.lo), signed_up(x.hi))
        } else if x.lo >= 0.0 {
            Interval::from_rounded(
                pow_nonneg_down(x.lo, magnitude),
                pow_nonneg_up(x.hi, magnitude),
            )
        } else if x.hi <= 0.0 {
            Interval::from_rounded(
                pow_nonneg_down(-x.hi, magnitude),
                pow_nonneg_up(-x.lo, magnitude),
            )
        } else {
            Interval::from_rounded(0.0, pow_nonneg_up(x.mag(), magnitude))
        };
        if n > 0 {
            Ok(positive)
        } else {
            Interval::point(1.0).div(positive)
        }
    }

    /// Square root; fails if the interval reaches below zero.
    pub fn sqrt(self) -> Result<Interval, IntervalError> {
        let x = self.check()?;
        if x.lo < 0.0 {
            return Err(IntervalError::SqrtOfNegative { arg: x });
        }
        Ok(Interval::from_rounded(
            down(x.lo.sqrt()).max(0.0),
            up(x.hi.sqrt()),
        ))
    }

    /// `{ |x| }`, exact.
    pub fn abs(self) -> Interval {
        if self.lo >= 0.0 {
            self
        } else if self.hi <= 0.0 {
            -self
        } else {
            Interval {
                lo: 0.0,
                hi: self.mag(),
            }
        }
    }

    /// `{ min(x, y) }`, exact.
    pub fn min(self, other: Interval) -> Interval {
        Interval {
            lo: self.lo.min(other.lo),
            hi: self.hi.min(other.hi),
        }
    }

    /// `{ max(x, y) }`, exact.
    pub fn max(self, other: Interval) -> Interval {
        Interval {
            lo: self.lo.max(other.lo),
            hi: self.hi.max(other.hi),
        }
    }

    /// `{ min(max(x, lo), hi) }`, exact. This is the definition of `clamp` in
    /// the expression language, total even when `lo > hi` (then it is `hi`).
    pub fn clamp(self, lo: Interval, hi: Interval) -> Interval {
        self.max(lo).min(hi)
    }

    /// Saturation `clamp(x, -limit, limit)`, exact.
    pub fn sat(self, limit: Interval) -> Interval {
        self.clamp(-limit, limit)
    }

    /// Sine, tight: bounds reach ±1 exactly when a maximum or minimum of sine
    /// may lie inside (with an outward margin), otherwise sine is monotone and
    /// the endpoint values are used.
    pub fn sin(self) -> Interval {
        self.periodic_unit(|v| v.sin(), FRAC_PI_2, -FRAC_PI_2)
    }

    /// Cosine, tight in the same way as [`Interval::sin`].
    pub fn cos(self) -> Interval {
        self.periodic_unit(|v| v.cos(), 0.0, PI)
    }

    /// Shared sin/cos enclosure given the phases of the maxima and minima.
    fn periodic_unit(self, f: impl Fn(f64) -> f64, max_phase: f64, min_phase: f64) -> Interval {
        let full = Interval { lo: -1.0, hi: 1.0 };
        if !self.is_valid()
            || !self.is_finite()
            || self.mag() > TRIG_ARGUMENT_LIMIT
            || self.width() >= 2.0 * PI
        {
            return full;
        }
        let period = 2.0 * PI;
        let has_max = may_contain_lattice_point(self.lo, self.hi, max_phase, period);
        let has_min = may_contain_lattice_point(self.lo, self.hi, min_phase, period);
        let (f_lo, f_hi) = (f(self.lo), f(self.hi));
        let widened = Interval::outward_libm(f_lo.min(f_hi), f_lo.max(f_hi));
        Interval {
            lo: if has_min { -1.0 } else { widened.lo.max(-1.0) },
            hi: if has_max { 1.0 } else { widened.hi.min(1.0) },
        }
    }

    /// Tangent; fails if the interval may contain a pole (odd multiple of
    /// pi/2, with an outward margin), is unbounded, or exceeds 1e9 in
    /// magnitude.
    pub fn tan(self) -> Result<Interval, IntervalError> {
        let x = self.check()?;
        if !x.is_finite()
            || x.mag() > TRIG_ARGUMENT_LIMIT
            || x.width() >= PI
            || may_contain_lattice_point(x.lo, x.hi, FRAC_PI_2, PI)
        {
            return Err(IntervalError::TanPole { arg: x });
        }
        // No pole inside: tan is increasing on the whole interval.
        Ok(Interval::outward_libm(x.lo.tan(), x.hi.tan()))
    }

    /// Four-quadrant arctangent `atan2(y, x)` over all `y` in `self` and `x`
    /// in `x`, as `f64::atan2` defines it (values in `[-pi, pi]`).
    ///
    /// Policy: when the box touches the negative x axis or the origin (`y`
    /// contains 0 and `x` contains a value `<= 0`), the branch cut at ±pi (and
    /// the undefined direction at the origin, where `f64::atan2` still returns
    /// a value) make the result the full `[-pi, pi]` (rounded outward) rather
    /// than an error. Otherwise the box lies in a region where atan2 is
    /// continuous and its extremes are at corners. Only fails for malformed
    /// operands.
    pub fn atan2(self, x: Interval) -> Result<Interval, IntervalError> {
        let y = self.check()?;
        let x = x.check()?;
        let pi_up = PI.next_up();
        let full = Interval {
            lo: -pi_up,
            hi: pi_up,
        };
        if y.contains(0.0) && x.lo <= 0.0 {
            return Ok(full);
        }
        // The box does not contain the origin and does not cross the cut, so
        // the angles it spans form an arc whose ends are attained at corners.
        let corners = [
            y.lo.atan2(x.lo),
            y.lo.atan2(x.hi),
            y.hi.atan2(x.lo),
            y.hi.atan2(x.hi),
        ];
        if corners.iter().any(|c| c.is_nan()) {
            return Ok(full);
        }
        let lo = corners.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = corners.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let widened = Interval::outward_libm(lo, hi);
        Ok(Interval {
            lo: widened.lo.max(-pi_up),
            hi: widened.hi.min(pi_up),
        })
    }
}

impl fmt::Display for Interval {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "[{:?}, {:?}]", self.lo, self.hi)
    }
}

impl Add for Interval {
    type Output = Interval;

    fn add(self, other: Interval) -> Interval {
        Interval::outward(self.lo + other.lo, self.hi + other.hi)
    }
}

impl Sub for Interval {
    type Output = Interval;

    fn sub(self, other: Interval) -> Interval {
        Interval::outward(self.lo - other.hi, self.hi - other.lo)
    }
}

impl Mul for Interval {
    type Output = Interval;

    fn mul(self, other: Interval) -> Interval {
        let corners = [
            mul_bound(self.lo, other.lo),
            mul_bound(self.lo, other.hi),
            mul_bound(self.hi, other.lo),
            mul_bound(self.hi, other.hi),
        ];
        if corners.iter().any(|c| c.is_nan()) {
            return Interval::ENTIRE;
        }
        let lo = corners.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = corners.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        Interval::outward(lo, hi)
    }
}

impl Neg for Interval {
    type Output = Interval;

    fn neg(self) -> Interval {
        Interval {
            lo: -self.hi,
            hi: -self.lo,
        }
    }
}
