//! Range analysis: sound interval ranges of every node over pieces of the analysis box.
//!
//! The box has one dimension per input and per state. It is cut into the Cartesian
//! product of the program's `splits`; a piece on which some node has no finite enclosure
//! (a divisor interval containing zero, `tan` near a pole, `sqrt` below zero) is bisected
//! along its relatively widest dimension, up to [`super::CompileOptions::refine_depth`]
//! times. Every later bound is computed per piece and the worst piece is reported.

use model_spec::interval::{Interval, IntervalError};

use super::graph::{Graph, Node, NodeId};
use super::{CompileError, CompileOptions};
use crate::program::Program;

/// The pieces and the ranges of every node on each.
#[derive(Clone, Debug)]
pub(crate) struct Ranges {
    /// `ranges[piece][node]`.
    pub ranges: Vec<Vec<Interval>>,
}

impl Ranges {
    /// The hull over all pieces of a node's range.
    pub(crate) fn hull(&self, node: NodeId) -> Interval {
        let mut pieces = self.ranges.iter().map(|piece| piece[node]);
        let first = pieces.next().unwrap_or(Interval::point(0.0));
        pieces.fold(first, Interval::hull)
    }

    /// The number of pieces.
    pub(crate) fn pieces(&self) -> usize {
        self.ranges.len()
    }
}

/// Evaluates every node on one piece; on failure returns the failing node.
fn evaluate(
    graph: &Graph,
    piece: &[Interval],
    inputs: usize,
) -> Result<Vec<Interval>, (NodeId, IntervalError)> {
    let mut out: Vec<Interval> = Vec::with_capacity(graph.nodes.len());
    for (id, node) in graph.nodes.iter().enumerate() {
        let r = |i: NodeId| out[i];
        let fail = |e| (id, e);
        let value = match *node {
            Node::Input(i) => piece[i],
            Node::State(j) => piece[inputs + j],
            Node::Const { value, radius, .. } => {
                if radius == 0.0 {
                    Interval::point(value)
                } else {
                    Interval {
                        lo: (value - radius).next_down(),
                        hi: (value + radius).next_up(),
                    }
                }
            }
            Node::Neg(a) => -r(a),
            Node::Add(a, b) => r(a) + r(b),
            Node::Sub(a, b) => r(a) - r(b),
            Node::Mul(a, b) => r(a) * r(b),
            Node::Div(a, b) => r(a).div(r(b)).map_err(fail)?,
            Node::Pow(a, n) => r(a).powi(n as i32).map_err(fail)?,
            Node::Abs(a) => r(a).abs(),
            Node::Min(a, b) => r(a).min(r(b)),
            Node::Max(a, b) => r(a).max(r(b)),
            Node::Clamp(a, b, c) => r(a).clamp(r(b), r(c)),
            Node::Sin(a) => r(a).sin(),
            Node::Cos(a) => r(a).cos(),
            Node::Tan(a) => r(a).tan().map_err(fail)?,
            Node::Sqrt(a) => r(a).sqrt().map_err(fail)?,
            Node::Atan2(a, b) => r(a).atan2(r(b)).map_err(fail)?,
        };
        out.push(value);
    }
    Ok(out)
}

/// Cuts the box along the program's splits, evaluates every piece and refines pieces that
/// fail.
pub(crate) fn analyze(
    program: &Program,
    graph: &Graph,
    full_box: &[Interval],
    options: &CompileOptions,
) -> Result<Ranges, CompileError> {
    let inputs = program.inputs.len();
    let names: Vec<&str> = program
        .inputs
        .iter()
        .map(|i| i.name.as_str())
        .chain(program.states.iter().map(|s| s.name.as_str()))
        .collect();
    let mut counts = vec![1usize; full_box.len()];
    for (name, count) in &program.splits {
        let Some(dim) = names.iter().position(|n| n == name) else {
            return Err(CompileError::InvalidProgram {
                program: program.name.clone(),
                reason: format!("split along unknown input or state '{name}'"),
            });
        };
        counts[dim] = counts[dim].saturating_mul((*count).max(1));
    }
    let total = counts
        .iter()
        .try_fold(1usize, |acc, &c| acc.checked_mul(c))
        .filter(|&t| t <= options.max_pieces)
        .ok_or_else(|| CompileError::TooManyPieces {
            program: program.name.clone(),
            limit: options.max_pieces,
        })?;
    let per_dim: Vec<Vec<Interval>> = full_box
        .iter()
        .zip(&counts)
        .map(|(range, &count)| range.split(count))
        .collect();
    // Pieces in lexicographic order of their per-dimension indices (deterministic).
    let mut work: Vec<(Vec<Interval>, u32)> = Vec::with_capacity(total);
    for mut flat in 0..total {
        let mut piece = Vec::with_capacity(full_box.len());
        for dim in per_dim.iter().rev() {
            let len = dim.len().max(1);
            piece.push(dim[flat % len]);
            flat /= len;
        }
        piece.reverse();
        work.push((piece, 0));
    }
    let mut ranges = Vec::with_capacity(work.len());
    let mut index = 0;
    while index < work.len() {
        let (piece, depth) = work[index].clone();
        index += 1;
        match evaluate(graph, &piece, inputs) {
            Ok(values) => ranges.push(values),
            Err((node, error)) => {
                let can_split = depth < options.refine_depth
                    && work.len() - index + ranges.len() < options.max_pieces;
                if !can_split {
                    return Err(node_error(program, graph, node, error));
                }
                let dim = widest_dimension(&piece, full_box);
                let (left, right) = piece[dim].bisect();
                let mut a = piece.clone();
                a[dim] = left;
                let mut b = piece;
                b[dim] = right;
                work.push((a, depth + 1));
                work.push((b, depth + 1));
            }
        }
    }
    Ok(Ranges { ranges })
}

fn widest_dimension(piece: &[Interval], full_box: &[Interval]) -> usize {
    let mut best = 0;
    let mut best_ratio = -1.0;
    for (dim, (range, whole)) in piece.iter().zip(full_box).enumerate() {
        let whole_width = whole.width();
        let ratio = if whole_width > 0.0 {
            range.width() / whole_width
        } else {
            0.0
        };
        if ratio > best_ratio {
            best_ratio = ratio;
            best = dim;
        }
    }
    best
}

fn node_error(
    program: &Program,
    graph: &Graph,
    node: NodeId,
    error: IntervalError,
) -> CompileError {
    let origin = &graph.origins[node];
    match error {
        IntervalError::DivisionByZero { divisor } => CompileError::DivisorMayContainZero {
            program: program.name.clone(),
            item: origin.item.clone(),
            expr: match graph.nodes[node] {
                Node::Div(_, d) => graph.origins[d].expr.clone(),
                _ => origin.expr.clone(),
            },
            range: divisor,
        },
        other => CompileError::Unsupported {
            program: program.name.clone(),
            item: origin.item.clone(),
            expr: origin.expr.clone(),
            reason: other.to_string(),
        },
    }
}
