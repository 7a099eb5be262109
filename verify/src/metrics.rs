//! Metrics of a run, its verdict against the scenario's pass criteria, and the comparison of
//! two runs (fixed point against float).
//!
//! The references are the scenario's, not the controller's: the pitch reference is `±theta`
//! under `forward`/`backward` and 0 otherwise; the position reference starts at the initial
//! `x`, becomes `x` at a `goto`, is unknown after a free `forward`/`backward` motion, and is
//! kept by `balance` and the turns.
//!
//! - **Pitch settling time:** the first sample time from which `|θ − θ_ref| ≤ settle_band`
//!   until the end; `None` if the last sample is outside or the run stopped early.
//! - **Pitch overshoot:** with `e₀ = θ₀ − θ_ref,0` outside the band, the largest excursion
//!   of `θ − θ_ref` past zero on the side opposite `e₀`, rad (≥ 0).
//! - **Position settling time:** as the pitch one, on `|x − x_ref| ≤ position_band` with
//!   the final position reference; **final position error** `|x(T) − x_ref|`;
//!   **position overshoot** past `x_ref` in the direction of travel.
//! - **Peak torque:** the largest applied `|CL|`, `|CR|` and `|C|`; **saturation time:** the
//!   time with a wheel at its limit (samples × Ts).
//! - **Upright:** the run completed and `|θ| < max_theta` throughout.

use model_spec::spec::{Operation, PassCriteria, Scenario};

use crate::runner::{Run, Termination, command_at};

/// What a run achieved.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Metrics {
    /// The run reached the scenario's end.
    pub completed: bool,
    /// Largest `|θ|`, rad.
    pub max_abs_theta: f64,
    /// Completed with `|θ| < max_theta` throughout.
    pub upright: bool,
    /// Pitch settling time, s.
    pub pitch_settling_time: Option<f64>,
    /// Pitch overshoot, rad.
    pub pitch_overshoot: Option<f64>,
    /// Largest `|θ − θ_ref|`, rad.
    pub pitch_peak_error: f64,
    /// The final position reference, m.
    pub position_reference: Option<f64>,
    /// Position settling time, s.
    pub position_settling_time: Option<f64>,
    /// Position overshoot past the reference in the direction of travel, m.
    pub position_overshoot: Option<f64>,
    /// `|x(T) − x_ref|`, m.
    pub final_position_error: Option<f64>,
    /// Largest applied wheel torque, N·m.
    pub peak_wheel_torque: f64,
    /// Largest applied total torque `|CL + CR|`, N·m.
    pub peak_total_torque: f64,
    /// Time with a wheel at its torque limit, s.
    pub saturation_time: f64,
}

/// The scenario's pitch reference for an operation.
pub fn pitch_reference(operation: &Operation) -> f64 {
    match *operation {
        Operation::Forward { theta } => theta,
        Operation::Backward { theta } => -theta,
        _ => 0.0,
    }
}

/// The scenario's position reference at its end (see the module doc).
pub fn final_position_reference(scenario: &Scenario, x_index: usize) -> Option<f64> {
    let mut reference = scenario.initial_state.get(x_index).copied();
    for command in &scenario.commands {
        match command.operation {
            Operation::Goto { x } => reference = Some(x),
            Operation::Forward { .. } | Operation::Backward { .. } => reference = None,
            Operation::Balance | Operation::TurnLeft { .. } | Operation::TurnRight { .. } => {}
        }
    }
    reference
}

/// The first time from which `inside(i)` holds to the end.
fn settling(t: &[f64], inside: impl Fn(usize) -> bool) -> Option<f64> {
    let n = t.len();
    if n == 0 || !inside(n - 1) {
        return None;
    }
    let mut first = n - 1;
    while first > 0 && inside(first - 1) {
        first -= 1;
    }
    t.get(first).copied()
}

/// The metrics of a run of `scenario` (`x_index`: the index of `x` in the state vector,
/// used for the initial position), with the position band of the criteria
/// (`final_position_error`, else 5 cm).
pub fn metrics(run: &Run, scenario: &Scenario, x_index: usize) -> Metrics {
    let s = &run.series;
    let completed = run.termination == Termination::Completed;
    // The samples every series has (they are all one length when the runner wrote them).
    let n = [
        s.t.len(),
        s.theta.len(),
        s.x.len(),
        s.cl.len(),
        s.cr.len(),
        s.saturated.len(),
    ]
    .into_iter()
    .min()
    .unwrap_or(0);
    let t = &s.t[..n];
    let theta = &s.theta[..n];
    let xs = &s.x[..n];
    let theta_ref: Vec<f64> = t
        .iter()
        .map(|&t| pitch_reference(&command_at(scenario, t)))
        .collect();
    let error = |i: usize| theta[i] - theta_ref[i];
    let band = scenario.pass.settle_band;
    let max_abs_theta = theta.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let pitch_peak_error = (0..n).fold(0.0f64, |m, i| m.max(error(i).abs()));
    let pitch_settling_time = if completed {
        settling(t, |i| error(i).abs() <= band)
    } else {
        None
    };
    let pitch_overshoot = match n {
        0 => None,
        _ if error(0).abs() <= band => None,
        _ => {
            let sign = error(0).signum();
            Some((0..n).fold(0.0f64, |m, i| m.max(-sign * error(i))))
        }
    };
    let position_reference = final_position_reference(scenario, x_index);
    let position_band = scenario.pass.final_position_error.unwrap_or(0.05);
    let (position_settling_time, position_overshoot, final_position_error) =
        match (position_reference, xs.first(), xs.last()) {
            (Some(reference), Some(&start), Some(&end)) => {
                let direction = (reference - start).signum();
                let overshoot = (reference - start).abs() > position_band;
                (
                    if completed {
                        settling(t, |i| (xs[i] - reference).abs() <= position_band)
                    } else {
                        None
                    },
                    overshoot.then(|| {
                        xs.iter()
                            .fold(0.0f64, |m, &x| m.max(direction * (x - reference)))
                    }),
                    completed.then_some((end - reference).abs()),
                )
            }
            _ => (None, None, None),
        };
    let peak_wheel_torque = s.cl.iter().chain(&s.cr).fold(0.0f64, |m, v| m.max(v.abs()));
    let peak_total_torque =
        s.cl.iter()
            .zip(&s.cr)
            .fold(0.0f64, |m, (l, r)| m.max((l + r).abs()));
    // The last sample's torque is not applied: count the intervals only.
    let saturated_samples = s
        .saturated
        .iter()
        .take(n.saturating_sub(1))
        .filter(|&&b| b)
        .count();
    Metrics {
        completed,
        max_abs_theta,
        upright: completed && max_abs_theta < scenario.pass.max_theta,
        pitch_settling_time,
        pitch_overshoot,
        pitch_peak_error,
        position_reference,
        position_settling_time,
        position_overshoot,
        final_position_error,
        peak_wheel_torque,
        peak_total_torque,
        saturation_time: saturated_samples as f64 * run.ts,
    }
}

/// Pass or fail, with every failed criterion.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Verdict {
    /// All criteria hold.
    pub pass: bool,
    /// The criteria that failed, in words.
    pub failures: Vec<String>,
}

/// Judges a run's metrics against the scenario's criteria (the fixed-vs-float deviation is
/// judged by [`Comparison::within`]).
pub fn judge(metrics: &Metrics, criteria: &PassCriteria, termination: &Termination) -> Verdict {
    let mut failures = Vec::new();
    match termination {
        Termination::Completed => {}
        Termination::Fallen { t } => failures.push(format!("fell at t = {t:.3} s")),
        Termination::Diverged { t, reason } => {
            failures.push(format!("diverged at t = {t:.3} s: {reason}"))
        }
    }
    if metrics.max_abs_theta >= criteria.max_theta {
        failures.push(format!(
            "|theta| reached {:.2} deg >= {:.2} deg",
            metrics.max_abs_theta.to_degrees(),
            criteria.max_theta.to_degrees()
        ));
    }
    match metrics.pitch_settling_time {
        Some(t) if t <= criteria.settle_time => {}
        Some(t) => failures.push(format!(
            "pitch settled at {t:.3} s > {:.3} s",
            criteria.settle_time
        )),
        None => failures.push(format!(
            "pitch not within ±{:.2} deg at the end",
            criteria.settle_band.to_degrees()
        )),
    }
    if let Some(limit) = criteria.final_position_error {
        match metrics.final_position_error {
            Some(error) if error <= limit => {}
            Some(error) => failures.push(format!("final position error {error:.4} m > {limit} m")),
            None => failures.push("no final position to judge".into()),
        }
    }
    Verdict {
        pass: failures.is_empty(),
        failures,
    }
}

/// The largest differences between two runs over their common samples.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Comparison {
    /// The number of samples compared.
    pub samples: usize,
    /// Whether both runs have the same number of samples.
    pub same_length: bool,
    /// Largest `|Δθ|`, rad.
    pub max_dtheta: f64,
    /// Largest `|Δx|`, m.
    pub max_dx: f64,
    /// Largest `|ΔCL|`, `|ΔCR|`, N·m.
    pub max_dtorque: f64,
}

impl Comparison {
    /// Whether `|Δθ|` stayed within the criteria's `max_theta_deviation` over runs of equal
    /// length.
    pub fn within(&self, criteria: &PassCriteria) -> bool {
        self.same_length && self.max_dtheta <= criteria.max_theta_deviation
    }
}

/// Compares two runs sample by sample.
pub fn compare(a: &Run, b: &Run) -> Comparison {
    let (a, b) = (&a.series, &b.series);
    let samples = a.len().min(b.len());
    let max = |x: &[f64], y: &[f64]| {
        x.iter()
            .zip(y)
            .take(samples)
            .fold(0.0f64, |m, (p, q)| m.max((p - q).abs()))
    };
    Comparison {
        samples,
        same_length: a.len() == b.len(),
        max_dtheta: max(&a.theta, &b.theta),
        max_dx: max(&a.x, &b.x),
        max_dtorque: max(&a.cl, &b.cl).max(max(&a.cr, &b.cr)),
    }
}
