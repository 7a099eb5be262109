//! The closed loop: a [`Controller`] on the [`Plant`] through the [`SensorModel`] for one
//! spec scenario.
//!
//! Timing. The controller runs every sample time `Ts` (the spec's `target.sample_time`) at
//! `t_k = k·Ts`, k = 0…N with `N = round(duration/Ts)`. At `t_k` the sensors sample the
//! plant (the accelerometer sees the accelerations under the torque held so far), the
//! controller answers at once (no computation delay) and its torques are held (ZOH) over
//! `[t_k, t_k+1)`, integrated by RK4 in `substeps` steps (5 by default: 1 ms at 200 Hz).
//! The last sample, at `t_N`, is recorded but not integrated further.
//!
//! Scenario events. The command in force at `t_k` is the last one with `at ≤ t_k`
//! (`balance` before the first). A kick changes the state at the first integration step
//! that starts at or after its `at`; an input offset is added to the plant input over every
//! integration step starting in `[at, at + duration)`, after the actuator limits (it is an
//! external disturbance).
//!
//! A run stops early, as a value, when the robot falls (`|θ| > fall_angle`, default 90°:
//! beyond it the model's body would be in the floor) or the plant cannot be evaluated.

use model_spec::Spec;
use model_spec::spec::{DisturbanceKind, Operation, Scenario};

use crate::VerifyError;
use crate::controller::Controller;
use crate::plant::{Plant, WheelTorques};
use crate::sensors::{BodyMotion, SensorBiases, SensorModel, SensorOptions};

/// How a run is simulated.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct RunOptions {
    /// RK4 steps per sample time.
    pub substeps: usize,
    /// The sensors' error sources.
    pub sensors: SensorOptions,
    /// The pitch beyond which the robot has fallen, rad.
    pub fall_angle: f64,
}

impl Default for RunOptions {
    /// 5 substeps, noisy biased sensors, 90° fall angle.
    fn default() -> RunOptions {
        RunOptions {
            substeps: 5,
            sensors: SensorOptions::default(),
            fall_angle: std::f64::consts::FRAC_PI_2,
        }
    }
}

/// How a run ended.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
#[serde(rename_all = "snake_case", tag = "kind")]
pub enum Termination {
    /// It ran for the whole scenario.
    Completed,
    /// `|θ|` passed the fall angle at `t`.
    Fallen {
        /// When, s.
        t: f64,
    },
    /// The plant could not be evaluated at `t`.
    Diverged {
        /// When, s.
        t: f64,
        /// Why.
        reason: String,
    },
}

/// The recorded time series of a run, one entry per controller sample.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize)]
pub struct TimeSeries {
    /// Time, s.
    pub t: Vec<f64>,
    /// Pitch, rad.
    pub theta: Vec<f64>,
    /// Pitch rate, rad/s.
    pub theta_dot: Vec<f64>,
    /// Position, m.
    pub x: Vec<f64>,
    /// Velocity, m/s.
    pub x_dot: Vec<f64>,
    /// Yaw, rad (0 without yaw states).
    pub delta: Vec<f64>,
    /// Yaw rate, rad/s (0 without yaw states).
    pub delta_dot: Vec<f64>,
    /// Left wheel torque applied over the next sample, N·m.
    pub cl: Vec<f64>,
    /// Right wheel torque applied over the next sample, N·m.
    pub cr: Vec<f64>,
    /// Whether a wheel torque is at its limit.
    pub saturated: Vec<bool>,
    /// The controller's pitch estimate (NaN when it exposes none), rad.
    pub theta_hat: Vec<f64>,
    /// The controller's position estimate (NaN when it exposes none), m.
    pub x_hat: Vec<f64>,
    /// The controller's pitch reference (NaN when it exposes none), rad.
    pub theta_ref: Vec<f64>,
    /// The position torque after its clamp (NaN when the controller exposes none), N·m.
    pub position_torque: Vec<f64>,
}

impl TimeSeries {
    /// The number of samples.
    pub fn len(&self) -> usize {
        self.t.len()
    }

    /// Whether nothing was recorded.
    pub fn is_empty(&self) -> bool {
        self.t.is_empty()
    }
}

/// One closed-loop run.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Run {
    /// The scenario's name.
    pub scenario: String,
    /// The controller's name.
    pub controller: String,
    /// The seed of the sensor draws.
    pub seed: u64,
    /// The sample time, s.
    pub ts: f64,
    /// The biases the sensors drew.
    pub biases: SensorBiases,
    /// How it ended.
    pub termination: Termination,
    /// What was recorded.
    pub series: TimeSeries,
}

/// The most samples a run records (2·10⁶: 1.4 h at 200 Hz, about 250 MB of series).
pub const MAX_SAMPLES: f64 = 2e6;

/// State or input changes of a disturbance: (index, amount).
type Changes = Vec<(usize, f64)>;

/// The operation in force at `t` (balance before the first command).
pub fn command_at(scenario: &Scenario, t: f64) -> Operation {
    scenario
        .commands
        .iter()
        .rev()
        .find(|command| command.at <= t + 1e-9)
        .map_or(Operation::Balance, |command| command.operation.clone())
}

/// Runs `controller` on `plant` for `scenario`, with the sensors of `spec` seeded by
/// `seed`. The plant may differ from the spec's nominal one (robustness runs).
pub fn run_scenario(
    spec: &Spec,
    plant: &mut Plant,
    controller: &mut dyn Controller,
    scenario: &Scenario,
    seed: u64,
    options: &RunOptions,
) -> Result<Run, VerifyError> {
    let sensors = SensorModel::new(spec, seed, options.sensors)?;
    run_with_sensors(spec, plant, sensors, controller, scenario, seed, options)
}

/// [`run_scenario`] with a given sensor model (e.g. with perturbed geometry).
pub fn run_with_sensors(
    spec: &Spec,
    plant: &mut Plant,
    mut sensors: SensorModel,
    controller: &mut dyn Controller,
    scenario: &Scenario,
    seed: u64,
    options: &RunOptions,
) -> Result<Run, VerifyError> {
    let layout = *plant.layout();
    let ts = spec.target.sample_time;
    if !(ts.is_finite() && ts > 0.0) {
        return Err(VerifyError::Scenario(format!(
            "sample time {ts} is not positive"
        )));
    }
    if scenario.initial_state.len() != layout.n_states {
        return Err(VerifyError::Scenario(format!(
            "scenario '{}' has {} initial states, the plant {}",
            scenario.name,
            scenario.initial_state.len(),
            layout.n_states
        )));
    }
    if !(scenario.duration.is_finite() && scenario.duration >= 0.0) || scenario.duration / ts > 1e8
    {
        return Err(VerifyError::Scenario(format!(
            "scenario '{}' has an unusable duration {}",
            scenario.name, scenario.duration
        )));
    }
    let samples = (scenario.duration / ts).round() as usize;
    let substeps = options.substeps.max(1);
    let h = ts / substeps as f64;
    let gyro_index = spec
        .state_index(&spec.sensors.gyro.measures)
        .filter(|&i| i < layout.n_states)
        .unwrap_or(layout.theta_dot);

    let mut state = scenario.initial_state.clone();
    let mut input = vec![0.0; layout.n_inputs];
    let mut disturbed = input.clone();
    let mut derivative = vec![0.0; layout.n_states];
    let mut kicks: Vec<(f64, &Changes)> = scenario
        .disturbances
        .iter()
        .filter_map(|d| match &d.kind {
            DisturbanceKind::Kick(changes) => Some((d.at, changes)),
            DisturbanceKind::Input { .. } => None,
        })
        .collect();
    kicks.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut next_kick = 0;
    let offsets: Vec<(f64, f64, &Changes)> = scenario
        .disturbances
        .iter()
        .filter_map(|d| match &d.kind {
            DisturbanceKind::Input { offsets, duration } => Some((d.at, d.at + duration, offsets)),
            DisturbanceKind::Kick(_) => None,
        })
        .collect();
    let apply_offsets = |t: f64, input: &[f64], out: &mut [f64]| {
        out.copy_from_slice(input);
        for (start, end, changes) in &offsets {
            if t >= start - 1e-9 && t < end - 1e-9 {
                for &(index, offset) in changes.iter() {
                    if let Some(u) = out.get_mut(index) {
                        *u += offset;
                    }
                }
            }
        }
    };

    controller.reset();
    let mut series = TimeSeries::default();
    let mut termination = Termination::Completed;
    let limit = plant.torque_limit();
    let get = |state: &[f64], index: Option<usize>| index.map_or(0.0, |i| state[i]);

    'samples: for k in 0..=samples {
        let t = k as f64 * ts;
        // The accelerations the sensors see, under the torque held so far.
        apply_offsets(t, &input, &mut disturbed);
        if let Err(error) = plant.derivative(&state, &disturbed, &mut derivative) {
            termination = Termination::Diverged {
                t,
                reason: error.to_string(),
            };
            break;
        }
        let motion = BodyMotion {
            theta: state[layout.theta],
            theta_dot: state[layout.theta_dot],
            theta_ddot: derivative[layout.theta_dot],
            x: state[layout.x],
            x_ddot: derivative[layout.x_dot],
            delta: get(&state, layout.delta),
            gyro_state: state[gyro_index],
        };
        let readings = sensors.sample(&motion);
        let command = command_at(scenario, t);
        let torques = controller.step(&readings, &command);
        let applied = torques.limited(limit);
        plant.fill_input(applied, &mut input);
        record(
            &mut series,
            t,
            &state,
            &layout,
            applied,
            limit,
            &*controller,
        );
        if k == samples {
            break;
        }
        for j in 0..substeps {
            let t_sub = t + j as f64 * h;
            while let Some(&(at, changes)) = kicks.get(next_kick) {
                if at > t_sub + 1e-9 {
                    break;
                }
                for &(index, change) in changes.iter() {
                    if let Some(x) = state.get_mut(index) {
                        *x += change;
                    }
                }
                next_kick += 1;
            }
            apply_offsets(t_sub, &input, &mut disturbed);
            if let Err(error) = plant.rk4_step(&mut state, &disturbed, h) {
                termination = Termination::Diverged {
                    t: t_sub,
                    reason: error.to_string(),
                };
                break 'samples;
            }
            if !state.iter().all(|x| x.is_finite()) {
                termination = Termination::Diverged {
                    t: t_sub + h,
                    reason: "the state is not finite".into(),
                };
                break 'samples;
            }
        }
        if state[layout.theta].abs() > options.fall_angle {
            termination = Termination::Fallen { t: t + ts };
            break;
        }
    }
    Ok(Run {
        scenario: scenario.name.clone(),
        controller: controller.name().to_string(),
        seed,
        ts,
        biases: sensors.biases(),
        termination,
        series,
    })
}

/// Appends one sample.
fn record(
    series: &mut TimeSeries,
    t: f64,
    state: &[f64],
    layout: &crate::plant::Layout,
    applied: WheelTorques,
    limit: f64,
    controller: &dyn Controller,
) {
    let get = |index: Option<usize>| index.map_or(0.0, |i| state[i]);
    series.t.push(t);
    series.theta.push(state[layout.theta]);
    series.theta_dot.push(state[layout.theta_dot]);
    series.x.push(state[layout.x]);
    series.x_dot.push(state[layout.x_dot]);
    series.delta.push(get(layout.delta));
    series.delta_dot.push(get(layout.delta_dot));
    series.cl.push(applied.left);
    series.cr.push(applied.right);
    let at_limit = |torque: f64| torque.abs() >= limit * (1.0 - 1e-12);
    series
        .saturated
        .push(at_limit(applied.left) || at_limit(applied.right));
    let estimate = controller.estimate();
    series
        .theta_hat
        .push(estimate.map_or(f64::NAN, |e| e.theta));
    series.x_hat.push(estimate.map_or(f64::NAN, |e| e.x));
    let info = controller.info();
    series
        .theta_ref
        .push(info.map_or(f64::NAN, |i| i.theta_ref));
    series
        .position_torque
        .push(info.map_or(f64::NAN, |i| i.position_torque));
}
