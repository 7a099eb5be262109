//! Lowering to integer SSA, choosing every value's format, and the error rules.
//!
//! The real-valued [`Graph`] is lowered node by node, in topological order, to a list of
//! integer operations ([`LoweredProgram`]). Each operation's output format is chosen when
//! it is created: the finest format whose range holds the value's *fixed-point range*,
//! which is the node's proven real range widened, piece by piece, by the value's error
//! bound. The error bound of each new value is computed at once from its operands' bounds
//! by [`value_error`], so the choice is made with the rounding the choice itself causes.
//!
//! # Policy
//! - Inputs arrive in i16 (raw codes in their own type) and are clamped to their declared
//!   range first; states are stored in i16, or i32 when their update is an accumulator (see
//!   the crate docs); states are clamped when read and when written.
//! - Products are 16×16→32 and exact: each operand is first requantized to the finest i16
//!   format that holds it. Sums and differences are in i32, aligned to the finest common
//!   fraction that no operand or result overflows (but never finer than the finest operand).
//! - Quotients are 32/16→16: the numerator is aligned so the quotient has the finest i16
//!   format that holds it; the divisor must be proven non-zero including its error.
//! - `sin`, `cos`, `tan`, `sqrt` are table lookups over the argument's proven range; `atan2`
//!   is the octant reduction with an `atan` table on `[0, 1]`. `abs`, `min`, `max`, `clamp`
//!   are exact on aligned operands.
//! - Every requantization to fewer fraction bits rounds to nearest (½ LSB).
//!
//! # Error rules (per piece of the analysis box)
//! With `R(v)` the real range of a value's quantity, `e(v)` its error bound, `|R|` the
//! largest magnitude and `mig R` the smallest:
//! - input: ½ LSB (quantities; 0 for raw codes, and 0 when the reference is evaluated at the
//!   quantized inputs); state: 0 one-step, or the state's invariant bound;
//! - constant: `|k − k̂|` plus the radius of a folded constant;
//! - shift right: `e + ½ LSB` of the result; widening, shift left, negation, `abs`: `e`;
//! - `a ± b`: `e(a) + e(b)`; `a·b`: `|R(a)| e(b) + |R(b)| e(a) + e(a) e(b)`;
//! - `n/d`: `e(n)/m + |R(n)| e(d) / (mig R(d) · m) + ½ LSB`, `m = mig R(d) − e(d) > 0`;
//! - `min`, `max`, `clamp`: the largest operand error (1-Lipschitz in the sup norm), or just
//!   the selected operand's when one operand provably always wins in both the real and the
//!   fixed-point computation;
//! - table: the table's own error plus `e · max|f'|` over the argument's widened range
//!   (`sqrt`: at most `sqrt(e)`);
//! - `atan2`: table, ratio (2⁻¹⁶) and `pi` constant errors, plus
//!   `sqrt(e(x)² + e(y)²) / ρ` with `ρ` the widened box's distance from the origin; where
//!   that box touches the origin or the branch cut the bound is the whole angle range.
//!
//! Every bound is also capped by the largest distance between the real range and a direct
//! interval enclosure of the fixed-point value (its operands' fixed-point ranges pushed
//! through the integer operation, rounding and saturation included).
//!
//! These magnitude rules are the fallback. The bounds actually reported come from
//! first-order affine error forms ([`Form`]): each value's error is a signed combination
//! of shared noise symbols (one per rounding, quantization or nonlinear remainder, and one
//! per state error), so cancellations such as `θ + c·(θ_acc − θ)` are seen; an operation
//! without a first-order rule, or whose magnitude rule is more than 5% tighter, starts a
//! fresh symbol with the magnitude bound.

use std::collections::BTreeMap;

use model_spec::interval::Interval;

use super::format::{Format, MAX_FRAC, MIN_FRAC, pow2};
use super::graph::{Graph, Node, NodeId};
use super::ranges::Ranges;
use super::tables::{self, ATAN_FRAC, Table, TableFunction};
use super::{CompileError, CompileOptions};
use crate::program::{InputKind, NamedRef, Program};

/// Index of a value in [`LoweredProgram::values`].
pub type ValueId = usize;

/// One integer operation. Operand types are implied by the operation (see each variant);
/// the result type is the value's [`Format`].
#[derive(Clone, Debug, PartialEq)]
pub enum Op {
    /// Module input `index`, clamped to raw `lo..=hi` in the input's own type (`i16` for
    /// quantities; raw codes in their declared type, widened to `i32` when unsigned).
    Input {
        /// Index into the program's inputs.
        index: usize,
        /// Smallest raw value kept.
        lo: i64,
        /// Largest raw value kept.
        hi: i64,
    },
    /// Persistent state `index`, clamped to raw `lo..=hi` when read.
    State {
        /// Index into the program's states.
        index: usize,
        /// Smallest raw value kept.
        lo: i32,
        /// Largest raw value kept.
        hi: i32,
    },
    /// A constant.
    Const {
        /// The raw value.
        raw: i32,
    },
    /// `i16 → i32`, exact.
    Widen {
        /// The `i16` operand.
        a: ValueId,
    },
    /// `i32 → i16 | i32`: divide by `2^bits` rounding to nearest, then saturate to the
    /// result type (`bits = 0` only narrows).
    ShiftRight {
        /// The `i32` operand.
        a: ValueId,
        /// Fraction bits dropped.
        bits: u32,
    },
    /// `i32 → i16 | i32`: multiply by `2^bits`, saturating.
    ShiftLeft {
        /// The `i32` operand.
        a: ValueId,
        /// Fraction bits added.
        bits: u32,
    },
    /// The operand's raw value unchanged, read in a format with other fraction bits: an
    /// exact multiplication by a power of two (`x·2^k` is `x` with `k` fewer fraction bits).
    Rescale {
        /// The operand, `i16` or `i32` like the result.
        a: ValueId,
    },
    /// `i32 + i32`, saturating.
    Add {
        /// Left operand.
        a: ValueId,
        /// Right operand.
        b: ValueId,
    },
    /// `i32 − i32`, saturating.
    Sub {
        /// Left operand.
        a: ValueId,
        /// Right operand.
        b: ValueId,
    },
    /// Saturating negation in the operand's type.
    Neg {
        /// The operand.
        a: ValueId,
    },
    /// Saturating absolute value in the operand's type.
    Abs {
        /// The operand.
        a: ValueId,
    },
    /// `i16 × i16 → i32`, exact.
    Mul {
        /// Left operand.
        a: ValueId,
        /// Right operand.
        b: ValueId,
    },
    /// `i16 × i32 constant → i32`: `a·b / 2^16` rounded to nearest, from two 16×16
    /// products (a gain with 31 significant bits; [`super::CompileOptions::wide_constants`]).
    MulWide {
        /// The `i16` operand.
        a: ValueId,
        /// The `i32` constant.
        b: ValueId,
    },
    /// `i32 / i16 → i16`, rounded to nearest, saturating, zero-guarded.
    Div {
        /// The `i32` numerator.
        n: ValueId,
        /// The `i16` divisor.
        d: ValueId,
    },
    /// Minimum of two values of one type.
    Min {
        /// Left operand.
        a: ValueId,
        /// Right operand.
        b: ValueId,
    },
    /// Maximum of two values of one type.
    Max {
        /// Left operand.
        a: ValueId,
        /// Right operand.
        b: ValueId,
    },
    /// `min(max(x, lo), hi)` on values of one type.
    Clamp {
        /// The clamped value.
        x: ValueId,
        /// Lower bound.
        lo: ValueId,
        /// Upper bound.
        hi: ValueId,
    },
    /// Table lookup with interpolation, `i16 → i16`.
    Lookup {
        /// Index into [`LoweredProgram::tables`].
        table: usize,
        /// The `i16` argument.
        a: ValueId,
    },
    /// `atan2(y, x)` of two `i16` values in one format, as an `i32` angle with
    /// 15 fraction bits (`ATAN_FRAC`).
    Atan2 {
        /// Index of the `atan` table.
        table: usize,
        /// First argument.
        y: ValueId,
        /// Second argument.
        x: ValueId,
        /// `pi/2` in the angle format.
        half_pi: i32,
        /// `pi` in the angle format.
        pi: i32,
    },
}

impl Op {
    /// The operands, in order.
    pub fn operands(&self) -> Vec<ValueId> {
        match *self {
            Op::Input { .. } | Op::State { .. } | Op::Const { .. } => Vec::new(),
            Op::Widen { a }
            | Op::ShiftRight { a, .. }
            | Op::ShiftLeft { a, .. }
            | Op::Neg { a }
            | Op::Abs { a }
            | Op::Rescale { a }
            | Op::Lookup { a, .. } => vec![a],
            Op::Add { a, b }
            | Op::Sub { a, b }
            | Op::Mul { a, b }
            | Op::MulWide { a, b }
            | Op::Min { a, b }
            | Op::Max { a, b } => vec![a, b],
            Op::Div { n, d } => vec![n, d],
            Op::Atan2 { y, x, .. } => vec![y, x],
            Op::Clamp { x, lo, hi } => vec![x, lo, hi],
        }
    }

    fn remap(&mut self, map: &[usize]) {
        let f = |v: &mut ValueId| *v = map[*v];
        match self {
            Op::Input { .. } | Op::State { .. } | Op::Const { .. } => {}
            Op::Widen { a }
            | Op::ShiftRight { a, .. }
            | Op::ShiftLeft { a, .. }
            | Op::Neg { a }
            | Op::Abs { a }
            | Op::Rescale { a }
            | Op::Lookup { a, .. } => f(a),
            Op::Add { a, b }
            | Op::Sub { a, b }
            | Op::Mul { a, b }
            | Op::MulWide { a, b }
            | Op::Min { a, b }
            | Op::Max { a, b } => {
                f(a);
                f(b);
            }
            Op::Div { n, d } => {
                f(n);
                f(d);
            }
            Op::Atan2 { y, x, .. } => {
                f(y);
                f(x);
            }
            Op::Clamp { x, lo, hi } => {
                f(x);
                f(lo);
                f(hi);
            }
        }
    }
}

/// One SSA value: an operation and its result's format.
#[derive(Clone, Debug, PartialEq)]
pub struct Value {
    /// How it is computed.
    pub op: Op,
    /// Its format (`i16` or `i32`, signed).
    pub format: Format,
    /// The real quantity it approximates.
    pub(crate) node: NodeId,
    /// For an [`Op::Const`], the program constant it holds (or its negation), when it
    /// holds one of the program's named constants.
    pub constant: Option<NamedRef>,
    /// Proven after the analysis ([`mark_saturation_free`]): the operation's exact integer
    /// result always fits the result type, so its saturation (or wrap) never acts and the
    /// emitter may use the plain operation.
    pub(crate) saturation_free: bool,
}

/// The module as integer SSA: what the interpreter runs and the emitter prints.
#[derive(Clone, Debug, PartialEq)]
pub struct LoweredProgram {
    /// The values, each computed from earlier ones only.
    pub values: Vec<Value>,
    /// The lookup tables.
    pub tables: Vec<Table>,
    /// The value of each output, already in the output's format.
    pub outputs: Vec<ValueId>,
    /// Per state, the value stored at the end of the step (clamped, in the state's format),
    /// or `None` when the state keeps its value.
    pub next_states: Vec<Option<ValueId>>,
    /// Per binding, its value (before dead-code elimination every binding has one; after,
    /// a binding nothing uses has `None`).
    pub bindings: Vec<Option<ValueId>>,
}

/// Leaf errors of one analysis mode.
#[derive(Clone, Debug)]
pub(crate) struct Leaves {
    pub inputs: Vec<f64>,
    pub states: Vec<f64>,
}

/// Rounds an error bound up by a relative margin that dominates the f64 rounding of the
/// few operations that computed it.
fn up(x: f64) -> f64 {
    if x.is_nan() {
        f64::INFINITY
    } else if x <= 0.0 {
        0.0
    } else {
        (x * (1.0 + 16.0 * f64::EPSILON)).next_up()
    }
}

fn mig(range: Interval) -> f64 {
    if range.contains(0.0) {
        0.0
    } else {
        range.lo.abs().min(range.hi.abs())
    }
}

fn widen(range: Interval, e: f64) -> Interval {
    Interval {
        lo: (range.lo - e).next_down(),
        hi: (range.hi + e).next_up(),
    }
}

/// The image of `range` under saturation to `format` (where every value is clipped into).
fn saturate(range: Interval, format: Format) -> Interval {
    let (lo, hi) = (format.min_real(), format.max_real());
    Interval {
        lo: range.lo.clamp(lo, hi),
        hi: range.hi.clamp(lo, hi),
    }
}

/// A direct enclosure of a value's fixed-point result on one piece, from its operands'
/// fixed-point ranges `fixed` through the integer operation (with its rounding and
/// saturation), independent of any error bound.
pub(crate) fn direct_range(
    values: &[Value],
    tables: &[Table],
    fixed: &[Interval],
    id: ValueId,
) -> Interval {
    saturate(
        direct_unsaturated(values, tables, fixed, id),
        values[id].format,
    )
}

/// [`direct_range`] before the final saturation: where it lies inside the format, the
/// operation provably does not saturate.
pub(crate) fn direct_unsaturated(
    values: &[Value],
    tables: &[Table],
    fixed: &[Interval],
    id: ValueId,
) -> Interval {
    let value = &values[id];
    let format = value.format;
    let f = |v: ValueId| fixed[v];
    let raw = |lo: i64, hi: i64| Interval {
        lo: format.to_real(lo.min(hi)),
        hi: format.to_real(hi.max(lo)),
    };
    match value.op {
        Op::Input { lo, hi, .. } => raw(lo, hi),
        Op::State { lo, hi, .. } => raw(i64::from(lo), i64::from(hi)),
        Op::Const { raw } => Interval::point(format.to_real(i64::from(raw))),
        Op::Widen { a } | Op::ShiftLeft { a, .. } => f(a),
        Op::Rescale { a } => f(a) * Interval::point(rescale_factor(values, id, a)),
        Op::ShiftRight { a, bits } => {
            if bits == 0 {
                f(a)
            } else {
                widen(f(a), format.lsb() / 2.0)
            }
        }
        Op::Add { a, b } => f(a) + f(b),
        Op::Sub { a, b } => f(a) - f(b),
        Op::Neg { a } => -f(a),
        Op::Abs { a } => f(a).abs(),
        Op::Mul { a, b } => f(a) * f(b),
        Op::MulWide { a, b } => widen(f(a) * f(b), format.lsb() / 2.0),
        Op::Div { n, d } => match f(n).div(f(d)) {
            Ok(q) => widen(q, format.lsb() / 2.0),
            Err(_) => format.real_range(),
        },
        Op::Min { a, b } => f(a).min(f(b)),
        Op::Max { a, b } => f(a).max(f(b)),
        Op::Clamp { x, lo, hi } => f(x).clamp(f(lo), f(hi)),
        Op::Lookup { table, .. } => match tables.get(table) {
            Some(table) => {
                let lo = table.entries.iter().copied().min().unwrap_or(0);
                let hi = table.entries.iter().copied().max().unwrap_or(0);
                raw(i64::from(lo), i64::from(hi))
            }
            None => format.real_range(),
        },
        Op::Atan2 { pi, .. } => raw(-i64::from(pi), i64::from(pi)),
    }
}

/// The fixed-point range of a value on one piece: its real range widened by its error,
/// intersected with its direct enclosure.
pub(crate) fn settle(
    values: &[Value],
    tables: &[Table],
    ranges: &[Interval],
    fixed: &[Interval],
    error: f64,
    id: ValueId,
) -> Interval {
    let direct = direct_range(values, tables, fixed, id);
    match values[id].op {
        Op::Const { .. } => direct,
        _ => widen(ranges[values[id].node], error)
            .intersect(direct)
            .unwrap_or(direct),
    }
}

/// The real factor `2^(frac_a − frac)` by which [`Op::Rescale`] `id` multiplies operand `a`
/// (exact: a power of two).
fn rescale_factor(values: &[Value], id: ValueId, a: ValueId) -> f64 {
    pow2(values[a].format.frac - values[id].format.frac)
}

/// `|min(â, b̂) − min(a, b)|` given both operands' ranges and errors.
fn min_rule(ra: Interval, fa: Interval, ea: f64, rb: Interval, fb: Interval, eb: f64) -> f64 {
    if ra.hi <= rb.lo && fa.hi <= fb.lo {
        ea
    } else if rb.hi <= ra.lo && fb.hi <= fa.lo {
        eb
    } else {
        ea.max(eb)
    }
}

/// `|max(â, b̂) − max(a, b)|` given both operands' ranges and errors.
fn max_rule(ra: Interval, fa: Interval, ea: f64, rb: Interval, fb: Interval, eb: f64) -> f64 {
    if ra.lo >= rb.hi && fa.lo >= fb.hi {
        ea
    } else if rb.lo >= ra.hi && fb.lo >= fa.hi {
        eb
    } else {
        ea.max(eb)
    }
}

/// The error bound of value `id` on one piece, from its operands' bounds (see the module
/// docs for the rules).
#[allow(clippy::too_many_arguments)]
pub(crate) fn value_error(
    graph: &Graph,
    values: &[Value],
    tables: &[Table],
    ranges: &[Interval],
    errors: &[f64],
    fixed: &[Interval],
    leaves: &Leaves,
    id: ValueId,
) -> f64 {
    let value = &values[id];
    let r = |v: ValueId| ranges[values[v].node];
    let e = |v: ValueId| errors[v];
    let f = |v: ValueId| fixed[v];
    let own_range = ranges[value.node];
    let cap_range = direct_range(values, tables, fixed, id);
    let error = match value.op {
        Op::Input { index, .. } => leaves.inputs.get(index).copied().unwrap_or(0.0),
        Op::State { index, .. } => leaves.states.get(index).copied().unwrap_or(0.0),
        Op::Const { raw } => {
            let (k, radius) = graph.as_const(value.node).unwrap_or((0.0, 0.0));
            up((k - value.format.to_real(i64::from(raw))).abs() + radius)
        }
        Op::Widen { a } | Op::ShiftLeft { a, .. } | Op::Neg { a } | Op::Abs { a } => e(a),
        Op::Rescale { a } => e(a) * rescale_factor(values, id, a),
        Op::ShiftRight { a, bits } => {
            if bits == 0 {
                e(a)
            } else {
                up(e(a) + value.format.lsb() / 2.0)
            }
        }
        Op::Add { a, b } | Op::Sub { a, b } => up(e(a) + e(b)),
        Op::Mul { a, b } => up(r(a).mag() * e(b) + r(b).mag() * e(a) + e(a) * e(b)),
        Op::MulWide { a, b } => {
            up(r(a).mag() * e(b) + r(b).mag() * e(a) + e(a) * e(b) + value.format.lsb() / 2.0)
        }
        Op::Div { n, d } => {
            let least = mig(r(d));
            let margin = mig(f(d).hull(r(d)));
            if margin <= 0.0 || least <= 0.0 {
                f64::INFINITY
            } else {
                let margin = margin * (1.0 - 4.0 * f64::EPSILON);
                up(e(n) / margin + r(n).mag() * e(d) / (least * margin) + value.format.lsb() / 2.0)
            }
        }
        Op::Min { a, b } => min_rule(r(a), f(a), e(a), r(b), f(b), e(b)),
        Op::Max { a, b } => max_rule(r(a), f(a), e(a), r(b), f(b), e(b)),
        Op::Clamp { x, lo, hi } => {
            let raised = max_rule(r(x), f(x), e(x), r(lo), f(lo), e(lo));
            let raised_real = r(x).max(r(lo));
            let raised_fixed = f(x).max(f(lo));
            min_rule(raised_real, raised_fixed, raised, r(hi), f(hi), e(hi))
        }
        Op::Lookup { table, a } => {
            let Some(table) = tables.get(table) else {
                return f64::INFINITY;
            };
            let widened = f(a).hull(r(a));
            let j = widened.intersect(table.domain()).unwrap_or(widened);
            up(table.max_error + table.function.propagate(j, e(a)))
        }
        Op::Atan2 {
            table, y, x, pi, ..
        } => {
            let Some(table) = tables.get(table) else {
                return f64::INFINITY;
            };
            let (_, _, constant_error) = tables::atan_constants();
            let internal = pow2(-16) + table.max_error + constant_error;
            let (ey, ex) = (e(y), e(x));
            let propagated = if ey == 0.0 && ex == 0.0 {
                0.0
            } else {
                let (jy, jx) = (f(y).hull(r(y)), f(x).hull(r(x)));
                if jy.contains(0.0) && jx.lo <= 0.0 {
                    f64::INFINITY
                } else {
                    let rho = (mig(jx).powi(2) + mig(jy).powi(2)).sqrt() * (1.0 - 1e-12);
                    if rho > 0.0 {
                        (ex * ex + ey * ey).sqrt() / rho
                    } else {
                        f64::INFINITY
                    }
                }
            };
            let _ = pi;
            up(internal + propagated)
        }
    };
    let cap = up((cap_range.hi - own_range.lo).max(own_range.hi - cap_range.lo));
    if cap.is_finite() && cap >= 0.0 {
        error.min(cap)
    } else {
        error
    }
}

/// Whether value `id`'s exact integer result fits its format on one piece: its real range
/// widened by its `error`, intersected with the direct enclosure of the operation before
/// saturation (`fixed` holds the piece's fixed-point ranges of at least its operands).
fn exact_result_fits(
    values: &[Value],
    tables: &[Table],
    piece: &[Interval],
    fixed: &[Interval],
    error: f64,
    id: ValueId,
) -> bool {
    let value = &values[id];
    let direct = direct_unsaturated(values, tables, fixed, id);
    let widened = match value.op {
        // A constant's enclosure is its own value.
        Op::Const { .. } => direct,
        _ => widen(piece[value.node], error),
    };
    value
        .format
        .holds(widened.intersect(direct).unwrap_or(direct))
}

/// Marks every value whose exact integer result provably fits its type on every piece,
/// from the per-piece arithmetic error bounds `errors[piece][value]` (the same judgement as
/// the lowering's overflow check: the real range widened by the error, intersected with
/// the direct enclosure of the unsaturated operation).
pub(crate) fn mark_saturation_free(
    lowered: &mut LoweredProgram,
    ranges: &Ranges,
    errors: &[Vec<f64>],
) {
    let count = lowered.values.len();
    let mut free = vec![!ranges.ranges.is_empty(); count];
    for (piece, piece_errors) in ranges.ranges.iter().zip(errors) {
        let mut fixed: Vec<Interval> = Vec::with_capacity(count);
        for id in 0..count {
            let error = piece_errors.get(id).copied().unwrap_or(f64::INFINITY);
            let fits = error.is_finite()
                && exact_result_fits(&lowered.values, &lowered.tables, piece, &fixed, error, id);
            if !fits && let Some(flag) = free.get_mut(id) {
                *flag = false;
            }
            fixed.push(settle(
                &lowered.values,
                &lowered.tables,
                piece,
                &fixed,
                error,
                id,
            ));
        }
    }
    for (value, free) in lowered.values.iter_mut().zip(free) {
        value.saturation_free = free;
    }
}

/// Per-piece error bounds of every value under `leaves`: `errors[piece][value]`, by the
/// affine forms ([`propagate_forms`]).
pub(crate) fn propagate(
    graph: &Graph,
    lowered: &LoweredProgram,
    ranges: &Ranges,
    leaves: &Leaves,
) -> Vec<Vec<f64>> {
    propagate_forms(graph, lowered, ranges, leaves)
        .into_iter()
        .map(|(_, magnitudes)| magnitudes)
        .collect()
}

/// Per-piece error bounds by the magnitude rules alone (no shared symbols).
pub(crate) fn propagate_magnitudes(
    graph: &Graph,
    lowered: &LoweredProgram,
    ranges: &Ranges,
    leaves: &Leaves,
) -> Vec<Vec<f64>> {
    ranges
        .ranges
        .iter()
        .map(|piece| {
            let mut errors = Vec::with_capacity(lowered.values.len());
            let mut fixed = Vec::with_capacity(lowered.values.len());
            for id in 0..lowered.values.len() {
                let error = value_error(
                    graph,
                    &lowered.values,
                    &lowered.tables,
                    piece,
                    &errors,
                    &fixed,
                    leaves,
                    id,
                );
                fixed.push(settle(
                    &lowered.values,
                    &lowered.tables,
                    piece,
                    &fixed,
                    error,
                    id,
                ));
                errors.push(error);
            }
            errors
        })
        .collect()
}

/// How to round a constant.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
enum Rounding {
    Nearest,
    Up,
    Down,
}

/// Storage decisions made before lowering.
#[derive(Clone, Debug)]
pub(crate) struct Plan {
    /// Per input: the format of its struct field and the raw clamp bounds.
    pub inputs: Vec<(Format, i64, i64)>,
    /// Per state: its format, raw clamp bounds and initial raw value.
    pub states: Vec<(Format, i32, i32, i32)>,
}

/// The input and state formats and clamp bounds for given state widths.
pub(crate) fn plan(program: &Program, state_bits: &[u32]) -> Result<Plan, CompileError> {
    let mut inputs = Vec::new();
    for input in &program.inputs {
        let too_wide = |range: Interval| CompileError::RangeTooWide {
            program: program.name.clone(),
            item: input.name.clone(),
            expr: input.name.clone(),
            range,
        };
        let range = input.range;
        let entry = match input.kind {
            InputKind::Quantity => {
                let format = Format::finest_for(range, 16, true).map_err(|_| too_wide(range))?;
                (format, format.quantize(range.lo), format.quantize(range.hi))
            }
            InputKind::RawCode { bits, unsigned } => {
                let format = Format {
                    signed: !unsigned,
                    bits,
                    frac: 0,
                };
                let lo = range.lo.ceil();
                let hi = range.hi.floor();
                // Raw codes are widened to i32 internally, so their range must fit one.
                let limit = Format::i32(0);
                if lo > hi
                    || !format.holds(Interval { lo, hi })
                    || !limit.holds(Interval { lo, hi })
                {
                    return Err(too_wide(range));
                }
                (format, lo as i64, hi as i64)
            }
        };
        inputs.push(entry);
    }
    let mut states = Vec::new();
    for (state, &bits) in program.states.iter().zip(state_bits) {
        let range = state.range;
        let format =
            Format::finest_for(range, bits, true).map_err(|_| CompileError::RangeTooWide {
                program: program.name.clone(),
                item: state.name.clone(),
                expr: state.name.clone(),
                range,
            })?;
        let scale = pow2(format.frac);
        let (mut lo, mut hi) = ((range.lo * scale).ceil(), (range.hi * scale).floor());
        if lo > hi {
            lo = (range.lo * scale).round();
            hi = lo;
        }
        let (lo, hi) = (lo as i32, hi as i32);
        let initial = (format.quantize(state.initial) as i32).clamp(lo.min(hi), hi.max(lo));
        states.push((format, lo, hi, initial));
    }
    Ok(Plan { inputs, states })
}

/// The raw value type of an input inside the SSA (unsigned codes are widened to i32).
pub(crate) fn input_value_format(kind: &InputKind, field: Format) -> Format {
    match kind {
        InputKind::Quantity => field,
        InputKind::RawCode {
            bits: 16,
            unsigned: false,
        } => Format::i16(0),
        InputKind::RawCode { .. } => Format::i32(0),
    }
}

struct Lowerer<'a> {
    program: &'a Program,
    graph: &'a Graph,
    ranges: &'a Ranges,
    options: &'a CompileOptions,
    values: Vec<Value>,
    /// `errors[piece][value]` in the arithmetic mode (leaves exact), used for formats.
    errors: Vec<Vec<f64>>,
    /// The affine forms behind `errors`.
    forms: Vec<Vec<Form>>,
    /// `fixed[piece][value]`: the fixed-point range of each value.
    fixed: Vec<Vec<Interval>>,
    leaves: Leaves,
    node_value: Vec<Option<ValueId>>,
    align_memo: BTreeMap<(ValueId, Format), ValueId>,
    const_memo: BTreeMap<(NodeId, Format, Rounding), ValueId>,
    tables: Vec<Table>,
    table_memo: BTreeMap<(TableFunction, Format, i32, i32), usize>,
}

type Mark = (usize, usize);

impl Lowerer<'_> {
    fn origin_error(&self, node: NodeId, range: Interval) -> CompileError {
        let origin = &self.graph.origins[node];
        CompileError::RangeTooWide {
            program: self.program.name.clone(),
            item: origin.item.clone(),
            expr: origin.expr.clone(),
            range,
        }
    }

    fn unsupported(&self, node: NodeId, reason: String) -> CompileError {
        let origin = &self.graph.origins[node];
        CompileError::Unsupported {
            program: self.program.name.clone(),
            item: origin.item.clone(),
            expr: origin.expr.clone(),
            reason,
        }
    }

    fn real_hull(&self, node: NodeId) -> Interval {
        self.ranges.hull(node)
    }

    fn fixed_hull(&self, id: ValueId) -> Interval {
        let mut pieces = self.fixed.iter().map(|fixed| fixed[id]);
        let first = pieces.next().unwrap_or(Interval::point(0.0));
        pieces.fold(first, Interval::hull)
    }

    fn fits(&self, id: ValueId) -> bool {
        // Saturation would clip a value outside its format, so "fits" is judged on the
        // error-widened real range, not on the (saturated) direct enclosure.
        self.ranges
            .ranges
            .iter()
            .zip(&self.errors)
            .zip(&self.fixed)
            .all(|((ranges, errors), fixed)| {
                exact_result_fits(&self.values, &self.tables, ranges, fixed, errors[id], id)
            })
    }

    fn push(&mut self, op: Op, format: Format, node: NodeId) -> ValueId {
        let id = self.values.len();
        let constant = match op {
            Op::Const { .. } => self.graph.constant_name(node).cloned(),
            _ => None,
        };
        self.values.push(Value {
            op,
            format,
            node,
            constant,
            saturation_free: false,
        });
        for (piece, ranges) in self.ranges.ranges.iter().enumerate() {
            let form = value_form(
                self.graph,
                &self.values,
                &self.tables,
                ranges,
                &self.forms[piece],
                &self.errors[piece],
                &self.fixed[piece],
                &self.leaves,
                id,
            );
            let magnitude = form.magnitude(&self.leaves.states);
            let fixed = settle(
                &self.values,
                &self.tables,
                ranges,
                &self.fixed[piece],
                magnitude,
                id,
            );
            self.errors[piece].push(magnitude);
            self.forms[piece].push(form);
            self.fixed[piece].push(fixed);
        }
        id
    }

    fn mark(&self) -> Mark {
        (self.values.len(), self.tables.len())
    }

    fn rollback(&mut self, (values, tables): Mark) {
        self.values.truncate(values);
        for errors in &mut self.errors {
            errors.truncate(values);
        }
        for forms in &mut self.forms {
            forms.truncate(values);
        }
        for fixed in &mut self.fixed {
            fixed.truncate(values);
        }
        self.align_memo.retain(|_, v| *v < values);
        self.const_memo.retain(|_, v| *v < values);
        for slot in &mut self.node_value {
            if slot.is_some_and(|v| v >= values) {
                *slot = None;
            }
        }
        self.tables.truncate(tables);
        self.table_memo.retain(|_, t| *t < tables);
    }

    /// Tries `build` with fraction bits from `start` downwards until the value fits.
    fn attempt(
        &mut self,
        node: NodeId,
        start: i32,
        mut build: impl FnMut(&mut Self, i32) -> Result<ValueId, CompileError>,
    ) -> Result<ValueId, CompileError> {
        let mut last_range = self.real_hull(node);
        for frac in ((start - 16)..=start).rev() {
            let mark = self.mark();
            match build(self, frac) {
                Ok(id) if self.fits(id) => return Ok(id),
                Ok(id) => {
                    last_range = self.fixed_hull(id);
                    self.rollback(mark);
                }
                Err(CompileError::RangeTooWide { range, .. }) => {
                    last_range = range;
                    self.rollback(mark);
                }
                Err(other) => return Err(other),
            }
        }
        Err(self.origin_error(node, last_range))
    }

    fn finest(&self, node: NodeId, range: Interval, bits: u32) -> Result<i32, CompileError> {
        Format::finest_for(range, bits, true)
            .map(|f| f.frac)
            .map_err(|_| self.origin_error(node, range))
    }

    fn constant(&mut self, node: NodeId, format: Format, rounding: Rounding) -> ValueId {
        if let Some(&id) = self.const_memo.get(&(node, format, rounding)) {
            return id;
        }
        let (value, _) = self.graph.as_const(node).unwrap_or((0.0, 0.0));
        let scaled = value * pow2(format.frac);
        let rounded = match rounding {
            Rounding::Nearest => scaled.round(),
            Rounding::Up => scaled.ceil(),
            Rounding::Down => scaled.floor(),
        };
        let raw = format.quantize(rounded * format.lsb()) as i32;
        let id = self.push(Op::Const { raw }, format, node);
        self.const_memo.insert((node, format, rounding), id);
        id
    }

    fn widen16(&mut self, v: ValueId) -> ValueId {
        let format = self.values[v].format;
        if format.bits == 32 {
            return v;
        }
        let target = Format::i32(format.frac);
        if let Some(&id) = self.align_memo.get(&(v, target)) {
            return id;
        }
        let node = self.values[v].node;
        let id = self.push(Op::Widen { a: v }, target, node);
        self.align_memo.insert((v, target), id);
        id
    }

    /// Requantizes `v` to `target`, checking that the result fits unless `saturate_ok`.
    fn align(
        &mut self,
        v: ValueId,
        target: Format,
        saturate_ok: bool,
    ) -> Result<ValueId, CompileError> {
        let current = self.values[v].format;
        if current == target {
            return Ok(v);
        }
        if let Some(&id) = self.align_memo.get(&(v, target)) {
            return Ok(id);
        }
        let node = self.values[v].node;
        let wide = self.widen16(v);
        let id = if wide != v && target.bits == 32 && target.frac == current.frac {
            wide
        } else {
            let diff = current.frac - target.frac;
            let op = if diff >= 0 {
                Op::ShiftRight {
                    a: wide,
                    bits: diff as u32,
                }
            } else {
                Op::ShiftLeft {
                    a: wide,
                    bits: diff.unsigned_abs(),
                }
            };
            self.push(op, target, node)
        };
        if !saturate_ok && !self.fits(id) {
            return Err(self.origin_error(node, self.fixed_hull(id)));
        }
        self.align_memo.insert((v, target), id);
        Ok(id)
    }

    /// `v` as the finest i16 that holds it (itself if already i16).
    fn narrowed(&mut self, v: ValueId) -> Result<ValueId, CompileError> {
        if self.values[v].format.bits == 16 {
            return Ok(v);
        }
        let node = self.values[v].node;
        let hull = self.fixed_hull(v);
        let start = self.finest(node, hull, 16)?;
        self.attempt(node, start, |s, frac| s.align(v, Format::i16(frac), false))
    }

    fn lower(&mut self, node: NodeId) -> Result<ValueId, CompileError> {
        if let Some(v) = self.node_value[node] {
            return Ok(v);
        }
        let value = match self.graph.nodes[node].clone() {
            Node::Input(_) | Node::State(_) => {
                return Err(self.unsupported(node, "input or state without a read".into()));
            }
            Node::Const { value, radius, .. } => {
                let range = Interval {
                    lo: value - radius,
                    hi: value + radius,
                };
                let frac = self.finest(node, range, 16)?;
                self.constant(node, Format::i16(frac), Rounding::Nearest)
            }
            Node::Neg(a) => self.unary(node, a, true)?,
            Node::Abs(a) => self.unary(node, a, false)?,
            Node::Add(a, b) => self.sum(node, a, b, false)?,
            Node::Sub(a, b) => self.sum(node, a, b, true)?,
            Node::Mul(a, b) => self.product(node, a, b)?,
            Node::Div(a, b) => self.quotient(node, a, b)?,
            Node::Pow(a, n) => self.power(node, a, n)?,
            Node::Min(a, b) => self.select(node, &[a, b], |o| Op::Min { a: o[0], b: o[1] })?,
            Node::Max(a, b) => self.select(node, &[a, b], |o| Op::Max { a: o[0], b: o[1] })?,
            Node::Clamp(x, lo, hi) => self.select(node, &[x, lo, hi], |o| Op::Clamp {
                x: o[0],
                lo: o[1],
                hi: o[2],
            })?,
            Node::Sin(a) => self.table_fn(node, TableFunction::Sin, a)?,
            Node::Cos(a) => self.table_fn(node, TableFunction::Cos, a)?,
            Node::Tan(a) => self.table_fn(node, TableFunction::Tan, a)?,
            Node::Sqrt(a) => self.table_fn(node, TableFunction::Sqrt, a)?,
            Node::Atan2(y, x) => self.atan2(node, y, x)?,
        };
        self.node_value[node] = Some(value);
        Ok(value)
    }

    fn unary(&mut self, node: NodeId, a: NodeId, negate: bool) -> Result<ValueId, CompileError> {
        let va = self.lower(a)?;
        let format = self.values[va].format;
        let hull = self.fixed_hull(va);
        // In i16 unless the operand may be below -32767 LSB, whose negation does not fit.
        let operand = if format.bits == 16 && hull.lo >= -format.max_real() {
            va
        } else {
            self.widen16(va)
        };
        let format = self.values[operand].format;
        let op = if negate {
            Op::Neg { a: operand }
        } else {
            Op::Abs { a: operand }
        };
        let id = self.push(op, format, node);
        if !self.fits(id) {
            return Err(self.origin_error(node, self.fixed_hull(id)));
        }
        Ok(id)
    }

    fn sum(
        &mut self,
        node: NodeId,
        a: NodeId,
        b: NodeId,
        subtract: bool,
    ) -> Result<ValueId, CompileError> {
        let ca = self.graph.as_const(a).is_some();
        let cb = self.graph.as_const(b).is_some();
        let va = if ca { None } else { Some(self.lower(a)?) };
        let vb = if cb { None } else { Some(self.lower(b)?) };
        let mut start = self.finest(node, self.real_hull(node), 32)?;
        let mut operand_fracs = Vec::new();
        for (operand, value) in [(a, va), (b, vb)] {
            match value {
                Some(v) => {
                    operand_fracs.push(self.values[v].format.frac);
                    start = start.min(self.finest(operand, self.fixed_hull(v), 32)?);
                }
                None => {
                    start = start.min(self.finest(operand, self.real_hull(operand), 32)?);
                }
            }
        }
        if let Some(&finest_operand) = operand_fracs.iter().max() {
            start = start.min(finest_operand);
        }
        self.attempt(node, start, |s, frac| {
            let format = Format::i32(frac);
            let xa = match va {
                Some(v) => s.align(v, format, false)?,
                None => s.constant(a, format, Rounding::Nearest),
            };
            let xb = match vb {
                Some(v) => s.align(v, format, false)?,
                None => s.constant(b, format, Rounding::Nearest),
            };
            let op = if subtract {
                Op::Sub { a: xa, b: xb }
            } else {
                Op::Add { a: xa, b: xb }
            };
            Ok(s.push(op, format, node))
        })
    }

    fn operand16(&mut self, node: NodeId) -> Result<ValueId, CompileError> {
        match self.graph.as_const(node) {
            Some((value, radius)) => {
                let range = Interval {
                    lo: value - radius,
                    hi: value + radius,
                };
                let frac = self.finest(node, range, 16)?;
                Ok(self.constant(node, Format::i16(frac), Rounding::Nearest))
            }
            None => {
                let v = self.lower(node)?;
                self.narrowed(v)
            }
        }
    }

    fn product(&mut self, node: NodeId, a: NodeId, b: NodeId) -> Result<ValueId, CompileError> {
        for (constant, operand) in [(a, b), (b, a)] {
            if let Some(id) = self.power_of_two_product(node, constant, operand)? {
                return Ok(id);
            }
        }
        if self.options.wide_constants {
            for (constant, operand) in [(a, b), (b, a)] {
                if self.graph.as_const(operand).is_none()
                    && let Some(id) = self.wide_product(node, constant, operand)?
                {
                    return Ok(id);
                }
            }
        }
        let va = self.operand16(a)?;
        let vb = self.operand16(b)?;
        self.multiply(node, va, vb)
    }

    /// `operand × 2^k` as [`Op::Rescale`] (no operation, no rounding), or `None` when
    /// `constant` is not an exact positive power of two or the format would leave the
    /// supported fraction bits.
    fn power_of_two_product(
        &mut self,
        node: NodeId,
        constant: NodeId,
        operand: NodeId,
    ) -> Result<Option<ValueId>, CompileError> {
        let Some((value, 0.0)) = self.graph.as_const(constant) else {
            return Ok(None);
        };
        if self.graph.as_const(operand).is_some() || value <= 0.0 {
            return Ok(None);
        }
        let k = value.log2();
        if k != k.round() || k.abs() > 30.0 {
            return Ok(None);
        }
        let v = self.lower(operand)?;
        let format = self.values[v].format;
        let frac = format.frac - k as i32;
        if !(MIN_FRAC..=MAX_FRAC).contains(&frac) {
            return Ok(None);
        }
        let target = Format { frac, ..format };
        Ok(Some(self.push(Op::Rescale { a: v }, target, node)))
    }

    /// `operand × constant` with the constant in 32 bits ([`Op::MulWide`]), or `None`
    /// when `constant` is not a constant or is exact in 16 bits (nothing to gain).
    fn wide_product(
        &mut self,
        node: NodeId,
        constant: NodeId,
        operand: NodeId,
    ) -> Result<Option<ValueId>, CompileError> {
        let Some((value, radius)) = self.graph.as_const(constant) else {
            return Ok(None);
        };
        if self.options.narrow_gains.contains(&value.to_bits()) {
            return Ok(None);
        }
        let range = Interval {
            lo: value - radius,
            hi: value + radius,
        };
        let narrow = self.finest(constant, range, 16)?;
        let scaled = value * pow2(narrow);
        if radius == 0.0 && scaled == scaled.round() {
            return Ok(None);
        }
        let wide = self.finest(constant, range, 32)?;
        let k = self.constant(constant, Format::i32(wide), Rounding::Nearest);
        let x = self.operand16(operand)?;
        let frac = self.values[x].format.frac + wide - 16;
        if !(MIN_FRAC..=MAX_FRAC).contains(&frac) {
            return Ok(None);
        }
        let id = self.push(Op::MulWide { a: x, b: k }, Format::i32(frac), node);
        if !self.fits(id) {
            return Err(self.origin_error(node, self.fixed_hull(id)));
        }
        Ok(Some(id))
    }

    fn multiply(
        &mut self,
        node: NodeId,
        va: ValueId,
        vb: ValueId,
    ) -> Result<ValueId, CompileError> {
        let frac = self.values[va].format.frac + self.values[vb].format.frac;
        let id = self.push(Op::Mul { a: va, b: vb }, Format::i32(frac), node);
        if !self.fits(id) {
            return Err(self.origin_error(node, self.fixed_hull(id)));
        }
        Ok(id)
    }

    fn quotient(&mut self, node: NodeId, a: NodeId, b: NodeId) -> Result<ValueId, CompileError> {
        let vd = self.operand16(b)?;
        let divisor = self.fixed_hull(vd);
        let zero_free = self.fixed.iter().all(|fixed| !fixed[vd].contains(0.0));
        if !zero_free {
            let origin = &self.graph.origins[b];
            return Err(CompileError::DivisorMayContainZero {
                program: self.program.name.clone(),
                item: self.graph.origins[node].item.clone(),
                expr: origin.expr.clone(),
                range: divisor,
            });
        }
        let numerator = match self.graph.as_const(a) {
            Some(_) => None,
            None => Some(self.lower(a)?),
        };
        let divisor_frac = self.values[vd].format.frac;
        let start = self.finest(node, self.real_hull(node), 16)?;
        self.attempt(node, start, |s, frac| {
            let format = Format::i32(frac + divisor_frac);
            let vn = match numerator {
                Some(v) => s.align(v, format, false)?,
                None => s.constant(a, format, Rounding::Nearest),
            };
            Ok(s.push(Op::Div { n: vn, d: vd }, Format::i16(frac), node))
        })
    }

    fn power(&mut self, node: NodeId, a: NodeId, n: u32) -> Result<ValueId, CompileError> {
        let previous = if n <= 2 {
            a
        } else {
            self.graph
                .find(&Node::Pow(a, n - 1))
                .ok_or_else(|| self.unsupported(node, "missing intermediate power".into()))?
        };
        let vp = self.operand16(previous)?;
        let va = self.operand16(a)?;
        self.multiply(node, vp, va)
    }

    fn select(
        &mut self,
        node: NodeId,
        operands: &[NodeId],
        make: impl Fn(&[ValueId]) -> Op,
    ) -> Result<ValueId, CompileError> {
        let mut lowered = Vec::new();
        for &operand in operands {
            lowered.push(match self.graph.as_const(operand) {
                Some(_) => None,
                None => Some(self.lower(operand)?),
            });
        }
        let present: Vec<ValueId> = lowered.iter().flatten().copied().collect();
        let bits = if present.iter().all(|&v| self.values[v].format.bits == 16) {
            16
        } else {
            32
        };
        let start = present
            .iter()
            .map(|&v| self.values[v].format.frac)
            .min()
            .unwrap_or(0);
        self.attempt(node, start, |s, frac| {
            let format = Format {
                signed: true,
                bits,
                frac,
            };
            let mut ids = Vec::new();
            for (&operand, value) in operands.iter().zip(&lowered) {
                ids.push(match value {
                    Some(v) => s.align(*v, format, false)?,
                    None => s.constant(operand, format, Rounding::Nearest),
                });
            }
            Ok(s.push(make(&ids), format, node))
        })
    }

    fn table_fn(
        &mut self,
        node: NodeId,
        function: TableFunction,
        a: NodeId,
    ) -> Result<ValueId, CompileError> {
        let va = self.operand16(a)?;
        let format = self.values[va].format;
        let hull = self.fixed_hull(va);
        let scale = pow2(format.frac);
        let clamp16 = |x: f64| x.clamp(f64::from(i16::MIN), f64::from(i16::MAX)) as i32;
        let mut x0 = clamp16((hull.lo * scale).floor());
        let x_max = clamp16((hull.hi * scale).ceil());
        if function == TableFunction::Sqrt {
            if x_max < 0 {
                return Err(self.unsupported(node, format!("sqrt of a range below zero: {hull}")));
            }
            x0 = x0.max(0);
        }
        let key = (function, format, x0, x_max);
        let table = match self.table_memo.get(&key) {
            Some(&t) => t,
            None => {
                let table = tables::build(
                    function,
                    format,
                    x0,
                    x_max,
                    self.options.table_budget_lsb,
                    self.options.max_table_entries,
                    None,
                )
                .map_err(|reason| self.unsupported(node, reason))?;
                self.tables.push(table);
                let t = self.tables.len() - 1;
                self.table_memo.insert(key, t);
                t
            }
        };
        let out = self.tables[table].out_format;
        Ok(self.push(Op::Lookup { table, a: va }, out, node))
    }

    fn atan2(&mut self, node: NodeId, y: NodeId, x: NodeId) -> Result<ValueId, CompileError> {
        let vy = self.operand16(y)?;
        let vx = self.operand16(x)?;
        let frac = self.values[vy].format.frac.min(self.values[vx].format.frac);
        let ay = self.align(vy, Format::i16(frac), false)?;
        let ax = self.align(vx, Format::i16(frac), false)?;
        let key = (TableFunction::Atan, Format::i16(ATAN_FRAC), 0, 1 << 15);
        let table = match self.table_memo.get(&key) {
            Some(&t) => t,
            None => {
                let table = tables::atan_table(
                    self.options.table_budget_lsb,
                    self.options.max_table_entries,
                )
                .map_err(|reason| self.unsupported(node, reason))?;
                self.tables.push(table);
                let t = self.tables.len() - 1;
                self.table_memo.insert(key, t);
                t
            }
        };
        let (half_pi, pi, _) = tables::atan_constants();
        Ok(self.push(
            Op::Atan2 {
                table,
                y: ay,
                x: ax,
                half_pi,
                pi,
            },
            Format::i32(ATAN_FRAC),
            node,
        ))
    }
}

/// Lowers the whole program: input and state reads, every binding, every output in its
/// chosen format, and every state update.
pub(crate) fn lower(
    program: &Program,
    graph: &Graph,
    ranges: &Ranges,
    plan: &Plan,
    output_bits: &[Option<u32>],
    options: &CompileOptions,
) -> Result<LoweredProgram, CompileError> {
    let pieces = ranges.pieces();
    let mut lowerer = Lowerer {
        program,
        graph,
        ranges,
        options,
        values: Vec::new(),
        errors: vec![Vec::new(); pieces],
        forms: vec![Vec::new(); pieces],
        fixed: vec![Vec::new(); pieces],
        leaves: Leaves {
            inputs: vec![0.0; program.inputs.len()],
            states: vec![0.0; program.states.len()],
        },
        node_value: vec![None; graph.nodes.len()],
        align_memo: BTreeMap::new(),
        const_memo: BTreeMap::new(),
        tables: Vec::new(),
        table_memo: BTreeMap::new(),
    };
    for (node, kind) in graph.nodes.iter().enumerate() {
        match *kind {
            Node::Input(index) => {
                let (field, lo, hi) = plan.inputs[index];
                let format = input_value_format(&program.inputs[index].kind, field);
                let id = lowerer.push(Op::Input { index, lo, hi }, format, node);
                lowerer.node_value[node] = Some(id);
            }
            Node::State(index) => {
                let (format, lo, hi, _) = plan.states[index];
                let id = lowerer.push(Op::State { index, lo, hi }, format, node);
                lowerer.node_value[node] = Some(id);
            }
            _ => {}
        }
    }
    let mut bindings = Vec::new();
    for &root in &graph.bindings {
        bindings.push(Some(lowerer.lower(root)?));
    }
    let mut outputs = Vec::new();
    for (k, &root) in graph.outputs.iter().enumerate() {
        let v = lowerer.lower(root)?;
        let hull = lowerer.fixed_hull(v);
        let bits = match output_bits.get(k).copied().flatten() {
            Some(bits) => bits,
            None => match Format::finest_for(hull, 16, true) {
                Ok(format) if format.frac >= 0 => 16,
                _ => 32,
            },
        };
        let start = lowerer.finest(root, hull, bits)?;
        let id = lowerer.attempt(root, start, |s, frac| {
            let format = Format {
                signed: true,
                bits,
                frac,
            };
            s.align(v, format, false)
        })?;
        outputs.push(id);
    }
    let mut next_states = vec![None; program.states.len()];
    for (index, update) in graph.updates.iter().enumerate() {
        let Some((value, clamped)) = *update else {
            continue;
        };
        let (format, _, _, _) = plan.states[index];
        let vu = lowerer.lower(value)?;
        let aligned = lowerer.align(vu, format, true)?;
        let (lo, hi) = match graph.nodes[clamped] {
            Node::Clamp(_, lo, hi) => (lo, hi),
            _ => return Err(lowerer.unsupported(clamped, "malformed state update".into())),
        };
        let lo = lowerer.constant(lo, format, Rounding::Up);
        let hi = lowerer.constant(hi, format, Rounding::Down);
        let id = lowerer.push(Op::Clamp { x: aligned, lo, hi }, format, clamped);
        next_states[index] = Some(id);
    }
    Ok(LoweredProgram {
        values: lowerer.values,
        tables: lowerer.tables,
        outputs,
        next_states,
        bindings,
    })
}

/// Removes values that no output or state update uses, and tables no value uses.
pub(crate) fn eliminate_dead(lowered: &LoweredProgram) -> LoweredProgram {
    let count = lowered.values.len();
    let mut live = vec![false; count];
    for &v in lowered
        .outputs
        .iter()
        .chain(lowered.next_states.iter().flatten())
    {
        live[v] = true;
    }
    for id in (0..count).rev() {
        if live[id] {
            for operand in lowered.values[id].op.operands() {
                live[operand] = true;
            }
        }
    }
    let mut map = vec![usize::MAX; count];
    let mut values = Vec::new();
    let mut table_map = vec![usize::MAX; lowered.tables.len()];
    let mut tables = Vec::new();
    for (id, value) in lowered.values.iter().enumerate() {
        if !live[id] {
            continue;
        }
        let mut value = value.clone();
        value.op.remap(&map);
        match &mut value.op {
            Op::Lookup { table, .. } | Op::Atan2 { table, .. } => {
                if table_map[*table] == usize::MAX {
                    table_map[*table] = tables.len();
                    tables.push(lowered.tables[*table].clone());
                }
                *table = table_map[*table];
            }
            _ => {}
        }
        map[id] = values.len();
        values.push(value);
    }
    let remap = |v: ValueId| (map[v] != usize::MAX).then_some(map[v]);
    LoweredProgram {
        values,
        tables,
        outputs: lowered.outputs.iter().map(|&v| map[v]).collect(),
        next_states: lowered
            .next_states
            .iter()
            .map(|v| v.and_then(remap))
            .collect(),
        bindings: lowered.bindings.iter().map(|v| v.and_then(remap)).collect(),
    }
}

/// A first-order affine error form: the error of a value is `Σ_s c_s·ε_s` for some
/// `c_s ∈ terms[s]`, where symbols `0..S` are the (signed) state errors `δ_j` at the start
/// of the step (`|δ_j| ≤` the state's error bound) and symbol `S + v` is the local error
/// that value `v` introduced (`|ε| ≤ 1`: its rounding, its constant's quantization, its
/// input's quantization, the remainder of a nonlinear operation). Keeping signs and sharing
/// symbols lets `θ + (θ_acc − θ)·c` pass `(1 − c)` of `θ`'s error instead of `1 + c`.
#[derive(Clone, Debug, Default, PartialEq)]
pub(crate) struct Form {
    /// `(symbol, coefficient)`, sorted by symbol.
    pub terms: Vec<(usize, Interval)>,
}

impl Form {
    /// A single local error of magnitude `magnitude` on `symbol`.
    fn noise(symbol: usize, magnitude: f64) -> Form {
        let mut form = Form::default();
        form.push_noise(symbol, magnitude);
        form
    }

    /// Adds a local error on a symbol larger than every symbol present.
    fn push_noise(&mut self, symbol: usize, magnitude: f64) {
        if magnitude != 0.0 {
            self.terms.push((symbol, Interval::point(up(magnitude))));
        }
    }

    /// The magnitude bound given the state error bounds (symbols below `states.len()`).
    pub(crate) fn magnitude(&self, states: &[f64]) -> f64 {
        let mut sum = 0.0;
        for (symbol, c) in &self.terms {
            let weight = states.get(*symbol).copied().unwrap_or(1.0);
            if weight != 0.0 {
                sum += c.mag() * weight;
            }
        }
        up(sum)
    }

    fn map(&self, f: impl Fn(Interval) -> Interval) -> Form {
        Form {
            terms: self.terms.iter().map(|&(s, c)| (s, f(c))).collect(),
        }
    }

    /// `Σ_s f(a_s, b_s)` over the union of both forms' symbols (a missing term is 0).
    fn merge(a: &Form, b: &Form, f: impl Fn(Interval, Interval) -> Interval) -> Form {
        let zero = Interval::point(0.0);
        let mut terms = Vec::with_capacity(a.terms.len() + b.terms.len());
        let (mut i, mut j) = (0, 0);
        while i < a.terms.len() || j < b.terms.len() {
            let next_a = a.terms.get(i).map(|t| t.0);
            let next_b = b.terms.get(j).map(|t| t.0);
            match (next_a, next_b) {
                (Some(sa), Some(sb)) if sa == sb => {
                    terms.push((sa, f(a.terms[i].1, b.terms[j].1)));
                    i += 1;
                    j += 1;
                }
                (Some(sa), Some(sb)) if sa < sb => {
                    terms.push((sa, f(a.terms[i].1, zero)));
                    i += 1;
                }
                (Some(sa), None) => {
                    terms.push((sa, f(a.terms[i].1, zero)));
                    i += 1;
                }
                (_, Some(sb)) => {
                    terms.push((sb, f(zero, b.terms[j].1)));
                    j += 1;
                }
                (None, None) => break,
            }
        }
        terms.retain(|(_, c)| *c != zero);
        Form { terms }
    }
}

/// `[0, 1]·c`: the coefficient of a 1-Lipschitz monotone map (a clamp).
fn shrink(c: Interval) -> Interval {
    Interval {
        lo: c.lo.min(0.0),
        hi: c.hi.max(0.0),
    }
}

/// The error form of value `id` on one piece (see [`Form`]); `magnitudes` are the earlier
/// forms' magnitude bounds, and `leaves` the input and state error bounds. Where an
/// operation has no first-order rule (or the magnitude rule of [`value_error`] is tighter),
/// the value's whole error becomes its own local symbol.
#[allow(clippy::too_many_arguments)]
pub(crate) fn value_form(
    graph: &Graph,
    values: &[Value],
    tables: &[Table],
    ranges: &[Interval],
    forms: &[Form],
    magnitudes: &[f64],
    fixed_ranges: &[Interval],
    leaves: &Leaves,
    id: ValueId,
) -> Form {
    let states = leaves.states.len();
    let own = states + id;
    let value = &values[id];
    let r = |v: ValueId| ranges[values[v].node];
    let fixed = |v: ValueId| fixed_ranges[v];
    let rule = value_error(
        graph,
        values,
        tables,
        ranges,
        magnitudes,
        fixed_ranges,
        leaves,
        id,
    );
    let fallback = || Form::noise(own, rule);
    let mut form = match value.op {
        Op::State { index, .. } => Form {
            terms: vec![(index, Interval::point(1.0))],
        },
        Op::Input { .. } | Op::Const { .. } => fallback(),
        Op::Atan2 { table, y, x, .. } => {
            // Mean value form: atan2(ŷ, x̂) − atan2(y, x) = (ξx·Δy − ξy·Δx)/|ξ|² at a point
            // ξ of the widened box, valid where that box avoids the origin and the cut.
            let (jy, jx) = (fixed(y).hull(r(y)), fixed(x).hull(r(x)));
            let squared = jx.powi(2).and_then(|x2| jy.powi(2).map(|y2| x2 + y2));
            let partials = squared.ok().and_then(|rho2| {
                let dy = jx.div(rho2).ok()?;
                let dx = (-jy).div(rho2).ok()?;
                Some((dy, dx))
            });
            match (tables.get(table), partials) {
                (Some(table), Some((dy, dx)))
                    if !(jy.contains(0.0) && jx.lo <= 0.0) && dy.is_finite() && dx.is_finite() =>
                {
                    let (_, _, constant_error) = tables::atan_constants();
                    let internal = pow2(-16) + table.max_error + constant_error;
                    let mut form = Form::merge(&forms[y], &forms[x], |cy, cx| dy * cy + dx * cx);
                    form.push_noise(own, internal);
                    form
                }
                _ => fallback(),
            }
        }
        Op::Widen { a } | Op::ShiftLeft { a, .. } => forms[a].clone(),
        Op::Rescale { a } => {
            let factor = Interval::point(rescale_factor(values, id, a));
            forms[a].map(|c| c * factor)
        }
        Op::ShiftRight { a, bits } => {
            let mut form = forms[a].clone();
            if bits > 0 {
                form.push_noise(own, value.format.lsb() / 2.0);
            }
            form
        }
        Op::Neg { a } => forms[a].map(|c| -c),
        Op::Add { a, b } => Form::merge(&forms[a], &forms[b], |x, y| x + y),
        Op::Sub { a, b } => Form::merge(&forms[a], &forms[b], |x, y| x - y),
        Op::Abs { a } => {
            if r(a).lo >= 0.0 && fixed(a).lo >= 0.0 {
                forms[a].clone()
            } else if r(a).hi <= 0.0 && fixed(a).hi <= 0.0 {
                forms[a].map(|c| -c)
            } else {
                forms[a].map(|c| Interval::symmetric(c.mag()))
            }
        }
        Op::Mul { a, b } => {
            let (ra, rb) = (r(a), r(b));
            let mut form = Form::merge(&forms[a], &forms[b], |ca, cb| rb * ca + ra * cb);
            form.push_noise(own, magnitudes[a] * magnitudes[b]);
            form
        }
        Op::MulWide { a, b } => {
            let (ra, rb) = (r(a), r(b));
            let mut form = Form::merge(&forms[a], &forms[b], |ca, cb| rb * ca + ra * cb);
            form.push_noise(
                own,
                up(magnitudes[a] * magnitudes[b] + value.format.lsb() / 2.0),
            );
            form
        }
        Op::Div { n, d } => {
            let (rn, rd) = (r(n), r(d));
            let held = fixed(d).hull(rd);
            match (Interval::point(1.0).div(held), rn.div(rd * held)) {
                (Ok(inverse), Ok(ratio)) => {
                    let mut form =
                        Form::merge(&forms[n], &forms[d], |cn, cd| inverse * cn - ratio * cd);
                    form.push_noise(own, value.format.lsb() / 2.0);
                    form
                }
                _ => fallback(),
            }
        }
        Op::Min { a, b } | Op::Max { a, b } => {
            let is_min = matches!(value.op, Op::Min { .. });
            let below = |p: ValueId, q: ValueId| r(p).hi <= r(q).lo && fixed(p).hi <= fixed(q).lo;
            let dominant = match (is_min, below(a, b), below(b, a)) {
                (true, true, _) | (false, _, true) => Some(a),
                (true, _, true) | (false, true, _) => Some(b),
                _ => None,
            };
            let constant = |v: ValueId| matches!(values[v].op, Op::Const { .. });
            match dominant {
                Some(v) => forms[v].clone(),
                // min/max(x, k) − min/max(x̂, k̂) = λ·(x − x̂) + (at most |k − k̂|).
                None if constant(b) => {
                    let mut form = forms[a].map(shrink);
                    form.push_noise(own, magnitudes[b]);
                    form
                }
                None if constant(a) => {
                    let mut form = forms[b].map(shrink);
                    form.push_noise(own, magnitudes[a]);
                    form
                }
                None => fallback(),
            }
        }
        Op::Clamp { x, lo, hi } => {
            let constant = |v: ValueId| matches!(values[v].op, Op::Const { .. });
            let inside = r(x).lo >= r(lo).hi
                && fixed(x).lo >= fixed(lo).hi
                && r(x).hi <= r(hi).lo
                && fixed(x).hi <= fixed(hi).lo;
            if inside {
                forms[x].clone()
            } else if constant(lo) && constant(hi) {
                let mut form = forms[x].map(shrink);
                form.push_noise(own, magnitudes[lo].max(magnitudes[hi]));
                form
            } else {
                fallback()
            }
        }
        Op::Lookup { table, a } => match tables.get(table) {
            Some(table) => {
                let widened = fixed(a).hull(r(a));
                let j = widened.intersect(table.domain()).unwrap_or(widened);
                let slope = match table.function {
                    TableFunction::Sin => Some(j.cos()),
                    TableFunction::Cos => Some(-j.sin()),
                    TableFunction::Tan => j.tan().ok().map(|t| t * t + Interval::point(1.0)),
                    TableFunction::Sqrt | TableFunction::Atan => None,
                };
                match slope {
                    Some(slope) if slope.is_finite() => {
                        let mut form = forms[a].map(|c| slope * c);
                        form.push_noise(own, table.max_error);
                        form
                    }
                    _ => fallback(),
                }
            }
            None => fallback(),
        },
    };
    let magnitude = form.magnitude(&leaves.states);
    if !magnitude.is_finite() || magnitude > rule * 1.05 {
        // The magnitude rule (which includes the format cap) is materially tighter here;
        // otherwise the form is kept for the correlations it carries.
        form = fallback();
    }
    form
}

/// Per-piece error forms and magnitudes of every value under `leaves`.
pub(crate) fn propagate_forms(
    graph: &Graph,
    lowered: &LoweredProgram,
    ranges: &Ranges,
    leaves: &Leaves,
) -> Vec<(Vec<Form>, Vec<f64>)> {
    ranges
        .ranges
        .iter()
        .map(|piece| {
            let mut forms = Vec::with_capacity(lowered.values.len());
            let mut magnitudes = Vec::with_capacity(lowered.values.len());
            let mut fixed = Vec::with_capacity(lowered.values.len());
            for id in 0..lowered.values.len() {
                let form = value_form(
                    graph,
                    &lowered.values,
                    &lowered.tables,
                    piece,
                    &forms,
                    &magnitudes,
                    &fixed,
                    leaves,
                    id,
                );
                let magnitude = form.magnitude(&leaves.states);
                fixed.push(settle(
                    &lowered.values,
                    &lowered.tables,
                    piece,
                    &fixed,
                    magnitude,
                    id,
                ));
                magnitudes.push(magnitude);
                forms.push(form);
            }
            (forms, magnitudes)
        })
        .collect()
}
