//! Controller × scenario matrices of the float reference, and the paper's claims checked on
//! them.
//!
//! Runs are independent, so a matrix runs them in parallel (rayon). Every entry is a value:
//! a case that cannot be set up is reported with its error, not skipped.

use design::DesignReport;
use model_spec::Spec;
use model_spec::spec::{PositionCombine, Scenario};
use rayon::prelude::*;

use crate::VerifyError;
use crate::estimation::Compensation;
use crate::float::{ControllerKind, FloatController};
use crate::metrics::{Metrics, Verdict, judge, metrics};
use crate::plant::Plant;
use crate::runner::{Run, RunOptions, run_scenario};

/// One controller configuration: a kind and, optionally, a combine rule overriding the
/// spec's.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
pub struct ControllerSetup {
    /// The controller.
    pub kind: ControllerKind,
    /// The position combine rule, when overriding the spec's.
    pub combine: Option<PositionCombine>,
    /// The accelerometer compensation of the estimator.
    pub compensation: Compensation,
}

impl ControllerSetup {
    /// The kind with the spec's combine rule.
    pub fn nominal(kind: ControllerKind) -> ControllerSetup {
        ControllerSetup {
            kind,
            combine: None,
            compensation: Compensation::default(),
        }
    }

    /// The kind with the plain (uncompensated) accelerometer angle.
    pub fn plain_accelerometer(kind: ControllerKind) -> ControllerSetup {
        ControllerSetup {
            compensation: Compensation::Off,
            ..ControllerSetup::nominal(kind)
        }
    }

    /// Builds the controller.
    pub fn build(
        &self,
        spec: &Spec,
        design: &DesignReport,
    ) -> Result<FloatController, VerifyError> {
        let controller =
            FloatController::with_compensation(self.kind, spec, design, self.compensation)?;
        Ok(match self.combine {
            Some(combine) => controller.with_combine(combine),
            None => controller,
        })
    }
}

/// One run of a matrix, judged.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Entry {
    /// The controller's name.
    pub controller: String,
    /// The scenario's name.
    pub scenario: String,
    /// The seed.
    pub seed: u64,
    /// The run (time series included).
    #[serde(skip)]
    pub run: Run,
    /// Its metrics.
    pub metrics: Metrics,
    /// Its verdict.
    pub verdict: Verdict,
}

/// Runs one controller on one scenario and judges it.
pub fn run_case(
    spec: &Spec,
    design: &DesignReport,
    setup: ControllerSetup,
    scenario: &Scenario,
    seed: u64,
    options: &RunOptions,
) -> Result<Entry, VerifyError> {
    let mut plant = Plant::from_spec(spec)?;
    let mut controller = setup.build(spec, design)?;
    let run = run_scenario(spec, &mut plant, &mut controller, scenario, seed, options)?;
    let x_index = plant.layout().x;
    let metrics = metrics(&run, scenario, x_index);
    let verdict = judge(&metrics, &scenario.pass, &run.termination);
    Ok(Entry {
        controller: run.controller.clone(),
        scenario: scenario.name.clone(),
        seed,
        run,
        metrics,
        verdict,
    })
}

/// Every setup on every scenario of the spec for every seed, in parallel; in the order
/// setup, scenario, seed.
pub fn run_matrix(
    spec: &Spec,
    design: &DesignReport,
    setups: &[ControllerSetup],
    seeds: &[u64],
    options: &RunOptions,
) -> Vec<Result<Entry, VerifyError>> {
    let cases: Vec<(ControllerSetup, &Scenario, u64)> = setups
        .iter()
        .flat_map(|setup| {
            spec.scenarios
                .iter()
                .flat_map(move |scenario| seeds.iter().map(move |&seed| (*setup, scenario, seed)))
        })
        .collect();
    cases
        .par_iter()
        .map(|(setup, scenario, seed)| run_case(spec, design, *setup, scenario, *seed, options))
        .collect()
}

fn seconds(value: Option<f64>) -> String {
    value.map_or("—".into(), |v| format!("{v:.2}"))
}

fn degrees(value: Option<f64>) -> String {
    value.map_or("—".into(), |v| format!("{:.2}", v.to_degrees()))
}

/// A markdown table of entries: settling times, overshoot, final position error, torque,
/// saturation, verdict.
pub fn markdown_table(entries: &[Result<Entry, VerifyError>]) -> String {
    let mut out = String::from(
        "| controller | scenario | pitch settle (s) | overshoot (deg) | max abs theta (deg) | x settle (s) | x overshoot (m) | final x err (m) | peak C (N·m) | peak wheel (N·m) | sat (s) | verdict |\n|---|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for entry in entries {
        match entry {
            Ok(e) => {
                let m = &e.metrics;
                out.push_str(&format!(
                    "| {} | {} | {} | {} | {:.2} | {} | {} | {} | {:.3} | {:.3} | {:.3} | {} |\n",
                    e.controller,
                    e.scenario,
                    seconds(m.pitch_settling_time),
                    degrees(m.pitch_overshoot),
                    m.max_abs_theta.to_degrees(),
                    seconds(m.position_settling_time),
                    m.position_overshoot
                        .map_or("—".into(), |v| format!("{v:.3}")),
                    m.final_position_error
                        .map_or("—".into(), |v| format!("{v:.4}")),
                    m.peak_total_torque,
                    m.peak_wheel_torque,
                    m.saturation_time,
                    if e.verdict.pass {
                        "pass".to_string()
                    } else {
                        format!("FAIL: {}", e.verdict.failures.join("; "))
                    }
                ));
            }
            Err(error) => out.push_str(&format!("| error: {error} |||||||||||\n")),
        }
    }
    out
}

/// One setup's results on one scenario over the seeds.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Summary {
    /// The controller's name.
    pub controller: String,
    /// The scenario's name.
    pub scenario: String,
    /// The number of runs (seeds).
    pub runs: usize,
    /// Median pitch settling time over the runs, s (an unsettled run counts as infinite;
    /// `None` when the median is one).
    pub median_settling_time: Option<f64>,
    /// Median pitch overshoot, rad.
    pub median_overshoot: Option<f64>,
    /// Median final position error, m.
    pub median_final_position_error: Option<f64>,
    /// Runs whose position settled (within the band to the end).
    pub position_settled: usize,
    /// Runs that passed the scenario's criteria.
    pub passed: usize,
}

/// The median of `values` (`None` when empty or not finite).
pub fn median(mut values: Vec<f64>) -> Option<f64> {
    if values.is_empty() {
        return None;
    }
    values.sort_by(f64::total_cmp);
    let n = values.len();
    let m = if n % 2 == 1 {
        values[n / 2]
    } else {
        (values[n / 2 - 1] + values[n / 2]) / 2.0
    };
    m.is_finite().then_some(m)
}

/// Runs a setup on a named scenario over the seeds and summarizes.
pub fn summarize(
    spec: &Spec,
    design: &DesignReport,
    setup: ControllerSetup,
    scenario: &str,
    seeds: &[u64],
    options: &RunOptions,
) -> Result<Summary, VerifyError> {
    let found = spec
        .scenarios
        .iter()
        .find(|s| s.name == scenario)
        .ok_or_else(|| VerifyError::Scenario(format!("the spec has no scenario '{scenario}'")))?;
    let entries: Vec<Entry> = seeds
        .par_iter()
        .map(|&seed| run_case(spec, design, setup, found, seed, options))
        .collect::<Result<_, _>>()?;
    let pick = |f: &dyn Fn(&Metrics) -> Option<f64>| {
        median(
            entries
                .iter()
                .map(|e| f(&e.metrics).unwrap_or(f64::INFINITY))
                .collect(),
        )
    };
    Ok(Summary {
        controller: entries
            .first()
            .map_or_else(|| setup.kind.name().to_string(), |e| e.controller.clone()),
        scenario: scenario.to_string(),
        runs: entries.len(),
        median_settling_time: pick(&|m| m.pitch_settling_time),
        median_overshoot: pick(&|m| m.pitch_overshoot),
        median_final_position_error: pick(&|m| m.final_position_error),
        position_settled: entries
            .iter()
            .filter(|e| e.metrics.position_settling_time.is_some())
            .count(),
        passed: entries.iter().filter(|e| e.verdict.pass).count(),
    })
}

/// The paper's claims, checked on the float reference.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Claims {
    /// The paper's four on `tilt_5deg`, fastest median settling first.
    pub from_5deg: Vec<Summary>,
    /// The paper's four on `tilt_20deg`, fastest first.
    pub from_20deg: Vec<Summary>,
    /// Backstepping and sliding mode both settle faster (median) than PID and pole
    /// placement, from 5° and from 20°.
    pub nonlinear_settle_faster: bool,
    /// Backstepping and sliding mode both overshoot less (median) than PID and pole
    /// placement, from 5° and from 20°.
    pub nonlinear_overshoot_less: bool,
    /// `goto_3m` for backstepping and sliding mode, additive then printed.
    pub goto_3m: Vec<Summary>,
    /// On `goto_3m`, every additive run's position settles within the band and no printed
    /// run's does.
    pub printed_fails_additive_tracks: bool,
}

/// Checks the paper's claims on `tilt_5deg`, `tilt_20deg` and `goto_3m` of the spec over
/// the seeds.
pub fn paper_claims(
    spec: &Spec,
    design: &DesignReport,
    seeds: &[u64],
    options: &RunOptions,
) -> Result<Claims, VerifyError> {
    let tilt = |name: &str| -> Result<Vec<Summary>, VerifyError> {
        let mut summaries = ControllerKind::PAPER
            .iter()
            .map(|&kind| {
                summarize(
                    spec,
                    design,
                    ControllerSetup::nominal(kind),
                    name,
                    seeds,
                    options,
                )
            })
            .collect::<Result<Vec<_>, _>>()?;
        summaries.sort_by(|a, b| {
            let key = |s: &Summary| s.median_settling_time.unwrap_or(f64::INFINITY);
            key(a).total_cmp(&key(b))
        });
        Ok(summaries)
    };
    let five = tilt("tilt_5deg")?;
    let twenty = tilt("tilt_20deg")?;
    let beats = |summaries: &[Summary], key: &dyn Fn(&Summary) -> f64| {
        let value = |kind: ControllerKind| {
            summaries
                .iter()
                .find(|s| s.controller == kind.name())
                .map_or(f64::INFINITY, key)
        };
        [ControllerKind::Backstepping, ControllerKind::SlidingMode]
            .iter()
            .all(|&nl| {
                [ControllerKind::Pid, ControllerKind::PolePlacement]
                    .iter()
                    .all(|&lin| value(nl) < value(lin))
            })
    };
    let settle = |s: &Summary| s.median_settling_time.unwrap_or(f64::INFINITY);
    let overshoot = |s: &Summary| s.median_overshoot.unwrap_or(f64::INFINITY);
    let goto_3m = [PositionCombine::Additive, PositionCombine::Printed]
        .iter()
        .flat_map(|&combine| {
            [ControllerKind::Backstepping, ControllerKind::SlidingMode].map(|kind| {
                ControllerSetup {
                    kind,
                    combine: Some(combine),
                    compensation: Compensation::default(),
                }
            })
        })
        .map(|setup| summarize(spec, design, setup, "goto_3m", seeds, options))
        .collect::<Result<Vec<_>, _>>()?;
    let printed_fails_additive_tracks = goto_3m.iter().all(|s| {
        if s.controller.ends_with("(printed)") {
            s.position_settled == 0
        } else {
            s.position_settled == s.runs
        }
    });
    Ok(Claims {
        nonlinear_settle_faster: beats(&five, &settle) && beats(&twenty, &settle),
        nonlinear_overshoot_less: beats(&five, &overshoot) && beats(&twenty, &overshoot),
        from_5deg: five,
        from_20deg: twenty,
        goto_3m,
        printed_fails_additive_tracks,
    })
}

/// A markdown table of summaries.
pub fn summary_table(summaries: &[Summary]) -> String {
    let mut out = String::from(
        "| controller | scenario | runs | median settle (s) | median overshoot (deg) | median final x err (m) | x settled | passed |\n|---|---|---|---|---|---|---|---|\n",
    );
    for s in summaries {
        out.push_str(&format!(
            "| {} | {} | {} | {} | {} | {} | {}/{} | {}/{} |\n",
            s.controller,
            s.scenario,
            s.runs,
            seconds(s.median_settling_time),
            degrees(s.median_overshoot),
            s.median_final_position_error
                .map_or("—".into(), |v| format!("{v:.4}")),
            s.position_settled,
            s.runs,
            s.passed,
            s.runs
        ));
    }
    out
}
