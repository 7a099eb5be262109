//! Symbolic partial derivatives.
//!
//! Derivatives are built with the simplifying constructors, so zero terms
//! vanish as they appear and subtrees that do not depend on the variable are
//! never differentiated; the result is simplified once more at the end.

use super::simplify::{add, call, div, mul, neg, pow, sub};
use super::{Expr, Func};

/// Why a derivative could not be formed.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum DiffError {
    /// A non-smooth function (`abs`, `min`, `max`, `clamp`, `sat`) whose
    /// arguments depend on the variable.
    #[error("{func} is not differentiable; its arguments depend on the variable")]
    NotSmooth {
        /// The function.
        func: Func,
    },
    /// `d/dx u^n` needs `u^(n-1)`, which overflows for `n = i32::MIN`.
    #[error("exponent {exponent} is out of range for differentiation")]
    ExponentOutOfRange {
        /// The exponent.
        exponent: i32,
    },
    /// A call with the wrong number of arguments (only possible for trees
    /// built by hand).
    #[error("{func} takes {} arguments, got {got}", func.arity())]
    WrongArity {
        /// The function called.
        func: Func,
        /// How many arguments it was given.
        got: usize,
    },
}

impl Expr {
    /// The partial derivative with respect to `var`, simplified.
    ///
    /// Rules: `(u^n)' = n*u^(n-1)*u'`, `sin' = cos(u)*u'`, `cos' =
    /// -sin(u)*u'`, `tan' = u'/cos(u)^2`, `sqrt' = u'/(2*sqrt(u))`,
    /// `atan2(y, x)' = (x*y' - y*x')/(x^2 + y^2)`. Non-smooth functions fail
    /// only if their arguments depend on `var`; otherwise they are constants.
    pub fn derivative(&self, var: &str) -> Result<Expr, DiffError> {
        Ok(derive(self, var)?.simplify())
    }
}

fn derive(expr: &Expr, var: &str) -> Result<Expr, DiffError> {
    if !expr.depends_on(var) {
        return Ok(Expr::Num(0.0));
    }
    let d = |e: &Expr| derive(e, var);
    Ok(match expr {
        Expr::Num(_) => Expr::Num(0.0),
        Expr::Var(name) => Expr::Num(if name == var { 1.0 } else { 0.0 }),
        Expr::Neg(a) => neg(d(a)?),
        Expr::Add(a, b) => add(d(a)?, d(b)?),
        Expr::Sub(a, b) => sub(d(a)?, d(b)?),
        Expr::Mul(a, b) => add(mul(d(a)?, b.simplify()), mul(a.simplify(), d(b)?)),
        Expr::Div(a, b) => {
            let (a_s, b_s) = (a.simplify(), b.simplify());
            // (a/b)' = a'/b - a*b'/b^2
            sub(div(d(a)?, b_s.clone()), div(mul(a_s, d(b)?), pow(b_s, 2)))
        }
        Expr::Pow(u, n) => {
            let lowered = n
                .checked_sub(1)
                .ok_or(DiffError::ExponentOutOfRange { exponent: *n })?;
            mul(
                mul(Expr::Num(f64::from(*n)), pow(u.simplify(), lowered)),
                d(u)?,
            )
        }
        Expr::Call(func, args) => derive_call(*func, args, var)?,
    })
}

fn derive_call(func: Func, args: &[Expr], var: &str) -> Result<Expr, DiffError> {
    let d = |e: &Expr| derive(e, var);
    let simplified = |e: &Expr| e.simplify();
    Ok(match (func, args) {
        (Func::Sin, [u]) => mul(call(Func::Cos, vec![simplified(u)]), d(u)?),
        (Func::Cos, [u]) => neg(mul(call(Func::Sin, vec![simplified(u)]), d(u)?)),
        (Func::Tan, [u]) => div(d(u)?, pow(call(Func::Cos, vec![simplified(u)]), 2)),
        (Func::Sqrt, [u]) => div(
            d(u)?,
            mul(Expr::Num(2.0), call(Func::Sqrt, vec![simplified(u)])),
        ),
        (Func::Atan2, [y, x]) => {
            let (y_s, x_s) = (simplified(y), simplified(x));
            div(
                sub(mul(x_s.clone(), d(y)?), mul(y_s.clone(), d(x)?)),
                add(pow(x_s, 2), pow(y_s, 2)),
            )
        }
        (func, args) if args.len() != func.arity() => {
            return Err(DiffError::WrongArity {
                func,
                got: args.len(),
            });
        }
        // Reached only when an argument depends on the variable.
        (func, _) => return Err(DiffError::NotSmooth { func }),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::expr::parse;

    fn derivative(src: &str, var: &str) -> String {
        match parse(src) {
            Ok(parsed) => match parsed.expr.derivative(var) {
                Ok(d) => d.to_string(),
                Err(error) => format!("error: {error}"),
            },
            Err(error) => format!("parse error: {error}"),
        }
    }

    #[test]
    fn textbook_derivatives() {
        let cases = [
            ("x", "x", "1"),
            ("y", "x", "0"),
            ("3 * x^2", "x", "6 * x"),
            ("x * y", "x", "y"),
            ("x^-1", "x", "-x^-2"),
            ("sin(2 * x)", "x", "2 * cos(2 * x)"),
            ("cos(x)", "x", "-sin(x)"),
            ("tan(x)", "x", "1 / cos(x)^2"),
            ("sqrt(x)", "x", "1 / (2 * sqrt(x))"),
            ("atan2(y, x)", "x", "-(y / (x^2 + y^2))"),
            ("atan2(y, x)", "y", "x / (x^2 + y^2)"),
            ("x / y", "y", "-(x / y^2)"),
            ("max(a, b) * x", "x", "max(a, b)"),
            ("sat(x, 1)", "y", "0"),
            (
                "abs(x)",
                "x",
                "error: abs is not differentiable; its arguments depend on the variable",
            ),
            (
                "clamp(1, 0, x)",
                "x",
                "error: clamp is not differentiable; its arguments depend on the variable",
            ),
        ];
        let mismatches: Vec<String> = cases
            .iter()
            .filter(|(src, var, expected)| derivative(src, var) != *expected)
            .map(|(src, var, _)| format!("d/d{var} {src} = {}", derivative(src, var)))
            .collect();
        assert!(mismatches.is_empty(), "{mismatches:#?}");
    }

    #[test]
    fn exponent_overflow_is_an_error() {
        let e = Expr::pow(Expr::var("x"), i32::MIN);
        assert_eq!(
            e.derivative("x"),
            Err(DiffError::ExponentOutOfRange { exponent: i32::MIN })
        );
    }
}
