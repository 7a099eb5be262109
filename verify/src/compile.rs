//! Spec expressions compiled once into a flat register program.
//!
//! The simulator evaluates the dynamics tens of thousands of times per run, so it does not
//! walk the [`Expr`] tree. [`Program::compile`] lowers a list of expressions into one
//! straight-line program:
//!
//! - variables named in `variables` become the first registers, in that order;
//! - parameters (anything else the resolver knows) are folded into constants, and so is
//!   every subtree without a variable, each evaluated by [`Expr::eval`] itself;
//! - constant factors and offsets fold across the tree: an operand is kept as
//!   `scale·register + offset` until an operation needs its value, so `-(0.75·g·sin θ/L)/D1`
//!   is one multiply by `−0.75·g/L` and one division, and `a·x + b·y + c` is one `lin2`
//!   instruction;
//! - structurally equal subtrees are computed once (hash-consing), so a definition inlined
//!   several times (`D1` in `f1`, `f2` and `g1`) costs one evaluation, and a register
//!   divided by more than once gets one reciprocal;
//! - `sin(a)` and `cos(a)` of the same operand share one [`sin_cos`] (one range reduction).
//!
//! Folding reassociates constants and turns divisions into multiplications by reciprocals,
//! so values differ from [`Expr::eval`] by a few ulps (the tests hold them to 1e-12).
//! Errors agree: the tree evaluator rejects any non-finite intermediate, and
//! [`Program::eval`] rejects an evaluation in which a used variable or any computed
//! register is non-finite (checked on the registers where it must show, see
//! [`Program::run`]). Constant subtrees that fail are compile errors, since they fail at every
//! point. On the bundled spec the six state derivatives take 25 instructions (from 277
//! tree nodes).

use std::collections::HashMap;

use model_spec::expr::{Expr, Func};

/// Why a set of expressions could not be compiled.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum CompileError {
    /// A name is neither a variable of the program nor a known parameter.
    #[error("unknown variable '{0}'")]
    UnknownVariable(String),
    /// A constant subexpression fails to evaluate (it would fail at every point).
    #[error("constant subexpression '{expr}' cannot be evaluated: {reason}")]
    Constant {
        /// The subexpression, printed.
        expr: String,
        /// Why it fails.
        reason: String,
    },
    /// A call with the wrong number of arguments.
    #[error("{func} takes {} arguments, got {got}", func.arity())]
    WrongArity {
        /// The function.
        func: Func,
        /// The number of arguments given.
        got: usize,
    },
    /// The program would need more registers than a `u32` indexes.
    #[error("the program is too large")]
    TooLarge,
}

/// Why a compiled program could not be evaluated at a point.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum ProgramError {
    /// The variable or output slice has the wrong length.
    #[error("expected {expected} {what}, got {got}")]
    Arity {
        /// `variables` or `outputs`.
        what: &'static str,
        /// The program's count.
        expected: usize,
        /// The slice's length.
        got: usize,
    },
    /// A variable or an intermediate value is infinite or NaN (overflow, division by
    /// zero, `sqrt` of a negative number, a pole of `tan`).
    #[error("a non-finite value arose in the evaluation")]
    NonFinite,
}

/// A register index.
type Reg = u32;

/// One instruction's operation; operands are register indices (constants live in
/// registers too).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
enum Op {
    Neg(Reg),
    Add(Reg, Reg),
    Sub(Reg, Reg),
    Mul(Reg, Reg),
    Div(Reg, Reg),
    Square(Reg),
    Recip(Reg),
    Powi(Reg, i32),
    /// `s·r + k`: (r, s, k).
    Affine(Reg, Reg, Reg),
    /// `s1·r1 + s2·r2 + k`: (r1, s1, r2, s2, k).
    Lin2(Reg, Reg, Reg, Reg, Reg),
    /// Writes `sin` to `dst` and `cos` to `dst + 1`.
    SinCos(Reg),
    Tan(Reg),
    Atan2(Reg, Reg),
    Sqrt(Reg),
    Abs(Reg),
    Min(Reg, Reg),
    Max(Reg, Reg),
    Clamp(Reg, Reg, Reg),
}

impl Op {
    /// The same operation with every register mapped.
    fn map(self, f: impl Fn(Reg) -> Reg) -> Op {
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
}

/// An instruction: an operation and the register it writes.
#[derive(Clone, Copy, Debug)]
struct Instr {
    op: Op,
    dst: Reg,
}

/// A value during compilation: a folded constant, or `scale·reg + offset` kept symbolic
/// so that constant factors and offsets fold across the tree.
#[derive(Clone, Copy, Debug)]
enum Operand {
    Const(f64),
    Affine { scale: f64, reg: Reg, offset: f64 },
}

impl Operand {
    fn reg(reg: Reg) -> Operand {
        Operand::Affine {
            scale: 1.0,
            reg,
            offset: 0.0,
        }
    }
}

/// A compiled straight-line program with its own register file.
///
/// Evaluating needs `&mut self` for the registers; clone the program for another thread.
#[derive(Clone, Debug)]
pub struct Program {
    n_variables: usize,
    instrs: Vec<Instr>,
    /// Where each output is read from.
    outputs: Vec<Reg>,
    /// The registers whose finiteness decides the evaluation's (see [`Program::run`]).
    checked: Vec<Reg>,
    /// The register file: variables, then constants, then instruction results.
    regs: Vec<f64>,
}

/// Builds a program.
struct Builder<'a> {
    variables: &'a [&'a str],
    resolve: &'a dyn Fn(&str) -> Option<f64>,
    constants: Vec<f64>,
    constant_index: HashMap<u64, Reg>,
    instrs: Vec<Instr>,
    /// Hash-consing of instructions by operation.
    memo: HashMap<Op, Reg>,
    /// `sin_cos` by operand: the register of the sine (cosine at +1).
    sin_cos: HashMap<Reg, Reg>,
    /// The next free result register, counted from the first result register.
    next: usize,
}

/// Constants live after the variables, results after the constants; results are numbered
/// in a separate space during building (this bit set) and relocated at the end.
const RESULT_BIT: Reg = 1 << 31;

impl Builder<'_> {
    fn constant(&mut self, value: f64) -> Result<Reg, CompileError> {
        let key = value.to_bits();
        if let Some(&reg) = self.constant_index.get(&key) {
            return Ok(reg);
        }
        let reg = Reg::try_from(self.variables.len() + self.constants.len())
            .map_err(|_| CompileError::TooLarge)?;
        if reg >= RESULT_BIT {
            return Err(CompileError::TooLarge);
        }
        self.constants.push(value);
        self.constant_index.insert(key, reg);
        Ok(reg)
    }

    fn fresh(&mut self, count: usize) -> Result<Reg, CompileError> {
        let reg = Reg::try_from(self.next).map_err(|_| CompileError::TooLarge)?;
        if reg >= RESULT_BIT {
            return Err(CompileError::TooLarge);
        }
        self.next += count;
        Ok(reg | RESULT_BIT)
    }

    fn emit(&mut self, op: Op) -> Result<Reg, CompileError> {
        if let Some(&reg) = self.memo.get(&op) {
            return Ok(reg);
        }
        let dst = self.fresh(1)?;
        self.instrs.push(Instr { op, dst });
        self.memo.insert(op, dst);
        Ok(dst)
    }

    /// The register holding an operand's value, emitting what it takes.
    fn materialize(&mut self, operand: Operand) -> Result<Reg, CompileError> {
        match operand {
            Operand::Const(value) => self.constant(value),
            Operand::Affine { scale, reg, offset } => match (scale == 1.0, offset == 0.0) {
                (true, true) => Ok(reg),
                (false, true) => {
                    let s = self.constant(scale)?;
                    self.emit(Op::Mul(reg, s))
                }
                (true, false) => {
                    let k = self.constant(offset)?;
                    self.emit(Op::Add(reg, k))
                }
                (false, false) => {
                    let s = self.constant(scale)?;
                    let k = self.constant(offset)?;
                    self.emit(Op::Affine(reg, s, k))
                }
            },
        }
    }

    /// `scale·reg + offset`, or an error when folding overflowed a coefficient.
    fn affine(&mut self, scale: f64, reg: Reg, offset: f64) -> Result<Operand, CompileError> {
        if scale.is_finite() && offset.is_finite() {
            Ok(Operand::Affine { scale, reg, offset })
        } else {
            Err(CompileError::Constant {
                expr: format!("{scale} * r{reg} + {offset}"),
                reason: "a folded coefficient is not finite".into(),
            })
        }
    }

    fn sin_or_cos(&mut self, arg: Reg, cosine: bool) -> Result<Reg, CompileError> {
        let sine = match self.sin_cos.get(&arg) {
            Some(&reg) => reg,
            None => {
                let dst = self.fresh(2)?;
                self.instrs.push(Instr {
                    op: Op::SinCos(arg),
                    dst,
                });
                self.sin_cos.insert(arg, dst);
                dst
            }
        };
        Ok(if cosine { sine + 1 } else { sine })
    }

    /// Folds `node`, whose operands are all literals, with [`Expr::eval`] itself.
    fn fold(node: Expr) -> Result<Operand, CompileError> {
        node.eval(&|_: &str| None)
            .map(Operand::Const)
            .map_err(|error| CompileError::Constant {
                expr: node.to_string(),
                reason: error.to_string(),
            })
    }

    fn negate(&mut self, a: Operand) -> Result<Operand, CompileError> {
        match a {
            Operand::Const(x) => Builder::fold(Expr::neg(Expr::Num(x))),
            Operand::Affine { scale, reg, offset } => self.affine(-scale, reg, -offset),
        }
    }

    fn add(&mut self, a: Operand, b: Operand) -> Result<Operand, CompileError> {
        use Operand::{Affine, Const};
        match (a, b) {
            (Const(x), Const(y)) => Builder::fold(Expr::add(Expr::Num(x), Expr::Num(y))),
            (Const(c), Affine { scale, reg, offset })
            | (Affine { scale, reg, offset }, Const(c)) => self.affine(scale, reg, offset + c),
            (
                Affine {
                    scale: s1,
                    reg: r1,
                    offset: k1,
                },
                Affine {
                    scale: s2,
                    reg: r2,
                    offset: k2,
                },
            ) => {
                if r1 == r2 {
                    return self.affine(s1 + s2, r1, k1 + k2);
                }
                let offset = k1 + k2;
                let op = if offset == 0.0 && s1 == 1.0 && s2 == 1.0 {
                    Op::Add(r1, r2)
                } else if offset == 0.0 && s1 == 1.0 && s2 == -1.0 {
                    Op::Sub(r1, r2)
                } else if offset == 0.0 && s1 == -1.0 && s2 == 1.0 {
                    Op::Sub(r2, r1)
                } else {
                    let (c1, c2, k) = (
                        self.constant(s1)?,
                        self.constant(s2)?,
                        self.constant(offset)?,
                    );
                    Op::Lin2(r1, c1, r2, c2, k)
                };
                self.emit(op).map(Operand::reg)
            }
        }
    }

    fn mul(&mut self, a: Operand, b: Operand) -> Result<Operand, CompileError> {
        use Operand::{Affine, Const};
        match (a, b) {
            (Const(x), Const(y)) => Builder::fold(Expr::mul(Expr::Num(x), Expr::Num(y))),
            (Const(c), Affine { scale, reg, offset })
            | (Affine { scale, reg, offset }, Const(c)) => self.affine(c * scale, reg, c * offset),
            (a @ Affine { .. }, b @ Affine { .. }) => {
                let (s1, r1) = self.scaled(a)?;
                let (s2, r2) = self.scaled(b)?;
                let product = if r1 == r2 {
                    self.emit(Op::Square(r1))?
                } else {
                    self.emit(Op::Mul(r1.min(r2), r1.max(r2)))?
                };
                self.affine(s1 * s2, product, 0.0)
            }
        }
    }

    fn div(&mut self, a: Operand, b: Operand) -> Result<Operand, CompileError> {
        use Operand::{Affine, Const};
        match (a, b) {
            (Const(x), Const(y)) => Builder::fold(Expr::div(Expr::Num(x), Expr::Num(y))),
            (Affine { scale, reg, offset }, Const(c)) => {
                if c == 0.0 {
                    return Err(CompileError::Constant {
                        expr: "x / 0".into(),
                        reason: "division by zero".into(),
                    });
                }
                self.affine(scale / c, reg, offset / c)
            }
            (Const(c), b @ Affine { .. }) => {
                let (s, r) = self.scaled(b)?;
                let reciprocal = self.emit(Op::Recip(r))?;
                self.affine(c / s, reciprocal, 0.0)
            }
            (a @ Affine { .. }, b @ Affine { .. }) => {
                let (s1, r1) = self.scaled(a)?;
                let (s2, r2) = self.scaled(b)?;
                let quotient = self.emit(Op::Div(r1, r2))?;
                self.affine(s1 / s2, quotient, 0.0)
            }
        }
    }

    /// An operand as `scale·reg` (materializing an offset).
    fn scaled(&mut self, operand: Operand) -> Result<(f64, Reg), CompileError> {
        match operand {
            Operand::Affine {
                scale,
                reg,
                offset: 0.0,
            } if scale != 0.0 => Ok((scale, reg)),
            other => Ok((1.0, self.materialize(other)?)),
        }
    }

    fn compile(&mut self, expr: &Expr) -> Result<Operand, CompileError> {
        match expr {
            Expr::Num(value) => Builder::fold(Expr::Num(*value)),
            Expr::Var(name) => {
                if let Some(index) = self.variables.iter().position(|v| v == name) {
                    let reg = Reg::try_from(index).map_err(|_| CompileError::TooLarge)?;
                    return Ok(Operand::reg(reg));
                }
                match (self.resolve)(name) {
                    Some(value) => {
                        Builder::fold(Expr::Num(value)).map_err(|_| CompileError::Constant {
                            expr: name.clone(),
                            reason: "the parameter's value is not finite".into(),
                        })
                    }
                    None => Err(CompileError::UnknownVariable(name.clone())),
                }
            }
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
                if let (Operand::Const(x), Operand::Const(y)) = (a, b) {
                    return Builder::fold(Expr::sub(Expr::Num(x), Expr::Num(y)));
                }
                let b = self.negate(b)?;
                self.add(a, b)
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
                match (a, *n) {
                    (Operand::Const(x), n) => Builder::fold(Expr::pow(Expr::Num(x), n)),
                    // `x^0 = 1` for every x, as the language defines it.
                    (_, 0) => Ok(Operand::Const(1.0)),
                    (a, 1) => Ok(a),
                    (a, n) => {
                        let (s, r) = self.scaled(a)?;
                        let power = match n {
                            2 => self.emit(Op::Square(r))?,
                            -1 => self.emit(Op::Recip(r))?,
                            n => self.emit(Op::Powi(r, n))?,
                        };
                        self.affine(s.powi(n), power, 0.0)
                    }
                }
            }
            Expr::Call(func, args) => {
                if args.len() != func.arity() {
                    return Err(CompileError::WrongArity {
                        func: *func,
                        got: args.len(),
                    });
                }
                let operands = args
                    .iter()
                    .map(|arg| self.compile(arg))
                    .collect::<Result<Vec<_>, _>>()?;
                let constants = operands
                    .iter()
                    .map(|o| match o {
                        Operand::Const(value) => Some(*value),
                        Operand::Affine { .. } => None,
                    })
                    .collect::<Option<Vec<_>>>();
                if let Some(values) = constants {
                    return Builder::fold(Expr::call(
                        *func,
                        values.into_iter().map(Expr::Num).collect(),
                    ));
                }
                let regs = operands
                    .into_iter()
                    .map(|o| self.materialize(o))
                    .collect::<Result<Vec<_>, _>>()?;
                let op = match (func, regs.as_slice()) {
                    (Func::Sin, &[x]) => return self.sin_or_cos(x, false).map(Operand::reg),
                    (Func::Cos, &[x]) => return self.sin_or_cos(x, true).map(Operand::reg),
                    (Func::Tan, &[x]) => Op::Tan(x),
                    (Func::Atan2, &[y, x]) => Op::Atan2(y, x),
                    (Func::Sqrt, &[x]) => Op::Sqrt(x),
                    (Func::Abs, &[x]) => Op::Abs(x),
                    (Func::Min, &[a, b]) => Op::Min(a, b),
                    (Func::Max, &[a, b]) => Op::Max(a, b),
                    (Func::Clamp, &[x, lo, hi]) => Op::Clamp(x, lo, hi),
                    (Func::Sat, &[x, limit]) => {
                        let lo = self.emit(Op::Neg(limit))?;
                        Op::Clamp(x, lo, limit)
                    }
                    _ => {
                        return Err(CompileError::WrongArity {
                            func: *func,
                            got: regs.len(),
                        });
                    }
                };
                self.emit(op).map(Operand::reg)
            }
        }
    }

    /// A register divided by more than once gets one reciprocal, and the divisions become
    /// multiplications (within an ulp).
    fn share_divisors(&mut self) -> Result<(), CompileError> {
        let mut uses: HashMap<Reg, usize> = HashMap::new();
        for instr in &self.instrs {
            match instr.op {
                Op::Div(_, b) | Op::Recip(b) => *uses.entry(b).or_default() += 1,
                _ => {}
            }
        }
        let mut reciprocal: HashMap<Reg, Reg> = self
            .instrs
            .iter()
            .filter_map(|instr| match instr.op {
                Op::Recip(b) => Some((b, instr.dst)),
                _ => None,
            })
            .collect();
        let mut rewritten = Vec::with_capacity(self.instrs.len());
        for instr in std::mem::take(&mut self.instrs) {
            match instr.op {
                Op::Div(a, b) if uses.get(&b).copied().unwrap_or(0) > 1 => {
                    let r = match reciprocal.get(&b) {
                        Some(&r) => r,
                        None => {
                            let dst = self.fresh(1)?;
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
        self.instrs = rewritten;
        Ok(())
    }
}

impl Program {
    /// Compiles `exprs` over `variables` (the program's inputs, in order); every other name
    /// is looked up in `resolve` and folded as a constant.
    pub fn compile(
        exprs: &[Expr],
        variables: &[&str],
        resolve: &dyn Fn(&str) -> Option<f64>,
    ) -> Result<Program, CompileError> {
        let mut builder = Builder {
            variables,
            resolve,
            constants: Vec::new(),
            constant_index: HashMap::new(),
            instrs: Vec::new(),
            memo: HashMap::new(),
            sin_cos: HashMap::new(),
            next: 0,
        };
        let mut outputs = Vec::with_capacity(exprs.len());
        for expr in exprs {
            let operand = builder.compile(expr)?;
            outputs.push(builder.materialize(operand)?);
        }
        builder.share_divisors()?;
        let base = variables.len() + builder.constants.len();
        let total = base + builder.next;
        let base = Reg::try_from(base).map_err(|_| CompileError::TooLarge)?;
        if Reg::try_from(total).is_err() || total >= RESULT_BIT as usize {
            return Err(CompileError::TooLarge);
        }
        let relocate = |reg: Reg| {
            if reg & RESULT_BIT != 0 {
                (reg & !RESULT_BIT) + base
            } else {
                reg
            }
        };
        let instrs: Vec<Instr> = builder
            .instrs
            .iter()
            .map(|instr| Instr {
                dst: relocate(instr.dst),
                op: instr.op.map(relocate),
            })
            .collect();
        let mut regs = vec![0.0; total];
        regs[variables.len()..variables.len() + builder.constants.len()]
            .copy_from_slice(&builder.constants);
        let outputs: Vec<Reg> = outputs.into_iter().map(relocate).collect();
        let mut checked = outputs.clone();
        for instr in &instrs {
            checked.extend(hiding_operands(instr.op));
        }
        checked.sort_unstable();
        checked.dedup();
        Ok(Program {
            n_variables: variables.len(),
            instrs,
            outputs,
            checked,
            regs,
        })
    }

    /// The number of variables the program reads.
    pub fn n_variables(&self) -> usize {
        self.n_variables
    }

    /// The number of values it computes.
    pub fn n_outputs(&self) -> usize {
        self.outputs.len()
    }

    /// A listing of the instructions, one per line, for inspection.
    pub fn listing(&self) -> String {
        self.instrs
            .iter()
            .map(|i| format!("r{} = {:?}\n", i.dst, i.op))
            .collect()
    }

    /// The number of instructions (after folding and sharing).
    pub fn n_instructions(&self) -> usize {
        self.instrs.len()
    }

    /// The variable registers, to be written in place before [`Program::run`] (saves a
    /// copy in hot loops).
    pub fn variables_mut(&mut self) -> &mut [f64] {
        let n = self.n_variables.min(self.regs.len());
        &mut self.regs[..n]
    }

    /// Evaluates at `variables`, writing one value per expression into `outputs`.
    pub fn eval(&mut self, variables: &[f64], outputs: &mut [f64]) -> Result<(), ProgramError> {
        if variables.len() != self.n_variables {
            return Err(ProgramError::Arity {
                what: "variables",
                expected: self.n_variables,
                got: variables.len(),
            });
        }
        self.variables_mut().copy_from_slice(variables);
        self.run(outputs)
    }

    /// Evaluates at the variables already in the registers ([`Program::variables_mut`]).
    pub fn run(&mut self, outputs: &mut [f64]) -> Result<(), ProgramError> {
        if outputs.len() != self.outputs.len() {
            return Err(ProgramError::Arity {
                what: "outputs",
                expected: self.outputs.len(),
                got: outputs.len(),
            });
        }
        let regs = self.regs.as_mut_slice();
        for instr in &self.instrs {
            macro_rules! r {
                ($reg:expr) => {
                    regs[$reg as usize]
                };
            }
            let dst = instr.dst as usize;
            let value = match instr.op {
                Op::Neg(a) => -r!(a),
                Op::Add(a, b) => r!(a) + r!(b),
                Op::Sub(a, b) => r!(a) - r!(b),
                Op::Mul(a, b) => r!(a) * r!(b),
                Op::Div(a, b) => r!(a) / r!(b),
                Op::Square(a) => r!(a) * r!(a),
                Op::Recip(a) => 1.0 / r!(a),
                Op::Powi(a, n) => r!(a).powi(n),
                Op::Affine(x, s, k) => r!(s) * r!(x) + r!(k),
                Op::Lin2(x1, s1, x2, s2, k) => r!(s1) * r!(x1) + r!(s2) * r!(x2) + r!(k),
                Op::SinCos(a) => {
                    let (sin, cos) = sin_cos(r!(a));
                    regs[dst + 1] = cos;
                    sin
                }
                Op::Tan(a) => r!(a).tan(),
                // `+ 0.0` maps -0 to +0, as the language's atan2 does.
                Op::Atan2(y, x) => (r!(y) + 0.0).atan2(r!(x)),
                Op::Sqrt(a) => r!(a).sqrt(),
                Op::Abs(a) => r!(a).abs(),
                Op::Min(a, b) => r!(a).min(r!(b)),
                Op::Max(a, b) => r!(a).max(r!(b)),
                Op::Clamp(x, lo, hi) => r!(x).max(r!(lo)).min(r!(hi)),
            };
            regs[dst] = value;
        }
        // Every operation but a few propagates a non-finite operand (∞·0, ∞ − ∞ and
        // sin ∞ are NaN), so a non-finite intermediate shows in an output or in an operand
        // of one of those few (x/∞ = 0, min/max/clamp drop NaN, atan2 of ∞): checking
        // exactly those registers detects what checking every one would.
        if !self
            .checked
            .iter()
            .all(|&reg| regs[reg as usize].is_finite())
        {
            return Err(ProgramError::NonFinite);
        }
        for (out, &reg) in outputs.iter_mut().zip(&self.outputs) {
            *out = regs[reg as usize];
        }
        Ok(())
    }
}

/// The operands of an operation that can map a non-finite value to a finite one.
fn hiding_operands(op: Op) -> Vec<Reg> {
    match op {
        Op::Div(_, b) => vec![b],
        Op::Recip(a) => vec![a],
        Op::Powi(a, n) if n < 0 => vec![a],
        Op::Atan2(a, b) | Op::Min(a, b) | Op::Max(a, b) => vec![a, b],
        Op::Clamp(a, b, c) => vec![a, b, c],
        _ => Vec::new(),
    }
}

/// `(sin x, cos x)` sharing one range reduction: fdlibm's kernels (error below one ulp)
/// after a three-part Cody–Waite reduction by π/2, for |x| < 2¹⁹·π/2; the standard library
/// elsewhere (and for non-finite x).
pub fn sin_cos(x: f64) -> (f64, f64) {
    const PIO2_1: f64 = 1.570_796_326_734_125_6;
    const PIO2_2: f64 = 6.077_100_506_303_966e-11;
    const PIO2_2T: f64 = 2.022_266_248_795_950_6e-21;
    const PIO2_3: f64 = 2.022_266_248_711_166_5e-21;
    const PIO2_3T: f64 = 8.478_427_660_368_9e-32;
    // Beyond the reduction's range, and for NaN and infinities.
    if x.abs().partial_cmp(&823_549.6) != Some(std::cmp::Ordering::Less) {
        return (x.sin(), x.cos());
    }
    // Round to nearest by the 1.5·2^52 trick (an instruction, unlike `round`): exact for
    // |x·2/π| < 2^51.
    const SHIFTER: f64 = 6_755_399_441_055_744.0;
    let n = (x * std::f64::consts::FRAC_2_PI + SHIFTER) - SHIFTER;
    // Three rounds of Cody–Waite: r + y1 = x − n·π/2 to about 150 bits.
    let r = x - n * PIO2_1;
    let t = r;
    let w = n * PIO2_2;
    let r = t - w;
    let w = n * PIO2_2T - ((t - r) - w);
    let t = r;
    let w2 = n * PIO2_3;
    let r = t - w2;
    let w = n * PIO2_3T - ((t - r) - w2) + w;
    let y0 = r - w;
    let y1 = (r - y0) - w;
    let s = kernel_sin(y0, y1);
    let c = kernel_cos(y0, y1);
    // n fits an i64 exactly here.
    match (n as i64) & 3 {
        0 => (s, c),
        1 => (c, -s),
        2 => (-s, -c),
        _ => (-c, s),
    }
}

/// fdlibm's `__kernel_sin` on [−π/4, π/4], `x + y` the reduced argument.
fn kernel_sin(x: f64, y: f64) -> f64 {
    const S1: f64 = -1.666_666_666_666_663_2e-1;
    const S2: f64 = 8.333_333_333_322_49e-3;
    const S3: f64 = -1.984_126_982_985_795e-4;
    const S4: f64 = 2.755_731_370_707_006_8e-6;
    const S5: f64 = -2.505_076_025_340_686_3e-8;
    const S6: f64 = 1.589_690_995_211_55e-10;
    let z = x * x;
    let v = z * x;
    let r = S2 + z * (S3 + z * (S4 + z * (S5 + z * S6)));
    x - ((z * (0.5 * y - v * r) - y) - v * S1)
}

/// fdlibm's `__kernel_cos` on [−π/4, π/4], `x + y` the reduced argument.
fn kernel_cos(x: f64, y: f64) -> f64 {
    const C1: f64 = 4.166_666_666_666_66e-2;
    const C2: f64 = -1.388_888_888_887_411e-3;
    const C3: f64 = 2.480_158_728_947_673e-5;
    const C4: f64 = -2.755_731_435_139_066_3e-7;
    const C5: f64 = 2.087_572_321_298_175e-9;
    const C6: f64 = -1.135_964_755_778_819_5e-11;
    let z = x * x;
    let r = z * (C1 + z * (C2 + z * (C3 + z * (C4 + z * (C5 + z * C6)))));
    let hz = 0.5 * z;
    let w = 1.0 - hz;
    w + (((1.0 - w) - hz) + (z * r - x * y))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(src: &str) -> Expr {
        src.parse().unwrap_or(Expr::Num(f64::NAN))
    }

    #[test]
    fn folds_shares_and_evaluates() {
        let exprs = [parse("sin(t)*k + cos(t)^2 + (2*k)"), parse("sin(t) - k")];
        let resolve = |name: &str| (name == "k").then_some(3.0);
        let program = Program::compile(&exprs, &["t"], &resolve);
        assert!(program.is_ok(), "{program:?}");
        let Ok(mut program) = program else { return };
        // sin_cos, cos^2, lin2 (3·sin + cos²), + 6, sin − 3: constants fold, sin is shared.
        assert_eq!(program.n_instructions(), 5, "{}", program.listing());
        let mut out = [0.0; 2];
        assert_eq!(program.eval(&[0.5], &mut out), Ok(()));
        let expected = [
            0.5f64.sin() * 3.0 + 0.5f64.cos().powi(2) + 6.0,
            0.5f64.sin() - 3.0,
        ];
        for (got, want) in out.iter().zip(expected) {
            assert!(
                (got - want).abs() <= 1e-15 * want.abs().max(1.0),
                "{got} vs {want}"
            );
        }
    }

    #[test]
    fn sin_cos_within_an_ulp_or_two() {
        let mut worst: f64 = 0.0;
        let mut x = -40.0;
        while x < 40.0 {
            let (s, c) = sin_cos(x);
            worst = worst.max((s - x.sin()).abs()).max((c - x.cos()).abs());
            x += 0.000_713;
        }
        assert!(worst <= 4.5e-16, "worst {worst}");
        for x in [
            0.0,
            -0.0,
            1e-300,
            1e6,
            -3e7,
            f64::MAX,
            f64::INFINITY,
            f64::NAN,
        ] {
            let (s, c) = sin_cos(x);
            let close =
                |a: f64, b: f64| a == b || (a - b).abs() <= 4.5e-16 || (a.is_nan() && b.is_nan());
            assert!(close(s, x.sin()) && close(c, x.cos()), "{x}: {s} {c}");
        }
    }

    #[test]
    fn errors_are_values() {
        let resolve = |_: &str| None;
        assert_eq!(
            Program::compile(&[parse("q")], &["t"], &resolve).err(),
            Some(CompileError::UnknownVariable("q".into()))
        );
        assert!(matches!(
            Program::compile(&[parse("1/0 + t")], &["t"], &resolve),
            Err(CompileError::Constant { .. })
        ));
        let compiled = Program::compile(&[parse("1/t"), parse("sqrt(t)")], &["t"], &resolve);
        let Ok(mut program) = compiled else {
            panic!("compiles: {compiled:?}");
        };
        let mut out = [0.0; 2];
        assert_eq!(program.eval(&[0.0], &mut out), Err(ProgramError::NonFinite));
        assert_eq!(
            program.eval(&[-1.0], &mut out),
            Err(ProgramError::NonFinite)
        );
        assert!(matches!(
            program.eval(&[1.0, 2.0], &mut out),
            Err(ProgramError::Arity { .. })
        ));
        assert_eq!(program.eval(&[4.0], &mut out), Ok(()));
        assert_eq!(out, [0.25, 2.0]);
    }
}
