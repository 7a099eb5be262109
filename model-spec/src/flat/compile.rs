//! The compiler: expression trees to the instructions of a [`FlatProgram`].
//!
//! Every node becomes an [`Operand`]: an invariant (a folded [`Constant`], a parameter, or
//! a register of the bind section) or a value that varies per evaluation. An operation on
//! constants only is folded; one on invariants only goes to the bind section; any other
//! to the run section. Instructions are hash-consed on the operation and its operand
//! registers, so a structurally repeated subtree is computed once.
//!
//! With [`Arithmetic::Fused`], a varying operand is kept as `scale·reg + offset` (scale
//! and offset invariant) until an operation needs its value, so constant factors and
//! offsets fold across the tree; `sin` and `cos` of one register share a [`Op::SinCos`];
//! and a register divided by more than once gets one reciprocal.

use std::borrow::Borrow;
use std::collections::HashMap;

use super::op::{Instr, Op};
use super::value::Constant;
use super::{Arithmetic, FlatError, FlatProgram, Layout, Signature};
use crate::expr::{EvalError, Expr, Func};
use crate::interval::Interval;

/// A register while the program is built: its section and its index in the section.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
enum Slot {
    Variable(u32),
    Parameter(u32),
    Constant(u32),
    Bind(u32),
    Run(u32),
}

impl Slot {
    /// Whether the register changes from one evaluation to the next.
    fn varies(self) -> bool {
        matches!(self, Slot::Variable(_) | Slot::Run(_))
    }
}

/// A value known before the evaluation: a constant (its index), or a parameter or bind
/// register.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Invariant {
    Constant(u32),
    Register(Slot),
}

/// The value of a subtree during compilation.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Operand {
    Invariant(Invariant),
    /// `scale·reg + offset`, computed per evaluation (exact programs keep scale 1 and
    /// offset 0).
    Varying {
        scale: Invariant,
        reg: Slot,
        offset: Invariant,
    },
}

/// The operations of the language, as folding and the bind section see them.
#[derive(Clone, Copy, Debug)]
enum Node {
    Neg,
    Add,
    Sub,
    Mul,
    Div,
    Pow(i32),
    Call(Func),
}

impl Node {
    /// The expression `node(#0, #1, …)` over the operands, named by position.
    fn expr(self, arity: usize) -> Expr {
        let mut args = (0..arity).map(|i| Expr::var(i.to_string()));
        let mut next = || args.next().unwrap_or(Expr::Num(f64::NAN));
        match self {
            Node::Neg => Expr::neg(next()),
            Node::Add => Expr::add(next(), next()),
            Node::Sub => Expr::sub(next(), next()),
            Node::Mul => Expr::mul(next(), next()),
            Node::Div => Expr::div(next(), next()),
            Node::Pow(n) => Expr::pow(next(), n),
            Node::Call(func) => Expr::call(func, (0..arity).map(|_| next()).collect()),
        }
    }
}

/// The index of the register for `#i` in [`Node::expr`].
fn position(name: &str) -> Option<usize> {
    name.parse().ok()
}

struct Builder<'a> {
    signature: &'a Signature<'a>,
    arithmetic: Arithmetic,
    constants: Vec<Constant>,
    constant_index: HashMap<(u64, u64, u64), u32>,
    one: Invariant,
    zero: Invariant,
    bind: Vec<Instr<Slot>>,
    run: Vec<Instr<Slot>>,
    /// Hash-consing of instructions by operation.
    memo: HashMap<Op<Slot>, Slot>,
    /// Fused programs: `sin_cos` by operand, the register of the sine (cosine next).
    sin_cos: HashMap<Slot, Slot>,
    next_bind: u32,
    next_run: u32,
}

fn index(value: usize) -> Result<u32, FlatError> {
    u32::try_from(value).map_err(|_| FlatError::TooLarge)
}

impl<'a> Builder<'a> {
    fn new(signature: &'a Signature<'a>, arithmetic: Arithmetic) -> Builder<'a> {
        let mut builder = Builder {
            signature,
            arithmetic,
            constants: Vec::new(),
            constant_index: HashMap::new(),
            one: Invariant::Constant(0),
            zero: Invariant::Constant(0),
            bind: Vec::new(),
            run: Vec::new(),
            memo: HashMap::new(),
            sin_cos: HashMap::new(),
            next_bind: 0,
            next_run: 0,
        };
        builder.one = builder.literal(1.0, "literal");
        builder.zero = builder.literal(0.0, "literal");
        builder
    }

    fn fused(&self) -> bool {
        self.arithmetic == Arithmetic::Fused
    }

    fn constant(&mut self, constant: Constant) -> Invariant {
        // Fused programs compute in `f64` only: equal values share, whatever their
        // enclosures.
        let key = constant.key(!self.fused());
        if let Some(id) = key.and_then(|key| self.constant_index.get(&key)) {
            return Invariant::Constant(*id);
        }
        // Too many constants to index fail the layout in `compile`.
        let id = u32::try_from(self.constants.len()).unwrap_or(u32::MAX);
        self.constants.push(constant);
        if let Some(key) = key {
            self.constant_index.insert(key, id);
        }
        Invariant::Constant(id)
    }

    /// A number as the tree evaluators read a literal (`what = "literal"`) or a variable's
    /// value (`"variable"`): non-finite fails in `f64`, the interval is the point.
    fn literal(&mut self, value: f64, what: &'static str) -> Invariant {
        let constant = Constant {
            value: if value.is_finite() {
                Ok(value)
            } else {
                Err(EvalError::NonFinite { operation: what })
            },
            range: Ok(Interval::point(value)),
            origin: format!("{value:?}"),
        };
        self.constant(constant)
    }

    fn constant_of(&self, invariant: Invariant) -> Option<&Constant> {
        match invariant {
            Invariant::Constant(id) => self.constants.get(id as usize),
            Invariant::Register(_) => None,
        }
    }

    /// Whether the invariant is the constant `x` in `f64`.
    fn is(&self, invariant: Invariant, x: f64) -> bool {
        self.constant_of(invariant).is_some_and(|c| c.is(x))
    }

    fn fresh(&mut self, varies: bool, count: u32) -> Result<Slot, FlatError> {
        let next = if varies {
            &mut self.next_run
        } else {
            &mut self.next_bind
        };
        let start = *next;
        *next = start.checked_add(count).ok_or(FlatError::TooLarge)?;
        Ok(if varies {
            Slot::Run(start)
        } else {
            Slot::Bind(start)
        })
    }

    /// Emits `op` (or finds it already emitted) in the bind section when no operand
    /// varies, else in the run section.
    fn emit(&mut self, op: Op<Slot>) -> Result<Slot, FlatError> {
        if let Some(&slot) = self.memo.get(&op) {
            return Ok(slot);
        }
        let varies = op.operands().into_iter().any(Slot::varies);
        let dst = self.fresh(varies, 1)?;
        let instr = Instr { op, dst };
        if varies {
            self.run.push(instr);
        } else {
            self.bind.push(instr);
        }
        self.memo.insert(op, dst);
        Ok(dst)
    }

    /// A register as an operand, varying ones as `1·reg + 0`.
    fn operand(&self, reg: Slot) -> Operand {
        match reg {
            Slot::Parameter(_) | Slot::Bind(_) => Operand::Invariant(Invariant::Register(reg)),
            Slot::Constant(id) => Operand::Invariant(Invariant::Constant(id)),
            Slot::Variable(_) | Slot::Run(_) => Operand::Varying {
                scale: self.one,
                reg,
                offset: self.zero,
            },
        }
    }

    fn invariant_slot(invariant: Invariant) -> Slot {
        match invariant {
            Invariant::Constant(id) => Slot::Constant(id),
            Invariant::Register(slot) => slot,
        }
    }

    /// The register holding an operand's value, emitting what it takes.
    fn materialize(&mut self, operand: Operand) -> Result<Slot, FlatError> {
        match operand {
            Operand::Invariant(invariant) => Ok(Builder::invariant_slot(invariant)),
            Operand::Varying { scale, reg, offset } => {
                let s = Builder::invariant_slot(scale);
                let k = Builder::invariant_slot(offset);
                match (self.is(scale, 1.0), self.is(offset, 0.0)) {
                    (true, true) => Ok(reg),
                    (false, true) => self.emit(Op::Mul(reg, s)),
                    (true, false) => self.emit(Op::Add(reg, k)),
                    (false, false) => self.emit(Op::Affine(reg, s, k)),
                }
            }
        }
    }

    /// `node` applied to operands as they are: folded when all are constants, else one
    /// instruction (in the bind section when all are invariant).
    fn apply(&mut self, node: Node, operands: &[Operand]) -> Result<Operand, FlatError> {
        let constants: Option<Vec<&Constant>> = operands
            .iter()
            .map(|operand| match operand {
                Operand::Invariant(invariant) => self.constant_of(*invariant),
                Operand::Varying { .. } => None,
            })
            .collect();
        if let Some(constants) = constants {
            let folded = fold(node, &constants);
            return Ok(Operand::Invariant(self.constant(folded)));
        }
        let regs = operands
            .iter()
            .map(|operand| self.materialize(*operand))
            .collect::<Result<Vec<Slot>, FlatError>>()?;
        let op = match (node, regs.as_slice()) {
            (Node::Neg, &[a]) => Op::Neg(a),
            (Node::Add, &[a, b]) => Op::Add(a, b),
            (Node::Sub, &[a, b]) => Op::Sub(a, b),
            (Node::Mul, &[a, b]) => Op::Mul(a, b),
            (Node::Div, &[a, b]) => Op::Div(a, b),
            (Node::Pow(n), &[a]) => Op::Powi(a, n),
            (Node::Call(Func::Sin), &[x]) if self.fused() => {
                return self.sin_or_cos(x, false).map(|reg| self.operand(reg));
            }
            (Node::Call(Func::Cos), &[x]) if self.fused() => {
                return self.sin_or_cos(x, true).map(|reg| self.operand(reg));
            }
            (Node::Call(Func::Sin), &[x]) => Op::Sin(x),
            (Node::Call(Func::Cos), &[x]) => Op::Cos(x),
            (Node::Call(Func::Tan), &[x]) => Op::Tan(x),
            (Node::Call(Func::Atan2), &[y, x]) => Op::Atan2(y, x),
            (Node::Call(Func::Sqrt), &[x]) => Op::Sqrt(x),
            (Node::Call(Func::Abs), &[x]) => Op::Abs(x),
            (Node::Call(Func::Min), &[a, b]) => Op::Min(a, b),
            (Node::Call(Func::Max), &[a, b]) => Op::Max(a, b),
            (Node::Call(Func::Clamp), &[x, lo, hi]) => Op::Clamp(x, lo, hi),
            (Node::Call(Func::Sat), &[x, limit]) => {
                // clamp(x, -limit, limit), as the language defines it.
                let limit_operand = self.operand(limit);
                let negated = self.apply(Node::Neg, &[limit_operand])?;
                let lo = self.materialize(negated)?;
                Op::Clamp(x, lo, limit)
            }
            (Node::Call(func), _) => {
                return Err(FlatError::WrongArity {
                    func,
                    got: regs.len(),
                });
            }
            _ => {
                return Err(FlatError::Internal(
                    "an operation with the wrong operand count",
                ));
            }
        };
        self.emit(op).map(|reg| self.operand(reg))
    }

    fn invariant_op(&mut self, node: Node, operands: &[Invariant]) -> Result<Invariant, FlatError> {
        if let Some(shortcut) = self.identity(node, operands) {
            return Ok(shortcut);
        }
        let operands: Vec<Operand> = operands.iter().map(|i| Operand::Invariant(*i)).collect();
        match self.apply(node, &operands)? {
            Operand::Invariant(invariant) => Ok(invariant),
            Operand::Varying { .. } => {
                Err(FlatError::Internal("an operation on invariants varies"))
            }
        }
    }

    /// Fused coefficients of bind-time registers: `0 + p = p`, `1·p = p`, `0·p = 0` and
    /// `p/1 = p`, up to the sign of zero (bind-time values are finite, or the binding
    /// fails). Coefficients that are both constants fold as usual.
    fn identity(&self, node: Node, operands: &[Invariant]) -> Option<Invariant> {
        let register = |i: &Invariant| matches!(i, Invariant::Register(_));
        if !self.fused() || !operands.iter().any(register) {
            return None;
        }
        match (node, operands) {
            (Node::Add, &[a, b]) if self.is(a, 0.0) => Some(b),
            (Node::Add, &[a, b]) if self.is(b, 0.0) => Some(a),
            (Node::Mul, &[a, b]) if self.is(a, 1.0) => Some(b),
            (Node::Mul, &[a, b]) if self.is(b, 1.0) => Some(a),
            (Node::Mul, &[a, b]) if self.is(a, 0.0) || self.is(b, 0.0) => Some(self.zero),
            (Node::Div, &[a, b]) if self.is(b, 1.0) => Some(a),
            _ => None,
        }
    }

    fn sin_or_cos(&mut self, arg: Slot, cosine: bool) -> Result<Slot, FlatError> {
        let sine = match self.sin_cos.get(&arg) {
            Some(&reg) => reg,
            None => {
                let varies = arg.varies();
                let dst = self.fresh(varies, 2)?;
                let instr = Instr {
                    op: Op::SinCos(arg),
                    dst,
                };
                if varies {
                    self.run.push(instr);
                } else {
                    self.bind.push(instr);
                }
                self.sin_cos.insert(arg, dst);
                dst
            }
        };
        Ok(match (sine, cosine) {
            (Slot::Run(i), true) => Slot::Run(i + 1),
            (Slot::Bind(i), true) => Slot::Bind(i + 1),
            (slot, _) => slot,
        })
    }

    // ---- Fused arithmetic: varying operands as `scale·reg + offset`. ----

    fn varying(&self, scale: Invariant, reg: Slot, offset: Invariant) -> Operand {
        Operand::Varying { scale, reg, offset }
    }

    fn negate(&mut self, a: Operand) -> Result<Operand, FlatError> {
        match a {
            Operand::Varying { scale, reg, offset } if self.fused() => {
                let scale = self.invariant_op(Node::Neg, &[scale])?;
                let offset = self.invariant_op(Node::Neg, &[offset])?;
                Ok(self.varying(scale, reg, offset))
            }
            _ => self.apply(Node::Neg, &[a]),
        }
    }

    fn add(&mut self, a: Operand, b: Operand) -> Result<Operand, FlatError> {
        use Operand::{Invariant as Inv, Varying};
        if !self.fused() {
            return self.apply(Node::Add, &[a, b]);
        }
        match (a, b) {
            (Inv(_), Inv(_)) => self.apply(Node::Add, &[a, b]),
            (Inv(c), Varying { scale, reg, offset }) | (Varying { scale, reg, offset }, Inv(c)) => {
                let offset = self.invariant_op(Node::Add, &[offset, c])?;
                Ok(self.varying(scale, reg, offset))
            }
            (
                Varying {
                    scale: s1,
                    reg: r1,
                    offset: k1,
                },
                Varying {
                    scale: s2,
                    reg: r2,
                    offset: k2,
                },
            ) => {
                if r1 == r2 {
                    let scale = self.invariant_op(Node::Add, &[s1, s2])?;
                    let offset = self.invariant_op(Node::Add, &[k1, k2])?;
                    return Ok(self.varying(scale, r1, offset));
                }
                let offset = self.invariant_op(Node::Add, &[k1, k2])?;
                let unit = |builder: &Builder, s: Invariant, x: f64| builder.is(s, x);
                let op = if self.is(offset, 0.0) && unit(self, s1, 1.0) && unit(self, s2, 1.0) {
                    Op::Add(r1, r2)
                } else if self.is(offset, 0.0) && unit(self, s1, 1.0) && unit(self, s2, -1.0) {
                    Op::Sub(r1, r2)
                } else if self.is(offset, 0.0) && unit(self, s1, -1.0) && unit(self, s2, 1.0) {
                    Op::Sub(r2, r1)
                } else {
                    Op::Lin2(
                        r1,
                        Builder::invariant_slot(s1),
                        r2,
                        Builder::invariant_slot(s2),
                        Builder::invariant_slot(offset),
                    )
                };
                self.emit(op).map(|reg| self.operand(reg))
            }
        }
    }

    fn sub(&mut self, a: Operand, b: Operand) -> Result<Operand, FlatError> {
        match (a, b) {
            (Operand::Invariant(_), Operand::Invariant(_)) => self.apply(Node::Sub, &[a, b]),
            _ if self.fused() => {
                let b = self.negate(b)?;
                self.add(a, b)
            }
            _ => self.apply(Node::Sub, &[a, b]),
        }
    }

    /// A fused operand as `scale·reg` (materializing an offset or a zero scale).
    fn scaled(&mut self, operand: Operand) -> Result<(Invariant, Slot), FlatError> {
        match operand {
            Operand::Varying { scale, reg, offset }
                if self.is(offset, 0.0) && !self.is(scale, 0.0) =>
            {
                Ok((scale, reg))
            }
            other => Ok((self.one, self.materialize(other)?)),
        }
    }

    fn mul(&mut self, a: Operand, b: Operand) -> Result<Operand, FlatError> {
        use Operand::{Invariant as Inv, Varying};
        if !self.fused() {
            return self.apply(Node::Mul, &[a, b]);
        }
        match (a, b) {
            (Inv(_), Inv(_)) => self.apply(Node::Mul, &[a, b]),
            (Inv(c), Varying { scale, reg, offset }) | (Varying { scale, reg, offset }, Inv(c)) => {
                let scale = self.invariant_op(Node::Mul, &[c, scale])?;
                let offset = self.invariant_op(Node::Mul, &[c, offset])?;
                Ok(self.varying(scale, reg, offset))
            }
            (Varying { .. }, Varying { .. }) => {
                let (s1, r1) = self.scaled(a)?;
                let (s2, r2) = self.scaled(b)?;
                let product = if r1 == r2 {
                    self.emit(Op::Square(r1))?
                } else {
                    self.emit(Op::Mul(r1.min(r2), r1.max(r2)))?
                };
                let scale = self.invariant_op(Node::Mul, &[s1, s2])?;
                Ok(self.varying(scale, product, self.zero))
            }
        }
    }

    fn div(&mut self, a: Operand, b: Operand) -> Result<Operand, FlatError> {
        use Operand::{Invariant as Inv, Varying};
        if !self.fused() {
            return self.apply(Node::Div, &[a, b]);
        }
        match (a, b) {
            (Inv(_), Inv(_)) => self.apply(Node::Div, &[a, b]),
            (Varying { scale, reg, offset }, Inv(c)) => {
                let scale = self.invariant_op(Node::Div, &[scale, c])?;
                // A zero offset stays zero over a bind-time divisor: the scale's division
                // still fails where the divisor does.
                let offset = match c {
                    Invariant::Register(_) if self.is(offset, 0.0) => self.zero,
                    _ => self.invariant_op(Node::Div, &[offset, c])?,
                };
                Ok(self.varying(scale, reg, offset))
            }
            (Inv(c), Varying { .. }) => {
                let (s, r) = self.scaled(b)?;
                let reciprocal = self.emit(Op::Recip(r))?;
                let scale = self.invariant_op(Node::Div, &[c, s])?;
                Ok(self.varying(scale, reciprocal, self.zero))
            }
            (Varying { .. }, Varying { .. }) => {
                let (s1, r1) = self.scaled(a)?;
                let (s2, r2) = self.scaled(b)?;
                let quotient = self.emit(Op::Div(r1, r2))?;
                let scale = self.invariant_op(Node::Div, &[s1, s2])?;
                Ok(self.varying(scale, quotient, self.zero))
            }
        }
    }

    fn pow(&mut self, a: Operand, n: i32) -> Result<Operand, FlatError> {
        match (a, n) {
            // `a^1 = a` (bit for bit in `f64`; intervals round powers outward).
            (Operand::Varying { .. }, 1) if self.fused() => Ok(a),
            (Operand::Varying { .. }, n) if self.fused() && n != 0 => {
                let (s, r) = self.scaled(a)?;
                let power = match n {
                    2 => self.emit(Op::Square(r))?,
                    -1 => self.emit(Op::Recip(r))?,
                    n => self.emit(Op::Powi(r, n))?,
                };
                let scale = self.invariant_op(Node::Pow(n), &[s])?;
                Ok(self.varying(scale, power, self.zero))
            }
            _ => self.apply(Node::Pow(n), &[a]),
        }
    }

    fn compile(&mut self, expr: &Expr) -> Result<Operand, FlatError> {
        match expr {
            Expr::Num(value) => Ok(Operand::Invariant(self.literal(*value, "literal"))),
            Expr::Var(name) => self.name(name),
            Expr::Neg(a) => {
                let a = self.compile(a)?;
                self.negate(a)
            }
            Expr::Add(a, b) => {
                let (a, b) = (self.compile(a)?, self.compile(b)?);
                self.add(a, b)
            }
            Expr::Sub(a, b) => {
                let (a, b) = (self.compile(a)?, self.compile(b)?);
                self.sub(a, b)
            }
            Expr::Mul(a, b) => {
                let (a, b) = (self.compile(a)?, self.compile(b)?);
                self.mul(a, b)
            }
            Expr::Div(a, b) => {
                let (a, b) = (self.compile(a)?, self.compile(b)?);
                self.div(a, b)
            }
            Expr::Pow(a, n) => {
                let a = self.compile(a)?;
                self.pow(a, *n)
            }
            Expr::Call(func, args) => {
                if args.len() != func.arity() {
                    return Err(FlatError::WrongArity {
                        func: *func,
                        got: args.len(),
                    });
                }
                let operands = args
                    .iter()
                    .map(|arg| self.compile(arg))
                    .collect::<Result<Vec<Operand>, FlatError>>()?;
                self.apply(Node::Call(*func), &operands)
            }
        }
    }

    fn name(&mut self, name: &str) -> Result<Operand, FlatError> {
        let signature = self.signature;
        if let Some(i) = signature.variables.iter().position(|v| *v == name) {
            return Ok(self.operand(Slot::Variable(index(i)?)));
        }
        if let Some(i) = signature.parameters.iter().position(|p| *p == name) {
            return Ok(self.operand(Slot::Parameter(index(i)?)));
        }
        match (signature.constants)(name) {
            Some(value) => Ok(Operand::Invariant(self.literal(value, "variable"))),
            None => Err(FlatError::UnknownName(name.to_string())),
        }
    }

    /// A register divided by more than once gets one reciprocal, and the divisions become
    /// multiplications (within an ulp).
    fn share_divisors(&mut self) -> Result<(), FlatError> {
        let mut uses: HashMap<Slot, usize> = HashMap::new();
        for instr in &self.run {
            if let Op::Div(_, b) | Op::Recip(b) = instr.op {
                *uses.entry(b).or_default() += 1;
            }
        }
        // Only reciprocals computed before a division can serve it.
        let mut reciprocal: HashMap<Slot, Slot> = HashMap::new();
        let mut rewritten = Vec::with_capacity(self.run.len());
        for instr in std::mem::take(&mut self.run) {
            match instr.op {
                Op::Recip(b) => {
                    reciprocal.entry(b).or_insert(instr.dst);
                    rewritten.push(instr);
                }
                Op::Div(a, b) if uses.get(&b).copied().unwrap_or(0) > 1 => {
                    let r = match reciprocal.get(&b) {
                        Some(&r) => r,
                        None => {
                            let dst = self.fresh(true, 1)?;
                            rewritten.push(Instr {
                                op: Op::Recip(b),
                                dst,
                            });
                            reciprocal.insert(b, dst);
                            dst
                        }
                    };
                    rewritten.push(Instr {
                        op: Op::Mul(a, r),
                        dst: instr.dst,
                    });
                }
                _ => rewritten.push(instr),
            }
        }
        self.run = rewritten;
        Ok(())
    }
}

/// Folds `node` over constants with the tree evaluators themselves, in both arithmetics.
fn fold(node: Node, operands: &[&Constant]) -> Constant {
    let expr = node.expr(operands.len());
    let value = match operands.iter().find_map(|c| c.value.clone().err()) {
        Some(error) => Err(error),
        None => expr.eval(&|name| {
            position(name)
                .and_then(|i| operands.get(i))
                .and_then(|c| c.value.clone().ok())
        }),
    };
    let range = match operands.iter().find_map(|c| c.range.clone().err()) {
        Some(error) => Err(error),
        None => expr.eval_interval(&|name| {
            position(name)
                .and_then(|i| operands.get(i))
                .and_then(|c| c.range.clone().ok())
        }),
    };
    let inherited = operands
        .iter()
        .find(|c| c.value.is_err() || c.range.is_err());
    let origin = match inherited {
        Some(failing) => failing.origin.clone(),
        None => expr
            .substitute(&|name| {
                position(name)
                    .and_then(|i| operands.get(i))
                    .and_then(|c| c.value.clone().ok())
                    .map(Expr::Num)
            })
            .to_string(),
    };
    Constant {
        value,
        range,
        origin,
    }
}

/// Compiles `exprs` over `signature` (see [`FlatProgram::compile`]).
pub(super) fn compile<E: Borrow<Expr>>(
    exprs: &[E],
    signature: &Signature<'_>,
    arithmetic: Arithmetic,
) -> Result<FlatProgram, FlatError> {
    for (i, name) in signature
        .variables
        .iter()
        .chain(signature.parameters)
        .enumerate()
    {
        let earlier = signature.variables.iter().chain(signature.parameters);
        if earlier.take(i).any(|other| other == name) {
            return Err(FlatError::DuplicateName((*name).to_string()));
        }
    }
    let mut builder = Builder::new(signature, arithmetic);
    let mut outputs = Vec::with_capacity(exprs.len());
    for expr in exprs {
        let operand = builder.compile(expr.borrow())?;
        outputs.push(builder.materialize(operand)?);
    }
    if builder.fused() {
        builder.share_divisors()?;
    }
    let layout = Layout {
        variables: index(signature.variables.len())?,
        parameters: index(signature.parameters.len())?,
        constants: index(builder.constants.len())?,
        bind: builder.next_bind,
        run: builder.next_run,
    };
    let total = layout.total().ok_or(FlatError::TooLarge)?;
    let relocate = |slot: Slot| -> u32 {
        // In range: every section's start plus its count is at most `total`.
        match slot {
            Slot::Variable(i) => i,
            Slot::Parameter(i) => layout.variables + i,
            Slot::Constant(i) => layout.variables + layout.parameters + i,
            Slot::Bind(i) => layout.variables + layout.parameters + layout.constants + i,
            Slot::Run(i) => {
                layout.variables + layout.parameters + layout.constants + layout.bind + i
            }
        }
    };
    let place = |instrs: &[Instr<Slot>]| -> Vec<Instr<u32>> {
        instrs
            .iter()
            .map(|instr| Instr {
                op: instr.op.map(relocate),
                dst: relocate(instr.dst),
            })
            .collect()
    };
    let bind = place(&builder.bind);
    let run = place(&builder.run);
    let outputs: Vec<u32> = outputs.into_iter().map(relocate).collect();
    let in_range = |reg: u32| reg < total;
    let written = |instr: &Instr<u32>| match instr.op {
        Op::SinCos(_) => instr.dst.checked_add(1).is_some_and(in_range),
        _ => in_range(instr.dst),
    };
    if !bind
        .iter()
        .chain(&run)
        .all(|instr| written(instr) && instr.op.operands().into_iter().all(in_range))
        || !outputs.iter().copied().all(in_range)
    {
        return Err(FlatError::TooLarge);
    }
    // Every parameter, and every bind-time value, must be finite.
    let mut checked_bind: Vec<u32> = (layout.variables..layout.variables + layout.parameters)
        .chain(bind.iter().map(|instr| instr.dst))
        .collect();
    checked_bind.extend(
        bind.iter()
            .filter(|instr| matches!(instr.op, Op::SinCos(_)))
            .map(|instr| instr.dst + 1),
    );
    checked_bind.extend(bind.iter().flat_map(|instr| instr.op.hiding_operands()));
    let mut checked_run = outputs.clone();
    checked_run.extend(run.iter().flat_map(|instr| instr.op.hiding_operands()));
    for checked in [&mut checked_bind, &mut checked_run] {
        checked.sort_unstable();
        checked.dedup();
    }
    Ok(FlatProgram {
        id: super::next_program_id(),
        arithmetic,
        layout,
        constants: builder.constants,
        bind,
        run,
        outputs,
        checked_bind,
        checked_run,
    })
}
