//! Dimensional analysis of expressions.
//!
//! Literals are dimensionless (write `x + x0` with a named offset, not
//! `x + 1`, when `x` has a unit). Sums, differences and the comparison-like
//! functions need equal dimensions; trigonometric functions need
//! dimensionless arguments; `atan2(y, x)` needs `y` and `x` alike and is
//! dimensionless; `sqrt` needs even exponents.

use super::{Expr, Func};
use crate::units::Dimension;

/// Why an expression is dimensionally inconsistent.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum DimensionError {
    /// The environment has no dimension for a variable.
    #[error("unknown variable '{name}'")]
    UnknownVariable {
        /// The variable's name.
        name: String,
    },
    /// `+` or `-` of different dimensions.
    #[error("cannot {operation} {left} and {right}")]
    Mismatch {
        /// `add` or `subtract`.
        operation: &'static str,
        /// Dimension of the left operand.
        left: Dimension,
        /// Dimension of the right operand.
        right: Dimension,
    },
    /// A function whose arguments must share a dimension got different ones.
    #[error("{func} needs arguments of the same dimension, got {left} and {right}")]
    ArgumentMismatch {
        /// The function.
        func: Func,
        /// Dimension of the first argument.
        left: Dimension,
        /// Dimension of the first argument that differs from it.
        right: Dimension,
    },
    /// `sin`, `cos` or `tan` of a quantity with a dimension.
    #[error("{func} needs a dimensionless argument (e.g. rad), got {found}")]
    NotDimensionless {
        /// The function.
        func: Func,
        /// The argument's dimension.
        found: Dimension,
    },
    /// `sqrt` of a dimension with an odd exponent.
    #[error("sqrt of {found} has fractional exponents")]
    OddSqrt {
        /// The argument's dimension.
        found: Dimension,
    },
    /// A dimension exponent overflows `i32` (e.g. `x^2147483647 * x`).
    #[error("dimension exponent out of range")]
    ExponentOverflow,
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

fn same(
    operation: &'static str,
    left: Dimension,
    right: Dimension,
) -> Result<Dimension, DimensionError> {
    if left == right {
        Ok(left)
    } else {
        Err(DimensionError::Mismatch {
            operation,
            left,
            right,
        })
    }
}

fn all_same(func: Func, dimensions: &[Dimension]) -> Result<Dimension, DimensionError> {
    let first = dimensions
        .first()
        .copied()
        .ok_or(DimensionError::WrongArity { func, got: 0 })?;
    match dimensions.iter().find(|d| **d != first) {
        Some(&right) => Err(DimensionError::ArgumentMismatch {
            func,
            left: first,
            right,
        }),
        None => Ok(first),
    }
}

impl Expr {
    /// The physical dimension of the expression, given each variable's.
    pub fn dimension(
        &self,
        env: &impl Fn(&str) -> Option<Dimension>,
    ) -> Result<Dimension, DimensionError> {
        let dim = |e: &Expr| e.dimension(env);
        match self {
            Expr::Num(_) => Ok(Dimension::DIMENSIONLESS),
            Expr::Var(name) => {
                env(name).ok_or_else(|| DimensionError::UnknownVariable { name: name.clone() })
            }
            Expr::Neg(a) => dim(a),
            Expr::Add(a, b) => same("add", dim(a)?, dim(b)?),
            Expr::Sub(a, b) => same("subtract", dim(a)?, dim(b)?),
            Expr::Mul(a, b) => dim(a)?
                .checked_mul(dim(b)?)
                .ok_or(DimensionError::ExponentOverflow),
            Expr::Div(a, b) => dim(a)?
                .checked_div(dim(b)?)
                .ok_or(DimensionError::ExponentOverflow),
            Expr::Pow(a, n) => dim(a)?
                .checked_powi(*n)
                .ok_or(DimensionError::ExponentOverflow),
            Expr::Call(func, args) => {
                if args.len() != func.arity() {
                    return Err(DimensionError::WrongArity {
                        func: *func,
                        got: args.len(),
                    });
                }
                let dims = args.iter().map(dim).collect::<Result<Vec<_>, _>>()?;
                match func {
                    Func::Sin | Func::Cos | Func::Tan => {
                        let found = all_same(*func, &dims)?;
                        if found.is_dimensionless() {
                            Ok(found)
                        } else {
                            Err(DimensionError::NotDimensionless { func: *func, found })
                        }
                    }
                    Func::Atan2 => all_same(*func, &dims).map(|_| Dimension::DIMENSIONLESS),
                    Func::Sqrt => {
                        let found = all_same(*func, &dims)?;
                        found.sqrt().ok_or(DimensionError::OddSqrt { found })
                    }
                    Func::Abs | Func::Min | Func::Max | Func::Clamp | Func::Sat => {
                        all_same(*func, &dims)
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use crate::expr::parse;
    use crate::units::parse_unit;

    fn dimension_of(src: &str) -> String {
        let env = |name: &str| {
            let unit = match name {
                "x" | "wheel_radius" => "m",
                "v" => "m/s",
                "theta" => "rad",
                "t" => "s",
                "tau" => "N*m",
                "m" => "kg",
                "big" => "m^2147483647",
                _ => return None,
            };
            parse_unit(unit).ok()
        };
        match parse(src) {
            Ok(parsed) => match parsed.expr.dimension(&env) {
                Ok(d) => d.to_string(),
                Err(error) => format!("error: {error}"),
            },
            Err(error) => format!("parse error: {error}"),
        }
    }

    #[test]
    fn dimensions() {
        let cases = [
            ("x / t", "m*s^-1"),
            ("v * t + x", "m"),
            ("tau / (m * wheel_radius)", "m*s^-2"),
            ("sin(theta) * x", "m"),
            ("atan2(x, wheel_radius)", "1"),
            ("sqrt(x^2 + wheel_radius^2)", "m"),
            ("sat(v, x / t)", "m*s^-1"),
            ("clamp(x, -wheel_radius, wheel_radius)", "m"),
            ("-x^-2", "m^-2"),
            ("2 * 3", "1"),
            ("x + v", "error: cannot add m and m*s^-1"),
            ("x - t", "error: cannot subtract m and s"),
            ("x + 1", "error: cannot add m and 1"),
            (
                "sin(x)",
                "error: sin needs a dimensionless argument (e.g. rad), got m",
            ),
            (
                "atan2(x, t)",
                "error: atan2 needs arguments of the same dimension, got m and s",
            ),
            (
                "clamp(x, x, t)",
                "error: clamp needs arguments of the same dimension, got m and s",
            ),
            ("sqrt(x)", "error: sqrt of m has fractional exponents"),
            (
                "max(x, v)",
                "error: max needs arguments of the same dimension, got m and m*s^-1",
            ),
            ("q * x", "error: unknown variable 'q'"),
            ("big * x", "error: dimension exponent out of range"),
        ];
        for (src, expected) in cases {
            assert_eq!(dimension_of(src), expected, "{src}");
        }
    }
}
