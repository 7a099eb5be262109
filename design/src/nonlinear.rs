//! Nonlinear certificates on the full pitch model: a Lyapunov sublevel set for the
//! backstepping law and the reaching condition for the sliding-mode law, both under the
//! torque limit, proven with interval bounds on every cell of the region, so that "holds"
//! means holds on the whole certified region, not just at samples.
//!
//! **Plant.** `θ̈ = F(θ, θ̇, C)` is the spec's dynamics entry of the pitch rate, definitions
//! inlined and nominal parameters substituted ([`PitchPlant`]). It is split into
//! `f(θ, θ̇) = F|_{C=0}` and `g = ∂F/∂C`, and affinity in `C` is verified (symbolically and on
//! a grid) or the check reports an error. The laws act at the position equilibrium of the
//! inner pitch loop: `θref = θ̇ref = θ̈ref = 0`, the position torque `C_X = 0` and every
//! state other than `θ, θ̇` held at zero. The applied torque is `C = clamp(C_T, C_min,
//! C_max)` with the declared range of the input `C`.
//!
//! **Cells.** A grid of boxes, each bounded with sound outward-rounded intervals
//! ([`model_spec::interval`]); where the law's torque interval stays inside the limit the
//! exact unsaturated identity decides the box; otherwise each saturated branch that can
//! occur is bounded and must be strictly negative. Undecided boxes are bisected up to a
//! depth limit, then probed at sample points in `f64`: a probe that violates the condition
//! is a genuine [`Counterexample`] (re-evaluated on the spec's own expression of `θ̈`); a
//! box with none is "undecided" and blocks certification.
//!
//! - [`check_backstepping`]: the largest `c` (bisection) such that `V̇2 ≤ 0` on
//!   `Ω_c = {V2 ≤ c}` and `Ω_c` stays in the declared ranges. Cells live in `(e1, e2, z1)`
//!   on the bounding box of `Ω_c`; cells with `V2 > c` throughout are skipped, the others
//!   are bounded whole (sound, if conservative, for cells straddling the level set).
//!   `Ω_c ⊂` declared ranges is decided exactly by the support function of the ellipsoid,
//!   `max |θ| = √(2c)` and `max |θ̇| = √(2c·(k1² + 1 + c1))`, which gives the top of the
//!   search, `c_region`; above it a cell must also have its `(θ, θ̇)` intervals inside the
//!   ranges. `V̇2` is only negative semidefinite (zero on the `z1` axis): stability is
//!   asymptotic by LaSalle.
//! - [`check_sliding_mode`]: the largest scale `s ∈ (0, 1]` of the declared `(θ, θ̇)` box on
//!   which `S·Ṡ < 0` outside the boundary layer.
//!
//! After the search, levels just beyond the certified one are probed for genuine
//! counterexamples (the first failing level may fail only by undecided cells).
//!
//! Neither function panics: a spec it cannot handle (no pitch states, non-affine dynamics,
//! an evaluation error) gives a [`NonlinearCheck`] with `holds = false` and the reason.

mod backstepping;
mod plant;
mod search;
mod sliding;

use model_spec::Spec;
use model_spec::interval::Interval;
use model_spec::spec::{Backstepping, SlidingMode};
use serde::Serialize;

pub use backstepping::{BacksteppingPoint, backstepping_point};
pub use plant::PitchPlant;
pub use sliding::{SlidingPoint, sliding_point};

use search::{Outcome, Settings};

/// The result of one nonlinear check.
#[derive(Clone, Debug, Serialize)]
pub struct NonlinearCheck {
    /// Which check, e.g. `backstepping_lyapunov`.
    pub name: String,
    /// A non-trivial region is certified with no undecided cell in it.
    pub holds: bool,
    /// Backstepping: the certified decay factor `λ` with `V̇2 ≤ λ·(e1² + e2²)` on `Ω_c`
    /// (`−min(k1, k2)` when no certified cell can saturate). Sliding mode: the largest
    /// upper bound of `S·Ṡ` over the certified box outside the boundary layer. Negative is
    /// good; `0.0` when nothing is certified.
    pub margin: f64,
    /// A one-paragraph explanation, including the certified region and what limits it.
    pub detail: String,
    /// The certified region.
    pub certified_region: CertifiedRegion,
    /// Cells (top-level and bisected) bounded with intervals in the certifying run.
    pub cells_checked: usize,
    /// Genuine violations found just beyond the certified region (at the smallest failing
    /// `c` or `s` of the search), each re-evaluated in `f64`.
    pub counterexamples: Vec<Counterexample>,
}

/// What a check certified.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum CertifiedRegion {
    /// Nothing (an error, or no controller).
    None,
    /// The backstepping sublevel set `Ω_c = {c1/2·z1² + e1²/2 + e2²/2 ≤ c}`.
    SublevelSet {
        /// The level `c`.
        c: f64,
        /// The largest initial pitch angle at zero rate and zero integral inside `Ω_c`,
        /// `√(2c/(1 + k1²))`, rad.
        theta0_max: f64,
        /// The level at which `Ω_c` leaves the declared state ranges.
        c_region: f64,
    },
    /// The sliding-mode box `s × declared (θ, θ̇) ranges`.
    Box {
        /// The scale `s ∈ (0, 1]`.
        scale: f64,
        /// The certified pitch-angle range, rad.
        theta: [f64; 2],
        /// The certified pitch-rate range, rad/s.
        theta_dot: [f64; 2],
        /// The scale below which the box lies inside the boundary layer (the condition is
        /// then vacuous).
        layer_scale: f64,
    },
}

/// A state at which the checked condition fails, evaluated in `f64`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Counterexample {
    /// The state: `theta`, `theta_dot`, and for backstepping `z1`.
    pub point: Vec<(String, f64)>,
    /// The value of `V̇2` (backstepping) or `S·Ṡ` (sliding mode) there, `≥ 0`.
    pub value: f64,
}

/// Interval helpers the checks share.
pub(crate) trait OutwardExt {
    /// `x²`, tight around zero.
    fn sq(self) -> Interval;
    /// `{max(x, 0)}`.
    fn nonnegative(self) -> Interval;
    /// `{min(x, 0)}`.
    fn nonpositive(self) -> Interval;
}

impl OutwardExt for Interval {
    fn sq(self) -> Interval {
        self.powi(2).unwrap_or(Interval {
            lo: 0.0,
            hi: f64::INFINITY,
        })
    }

    fn nonnegative(self) -> Interval {
        Interval {
            lo: self.lo.max(0.0),
            hi: self.hi.max(0.0),
        }
    }

    fn nonpositive(self) -> Interval {
        Interval {
            lo: self.lo.min(0.0),
            hi: self.hi.min(0.0),
        }
    }
}

/// Name of the backstepping check.
pub const BACKSTEPPING_CHECK: &str = "backstepping_lyapunov";
/// Name of the sliding-mode check.
pub const SLIDING_MODE_CHECK: &str = "sliding_mode_reaching";

/// Grid of the backstepping check: top-level cells per axis of `(e1, e2, z1)`.
const BS_CELLS_PER_AXIS: usize = 8;
/// Bisection depth limit of the backstepping check.
const BS_MAX_DEPTH: usize = 15;
/// Grid of the sliding-mode check: top-level cells per axis of `(θ, θ̇)`.
const SM_CELLS_PER_AXIS: usize = 16;
/// Bisection depth limit of the sliding-mode check.
const SM_MAX_DEPTH: usize = 12;
/// Bisection depth limit of the counterexample hunt (violations are found by the centre
/// probes long before this).
const HUNT_MAX_DEPTH: usize = 9;
/// The search on `c` or `s` stops when the bracket is this small relative to its upper end.
const SEARCH_TOLERANCE: f64 = 1e-3;
/// The search on `c` or `s` takes at most this many bisection steps.
const SEARCH_STEPS: usize = 40;
/// Counterexamples reported at most.
const MAX_COUNTEREXAMPLES: usize = 8;

fn failed(name: &str, detail: String) -> NonlinearCheck {
    NonlinearCheck {
        name: name.to_string(),
        holds: false,
        margin: 0.0,
        detail,
        certified_region: CertifiedRegion::None,
        cells_checked: 0,
        counterexamples: Vec::new(),
    }
}

/// Settings of a certifying run (it stops at the first failure).
fn certify_settings(cells_per_axis: usize, max_depth: usize) -> Settings {
    Settings {
        cells_per_axis,
        max_depth,
        stop_after: 1,
        stop_after_violations: 1,
        max_counterexamples: MAX_COUNTEREXAMPLES,
    }
}

/// Settings of a run hunting counterexamples (it stops once it has enough of them).
fn hunt_settings(cells_per_axis: usize, max_depth: usize) -> Settings {
    Settings {
        cells_per_axis,
        max_depth,
        stop_after: usize::MAX,
        stop_after_violations: MAX_COUNTEREXAMPLES,
        max_counterexamples: MAX_COUNTEREXAMPLES,
    }
}

/// Looks for genuine counterexamples just beyond a failing parameter: at `failing`, then
/// at levels growing by 2 %, 4 %, 8 %, ... up to `top`. Returns the first level with
/// counterexamples and its run, or the run at `failing` if none has any.
fn hunt(failing: f64, top: f64, run: &dyn Fn(f64) -> Outcome) -> (f64, Outcome) {
    let first = run(failing);
    if first.violations > 0 {
        return (failing, first);
    }
    let mut step = 0.02;
    let mut level = failing;
    while level < top {
        level = (failing * (1.0 + step)).min(top);
        step *= 2.0;
        let outcome = run(level);
        if outcome.violations > 0 {
            return (level, outcome);
        }
    }
    (failing, first)
}

/// A bisection search for the largest parameter in `(lo, hi]` that `certify` accepts,
/// assuming `lo` is (trivially) accepted. Returns the accepted parameter with its run,
/// the smallest rejected parameter with its run, and the runs' total cell count.
struct Search {
    accepted: Option<(f64, Outcome)>,
    rejected: Option<(f64, Outcome)>,
    total_cells: usize,
    runs: usize,
}

fn bisect_parameter(lo: f64, hi: f64, certify: &dyn Fn(f64) -> Outcome) -> Search {
    let mut search = Search {
        accepted: None,
        rejected: None,
        total_cells: 0,
        runs: 0,
    };
    let record = |search: &mut Search, value: f64| -> bool {
        let outcome = certify(value);
        search.total_cells += outcome.cells;
        search.runs += 1;
        let ok = outcome.certified;
        if ok {
            search.accepted = Some((value, outcome));
        } else {
            search.rejected = Some((value, outcome));
        }
        ok
    };
    if record(&mut search, hi) {
        return search;
    }
    let (mut lo, mut hi) = (lo, hi);
    for _ in 0..SEARCH_STEPS {
        // Relative to the bracket: with nothing accepted yet (lo = 0) keep halving.
        if lo > 0.0 && hi - lo <= SEARCH_TOLERANCE * hi {
            break;
        }
        let mid = lo + (hi - lo) / 2.0;
        if record(&mut search, mid) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    search
}

fn describe_failure(outcome: &Outcome) -> String {
    if !outcome.counterexamples.is_empty() || outcome.violations > 0 {
        format!(
            "{} genuine counterexample(s)",
            outcome.violations.max(outcome.counterexamples.len())
        )
    } else if outcome.leaves > 0 {
        "it leaves the declared region".to_string()
    } else {
        format!(
            "{} undecided cell(s){}",
            outcome.undecided,
            outcome
                .first_issue
                .as_ref()
                .map(|issue| format!(" ({issue})"))
                .unwrap_or_default()
        )
    }
}

/// What fails beyond the certified parameter: the smallest failing value tried and, if the
/// hunt found any, the first level with genuine counterexamples.
fn beyond_description(
    symbol: &str,
    value_name: &str,
    rejected: Option<&(f64, Outcome)>,
    hunted: &(f64, Outcome),
    top: f64,
) -> String {
    let mut text = match rejected {
        Some((value, outcome)) => format!(
            " The smallest failing {symbol} tried, {symbol} = {}, fails: {}.",
            fmt_num(*value),
            describe_failure(outcome)
        ),
        None => String::new(),
    };
    let (level, found) = hunted;
    match found.counterexamples.first() {
        Some(example) => {
            let at: Vec<String> = example
                .point
                .iter()
                .map(|(name, value)| format!("{name} = {}", fmt_num(*value)))
                .collect();
            text += &format!(
                " Genuine counterexamples at {symbol} = {} ({} kept), e.g. {value_name} = {} ≥ 0 at {}.",
                fmt_num(*level),
                found.counterexamples.len(),
                fmt_num(example.value),
                at.join(", ")
            );
        }
        None => {
            text += &format!(
                " No genuine counterexample was found up to {symbol} = {}.",
                fmt_num(top)
            );
        }
    }
    text
}

fn fmt_num(x: f64) -> String {
    if x == 0.0 {
        "0".to_string()
    } else if x.abs() >= 1e-3 && x.abs() < 1e4 {
        format!("{x:.4}")
    } else {
        format!("{x:.3e}")
    }
}

/// Why no pitch law can be certified, if the torque does not act on the pitch at upright
/// (g(0, 0) = ∂θ̈/∂C = 0, or not finite). Checked before the interval searches: with g = 0
/// they would refine every cell to the depth limit at every level tried (a spec whose
/// torque enters no dynamics took 54 s there).
fn inert_torque(plant: &PitchPlant) -> Option<String> {
    match plant.input_gain(0.0, 0.0) {
        Ok(g) if g != 0.0 && g.is_finite() => None,
        Ok(g) => Some(format!(
            "The input gain g = ∂θ̈/∂C is {g} at upright: the torque does not act on the pitch there, so no law can be certified."
        )),
        Err(reason) => Some(format!(
            "The input gain g = ∂θ̈/∂C cannot be evaluated at upright: {reason}."
        )),
    }
}

/// Certifies the backstepping law on the full nonlinear model under the torque limit: the
/// largest sublevel set `Ω_c` of `V2 = c1/2·z1² + e1²/2 + e2²/2` inside the declared
/// `(θ, θ̇)` ranges on which `V̇2 ≤ 0` (LaSalle then gives asymptotic stability), and the
/// largest initial pitch at zero rate and integral inside it.
///
/// `None` if the spec has no backstepping controller.
pub fn check_backstepping(spec: &Spec) -> Option<NonlinearCheck> {
    let gains = spec.controllers.backstepping.clone()?;
    Some(match PitchPlant::from_spec(spec) {
        Ok(plant) => check_backstepping_on(&plant, &gains),
        Err(reason) => failed(
            BACKSTEPPING_CHECK,
            format!("Backstepping check not run: {reason}."),
        ),
    })
}

/// [`check_backstepping`] on an extracted plant (e.g. with another torque limit).
pub fn check_backstepping_on(plant: &PitchPlant, gains: &Backstepping) -> NonlinearCheck {
    let name = BACKSTEPPING_CHECK;
    let Backstepping { k1, k2, c1, .. } = *gains;
    if !(k1.is_finite() && k2.is_finite() && c1.is_finite() && c1 >= 0.0) {
        return failed(
            name,
            format!(
                "Backstepping gains k1 = {k1}, k2 = {k2}, c1 = {c1} are not usable (need finite gains, c1 ≥ 0)."
            ),
        );
    }
    if let Some(reason) = inert_torque(plant) {
        return failed(name, reason);
    }
    let c_region = backstepping::region_limit(plant, gains);
    if c_region <= 0.0 || !c_region.is_finite() {
        return failed(name, "The declared pitch ranges do not contain the upright equilibrium in their interior; no sublevel set fits.".into());
    }
    let run_level = |c: f64, settings: Settings| -> Outcome {
        let problem = backstepping::SublevelProblem {
            plant,
            gains: gains.clone(),
            c,
            check_region: true,
            inside_analytically: c <= c_region,
        };
        let radius = (2.0 * c).sqrt() * (1.0 + 1e-12);
        let z_radius = if c1 > 0.0 {
            (2.0 * c / c1).sqrt() * (1.0 + 1e-12)
        } else {
            0.0
        };
        let domain = [
            Interval::symmetric(radius),
            Interval::symmetric(radius),
            Interval::symmetric(z_radius),
        ];
        search::run(&problem, domain, settings)
    };
    let certify = |c: f64| run_level(c, certify_settings(BS_CELLS_PER_AXIS, BS_MAX_DEPTH));
    let search = bisect_parameter(0.0, c_region, &certify);
    // Genuine counterexamples just beyond the certified level, if any are found.
    let beyond = search.rejected.as_ref().map(|(c, _)| {
        hunt(*c, c_region, &|level| {
            run_level(level, hunt_settings(BS_CELLS_PER_AXIS, HUNT_MAX_DEPTH))
        })
    });
    let [c_min, c_max] = plant.torque_range();
    let head = format!(
        "Backstepping (k1 = {k1}, k2 = {k2}, c1 = {c1}) on the full nonlinear pitch model θ̈ = f(θ, θ̇) + g(θ, θ̇)·C ({}), with θref = θ̇ref = θ̈ref = 0 and C_X = 0 (the inner pitch loop at the position equilibrium), C = clamp(C_T, {c_min}, {c_max}) N·m.",
        plant.affinity()
    );
    let beyond_text = match &beyond {
        Some(hunted) => beyond_description("c", "V̇2", search.rejected.as_ref(), hunted, c_region),
        None => format!(
            " Beyond c = {} the sublevel set leaves the declared ranges θ ∈ [{}, {}], θ̇ ∈ [{}, {}].",
            fmt_num(c_region),
            plant.theta_range()[0],
            plant.theta_range()[1],
            plant.rate_range()[0],
            plant.rate_range()[1]
        ),
    };
    let counterexamples = beyond
        .map(|(_, outcome)| outcome.counterexamples)
        .unwrap_or_default();
    match search.accepted {
        Some((c, outcome)) => {
            let theta0 = (2.0 * c / (1.0 + k1 * k1)).sqrt() * (1.0 - 1e-12);
            let margin = if outcome.worst.is_finite() {
                outcome.worst
            } else {
                -(k1.min(k2))
            };
            NonlinearCheck {
                name: name.to_string(),
                holds: c > 0.0,
                margin,
                detail: format!(
                    "{head} Certified: V2 = c1/2·z1² + e1²/2 + e2²/2 satisfies V̇2 ≤ {}·(e1² + e2²) ≤ 0 on all of Ω_c = {{V2 ≤ {}}} ({} of the level c_region = {} at which Ω_c leaves the declared ranges), proven with interval bounds on {} cells ({} proven, 0 undecided; {} run(s), {} cells in the whole search). V̇2 is only negative semidefinite in (z1, e1, e2): it vanishes on the z1 axis, so asymptotic stability follows by LaSalle (on e1 = e2 = 0, θ ≡ 0 forces θ̇ = c1·z1 = 0). Largest certified initial pitch at zero rate and zero integral: θ0 = {} rad = {:.3}°.{beyond_text}",
                    fmt_num(margin),
                    fmt_num(c),
                    if c >= c_region {
                        "all".to_string()
                    } else {
                        format!("{:.1} %", 100.0 * c / c_region)
                    },
                    fmt_num(c_region),
                    outcome.cells,
                    outcome.proven,
                    search.runs,
                    search.total_cells,
                    fmt_num(theta0),
                    theta0.to_degrees(),
                ),
                certified_region: CertifiedRegion::SublevelSet {
                    c,
                    theta0_max: theta0,
                    c_region,
                },
                cells_checked: outcome.cells,
                counterexamples,
            }
        }
        None => NonlinearCheck {
            name: name.to_string(),
            holds: false,
            margin: 0.0,
            detail: format!(
                "{head} No sublevel set of V2 is certified: every level tried down to c = {} fails.{beyond_text}",
                fmt_num(search.rejected.as_ref().map_or(0.0, |(c, _)| *c))
            ),
            certified_region: CertifiedRegion::SublevelSet {
                c: 0.0,
                theta0_max: 0.0,
                c_region,
            },
            cells_checked: search.rejected.as_ref().map_or(0, |(_, o)| o.cells),
            counterexamples,
        },
    }
}

/// Certifies the sliding-mode reaching condition `S·Ṡ < 0` outside the boundary layer
/// `|S| ≤ sat_limit`, on the full nonlinear model under the torque limit: the largest scale
/// `s ∈ (0, 1]` of the declared `(θ, θ̇)` box on which it holds.
///
/// `None` if the spec has no sliding-mode controller.
pub fn check_sliding_mode(spec: &Spec) -> Option<NonlinearCheck> {
    let gains = spec.controllers.sliding_mode.clone()?;
    Some(match PitchPlant::from_spec(spec) {
        Ok(plant) => check_sliding_mode_on(&plant, &gains),
        Err(reason) => failed(
            SLIDING_MODE_CHECK,
            format!("Sliding-mode check not run: {reason}."),
        ),
    })
}

/// [`check_sliding_mode`] on an extracted plant (e.g. with another torque limit).
pub fn check_sliding_mode_on(plant: &PitchPlant, gains: &SlidingMode) -> NonlinearCheck {
    let name = SLIDING_MODE_CHECK;
    let SlidingMode { tau, k, sat_limit } = *gains;
    if !(tau.is_finite() && tau > 0.0 && k.is_finite() && sat_limit.is_finite() && sat_limit > 0.0)
    {
        return failed(
            name,
            format!(
                "Sliding-mode gains tau = {tau}, k = {k}, sat_limit = {sat_limit} are not usable (need tau > 0, sat_limit > 0)."
            ),
        );
    }
    if let Some(reason) = inert_torque(plant) {
        return failed(name, reason);
    }
    let layer = sliding::layer_scale(plant, gains);
    let [t_lo, t_hi] = plant.theta_range();
    let [r_lo, r_hi] = plant.rate_range();
    let boxed = |s: f64| ([s * t_lo, s * t_hi], [s * r_lo, s * r_hi]);
    let [c_min, c_max] = plant.torque_range();
    let head = format!(
        "Sliding mode (tau = {tau}, k = {k}, sat_limit = {sat_limit}) on the full nonlinear pitch model θ̈ = f(θ, θ̇) + g(θ, θ̇)·C ({}), with θref = 0 and C_X = 0 (the inner pitch loop at the position equilibrium), C = clamp(C_T, {c_min}, {c_max}) N·m; S = τ·ė + e with e = −θ.",
        plant.affinity()
    );
    if layer >= 1.0 {
        return NonlinearCheck {
            certified_region: CertifiedRegion::Box {
                scale: 1.0,
                theta: [t_lo, t_hi],
                theta_dot: [r_lo, r_hi],
                layer_scale: layer,
            },
            ..failed(
                name,
                format!(
                    "{head} The whole declared box lies inside the boundary layer |S| ≤ {sat_limit}: the reaching condition is vacuous there, so nothing non-trivial is certified."
                ),
            )
        };
    }
    let problem = sliding::ReachingProblem {
        plant,
        gains: gains.clone(),
    };
    let run_scale = |s: f64, settings: Settings| -> Outcome {
        let (theta, rate) = boxed(s);
        let domain = [
            Interval {
                lo: theta[0],
                hi: theta[1],
            },
            Interval {
                lo: rate[0],
                hi: rate[1],
            },
        ];
        search::run(&problem, domain, settings)
    };
    let search = bisect_parameter(layer, 1.0, &|s| {
        run_scale(s, certify_settings(SM_CELLS_PER_AXIS, SM_MAX_DEPTH))
    });
    let beyond = search.rejected.as_ref().map(|(s, _)| {
        hunt(*s, 1.0, &|scale| {
            run_scale(scale, hunt_settings(SM_CELLS_PER_AXIS, HUNT_MAX_DEPTH))
        })
    });
    let beyond_text = match &beyond {
        Some(hunted) => beyond_description("s", "S·Ṡ", search.rejected.as_ref(), hunted, 1.0),
        None => " The whole declared box is certified.".to_string(),
    };
    let counterexamples = beyond
        .map(|(_, outcome)| outcome.counterexamples)
        .unwrap_or_default();
    match search.accepted {
        Some((s, outcome)) if s > layer => {
            let (theta, rate) = boxed(s);
            let margin = if outcome.worst.is_finite() {
                outcome.worst
            } else {
                0.0
            };
            NonlinearCheck {
                name: name.to_string(),
                holds: true,
                margin,
                detail: format!(
                    "{head} Certified: S·Ṡ ≤ {} < 0 at every point of the box θ ∈ [{}, {}] rad, θ̇ ∈ [{}, {}] rad/s (scale s = {} of the declared ranges) outside the boundary layer |S| ≤ {sat_limit}, so S reaches the layer from everywhere in the box; proven with interval bounds on {} cells ({} proven, 0 undecided; {} run(s), {} cells in the whole search). Below s = {} the box lies inside the layer, where sat is linear and the unsaturated law gives Ṡ = −k·S; the layer itself is not part of this certificate.{beyond_text}",
                    fmt_num(margin),
                    fmt_num(theta[0]),
                    fmt_num(theta[1]),
                    fmt_num(rate[0]),
                    fmt_num(rate[1]),
                    fmt_num(s),
                    outcome.cells,
                    outcome.proven,
                    search.runs,
                    search.total_cells,
                    fmt_num(layer),
                ),
                certified_region: CertifiedRegion::Box {
                    scale: s,
                    theta,
                    theta_dot: rate,
                    layer_scale: layer,
                },
                cells_checked: outcome.cells,
                counterexamples,
            }
        }
        _ => NonlinearCheck {
            name: name.to_string(),
            holds: false,
            margin: 0.0,
            detail: format!(
                "{head} No box reaching outside the boundary layer is certified (the condition is vacuous below s = {}).{beyond_text}",
                fmt_num(layer)
            ),
            certified_region: CertifiedRegion::Box {
                scale: layer,
                theta: boxed(layer).0,
                theta_dot: boxed(layer).1,
                layer_scale: layer,
            },
            cells_checked: search.rejected.as_ref().map_or(0, |(_, o)| o.cells),
            counterexamples,
        },
    }
}
