//! Every part of the firmware as a real-valued [`Program`], written from the spec and the
//! design: the Kalman filter, odometry, the four pitch laws, the position and yaw PDs, and
//! the torque split.
//!
//! Conventions, shared with the spec header:
//! - u = −K·x; with e = ref − measured, torque = −(gain · e).
//! - θ > 0 leans toward +x; C > 0 accelerates the wheels toward +x.
//! - The accelerometer reads specific force on the body axes, signed as the paper's
//!   atan2(a_x, a_z) = θ needs: a_x = g·sinθ − ẍ·cosθ, a_z = g·cosθ + ẍ·sinθ. The filter adds
//!   back the base acceleration ẍ̂ the spec's `x_dot` equation predicts at (θ⁻, θ̇̂, C_prev)
//!   before it takes the angle: with the plain angle the closed loop is unstable (the robot
//!   accelerates to recover, which the accelerometer reads as the opposite lean).
//! - The encoders count the wheel angle relative to the body: x = R·(φ_rel + θ),
//!   δ = R·(φ_R − φ_L)/D.
//! - The position loop's torque C_X is added to the pitch torque C_T by the `Balancer`
//!   (`combine = "additive"`), or left out (`"printed"`: the paper's eq. 16/25, where it
//!   cancels itself).
//!
//! The reference ranges that are not spec entries are constants here, each with its reason.

use design::DesignReport;
use model_spec::Spec;
use model_spec::expr::{Expr, parse};
use model_spec::interval::Interval;

use crate::program::{
    Binding, InputKind, InputSignal, Output, Program, StateUpdate, StateVariable,
};

/// The largest lean the forward/backward commands may ask, rad. The `Balancer` clamps
/// commands to it; it bounds the range analysis of every pitch law.
pub const THETA_REF_LIMIT: f64 = 0.1;

/// The floor on the compensated up-axis acceleration before the accelerometer angle is
/// taken, m/s² (0.2 g). Upright within the declared pitch range it is never reached (a_z
/// is about g·cosθ); it keeps atan2 away from its singular point, so that the angle and its
/// error bound stay finite for every ADC code, including sensor faults and free fall.
pub const ACCEL_Z_FLOOR: f64 = 1.96;

/// Chord steps of the first-sample pitch estimate (see `kalman_init`).
pub const INIT_CHORD_STEPS: usize = 6;

/// Analysis pieces of `kalman_init` along its input θ_raw.
const INIT_SPLITS: usize = 1024;

/// The largest yaw-rate command, rad/s (the spec's `delta_dot` range bounds it too).
pub const YAW_RATE_LIMIT: f64 = 2.0;

/// How far the yaw reference may run ahead of the heading before it is held, rad.
pub const YAW_ERROR_LIMIT: f64 = 1.0;

/// Why the firmware could not be written from this spec and design.
#[derive(Debug, thiserror::Error)]
pub enum FirmwareError {
    /// The design is missing a piece the firmware needs.
    #[error("{part}: {reason}")]
    Design {
        /// Which part of the firmware.
        part: String,
        /// What is missing.
        reason: String,
    },
    /// The dynamics do not have the form the nonlinear laws need.
    #[error("{part}: {reason}")]
    Dynamics {
        /// Which law.
        part: String,
        /// What is wrong.
        reason: String,
    },
}

/// The real-valued firmware: one program per module.
#[derive(Clone, Debug)]
pub struct Firmware {
    /// The modules, in the order the `Balancer` runs them.
    pub programs: Vec<Program>,
}

/// Writes every module of the firmware for a spec and its design.
pub fn firmware(spec: &Spec, design: &DesignReport) -> Result<Firmware, FirmwareError> {
    let writer = Writer { spec, design };
    let mut programs = vec![
        writer.accel_angle(),
        writer.kalman_init()?,
        writer.kalman()?,
        writer.odometry(),
    ];
    if spec.controllers.pole_placement.is_some() {
        programs.push(writer.pole_placement()?);
    }
    if spec.controllers.position.is_some() {
        programs.push(writer.position());
    }
    if spec.controllers.pid.is_some() {
        programs.push(writer.pid());
    }
    if spec.controllers.backstepping.is_some() {
        programs.push(writer.backstepping()?);
    }
    if spec.controllers.sliding_mode.is_some() {
        programs.push(writer.sliding_mode()?);
    }
    if spec.controllers.yaw.is_some() {
        programs.push(writer.yaw());
    }
    programs.push(writer.torque_split());
    Ok(Firmware { programs })
}

struct Writer<'a> {
    spec: &'a Spec,
    design: &'a DesignReport,
}

/// Parses an expression this module writes itself; a failure is a bug in this file.
fn expr(text: &str) -> Expr {
    match parse(text) {
        Ok(parsed) => parsed.expr,
        // The texts below are fixed templates over numbers printed with `{:?}`, which always
        // re-parse; an error here cannot come from user input.
        Err(error) => Expr::Var(format!("__internal_parse_error: {error} in `{text}`")),
    }
}

fn interval(lo: f64, hi: f64) -> Interval {
    Interval::new(lo.min(hi), hi.max(lo)).unwrap_or(Interval::point(0.0))
}

fn symmetric(limit: f64) -> Interval {
    interval(-limit.abs(), limit.abs())
}

fn quantity(name: &str, range: Interval, unit: &str, doc: &str) -> InputSignal {
    InputSignal {
        name: name.into(),
        range,
        kind: InputKind::Quantity,
        unit: unit.into(),
        doc: doc.into(),
    }
}

fn binding(name: &str, text: &str, unit: &str, doc: &str) -> Binding {
    Binding {
        name: name.into(),
        expr: expr(text),
        unit: unit.into(),
        doc: doc.into(),
    }
}

fn output(name: &str, text: &str, unit: &str, doc: &str) -> Output {
    Output {
        name: name.into(),
        expr: expr(text),
        unit: unit.into(),
        doc: doc.into(),
    }
}

impl Writer<'_> {
    fn state_range(&self, name: &str) -> Interval {
        self.spec
            .state_index(name)
            .map(|i| interval(self.spec.states[i].range[0], self.spec.states[i].range[1]))
            .unwrap_or(Interval::point(0.0))
    }

    fn input_range(&self, name: &str) -> Interval {
        self.spec
            .input_index(name)
            .map(|i| interval(self.spec.inputs[i].range[0], self.spec.inputs[i].range[1]))
            .unwrap_or(Interval::point(0.0))
    }

    fn ts(&self) -> f64 {
        self.spec.target.sample_time
    }

    /// The pitch inputs every pitch law takes: θ, θ̇ and θ_ref.
    fn pitch_inputs(&self, origin: &str) -> Vec<InputSignal> {
        vec![
            quantity(
                "theta",
                self.state_range("theta"),
                "rad",
                &format!("estimated pitch angle (Kalman filter), for {origin}"),
            ),
            quantity(
                "theta_dot",
                self.state_range("theta_dot"),
                "rad/s",
                "estimated pitch rate (gyro minus estimated bias)",
            ),
            quantity(
                "theta_ref",
                symmetric(THETA_REF_LIMIT),
                "rad",
                "pitch reference: 0 to balance, +-lean to move forward or backward",
            ),
        ]
    }

    /// The torque limits of C as a clamp expression around `inner`.
    fn clamp_torque(&self, inner: &str) -> String {
        let range = self.input_range("C");
        format!("clamp({inner}, {:?}, {:?})", range.lo, range.hi)
    }

    /// `clamp(numerator/denominator)` to the torque limits, written as
    /// `clamp(clamp(n, −L·|d|, L·|d|)/d)` with L the larger limit: the same function (the
    /// inner clamp only cuts quotients the outer clamp cuts anyway), but the division sees
    /// a numerator bounded by L·|d| instead of its whole range, which is what bounds the
    /// quotient's sensitivity to the error of `d`.
    fn clamped_quotient(&self, numerator: &str, denominator: &str) -> String {
        let range = self.input_range("C");
        let limit = range.lo.abs().max(range.hi.abs());
        self.clamp_torque(&format!(
            "clamp({numerator}, -{limit:?}*abs({denominator}), {limit:?}*abs({denominator}))/{denominator}"
        ))
    }

    /// f(θ, θ̇) = θ̈|_{C=0} and g(θ) = ∂θ̈/∂C from the spec's dynamics, nominal parameters.
    fn affine_pitch_dynamics(&self, part: &str) -> Result<(Expr, Expr), FirmwareError> {
        let dynamics_error = |reason: String| FirmwareError::Dynamics {
            part: part.into(),
            reason,
        };
        let index = self
            .spec
            .state_index("theta_dot")
            .ok_or_else(|| dynamics_error("the spec has no `theta_dot` state".into()))?;
        let expanded = self.spec.expand(&self.spec.states[index].derivative);
        let numeric = expanded.substitute(&|name: &str| self.spec.parameter(name).map(Expr::Num));
        let g = numeric
            .derivative("C")
            .map_err(|error| dynamics_error(format!("d(theta_ddot)/dC: {error}")))?
            .simplify();
        let curvature = g
            .derivative("C")
            .map_err(|error| dynamics_error(error.to_string()))?
            .simplify();
        if curvature != Expr::Num(0.0) {
            return Err(dynamics_error(format!(
                "theta_ddot is not affine in C (d2/dC2 = {curvature}); the laws divide by g = d(theta_ddot)/dC"
            )));
        }
        let f = numeric
            .substitute(&|name: &str| (name == "C").then_some(Expr::Num(0.0)))
            .simplify();
        for (name, term) in [("f", &f), ("g", &g)] {
            let stray: Vec<String> = term
                .free_variables()
                .into_iter()
                .filter(|v| v != "theta" && v != "theta_dot")
                .collect();
            if !stray.is_empty() {
                return Err(dynamics_error(format!(
                    "{name} depends on {} besides theta and theta_dot; the pitch laws cannot evaluate it",
                    stray.join(", ")
                )));
            }
        }
        Ok((f, g))
    }

    /// The spec's `x_dot` equation with θ, θ̇ and C replaced by the given expressions,
    /// nominal parameters: the base acceleration the accelerometer compensation adds back.
    fn base_acceleration(
        &self,
        theta: Expr,
        rate: Expr,
        torque: Expr,
    ) -> Result<Expr, FirmwareError> {
        let error = |reason: String| FirmwareError::Dynamics {
            part: "kalman".into(),
            reason,
        };
        let index = self
            .spec
            .state_index("x_dot")
            .ok_or_else(|| error("the spec has no `x_dot` state".into()))?;
        let expanded = self.spec.expand(&self.spec.states[index].derivative);
        let numeric = expanded.substitute(&|name: &str| self.spec.parameter(name).map(Expr::Num));
        let stray: Vec<String> = numeric
            .free_variables()
            .into_iter()
            .filter(|v| !matches!(v.as_str(), "theta" | "theta_dot" | "C"))
            .collect();
        if !stray.is_empty() {
            return Err(error(format!(
                "the accelerometer compensation evaluates x_ddot from theta, theta_dot and C only, but it depends on {}",
                stray.join(", ")
            )));
        }
        Ok(numeric
            .substitute(&|name: &str| match name {
                "theta" => Some(theta.clone()),
                "theta_dot" => Some(rate.clone()),
                "C" => Some(torque.clone()),
                _ => None,
            })
            .simplify())
    }

    /// The chord slope of the first-sample angle iteration: the derivative of
    /// θ ↦ θ_acc(θ) − θ at upright, 1 − A41/g (A41 = ∂ẍ/∂θ at upright).
    fn init_chord_slope(&self) -> f64 {
        let a41 = self
            .design
            .linearization
            .a
            .get(self.spec.state_index("x_dot").unwrap_or(0))
            .and_then(|row| row.get(self.spec.state_index("theta").unwrap_or(0)))
            .copied()
            .unwrap_or(0.0);
        1.0 - a41 / self.gravity()
    }

    /// The largest |θ_raw| the floored atan2 can give, atan(full scale / ACCEL_Z_FLOOR)
    /// (< π/2), with a margin for the table's error: `kalman_init`'s declared input range.
    fn accel_angle_limit(&self) -> f64 {
        (self.spec.sensors.accelerometer.full_scale / ACCEL_Z_FLOOR).atan() + 1e-3
    }

    fn gravity(&self) -> f64 {
        self.spec.parameter("g").unwrap_or(9.80665)
    }

    // ---- estimation --------------------------------------------------------------------

    fn kalman(&self) -> Result<Program, FirmwareError> {
        let kalman = self
            .design
            .kalman
            .as_ref()
            .ok_or_else(|| FirmwareError::Design {
                part: "kalman".into(),
                reason: "the design has no Kalman gain".into(),
            })?;
        let (l_theta, l_bias) = match kalman.gain.as_slice() {
            [l_theta, l_bias] => (*l_theta, *l_bias),
            _ => {
                return Err(FirmwareError::Design {
                    part: "kalman".into(),
                    reason: "the Kalman gain is not [L_theta, L_bias]".into(),
                });
            }
        };
        let sensors = &self.spec.sensors;
        let gyro_mid = f64::from(1u32 << (sensors.gyro.adc_bits - 1));
        let accel_mid = f64::from(1u32 << (sensors.accelerometer.adc_bits - 1));
        let gyro_scale = sensors.gyro.full_scale / gyro_mid;
        let accel_scale = sensors.accelerometer.full_scale / accel_mid;
        let ts = self.ts();
        let code = |name: &str, bits: u32, doc: &str| InputSignal {
            name: name.into(),
            range: interval(0.0, f64::from((1u32 << bits) - 1)),
            kind: InputKind::RawCode {
                bits: 16,
                unsigned: true,
            },
            unit: "LSB".into(),
            doc: doc.into(),
        };
        let bias_limit = 2.0 * sensors.gyro.bias.max(0.01);
        Ok(Program {
            name: "kalman".into(),
            doc: "Steady-state angle / gyro-bias Kalman filter: predict with the bias-corrected gyro, correct with the accelerometer angle atan2(a_x, a_z) after adding back the base acceleration the model predicts from the previous torque.".into(),
            origin: "estimator, sensors.gyro, sensors.accelerometer".into(),
            inputs: vec![
                code("gyro_code", sensors.gyro.adc_bits, "gyro ADC code, offset binary (sensors.gyro)"),
                code("accel_x_code", sensors.accelerometer.adc_bits, "accelerometer forward-axis ADC code (sensors.accelerometer)"),
                code("accel_z_code", sensors.accelerometer.adc_bits, "accelerometer up-axis ADC code (sensors.accelerometer)"),
                quantity("torque_prev", self.input_range("C"), "N*m", "total torque C commanded at the previous sample, for the accelerometer compensation"),
            ],
            states: vec![
                StateVariable {
                    name: "theta".into(),
                    range: self.state_range("theta"),
                    initial: 0.0,
                    bits: 32,
                    unit: "rad".into(),
                    doc: "pitch estimate θ̂ (states.theta range)".into(),
                },
                StateVariable {
                    name: "bias".into(),
                    range: symmetric(bias_limit),
                    initial: 0.0,
                    bits: 32,
                    unit: "rad/s".into(),
                    doc: "gyro bias estimate b̂, kept within twice sensors.gyro.bias".into(),
                },
            ],
            bindings: vec![
                binding("omega", &format!("(gyro_code - {gyro_mid:?})*{gyro_scale:?}"), "rad/s", "gyro rate from its ADC code"),
                binding("accel_x", &format!("(accel_x_code - {accel_mid:?})*{accel_scale:?}"), "m/s^2", "forward-axis specific force"),
                binding("accel_z", &format!("(accel_z_code - {accel_mid:?})*{accel_scale:?}"), "m/s^2", "up-axis specific force"),
                binding("rate", "omega - bias", "rad/s", "bias-corrected pitch rate"),
                binding("theta_pred", &format!("theta + {ts:?}*rate"), "rad", "predicted pitch, θ⁻ = θ̂ + Ts·(ω − b̂)"),
                Binding {
                    name: "x_ddot".into(),
                    expr: self.base_acceleration(Expr::var("theta_pred"), Expr::var("rate"), Expr::var("torque_prev"))?,
                    unit: "m/s^2".into(),
                    doc: "base acceleration predicted by dynamics.x_dot at (θ⁻, θ̇̂, C_prev)".into(),
                },
                binding("theta_acc", &format!("atan2(accel_x + x_ddot*cos(theta_pred), max(accel_z - x_ddot*sin(theta_pred), {ACCEL_Z_FLOOR:?}))"), "rad", "accelerometer pitch angle with the predicted base acceleration added back (a_z floored at ACCEL_Z_FLOOR)"),
                binding("innovation", "theta_acc - theta_pred", "rad", "accelerometer angle minus prediction"),
                binding("theta_new", &format!("theta_pred + {l_theta:?}*innovation"), "rad", "corrected pitch, θ̂⁺ = θ⁻ + L_θ·ν (kalman.gain[0])"),
                binding("bias_new", &format!("bias + {l_bias:?}*innovation"), "rad/s", "corrected bias, b̂⁺ = b̂ + L_b·ν (kalman.gain[1])"),
            ],
            outputs: vec![
                output("theta", &format!("clamp(theta_new, {:?}, {:?})", self.state_range("theta").lo, self.state_range("theta").hi), "rad", "pitch estimate"),
                output("theta_dot", &format!("clamp(omega - bias_new, {:?}, {:?})", self.state_range("theta_dot").lo, self.state_range("theta_dot").hi), "rad/s", "pitch-rate estimate"),
            ],
            updates: vec![
                StateUpdate { state: "theta".into(), expr: expr("theta_new") },
                StateUpdate { state: "bias".into(), expr: expr("bias_new") },
            ],
            // The compensation's sensitivities vary with θ⁻: bound them piecewise.
            splits: vec![("theta".into(), 16)],
        })
    }

    /// The first sample's pitch, from the accelerometer at rest (θ̇ = 0, C = 0). There the
    /// axle accelerates at h(θ) (dynamics.x_dot), and the reading is the gravity vector
    /// rotated by atan(h/g): atan2(a_x, a_z) = θ − atan2(h(θ), g). The init solves
    /// θ = θ_raw + atan2(h(θ), g) by a fixed number of chord steps from 0 with the slope at
    /// upright, 1 − A41/g (a plain fixed-point iteration diverges: ψ' ≈ A41/g ≈ −2).
    ///
    /// Why this form and not the filter's θ_acc(θ) = θ: θ_raw is computed once and enters
    /// each step additively, so the chord map's slope does not depend on the reading and
    /// stays below 1 over the whole θ range. Rounding errors then shrink from step to step
    /// instead of being amplified by the reading-dependent sensitivity of atan2.
    fn kalman_init(&self) -> Result<Program, FirmwareError> {
        let slope = self.init_chord_slope();
        let g = self.gravity();
        let range = self.state_range("theta");
        let mut bindings = vec![binding(
            "theta_0",
            "0",
            "rad",
            "the chord iteration starts upright",
        )];
        for step in 0..INIT_CHORD_STEPS {
            let current = format!("theta_{step}");
            let acceleration =
                self.base_acceleration(Expr::var(&current), Expr::num(0.0), Expr::num(0.0))?;
            bindings.push(Binding {
                name: format!("x_ddot_{step}"),
                expr: acceleration,
                unit: "m/s^2".into(),
                doc: format!("base acceleration at rest at θ_{step}"),
            });
            bindings.push(binding(
                &format!("theta_acc_{step}"),
                &format!("theta_raw + atan2(x_ddot_{step}, {g:?})"),
                "rad",
                &format!("the at-rest angle the reading implies at θ_{step}"),
            ));
            bindings.push(binding(
                &format!("theta_{}", step + 1),
                &format!(
                    "clamp({current} + (theta_acc_{step} - {current})*{:?}, {:?}, {:?})",
                    1.0 / slope,
                    range.lo,
                    range.hi
                ),
                "rad",
                &format!("chord step {}", step + 1),
            ));
        }
        Ok(Program {
            name: "kalman_init".into(),
            doc: format!(
                "The Kalman filter's first pitch estimate, from the accelerometer angle at rest: {INIT_CHORD_STEPS} chord steps θ ← θ + (θ_raw + atan2(h(θ), g) − θ)/(1 − A41/g) from 0, where h(θ) is the base acceleration at rest (dynamics.x_dot with θ̇ = 0, C = 0)."
            ),
            origin: "estimator, dynamics.x_dot".into(),
            inputs: vec![quantity(
                "theta_raw",
                symmetric(self.accel_angle_limit()),
                "rad",
                "uncompensated accelerometer angle atan2(a_x, max(a_z, ACCEL_Z_FLOOR)) (accel_angle)",
            )],
            states: Vec::new(),
            bindings,
            outputs: vec![output(
                "theta",
                &format!("theta_{INIT_CHORD_STEPS}"),
                "rad",
                "initial pitch estimate",
            )],
            updates: Vec::new(),
            // The chord steps' ranges (and so the sensitivities the error bound uses) are
            // only as tight as the piece of θ_raw they start from.
            splits: vec![("theta_raw".into(), INIT_SPLITS)],
        })
    }

    /// The uncompensated accelerometer angle for the first sample (see `kalman_init`).
    fn accel_angle(&self) -> Program {
        let sensors = &self.spec.sensors;
        let accel_mid = f64::from(1u32 << (sensors.accelerometer.adc_bits - 1));
        let accel_scale = sensors.accelerometer.full_scale / accel_mid;
        let code = |name: &str, doc: &str| InputSignal {
            name: name.into(),
            range: interval(0.0, f64::from((1u32 << sensors.accelerometer.adc_bits) - 1)),
            kind: InputKind::RawCode {
                bits: 16,
                unsigned: true,
            },
            unit: "LSB".into(),
            doc: doc.into(),
        };
        Program {
            name: "accel_angle".into(),
            doc: "The accelerometer's pitch angle without compensation, atan2(a_x, max(a_z, ACCEL_Z_FLOOR)): the first sample's input to kalman_init.".into(),
            origin: "sensors.accelerometer".into(),
            inputs: vec![
                code("accel_x_code", "accelerometer forward-axis ADC code (sensors.accelerometer)"),
                code("accel_z_code", "accelerometer up-axis ADC code (sensors.accelerometer)"),
            ],
            states: Vec::new(),
            bindings: vec![
                binding("accel_x", &format!("(accel_x_code - {accel_mid:?})*{accel_scale:?}"), "m/s^2", "forward-axis specific force"),
                binding("accel_z", &format!("(accel_z_code - {accel_mid:?})*{accel_scale:?}"), "m/s^2", "up-axis specific force"),
            ],
            outputs: vec![output(
                "theta_raw",
                &format!("atan2(accel_x, max(accel_z, {ACCEL_Z_FLOOR:?}))"),
                "rad",
                "uncompensated accelerometer angle (a_z floored at ACCEL_Z_FLOOR)",
            )],
            updates: Vec::new(),
            splits: Vec::new(),
        }
    }

    fn odometry(&self) -> Program {
        let r = self.spec.parameter("R").unwrap_or(0.0);
        let d = self.spec.parameter("D").unwrap_or(1.0);
        let counts = f64::from(self.spec.sensors.encoders.counts_per_rev);
        let radians_per_count = 2.0 * std::f64::consts::PI / counts;
        let ts = self.ts();
        let x_range = self.state_range("x");
        let delta_range = self.state_range("delta");
        // Relative wheel angle at the edges of the declared x and θ ranges, plus the yaw
        // difference: the accumulated counts the front end saturates to.
        let wheel_limit = ((x_range.mag() / r + self.state_range("theta").mag())
            + delta_range.mag() * d / (2.0 * r))
            / radians_per_count;
        let wheel_limit = wheel_limit.ceil().min(32767.0);
        let wheel = |name: &str, doc: &str| InputSignal {
            name: name.into(),
            range: symmetric(wheel_limit),
            kind: InputKind::RawCode {
                bits: 16,
                unsigned: false,
            },
            unit: "count".into(),
            doc: doc.into(),
        };
        let clamp_state = |name: &str, value: &str| {
            let range = self.state_range(name);
            format!("clamp({value}, {:?}, {:?})", range.lo, range.hi)
        };
        let clamp_rate = |rate: &str, difference: &str| {
            let range = self.state_range(rate);
            format!(
                "clamp({difference}, {:?}, {:?})",
                range.lo * ts,
                range.hi * ts
            )
        };
        let m_per_count = r * radians_per_count / 2.0;
        let rad_per_count = r * radians_per_count / d;
        Program {
            name: "odometry".into(),
            doc: "Wheel counts (relative to the body) to position, heading and their rates: x = R·(φ_rel + θ), δ = R·(φ_R − φ_L)/D, rates by differencing over Ts.".into(),
            origin: "sensors.encoders, parameters.R, parameters.D".into(),
            inputs: vec![
                wheel("wheel_left", "accumulated left-wheel counts since reset (the Balancer's front end unwraps the hardware counter)"),
                wheel("wheel_right", "accumulated right-wheel counts since reset"),
                quantity("theta", self.state_range("theta"), "rad", "estimated pitch angle (Kalman filter)"),
            ],
            states: vec![
                StateVariable { name: "x_prev".into(), range: x_range, initial: 0.0, bits: 32, unit: "m".into(), doc: "position at the previous step".into() },
                StateVariable { name: "delta_prev".into(), range: delta_range, initial: 0.0, bits: 32, unit: "rad".into(), doc: "heading at the previous step".into() },
            ],
            // Written as sums of exact 16×16 products (no sum is narrowed to 16 bits before
            // a multiplication), and each rate as the clamped one-sample difference over Ts:
            // clamp(Δ/Ts, lo, hi) = clamp(Δ, lo·Ts, hi·Ts)/Ts, so the difference is held to
            // the few millimetres a sample can move instead of the whole position range, and
            // the 1/Ts = 200 gain does not amplify a coarse format.
            bindings: vec![
                binding("x_now", &clamp_state("x", &format!("wheel_left*{m_per_count:?} + wheel_right*{m_per_count:?} + {r:?}*theta")), "m", "position x = R·(φ_rel + θ), φ_rel the mean wheel angle relative to the body"),
                binding("delta_now", &clamp_state("delta", &format!("wheel_right*{rad_per_count:?} - wheel_left*{rad_per_count:?}")), "rad", "heading δ = R·(φ_R − φ_L)/D"),
                binding("x_step", &clamp_rate("x_dot", "x_now - x_prev"), "m", "position change over one sample, within the x_dot range times Ts"),
                binding("delta_step", &clamp_rate("delta_dot", "delta_now - delta_prev"), "rad", "heading change over one sample, within the delta_dot range times Ts"),
            ],
            outputs: vec![
                output("x", "x_now", "m", "position"),
                output("x_dot", &format!("x_step*{:?}", 1.0 / ts), "m/s", "velocity by differencing"),
                output("delta", "delta_now", "rad", "heading"),
                output("delta_dot", &format!("delta_step*{:?}", 1.0 / ts), "rad/s", "yaw rate by differencing"),
            ],
            updates: vec![
                StateUpdate { state: "x_prev".into(), expr: expr("x_now") },
                StateUpdate { state: "delta_prev".into(), expr: expr("delta_now") },
            ],
            splits: Vec::new(),
        }
    }

    // ---- pitch laws --------------------------------------------------------------------

    fn pole_placement(&self) -> Result<Program, FirmwareError> {
        let design = self
            .design
            .controllers
            .pole_placement
            .as_ref()
            .ok_or_else(|| FirmwareError::Design {
                part: "pole_placement".into(),
                reason: "the design has no pole-placement gain (see the design report's failures)"
                    .into(),
            })?;
        let [k0, k1, k2, k3] = match design.k.as_slice() {
            [a, b, c, d] => [*a, *b, *c, *d],
            _ => {
                return Err(FirmwareError::Design {
                    part: "pole_placement".into(),
                    reason: format!(
                        "expected a gain on [theta, theta_dot, x, x_dot], got {} entries",
                        design.k.len()
                    ),
                });
            }
        };
        let mut inputs = self.pitch_inputs("controllers.pole_placement");
        inputs.push(quantity(
            "x_error",
            symmetric(2.0 * self.state_range("x").mag()),
            "m",
            "x − x_ref; 0 while the position loop is off",
        ));
        inputs.push(quantity(
            "x_dot",
            self.state_range("x_dot"),
            "m/s",
            "velocity; 0 while the position loop is off",
        ));
        Ok(Program {
            name: "pole_placement".into(),
            doc: "Full-state feedback C = −K·[θ − θ_ref, θ̇, x − x_ref, ẋ], K from Ackermann's formula for the requested poles; its position part −K3·(x − x_ref) − K4·ẋ is clamped like the position loop (controllers.position.clamp_pct), the sum to the torque limits.".into(),
            origin: "controllers.pole_placement".into(),
            inputs,
            states: Vec::new(),
            bindings: Vec::new(),
            outputs: vec![output(
                "torque",
                &self.clamp_torque(&match self.position_clamp() {
                    // The position part is this law's position loop: it takes the same clamp
                    // as the position PD of the other laws (the paper's clamped inner loop).
                    Some(clamp) => format!(
                        "-({k0:?}*(theta - theta_ref) + {k1:?}*theta_dot) + clamp(-({k2:?}*x_error + {k3:?}*x_dot), {:?}, {clamp:?})",
                        -clamp
                    ),
                    None => format!(
                        "-({k0:?}*(theta - theta_ref) + {k1:?}*theta_dot + {k2:?}*x_error + {k3:?}*x_dot)"
                    ),
                }),
                "N*m",
                "total wheel torque C",
            )],
            updates: Vec::new(),
            splits: Vec::new(),
        })
    }

    /// The position loop's torque clamp, ±clamp_pct of the rated torque of both wheels.
    fn position_clamp(&self) -> Option<f64> {
        self.spec
            .controllers
            .position
            .as_ref()
            .map(|p| p.clamp_torque(&self.spec.actuators))
    }

    fn position(&self) -> Program {
        let (kp, kd) = self
            .spec
            .controllers
            .position
            .as_ref()
            .map_or((0.0, 0.0), |p| (p.kp, p.kd));
        let clamp = self.position_clamp().unwrap_or(0.0);
        Program {
            name: "position".into(),
            doc: "Position PD C_X = −(kp·(x_ref − x) + kd·(0 − ẋ)), clamped to ±clamp_pct of the rated torque (the paper's \"wrong-way\" signs).".into(),
            origin: "controllers.position".into(),
            inputs: vec![
                quantity("x_error", symmetric(2.0 * self.state_range("x").mag()), "m", "x − x_ref"),
                quantity("x_dot", self.state_range("x_dot"), "m/s", "velocity"),
            ],
            states: Vec::new(),
            bindings: Vec::new(),
            outputs: vec![output(
                "torque",
                &format!("clamp({kp:?}*x_error + {kd:?}*x_dot, {:?}, {clamp:?})", -clamp),
                "N*m",
                "position torque C_X",
            )],
            updates: Vec::new(),
            splits: Vec::new(),
        }
    }

    fn pid(&self) -> Program {
        let pid = self
            .spec
            .controllers
            .pid
            .clone()
            .unwrap_or(model_spec::spec::Pid {
                kp: 0.0,
                ki: 0.0,
                kd: 0.0,
            });
        let ts = self.ts();
        // Anti-windup: the integral may hold at most the torque range through ki.
        let torque = self.input_range("C").mag();
        let integral_limit = if pid.ki > 0.0 {
            (torque / pid.ki).min(2.0)
        } else {
            1.0
        };
        Program {
            name: "pid".into(),
            doc: "Pitch PID of the multi-loop controller: C_T = −(kp·e + ki·z + kd·ė) with e = θ_ref − θ, ė = −θ̇ (derivative on the measured rate), z⁺ = z + Ts·e, clamped (anti-windup).".into(),
            origin: "controllers.pid".into(),
            inputs: self.pitch_inputs("controllers.pid"),
            states: vec![StateVariable {
                name: "integral".into(),
                range: symmetric(integral_limit),
                initial: 0.0,
                bits: 32,
                unit: "rad*s".into(),
                doc: "integral z of the pitch error, clamped to ±min(C_max/ki, 2) (anti-windup)".into(),
            }],
            bindings: vec![binding("error", "theta_ref - theta", "rad", "pitch error e = θ_ref − θ")],
            outputs: vec![output(
                "torque",
                &self.clamp_torque(&format!("-({:?}*error + {:?}*integral - {:?}*theta_dot)", pid.kp, pid.ki, pid.kd)),
                "N*m",
                "pitch torque C_T",
            )],
            updates: vec![StateUpdate { state: "integral".into(), expr: expr(&format!("integral + {ts:?}*error")) }],
            splits: Vec::new(),
        }
    }

    fn backstepping(&self) -> Result<Program, FirmwareError> {
        let gains =
            self.spec
                .controllers
                .backstepping
                .clone()
                .unwrap_or(model_spec::spec::Backstepping {
                    k1: 1.0,
                    k2: 1.0,
                    c1: 0.0,
                });
        let (f, g) = self.affine_pitch_dynamics("backstepping")?;
        let (k1, k2, c1) = (gains.k1, gains.k2, gains.c1);
        let ts = self.ts();
        let integral_limit = 0.5;
        Ok(Program {
            name: "backstepping".into(),
            doc: "PD-backstepping: e1 = θ_ref − θ, z1 = ∫e1, α = k1·e1 + c1·z1, e2 = α − θ̇, C_T = [(1 + c1 − k1²)·e1 + (k1 + k2)·e2 − k1·c1·z1 − f1 − f2]/g1 with f1 + f2 and g1 from the spec's dynamics, evaluated on the target.".into(),
            origin: "controllers.backstepping, dynamics.theta_dot".into(),
            inputs: self.pitch_inputs("controllers.backstepping"),
            states: vec![StateVariable {
                name: "z1".into(),
                range: symmetric(integral_limit),
                initial: 0.0,
                bits: 32,
                unit: "rad*s".into(),
                doc: "integral of e1, clamped to ±0.5 rad·s (anti-windup)".into(),
            }],
            bindings: vec![
                binding("e1", "theta_ref - theta", "rad", "pitch error e1"),
                binding("e2", &format!("{k1:?}*e1 + {c1:?}*z1 - theta_dot"), "rad/s", "virtual-control error e2 = α − θ̇"),
                Binding { name: "f".into(), expr: f, unit: "rad/s^2".into(), doc: "f1 + f2: θ̈ at zero torque (dynamics.theta_dot with C = 0)".into() },
                Binding { name: "g".into(), expr: g, unit: "rad/(N*m*s^2)".into(), doc: "g1 = dθ̈/dC (dynamics.theta_dot)".into() },
            ],
            outputs: vec![output(
                "torque",
                &self.clamped_quotient(
                    &format!(
                        "{:?}*e1 + {:?}*e2 - {:?}*z1 - f",
                        1.0 + c1 - k1 * k1,
                        k1 + k2,
                        k1 * c1
                    ),
                    "g",
                ),
                "N*m",
                "pitch torque C_T",
            )],
            updates: vec![StateUpdate { state: "z1".into(), expr: expr(&format!("z1 + {ts:?}*e1")) }],
            splits: vec![("theta".into(), 16)],
        })
    }

    fn sliding_mode(&self) -> Result<Program, FirmwareError> {
        let gains =
            self.spec
                .controllers
                .sliding_mode
                .clone()
                .unwrap_or(model_spec::spec::SlidingMode {
                    tau: 1.0,
                    k: 1.0,
                    sat_limit: 1.0,
                });
        let (f, g) = self.affine_pitch_dynamics("sliding_mode")?;
        Ok(Program {
            name: "sliding_mode".into(),
            doc: "PD-sliding mode: e = θ_ref − θ, S = τ·ė + e, C_T = [−f1 − f2 + (K·sat(S) + ė)/τ]/g1, which imposes dS/dt = −K·sat(S); f1 + f2 and g1 from the spec's dynamics.".into(),
            origin: "controllers.sliding_mode, dynamics.theta_dot".into(),
            inputs: self.pitch_inputs("controllers.sliding_mode"),
            states: Vec::new(),
            bindings: vec![
                binding("error", "theta_ref - theta", "rad", "pitch error e"),
                binding("surface", &format!("{:?}*(-theta_dot) + error", gains.tau), "rad", "sliding surface S = τ·ė + e"),
                Binding { name: "f".into(), expr: f, unit: "rad/s^2".into(), doc: "f1 + f2: θ̈ at zero torque (dynamics.theta_dot with C = 0)".into() },
                Binding { name: "g".into(), expr: g, unit: "rad/(N*m*s^2)".into(), doc: "g1 = dθ̈/dC (dynamics.theta_dot)".into() },
            ],
            outputs: vec![output(
                "torque",
                &self.clamped_quotient(
                    &format!(
                        "({:?}*sat(surface, {:?}) - theta_dot)*{:?} - f",
                        gains.k,
                        gains.sat_limit,
                        1.0 / gains.tau
                    ),
                    "g",
                ),
                "N*m",
                "pitch torque C_T",
            )],
            updates: Vec::new(),
            splits: vec![("theta".into(), 16), ("theta_dot".into(), 8)],
        })
    }

    // ---- yaw and torque split ----------------------------------------------------------

    fn yaw(&self) -> Program {
        let (kp, kd) = self
            .spec
            .controllers
            .yaw
            .as_ref()
            .map_or((0.0, 0.0), |y| (y.kp, y.kd));
        let rate_range = self.state_range("delta_dot");
        let cd = self.input_range("Cd");
        Program {
            name: "yaw".into(),
            doc: "Yaw PD: Cd = kp·(δ_ref − δ) + kd·(δ̇_ref − δ̇), clamped to the range of Cd.".into(),
            origin: "controllers.yaw".into(),
            inputs: vec![
                quantity(
                    "delta_error",
                    symmetric(YAW_ERROR_LIMIT),
                    "rad",
                    "δ_ref − δ (the Balancer holds it within ±1 rad)",
                ),
                quantity(
                    "rate_ref",
                    symmetric(YAW_RATE_LIMIT),
                    "rad/s",
                    "yaw-rate reference: ± for turning, 0 otherwise",
                ),
                quantity("delta_dot", rate_range, "rad/s", "yaw rate"),
            ],
            states: Vec::new(),
            bindings: Vec::new(),
            outputs: vec![output(
                "torque",
                &format!(
                    "clamp({kp:?}*delta_error + {kd:?}*(rate_ref - delta_dot), {:?}, {:?})",
                    cd.lo, cd.hi
                ),
                "N*m",
                "difference of the wheel torques Cd = CR − CL",
            )],
            updates: Vec::new(),
            splits: Vec::new(),
        }
    }

    fn torque_split(&self) -> Program {
        let limit = self.spec.actuators.wheel.torque_limit;
        let c = self.input_range("C");
        let cd = self.input_range("Cd");
        Program {
            name: "torque_split".into(),
            doc: "Split of the total and difference torques into wheel commands, CL = (C − Cd)/2, CR = (C + Cd)/2, each clamped to the wheel's torque limit.".into(),
            origin: "actuators.wheel, inputs.C, inputs.Cd".into(),
            inputs: vec![
                quantity("total", c, "N*m", "total torque C = C_T + C_X"),
                quantity("difference", cd, "N*m", "difference torque Cd from the yaw loop"),
            ],
            states: Vec::new(),
            bindings: Vec::new(),
            outputs: vec![
                output("left", &format!("clamp((total - difference)*0.5, {:?}, {limit:?})", -limit), "N*m", "left wheel torque CL"),
                output("right", &format!("clamp((total + difference)*0.5, {:?}, {limit:?})", -limit), "N*m", "right wheel torque CR"),
            ],
            updates: Vec::new(),
            splits: Vec::new(),
        }
    }
}
