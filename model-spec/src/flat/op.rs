//! The instructions of a flat program and the one loop that executes them in any
//! [`Value`] arithmetic.

use super::value::Value;
use crate::expr::EvalError;

/// One operation; operands are registers (constants live in registers too). `R` is the
/// register type: symbolic while the program is built, an index into the register file
/// once it is laid out.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub(super) enum Op<R> {
    Neg(R),
    Add(R, R),
    Sub(R, R),
    Mul(R, R),
    Div(R, R),
    /// `r·r` (fused programs; bit for bit `powi(r, 2)`).
    Square(R),
    /// `1 / r` (fused programs).
    Recip(R),
    Powi(R, i32),
    /// `s·r + k`: (r, s, k) (fused programs).
    Affine(R, R, R),
    /// `s1·r1 + s2·r2 + k`: (r1, s1, r2, s2, k) (fused programs).
    Lin2(R, R, R, R, R),
    Sin(R),
    Cos(R),
    /// Writes `sin` to `dst` and `cos` to the register after it (fused programs).
    SinCos(R),
    Tan(R),
    Atan2(R, R),
    Sqrt(R),
    Abs(R),
    Min(R, R),
    Max(R, R),
    Clamp(R, R, R),
}

impl<R: Copy> Op<R> {
    /// The same operation with every register mapped.
    pub(super) fn map<S>(self, f: impl Fn(R) -> S) -> Op<S> {
        match self {
            Op::Neg(a) => Op::Neg(f(a)),
            Op::Add(a, b) => Op::Add(f(a), f(b)),
            Op::Sub(a, b) => Op::Sub(f(a), f(b)),
            Op::Mul(a, b) => Op::Mul(f(a), f(b)),
            Op::Div(a, b) => Op::Div(f(a), f(b)),
            Op::Square(a) => Op::Square(f(a)),
            Op::Recip(a) => Op::Recip(f(a)),
            Op::Powi(a, n) => Op::Powi(f(a), n),
            Op::Affine(r, s, k) => Op::Affine(f(r), f(s), f(k)),
            Op::Lin2(r1, s1, r2, s2, k) => Op::Lin2(f(r1), f(s1), f(r2), f(s2), f(k)),
            Op::Sin(a) => Op::Sin(f(a)),
            Op::Cos(a) => Op::Cos(f(a)),
            Op::SinCos(a) => Op::SinCos(f(a)),
            Op::Tan(a) => Op::Tan(f(a)),
            Op::Atan2(a, b) => Op::Atan2(f(a), f(b)),
            Op::Sqrt(a) => Op::Sqrt(f(a)),
            Op::Abs(a) => Op::Abs(f(a)),
            Op::Min(a, b) => Op::Min(f(a), f(b)),
            Op::Max(a, b) => Op::Max(f(a), f(b)),
            Op::Clamp(a, b, c) => Op::Clamp(f(a), f(b), f(c)),
        }
    }

    /// Every operand register, left to right.
    pub(super) fn operands(self) -> Vec<R> {
        match self {
            Op::Neg(a)
            | Op::Square(a)
            | Op::Recip(a)
            | Op::Powi(a, _)
            | Op::Sin(a)
            | Op::Cos(a)
            | Op::SinCos(a)
            | Op::Tan(a)
            | Op::Sqrt(a)
            | Op::Abs(a) => vec![a],
            Op::Add(a, b)
            | Op::Sub(a, b)
            | Op::Mul(a, b)
            | Op::Div(a, b)
            | Op::Atan2(a, b)
            | Op::Min(a, b)
            | Op::Max(a, b) => vec![a, b],
            Op::Affine(a, b, c) | Op::Clamp(a, b, c) => vec![a, b, c],
            Op::Lin2(a, b, c, d, e) => vec![a, b, c, d, e],
        }
    }

    /// The operands through which a non-finite `f64` can turn finite (`x/∞ = 0`, `∞^0 = 1`,
    /// `min`, `max` and `clamp` drop NaN, `atan2` of infinities). Every other operation
    /// propagates a non-finite operand (`∞·0`, `∞ − ∞` and `sin ∞` are NaN), so checking
    /// the outputs and these operands finds every non-finite intermediate.
    pub(super) fn hiding_operands(self) -> Vec<R> {
        match self {
            Op::Div(_, b) => vec![b],
            Op::Recip(a) => vec![a],
            Op::Powi(a, n) if n <= 0 => vec![a],
            Op::Atan2(..) | Op::Min(..) | Op::Max(..) | Op::Clamp(..) => self.operands(),
            _ => Vec::new(),
        }
    }
}

/// An instruction: an operation and the register it writes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) struct Instr<R> {
    pub op: Op<R>,
    pub dst: R,
}

/// Runs `instrs` on the register file. Register indices were checked against its length
/// when the program was laid out.
#[inline(always)]
pub(super) fn execute<V: Value>(instrs: &[Instr<u32>], regs: &mut [V]) -> Result<(), EvalError> {
    for instr in instrs {
        macro_rules! r {
            ($reg:expr) => {
                regs[$reg as usize]
            };
        }
        let dst = instr.dst as usize;
        let value = match instr.op {
            Op::Neg(a) => V::neg(r!(a)),
            Op::Add(a, b) => V::add(r!(a), r!(b)),
            Op::Sub(a, b) => V::sub(r!(a), r!(b)),
            Op::Mul(a, b) => V::mul(r!(a), r!(b)),
            Op::Div(a, b) => V::div(r!(a), r!(b))?,
            Op::Square(a) => V::mul(r!(a), r!(a)),
            Op::Recip(a) => V::recip(r!(a))?,
            Op::Powi(a, n) => V::powi(r!(a), n)?,
            Op::Affine(x, s, k) => V::add(V::mul(r!(s), r!(x)), r!(k)),
            Op::Lin2(x1, s1, x2, s2, k) => V::add(
                V::add(V::mul(r!(s1), r!(x1)), V::mul(r!(s2), r!(x2))),
                r!(k),
            ),
            Op::Sin(a) => V::sin(r!(a)),
            Op::Cos(a) => V::cos(r!(a)),
            Op::SinCos(a) => {
                let (sin, cos) = V::sin_cos(r!(a));
                regs[dst + 1] = cos;
                sin
            }
            Op::Tan(a) => V::tan(r!(a))?,
            Op::Atan2(y, x) => V::atan2(r!(y), r!(x))?,
            Op::Sqrt(a) => V::sqrt(r!(a))?,
            Op::Abs(a) => V::abs(r!(a)),
            Op::Min(a, b) => V::min(r!(a), r!(b)),
            Op::Max(a, b) => V::max(r!(a), r!(b)),
            Op::Clamp(x, lo, hi) => V::clamp(r!(x), r!(lo), r!(hi)),
        };
        regs[dst] = value;
    }
    Ok(())
}
