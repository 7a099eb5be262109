//! Monte Carlo robustness: the float reference and a firmware on perturbed robots.
//!
//! Draw `i` of a suite with base seed `s` has its own seed `seed_i = splitmix64(s + i)`,
//! and everything about it follows from that one number ([`Draw::from_seed`]): every
//! parameter with a declared uncertainty uniformly in its range, the sensor seed (noise and
//! biases), and the initial pitch uniformly in `±θ_max`, with `θ_max` the largest initial
//! `|θ|` of the spec's scenarios. The scenario is the spec's balance scenario with that
//! largest initial angle (its duration and criteria), started at the drawn angle. The
//! controllers keep the nominal parameters: only the robot is perturbed. The plant's
//! dynamics are compiled once, with the perturbed parameters as slots that each draw
//! binds ([`draw_plant`], [`run_draw_on`]).
//!
//! Per controller, each draw runs once with the float reference and once with the
//! firmware. A run is *upright* when it completes with `|θ| < max_theta` and *settled*
//! when it passes the scenario's criteria. The check: the firmware is as robust as its
//! reference, i.e. its settled fraction is at least the float's minus
//! [`ROBUSTNESS_TOLERANCE`]. The worst runs (failures first, then the slowest to settle) are kept
//! with their seeds, so each can be rerun exactly.

use design::DesignReport;
use model_spec::Spec;
use model_spec::spec::{Operation, Scenario};
use rand::rngs::ChaCha8Rng;
use rand::{RngExt, SeedableRng};
use rayon::prelude::*;

use crate::VerifyError;
use crate::controller::Controller;
use crate::fixed::{Firmware, FixedController};
use crate::float::ControllerKind;
use crate::metrics::{judge, metrics};
use crate::plant::Plant;
use crate::report::ControllerSetup;
use crate::runner::{RunOptions, run_with_sensors};
use crate::sensors::SensorModel;

/// How far below the float's settled fraction the firmware's may be (statistical slack
/// of paired runs on the edge of the stable region).
pub const ROBUSTNESS_TOLERANCE: f64 = 0.02;

/// The worst cases kept per controller and side.
pub const WORST_KEPT: usize = 3;

/// One perturbed robot and start.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Draw {
    /// The seed everything below follows from.
    pub seed: u64,
    /// The drawn parameters (those with a declared uncertainty), in spec order.
    pub parameters: Vec<(String, f64)>,
    /// The initial pitch, rad.
    pub theta0: f64,
}

/// SplitMix64: decorrelates consecutive draw indices.
pub fn splitmix64(value: u64) -> u64 {
    let mut z = value.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The spec's balance scenario with the largest initial `|θ|`: the template of every draw.
pub fn template(spec: &Spec) -> Result<Scenario, VerifyError> {
    let theta = spec
        .state_index("theta")
        .ok_or_else(|| VerifyError::MissingRole("theta".into()))?;
    spec.scenarios
        .iter()
        .filter(|s| {
            s.commands
                .iter()
                .all(|c| matches!(c.operation, Operation::Balance))
        })
        .max_by(|a, b| {
            let key = |s: &Scenario| s.initial_state.get(theta).map_or(0.0, |v| v.abs());
            key(a).total_cmp(&key(b))
        })
        .cloned()
        .ok_or_else(|| {
            VerifyError::Scenario("Monte Carlo needs a scenario with only `balance`".into())
        })
}

/// The parameters a draw perturbs: those with a declared, positive uncertainty, in spec
/// order.
pub fn uncertain_parameters(spec: &Spec) -> Vec<&str> {
    spec.parameters
        .iter()
        .filter(|(_, p)| p.uncertainty.is_some_and(|u| u > 0.0 && u.is_finite()))
        .map(|(name, _)| name.as_str())
        .collect()
}

impl Draw {
    /// The draw of `seed` for a spec whose template starts at `theta_max`.
    pub fn from_seed(spec: &Spec, seed: u64, theta_max: f64) -> Draw {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let parameters = uncertain_parameters(spec)
            .into_iter()
            .map(|name| {
                let (lo, hi) = spec.parameters[name].range();
                (name.to_string(), rng.random_range(lo..=hi))
            })
            .collect();
        let theta_max = theta_max.abs();
        let theta0 = if theta_max > 0.0 && theta_max.is_finite() {
            rng.random_range(-theta_max..=theta_max)
        } else {
            0.0
        };
        Draw {
            seed,
            parameters,
            theta0,
        }
    }

    /// The parameter lookup of this draw (the drawn value, else the nominal one).
    pub fn parameter(&self, spec: &Spec, name: &str) -> Option<f64> {
        self.parameters
            .iter()
            .find(|(n, _)| n == name)
            .map(|&(_, v)| v)
            .or_else(|| spec.parameter(name))
    }
}

/// One run of a draw.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Outcome {
    /// Completed with `|θ| < max_theta`.
    pub upright: bool,
    /// Passed the scenario's criteria.
    pub settled: bool,
    /// Largest `|θ|`, degrees.
    pub max_abs_theta_deg: f64,
    /// Pitch settling time (±settle band), s; `None` when it did not settle.
    pub pitch_settling_time: Option<f64>,
    /// Failed criteria.
    pub failures: Vec<String>,
}

/// The plant whose perturbed parameters each draw binds ([`run_draw_on`]).
pub fn draw_plant(spec: &Spec) -> Result<Plant, VerifyError> {
    Plant::with_parameter_slots(spec, &uncertain_parameters(spec))
}

/// Runs one draw with one controller.
pub fn run_draw(
    spec: &Spec,
    scenario: &Scenario,
    draw: &Draw,
    controller: &mut dyn Controller,
    options: &RunOptions,
) -> Result<Outcome, VerifyError> {
    run_draw_on(draw_plant(spec)?, spec, scenario, draw, controller, options)
}

/// Runs one draw with one controller on `plant` (from [`draw_plant`]), its parameters
/// bound to the draw's without recompiling the dynamics.
pub fn run_draw_on(
    mut plant: Plant,
    spec: &Spec,
    scenario: &Scenario,
    draw: &Draw,
    controller: &mut dyn Controller,
    options: &RunOptions,
) -> Result<Outcome, VerifyError> {
    let lookup = |name: &str| draw.parameter(spec, name);
    plant.bind_parameters(&lookup)?;
    let sensors = SensorModel::with_parameters(spec, draw.seed, options.sensors, &lookup)?;
    let mut scenario = scenario.clone();
    let theta = plant.layout().theta;
    scenario.initial_state[theta] = draw.theta0;
    let run = run_with_sensors(
        spec, &mut plant, sensors, controller, &scenario, draw.seed, options,
    )?;
    let m = metrics(&run, &scenario, plant.layout().x);
    let verdict = judge(&m, &scenario.pass, &run.termination);
    Ok(Outcome {
        upright: m.upright,
        settled: verdict.pass,
        max_abs_theta_deg: m.max_abs_theta.to_degrees(),
        pitch_settling_time: m.pitch_settling_time,
        failures: verdict.failures,
    })
}

/// A kept worst case.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct WorstCase {
    /// The draw (its seed reproduces it).
    pub draw: Draw,
    /// What happened.
    pub outcome: Outcome,
}

/// One side's statistics.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct SideStats {
    /// Fraction of runs upright.
    pub upright_fraction: f64,
    /// Fraction of runs that settled (passed the criteria).
    pub settled_fraction: f64,
    /// The worst runs.
    pub worst: Vec<WorstCase>,
    /// Every draw's pitch settling time in draw order (`None`: it did not settle), for
    /// the report's histogram (not serialized: the JSON keeps the summary).
    #[serde(skip)]
    pub settle_times: Vec<Option<f64>>,
}

/// One controller's statistics.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct ControllerStats {
    /// The controller.
    pub controller: String,
    /// The float reference.
    pub float: SideStats,
    /// The firmware.
    pub fixed: SideStats,
    /// The firmware is as robust as the reference (see the module doc).
    pub passed: bool,
}

/// The Monte Carlo result.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct MonteCarlo {
    /// Draws (each run by every controller, float and fixed).
    pub runs: usize,
    /// The base seed.
    pub base_seed: u64,
    /// The template scenario.
    pub scenario: String,
    /// The initial pitch range, ±degrees.
    pub theta0_max_deg: f64,
    /// Fraction of all firmware runs upright.
    pub upright_fraction: f64,
    /// Per controller.
    pub per_controller: Vec<ControllerStats>,
    /// Failed checks, in words.
    pub failures: Vec<String>,
}

/// The runs of `draws` draws of `laws` controllers (for a progress bar).
pub fn run_count(laws: usize, draws: usize) -> u64 {
    (draws * laws * 2) as u64
}

fn stats(draws: &[Draw], outcomes: Vec<Outcome>) -> SideStats {
    let n = outcomes.len().max(1) as f64;
    let upright = outcomes.iter().filter(|o| o.upright).count() as f64 / n;
    let settled = outcomes.iter().filter(|o| o.settled).count() as f64 / n;
    let settle_times = outcomes.iter().map(|o| o.pitch_settling_time).collect();
    let mut worst: Vec<WorstCase> = draws
        .iter()
        .cloned()
        .zip(outcomes)
        .map(|(draw, outcome)| WorstCase { draw, outcome })
        .collect();
    // Failures first, then the slowest to settle, then the largest excursion.
    let key = |w: &WorstCase| {
        (
            w.outcome.settled,
            -w.outcome.pitch_settling_time.unwrap_or(f64::INFINITY),
            -w.outcome.max_abs_theta_deg,
        )
    };
    worst.sort_by(|a, b| {
        key(a)
            .partial_cmp(&key(b))
            .unwrap_or(std::cmp::Ordering::Equal)
    });
    worst.truncate(WORST_KEPT);
    SideStats {
        upright_fraction: upright,
        settled_fraction: settled,
        worst,
        settle_times,
    }
}

/// `draws` draws from `base_seed`, every paper controller float and fixed, in parallel.
pub fn run(
    firmware: &dyn Firmware,
    spec: &Spec,
    design: &DesignReport,
    draws: usize,
    base_seed: u64,
    options: &RunOptions,
    progress: &(dyn Fn() + Sync),
) -> Result<MonteCarlo, VerifyError> {
    let scenario = template(spec)?;
    let theta = spec
        .state_index("theta")
        .ok_or_else(|| VerifyError::MissingRole("theta".into()))?;
    let theta_max = scenario.initial_state.get(theta).map_or(0.0, |v| v.abs());
    let all: Vec<Draw> = (0..draws as u64)
        .map(|i| Draw::from_seed(spec, splitmix64(base_seed.wrapping_add(i)), theta_max))
        .collect();
    let plant = draw_plant(spec)?;
    let mut per_controller = Vec::new();
    let mut failures = Vec::new();
    let mut fixed_upright = 0usize;
    let laws = ControllerKind::declared(spec);
    for &kind in &laws {
        let pairs: Vec<(Outcome, Outcome)> = all
            .par_iter()
            .map(|draw| {
                let mut float = ControllerSetup::nominal(kind).build(spec, design)?;
                let mut fixed = FixedController::named(firmware, kind).ok_or_else(|| {
                    VerifyError::Design(format!("the firmware has no {kind} law"))
                })?;
                let a = run_draw_on(plant.clone(), spec, &scenario, draw, &mut float, options)?;
                progress();
                let b = run_draw_on(plant.clone(), spec, &scenario, draw, &mut fixed, options)?;
                progress();
                Ok((a, b))
            })
            .collect::<Result<_, VerifyError>>()?;
        let (float, fixed): (Vec<Outcome>, Vec<Outcome>) = pairs.into_iter().unzip();
        fixed_upright += fixed.iter().filter(|o| o.upright).count();
        let float = stats(&all, float);
        let fixed = stats(&all, fixed);
        let passed = fixed.settled_fraction >= float.settled_fraction - ROBUSTNESS_TOLERANCE;
        if !passed {
            failures.push(format!(
                "monte carlo {kind}: the firmware settled {:.1}% of the draws, the float reference {:.1}% (tolerance {:.0} points)",
                100.0 * fixed.settled_fraction,
                100.0 * float.settled_fraction,
                100.0 * ROBUSTNESS_TOLERANCE
            ));
        }
        per_controller.push(ControllerStats {
            controller: kind.name().to_string(),
            float,
            fixed,
            passed,
        });
    }
    let total = (draws * laws.len()).max(1) as f64;
    Ok(MonteCarlo {
        runs: draws,
        base_seed,
        scenario: scenario.name.clone(),
        theta0_max_deg: theta_max.to_degrees(),
        upright_fraction: if draws == 0 {
            0.0
        } else {
            fixed_upright as f64 / total
        },
        per_controller,
        failures,
    })
}
