//! Algebraic simplification.
//!
//! Simplification is bottom-up: each node is rebuilt from simplified children
//! by a smart constructor ([`add`], [`mul`], ...) that applies local rules and
//! returns a simplified node. The rules preserve the real value wherever the
//! original expression is defined; they may make an expression defined where
//! it was not (`0 * (1/0)` becomes `0`), and reassociating numeric factors may
//! change the last bits of the floating-point result.
//!
//! Rules: constant folding (only when the folded value is finite and the
//! operation would not fail), `x + 0`, `x - 0`, `0 - x`, `x - x`, `x + x`,
//! `0 * x`, `1 * x`, `-1 * x`, `x / 1`, `0 / x`, `x / x`, `x^0`, `x^1`,
//! `(x^a)^b`, `--x`, sign pulling (`-a * b = -(a * b)`, `a + -b = a - b`),
//! constants moved to the left of products and combined (`2 * (3 * x) = 6 *
//! x`), `x * x = x^2` and `x^a * x^b = x^(a+b)`, `abs(-x)`, `abs(abs(x))`,
//! `min(x, x)`, `max(x, x)`.

use super::eval::apply;
use super::{Expr, Func};

/// Passes run at most this many times; one pass normally reaches the fixed
/// point, the rest is a guard against rule interactions.
const MAX_PASSES: usize = 8;

impl Expr {
    /// A simplified expression with the same value (see the module docs for
    /// the rules and their exact guarantees). Deterministic, and idempotent
    /// for every expression the tests have found.
    pub fn simplify(&self) -> Expr {
        let mut current = simplify_once(self);
        for _ in 1..MAX_PASSES {
            let next = simplify_once(&current);
            if next == current {
                break;
            }
            current = next;
        }
        current
    }
}

fn simplify_once(expr: &Expr) -> Expr {
    match expr {
        Expr::Num(value) => Expr::Num(*value),
        Expr::Var(name) => Expr::Var(name.clone()),
        Expr::Neg(a) => neg(simplify_once(a)),
        Expr::Add(a, b) => add(simplify_once(a), simplify_once(b)),
        Expr::Sub(a, b) => sub(simplify_once(a), simplify_once(b)),
        Expr::Mul(a, b) => mul(simplify_once(a), simplify_once(b)),
        Expr::Div(a, b) => div(simplify_once(a), simplify_once(b)),
        Expr::Pow(a, n) => pow(simplify_once(a), *n),
        Expr::Call(func, args) => call(*func, args.iter().map(simplify_once).collect()),
    }
}

fn num_value(expr: &Expr) -> Option<f64> {
    match expr {
        Expr::Num(value) => Some(*value),
        _ => None,
    }
}

fn is_num(expr: &Expr, value: f64) -> bool {
    num_value(expr) == Some(value)
}

/// A folded constant, if it is finite.
fn folded(value: f64) -> Option<Expr> {
    value.is_finite().then_some(Expr::Num(value))
}

/// Simplified `-a`.
pub(crate) fn neg(a: Expr) -> Expr {
    match a {
        Expr::Num(value) => Expr::Num(-value),
        Expr::Neg(inner) => *inner,
        // -(x - y) = y - x exactly in IEEE arithmetic.
        Expr::Sub(x, y) => sub(*y, *x),
        Expr::Mul(c, x) if num_value(&c).is_some() => mul(neg(*c), *x),
        Expr::Div(c, x) if num_value(&c).is_some() => div(neg(*c), *x),
        other => Expr::neg(other),
    }
}

/// Simplified `a + b`.
pub(crate) fn add(a: Expr, b: Expr) -> Expr {
    if let (Some(x), Some(y)) = (num_value(&a), num_value(&b))
        && let Some(sum) = folded(x + y)
    {
        return sum;
    }
    if is_num(&a, 0.0) {
        return b;
    }
    if is_num(&b, 0.0) {
        return a;
    }
    match (a, b) {
        (a, Expr::Neg(y)) => sub(a, *y),
        (a, Expr::Num(c)) if c < 0.0 => sub(a, Expr::Num(-c)),
        (Expr::Neg(x), b) => sub(b, *x),
        (a, b) if a == b => mul(Expr::Num(2.0), a),
        (a, b) => Expr::add(a, b),
    }
}

/// Simplified `a - b`.
pub(crate) fn sub(a: Expr, b: Expr) -> Expr {
    if let (Some(x), Some(y)) = (num_value(&a), num_value(&b))
        && let Some(difference) = folded(x - y)
    {
        return difference;
    }
    if is_num(&b, 0.0) {
        return a;
    }
    if is_num(&a, 0.0) {
        return neg(b);
    }
    if a == b {
        return Expr::Num(0.0);
    }
    match (a, b) {
        (a, Expr::Neg(y)) => add(a, *y),
        (a, Expr::Num(c)) if c < 0.0 => add(a, Expr::Num(-c)),
        // (-x) - b = -(x + b) exactly.
        (Expr::Neg(x), b) => neg(add(*x, b)),
        (a, b) => Expr::sub(a, b),
    }
}

/// Splits `c * x` into `(c, x)`.
fn constant_factor(expr: &Expr) -> Option<(f64, &Expr)> {
    match expr {
        Expr::Mul(c, x) => num_value(c).map(|c| (c, &**x)),
        _ => None,
    }
}

/// Splits `x^n` into `(x, n)`, and any other `x` into `(x, 1)`.
fn base_and_exponent(expr: &Expr) -> (&Expr, i32) {
    match expr {
        Expr::Pow(base, n) => (base, *n),
        other => (other, 1),
    }
}

/// Simplified `a * b`.
pub(crate) fn mul(a: Expr, b: Expr) -> Expr {
    match (num_value(&a), num_value(&b)) {
        (Some(x), Some(y)) => {
            if let Some(product) = folded(x * y) {
                return product;
            }
        }
        (Some(0.0), _) | (_, Some(0.0)) => return Expr::Num(0.0),
        (Some(1.0), _) => return b,
        (_, Some(1.0)) => return a,
        (Some(-1.0), _) => return neg(b),
        (_, Some(-1.0)) => return neg(a),
        // Constants go to the left.
        (None, Some(_)) => return mul(b, a),
        _ => {}
    }
    if let Expr::Neg(x) = a {
        return neg(mul(*x, b));
    }
    if let Expr::Neg(y) = b {
        return neg(mul(a, *y));
    }
    if let Some(c) = num_value(&a) {
        // c * (d * y) = (c*d) * y, c * (d / y) = (c*d) / y.
        let combined = match &b {
            Expr::Mul(d, y) => num_value(d).map(|d| (c * d, &**y, false)),
            Expr::Div(d, y) => num_value(d).map(|d| (c * d, &**y, true)),
            _ => None,
        };
        if let Some((product, y, is_div)) = combined
            && product.is_finite()
            && product != 0.0
        {
            let y = y.clone();
            return if is_div {
                div(Expr::Num(product), y)
            } else {
                mul(Expr::Num(product), y)
            };
        }
        return Expr::mul(a, b);
    }
    // Pull constant factors out to the left: (c*x) * b = c * (x*b).
    if let Some((c, x)) = constant_factor(&a) {
        let x = x.clone();
        return mul(Expr::Num(c), mul(x, b));
    }
    if let Some((c, y)) = constant_factor(&b) {
        let y = y.clone();
        return mul(Expr::Num(c), mul(a, y));
    }
    let ((base_a, n), (base_b, m)) = (base_and_exponent(&a), base_and_exponent(&b));
    if base_a == base_b
        && let Some(total) = n.checked_add(m)
    {
        let base = base_a.clone();
        return pow(base, total);
    }
    Expr::mul(a, b)
}

/// Simplified `a / b`.
pub(crate) fn div(a: Expr, b: Expr) -> Expr {
    match (num_value(&a), num_value(&b)) {
        (Some(x), Some(y)) if y != 0.0 => {
            if let Some(quotient) = folded(x / y) {
                return quotient;
            }
        }
        (_, Some(1.0)) => return a,
        (_, Some(-1.0)) => return neg(a),
        (Some(0.0), None) => return Expr::Num(0.0),
        _ => {}
    }
    if let Expr::Neg(x) = a {
        return neg(div(*x, b));
    }
    if let Expr::Neg(y) = b {
        return neg(div(a, *y));
    }
    if a == b && !is_num(&b, 0.0) {
        return Expr::Num(1.0);
    }
    Expr::div(a, b)
}

/// Simplified `a ^ n`.
pub(crate) fn pow(a: Expr, n: i32) -> Expr {
    match n {
        0 => return Expr::Num(1.0),
        1 => return a,
        _ => {}
    }
    match a {
        Expr::Num(value) if !(value == 0.0 && n < 0) => {
            folded(value.powi(n)).unwrap_or_else(|| Expr::pow(Expr::Num(value), n))
        }
        Expr::Pow(base, m) => match m.checked_mul(n) {
            Some(total) => pow(*base, total),
            None => Expr::pow(Expr::Pow(base, m), n),
        },
        // (-x)^n = ±x^n exactly.
        Expr::Neg(x) if n % 2 == 0 => pow(*x, n),
        Expr::Neg(x) => neg(pow(*x, n)),
        other => Expr::pow(other, n),
    }
}

/// Simplified `func(args)`.
pub(crate) fn call(func: Func, args: Vec<Expr>) -> Expr {
    let constants: Option<Vec<f64>> = args.iter().map(num_value).collect();
    if let Some(values) = constants
        && let Ok(value) = apply(func, &values)
    {
        return Expr::Num(value);
    }
    match func {
        Func::Abs => match <[Expr; 1]>::try_from(args) {
            Ok([Expr::Neg(inner)]) => call(Func::Abs, vec![*inner]),
            Ok([inner @ Expr::Call(Func::Abs, _)]) => inner,
            Ok([x]) => Expr::Call(func, vec![x]),
            Err(args) => Expr::Call(func, args),
        },
        Func::Min | Func::Max => match <[Expr; 2]>::try_from(args) {
            Ok([x, y]) if x == y => x,
            Ok([x, y]) => Expr::Call(func, vec![x, y]),
            Err(args) => Expr::Call(func, args),
        },
        _ => Expr::Call(func, args),
    }
}
