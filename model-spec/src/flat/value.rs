//! The arithmetic a flat program runs on: [`Value`], implemented for `f64` and for the
//! sound [`Interval`], and the folded [`Constant`] that carries both.
//!
//! Each operation is the one the tree evaluators use, so that a program compiled with
//! [`super::Arithmetic::Exact`] reproduces them: `f64` as [`Expr::eval`](crate::expr::Expr::eval)
//! computes (plain IEEE operations and the platform's libm, `atan2` with `-0` read as `+0`,
//! `clamp(x, lo, hi) = min(max(x, lo), hi)`), intervals as
//! [`Expr::eval_interval`](crate::expr::Expr::eval_interval) (the outward-rounded
//! [`Interval`] operations).

use std::fmt;

use super::sin_cos::sin_cos;
use crate::expr::EvalError;
use crate::interval::Interval;

/// A number a flat program can compute with.
///
/// `f64` operations never fail: a non-finite result is found after the evaluation, on the
/// registers where it must show (see [`super::FlatProgram::run`]). Interval operations fail
/// where [`Interval`] has no sound enclosure (a divisor that may be zero, `sqrt` below
/// zero, a pole of `tan`), with the error [`Expr::eval_interval`](crate::expr::Expr::eval_interval)
/// gives.
pub trait Value: Copy + fmt::Debug + Send + Sync + 'static {
    /// Whether values enclose the exact real result (intervals). A program compiled with
    /// [`super::Arithmetic::Fused`] folds its coefficients with rounding and refuses such
    /// values.
    const ENCLOSES: bool;
    /// The value that registers hold before they are written.
    fn zero() -> Self;
    /// The folded constant in this arithmetic, or why it cannot be had.
    fn from_constant(constant: &Constant) -> Result<Self, EvalError>;
    /// `-a`.
    fn neg(self) -> Self;
    /// `a + b`.
    fn add(self, other: Self) -> Self;
    /// `a - b`.
    fn sub(self, other: Self) -> Self;
    /// `a * b`.
    fn mul(self, other: Self) -> Self;
    /// `a / b`.
    fn div(self, other: Self) -> Result<Self, EvalError>;
    /// `1 / a`.
    fn recip(self) -> Result<Self, EvalError>;
    /// `a ^ n`.
    fn powi(self, n: i32) -> Result<Self, EvalError>;
    /// `sin a`.
    fn sin(self) -> Self;
    /// `cos a`.
    fn cos(self) -> Self;
    /// `(sin a, cos a)` with one range reduction, for fused programs (to within an ulp of
    /// the library's).
    fn sin_cos(self) -> (Self, Self);
    /// `tan a`.
    fn tan(self) -> Result<Self, EvalError>;
    /// `atan2(self, x)`.
    fn atan2(self, x: Self) -> Result<Self, EvalError>;
    /// `sqrt a`.
    fn sqrt(self) -> Result<Self, EvalError>;
    /// `|a|`.
    fn abs(self) -> Self;
    /// `min(a, b)`.
    fn min(self, other: Self) -> Self;
    /// `max(a, b)`.
    fn max(self, other: Self) -> Self;
    /// `min(max(a, lo), hi)`.
    fn clamp(self, lo: Self, hi: Self) -> Self;
    /// Whether the value may stand as a result (`f64`: finite; intervals: always, as
    /// unbounded enclosures are results too).
    fn is_acceptable(self) -> bool;
}

impl Value for f64 {
    const ENCLOSES: bool = false;

    fn zero() -> f64 {
        0.0
    }

    fn from_constant(constant: &Constant) -> Result<f64, EvalError> {
        constant.value.clone()
    }

    #[inline]
    fn neg(self) -> f64 {
        -self
    }

    #[inline]
    fn add(self, other: f64) -> f64 {
        self + other
    }

    #[inline]
    fn sub(self, other: f64) -> f64 {
        self - other
    }

    #[inline]
    fn mul(self, other: f64) -> f64 {
        self * other
    }

    #[inline]
    fn div(self, other: f64) -> Result<f64, EvalError> {
        Ok(self / other)
    }

    #[inline]
    fn recip(self) -> Result<f64, EvalError> {
        Ok(1.0 / self)
    }

    #[inline]
    fn powi(self, n: i32) -> Result<f64, EvalError> {
        // `x^0 = 1` for every x, as the language defines it.
        Ok(if n == 0 { 1.0 } else { f64::powi(self, n) })
    }

    #[inline]
    fn sin(self) -> f64 {
        f64::sin(self)
    }

    #[inline]
    fn cos(self) -> f64 {
        f64::cos(self)
    }

    #[inline]
    fn sin_cos(self) -> (f64, f64) {
        sin_cos(self)
    }

    #[inline]
    fn tan(self) -> Result<f64, EvalError> {
        Ok(f64::tan(self))
    }

    #[inline]
    fn atan2(self, x: f64) -> Result<f64, EvalError> {
        // `+ 0.0` maps -0 to +0, as the language's atan2 does.
        Ok(f64::atan2(self + 0.0, x))
    }

    #[inline]
    fn sqrt(self) -> Result<f64, EvalError> {
        Ok(f64::sqrt(self))
    }

    #[inline]
    fn abs(self) -> f64 {
        f64::abs(self)
    }

    #[inline]
    fn min(self, other: f64) -> f64 {
        f64::min(self, other)
    }

    #[inline]
    fn max(self, other: f64) -> f64 {
        f64::max(self, other)
    }

    #[inline]
    fn clamp(self, lo: f64, hi: f64) -> f64 {
        // Not `f64::clamp`, which panics when lo > hi.
        f64::min(f64::max(self, lo), hi)
    }

    #[inline]
    fn is_acceptable(self) -> bool {
        self.is_finite()
    }
}

impl Value for Interval {
    const ENCLOSES: bool = true;

    fn zero() -> Interval {
        Interval::point(0.0)
    }

    fn from_constant(constant: &Constant) -> Result<Interval, EvalError> {
        constant.range.clone()
    }

    #[inline]
    fn neg(self) -> Interval {
        -self
    }

    #[inline]
    fn add(self, other: Interval) -> Interval {
        self + other
    }

    #[inline]
    fn sub(self, other: Interval) -> Interval {
        self - other
    }

    #[inline]
    fn mul(self, other: Interval) -> Interval {
        self * other
    }

    #[inline]
    fn div(self, other: Interval) -> Result<Interval, EvalError> {
        Ok(Interval::div(self, other)?)
    }

    #[inline]
    fn recip(self) -> Result<Interval, EvalError> {
        Ok(Interval::point(1.0).div(self)?)
    }

    #[inline]
    fn powi(self, n: i32) -> Result<Interval, EvalError> {
        Ok(Interval::powi(self, n)?)
    }

    #[inline]
    fn sin(self) -> Interval {
        Interval::sin(self)
    }

    #[inline]
    fn cos(self) -> Interval {
        Interval::cos(self)
    }

    #[inline]
    fn sin_cos(self) -> (Interval, Interval) {
        (Interval::sin(self), Interval::cos(self))
    }

    #[inline]
    fn tan(self) -> Result<Interval, EvalError> {
        Ok(Interval::tan(self)?)
    }

    #[inline]
    fn atan2(self, x: Interval) -> Result<Interval, EvalError> {
        Ok(Interval::atan2(self, x)?)
    }

    #[inline]
    fn sqrt(self) -> Result<Interval, EvalError> {
        Ok(Interval::sqrt(self)?)
    }

    #[inline]
    fn abs(self) -> Interval {
        Interval::abs(self)
    }

    #[inline]
    fn min(self, other: Interval) -> Interval {
        Interval::min(self, other)
    }

    #[inline]
    fn max(self, other: Interval) -> Interval {
        Interval::max(self, other)
    }

    #[inline]
    fn clamp(self, lo: Interval, hi: Interval) -> Interval {
        Interval::clamp(self, lo, hi)
    }

    #[inline]
    fn is_acceptable(self) -> bool {
        true
    }
}

/// A subexpression without variables or parameters, folded once at compile time in both
/// arithmetics: its `f64` value as [`Expr::eval`](crate::expr::Expr::eval) computes it and its
/// enclosure as [`Expr::eval_interval`](crate::expr::Expr::eval_interval) does, or, for each,
/// the error it gives (it would fail at every point).
#[derive(Clone, Debug, PartialEq)]
pub struct Constant {
    pub(super) value: Result<f64, EvalError>,
    pub(super) range: Result<Interval, EvalError>,
    /// The folded subexpression with its operands' values, printed (for error messages).
    pub(super) origin: String,
}

impl Constant {
    /// The `f64` value, or why the tree evaluator fails on it.
    pub fn value(&self) -> Result<f64, &EvalError> {
        self.value.as_ref().copied()
    }

    /// The enclosure, or why the interval evaluator fails on it.
    pub fn range(&self) -> Result<Interval, &EvalError> {
        self.range.as_ref().copied()
    }

    /// The folded subexpression, printed with its operands' values.
    pub fn origin(&self) -> &str {
        &self.origin
    }

    /// Whether the `f64` value is exactly `x` (and not an error).
    pub(super) fn is(&self, x: f64) -> bool {
        self.value == Ok(x)
    }

    /// The key under which equal constants share one register: both arithmetics' bits
    /// (`f64` only for programs that never compute enclosures), or `None` for a constant
    /// that fails in an arithmetic the key compares.
    pub(super) fn key(&self, with_range: bool) -> Option<(u64, u64, u64)> {
        match (&self.value, &self.range) {
            (Ok(value), _) if !with_range => Some((value.to_bits(), 0, 0)),
            (Ok(value), Ok(range)) => {
                Some((value.to_bits(), range.lo.to_bits(), range.hi.to_bits()))
            }
            _ => None,
        }
    }
}
