//! The float reference's state estimation from raw readings.
//!
//! - **Pitch.** The steady-state angle / gyro-bias Kalman filter of the design
//!   ([`design::gains::KalmanDesign`]): predict `θ⁻ = θ̂ + Ts·(ω − b̂)`, `b⁻ = b̂`; correct with
//!   the accelerometer angle `θ_acc = atan2(a_x, a_z)`, `θ̂ = θ⁻ + L_θ·(θ_acc − θ⁻)`,
//!   `b̂ = b⁻ + L_b·(θ_acc − θ⁻)`. The pitch rate is `θ̇̂ = ω − b̂` with the current gyro sample.
//! - **Accelerometer compensation** ([`Compensation::Model`], the default). An accelerometer
//!   at the axle reads `θ_acc ≈ θ − ẍ/g`, and a balancing robot accelerates to recover: on
//!   the bundled spec the linearized closed loop of pole placement with the plain filter
//!   has a spectral radius of 1.006 (unstable), whatever the filter's tuning within reason.
//!   So the base acceleration the model predicts from the torque commanded at the previous
//!   sample, `ẍ̂ = F_ẋ(θ⁻, θ̇̂, x̂, ẋ̂, C_prev)` (the spec's `x_dot` equation), is added back
//!   before the angle: `θ_acc = atan2(a_x + ẍ̂·cosθ⁻, max(a_z − ẍ̂·sinθ⁻, floor))`, which
//!   restores the pole-placement radius (0.995). The floor (`estimator.accel_z_floor`,
//!   0.2·g by default) keeps atan2 away from its singular point when a wild prediction
//!   would cancel gravity on the up axis (the design decision in ARCHITECTURE.md; upright,
//!   `a_z ≈ g`, so it never binds in normal motion).
//! - **Bias limit.** The bias estimate is held within `±estimator.bias_limit`, as the
//!   firmware holds its state (the rate of the same sample uses the unclamped update).
//! - **First sample.** There is no prior: the filter starts from the angle that reproduces
//!   itself at rest, `θ = θ_acc(θ)` with `θ̇ = 0` and no torque, found by six chord steps
//!   from 0, `θ ← θ + (θ_acc(θ) − θ)/(1 − A41/g)`, with `A41 = ∂ẍ/∂θ` of the linearization
//!   (a fixed-point iteration diverges: the map's slope is about `1 − A41/g ≈ 3`; the chord
//!   with that slope converges in a few steps). The first sample is then filtered like any
//!   other, from that prior with a zero bias. [`Compensation::Off`] is the plain filter,
//!   which starts from the plain angle.
//! - **Position.** The encoders count the wheel angle relative to the body, so
//!   `x̂ = R·(φ̄_rel + θ̂)` with `φ̄_rel` the mean of both wheels. The counters are unwrapped
//!   by wrapping differences; the first reading is taken as absolute (sign-extended), which
//!   matches counters that read zero upright at the origin.
//! - **Yaw.** `δ̂ = R·(φ_R − φ_L)/D`.
//! - **Accelerometer bias** (`estimator.accel_bias_poles`, when given). A constant
//!   accelerometer bias offsets the pitch estimate by about bias/g, and the robot balances
//!   where its law sees zero. The observer of [`OffsetObserver`] (the firmware's
//!   `accel_bias`) estimates that offset from the encoders after odometry, and the pitch
//!   the laws see is `θ̂ − δ̂`; odometry keeps the filter's pitch.
//! - **Velocities.** Backward differences over one sample, `ẋ̂ = (x̂_k − x̂_{k−1})/Ts` and
//!   likewise `δ̇̂`; zero at the first sample. Unfiltered, as a firmware would first write it:
//!   one encoder count is `R·2π/counts_per_rev` (0.22 mm on the bundled spec), i.e. 0.044 m/s
//!   of velocity quantization at 200 Hz.

use design::gains::KalmanDesign;
use model_spec::Spec;
use model_spec::flat::{Arithmetic, FlatProgram, Registers, Signature};
use model_spec::spec::{AccelBiasObserver, GRAVITY};

use crate::VerifyError;
use crate::controller::StateEstimate;
use crate::plant::Layout;
use crate::sensors::{Adc, EncoderGeometry, SensorReadings};

/// How the accelerometer angle accounts for the base's acceleration.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Compensation {
    /// The plain `atan2(a_x, a_z)`.
    Off,
    /// The model's `ẍ` under the previous torque added back first.
    #[default]
    Model,
}

/// The spec's `ẍ` equation, compiled, for the compensation.
#[derive(Clone, Debug)]
pub struct AccelerationModel {
    program: FlatProgram,
    registers: Registers<f64>,
    layout: Layout,
    variables: Vec<f64>,
    /// The floor of the compensated up-axis acceleration (`estimator.accel_z_floor`), m/s².
    up_floor: f64,
    /// The chord step's gain `1/(1 − A41/g)` of the first-sample solve.
    chord_gain: f64,
}

/// The chord steps of the first-sample solve (the design's choice: converged well below
/// the filter's own error from 20°).
pub const INITIAL_CHORD_STEPS: usize = 6;

impl AccelerationModel {
    /// Compiles the spec's `x_dot` equation with the nominal parameters.
    pub fn new(spec: &Spec) -> Result<AccelerationModel, VerifyError> {
        let layout = Layout::of(spec)?;
        let names: Vec<&str> = spec
            .states
            .iter()
            .map(|s| s.name.as_str())
            .chain(spec.inputs.iter().map(|u| u.name.as_str()))
            .collect();
        let x_ddot = spec.expand(&spec.states[layout.x_dot].derivative);
        let nominal = |name: &str| spec.parameter(name);
        let signature = Signature::new(&names).with_constants(&nominal);
        let program = FlatProgram::compile(&[x_ddot], &signature, Arithmetic::Fused)?;
        let registers = program.registers(&[])?;
        let gravity = spec
            .parameter(GRAVITY)
            .ok_or_else(|| VerifyError::MissingParameter(GRAVITY.into()))?;
        let a41 = spec
            .linearize_upright()
            .map_err(VerifyError::Design)?
            .a
            .get(layout.x_dot)
            .and_then(|row| row.get(layout.theta))
            .copied()
            .unwrap_or(f64::NAN);
        let chord_gain = 1.0 / (1.0 - a41 / gravity);
        if !(chord_gain.is_finite() && gravity > 0.0) {
            return Err(VerifyError::Design(format!(
                "the first-sample solve needs 1 - A41/g != 0, got A41 = {a41}, g = {gravity}"
            )));
        }
        Ok(AccelerationModel {
            program,
            registers,
            layout,
            variables: vec![0.0; names.len()],
            up_floor: spec.estimator.accel_z_floor,
            chord_gain,
        })
    }

    /// `ẍ` at an estimate with the torques `(C, Cd)`, or `None` where it cannot be evaluated.
    pub fn eval(&mut self, estimate: &StateEstimate, total: f64, difference: f64) -> Option<f64> {
        let l = self.layout;
        self.variables.iter_mut().for_each(|v| *v = 0.0);
        self.variables[l.theta] = estimate.theta;
        self.variables[l.theta_dot] = estimate.theta_dot;
        self.variables[l.x] = estimate.x;
        self.variables[l.x_dot] = estimate.x_dot;
        if let Some(i) = l.delta {
            self.variables[i] = estimate.delta;
        }
        if let Some(i) = l.delta_dot {
            self.variables[i] = estimate.delta_dot;
        }
        self.variables[l.n_states + l.total] = total;
        if let Some(i) = l.difference {
            self.variables[l.n_states + i] = difference;
        }
        let mut out = [0.0];
        self.program
            .eval(&mut self.registers, &self.variables, &mut out)
            .ok()?;
        Some(out[0])
    }
}

/// The decoding constants the estimator needs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SensorDecoding {
    /// The gyro's ADC.
    pub gyro: Adc,
    /// The accelerometer's ADC.
    pub accelerometer: Adc,
    /// The encoders (with the nominal `R`, `D`).
    pub encoders: EncoderGeometry,
}

/// The observer of the pitch estimate's offset (`estimator.accel_bias_poles`), as the
/// firmware's `accel_bias` runs it ([`AccelBiasObserver`] gives the law): the integral p
/// of the corrected pitch tracks `q = c_v·ẋ + c_w·θ̇`, and the discrepancy, clamped and
/// weighted near upright, moves the offset estimate. Every clamp is the firmware's.
#[derive(Clone, Debug)]
struct OffsetObserver {
    law: AccelBiasObserver,
    /// p is held within ± this ([`AccelBiasObserver::q_bound`]).
    q_bound: f64,
    /// The declared pitch range, which the corrected pitch is held to.
    theta_range: [f64; 2],
    integral: f64,
    offset: f64,
}

impl OffsetObserver {
    fn new(spec: &Spec, law: &AccelBiasObserver) -> OffsetObserver {
        let range = |name: &str| {
            spec.state_index(name)
                .map_or([0.0, 0.0], |i| spec.states[i].range)
        };
        OffsetObserver {
            law: law.clone(),
            q_bound: law.q_bound(range("x_dot"), range("theta_dot")),
            theta_range: range("theta"),
            integral: 0.0,
            offset: 0.0,
        }
    }

    /// Back to power-up: no integral, no offset.
    fn reset(&mut self) {
        self.integral = 0.0;
        self.offset = 0.0;
    }

    /// The pitch with the offset removed; the observer steps to the next sample.
    fn correct(&mut self, theta: f64, theta_dot: f64, x_dot: f64, ts: f64) -> f64 {
        let law = &self.law;
        let q = law.velocity_weight * x_dot + law.rate_weight * theta_dot;
        let discrepancy = q - self.integral;
        let learned = discrepancy.clamp(-law.discrepancy_limit, law.discrepancy_limit);
        let scaled = theta / law.window;
        let weight = (1.0 - scaled * scaled).clamp(0.0, 1.0);
        let corrected = (theta - self.offset).clamp(self.theta_range[0], self.theta_range[1]);
        self.integral = (self.integral + ts * corrected + ts * law.discrepancy_gain * discrepancy)
            .clamp(-self.q_bound, self.q_bound);
        self.offset = (self.offset - ts * law.offset_gain * weight * learned)
            .clamp(-law.offset_limit, law.offset_limit);
        corrected
    }
}

/// The float estimator.
#[derive(Clone, Debug)]
pub struct Estimator {
    decoding: SensorDecoding,
    ts: f64,
    gain: [f64; 2],
    /// The bias estimate is held within ± this (`estimator.bias_limit`), rad/s.
    bias_limit: f64,
    started: bool,
    theta: f64,
    bias: f64,
    counts: [i64; 2],
    raw: [u32; 2],
    x: f64,
    delta: f64,
    last: StateEstimate,
    compensation: Option<AccelerationModel>,
    /// The accelerometer-bias observer, when the spec has one.
    offset: Option<OffsetObserver>,
}

impl Estimator {
    /// An estimator with the design's Kalman gain, its bias estimate held within
    /// `±estimator.bias_limit` and its sample time `spec`'s.
    /// `compensation`: the model for [`Compensation::Model`], `None` for the plain filter.
    /// `spec`'s accelerometer-bias observer runs after odometry when it has one.
    pub fn new(
        spec: &Spec,
        decoding: SensorDecoding,
        kalman: &KalmanDesign,
        compensation: Option<AccelerationModel>,
    ) -> Result<Estimator, VerifyError> {
        let ts = spec.target.sample_time;
        let bias_limit = spec.estimator.bias_limit;
        let offset = spec
            .estimator
            .accel_bias
            .as_ref()
            .map(|law| OffsetObserver::new(spec, law));
        let gain = match kalman.gain.as_slice() {
            &[l_theta, l_bias] if l_theta.is_finite() && l_bias.is_finite() => [l_theta, l_bias],
            other => {
                return Err(VerifyError::Design(format!(
                    "the Kalman gain must be two finite numbers [L_theta, L_bias], got {other:?}"
                )));
            }
        };
        if !(ts.is_finite() && ts > 0.0) {
            return Err(VerifyError::Design(format!(
                "the sample time must be positive, got {ts}"
            )));
        }
        if !(bias_limit.is_finite() && bias_limit > 0.0) {
            return Err(VerifyError::Design(format!(
                "the bias limit must be positive, got {bias_limit}"
            )));
        }
        Ok(Estimator {
            decoding,
            ts,
            gain,
            bias_limit,
            started: false,
            theta: 0.0,
            bias: 0.0,
            counts: [0; 2],
            raw: [0; 2],
            x: 0.0,
            delta: 0.0,
            last: StateEstimate::default(),
            compensation,
            offset,
        })
    }

    /// Back to power-up.
    pub fn reset(&mut self) {
        self.started = false;
        self.theta = 0.0;
        self.bias = 0.0;
        self.counts = [0; 2];
        self.raw = [0; 2];
        self.x = 0.0;
        self.delta = 0.0;
        self.last = StateEstimate::default();
        if let Some(observer) = self.offset.as_mut() {
            observer.reset();
        }
    }

    /// The last estimate.
    pub fn last(&self) -> StateEstimate {
        self.last
    }

    /// Whether the accelerometer is compensated.
    pub fn compensation(&self) -> Compensation {
        if self.compensation.is_some() {
            Compensation::Model
        } else {
            Compensation::Off
        }
    }

    /// The plain accelerometer angle of a sample, `atan2(a_x, a_z)`.
    pub fn accelerometer_angle(&self, readings: &SensorReadings) -> f64 {
        let ax = self.decoding.accelerometer.decode(readings.accel_x);
        let az = self.decoding.accelerometer.decode(readings.accel_z);
        (ax + 0.0).atan2(az)
    }

    /// The accelerometer angle with the base acceleration of the model at `around` (pitch,
    /// the other states from the last estimate) added back; the plain angle without a model
    /// or where the model fails.
    fn compensated_angle(
        &mut self,
        readings: &SensorReadings,
        around: &StateEstimate,
        torques: (f64, f64),
    ) -> f64 {
        let plain = self.accelerometer_angle(readings);
        let Some(model) = self.compensation.as_mut() else {
            return plain;
        };
        let Some(x_ddot) = model.eval(around, torques.0, torques.1) else {
            return plain;
        };
        let ax = self.decoding.accelerometer.decode(readings.accel_x);
        let az = self.decoding.accelerometer.decode(readings.accel_z);
        let (sin, cos) = around.theta.sin_cos();
        let up = (az - x_ddot * sin).max(model.up_floor);
        let angle = (ax + x_ddot * cos + 0.0).atan2(up);
        if angle.is_finite() { angle } else { plain }
    }

    /// The first sample's angle at rest: [`INITIAL_CHORD_STEPS`] chord steps on
    /// `θ_acc(θ) − θ` from 0 with `θ̇ = 0` and no torque; the plain angle without a model.
    fn initial_angle(&mut self, readings: &SensorReadings) -> f64 {
        let plain = self.accelerometer_angle(readings);
        let Some(gain) = self.compensation.as_ref().map(|model| model.chord_gain) else {
            return plain;
        };
        let mut theta = 0.0;
        for _ in 0..INITIAL_CHORD_STEPS {
            let at = StateEstimate {
                theta,
                ..StateEstimate::default()
            };
            let residual = self.compensated_angle(readings, &at, (0.0, 0.0)) - theta;
            theta += gain * residual;
        }
        if theta.is_finite() { theta } else { plain }
    }

    /// One sample in, the estimate out; `torques` is `(C, Cd)` as commanded at the previous
    /// sample (zero at the first), for the compensation.
    pub fn update(&mut self, readings: &SensorReadings, torques: (f64, f64)) -> StateEstimate {
        let encoders = self.decoding.encoders;
        let omega = self.decoding.gyro.decode(readings.gyro);
        let raw = [readings.encoder_left, readings.encoder_right];
        if !self.started {
            // The prior of the first sample; the sample itself is filtered below.
            self.theta = self.initial_angle(readings);
            self.bias = 0.0;
            // Sign-extend the first reading: a small count read from a wrapped register.
            self.counts = raw.map(|value| encoders.difference(value, 0));
            self.raw = raw;
        }
        let prior = self.theta + self.ts * (omega - self.bias);
        let around = StateEstimate {
            theta: prior,
            theta_dot: omega - self.bias,
            ..self.last
        };
        let theta_acc = self.compensated_angle(readings, &around, torques);
        let innovation = theta_acc - prior;
        self.theta = prior + self.gain[0] * innovation;
        // The rate uses this sample's corrected bias; the stored one is held to its limit.
        let bias = self.bias + self.gain[1] * innovation;
        self.bias = bias.clamp(-self.bias_limit, self.bias_limit);
        for (count, (&new, old)) in self.counts.iter_mut().zip(raw.iter().zip(self.raw)) {
            *count += encoders.difference(new, old);
        }
        self.raw = raw;
        let per_count = encoders.radians_per_count();
        let phi_left = self.counts[0] as f64 * per_count;
        let phi_right = self.counts[1] as f64 * per_count;
        let x = encoders.wheel_radius * ((phi_left + phi_right) / 2.0 + self.theta);
        let delta = encoders.wheel_radius * (phi_right - phi_left) / encoders.track;
        let (x_dot, delta_dot) = if self.started {
            ((x - self.x) / self.ts, (delta - self.delta) / self.ts)
        } else {
            (0.0, 0.0)
        };
        self.started = true;
        self.x = x;
        self.delta = delta;
        let theta_dot = omega - bias;
        let theta = match self.offset.as_mut() {
            Some(observer) => observer.correct(self.theta, theta_dot, x_dot, self.ts),
            None => self.theta,
        };
        self.last = StateEstimate {
            theta,
            theta_dot,
            x,
            x_dot,
            delta,
            delta_dot,
            gyro_bias: self.bias,
        };
        self.last
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn bundled_observer() -> (Spec, AccelBiasObserver) {
        let spec = match Spec::bundled() {
            Ok(spec) => spec,
            Err(diagnostics) => panic!("the bundled spec must validate:\n{diagnostics}"),
        };
        let Some(law) = spec.estimator.accel_bias.clone() else {
            panic!("the bundled spec declares estimator.accel_bias_poles");
        };
        (spec, law)
    }

    /// At rest (θ = 0, θ̇ = ẋ = 0) the filter reads the offset δ, and the observer must
    /// learn exactly δ: the corrected pitch goes to 0 for every offset within its limit.
    #[test]
    fn at_rest_the_offset_estimate_converges_to_the_offset() {
        let (spec, law) = bundled_observer();
        let ts = spec.target.sample_time;
        for fraction in [-0.9, -0.5, 0.1, 0.5, 0.9] {
            let offset = fraction * law.offset_limit;
            let mut observer = OffsetObserver::new(&spec, &law);
            let mut corrected = offset;
            // 20 s: many times the slower error pole's time constant.
            for _ in 0..(20.0 / ts) as usize {
                corrected = observer.correct(offset, 0.0, 0.0, ts);
            }
            assert!(
                corrected.abs() < 1e-6 * law.offset_limit
                    && (observer.offset - offset).abs() < 1e-6 * law.offset_limit,
                "offset {offset}: corrected pitch {corrected}, estimate {}",
                observer.offset
            );
        }
    }

    /// The weights make q's rate the pitch whatever the torque, on the balance plant
    /// linearized at upright: `c_v·∂ẍ/∂C + c_w·∂θ̈/∂C = 0` and `c_v·∂ẍ/∂θ + c_w·∂θ̈/∂θ = 1`.
    #[test]
    fn the_observed_combination_has_the_pitch_as_its_rate_whatever_the_torque() {
        let (spec, law) = bundled_observer();
        let linear = match spec.linearize_upright() {
            Ok(linear) => linear,
            Err(error) => panic!("the bundled spec linearizes: {error}"),
        };
        let index = |name: &str| match spec.state_index(name) {
            Some(i) => i,
            None => panic!("no state {name}"),
        };
        let Some(torque) = spec.input_index("C") else {
            panic!("no input C");
        };
        let (theta, rate, velocity) = (index("theta"), index("theta_dot"), index("x_dot"));
        let through_torque = law.velocity_weight * linear.b[velocity][torque]
            + law.rate_weight * linear.b[rate][torque];
        let through_pitch = law.velocity_weight * linear.a[velocity][theta]
            + law.rate_weight * linear.a[rate][theta];
        assert!(through_torque.abs() < 1e-12, "torque term {through_torque}");
        assert!(
            (through_pitch - 1.0).abs() < 1e-12,
            "pitch term {through_pitch}"
        );
    }

    /// Away from upright the offset does not move: the weight is 0 beyond the window.
    #[test]
    fn beyond_the_window_the_offset_is_not_learned() {
        let (spec, law) = bundled_observer();
        let ts = spec.target.sample_time;
        let mut observer = OffsetObserver::new(&spec, &law);
        for _ in 0..1000 {
            observer.correct(1.5 * law.window, 0.0, 0.0, ts);
        }
        assert_eq!(observer.offset, 0.0);
    }
}
