//! Building expression trees in code: the arithmetic operators on [`Expr`] and the
//! language's functions as methods, so that a program written by a later stage is a tree
//! from the start, never text printed and parsed back.
//!
//! ```
//! use model_spec::expr::Expr;
//! let gain = Expr::var("K");
//! let torque = (-(gain * (Expr::var("theta") - Expr::var("theta_ref")))).clamp(-5.0, 5.0);
//! assert_eq!(torque.to_string(), "clamp(-(K * (theta - theta_ref)), -5, 5)");
//! ```
//!
//! A number converts into a literal (`Expr::from(0.5)`), so `x * 0.5` and `x.max(1.96)`
//! read as they would in the spec. The trees are exactly those [`super::parse`] gives for
//! the same text, except that a negative number is one literal rather than `-` applied to
//! a positive one (every evaluator treats the two alike).

use std::ops;

use super::{Expr, Func};

impl From<f64> for Expr {
    fn from(value: f64) -> Expr {
        Expr::Num(value)
    }
}

impl<R: Into<Expr>> ops::Add<R> for Expr {
    type Output = Expr;
    fn add(self, rhs: R) -> Expr {
        Expr::Add(Box::new(self), Box::new(rhs.into()))
    }
}

impl<R: Into<Expr>> ops::Sub<R> for Expr {
    type Output = Expr;
    fn sub(self, rhs: R) -> Expr {
        Expr::Sub(Box::new(self), Box::new(rhs.into()))
    }
}

impl<R: Into<Expr>> ops::Mul<R> for Expr {
    type Output = Expr;
    fn mul(self, rhs: R) -> Expr {
        Expr::Mul(Box::new(self), Box::new(rhs.into()))
    }
}

impl<R: Into<Expr>> ops::Div<R> for Expr {
    type Output = Expr;
    fn div(self, rhs: R) -> Expr {
        Expr::Div(Box::new(self), Box::new(rhs.into()))
    }
}

impl ops::Neg for Expr {
    type Output = Expr;
    fn neg(self) -> Expr {
        Expr::Neg(Box::new(self))
    }
}

impl Expr {
    fn call1(self, func: Func) -> Expr {
        Expr::Call(func, vec![self])
    }

    /// `sin(self)`.
    pub fn sin(self) -> Expr {
        self.call1(Func::Sin)
    }

    /// `cos(self)`.
    pub fn cos(self) -> Expr {
        self.call1(Func::Cos)
    }

    /// `tan(self)`.
    pub fn tan(self) -> Expr {
        self.call1(Func::Tan)
    }

    /// `sqrt(self)`.
    pub fn sqrt(self) -> Expr {
        self.call1(Func::Sqrt)
    }

    /// `abs(self)`.
    pub fn abs(self) -> Expr {
        self.call1(Func::Abs)
    }

    /// `atan2(self, x)`: the angle of the point `(x, self)`.
    pub fn atan2(self, x: impl Into<Expr>) -> Expr {
        Expr::Call(Func::Atan2, vec![self, x.into()])
    }

    /// `min(self, other)`.
    pub fn min(self, other: impl Into<Expr>) -> Expr {
        Expr::Call(Func::Min, vec![self, other.into()])
    }

    /// `max(self, other)`.
    pub fn max(self, other: impl Into<Expr>) -> Expr {
        Expr::Call(Func::Max, vec![self, other.into()])
    }

    /// `clamp(self, lo, hi)`.
    pub fn clamp(self, lo: impl Into<Expr>, hi: impl Into<Expr>) -> Expr {
        Expr::Call(Func::Clamp, vec![self, lo.into(), hi.into()])
    }

    /// `sat(self, limit) = clamp(self, -limit, limit)`.
    pub fn sat(self, limit: impl Into<Expr>) -> Expr {
        Expr::Call(Func::Sat, vec![self, limit.into()])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Each operator and method builds the tree the parser gives for the same text.
    #[test]
    fn built_trees_are_parsed_trees() {
        let (x, y) = (Expr::var("x"), Expr::var("y"));
        let cases: Vec<(Expr, &str)> = vec![
            (x.clone() + y.clone(), "x + y"),
            (x.clone() - y.clone() * 2.0, "x - y*2"),
            ((x.clone() + 1.0) / y.clone(), "(x + 1)/y"),
            (-(x.clone() * y.clone()), "-(x*y)"),
            (x.clone().sin() * y.clone().cos(), "sin(x)*cos(y)"),
            (y.clone().atan2(x.clone().max(1.5)), "atan2(y, max(x, 1.5))"),
            (x.clone().clamp(0.0, y.clone()), "clamp(x, 0, y)"),
            (x.clone().sat(0.4).abs(), "abs(sat(x, 0.4))"),
            (
                x.clone().min(y.clone()).sqrt().tan(),
                "tan(sqrt(min(x, y)))",
            ),
        ];
        for (built, text) in cases {
            let parsed: Result<Expr, _> = text.parse();
            assert_eq!(Ok(built), parsed, "{text}");
        }
    }
}
