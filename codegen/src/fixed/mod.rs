//! The fixed-point compiler: a real-valued [`Program`] in, a verified integer module out.
//!
//! [`compile`] runs four steps:
//! 1. **Graph** (`graph.rs`): the program as a hash-consed DAG of real operations, with
//!    variables resolved and constant subtrees folded.
//! 2. **Ranges** (`ranges.rs`): sound interval ranges of every node over the box of
//!    declared input ranges × state ranges, cut along the program's `splits` (and bisected
//!    further where an interval has no finite enclosure, e.g. a divisor touching zero).
//! 3. **Lowering** (`lower.rs`): integer SSA ([`LoweredProgram`]), every value's
//!    [`Format`] chosen for the most precision without overflow, and a sound bound on
//!    `|fixed − real|` for every value on every piece. The module docs of `lower.rs` list
//!    the policy (i16 storage, exact 16×16→32 products, i32 sums, round-to-nearest
//!    requantization, 32/16 division, tables) and every error rule.
//! 4. **Emission** ([`crate::emit`]): a `pub mod` of `no_std` Rust (or a C99 module) (i16/i32/u16/u32 only, no
//!    panics, no `unsafe`, no loops) that calls the runtime [`runtime`] module, which
//!    [`runtime_module`] splices into the generated crate. The [`CompiledModule::run`]
//!    interpreter calls the same runtime functions, so it is bit-exact with the firmware.
//!
//! # What the error bounds mean
//! Every bound is the worst over the analysis pieces, for every input inside its declared
//! range (inputs outside are clamped to it by the module itself, so no raw input can
//! overflow anything).
//! - [`OutputInfo::error_bound`]: `|to_real(output) − law(x, s)|` where `x` are the real
//!   inputs (quantized by [`CompiledModule::quantize_input`], ½ LSB), and the states `s` are
//!   the values the module holds (the **one-step** bound: states taken as exact).
//! - [`OutputInfo::arithmetic_error_bound`]: the same against the law evaluated at the
//!   quantized inputs, i.e. the module's own arithmetic error.
//! - [`OutputInfo::steady_error_bound`]: against the law run on the real state trajectory
//!   from the real initial state, for any input sequence. It uses each state's invariant
//!   error bound ([`StateErrorBound::Invariant`]), found by a fixed-point iteration
//!   `e ← max(e₀, E(e))` of the update error `E` (verified: `E(e) ≤ e` holds for the
//!   reported `e`). It is `None` when the output depends on a state whose error cannot be
//!   bounded below its range width ([`StateErrorBound::OneStepOnly`], e.g. an integrator,
//!   whose rounding errors accumulate); for those, only the one-step bound holds.
//!
//! States are stored in the width the program declares ([`crate::program::StateVariable::bits`]:
//! 32 for accumulators and filter states whose small increments must not round away), or in
//! 32 bits when named in [`CompileOptions::wide`].

mod format;
mod graph;
mod interp;
mod lower;
mod ranges;
mod tables;

/// The runtime support functions, compiled here and spliced into generated crates.
#[path = "../../runtime/fx.rs"]
pub mod runtime;

use model_spec::interval::Interval;
use proc_macro2::TokenStream;

pub use crate::emit::rust::runtime_module;
pub(crate) use format::short as short_number;
pub use format::{Format, FormatError, MAX_FRAC, MIN_FRAC};
pub use lower::{LoweredProgram, Op, Value, ValueId};
pub(crate) use tables::{ATAN_FRAC, atan_constants};
pub use tables::{Table, TableFunction};

use crate::program::{InputKind, Program};
use graph::Graph;
use lower::Leaves;

/// Why a program cannot be compiled. Every variant names the program; the range and
/// expression variants also name the item (binding, output, or `state'` for an update),
/// the expression and the offending range.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum CompileError {
    /// The program is malformed: a bad identifier, an unknown variable, a duplicate name,
    /// a wrong arity, a non-finite range, an unsupported raw width.
    #[error("{program}: {reason}")]
    InvalidProgram {
        /// The program's name.
        program: String,
        /// What is wrong.
        reason: String,
    },
    /// No 16- or 32-bit format holds the value's range (including its error margin).
    #[error("{program}.{item}: `{expr}` has range {range}, which no 16- or 32-bit format holds")]
    RangeTooWide {
        /// The program's name.
        program: String,
        /// The binding, output or update.
        item: String,
        /// The expression.
        expr: String,
        /// Its range.
        range: Interval,
    },
    /// A divisor's range (with its error margin) contains zero.
    #[error("{program}.{item}: divisor `{expr}` has range {range}, which contains zero")]
    DivisorMayContainZero {
        /// The program's name.
        program: String,
        /// The binding, output or update.
        item: String,
        /// The divisor.
        expr: String,
        /// Its range.
        range: Interval,
    },
    /// An operation has no fixed-point lowering over its range (`tan` near a pole, `sqrt`
    /// below zero, a table that would be too large, a power beyond 64).
    #[error("{program}.{item}: `{expr}` cannot be lowered: {reason}")]
    Unsupported {
        /// The program's name.
        program: String,
        /// The binding, output or update.
        item: String,
        /// The expression.
        expr: String,
        /// Why.
        reason: String,
    },
    /// The splits (with refinement) would need more analysis pieces than allowed.
    #[error("{program}: the range analysis would need more than {limit} pieces")]
    TooManyPieces {
        /// The program's name.
        program: String,
        /// [`CompileOptions::max_pieces`].
        limit: usize,
    },
}

/// Knobs of the compiler. `CompileOptions::default()` is what the firmware uses.
#[derive(Clone, Debug, PartialEq)]
pub struct CompileOptions {
    /// The most analysis pieces (splits × refinement). Default 4096.
    pub max_pieces: usize,
    /// How often a piece without finite ranges may be bisected. Default 8.
    pub refine_depth: u32,
    /// Table-size rule: the worst interpolation error allowed, in LSBs of the table's
    /// entry format. Default 0.25.
    pub table_budget_lsb: f64,
    /// The most entries of one table. Default 1025.
    pub max_table_entries: usize,
    /// Names of outputs and states to hold in 32 bits regardless of their declared width
    /// (outputs are otherwise i16 unless their range needs more than 15 integer bits).
    pub wide: Vec<String>,
    /// The path of the runtime module from inside the emitted module. Default `super::fx`.
    pub runtime_path: String,
    /// The most iterations of the state-error fixed point. Default 2000.
    pub steady_iterations: usize,
    /// Multiply by constants held in 32 bits ([`Op::MulWide`]: two 16×16 products) instead
    /// of 16. Default false; [`compile`] tries it by itself when an output misses
    /// [`CompileOptions::lsb_target`].
    pub wide_constants: bool,
    /// The arithmetic error an output should stay within, in LSBs of its format. When a
    /// module compiled with 16-bit constants misses it on some output, [`compile`] compiles
    /// it again with 32-bit constants and returns that version if it meets the target on
    /// every output or at least halves the worst output's error in LSBs. Default 1 (the
    /// linear laws' target); `None` never tries.
    pub lsb_target: Option<f64>,
    /// Gains (by the bits of their f64 value) kept in 16 bits even with
    /// [`CompileOptions::wide_constants`]: the ones [`compile`] found the target does not need.
    pub(crate) narrow_gains: Vec<u64>,
}

impl Default for CompileOptions {
    fn default() -> CompileOptions {
        CompileOptions {
            max_pieces: 4096,
            refine_depth: 8,
            table_budget_lsb: 0.25,
            max_table_entries: 1025,
            wide: Vec::new(),
            runtime_path: "super::fx".to_string(),
            steady_iterations: 2000,
            wide_constants: false,
            lsb_target: Some(1.0),
            narrow_gains: Vec::new(),
        }
    }
}

/// A module input as compiled.
#[derive(Clone, Debug, PartialEq)]
pub struct InputInfo {
    /// Its name in the program.
    pub name: String,
    /// Its field name in the emitted `Inputs` struct.
    pub field: String,
    /// The format of the field.
    pub format: Format,
    /// The declared range.
    pub range: Interval,
    /// The raw range `step` clamps it to.
    pub raw_min: i64,
    /// See `raw_min`.
    pub raw_max: i64,
    /// The quantization error of [`CompiledModule::quantize_input`] inside the range:
    /// ½ LSB for quantities, 0 for raw codes.
    pub quantization_error: f64,
}

/// What is known about a state's error along a trajectory.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum StateErrorBound {
    /// `|held − real| ≤` this at every step, for any inputs, starting from the initial
    /// state: a verified fixed point of the update's error.
    Invariant(f64),
    /// The update does not contract errors (e.g. an integrator): only the one-step bound
    /// holds (the trajectory error is bounded by the state's range width only).
    OneStepOnly,
}

/// A persistent state as compiled.
#[derive(Clone, Debug, PartialEq)]
pub struct StateInfo {
    /// Its name in the program.
    pub name: String,
    /// Its field name in the emitted `State` struct.
    pub field: String,
    /// Its storage format.
    pub format: Format,
    /// The declared range.
    pub range: Interval,
    /// The raw range it is clamped to when read and written (inside the declared range).
    pub raw_min: i32,
    /// See `raw_min`.
    pub raw_max: i32,
    /// The raw value at reset.
    pub initial_raw: i32,
    /// `|initial_raw − initial|` in real units.
    pub initial_error: f64,
    /// One-step bound on `|next held − law's next|` with the held state taken as exact;
    /// `None` if the state has no update.
    pub update_error: Option<f64>,
    /// The same against the law at the quantized inputs.
    pub update_arithmetic_error: Option<f64>,
    /// The trajectory bound.
    pub trajectory: StateErrorBound,
}

/// A module output as compiled.
#[derive(Clone, Debug, PartialEq)]
pub struct OutputInfo {
    /// Its name in the program.
    pub name: String,
    /// Its field name in the emitted `Outputs` struct.
    pub field: String,
    /// Its format.
    pub format: Format,
    /// Its proven real range.
    pub range: Interval,
    /// One-step bound against the law at the real inputs (see the module docs).
    pub error_bound: f64,
    /// One-step bound against the law at the quantized inputs.
    pub arithmetic_error_bound: f64,
    /// Trajectory bound, when every state it depends on has an invariant bound.
    pub steady_error_bound: Option<f64>,
}

/// An intermediate binding as compiled.
#[derive(Clone, Debug, PartialEq)]
pub struct BindingInfo {
    /// Its name.
    pub name: String,
    /// The format of its value.
    pub format: Format,
    /// Its proven real range.
    pub range: Interval,
    /// One-step bound against the law at the real inputs.
    pub error_bound: f64,
    /// One-step bound against the law at the quantized inputs.
    pub arithmetic_error_bound: f64,
    /// Whether any output or update uses it (dead bindings are not emitted).
    pub live: bool,
}

/// Operation counts of one `step`, for a cost model (e.g. HCS12 cycles).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct OpCounts {
    /// Additions, subtractions, negations and absolute values (i32 or i16).
    pub adds: usize,
    /// 16×16→32 multiplies (`EMULS`).
    pub muls: usize,
    /// Shifts (each a multi-bit shift of one value).
    pub shifts: usize,
    /// The total bit distance of all shifts (`ASLD`/`LSRD` steps per word).
    pub shift_bits: usize,
    /// 32/16 divisions (`EDIVS`/`EDIV`), including the one inside each `atan2`.
    pub divs: usize,
    /// Table lookups with interpolation (`ETBL`).
    pub lookups: usize,
    /// Comparisons: clamps (2), min/max (1), saturations (2), `abs` and the `atan2` octant
    /// tests.
    pub compares: usize,
}

/// How a compiled module holds one of its program's named constants: one lowered constant.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct HeldConstant {
    /// The raw integer.
    pub raw: i32,
    /// Its format: the value held is `raw · 2^-frac`.
    pub format: Format,
    /// Whether it holds the constant's negation.
    pub negated: bool,
}

impl HeldConstant {
    /// The value of the named constant it stands for (the negation undone).
    pub fn value(&self) -> f64 {
        let held = self.format.to_real(i64::from(self.raw));
        if self.negated { -held } else { held }
    }
}

/// A compiled module: its formats, ranges, error bounds, integer program and emitter.
#[derive(Clone, Debug, PartialEq)]
pub struct CompiledModule {
    program: Program,
    pub(crate) graph: Graph,
    options: CompileOptions,
    lowered: LoweredProgram,
    inputs: Vec<InputInfo>,
    states: Vec<StateInfo>,
    outputs: Vec<OutputInfo>,
    bindings: Vec<BindingInfo>,
    pieces: usize,
}

/// Rust keywords (strict and reserved) that cannot be field names.
const KEYWORDS: &[&str] = &[
    "as", "async", "await", "break", "const", "continue", "crate", "dyn", "else", "enum", "extern",
    "false", "fn", "for", "gen", "if", "impl", "in", "let", "loop", "match", "mod", "move", "mut",
    "pub", "ref", "return", "self", "static", "struct", "super", "trait", "true", "type", "unsafe",
    "use", "where", "while", "abstract", "become", "box", "do", "final", "macro", "override",
    "priv", "try", "typeof", "unsized", "virtual", "yield", "inputs", "state", "fx",
];

/// `name` in lowercase ASCII letters, digits and `_` (every other character becomes `_`).
pub(crate) fn snake_case(name: &str) -> String {
    name.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() {
                c.to_ascii_lowercase()
            } else {
                '_'
            }
        })
        .collect()
}

/// A snake-case identifier for `name`, distinct from those in `taken`.
pub(crate) fn field_name(name: &str, taken: &mut Vec<String>) -> String {
    let mut base: String = snake_case(name);
    if base.is_empty() || base.starts_with(|c: char| c.is_ascii_digit()) {
        base.insert(0, 'v');
    }
    if KEYWORDS.contains(&base.as_str()) {
        base.push('_');
    }
    let mut candidate = base.clone();
    let mut n = 1;
    while taken.contains(&candidate) {
        n += 1;
        candidate = format!("{base}_{n}");
    }
    taken.push(candidate.clone());
    candidate
}

/// An input's dimension of the analysis box: its declared range with the raw range `step`
/// clamps it to (`lo..=hi` in `format`); a raw code's raw range alone.
fn input_analysis_range(
    kind: &InputKind,
    declared: Interval,
    format: Format,
    lo: i64,
    hi: i64,
) -> Interval {
    let quantized = Interval {
        lo: format.to_real(lo),
        hi: format.to_real(hi),
    };
    match kind {
        InputKind::Quantity => declared.hull(quantized),
        InputKind::RawCode { .. } => quantized,
    }
}

/// A state's dimension of the analysis box: its declared range with the raw range it is
/// held in.
fn state_analysis_range(declared: Interval, format: Format, lo: i32, hi: i32) -> Interval {
    declared.hull(Interval {
        lo: format.to_real(i64::from(lo)),
        hi: format.to_real(i64::from(hi)),
    })
}

fn max_over(errors: &[Vec<f64>], id: ValueId) -> f64 {
    errors
        .iter()
        .map(|piece| piece.get(id).copied().unwrap_or(f64::INFINITY))
        .fold(0.0, f64::max)
}

/// Compiles a program to a fixed-point module (see the module docs for what is proven).
pub fn compile(
    program: &Program,
    options: &CompileOptions,
) -> Result<CompiledModule, CompileError> {
    let graph = Graph::build(program)?;
    let state_bits: Vec<u32> = program
        .states
        .iter()
        .map(|s| {
            if options.wide.contains(&s.name) {
                32
            } else {
                s.bits
            }
        })
        .collect();
    let output_bits: Vec<Option<u32>> = program
        .outputs
        .iter()
        .map(|o| options.wide.contains(&o.name).then_some(32))
        .collect();
    let module = compile_with(program, options, &graph, &state_bits, &output_bits)?;
    let Some(target) = options.lsb_target else {
        return Ok(module);
    };
    if options.wide_constants || module.within_lsb(target) || !module.has_inexact_gain() {
        return Ok(module);
    }
    let wide = CompileOptions {
        wide_constants: true,
        ..options.clone()
    };
    // 32-bit constants remove only the gains' quantization: where tables or divisions
    // dominate they change little, and two products per gain are not worth it.
    let precise = match compile_with(program, &wide, &graph, &state_bits, &output_bits) {
        Ok(precise) if precise.within_lsb(target) => precise,
        Ok(precise) if precise.worst_lsb() * WIDE_CONSTANT_GAIN <= module.worst_lsb() => {
            return Ok(precise);
        }
        _ => return Ok(module),
    };
    // It meets the target: give back to 16 bits, one by one, every gain the target does
    // not need (each costs a product on the target).
    let mut best = precise;
    let mut options = wide;
    for gain in best.wide_gains() {
        options.narrow_gains.push(gain);
        match compile_with(program, &options, &graph, &state_bits, &output_bits) {
            Ok(cheaper) if cheaper.within_lsb(target) => best = cheaper,
            _ => {
                options.narrow_gains.pop();
            }
        }
    }
    Ok(best)
}

/// How much 32-bit constants must cut a module's worst arithmetic error (in LSBs) to be
/// kept when they do not reach [`CompileOptions::lsb_target`].
const WIDE_CONSTANT_GAIN: f64 = 2.0;

fn compile_with(
    program: &Program,
    options: &CompileOptions,
    graph: &Graph,
    state_bits: &[u32],
    output_bits: &[Option<u32>],
) -> Result<CompiledModule, CompileError> {
    let plan = lower::plan(program, state_bits)?;
    let mut analysis_box = Vec::new();
    for (input, &(format, lo, hi)) in program.inputs.iter().zip(&plan.inputs) {
        analysis_box.push(input_analysis_range(
            &input.kind,
            input.range,
            format,
            lo,
            hi,
        ));
    }
    for (state, &(format, lo, hi, _)) in program.states.iter().zip(&plan.states) {
        analysis_box.push(state_analysis_range(state.range, format, lo, hi));
    }
    let ranges = ranges::analyze(program, graph, &analysis_box, options)?;
    let lowered = lower::lower(program, graph, &ranges, &plan, output_bits, options)?;

    let input_errors: Vec<f64> = program
        .inputs
        .iter()
        .zip(&plan.inputs)
        .map(|(input, (format, _, _))| match input.kind {
            InputKind::Quantity => format.lsb() / 2.0,
            InputKind::RawCode { .. } => 0.0,
        })
        .collect();
    let zeros_states = vec![0.0; program.states.len()];
    let arithmetic = lower::propagate(
        graph,
        &lowered,
        &ranges,
        &Leaves {
            inputs: vec![0.0; program.inputs.len()],
            states: zeros_states.clone(),
        },
    );
    let one_step = lower::propagate(
        graph,
        &lowered,
        &ranges,
        &Leaves {
            inputs: input_errors.clone(),
            states: zeros_states,
        },
    );

    // The state-error fixed point.
    let caps: Vec<f64> = analysis_box[program.inputs.len()..]
        .iter()
        .map(|range| range.width().next_up())
        .collect();
    let initial_errors: Vec<f64> = program
        .states
        .iter()
        .zip(&plan.states)
        .map(|(state, &(format, _, _, raw))| {
            (state.initial - format.to_real(i64::from(raw)))
                .abs()
                .next_up()
        })
        .collect();
    let (state_errors, bounded, steady) = steady_state(
        graph,
        &lowered,
        &ranges,
        &input_errors,
        &initial_errors,
        &caps,
        options.steady_iterations,
    );

    let mut taken = Vec::new();
    let inputs: Vec<InputInfo> = program
        .inputs
        .iter()
        .zip(&plan.inputs)
        .zip(&input_errors)
        .map(|((input, &(format, lo, hi)), &error)| InputInfo {
            name: input.name.clone(),
            field: field_name(&input.name, &mut taken),
            format,
            range: input.range,
            raw_min: lo,
            raw_max: hi,
            quantization_error: error,
        })
        .collect();
    let mut taken = Vec::new();
    let states: Vec<StateInfo> = program
        .states
        .iter()
        .enumerate()
        .map(|(index, state)| {
            let (format, lo, hi, initial) = plan.states[index];
            let next = lowered.next_states[index];
            StateInfo {
                name: state.name.clone(),
                field: field_name(&state.name, &mut taken),
                format,
                range: state.range,
                raw_min: lo,
                raw_max: hi,
                initial_raw: initial,
                initial_error: initial_errors[index],
                update_error: next.map(|v| max_over(&one_step, v)),
                update_arithmetic_error: next.map(|v| max_over(&arithmetic, v)),
                trajectory: if bounded[index] {
                    StateErrorBound::Invariant(state_errors[index])
                } else {
                    StateErrorBound::OneStepOnly
                },
            }
        })
        .collect();
    let unbounded: Vec<usize> = (0..program.states.len()).filter(|&j| !bounded[j]).collect();
    let depends_on_unbounded =
        |node: usize| unbounded.iter().any(|j| graph.state_deps[node].contains(j));
    let mut taken = Vec::new();
    let outputs: Vec<OutputInfo> = program
        .outputs
        .iter()
        .zip(&lowered.outputs)
        .zip(&graph.outputs)
        .map(|((output, &value), &node)| OutputInfo {
            name: output.name.clone(),
            field: field_name(&output.name, &mut taken),
            format: lowered.values[value].format,
            range: ranges.hull(node),
            error_bound: max_over(&one_step, value),
            arithmetic_error_bound: max_over(&arithmetic, value),
            steady_error_bound: (!depends_on_unbounded(node)).then(|| max_over(&steady, value)),
        })
        .collect();
    let mut lowered = lowered;
    lower::mark_saturation_free(&mut lowered, &ranges, &arithmetic);
    let dead_free = lower::eliminate_dead(&lowered);
    let bindings: Vec<BindingInfo> = program
        .bindings
        .iter()
        .zip(&lowered.bindings)
        .zip(&graph.bindings)
        .zip(&dead_free.bindings)
        .map(|(((binding, value), &node), live)| {
            let value = value.unwrap_or(0);
            BindingInfo {
                name: binding.name.clone(),
                format: lowered.values[value].format,
                range: ranges.hull(node),
                error_bound: max_over(&one_step, value),
                arithmetic_error_bound: max_over(&arithmetic, value),
                live: live.is_some(),
            }
        })
        .collect();
    let mut lowered = dead_free;
    name_tables(program, &mut lowered);
    Ok(CompiledModule {
        program: program.clone(),
        graph: graph.clone(),
        options: options.clone(),
        lowered,
        inputs,
        states,
        outputs,
        bindings,
        pieces: ranges.pieces(),
    })
}

/// Names each table after its function and the argument's source (deterministically).
fn name_tables(program: &Program, lowered: &mut LoweredProgram) {
    let mut taken: Vec<String> = Vec::new();
    let mut names = vec![String::new(); lowered.tables.len()];
    for value in &lowered.values {
        let (table, argument) = match value.op {
            Op::Lookup { table, a } => (table, Some(a)),
            Op::Atan2 { table, .. } => (table, None),
            _ => continue,
        };
        if !names[table].is_empty() {
            continue;
        }
        let function = lowered.tables[table].function.name().to_ascii_uppercase();
        let source = argument.and_then(|a| match lowered.values[a].op {
            Op::Input { index, .. } => program.inputs.get(index).map(|i| i.name.clone()),
            Op::State { index, .. } => program.states.get(index).map(|s| s.name.clone()),
            _ => None,
        });
        let base = match source {
            Some(name) => format!("{function}_{}", name.to_ascii_uppercase()),
            None => format!("{function}_TABLE"),
        };
        let mut candidate = base.clone();
        let mut n = 1;
        while taken.contains(&candidate) {
            n += 1;
            candidate = format!("{base}_{n}");
        }
        taken.push(candidate.clone());
        names[table] = candidate;
    }
    for (table, name) in lowered.tables.iter_mut().zip(names) {
        table.name = name;
    }
}

/// The invariant state-error bounds: returns the bounds, which states are bounded below
/// their cap, and the per-piece value errors under those bounds.
///
/// First by signed error forms ([`lower::Form`]): with `[M]` the interval hull of the
/// next-state errors' coefficients on the current state errors and `R` their rests, every
/// trajectory's state errors satisfy `δₙ₊₁ = Mₙ δₙ + rₙ`, `Mₙ ∈ [M]`, `|rₙ| ≤ R`, so
/// `|δₙ| ≤ Σₖ |[M]ᵏ| (R + e₀)`, summed exactly up to a `K` with `‖|[M]ᴷ|‖∞ = q < 1` and
/// bounded geometrically beyond. `R` and `[M]` depend on the bound itself (second-order
/// terms, ranges), so the bound is iterated and accepted only when it reproduces itself.
/// If that fails (`[M]` not contractive, as for integrators), the magnitude iteration
/// decides state by state.
fn steady_state(
    graph: &Graph,
    lowered: &LoweredProgram,
    ranges: &ranges::Ranges,
    input_errors: &[f64],
    initial: &[f64],
    caps: &[f64],
    iterations: usize,
) -> (Vec<f64>, Vec<bool>, Vec<Vec<f64>>) {
    if let Some(bounds) = steady_by_forms(graph, lowered, ranges, input_errors, initial, caps) {
        let errors: Vec<Vec<f64>> = lower::propagate_forms(
            graph,
            lowered,
            ranges,
            &Leaves {
                inputs: input_errors.to_vec(),
                states: bounds.clone(),
            },
        )
        .into_iter()
        .map(|(_, magnitudes)| magnitudes)
        .collect();
        let bounded = bounds.iter().zip(caps).map(|(e, c)| e < c).collect();
        return (bounds, bounded, errors);
    }
    steady_state_magnitudes(
        graph,
        lowered,
        ranges,
        input_errors,
        initial,
        caps,
        iterations,
    )
}

type Matrix = Vec<Vec<Interval>>;

fn matrix_product(a: &Matrix, b: &Matrix) -> Matrix {
    let n = a.len();
    (0..n)
        .map(|i| {
            (0..n)
                .map(|j| (0..n).fold(Interval::point(0.0), |sum, k| sum + a[i][k] * b[k][j]))
                .collect()
        })
        .collect()
}

fn magnitude_times(a: &Matrix, v: &[f64]) -> Vec<f64> {
    a.iter()
        .map(|row| {
            let sum: f64 = row.iter().zip(v).map(|(c, x)| c.mag() * x).sum();
            sum * (1.0 + 1e-12)
        })
        .collect()
}

/// `Σₖ |[M]ᵏ| v` (componentwise, sound), or `None` if `[M]` is not contractive.
fn series(m: &Matrix, v: &[f64]) -> Option<Vec<f64>> {
    let n = m.len();
    let identity: Matrix = (0..n)
        .map(|i| {
            (0..n)
                .map(|j| Interval::point(if i == j { 1.0 } else { 0.0 }))
                .collect()
        })
        .collect();
    let mut power = identity;
    let mut sum = vec![0.0; n];
    for _ in 0..20_000 {
        let norm = power
            .iter()
            .map(|row| row.iter().map(|c| c.mag()).sum::<f64>())
            .fold(0.0, f64::max);
        if !norm.is_finite() || norm > 1e12 {
            return None;
        }
        if norm < 0.5 && sum.iter().any(|&s: &f64| s > 0.0) || norm < 1e-300 {
            // Beyond K: Σ_{m≥1} |[M]^K|^m S ≤ |[M]^K| · (‖S‖∞ / (1 − q)) · 1.
            let total = sum.iter().copied().fold(0.0, f64::max) / (1.0 - norm);
            let tail = magnitude_times(&power, &vec![total; n]);
            return Some(
                sum.iter()
                    .zip(tail)
                    .map(|(s, t)| (s + t) * (1.0 + 1e-9))
                    .collect(),
            );
        }
        let term = magnitude_times(&power, v);
        for (s, t) in sum.iter_mut().zip(term) {
            *s += t;
        }
        power = matrix_product(&power, m);
    }
    None
}

fn steady_by_forms(
    graph: &Graph,
    lowered: &LoweredProgram,
    ranges: &ranges::Ranges,
    input_errors: &[f64],
    initial: &[f64],
    caps: &[f64],
) -> Option<Vec<f64>> {
    let count = initial.len();
    // States without an update keep their initial error; the others form the system.
    let updated: Vec<usize> = (0..count)
        .filter(|&j| lowered.next_states[j].is_some())
        .collect();
    if updated.is_empty() {
        return Some(initial.to_vec());
    }
    let mut e: Vec<f64> = initial.iter().zip(caps).map(|(&i, &c)| i.min(c)).collect();
    for _ in 0..100 {
        let pieces = lower::propagate_forms(
            graph,
            lowered,
            ranges,
            &Leaves {
                inputs: input_errors.to_vec(),
                states: e.clone(),
            },
        );
        let n = updated.len();
        let mut hull: Vec<Vec<Option<Interval>>> = vec![vec![None; n]; n];
        let mut rest = vec![0.0f64; n];
        for (row, &j) in updated.iter().enumerate() {
            let next = lowered.next_states[j]?;
            for (forms, _) in &pieces {
                let form = &forms[next];
                let mut r = 0.0;
                let mut dense = vec![Interval::point(0.0); n];
                for &(symbol, c) in &form.terms {
                    if symbol >= count {
                        r += c.mag();
                        continue;
                    }
                    match updated.iter().position(|&u| u == symbol) {
                        Some(col) => dense[col] = c,
                        None => r += c.mag() * e[symbol],
                    }
                }
                for (col, c) in dense.into_iter().enumerate() {
                    let entry = &mut hull[row][col];
                    *entry = Some(entry.map_or(c, |h| h.hull(c)));
                }
                rest[row] = rest[row].max(r);
            }
            rest[row] = (rest[row] + initial[j]) * (1.0 + 1e-12);
        }
        let m: Matrix = hull
            .into_iter()
            .map(|row| {
                row.into_iter()
                    .map(|c| c.unwrap_or(Interval::point(0.0)))
                    .collect()
            })
            .collect();
        let bound = series(&m, &rest)?;
        let mut next = e.clone();
        for (row, &j) in updated.iter().enumerate() {
            next[j] = bound[row].max(initial[j]);
            if next[j].is_nan() || next[j] >= caps[j] {
                return None;
            }
        }
        if updated.iter().all(|&j| next[j] <= e[j]) {
            return Some(e);
        }
        for &j in &updated {
            e[j] = (next[j] * (1.0 + 1e-6)).min(caps[j]);
        }
    }
    None
}

/// The invariant state-error bounds by magnitudes only (the fallback): returns the bounds, which states are bounded below
/// their cap, and the per-piece value errors under those bounds.
fn steady_state_magnitudes(
    graph: &Graph,
    lowered: &LoweredProgram,
    ranges: &ranges::Ranges,
    input_errors: &[f64],
    initial: &[f64],
    caps: &[f64],
    iterations: usize,
) -> (Vec<f64>, Vec<bool>, Vec<Vec<f64>>) {
    let count = initial.len();
    let evaluate = |states: &[f64]| {
        lower::propagate_magnitudes(
            graph,
            lowered,
            ranges,
            &Leaves {
                inputs: input_errors.to_vec(),
                states: states.to_vec(),
            },
        )
    };
    let image = |errors: &[Vec<f64>], current: &[f64]| -> Vec<f64> {
        (0..count)
            .map(|j| {
                let next = match lowered.next_states[j] {
                    Some(v) => max_over(errors, v),
                    None => current[j],
                };
                next.max(initial[j]).min(caps[j])
            })
            .collect()
    };
    let mut e: Vec<f64> = initial.iter().zip(caps).map(|(&i, &c)| i.min(c)).collect();
    let mut previous_step = vec![0.0; count];
    let mut verified = false;
    let mut errors = evaluate(&e);
    for iteration in 0..iterations {
        let next = image(&errors, &e);
        if next.iter().zip(&e).all(|(n, c)| n <= c) {
            verified = true;
            break;
        }
        for j in 0..count {
            let step = next[j] - e[j];
            let mut guess = next[j];
            if step > 0.0 && iteration >= 4 && previous_step[j] > 0.0 {
                let ratio = step / previous_step[j];
                if ratio < 0.999 {
                    guess = next[j] + step * ratio / (1.0 - ratio);
                } else if iteration >= 64 {
                    guess = caps[j];
                }
            }
            previous_step[j] = step.max(0.0);
            e[j] = (guess.max(next[j]) * (1.0 + 1e-9)).min(caps[j]).max(e[j]);
        }
        errors = evaluate(&e);
    }
    if !verified {
        // Capping every state at its range width is always a valid invariant.
        e = caps.to_vec();
        errors = evaluate(&e);
    }
    let bounded: Vec<bool> = e.iter().zip(caps).map(|(v, c)| *v < *c).collect();
    (e, bounded, errors)
}

/// One-step error bounds of a compiled module re-derived on a smaller box
/// ([`CompiledModule::local_error_bounds`]).
#[derive(Clone, Debug, PartialEq)]
pub struct LocalErrorBounds {
    /// Per output, in struct order: the bound against the law at the real inputs.
    pub outputs: Vec<f64>,
    /// Per state, in struct order: the one-step update bound (held state exact), `None`
    /// when the state has no update.
    pub state_updates: Vec<Option<f64>>,
    /// Per binding, in program order: its bound, `None` for a dead binding (where in
    /// the step the error arises).
    pub bindings: Vec<Option<f64>>,
}

impl CompiledModule {
    /// The program it was compiled from.
    pub fn program(&self) -> &Program {
        &self.program
    }

    /// The options it was compiled with.
    pub fn options(&self) -> &CompileOptions {
        &self.options
    }

    /// The integer program (after dead-code elimination).
    pub fn lowered(&self) -> &LoweredProgram {
        &self.lowered
    }

    /// The box every bound of the module holds on: one interval per input (its declared
    /// range with the raw range `step` clamps to; a raw code's raw range alone), then one
    /// per state (its declared range with the raw range it is held in).
    pub fn analysis_box(&self) -> Vec<Interval> {
        let inputs = self
            .inputs
            .iter()
            .zip(&self.program.inputs)
            .map(|(info, input)| {
                input_analysis_range(
                    &input.kind,
                    input.range,
                    info.format,
                    info.raw_min,
                    info.raw_max,
                )
            });
        let states = self.states.iter().map(|state| {
            state_analysis_range(state.range, state.format, state.raw_min, state.raw_max)
        });
        inputs.chain(states).collect()
    }

    /// Per input, the error its quantization adds: ½ LSB of its format for a quantity
    /// (the compiler's bounds against the law at the real inputs assume it), 0 for a raw
    /// code.
    pub fn input_quantization_errors(&self) -> Vec<f64> {
        self.inputs.iter().map(|i| i.quantization_error).collect()
    }

    /// The one-step error bounds of the same integer program (its formats, constants and
    /// tables unchanged) when its inputs and held states stay in `local`, one interval per
    /// dimension of [`CompiledModule::analysis_box`] (each is intersected with it), and each
    /// input arrives within `input_errors` of its real value
    /// ([`CompiledModule::input_quantization_errors`] for any real value; 0 for a value
    /// that arrives already in the input's format). The range analysis and the error
    /// propagation run again on that box: the bounds hold for every point of it, and are
    /// never above the module's own.
    ///
    /// The closed-loop ultimate bound uses this: a product's error scales with the range of
    /// its other factor, so near upright, where the steady loop stays, the errors are far
    /// below their worst case over the declared ranges.
    pub fn local_error_bounds(
        &self,
        local: &[Interval],
        input_errors: &[f64],
    ) -> Result<LocalErrorBounds, CompileError> {
        let global = self.analysis_box();
        if input_errors.len() != self.inputs.len() {
            return Err(CompileError::InvalidProgram {
                program: self.program.name.clone(),
                reason: format!(
                    "{} input errors for {} inputs",
                    input_errors.len(),
                    self.inputs.len()
                ),
            });
        }
        if local.len() != global.len() {
            return Err(CompileError::InvalidProgram {
                program: self.program.name.clone(),
                reason: format!(
                    "a local box of {} dimensions for {} inputs and states",
                    local.len(),
                    global.len()
                ),
            });
        }
        let analysis_box: Vec<Interval> = local
            .iter()
            .zip(&global)
            .map(|(local, global)| local.intersect(*global).unwrap_or(*global))
            .collect();
        let ranges = ranges::analyze(&self.program, &self.graph, &analysis_box, &self.options)?;
        let leaves = Leaves {
            inputs: input_errors.to_vec(),
            states: vec![0.0; self.states.len()],
        };
        let errors = lower::propagate(&self.graph, &self.lowered, &ranges, &leaves);
        // Never above the module's own bounds: both hold on the smaller box.
        Ok(LocalErrorBounds {
            outputs: self
                .lowered
                .outputs
                .iter()
                .zip(&self.outputs)
                .map(|(&value, output)| max_over(&errors, value).min(output.error_bound))
                .collect(),
            state_updates: self
                .lowered
                .next_states
                .iter()
                .zip(&self.states)
                .map(|(next, state)| {
                    next.zip(state.update_error)
                        .map(|(value, own)| max_over(&errors, value).min(own))
                })
                .collect(),
            bindings: self
                .lowered
                .bindings
                .iter()
                .map(|value| value.map(|value| max_over(&errors, value)))
                .collect(),
        })
    }

    /// The inputs, in struct order.
    pub fn inputs(&self) -> &[InputInfo] {
        &self.inputs
    }

    /// The states, in struct order.
    pub fn states(&self) -> &[StateInfo] {
        &self.states
    }

    /// The outputs, in struct order.
    pub fn outputs(&self) -> &[OutputInfo] {
        &self.outputs
    }

    /// The bindings, in program order.
    pub fn bindings(&self) -> &[BindingInfo] {
        &self.bindings
    }

    /// The lookup tables.
    pub fn tables(&self) -> &[Table] {
        &self.lowered.tables
    }

    /// How many pieces the range analysis used.
    pub fn pieces(&self) -> usize {
        self.pieces
    }

    /// Bytes of RAM the `State` struct needs (2 per i16, 4 per i32; no padding counted).
    pub fn ram_bytes(&self) -> usize {
        self.states.iter().map(|s| s.format.bits as usize / 8).sum()
    }

    /// Bytes of read-only data: tables and constants.
    pub fn rom_bytes(&self) -> usize {
        let tables: usize = self
            .lowered
            .tables
            .iter()
            .map(|t| 2 * t.entries.len())
            .sum();
        let constants: usize = self
            .lowered
            .values
            .iter()
            .filter(|v| matches!(v.op, Op::Const { .. }))
            .map(|v| v.format.bits as usize / 8)
            .sum();
        tables + constants
    }

    /// Every lowered constant that holds the program constant `name` (or its negation), in
    /// value order, one per format it is held in; empty when the compiler folded it away
    /// (a gain of exactly 0 or 1 multiplies nothing).
    pub fn held(&self, name: &str) -> Vec<HeldConstant> {
        let mut held: Vec<HeldConstant> = Vec::new();
        for value in &self.lowered.values {
            let (Op::Const { raw }, Some(constant)) = (&value.op, &value.constant) else {
                continue;
            };
            let entry = HeldConstant {
                raw: *raw,
                format: value.format,
                negated: constant.negated,
            };
            if constant.name == name && !held.contains(&entry) {
                held.push(entry);
            }
        }
        held
    }

    /// The gains multiplied in 32 bits ([`Op::MulWide`]), by the bits of their f64 value,
    /// in program order.
    fn wide_gains(&self) -> Vec<u64> {
        let values = &self.lowered.values;
        let mut gains = Vec::new();
        for value in values {
            if let Op::MulWide { b, .. } = value.op
                && let Some((k, _)) = self.graph.as_const(values[b].node)
                && !gains.contains(&k.to_bits())
            {
                gains.push(k.to_bits());
            }
        }
        gains
    }

    /// The largest arithmetic error bound of an output, in LSBs of its format.
    pub fn worst_lsb(&self) -> f64 {
        self.outputs
            .iter()
            .map(|output| output.arithmetic_error_bound / output.format.lsb())
            .fold(0.0, f64::max)
    }

    /// Whether some product multiplies by a constant that 16 bits do not hold exactly
    /// (what [`CompileOptions::wide_constants`] would make 32 bits).
    fn has_inexact_gain(&self) -> bool {
        let values = &self.lowered.values;
        values.iter().any(|value| match value.op {
            Op::Mul { a, b } => [a, b].iter().any(|&v| match values[v].op {
                Op::Const { raw } => {
                    let (k, radius) = self.graph.as_const(values[v].node).unwrap_or((0.0, 0.0));
                    radius > 0.0 || k != values[v].format.to_real(i64::from(raw))
                }
                _ => false,
            }),
            _ => false,
        })
    }

    /// Whether every output's arithmetic error bound is within `lsb` LSBs of its format.
    pub fn within_lsb(&self, lsb: f64) -> bool {
        self.outputs
            .iter()
            .all(|output| output.arithmetic_error_bound <= lsb * output.format.lsb())
    }

    /// Operation counts of one `step`.
    pub fn op_counts(&self) -> OpCounts {
        let mut counts = OpCounts::default();
        for value in &self.lowered.values {
            match value.op {
                Op::Input { .. } | Op::State { .. } => counts.compares += 2,
                Op::Const { .. } | Op::Widen { .. } | Op::Rescale { .. } => {}
                Op::ShiftRight { bits, .. } | Op::ShiftLeft { bits, .. } => {
                    if bits > 0 {
                        counts.shifts += 1;
                        counts.shift_bits += bits as usize;
                    }
                    if value.format.bits == 16 {
                        counts.compares += 2;
                    }
                }
                Op::Add { .. } | Op::Sub { .. } | Op::Neg { .. } => counts.adds += 1,
                Op::Abs { .. } => {
                    counts.adds += 1;
                    counts.compares += 1;
                }
                Op::Mul { .. } => counts.muls += 1,
                // Two products, the rounding add and the 16-bit shift of the low product.
                Op::MulWide { .. } => {
                    counts.muls += 2;
                    counts.adds += 2;
                    counts.shifts += 1;
                    counts.shift_bits += 16;
                }
                Op::Div { .. } => counts.divs += 1,
                Op::Min { .. } | Op::Max { .. } => counts.compares += 1,
                Op::Clamp { .. } => counts.compares += 2,
                Op::Lookup { .. } => counts.lookups += 1,
                Op::Atan2 { .. } => {
                    counts.lookups += 1;
                    counts.divs += 1;
                    counts.adds += 3;
                    counts.compares += 4;
                }
            }
        }
        counts
    }

    /// The raw value of input `index` for a real value: round to nearest, clamped to the
    /// raw range `step` keeps (raw codes: the nearest integer in range). Out-of-range
    /// indices give 0.
    pub fn quantize_input(&self, index: usize, real: f64) -> i32 {
        let Some(input) = self.inputs.get(index) else {
            return 0;
        };
        let raw = input
            .format
            .quantize(real)
            .clamp(input.raw_min, input.raw_max);
        i32::try_from(raw).unwrap_or(if raw < 0 { i32::MIN } else { i32::MAX })
    }

    /// The real value of a raw input.
    pub fn input_to_real(&self, index: usize, raw: i32) -> f64 {
        self.inputs
            .get(index)
            .map_or(0.0, |input| input.format.to_real(i64::from(raw)))
    }

    /// The raw value of state `index` for a real value (round to nearest, clamped to the
    /// held range).
    pub fn quantize_state(&self, index: usize, real: f64) -> i32 {
        let Some(state) = self.states.get(index) else {
            return 0;
        };
        let raw = state
            .format
            .quantize(real)
            .clamp(i64::from(state.raw_min), i64::from(state.raw_max));
        raw as i32
    }

    /// The real value of a raw state.
    pub fn state_to_real(&self, index: usize, raw: i32) -> f64 {
        self.states
            .get(index)
            .map_or(0.0, |state| state.format.to_real(i64::from(raw)))
    }

    /// The real value of a raw output.
    pub fn to_real(&self, output_index: usize, raw: i32) -> f64 {
        self.outputs
            .get(output_index)
            .map_or(0.0, |output| output.format.to_real(i64::from(raw)))
    }

    /// The raw states at reset (`State::INIT`).
    pub fn initial_states(&self) -> Vec<i32> {
        self.states.iter().map(|s| s.initial_raw).collect()
    }

    /// Runs one `step` in the bit-exact host interpreter: `inputs` are raw values as i32
    /// (i16 and u16 fields saturate into their type, u32 fields are the i32's bits);
    /// `states` are the raw states, updated in place. Missing entries read as 0. Returns
    /// the raw outputs.
    pub fn run(&self, states: &mut [i32], inputs: &[i32]) -> Vec<i32> {
        interp::run(&self.program, &self.lowered, states, inputs)
    }

    /// The emitted module as tokens: `pub mod <name> { ... }`, with its harness entry point
    /// as the standalone crate has it (behind the feature `harness`).
    pub fn tokens(&self) -> TokenStream {
        self.tokens_with(crate::emit::rust::STANDALONE_HARNESS)
    }

    /// The emitted module as tokens, with the harness entry point as asked.
    pub fn tokens_with(&self, harness: crate::emit::rust::Harness) -> TokenStream {
        crate::emit::rust::module(self, harness)
    }

    /// The emitted module as formatted source text (prettyplease).
    pub fn source(&self) -> String {
        crate::emit::rust::source(self.tokens())
    }
}
