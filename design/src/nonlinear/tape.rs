//! Expressions compiled once into a flat, deduplicated instruction list for fast interval
//! evaluation on many grid cells.
//!
//! A [`Tape`] holds the instructions of several expressions over the same variables, with
//! common subexpressions shared (hash-consing on the instruction and its operand slots), so
//! `cos(theta)`, which the pitch model uses in three places, is evaluated once per cell. Its
//! interval semantics are exactly those of [`Expr::eval_interval`]: every instruction calls
//! the same sound, outward-rounded [`Interval`] operation.

use std::collections::HashMap;

use model_spec::expr::{EvalError, Expr, Func};
use model_spec::interval::Interval;

/// One instruction; operands are slots of earlier instructions.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
enum Op {
    /// A literal, as its bit pattern (so the instruction can be hashed).
    Const(u64),
    /// A constant subexpression, folded once at compile time: the bit patterns of its
    /// sound enclosure `[lo, hi]` and of its `f64` value.
    Folded(u64, u64, u64),
    /// The variable with this index.
    Var(usize),
    Neg(usize),
    Add(usize, usize),
    Sub(usize, usize),
    Mul(usize, usize),
    Div(usize, usize),
    Pow(usize, i32),
    Call1(Func, usize),
    Call2(Func, usize, usize),
    Call3(Func, usize, usize, usize),
}

/// Several expressions over the same variables, compiled to shared instructions.
#[derive(Clone, Debug)]
pub(crate) struct Tape {
    ops: Vec<Op>,
    outputs: Vec<usize>,
    variables: usize,
}

struct Compiler<'a> {
    ops: Vec<Op>,
    seen: HashMap<Op, usize>,
    variables: &'a [&'a str],
}

impl Compiler<'_> {
    fn push(&mut self, op: Op) -> usize {
        if let Some(&slot) = self.seen.get(&op) {
            return slot;
        }
        let slot = self.ops.len();
        self.ops.push(op);
        self.seen.insert(op, slot);
        slot
    }

    fn compile(&mut self, expr: &Expr) -> Result<usize, String> {
        if !matches!(expr, Expr::Num(_)) && expr.free_variables().is_empty() {
            // Fold a constant subtree: its interval encloses the exact real value.
            let none_i = |_: &str| -> Option<Interval> { None };
            let none_f = |_: &str| -> Option<f64> { None };
            if let (Ok(range), Ok(value)) = (expr.eval_interval(&none_i), expr.eval(&none_f))
                && range.is_finite()
            {
                return Ok(self.push(Op::Folded(
                    range.lo.to_bits(),
                    range.hi.to_bits(),
                    value.to_bits(),
                )));
            }
        }
        let op = match expr {
            Expr::Num(value) => {
                if !value.is_finite() {
                    return Err(format!("non-finite literal {value}"));
                }
                Op::Const(value.to_bits())
            }
            Expr::Var(name) => match self.variables.iter().position(|v| v == name) {
                Some(index) => Op::Var(index),
                None => return Err(format!("unexpected variable '{name}'")),
            },
            Expr::Neg(a) => Op::Neg(self.compile(a)?),
            Expr::Add(a, b) => Op::Add(self.compile(a)?, self.compile(b)?),
            Expr::Sub(a, b) => Op::Sub(self.compile(a)?, self.compile(b)?),
            Expr::Mul(a, b) => Op::Mul(self.compile(a)?, self.compile(b)?),
            Expr::Div(a, b) => Op::Div(self.compile(a)?, self.compile(b)?),
            Expr::Pow(a, n) => Op::Pow(self.compile(a)?, *n),
            Expr::Call(func, args) => {
                if args.len() != func.arity() {
                    return Err(format!(
                        "{func} takes {} arguments, got {}",
                        func.arity(),
                        args.len()
                    ));
                }
                match args.as_slice() {
                    [a] => Op::Call1(*func, self.compile(a)?),
                    [a, b] => Op::Call2(*func, self.compile(a)?, self.compile(b)?),
                    [a, b, c] => {
                        Op::Call3(*func, self.compile(a)?, self.compile(b)?, self.compile(c)?)
                    }
                    _ => return Err(format!("{func} with {} arguments", args.len())),
                }
            }
        };
        Ok(self.push(op))
    }
}

impl Tape {
    /// Compiles `outputs` over `variables` (in this order); fails on any other variable.
    pub(crate) fn compile(outputs: &[&Expr], variables: &[&str]) -> Result<Tape, String> {
        let mut compiler = Compiler {
            ops: Vec::new(),
            seen: HashMap::new(),
            variables,
        };
        let slots = outputs
            .iter()
            .map(|expr| compiler.compile(expr))
            .collect::<Result<Vec<usize>, String>>()?;
        Ok(Tape {
            ops: compiler.ops,
            outputs: slots,
            variables: variables.len(),
        })
    }

    /// The number of instructions (after sharing).
    pub(crate) fn len(&self) -> usize {
        self.ops.len()
    }

    /// Evaluates every output on the box `variables`; `scratch` is reused between calls.
    /// The result for output `i` is `scratch[outputs[i]]`, read with [`Tape::output`].
    pub(crate) fn eval_interval(
        &self,
        variables: &[Interval],
        scratch: &mut Vec<Interval>,
    ) -> Result<(), EvalError> {
        scratch.clear();
        if variables.len() != self.variables {
            return Err(EvalError::UnknownVariable {
                name: format!(
                    "(expected {} variables, got {})",
                    self.variables,
                    variables.len()
                ),
            });
        }
        for op in &self.ops {
            let at = |slot: usize| scratch.get(slot).copied().unwrap_or(Interval::ENTIRE);
            let value = match *op {
                Op::Const(bits) => Interval::point(f64::from_bits(bits)),
                Op::Folded(lo, hi, _) => Interval {
                    lo: f64::from_bits(lo),
                    hi: f64::from_bits(hi),
                },
                Op::Var(index) => variables.get(index).copied().unwrap_or(Interval::ENTIRE),
                Op::Neg(a) => -at(a),
                Op::Add(a, b) => at(a) + at(b),
                Op::Sub(a, b) => at(a) - at(b),
                Op::Mul(a, b) => at(a) * at(b),
                Op::Div(a, b) => at(a).div(at(b))?,
                Op::Pow(a, n) => at(a).powi(n)?,
                Op::Call1(func, a) => {
                    let x = at(a);
                    match func {
                        Func::Sin => x.sin(),
                        Func::Cos => x.cos(),
                        Func::Tan => x.tan()?,
                        Func::Sqrt => x.sqrt()?,
                        Func::Abs => x.abs(),
                        _ => return Err(EvalError::WrongArity { func, got: 1 }),
                    }
                }
                Op::Call2(func, a, b) => {
                    let (x, y) = (at(a), at(b));
                    match func {
                        Func::Atan2 => x.atan2(y)?,
                        Func::Min => x.min(y),
                        Func::Max => x.max(y),
                        Func::Sat => x.sat(y),
                        _ => return Err(EvalError::WrongArity { func, got: 2 }),
                    }
                }
                Op::Call3(func, a, b, c) => match func {
                    Func::Clamp => at(a).clamp(at(b), at(c)),
                    _ => return Err(EvalError::WrongArity { func, got: 3 }),
                },
            };
            scratch.push(value);
        }
        Ok(())
    }

    /// Evaluates every output at the point `variables` in `f64` (the tree evaluator's
    /// operations, without its error reporting); `None` on any non-finite intermediate,
    /// division by zero or domain error. Used to screen points quickly; whatever it finds
    /// is confirmed with [`Expr::eval`].
    pub(crate) fn eval_f64(&self, variables: &[f64], scratch: &mut Vec<f64>) -> Option<()> {
        scratch.clear();
        if variables.len() != self.variables {
            return None;
        }
        for op in &self.ops {
            let at = |slot: usize| scratch.get(slot).copied().unwrap_or(f64::NAN);
            let value = match *op {
                Op::Const(bits) => f64::from_bits(bits),
                Op::Folded(_, _, value) => f64::from_bits(value),
                Op::Var(index) => variables.get(index).copied().unwrap_or(f64::NAN),
                Op::Neg(a) => -at(a),
                Op::Add(a, b) => at(a) + at(b),
                Op::Sub(a, b) => at(a) - at(b),
                Op::Mul(a, b) => at(a) * at(b),
                Op::Div(a, b) => {
                    let d = at(b);
                    if d == 0.0 {
                        return None;
                    }
                    at(a) / d
                }
                Op::Pow(a, n) => {
                    let x = at(a);
                    if n == 0 {
                        1.0
                    } else if n < 0 && x == 0.0 {
                        return None;
                    } else {
                        x.powi(n)
                    }
                }
                Op::Call1(func, a) => {
                    let x = at(a);
                    match func {
                        Func::Sin => x.sin(),
                        Func::Cos => x.cos(),
                        Func::Tan => x.tan(),
                        Func::Sqrt if x >= 0.0 => x.sqrt(),
                        Func::Abs => x.abs(),
                        _ => return None,
                    }
                }
                Op::Call2(func, a, b) => {
                    let (x, y) = (at(a), at(b));
                    match func {
                        Func::Atan2 => x.atan2(y),
                        Func::Min => x.min(y),
                        Func::Max => x.max(y),
                        Func::Sat => x.max(-y).min(y),
                        _ => return None,
                    }
                }
                Op::Call3(func, a, b, c) => match func {
                    Func::Clamp => at(a).max(at(b)).min(at(c)),
                    _ => return None,
                },
            };
            if !value.is_finite() {
                return None;
            }
            scratch.push(value);
        }
        Some(())
    }

    /// Output `index` after [`Tape::eval_f64`] (NaN if out of range).
    pub(crate) fn output_f64(&self, index: usize, scratch: &[f64]) -> f64 {
        self.outputs
            .get(index)
            .and_then(|&slot| scratch.get(slot))
            .copied()
            .unwrap_or(f64::NAN)
    }

    /// Output `index` after [`Tape::eval_interval`] ([`Interval::ENTIRE`] if out of range).
    pub(crate) fn output(&self, index: usize, scratch: &[Interval]) -> Interval {
        self.outputs
            .get(index)
            .and_then(|&slot| scratch.get(slot))
            .copied()
            .unwrap_or(Interval::ENTIRE)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shares_subexpressions_and_matches_the_tree_evaluator() {
        let parse = |src: &str| src.parse::<Expr>().unwrap_or(Expr::Num(f64::NAN));
        let a = parse("cos(x)^2 * y / (cos(x) - 3)");
        let b = parse("sin(x) + cos(x) * y^2 - clamp(y, -1, 1)");
        let tape = Tape::compile(&[&a, &b], &["x", "y"]);
        let Ok(tape) = tape else {
            panic!("compile failed: {tape:?}");
        };
        let x = Interval::new(0.1, 0.3).unwrap_or(Interval::ENTIRE);
        let y = Interval::new(-2.0, 0.5).unwrap_or(Interval::ENTIRE);
        let mut scratch = Vec::new();
        assert!(tape.eval_interval(&[x, y], &mut scratch).is_ok());
        let env = |name: &str| match name {
            "x" => Some(x),
            "y" => Some(y),
            _ => None,
        };
        for (index, expr) in [&a, &b].into_iter().enumerate() {
            assert_eq!(Ok(tape.output(index, &scratch)), expr.eval_interval(&env));
        }
        let cos_count = tape
            .ops
            .iter()
            .filter(|op| matches!(op, Op::Call1(Func::Cos, _)))
            .count();
        assert_eq!(cos_count, 1);
        assert!(Tape::compile(&[&a], &["x"]).is_err());
    }
}
