//! The spec's small expression language.
//!
//! An [`Expr`] is a tree of `f64` literals, variables, `+ - * /`, unary minus,
//! integer powers and a fixed set of functions ([`Func`]). The same tree is
//! parsed from the TOML spec ([`parse`]), checked for dimensional consistency
//! ([`Expr::dimension`]), evaluated on floats ([`Expr::eval`]) and on intervals
//! ([`Expr::eval_interval`]), differentiated symbolically
//! ([`Expr::derivative`]) for linearization, and finally lowered to fixed point
//! by later stages.
//!
//! Semantics shared by every evaluator: `clamp(x, lo, hi) = min(max(x, lo),
//! hi)` (total even when `lo > hi`), `sat(x, l) = clamp(x, -l, l)`,
//! `x^0 = 1`, and `atan2` treats `-0` as `+0` (range `(-pi, pi]`).
//!
//! Every pass recurses over the tree. The parser bounds nesting to
//! [`MAX_DEPTH`] and tree height to twice that, so parsed input cannot exhaust
//! the stack; trees grown by [`Expr::substitute`] or built by hand should stay
//! within a few thousand levels ([`Expr::depth`] tells).

mod build;
mod diff;
mod dimension;
mod display;
mod eval;
mod parse;
mod simplify;

use std::collections::BTreeSet;
use std::fmt;

pub use diff::DiffError;
pub use dimension::DimensionError;
pub use eval::EvalError;
pub use parse::{MAX_DEPTH, ParseError, Parsed, parse};

/// A built-in function of the expression language.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Func {
    /// `sin(x)`, x in radians.
    Sin,
    /// `cos(x)`, x in radians.
    Cos,
    /// `tan(x)`, x in radians.
    Tan,
    /// `atan2(y, x)`, the four-quadrant angle of the point (x, y).
    Atan2,
    /// `sqrt(x)`, defined for x >= 0.
    Sqrt,
    /// `abs(x)`.
    Abs,
    /// `min(a, b)`.
    Min,
    /// `max(a, b)`.
    Max,
    /// `clamp(x, lo, hi) = min(max(x, lo), hi)`.
    Clamp,
    /// `sat(x, limit) = clamp(x, -limit, limit)`.
    Sat,
}

impl Func {
    /// Every function, in declaration order.
    pub const ALL: [Func; 10] = [
        Func::Sin,
        Func::Cos,
        Func::Tan,
        Func::Atan2,
        Func::Sqrt,
        Func::Abs,
        Func::Min,
        Func::Max,
        Func::Clamp,
        Func::Sat,
    ];

    /// The name used in source text.
    pub fn name(self) -> &'static str {
        match self {
            Func::Sin => "sin",
            Func::Cos => "cos",
            Func::Tan => "tan",
            Func::Atan2 => "atan2",
            Func::Sqrt => "sqrt",
            Func::Abs => "abs",
            Func::Min => "min",
            Func::Max => "max",
            Func::Clamp => "clamp",
            Func::Sat => "sat",
        }
    }

    /// The number of arguments the function takes.
    pub fn arity(self) -> usize {
        match self {
            Func::Sin | Func::Cos | Func::Tan | Func::Sqrt | Func::Abs => 1,
            Func::Atan2 | Func::Min | Func::Max | Func::Sat => 2,
            Func::Clamp => 3,
        }
    }

    /// The function with this source name, if any.
    pub fn from_name(name: &str) -> Option<Func> {
        Func::ALL.into_iter().find(|func| func.name() == name)
    }

    /// Whether the function is differentiable everywhere in its domain
    /// (`abs`, `min`, `max`, `clamp` and `sat` have kinks).
    pub fn is_smooth(self) -> bool {
        matches!(
            self,
            Func::Sin | Func::Cos | Func::Tan | Func::Atan2 | Func::Sqrt
        )
    }
}

impl fmt::Display for Func {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// A byte range `start..end` into the source string.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default)]
pub struct Span {
    /// Byte offset of the first byte.
    pub start: usize,
    /// Byte offset one past the last byte.
    pub end: usize,
}

impl Span {
    /// The span `start..end`.
    pub fn new(start: usize, end: usize) -> Span {
        Span { start, end }
    }

    /// The smallest span covering both.
    pub fn join(self, other: Span) -> Span {
        Span {
            start: self.start.min(other.start),
            end: self.end.max(other.end),
        }
    }
}

/// An expression tree.
#[derive(Clone, Debug, PartialEq)]
pub enum Expr {
    /// A literal.
    Num(f64),
    /// A named variable (parameter, state, input or definition).
    Var(String),
    /// `-a`.
    Neg(Box<Expr>),
    /// `a + b`.
    Add(Box<Expr>, Box<Expr>),
    /// `a - b`.
    Sub(Box<Expr>, Box<Expr>),
    /// `a * b`.
    Mul(Box<Expr>, Box<Expr>),
    /// `a / b`.
    Div(Box<Expr>, Box<Expr>),
    /// `a ^ n` with an integer exponent.
    Pow(Box<Expr>, i32),
    /// A function call; well-formed calls have `func.arity()` arguments.
    Call(Func, Vec<Expr>),
}

// The constructors are named after the node variants and take both operands; the
// operators (`a + b`, `-a`, ...) are the `std::ops` impls in `build.rs`, which call them.
#[allow(clippy::should_implement_trait)]
impl Expr {
    /// A literal.
    pub fn num(value: f64) -> Expr {
        Expr::Num(value)
    }

    /// A variable reference.
    pub fn var(name: impl Into<String>) -> Expr {
        Expr::Var(name.into())
    }

    /// `-a`.
    pub fn neg(a: Expr) -> Expr {
        Expr::Neg(Box::new(a))
    }

    /// `a + b`.
    pub fn add(a: Expr, b: Expr) -> Expr {
        Expr::Add(Box::new(a), Box::new(b))
    }

    /// `a - b`.
    pub fn sub(a: Expr, b: Expr) -> Expr {
        Expr::Sub(Box::new(a), Box::new(b))
    }

    /// `a * b`.
    pub fn mul(a: Expr, b: Expr) -> Expr {
        Expr::Mul(Box::new(a), Box::new(b))
    }

    /// `a / b`.
    pub fn div(a: Expr, b: Expr) -> Expr {
        Expr::Div(Box::new(a), Box::new(b))
    }

    /// `a ^ n`.
    pub fn pow(a: Expr, n: i32) -> Expr {
        Expr::Pow(Box::new(a), n)
    }

    /// `func(args...)` (arity is not checked here; evaluators report it).
    pub fn call(func: Func, args: Vec<Expr>) -> Expr {
        Expr::Call(func, args)
    }

    /// The direct subexpressions, left to right.
    pub fn children(&self) -> Vec<&Expr> {
        match self {
            Expr::Num(_) | Expr::Var(_) => Vec::new(),
            Expr::Neg(a) | Expr::Pow(a, _) => vec![a],
            Expr::Add(a, b) | Expr::Sub(a, b) | Expr::Mul(a, b) | Expr::Div(a, b) => vec![a, b],
            Expr::Call(_, args) => args.iter().collect(),
        }
    }

    /// Number of nodes in the tree.
    pub fn node_count(&self) -> usize {
        match self {
            Expr::Num(_) | Expr::Var(_) => 1,
            Expr::Neg(a) | Expr::Pow(a, _) => 1 + a.node_count(),
            Expr::Add(a, b) | Expr::Sub(a, b) | Expr::Mul(a, b) | Expr::Div(a, b) => {
                1 + a.node_count() + b.node_count()
            }
            Expr::Call(_, args) => 1 + args.iter().map(Expr::node_count).sum::<usize>(),
        }
    }

    /// Height of the tree (a leaf has depth 1).
    pub fn depth(&self) -> usize {
        match self {
            Expr::Num(_) | Expr::Var(_) => 1,
            Expr::Neg(a) | Expr::Pow(a, _) => 1 + a.depth(),
            Expr::Add(a, b) | Expr::Sub(a, b) | Expr::Mul(a, b) | Expr::Div(a, b) => {
                1 + a.depth().max(b.depth())
            }
            Expr::Call(_, args) => 1 + args.iter().map(Expr::depth).max().unwrap_or(0),
        }
    }

    /// Whether `var` occurs in the expression.
    pub fn depends_on(&self, var: &str) -> bool {
        match self {
            Expr::Num(_) => false,
            Expr::Var(name) => name == var,
            Expr::Neg(a) | Expr::Pow(a, _) => a.depends_on(var),
            Expr::Add(a, b) | Expr::Sub(a, b) | Expr::Mul(a, b) | Expr::Div(a, b) => {
                a.depends_on(var) || b.depends_on(var)
            }
            Expr::Call(_, args) => args.iter().any(|arg| arg.depends_on(var)),
        }
    }

    /// The names of all variables that occur, sorted.
    pub fn free_variables(&self) -> BTreeSet<String> {
        let mut names = BTreeSet::new();
        self.collect_variables(&mut names);
        names
    }

    fn collect_variables(&self, names: &mut BTreeSet<String>) {
        match self {
            Expr::Num(_) => {}
            Expr::Var(name) => {
                if !names.contains(name) {
                    names.insert(name.clone());
                }
            }
            Expr::Neg(a) | Expr::Pow(a, _) => a.collect_variables(names),
            Expr::Add(a, b) | Expr::Sub(a, b) | Expr::Mul(a, b) | Expr::Div(a, b) => {
                a.collect_variables(names);
                b.collect_variables(names);
            }
            Expr::Call(_, args) => args.iter().for_each(|arg| arg.collect_variables(names)),
        }
    }

    /// Replaces every variable for which `f` returns `Some` by that
    /// expression (not substituted again), leaving the others.
    pub fn substitute(&self, f: &impl Fn(&str) -> Option<Expr>) -> Expr {
        let sub = |e: &Expr| Box::new(e.substitute(f));
        match self {
            Expr::Num(value) => Expr::Num(*value),
            Expr::Var(name) => f(name).unwrap_or_else(|| Expr::Var(name.clone())),
            Expr::Neg(a) => Expr::Neg(sub(a)),
            Expr::Add(a, b) => Expr::Add(sub(a), sub(b)),
            Expr::Sub(a, b) => Expr::Sub(sub(a), sub(b)),
            Expr::Mul(a, b) => Expr::Mul(sub(a), sub(b)),
            Expr::Div(a, b) => Expr::Div(sub(a), sub(b)),
            Expr::Pow(a, n) => Expr::Pow(sub(a), *n),
            Expr::Call(func, args) => {
                Expr::Call(*func, args.iter().map(|arg| arg.substitute(f)).collect())
            }
        }
    }
}

impl std::str::FromStr for Expr {
    type Err = ParseError;

    /// Parses with [`parse`], discarding identifier spans.
    fn from_str(src: &str) -> Result<Expr, ParseError> {
        parse(src).map(|parsed| parsed.expr)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn func_table_is_consistent() {
        let arities: Vec<usize> = Func::ALL.iter().map(|f| f.arity()).collect();
        assert_eq!(arities, [1, 1, 1, 2, 1, 1, 2, 2, 3, 2]);
        for func in Func::ALL {
            assert_eq!(Func::from_name(func.name()), Some(func));
        }
        assert_eq!(Func::from_name("exp"), None);
    }

    #[test]
    fn structural_queries() {
        let e: Expr = "sin(a) * b + a^2 - clamp(c, -1, 1)"
            .parse()
            .unwrap_or(Expr::Num(0.0));
        assert_eq!(e.node_count(), 13);
        assert_eq!(e.depth(), 5);
        let names: Vec<String> = e.free_variables().into_iter().collect();
        assert_eq!(names, ["a", "b", "c"]);
        assert!(e.depends_on("c"));
        assert!(!e.depends_on("d"));
        let inlined = e.substitute(&|name| (name == "a").then(|| Expr::var("q")));
        assert_eq!(inlined.to_string(), "sin(q) * b + q^2 - clamp(c, -1, 1)");
    }
}
