//! Printing expressions with minimal parentheses.
//!
//! The output re-parses to the same tree, except that a negative literal
//! `Num(-c)` re-parses as `Neg(Num(c))` (same value). Literals print with
//! round-trip precision: integral values below 1e15 as integers (`2`), other
//! values with Rust's shortest round-trip form (`0.1`, `1e-7`). Non-finite
//! literals, which the parser never produces, print as `inf`/`NaN` and do not
//! re-parse as numbers.

use std::fmt;

use super::Expr;

/// Binding strength; a child needs parentheses if it binds less tightly than
/// its position requires.
#[derive(Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
enum Precedence {
    Sum,
    Product,
    Unary,
    Power,
    Atom,
}

fn precedence(expr: &Expr) -> Precedence {
    match expr {
        Expr::Add(..) | Expr::Sub(..) => Precedence::Sum,
        Expr::Mul(..) | Expr::Div(..) => Precedence::Product,
        Expr::Neg(_) => Precedence::Unary,
        Expr::Num(value) if value.is_sign_negative() => Precedence::Unary,
        Expr::Pow(..) => Precedence::Power,
        Expr::Num(_) | Expr::Var(_) | Expr::Call(..) => Precedence::Atom,
    }
}

/// Largest magnitude printed as a plain integer.
const PLAIN_INTEGER_LIMIT: f64 = 1e15;

fn write_number(f: &mut fmt::Formatter<'_>, value: f64) -> fmt::Result {
    if value.fract() == 0.0 && value.abs() < PLAIN_INTEGER_LIMIT {
        // `{}` prints integral f64 without a fraction, including `-0`.
        write!(f, "{value}")
    } else {
        write!(f, "{value:?}")
    }
}

fn write_child(f: &mut fmt::Formatter<'_>, child: &Expr, needed: Precedence) -> fmt::Result {
    if precedence(child) < needed {
        write!(f, "({child})")
    } else {
        write!(f, "{child}")
    }
}

fn write_binary(
    f: &mut fmt::Formatter<'_>,
    lhs: &Expr,
    op: &str,
    rhs: &Expr,
    own: Precedence,
    rhs_needed: Precedence,
) -> fmt::Result {
    write_child(f, lhs, own)?;
    write!(f, " {op} ")?;
    write_child(f, rhs, rhs_needed)
}

impl fmt::Display for Expr {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Expr::Num(value) => write_number(f, *value),
            Expr::Var(name) => f.write_str(name),
            Expr::Neg(operand) => {
                f.write_str("-")?;
                write_child(f, operand, Precedence::Unary)
            }
            // Left-associative: the right operand needs the next level up, so
            // `a - (b - c)` and `a * (b * c)` keep their parentheses.
            Expr::Add(a, b) => write_binary(f, a, "+", b, Precedence::Sum, Precedence::Product),
            Expr::Sub(a, b) => write_binary(f, a, "-", b, Precedence::Sum, Precedence::Product),
            Expr::Mul(a, b) => write_binary(f, a, "*", b, Precedence::Product, Precedence::Unary),
            Expr::Div(a, b) => write_binary(f, a, "/", b, Precedence::Product, Precedence::Unary),
            Expr::Pow(base, exponent) => {
                write_child(f, base, Precedence::Atom)?;
                write!(f, "^{exponent}")
            }
            Expr::Call(func, args) => {
                write!(f, "{func}(")?;
                for (index, arg) in args.iter().enumerate() {
                    if index > 0 {
                        f.write_str(", ")?;
                    }
                    write!(f, "{arg}")?;
                }
                f.write_str(")")
            }
        }
    }
}
