//! The cell engine shared by the nonlinear checks: a grid of boxes, each bounded with
//! intervals, bisected when undecided, and finally probed at sample points in `f64`.
//!
//! A problem says, per box, whether it is irrelevant ([`Verdict::Skip`]), proven
//! ([`Verdict::Certified`]) or not yet decided ([`Verdict::Refine`]), and, per point,
//! whether the point violates the condition. An undecided box is first probed at its
//! centre (a violation ends the search early), then split in two along its widest
//! dimension (relative to the top-level cell) until the depth limit; a box still
//! undecided there is probed at its corners and, with no violation found, counted as
//! undecided. A run certifies its domain only with no undecided box, no violation and no
//! point outside the declared region.

use model_spec::flat::Registers;
use model_spec::interval::Interval;

use super::Counterexample;

/// Why a box could not be decided.
#[derive(Clone, Debug, PartialEq)]
pub(crate) enum Issue {
    /// The interval bound of the condition does not prove it.
    NotProven,
    /// The box's state intervals leave the declared region.
    Region,
    /// An interval evaluation failed (e.g. the input gain may vanish).
    Eval(String),
}

/// A problem's answer for one box.
#[derive(Clone, Debug, PartialEq)]
pub(crate) enum Verdict {
    /// No point of the box is in the set being certified.
    Skip,
    /// The condition holds on the whole box; `worst` feeds the margin (max over boxes).
    Certified { worst: f64 },
    /// Not decided on this box.
    Refine(Issue),
}

/// A problem's answer for one point.
#[derive(Clone, Debug, PartialEq)]
pub(crate) enum PointVerdict {
    /// Not in the set being certified.
    Irrelevant,
    /// The condition holds here.
    Fine,
    /// In the set, but outside the declared region.
    Leaves,
    /// A genuine violation.
    Violates(Counterexample),
    /// The point could not be evaluated.
    Error(String),
}

/// A condition checked on boxes and points of a `D`-dimensional domain.
pub(crate) trait Problem<const D: usize> {
    /// Registers for [`Problem::classify`], made once per run.
    fn scratch(&self) -> Registers<Interval>;
    /// Decides a box with interval bounds.
    fn classify(&self, cell: &[Interval; D], scratch: &mut Registers<Interval>) -> Verdict;
    /// Decides a point in `f64`.
    fn point(&self, x: &[f64; D]) -> PointVerdict;
}

/// Grid and refinement settings.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Settings {
    /// Top-level cells per (non-degenerate) axis.
    pub cells_per_axis: usize,
    /// The most bisections of one top-level cell along any path.
    pub max_depth: usize,
    /// The run stops after this many failures (violations, undecided boxes, points
    /// outside the region).
    pub stop_after: usize,
    /// The run stops after this many violations.
    pub stop_after_violations: usize,
    /// Counterexamples kept at most.
    pub max_counterexamples: usize,
}

/// What one run found.
#[derive(Clone, Debug, Default)]
pub(crate) struct Outcome {
    /// The condition holds on the whole domain.
    pub certified: bool,
    /// Boxes evaluated with intervals (top-level and refined).
    pub cells: usize,
    /// Boxes proven.
    pub proven: usize,
    /// Boxes left undecided at the depth limit.
    pub undecided: usize,
    /// Points in the set but outside the declared region.
    pub leaves: usize,
    /// Genuine violations found (up to the kept maximum).
    pub counterexamples: Vec<Counterexample>,
    /// Violations found in total.
    pub violations: usize,
    /// The largest `worst` over proven boxes (`-inf` if none).
    pub worst: f64,
    /// The first reason a box stayed undecided, for reports.
    pub first_issue: Option<String>,
    /// The search stopped early.
    pub stopped: bool,
}

impl Outcome {
    fn failures(&self) -> usize {
        self.undecided + self.leaves + self.violations
    }
}

fn describe(issue: &Issue) -> String {
    match issue {
        Issue::NotProven => "interval bounds do not prove the condition at the depth limit".into(),
        Issue::Region => "the cell's state intervals leave the declared region".into(),
        Issue::Eval(reason) => format!("interval evaluation failed: {reason}"),
    }
}

/// Runs `problem` on `domain` split into a grid and refined as needed.
pub(crate) fn run<const D: usize, P: Problem<D>>(
    problem: &P,
    domain: [Interval; D],
    settings: Settings,
) -> Outcome {
    let mut outcome = Outcome {
        worst: f64::NEG_INFINITY,
        ..Outcome::default()
    };
    let pieces: Vec<Vec<Interval>> = domain
        .iter()
        .map(|axis| {
            if axis.width() > 0.0 {
                axis.split(settings.cells_per_axis)
            } else {
                vec![*axis]
            }
        })
        .collect();
    let mut scales = [0.0; D];
    for (scale, axis) in scales.iter_mut().zip(&pieces) {
        *scale = axis.first().map_or(0.0, |piece| piece.width());
    }
    let total: usize = pieces.iter().map(Vec::len).product();
    let mut scratch = problem.scratch();
    let mut stack: Vec<([Interval; D], usize)> = Vec::new();
    for flat in 0..total {
        let mut cell = domain;
        let mut rest = flat;
        for (axis, slot) in pieces.iter().zip(cell.iter_mut()) {
            let count = axis.len().max(1);
            if let Some(piece) = axis.get(rest % count) {
                *slot = *piece;
            }
            rest /= count;
        }
        stack.push((cell, 0));
        while let Some((cell, depth)) = stack.pop() {
            outcome.cells += 1;
            match problem.classify(&cell, &mut scratch) {
                Verdict::Skip => {}
                Verdict::Certified { worst } => {
                    outcome.proven += 1;
                    outcome.worst = outcome.worst.max(worst);
                }
                Verdict::Refine(issue) => {
                    let centre = cell.map(Interval::mid);
                    if probe(problem, &centre, &mut outcome, settings) {
                        // A violation or a point outside the region: the box is decided.
                    } else if depth < settings.max_depth {
                        let (a, b) = split_widest(&cell, &scales);
                        stack.push((a, depth + 1));
                        stack.push((b, depth + 1));
                    } else {
                        let found = corners(&cell)
                            .iter()
                            .any(|corner| probe(problem, corner, &mut outcome, settings));
                        if !found {
                            outcome.undecided += 1;
                            if outcome.first_issue.is_none() {
                                outcome.first_issue = Some(describe(&issue));
                            }
                        }
                    }
                }
            }
            if outcome.failures() >= settings.stop_after
                || outcome.violations >= settings.stop_after_violations
            {
                outcome.stopped = true;
                return outcome;
            }
        }
    }
    outcome.certified = outcome.failures() == 0;
    outcome
}

/// Probes a point; returns whether it decided the box as failing.
fn probe<const D: usize, P: Problem<D>>(
    problem: &P,
    x: &[f64; D],
    outcome: &mut Outcome,
    settings: Settings,
) -> bool {
    match problem.point(x) {
        PointVerdict::Irrelevant | PointVerdict::Fine => false,
        PointVerdict::Leaves => {
            outcome.leaves += 1;
            if outcome.first_issue.is_none() {
                outcome.first_issue =
                    Some("a point of the set lies outside the declared region".into());
            }
            true
        }
        PointVerdict::Violates(counterexample) => {
            // Corners are shared between neighbouring boxes: count each point once.
            if !outcome.counterexamples.contains(&counterexample) {
                outcome.violations += 1;
                if outcome.counterexamples.len() < settings.max_counterexamples {
                    outcome.counterexamples.push(counterexample);
                }
            }
            true
        }
        PointVerdict::Error(reason) => {
            if outcome.first_issue.is_none() {
                outcome.first_issue = Some(format!("point evaluation failed: {reason}"));
            }
            false
        }
    }
}

/// Splits along the dimension widest relative to the top-level cell.
fn split_widest<const D: usize>(
    cell: &[Interval; D],
    scales: &[f64; D],
) -> ([Interval; D], [Interval; D]) {
    let mut best = 0;
    let mut best_ratio = f64::NEG_INFINITY;
    for (index, (axis, scale)) in cell.iter().zip(scales).enumerate() {
        let ratio = if *scale > 0.0 {
            axis.width() / scale
        } else {
            0.0
        };
        if ratio > best_ratio {
            best_ratio = ratio;
            best = index;
        }
    }
    let (mut a, mut b) = (*cell, *cell);
    if let (Some(axis), Some(slot_a), Some(slot_b)) =
        (cell.get(best), a.get_mut(best), b.get_mut(best))
    {
        let (lo, hi) = axis.bisect();
        *slot_a = lo;
        *slot_b = hi;
    }
    (a, b)
}

/// The `2^D` corners of a box.
fn corners<const D: usize>(cell: &[Interval; D]) -> Vec<[f64; D]> {
    let count = 1usize << D.min(16);
    (0..count)
        .map(|mask| {
            let mut point = [0.0; D];
            for (bit, (slot, axis)) in point.iter_mut().zip(cell).enumerate() {
                *slot = if mask >> bit & 1 == 1 {
                    axis.hi
                } else {
                    axis.lo
                };
            }
            point
        })
        .collect()
}
