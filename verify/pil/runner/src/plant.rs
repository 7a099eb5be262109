//! The closed-loop scenario whose sensor stream the target replays: the host's generated
//! `Balancer` balancing the spec's robot, recorded sample by sample.
//!
//! Everything robot-dependent comes from the spec the runner is given (`--spec`): the
//! dynamics (`[states]` derivatives with `[definitions]` inlined) compiled once by
//! model-spec's flat-program compiler and integrated with RK4 under a zero-order hold at
//! `[target] sample_time`; the actuators (each wheel limited to `torque_limit`, then
//! `C = CL + CR`, `Cd = CR − CL` clipped to their input ranges); the sensors of
//! `[sensors]`: offset-binary ADC codes `round(v / lsb) + mid` clipped to the channel's
//! `adc_bits`, the gyro reading the state it `measures`, the accelerometer's specific force
//! at the axle (`a_x = g·sinθ − ẍ·cosθ`, `a_z = g·cosθ + ẍ·sinθ`), encoder counters of the
//! wheel angles relative to the body at `counts_per_rev`, wrapped at `counter_bits`. The
//! sensors are ideal (no noise, no bias) and the run deterministic, as `verify`'s ideal
//! sensor model describes them. The scenario is the spec's first that starts tilted, has
//! only `balance` commands and no disturbance ([`replay_scenario`]).

use model_spec::Spec;
use model_spec::flat::{Arithmetic, FlatProgram, Registers, Signature};
use model_spec::spec::{GRAVITY, Operation, Scenario, TRACK_WIDTH, WHEEL_RADIUS};
use pil_controllers::firmware::balancer::{Balancer, SensorReadings, TORQUE_FRAC};
use pil_controllers::generated::REPLAY_LAW;

/// RK4 substeps per sample.
const SUBSTEPS: usize = 10;

/// The scenario the replay records: the spec's first that starts with a nonzero pitch,
/// commands nothing but `balance` and has no disturbance (what a replay of sensor words
/// alone can reproduce).
pub fn replay_scenario(spec: &Spec) -> Result<&Scenario, String> {
    let theta = spec
        .state_index("theta")
        .ok_or("the spec has no state `theta`")?;
    spec.scenarios
        .iter()
        .find(|s| {
            s.initial_state.get(theta).is_some_and(|&t| t != 0.0)
                && s.disturbances.is_empty()
                && s.commands
                    .iter()
                    .all(|c| matches!(c.operation, Operation::Balance))
        })
        .ok_or_else(|| {
            format!(
                "{}: no scenario starts tilted with only `balance` commands and no disturbance, so there is none to replay",
                spec.source.path
            )
        })
}

/// An offset-binary ADC channel of `bits` bits and full scale `±full_scale`.
#[derive(Clone, Copy, Debug)]
struct Adc {
    mid: f64,
    max_code: f64,
    lsb: f64,
}

impl Adc {
    fn new(bits: u32, full_scale: f64) -> Result<Adc, String> {
        if !((1..=16).contains(&bits) && full_scale.is_finite() && full_scale > 0.0) {
            return Err(format!(
                "an ADC channel of the PIL needs 1..=16 bits and a positive full scale, got {bits} bits, ±{full_scale}"
            ));
        }
        let mid = f64::from(1u32 << (bits - 1));
        Ok(Adc {
            mid,
            max_code: f64::from((1u32 << bits) - 1),
            lsb: full_scale / mid,
        })
    }

    /// The code of a value (a NaN reads mid-scale).
    fn encode(&self, value: f64) -> u16 {
        if value.is_nan() {
            return self.mid as u16;
        }
        // The clamp to the code range makes the cast exact.
        ((value / self.lsb).round() + self.mid).clamp(0.0, self.max_code) as u16
    }
}

/// The spec's robot with ideal sensors.
pub struct Plant {
    dynamics: FlatProgram,
    registers: Registers<f64>,
    n_states: usize,
    /// Indices of `theta`, `theta_dot`, `x`, `x_dot`, and `delta` when yaw is modelled.
    theta: usize,
    x: usize,
    x_dot: usize,
    delta: Option<usize>,
    /// The state the gyro measures.
    gyro_state: usize,
    /// Indices of `C` and `Cd` in the input vector.
    total: usize,
    difference: Option<usize>,
    input_range: Vec<[f64; 2]>,
    torque_limit: f64,
    gravity: f64,
    wheel_radius: f64,
    track: f64,
    gyro: Adc,
    accelerometer: Adc,
    radians_per_count: f64,
    counter_modulus: i64,
    sample_time: f64,
}

impl Plant {
    /// The plant of a spec, compiled once.
    pub fn new(spec: &Spec) -> Result<Plant, String> {
        let state = |name: &str| {
            spec.state_index(name)
                .ok_or_else(|| format!("the spec has no state `{name}`"))
        };
        let parameter = |name: &str| {
            spec.parameter(name)
                .ok_or_else(|| format!("the spec has no parameter `{name}`"))
        };
        let names: Vec<&str> = spec
            .states
            .iter()
            .map(|s| s.name.as_str())
            .chain(spec.inputs.iter().map(|u| u.name.as_str()))
            .collect();
        let constants = |name: &str| spec.parameter(name);
        let signature = Signature::new(&names).with_constants(&constants);
        let dynamics =
            FlatProgram::compile(&spec.expanded_dynamics(), &signature, Arithmetic::Fused)
                .map_err(|e| format!("compiling the spec's dynamics: {e}"))?;
        let registers = dynamics
            .registers(&[])
            .map_err(|e| format!("binding the spec's dynamics: {e}"))?;
        let sensors = &spec.sensors;
        let encoders = &sensors.encoders;
        if encoders.counts_per_rev == 0 || !(1..=32).contains(&encoders.counter_bits) {
            return Err(format!(
                "encoders need counts_per_rev > 0 and 1..=32 counter bits, got {} and {}",
                encoders.counts_per_rev, encoders.counter_bits
            ));
        }
        Ok(Plant {
            registers,
            n_states: spec.states.len(),
            theta: state("theta")?,
            x: state("x")?,
            x_dot: state("x_dot")?,
            delta: spec.state_index("delta"),
            gyro_state: state(&sensors.gyro.measures)?,
            total: spec.input_index("C").ok_or("the spec has no input `C`")?,
            difference: spec.input_index("Cd"),
            input_range: spec.inputs.iter().map(|u| u.range).collect(),
            torque_limit: spec.actuators.wheel.torque_limit.abs(),
            gravity: parameter(GRAVITY)?,
            wheel_radius: parameter(WHEEL_RADIUS)?,
            track: parameter(TRACK_WIDTH)?,
            gyro: Adc::new(sensors.gyro.adc_bits, sensors.gyro.full_scale)?,
            accelerometer: Adc::new(
                sensors.accelerometer.adc_bits,
                sensors.accelerometer.full_scale,
            )?,
            radians_per_count: std::f64::consts::TAU / f64::from(encoders.counts_per_rev),
            counter_modulus: 1i64 << encoders.counter_bits,
            sample_time: spec.target.sample_time,
            dynamics,
        })
    }

    /// The input vector of the wheel torques `(left, right)`, N·m: each limited, then
    /// `C`, `Cd` clipped to their ranges; other inputs zero.
    fn input(&self, left: f64, right: f64) -> Vec<f64> {
        let limit = |t: f64| t.clamp(-self.torque_limit, self.torque_limit);
        let (left, right) = (limit(left), limit(right));
        let mut input = vec![0.0; self.input_range.len()];
        let mut set = |index: usize, value: f64| {
            let [lo, hi] = self.input_range[index];
            input[index] = value.clamp(lo, hi);
        };
        set(self.total, left + right);
        if let Some(index) = self.difference {
            set(index, right - left);
        }
        input
    }

    /// `d/dt` of `state` under `input`.
    fn derivative(&mut self, state: &[f64], input: &[f64]) -> Result<Vec<f64>, String> {
        let variables = self.registers.variables_mut();
        variables[..self.n_states].copy_from_slice(state);
        variables[self.n_states..].copy_from_slice(input);
        let mut out = vec![0.0; self.n_states];
        self.dynamics
            .run(&mut self.registers, &mut out)
            .map_err(|e| format!("evaluating the spec's dynamics: {e}"))?;
        Ok(out)
    }

    /// One RK4 step of `h` seconds with the input held.
    fn rk4(&mut self, state: &mut [f64], input: &[f64], h: f64) -> Result<(), String> {
        let shifted = |k: &[f64], f: f64| -> Vec<f64> {
            state.iter().zip(k).map(|(x, d)| x + f * d).collect()
        };
        let k1 = self.derivative(state, input)?;
        let k2 = self.derivative(&shifted(&k1, h / 2.0), input)?;
        let k3 = self.derivative(&shifted(&k2, h / 2.0), input)?;
        let k4 = self.derivative(&shifted(&k3, h), input)?;
        for (i, x) in state.iter_mut().enumerate() {
            *x += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        }
        Ok(())
    }

    /// The counter register of a relative wheel angle (floor to whole counts, wrapped at
    /// the counter's width), as its low 16 bits: the replay word (the adapter widens it
    /// back, sign-extending, for counters wider than 16 bits).
    fn counter(&self, phi_rel: f64) -> u16 {
        let count = (phi_rel / self.radians_per_count).floor() as i64;
        // Truncation to the low 16 bits is the point.
        count.rem_euclid(self.counter_modulus) as u16
    }

    /// What the sensors read in `state`, with the axle's acceleration `x_ddot`.
    fn sense(&self, state: &[f64], x_ddot: f64) -> SensorReadings {
        let (theta, x) = (state[self.theta], state[self.x]);
        let delta = self.delta.map_or(0.0, |d| state[d]);
        let (sin, cos) = theta.sin_cos();
        let half_track = delta * self.track / 2.0;
        let g = self.gravity;
        let r = self.wheel_radius;
        readings(
            self.gyro.encode(state[self.gyro_state]),
            self.accelerometer.encode(g * sin - x_ddot * cos),
            self.accelerometer.encode(g * cos + x_ddot * sin),
            self.counter((x - half_track) / r - theta),
            self.counter((x + half_track) / r - theta),
        )
    }
}

/// The firmware's `SensorReadings` from five 16-bit words (encoder words widened as the
/// replay adapter does).
fn readings(gyro: u16, accel_x: u16, accel_z: u16, left: u16, right: u16) -> SensorReadings {
    pil_controllers::generated::readings_of(&[gyro, accel_x, accel_z, left, right])
}

/// The recorded scenario.
pub struct Recording {
    /// The scenario's name.
    pub scenario: String,
    /// The sensor readings of every sample, as the five words of a replay vector.
    pub readings: Vec<[u16; 5]>,
    /// The host `Balancer`'s wheel torques `[left, right]` (raw) at every sample.
    pub torques: Vec<[i16; 2]>,
    /// The pitch at the end, rad (to show that the loop balanced).
    pub final_theta: f64,
    /// The largest |pitch| over the last second, rad.
    pub last_second_max_theta: f64,
}

/// Runs the replay scenario of `spec` with the host's generated `Balancer`
/// ([`REPLAY_LAW`]).
pub fn record(spec: &Spec) -> Result<Recording, String> {
    let scenario = replay_scenario(spec)?;
    let mut plant = Plant::new(spec)?;
    let mut balancer = Balancer::new(REPLAY_LAW);
    let mut state = scenario.initial_state.clone();
    state.resize(plant.n_states, 0.0);
    let mut input = plant.input(0.0, 0.0);
    let ts = plant.sample_time;
    let samples = (scenario.duration / ts).round() as usize;
    let mut rec = Recording {
        scenario: scenario.name.clone(),
        readings: Vec::with_capacity(samples),
        torques: Vec::with_capacity(samples),
        final_theta: 0.0,
        last_second_max_theta: 0.0,
    };
    let scale = f64::from(1u32 << TORQUE_FRAC);
    for k in 0..samples {
        // The accelerometer sees the acceleration under the torque still being applied.
        let x_ddot = plant.derivative(&state, &input)?[plant.x_dot];
        let r = plant.sense(&state, x_ddot);
        let t = balancer.step(&r);
        rec.readings.push(pil_controllers::generated::words_of(&r));
        rec.torques.push([t.left, t.right]);
        input = plant.input(f64::from(t.left) / scale, f64::from(t.right) / scale);
        for _ in 0..SUBSTEPS {
            plant.rk4(&mut state, &input, ts / SUBSTEPS as f64)?;
        }
        if (k as f64) * ts >= scenario.duration - 1.0 {
            rec.last_second_max_theta = rec.last_second_max_theta.max(state[plant.theta].abs());
        }
    }
    rec.final_theta = state[plant.theta];
    Ok(rec)
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// The spec the host tests run on: `PIL_SPEC` (what `twsbr pil` sets), else the
    /// bundled one.
    pub(crate) fn spec() -> Spec {
        let loaded = match std::env::var_os("PIL_SPEC") {
            Some(path) if !path.is_empty() => Spec::load(std::path::Path::new(&path)),
            _ => Spec::bundled(),
        };
        loaded.unwrap_or_else(|d| panic!("the spec does not load:\n{d}"))
    }

    #[test]
    fn the_recorded_scenario_balances_and_is_deterministic() {
        let spec = spec();
        let a = record(&spec).unwrap();
        let b = record(&spec).unwrap();
        assert_eq!(a.readings, b.readings);
        assert_eq!(a.torques, b.torques);
        let scenario = replay_scenario(&spec).unwrap();
        let expected = (scenario.duration / spec.target.sample_time).round() as usize;
        assert_eq!(a.readings.len(), expected);
        // From the scenario's tilt the loop must bring the pitch back near upright.
        assert!(
            a.last_second_max_theta < 1f64.to_radians(),
            "pitch over the last second up to {} rad",
            a.last_second_max_theta
        );
    }

    #[test]
    fn sensors_at_rest_read_mid_scale_and_one_g() {
        let spec = spec();
        let plant = Plant::new(&spec).unwrap();
        let rest = vec![0.0; plant.n_states];
        let words = pil_controllers::generated::words_of(&plant.sense(&rest, 0.0));
        let mid = |bits: u32| 1u16 << (bits - 1);
        assert_eq!(words[0], mid(spec.sensors.gyro.adc_bits));
        assert_eq!(words[1], mid(spec.sensors.accelerometer.adc_bits));
        assert_eq!(words[2], plant.accelerometer.encode(plant.gravity));
        assert_eq!((words[3], words[4]), (0, 0));
    }

    #[test]
    fn the_replay_scenario_of_the_bundled_spec_is_tilt_5deg() {
        let spec = Spec::bundled().unwrap();
        assert_eq!(replay_scenario(&spec).unwrap().name, "tilt_5deg");
    }
}
