//! The whole verification suite: back-to-back runs of the float reference and a firmware,
//! the paper's claims, and Monte Carlo robustness, judged into one pass/fail.
//!
//! - **Back-to-back.** Every controller the firmware has × every spec scenario, once with
//!   the float reference and once with the firmware, on the same plant with the same sensor
//!   seed. Each side is judged on the scenario's criteria and on the spec's operating
//!   region (the state ranges the firmware's formats are sized for: a run outside them
//!   tests nothing the firmware promises); the pair on `max|Δθ| ≤ max_theta_deviation`
//!   over runs of equal length.
//! - **Paper claims** ([`crate::report::paper_claims`] on the float reference over
//!   [`CLAIM_SEEDS`] seeds). The paper's performance claims are reported as findings; the
//!   erratum-1 demonstration (the printed position loop does not hold position while the
//!   additive one does, on bias-free sensors) is a check, since the suite exists to show it.
//!   They are made on the paper's scenarios ([`CLAIM_SCENARIOS`]); a spec of another robot
//!   that does not declare all of them has no claims to check. The experimental claim of
//!   Fig. 13–14 (the standing pitch of PID and backstepping) is made on the firmware with
//!   the suite's sensors ([`standing_claim`]), since it is about the robot that ran.
//! - **Monte Carlo** ([`crate::monte_carlo`]): the firmware must be as robust as its
//!   reference.
//!
//! Runs are independent and run in parallel (rayon); `progress` is called once per
//! finished run, from any thread.

use design::DesignReport;
use model_spec::Spec;
use model_spec::spec::{PositionCombine, Scenario};
use rayon::prelude::*;

use crate::VerifyError;
use crate::controller::Controller;
use crate::fixed::{Firmware, FixedController};
use crate::float::ControllerKind;
use crate::metrics::{Comparison, Metrics, compare, judge, metrics};
use crate::monte_carlo::{self, MonteCarlo};
use crate::plant::Plant;
use crate::report::{ControllerSetup, paper_claims, run_case};
use crate::runner::{Run, RunOptions, TimeSeries, run_scenario};

/// The seeds the paper's claims are medians over.
pub const CLAIM_SEEDS: u64 = 8;

/// How the suite runs.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct SuiteOptions {
    /// The simulation options of every run.
    pub run: RunOptions,
    /// The sensor seed of the back-to-back runs.
    pub seed: u64,
    /// Monte Carlo draws (0: none).
    pub monte_carlo: usize,
    /// The base seed of the Monte Carlo draws.
    pub monte_carlo_seed: u64,
}

impl Default for SuiteOptions {
    /// Noisy biased sensors, seed 1, 1000 Monte Carlo draws from base seed 2011.
    fn default() -> SuiteOptions {
        SuiteOptions {
            run: RunOptions::default(),
            seed: 1,
            monte_carlo: 1000,
            monte_carlo_seed: 2011,
        }
    }
}

/// The fixed-vs-float deviation of one pair of runs, in report units.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Deviation {
    /// max |Δθ|, degrees.
    pub theta_deg: f64,
    /// max |Δx|, m.
    pub x_m: f64,
    /// max |ΔCL|, |ΔCR|, N·m.
    pub torque_nm: f64,
    /// Samples compared.
    pub samples: usize,
    /// Whether both runs have the same length.
    pub same_length: bool,
}

impl From<Comparison> for Deviation {
    fn from(c: Comparison) -> Deviation {
        Deviation {
            theta_deg: c.max_dtheta.to_degrees(),
            x_m: c.max_dx,
            torque_nm: c.max_dtorque,
            samples: c.samples,
            same_length: c.same_length,
        }
    }
}

/// One side (float or fixed) of a back-to-back pair, judged.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Side {
    /// The controller's name.
    pub name: String,
    /// Whether every criterion held.
    pub passed: bool,
    /// The criteria that failed.
    pub failures: Vec<String>,
    /// The run's metrics.
    pub metrics: Metrics,
    /// The run, series included (not serialized).
    #[serde(skip)]
    pub run: Run,
}

/// One controller on one scenario, float and fixed.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct BackToBack {
    /// The controller.
    pub controller: String,
    /// The scenario.
    pub scenario: String,
    /// The sensor seed of both runs.
    pub seed: u64,
    /// Both sides passed and the deviation is within the criteria.
    pub passed: bool,
    /// Every failure of the pair, in words.
    pub failures: Vec<String>,
    /// The float reference's run.
    pub float: Side,
    /// The firmware's run.
    pub fixed: Side,
    /// Fixed vs float.
    pub deviation: Deviation,
}

/// One claim of the paper (or erratum), as simulated.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct ClaimResult {
    /// A short name.
    pub name: String,
    /// What it says.
    pub statement: String,
    /// Whether the simulation bears it out.
    pub holds: bool,
    /// Whether it counts toward `passed` (a check of the suite, not a finding about the
    /// paper).
    pub checked: bool,
    /// The numbers behind it.
    pub evidence: String,
}

/// The suite's result.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct SuiteResult {
    /// Every check passed.
    pub passed: bool,
    /// The spec's path.
    pub spec: String,
    /// How it ran.
    pub options: SuiteOptions,
    /// Every back-to-back pair.
    pub runs: Vec<BackToBack>,
    /// The paper's claims.
    pub paper_claims: Vec<ClaimResult>,
    /// The robustness runs.
    pub monte_carlo: MonteCarlo,
    /// Erratum 1 shown: backstepping and sliding mode on `goto_3m`, additive then printed
    /// (ideal sensors, seed 1; for the figure, not serialized).
    #[serde(skip)]
    pub erratum_runs: Vec<Run>,
    /// Each law's ultimate bound beside the firmware's noise-free wobble (filled by the
    /// runner's command, which holds the firmware's error bounds; empty otherwise).
    pub ultimate_bounds: Vec<crate::wobble::UltimateBoundCheck>,
    /// Every failed check, in words.
    pub failures: Vec<String>,
}

/// The spec's operating-region violations of a run: each recorded state outside its
/// declared range, with the worst excursion.
pub fn region_violations(spec: &Spec, series: &TimeSeries) -> Vec<String> {
    let recorded: [(&str, &[f64]); 6] = [
        ("theta", &series.theta),
        ("theta_dot", &series.theta_dot),
        ("x", &series.x),
        ("x_dot", &series.x_dot),
        ("delta", &series.delta),
        ("delta_dot", &series.delta_dot),
    ];
    let mut out = Vec::new();
    for (name, values) in recorded {
        let Some(state) = spec.states.iter().find(|s| s.name == name) else {
            continue;
        };
        let [lo, hi] = state.range;
        let worst = values
            .iter()
            .copied()
            .filter(|v| !(lo..=hi).contains(v))
            .max_by(|a, b| a.abs().total_cmp(&b.abs()));
        if let Some(value) = worst {
            out.push(format!(
                "{name} reached {value:.3}, outside the operating region [{lo}, {hi}]"
            ));
        }
    }
    out
}

/// Runs a controller on a scenario and judges it: the scenario's criteria and the
/// operating region.
pub fn judged_run(
    spec: &Spec,
    controller: &mut dyn Controller,
    scenario: &Scenario,
    seed: u64,
    options: &RunOptions,
) -> Result<Side, VerifyError> {
    let mut plant = Plant::from_spec(spec)?;
    let run = run_scenario(spec, &mut plant, controller, scenario, seed, options)?;
    let metrics = metrics(&run, scenario, plant.layout().x);
    let mut failures = judge(&metrics, &scenario.pass, &run.termination).failures;
    failures.extend(region_violations(spec, &run.series));
    Ok(Side {
        name: run.controller.clone(),
        passed: failures.is_empty(),
        failures,
        metrics,
        run,
    })
}

/// The float reference and `firmware` back to back on one scenario.
pub fn back_to_back(
    firmware: &dyn Firmware,
    spec: &Spec,
    design: &DesignReport,
    kind: ControllerKind,
    scenario: &Scenario,
    seed: u64,
    options: &RunOptions,
) -> Result<BackToBack, VerifyError> {
    let mut float = ControllerSetup::nominal(kind).build(spec, design)?;
    let mut fixed = FixedController::named(firmware, kind)
        .ok_or_else(|| VerifyError::Design(format!("the firmware has no {kind} law")))?;
    let float = judged_run(spec, &mut float, scenario, seed, options)?;
    let fixed = judged_run(spec, &mut fixed, scenario, seed, options)?;
    let comparison = compare(&float.run, &fixed.run);
    let mut failures: Vec<String> = float
        .failures
        .iter()
        .map(|f| format!("float: {f}"))
        .chain(fixed.failures.iter().map(|f| format!("fixed: {f}")))
        .collect();
    if !comparison.within(&scenario.pass) {
        failures.push(if comparison.same_length {
            format!(
                "max |dtheta| {:.4} deg > {:.4} deg",
                comparison.max_dtheta.to_degrees(),
                scenario.pass.max_theta_deviation.to_degrees()
            )
        } else {
            format!(
                "the runs differ in length ({} vs {} samples)",
                float.run.series.len(),
                fixed.run.series.len()
            )
        });
    }
    Ok(BackToBack {
        controller: kind.name().to_string(),
        scenario: scenario.name.clone(),
        seed,
        passed: failures.is_empty(),
        failures,
        float,
        fixed,
        deviation: comparison.into(),
    })
}

/// Every paper controller × every scenario, back to back, in parallel.
pub fn back_to_back_all(
    firmware: &dyn Firmware,
    spec: &Spec,
    design: &DesignReport,
    seed: u64,
    options: &RunOptions,
    progress: &(dyn Fn() + Sync),
) -> Result<Vec<BackToBack>, VerifyError> {
    let cases: Vec<(ControllerKind, &Scenario)> = ControllerKind::declared(spec)
        .into_iter()
        .flat_map(|kind| spec.scenarios.iter().map(move |s| (kind, s)))
        .collect();
    cases
        .par_iter()
        .map(|&(kind, scenario)| {
            let pair = back_to_back(firmware, spec, design, kind, scenario, seed, options);
            progress();
            progress();
            pair
        })
        .collect()
}

/// The runs the suite makes (for a progress bar).
pub fn run_count(spec: &Spec, options: &SuiteOptions) -> u64 {
    let laws = ControllerKind::declared(spec).len();
    let pairs = (laws * spec.scenarios.len() * 2) as u64;
    pairs + claim_run_count() + ERRATUM_RUNS + monte_carlo::run_count(laws, options.monte_carlo)
}

/// The erratum-1 demonstration runs.
const ERRATUM_RUNS: u64 = 4;

fn claim_run_count() -> u64 {
    // 4 laws × 2 tilt scenarios + 4 goto setups, each over the seeds, and once more on
    // ideal sensors.
    (4 * 2 + 4) * (CLAIM_SEEDS + 1)
}

/// The scenarios the paper's claims are made on (its Fig. 10, 11 and 12).
pub const CLAIM_SCENARIOS: [&str; 3] = ["tilt_5deg", "tilt_20deg", "goto_3m"];

/// The paper's claims on the float reference, as results; none when the spec does not
/// declare every one of [`CLAIM_SCENARIOS`] (another robot's spec, such as
/// `model-spec/robots/pocket.toml`, sizes its scenarios to itself) or not all four of the
/// paper's laws (the claims compare them).
pub fn claims(
    spec: &Spec,
    design: &DesignReport,
    options: &RunOptions,
    progress: &(dyn Fn() + Sync),
) -> Result<Vec<ClaimResult>, VerifyError> {
    let declared = |name: &&str| spec.scenarios.iter().any(|s| s.name == *name);
    let every_law = ControllerKind::declared(spec).len() == ControllerKind::PAPER.len();
    if !CLAIM_SCENARIOS.iter().all(declared) || !every_law {
        for _ in 0..claim_run_count() {
            progress();
        }
        return Ok(Vec::new());
    }
    let seeds: Vec<u64> = (1..=CLAIM_SEEDS).collect();
    let claims = paper_claims(spec, design, &seeds, options)?;
    // Erratum 1 is structural: shown on bias-free sensors, where the printed loop's drift
    // is not a random walk of the accelerometer bias that may end near the target.
    let ideal = RunOptions {
        sensors: crate::sensors::SensorOptions::ideal(),
        ..*options
    };
    let structural = paper_claims(spec, design, &[1], &ideal)?;
    for _ in 0..claim_run_count() {
        progress();
    }
    let ranking = |summaries: &[crate::report::Summary]| {
        summaries
            .iter()
            .map(|s| {
                format!(
                    "{} {}",
                    s.controller,
                    s.median_settling_time
                        .map_or("unsettled".into(), |t| format!("{t:.2} s"))
                )
            })
            .collect::<Vec<_>>()
            .join(", ")
    };
    let overshoots = |summaries: &[crate::report::Summary]| {
        summaries
            .iter()
            .map(|s| {
                format!(
                    "{} {}",
                    s.controller,
                    s.median_overshoot
                        .map_or("—".into(), |o| format!("{:.2}°", o.to_degrees()))
                )
            })
            .collect::<Vec<_>>()
            .join(", ")
    };
    let fastest = |summaries: &[crate::report::Summary]| {
        summaries
            .first()
            .map_or("none".to_string(), |s| s.controller.clone())
    };
    let goto = structural
        .goto_3m
        .iter()
        .map(|s| {
            format!(
                "{}: position settled in {}/{} runs, median final error {}",
                s.controller,
                s.position_settled,
                s.runs,
                s.median_final_position_error
                    .map_or("—".into(), |e| format!("{e:.3} m"))
            )
        })
        .collect::<Vec<_>>()
        .join("; ");
    let n = CLAIM_SEEDS;
    Ok(vec![
        ClaimResult {
            name: "fastest_from_5deg".into(),
            statement: "Which controller settles fastest (±1°) from θ0 = 5°".into(),
            holds: true,
            checked: false,
            evidence: format!(
                "fastest: {}; median over {n} seeds: {}",
                fastest(&claims.from_5deg),
                ranking(&claims.from_5deg)
            ),
        },
        ClaimResult {
            name: "fastest_from_20deg".into(),
            statement: "Which controller settles fastest (±1°) from θ0 = 20°".into(),
            holds: true,
            checked: false,
            evidence: format!(
                "fastest: {}; median over {n} seeds: {}",
                fastest(&claims.from_20deg),
                ranking(&claims.from_20deg)
            ),
        },
        ClaimResult {
            name: "nonlinear_settle_faster".into(),
            statement: "Backstepping and sliding mode settle faster than PID and pole placement, from 5° and from 20°".into(),
            holds: claims.nonlinear_settle_faster,
            checked: false,
            evidence: format!(
                "5°: {}; 20°: {}",
                ranking(&claims.from_5deg),
                ranking(&claims.from_20deg)
            ),
        },
        ClaimResult {
            name: "nonlinear_overshoot_less".into(),
            statement: "Backstepping and sliding mode overshoot less than PID and pole placement, from 5° and from 20°".into(),
            holds: claims.nonlinear_overshoot_less,
            checked: false,
            evidence: format!(
                "5°: {}; 20°: {}",
                overshoots(&claims.from_5deg),
                overshoots(&claims.from_20deg)
            ),
        },
        ClaimResult {
            name: "erratum1_printed_position_loop_fails".into(),
            statement: "The printed position loop (C_T = law − C_X, erratum 1) does not reach and hold x_ref on goto_3m; the additive one does (ideal sensors)".into(),
            holds: structural.printed_fails_additive_tracks,
            checked: true,
            evidence: goto,
        },
    ])
}

/// The paper's standing pitch, Fig. 13–14: PID holds |θ| under this, degrees.
pub const STANDING_PID_DEG: f64 = 2.0;

/// The same for backstepping, degrees.
pub const STANDING_BACKSTEPPING_DEG: f64 = 1.1;

/// One law standing: its largest |θ| and its RMS pitch over the window, per seed.
struct Standing {
    peaks: Vec<f64>,
    rms: Vec<f64>,
    fell: usize,
}

/// The paper's experimental claim (Fig. 13–14), checked on the firmware with the suite's
/// sensors (the spec's noise and biases): standing, PID holds the pitch under
/// [`STANDING_PID_DEG`] and backstepping under [`STANDING_BACKSTEPPING_DEG`], backstepping
/// the steadier (smaller RMS pitch). Each law stands [`CLAIM_SEEDS`] times
/// ([`crate::wobble::standing_pitch`]: at rest from 1°, the last 10 s of 30 s); the claim
/// is on the medians. `None` when the spec or the firmware lacks either law. A finding
/// about the paper, not a check of the suite.
pub fn standing_claim(
    firmware: &dyn Firmware,
    spec: &Spec,
    options: &RunOptions,
) -> Result<Option<ClaimResult>, VerifyError> {
    let laws = [ControllerKind::Pid, ControllerKind::Backstepping];
    let declared = ControllerKind::declared(spec);
    if !laws.iter().all(|law| declared.contains(law))
        || laws
            .iter()
            .any(|&law| FixedController::named(firmware, law).is_none())
    {
        return Ok(None);
    }
    let mut standing = Vec::new();
    for law in laws {
        let mut found = Standing {
            peaks: Vec::new(),
            rms: Vec::new(),
            fell: 0,
        };
        for seed in 1..=CLAIM_SEEDS {
            match crate::wobble::standing_pitch(firmware, spec, law, options.sensors, seed)? {
                Some(window) if !window.is_empty() => {
                    let peak = window.iter().map(|t| t.abs()).fold(0.0, f64::max);
                    let mean_square =
                        window.iter().map(|t| t * t).sum::<f64>() / window.len() as f64;
                    found.peaks.push(peak.to_degrees());
                    found.rms.push(mean_square.sqrt().to_degrees());
                }
                _ => found.fell += 1,
            }
        }
        standing.push(found);
    }
    let (pid, backstepping) = (&standing[0], &standing[1]);
    let peak = |s: &Standing| crate::report::median(s.peaks.clone()).filter(|_| s.fell == 0);
    let rms = |s: &Standing| crate::report::median(s.rms.clone()).filter(|_| s.fell == 0);
    let holds = match (peak(pid), peak(backstepping), rms(pid), rms(backstepping)) {
        (Some(p), Some(b), Some(p_rms), Some(b_rms)) => {
            p < STANDING_PID_DEG && b < STANDING_BACKSTEPPING_DEG && b_rms < p_rms
        }
        _ => false,
    };
    let describe = |name: &str, s: &Standing| {
        let worst = s.peaks.iter().copied().fold(0.0, f64::max);
        match (peak(s), rms(s)) {
            (Some(p), Some(r)) => format!(
                "{name}: largest |θ| {p:.3}° (median over {CLAIM_SEEDS} seeds; worst {worst:.3}°), RMS {r:.3}°"
            ),
            _ => format!("{name}: fell in {} of {CLAIM_SEEDS} runs", s.fell),
        }
    };
    Ok(Some(ClaimResult {
        name: "standing_pitch_fig13_14".into(),
        statement: format!(
            "Standing, the firmware holds the pitch under {STANDING_PID_DEG}° with PID and under {STANDING_BACKSTEPPING_DEG}° with backstepping, backstepping the steadier (Fig. 13–14; the spec's sensor noise and biases, at rest from 1°, the last 10 s of 30 s)"
        ),
        holds,
        checked: false,
        evidence: format!(
            "{}; {}",
            describe("PID", pid),
            describe("backstepping", backstepping)
        ),
    }))
}

/// The erratum-1 demonstration runs: backstepping and sliding mode on `goto_3m`, with the
/// additive and with the printed position loop, on ideal sensors (empty when the spec has
/// no `goto_3m`; only the laws the spec declares).
pub fn erratum_runs(
    spec: &Spec,
    design: &DesignReport,
    options: &RunOptions,
    progress: &(dyn Fn() + Sync),
) -> Result<Vec<Run>, VerifyError> {
    let Some(scenario) = spec.scenarios.iter().find(|s| s.name == "goto_3m") else {
        return Ok(Vec::new());
    };
    let ideal = RunOptions {
        sensors: crate::sensors::SensorOptions::ideal(),
        ..*options
    };
    let mut runs = Vec::new();
    for combine in [PositionCombine::Additive, PositionCombine::Printed] {
        for kind in [ControllerKind::Backstepping, ControllerKind::SlidingMode] {
            if !ControllerKind::declared(spec).contains(&kind) {
                progress();
                continue;
            }
            let setup = ControllerSetup {
                combine: Some(combine),
                ..ControllerSetup::nominal(kind)
            };
            runs.push(run_case(spec, design, setup, scenario, 1, &ideal)?.run);
            progress();
        }
    }
    Ok(runs)
}

/// Runs the whole suite against `firmware`.
pub fn run_suite(
    firmware: &dyn Firmware,
    spec: &Spec,
    design: &DesignReport,
    options: &SuiteOptions,
    progress: &(dyn Fn() + Sync),
) -> Result<SuiteResult, VerifyError> {
    let runs = back_to_back_all(firmware, spec, design, options.seed, &options.run, progress)?;
    let mut paper_claims = claims(spec, design, &options.run, progress)?;
    // Only on the paper's robot, beside its other claims.
    if !paper_claims.is_empty() {
        paper_claims.extend(standing_claim(firmware, spec, &options.run)?);
    }
    let erratum_runs = erratum_runs(spec, design, &options.run, progress)?;
    let monte_carlo = monte_carlo::run(
        firmware,
        spec,
        design,
        options.monte_carlo,
        options.monte_carlo_seed,
        &options.run,
        progress,
    )?;
    let mut failures: Vec<String> = runs
        .iter()
        .filter(|r| !r.passed)
        .map(|r| {
            format!(
                "{} on {}: {}",
                r.controller,
                r.scenario,
                r.failures.join("; ")
            )
        })
        .collect();
    failures.extend(
        paper_claims
            .iter()
            .filter(|c| c.checked && !c.holds)
            .map(|c| format!("claim {}: does not hold ({})", c.name, c.evidence)),
    );
    failures.extend(monte_carlo.failures.iter().cloned());
    Ok(SuiteResult {
        passed: failures.is_empty(),
        spec: spec.source.path.clone(),
        options: *options,
        runs,
        paper_claims,
        monte_carlo,
        erratum_runs,
        ultimate_bounds: Vec::new(),
        failures,
    })
}
