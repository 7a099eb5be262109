//! Spec expressions compiled once into a flat register program, evaluated over `f64` or
//! over sound intervals.
//!
//! This is the one compiler from [`Expr`] trees to something fast: design's interval grids,
//! verify's plant and estimator models use it (codegen's fixed-point graph is its own, as
//! it needs formats rather than numbers). [`FlatProgram::compile`] lowers a list of
//! expressions into straight-line code over a [`Signature`]:
//!
//! - **variables** change from one evaluation to the next (states, inputs, grid
//!   coordinates) and are the first registers, in order;
//! - **parameters** are bound once for many evaluations ([`FlatProgram::bind`]: a Monte
//!   Carlo draw, a parameter box) without recompiling; everything that depends on
//!   parameters only runs at binding, in the *bind section*;
//! - **constants** (any other name the signature resolves) are folded at compile time,
//!   with every subtree free of variables and parameters, by the tree evaluators
//!   themselves ([`Constant`]);
//! - structurally equal subtrees are computed once (hash-consing on the operation and its
//!   operand registers), so a definition inlined in several places costs one evaluation.
//!
//! A program runs in any [`Value`] arithmetic, through one loop. Two arithmetics are
//! chosen at compile time ([`Arithmetic`]):
//!
//! - [`Arithmetic::Exact`] keeps the tree's operations in the tree's order. Over `f64` its
//!   values are bit for bit those of [`Expr::eval`] (the same IEEE operations and libm
//!   calls on the same operands; folding uses `eval` itself; hash-consing merges only
//!   subtrees that compute identical bits), and it fails exactly where `eval` fails. Over
//!   [`Interval`](crate::interval::Interval) its enclosures are those of
//!   [`Expr::eval_interval`], so they are sound and contain every point value.
//! - [`Arithmetic::Fused`] is for speed over `f64` only: a varying operand is kept as
//!   `scale·reg + offset` so constant factors and offsets fold across the tree
//!   (`-(0.75·g·sin θ/L)/D1` is one multiply by `−0.75·g/L` and one division, `a·x + b·y +
//!   c` one instruction), `sin` and `cos` of one register share one range reduction, and a
//!   register divided by more than once gets one reciprocal. Reassociation moves values
//!   by a few ulps from [`Expr::eval`]. It refuses enclosing arithmetics, whose soundness
//!   its rounded coefficient folds would break.
//!
//! Errors: names, arity and size fail at compile time ([`FlatError`]); a constant that
//! fails (it would fail at every point) fails when registers are made for the arithmetic
//! in which it fails. `f64` evaluation fails ([`FlatError::NonFinite`]) when a used
//! variable or any intermediate is infinite or NaN, which the tree evaluator rejects too:
//! the check runs once, after the evaluation, on the outputs and on the few operands
//! through which a non-finite value can turn finite ([`FlatProgram::run`]). Interval
//! evaluation fails with the error of the interval operation. Parameters must be finite.
//!
//! ```
//! use model_spec::expr::Expr;
//! use model_spec::flat::{Arithmetic, FlatProgram, Signature};
//! use model_spec::interval::Interval;
//!
//! let exprs: Vec<Expr> = ["k*sin(t)/L", "cos(t)^2 - k"].iter().map(|s| s.parse().unwrap()).collect();
//! let constants = |name: &str| (name == "L").then_some(0.3);
//! let signature = Signature::new(&["t"]).with_parameters(&["k"]).with_constants(&constants);
//! let program = FlatProgram::compile(&exprs, &signature, Arithmetic::Exact).unwrap();
//! let mut points = program.registers(&[2.0]).unwrap();
//! let mut out = [0.0; 2];
//! program.eval(&mut points, &[0.5], &mut out).unwrap();
//! let env = |name: &str| match name { "t" => Some(0.5), "k" => Some(2.0), "L" => Some(0.3), _ => None };
//! assert_eq!(out[0].to_bits(), exprs[0].eval(&env).unwrap().to_bits());
//! program.bind(&mut points, &[3.0]).unwrap(); // a new parameter value, no recompilation
//! let mut boxes = program.registers(&[Interval::point(2.0)]).unwrap();
//! let mut range = [Interval::ENTIRE; 2];
//! program.eval(&mut boxes, &[Interval::new(0.4, 0.6).unwrap()], &mut range).unwrap();
//! ```

mod compile;
mod op;
mod sin_cos;
mod value;

use std::borrow::Borrow;
use std::sync::atomic::{AtomicU64, Ordering};

pub use value::{Constant, Value};

use crate::expr::{EvalError, Expr, Func};
use op::{Instr, execute};

/// How a program computes (see the [module documentation](self)).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Arithmetic {
    /// The tree's operations in the tree's order: `f64` bit for bit as [`Expr::eval`],
    /// intervals as [`Expr::eval_interval`].
    Exact,
    /// Constants folded across the tree, shared range reductions and reciprocals: faster,
    /// `f64` only, within a few ulps of [`Expr::eval`].
    Fused,
}

/// The names a program reads, and how.
#[derive(Clone, Copy)]
pub struct Signature<'a> {
    /// Read per evaluation, in this order (the first registers).
    pub variables: &'a [&'a str],
    /// Bound once for many evaluations, in this order ([`FlatProgram::bind`]).
    pub parameters: &'a [&'a str],
    /// Any other name: its value, folded as a constant; `None` for an unknown name.
    pub constants: &'a dyn Fn(&str) -> Option<f64>,
}

fn no_constants(_: &str) -> Option<f64> {
    None
}

impl<'a> Signature<'a> {
    /// Over `variables`, with no parameters and no constants.
    pub fn new(variables: &'a [&'a str]) -> Signature<'a> {
        Signature {
            variables,
            parameters: &[],
            constants: &no_constants,
        }
    }

    /// The same with these parameters.
    pub fn with_parameters(self, parameters: &'a [&'a str]) -> Signature<'a> {
        Signature { parameters, ..self }
    }

    /// The same with these constants.
    pub fn with_constants(self, constants: &'a dyn Fn(&str) -> Option<f64>) -> Signature<'a> {
        Signature { constants, ..self }
    }
}

impl std::fmt::Debug for Signature<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Signature")
            .field("variables", &self.variables)
            .field("parameters", &self.parameters)
            .finish_non_exhaustive()
    }
}

/// Why expressions could not be compiled, or a program not evaluated.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum FlatError {
    /// A name is neither a variable, a parameter nor a known constant.
    #[error("unknown variable '{0}'")]
    UnknownName(String),
    /// A name is given twice among the variables and parameters.
    #[error("'{0}' is given twice among the variables and parameters")]
    DuplicateName(String),
    /// A call with the wrong number of arguments (only in trees built by hand).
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
    /// A compiler fault (never expected).
    #[error("internal error of the flat compiler: {0}")]
    Internal(&'static str),
    /// A constant subexpression fails in the arithmetic asked for (it would fail at
    /// every point).
    #[error("constant subexpression '{expr}' cannot be evaluated: {source}")]
    Constant {
        /// The subexpression, printed with its operands' values.
        expr: String,
        /// Why it fails.
        source: EvalError,
    },
    /// A slice has the wrong length.
    #[error("expected {expected} {what}, got {got}")]
    Arity {
        /// `variables`, `parameters` or `outputs`.
        what: &'static str,
        /// The program's count.
        expected: usize,
        /// The slice's length.
        got: usize,
    },
    /// A parameter, a used variable or an intermediate `f64` value is infinite or NaN
    /// (overflow, division by zero, `sqrt` of a negative number).
    #[error("a non-finite value arose in the evaluation")]
    NonFinite,
    /// An interval operation has no sound enclosure.
    #[error(transparent)]
    Eval(#[from] EvalError),
    /// A fused program was asked for an enclosing arithmetic.
    #[error("a fused program folds with rounding and cannot compute enclosures")]
    NotSound,
    /// Registers made by another program.
    #[error("the registers belong to another program")]
    ForeignRegisters,
    /// The last binding of the registers failed.
    #[error("the registers' parameters are not bound (the last binding failed)")]
    Unbound,
}

/// Register counts per section, in register-file order.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct Layout {
    variables: u32,
    parameters: u32,
    constants: u32,
    bind: u32,
    run: u32,
}

impl Layout {
    fn total(&self) -> Option<u32> {
        self.variables
            .checked_add(self.parameters)?
            .checked_add(self.constants)?
            .checked_add(self.bind)?
            .checked_add(self.run)
    }

    fn first_parameter(&self) -> usize {
        self.variables as usize
    }

    fn first_constant(&self) -> usize {
        self.first_parameter() + self.parameters as usize
    }
}

static NEXT_PROGRAM_ID: AtomicU64 = AtomicU64::new(0);

fn next_program_id() -> u64 {
    NEXT_PROGRAM_ID.fetch_add(1, Ordering::Relaxed)
}

/// Expressions compiled to straight-line code; see the [module documentation](self).
///
/// The program is immutable; evaluation state lives in [`Registers`], one per thread.
#[derive(Clone, Debug)]
pub struct FlatProgram {
    /// Identifies the registers made for this program (and its clones).
    id: u64,
    arithmetic: Arithmetic,
    layout: Layout,
    constants: Vec<Constant>,
    /// Runs when parameters are bound.
    bind: Vec<Instr<u32>>,
    /// Runs per evaluation.
    run: Vec<Instr<u32>>,
    /// Where each output is read from.
    outputs: Vec<u32>,
    /// The registers whose finiteness decides a binding's.
    checked_bind: Vec<u32>,
    /// The registers whose finiteness decides an evaluation's.
    checked_run: Vec<u32>,
}

/// The register file of one [`FlatProgram`] in one arithmetic: variables, parameters,
/// constants, bind-time and per-evaluation values.
#[derive(Clone, Debug)]
pub struct Registers<V> {
    program: u64,
    values: Vec<V>,
    variables: usize,
    bound: bool,
}

impl<V: Value> Registers<V> {
    /// The variable registers, to be written in place before [`FlatProgram::run`] (saves a
    /// copy in hot loops).
    pub fn variables_mut(&mut self) -> &mut [V] {
        let n = self.variables.min(self.values.len());
        &mut self.values[..n]
    }
}

impl FlatProgram {
    /// Compiles `exprs` over `signature` in `arithmetic`; one output per expression.
    ///
    /// Fails on a name the signature does not know, a name given twice, a call with the
    /// wrong number of arguments, or a program too large to index.
    pub fn compile<E: Borrow<Expr>>(
        exprs: &[E],
        signature: &Signature<'_>,
        arithmetic: Arithmetic,
    ) -> Result<FlatProgram, FlatError> {
        compile::compile(exprs, signature, arithmetic)
    }

    /// The arithmetic it was compiled for.
    pub fn arithmetic(&self) -> Arithmetic {
        self.arithmetic
    }

    /// The number of variables it reads per evaluation.
    pub fn n_variables(&self) -> usize {
        self.layout.variables as usize
    }

    /// The number of parameters it is bound to.
    pub fn n_parameters(&self) -> usize {
        self.layout.parameters as usize
    }

    /// The number of values it computes.
    pub fn n_outputs(&self) -> usize {
        self.outputs.len()
    }

    /// The number of instructions per evaluation (after folding and sharing).
    pub fn n_instructions(&self) -> usize {
        self.run.len()
    }

    /// The number of instructions per binding of the parameters.
    pub fn n_bind_instructions(&self) -> usize {
        self.bind.len()
    }

    /// The folded constants, in register order.
    pub fn constants(&self) -> &[Constant] {
        &self.constants
    }

    /// A listing of the instructions, one per line, bind section first, for inspection.
    pub fn listing(&self) -> String {
        let line = |section: &str, instr: &Instr<u32>| {
            format!("{section} r{} = {:?}\n", instr.dst, instr.op)
        };
        let mut text: String = self.bind.iter().map(|i| line("bind", i)).collect();
        text.extend(self.run.iter().map(|i| line("run", i)));
        for (index, reg) in self.outputs.iter().enumerate() {
            text.push_str(&format!("out {index} = r{reg}\n"));
        }
        text
    }

    /// Registers in arithmetic `V`, with the constants loaded and `parameters` bound.
    ///
    /// Fails when a constant fails in `V` ([`FlatError::Constant`]), when a fused program
    /// is asked for an enclosing arithmetic ([`FlatError::NotSound`]), or as
    /// [`FlatProgram::bind`] does.
    pub fn registers<V: Value>(&self, parameters: &[V]) -> Result<Registers<V>, FlatError> {
        if V::ENCLOSES && self.arithmetic == Arithmetic::Fused {
            return Err(FlatError::NotSound);
        }
        let total = self.layout.total().ok_or(FlatError::TooLarge)? as usize;
        let mut values = vec![V::zero(); total];
        let first = self.layout.first_constant();
        for (slot, constant) in values[first..].iter_mut().zip(&self.constants) {
            *slot = V::from_constant(constant).map_err(|source| FlatError::Constant {
                expr: constant.origin.clone(),
                source,
            })?;
        }
        let mut registers = Registers {
            program: self.id,
            values,
            variables: self.n_variables(),
            bound: false,
        };
        self.bind(&mut registers, parameters)?;
        Ok(registers)
    }

    /// Binds new parameter values and runs the bind section; fails (and leaves the
    /// registers unbound) on a wrong count, on a non-finite parameter or bind-time `f64`
    /// value, or on a failing interval operation.
    pub fn bind<V: Value>(
        &self,
        registers: &mut Registers<V>,
        parameters: &[V],
    ) -> Result<(), FlatError> {
        self.own(registers)?;
        registers.bound = false;
        if parameters.len() != self.n_parameters() {
            return Err(FlatError::Arity {
                what: "parameters",
                expected: self.n_parameters(),
                got: parameters.len(),
            });
        }
        let first = self.layout.first_parameter();
        registers.values[first..first + parameters.len()].copy_from_slice(parameters);
        execute(&self.bind, &mut registers.values)?;
        accept(&registers.values, &self.checked_bind)?;
        registers.bound = true;
        Ok(())
    }

    /// Evaluates at `variables`, writing one value per expression into `outputs`.
    pub fn eval<V: Value>(
        &self,
        registers: &mut Registers<V>,
        variables: &[V],
        outputs: &mut [V],
    ) -> Result<(), FlatError> {
        if variables.len() != self.n_variables() {
            return Err(FlatError::Arity {
                what: "variables",
                expected: self.n_variables(),
                got: variables.len(),
            });
        }
        self.own(registers)?;
        registers.variables_mut().copy_from_slice(variables);
        self.run(registers, outputs)
    }

    /// Evaluates at the variables already in the registers ([`Registers::variables_mut`]).
    ///
    /// Every operation but a few propagates a non-finite `f64` operand (`∞·0`, `∞ − ∞` and
    /// `sin ∞` are NaN), so a non-finite intermediate shows in an output or in an operand
    /// of one of those few (`x/∞ = 0`, `min`, `max` and `clamp` drop NaN, `atan2` of
    /// `∞`, `∞^0`): checking exactly those registers, once, detects what checking every
    /// one would.
    pub fn run<V: Value>(
        &self,
        registers: &mut Registers<V>,
        outputs: &mut [V],
    ) -> Result<(), FlatError> {
        self.own(registers)?;
        if !registers.bound {
            return Err(FlatError::Unbound);
        }
        if outputs.len() != self.outputs.len() {
            return Err(FlatError::Arity {
                what: "outputs",
                expected: self.outputs.len(),
                got: outputs.len(),
            });
        }
        execute(&self.run, &mut registers.values)?;
        accept(&registers.values, &self.checked_run)?;
        for (out, &reg) in outputs.iter_mut().zip(&self.outputs) {
            *out = registers.values[reg as usize];
        }
        Ok(())
    }

    fn own<V>(&self, registers: &Registers<V>) -> Result<(), FlatError> {
        if registers.program == self.id {
            Ok(())
        } else {
            Err(FlatError::ForeignRegisters)
        }
    }
}

/// Whether every checked register holds an acceptable value.
#[inline(always)]
fn accept<V: Value>(values: &[V], checked: &[u32]) -> Result<(), FlatError> {
    if checked
        .iter()
        .all(|&reg| values[reg as usize].is_acceptable())
    {
        Ok(())
    } else {
        Err(FlatError::NonFinite)
    }
}
