//! Float and interval evaluation.
//!
//! Float evaluation rejects every non-finite intermediate result, so a value
//! returned is always a finite number computed by plain IEEE operations and
//! the platform's libm. The one place where IEEE signed zeros would leak into
//! values, `atan2(-0, x < 0) = -pi`, is closed: `atan2` treats `-0` as `+0`,
//! so its range is `(-pi, pi]` as for real numbers. Interval evaluation encloses it (see
//! [`crate::interval`]): for every assignment of floats inside the input
//! intervals, [`Expr::eval`] either fails or lies inside
//! [`Expr::eval_interval`].

use super::{Expr, Func};
use crate::interval::{Interval, IntervalError};

/// Why an expression could not be evaluated.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum EvalError {
    /// The environment has no value for a variable.
    #[error("unknown variable '{name}'")]
    UnknownVariable {
        /// The variable's name.
        name: String,
    },
    /// Division by exactly zero (also `0^n` with negative `n`).
    #[error("division by zero")]
    DivisionByZero,
    /// `sqrt` of a negative number.
    #[error("sqrt of negative number {value:?}")]
    SqrtOfNegative {
        /// The offending argument.
        value: f64,
    },
    /// An operation produced an infinite or NaN value (overflow, a pole of
    /// `tan`, or a non-finite input).
    #[error("{operation} produced a non-finite value")]
    NonFinite {
        /// The operation, e.g. `*` or `tan` or `variable`.
        operation: &'static str,
    },
    /// A call with the wrong number of arguments (only possible for trees
    /// built by hand; the parser checks arity).
    #[error("{func} takes {} arguments, got {got}", func.arity())]
    WrongArity {
        /// The function called.
        func: Func,
        /// How many arguments it was given.
        got: usize,
    },
    /// An interval operation had no sound enclosure.
    #[error(transparent)]
    Interval(#[from] IntervalError),
}

fn finite(value: f64, operation: &'static str) -> Result<f64, EvalError> {
    if value.is_finite() {
        Ok(value)
    } else {
        Err(EvalError::NonFinite { operation })
    }
}

/// `clamp(x, lo, hi)` as the language defines it: `min(max(x, lo), hi)`.
pub(crate) fn clamp(x: f64, lo: f64, hi: f64) -> f64 {
    x.max(lo).min(hi)
}

/// Applies a function to already evaluated float arguments.
pub(crate) fn apply(func: Func, args: &[f64]) -> Result<f64, EvalError> {
    let wrong_arity = || EvalError::WrongArity {
        func,
        got: args.len(),
    };
    let value = match (func, args) {
        (Func::Sin, &[x]) => x.sin(),
        (Func::Cos, &[x]) => x.cos(),
        (Func::Tan, &[x]) => x.tan(),
        // Adding +0 turns -0 into +0: on the negative x axis the language
        // follows real arithmetic, which has no -0 (atan2(0, -1) = pi), so
        // simplification (which may fold `0 * -1` to `0`) cannot flip it.
        (Func::Atan2, &[y, x]) => (y + 0.0).atan2(x),
        (Func::Sqrt, &[x]) => {
            if x < 0.0 {
                return Err(EvalError::SqrtOfNegative { value: x });
            }
            x.sqrt()
        }
        (Func::Abs, &[x]) => x.abs(),
        (Func::Min, &[a, b]) => a.min(b),
        (Func::Max, &[a, b]) => a.max(b),
        (Func::Clamp, &[x, lo, hi]) => clamp(x, lo, hi),
        (Func::Sat, &[x, limit]) => clamp(x, -limit, limit),
        _ => return Err(wrong_arity()),
    };
    finite(value, func.name())
}

/// Float division with the language's error rules.
pub(crate) fn divide(a: f64, b: f64) -> Result<f64, EvalError> {
    if b == 0.0 {
        return Err(EvalError::DivisionByZero);
    }
    finite(a / b, "/")
}

/// Float integer power with the language's error rules.
pub(crate) fn power(base: f64, exponent: i32) -> Result<f64, EvalError> {
    if exponent == 0 {
        return Ok(1.0);
    }
    if exponent < 0 && base == 0.0 {
        return Err(EvalError::DivisionByZero);
    }
    finite(base.powi(exponent), "^")
}

impl Expr {
    /// Evaluates with `f64` arithmetic; `env` gives each variable's value.
    ///
    /// Fails on an unknown variable, division by zero, `sqrt` of a negative
    /// number, and any non-finite intermediate value (including non-finite
    /// variable values). Does not allocate except to report an error.
    pub fn eval(&self, env: &impl Fn(&str) -> Option<f64>) -> Result<f64, EvalError> {
        match self {
            Expr::Num(value) => finite(*value, "literal"),
            Expr::Var(name) => match env(name) {
                Some(value) => finite(value, "variable"),
                None => Err(EvalError::UnknownVariable { name: name.clone() }),
            },
            Expr::Neg(a) => Ok(-a.eval(env)?),
            Expr::Add(a, b) => finite(a.eval(env)? + b.eval(env)?, "+"),
            Expr::Sub(a, b) => finite(a.eval(env)? - b.eval(env)?, "-"),
            Expr::Mul(a, b) => finite(a.eval(env)? * b.eval(env)?, "*"),
            Expr::Div(a, b) => divide(a.eval(env)?, b.eval(env)?),
            Expr::Pow(a, n) => power(a.eval(env)?, *n),
            Expr::Call(func, args) => match args.as_slice() {
                [a] => apply(*func, &[a.eval(env)?]),
                [a, b] => apply(*func, &[a.eval(env)?, b.eval(env)?]),
                [a, b, c] => apply(*func, &[a.eval(env)?, b.eval(env)?, c.eval(env)?]),
                _ => Err(EvalError::WrongArity {
                    func: *func,
                    got: args.len(),
                }),
            },
        }
    }

    /// Evaluates with sound interval arithmetic; `env` gives each variable's
    /// range. The result contains [`Expr::eval`] at every point of the box
    /// where that succeeds, and the exact real value.
    ///
    /// Fails on an unknown variable, or when an operation has no finite
    /// enclosure: a divisor or negative power base that may be zero, `sqrt`
    /// of a range reaching below zero, `tan` of a range that may contain a
    /// pole. Unbounded results are returned, not rejected; callers that need
    /// finite ranges check [`Interval::is_finite`].
    pub fn eval_interval(
        &self,
        env: &impl Fn(&str) -> Option<Interval>,
    ) -> Result<Interval, EvalError> {
        let eval = |e: &Expr| e.eval_interval(env);
        Ok(match self {
            Expr::Num(value) => Interval::point(*value),
            Expr::Var(name) => {
                env(name).ok_or_else(|| EvalError::UnknownVariable { name: name.clone() })?
            }
            Expr::Neg(a) => -eval(a)?,
            Expr::Add(a, b) => eval(a)? + eval(b)?,
            Expr::Sub(a, b) => eval(a)? - eval(b)?,
            Expr::Mul(a, b) => eval(a)? * eval(b)?,
            Expr::Div(a, b) => eval(a)?.div(eval(b)?)?,
            Expr::Pow(a, n) => eval(a)?.powi(*n)?,
            Expr::Call(func, args) => match (func, args.as_slice()) {
                (Func::Sin, [x]) => eval(x)?.sin(),
                (Func::Cos, [x]) => eval(x)?.cos(),
                (Func::Tan, [x]) => eval(x)?.tan()?,
                (Func::Atan2, [y, x]) => eval(y)?.atan2(eval(x)?)?,
                (Func::Sqrt, [x]) => eval(x)?.sqrt()?,
                (Func::Abs, [x]) => eval(x)?.abs(),
                (Func::Min, [a, b]) => eval(a)?.min(eval(b)?),
                (Func::Max, [a, b]) => eval(a)?.max(eval(b)?),
                (Func::Clamp, [x, lo, hi]) => eval(x)?.clamp(eval(lo)?, eval(hi)?),
                (Func::Sat, [x, limit]) => eval(x)?.sat(eval(limit)?),
                _ => {
                    return Err(EvalError::WrongArity {
                        func: *func,
                        got: args.len(),
                    });
                }
            },
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::expr::parse;

    fn env(name: &str) -> Option<f64> {
        match name {
            "x" => Some(2.0),
            "y" => Some(-3.0),
            "zero" => Some(0.0),
            "big" => Some(1e300),
            "huge" => Some(f64::MAX),
            _ => None,
        }
    }

    fn eval(src: &str) -> Result<f64, EvalError> {
        match parse(src) {
            Ok(parsed) => parsed.expr.eval(&env),
            Err(error) => Err(EvalError::UnknownVariable {
                name: format!("parse error: {error}"),
            }),
        }
    }

    #[test]
    fn values() {
        let cases: &[(&str, f64)] = &[
            ("1 + 2 * 3", 7.0),
            ("(1 + 2) * 3", 9.0),
            ("x^3", 8.0),
            ("x^-1", 0.5),
            ("-x^2", -4.0),
            ("2^3^2", 512.0),
            ("y / x", -1.5),
            ("abs(y)", 3.0),
            ("min(x, y) + max(x, y)", -1.0),
            ("clamp(7, x, 5)", 5.0),
            ("clamp(-7, x, 5)", 2.0),
            ("clamp(0, 5, x)", 2.0),
            ("sat(y, x)", -2.0),
            ("sat(1, x)", 1.0),
            ("sqrt(x * 8)", 4.0),
            ("atan2(0, y)", std::f64::consts::PI),
            ("atan2(-zero, y)", std::f64::consts::PI),
            ("atan2(0 * y, y)", std::f64::consts::PI),
            ("zero^0", 1.0),
            ("sin(0) + cos(0) + tan(0)", 1.0),
        ];
        for (src, expected) in cases {
            assert_eq!(eval(src), Ok(*expected), "{src}");
        }
    }

    #[test]
    fn errors() {
        let cases: &[(&str, EvalError)] = &[
            ("q + 1", EvalError::UnknownVariable { name: "q".into() }),
            ("1 / zero", EvalError::DivisionByZero),
            ("zero^-2", EvalError::DivisionByZero),
            ("sqrt(y)", EvalError::SqrtOfNegative { value: -3.0 }),
            ("big * big", EvalError::NonFinite { operation: "*" }),
            ("big^2", EvalError::NonFinite { operation: "^" }),
            ("-huge - huge", EvalError::NonFinite { operation: "-" }),
        ];
        for (src, expected) in cases {
            assert_eq!(eval(src).as_ref(), Err(expected), "{src}");
        }
        let bad_arity = Expr::call(Func::Atan2, vec![Expr::num(1.0)]);
        assert_eq!(
            bad_arity.eval(&env),
            Err(EvalError::WrongArity {
                func: Func::Atan2,
                got: 1
            })
        );
        assert!(bad_arity.eval_interval(&|_| None).is_err());
    }

    #[test]
    fn interval_encloses() {
        let box_env = |name: &str| match name {
            "x" => Interval::new(1.0, 2.0),
            "y" => Interval::new(-1.0, 3.0),
            _ => None,
        };
        let cases: &[(&str, f64, f64)] = &[
            ("x + y", 0.0, 5.0),
            ("x * y", -2.0, 6.0),
            ("y^2", 0.0, 9.0),
            ("-y^2", -9.0, 0.0),
            ("abs(y)", 0.0, 3.0),
            ("sat(y, x)", -1.0, 2.0),
            ("y / x", -1.0, 3.0),
        ];
        for (src, lo, hi) in cases {
            let result = parse(src)
                .map_err(|e| e.to_string())
                .and_then(|p| p.expr.eval_interval(&box_env).map_err(|e| e.to_string()));
            let Ok(result) = result else {
                panic!("{src}: {result:?}");
            };
            assert!(
                result.contains(*lo) && result.contains(*hi),
                "{src}: {result}"
            );
            assert!(result.width() <= hi - lo + 1e-12, "{src}: {result}");
        }
        let divide_by_straddling = parse("x / y").map(|p| p.expr.eval_interval(&box_env));
        assert!(matches!(
            divide_by_straddling,
            Ok(Err(EvalError::Interval(
                IntervalError::DivisionByZero { .. }
            )))
        ));
    }
}
