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
//! Every number that depends on the robot comes from the spec or the design: gains, limits
//! (`[commands]`, `[estimator]`, the integral limits), ranges, sensor scales. Each gain,
//! limit and scale is a named [`Constant`] of its program, named after the spec's symbol, so
//! the compiled module can say how it holds it. The only numbers written here are
//! mathematical constants and the analysis settings below; `tests/robot_constants.rs`
//! holds that.
//!
//! The programs are expression trees built with `model_spec::expr`'s operators; the
//! compiler sees exactly the trees written here.

use design::DesignReport;
use model_spec::Spec;
use model_spec::expr::Expr;
use model_spec::interval::Interval;
use model_spec::spec::{
    AccelBiasObserver, Backstepping, GRAVITY, Pid, PositionGains, PositionLoop, SlidingMode,
    TRACK_WIDTH, WHEEL_RADIUS, YawLoop,
};

use crate::emit::doc::number;
use crate::program::{
    Binding, Constant, InputKind, InputSignal, Output, Program, StateUpdate, StateVariable,
};

/// Chord steps of the first-sample pitch estimate (see `kalman_init`): an analysis setting,
/// converged well below the filter's own error from the edge of the pitch range.
pub const INIT_CHORD_STEPS: usize = 6;

/// Analysis pieces of `kalman_init` along its input θ_raw.
const INIT_SPLITS: usize = 1024;

/// Analysis pieces along θ of the modules whose sensitivities vary with the pitch (the
/// Kalman filter's compensation, backstepping, sliding mode).
const PITCH_SPLITS: usize = 16;

/// Analysis pieces along θ̇ of sliding mode, whose f2 grows with θ̇².
const RATE_SPLITS: usize = 8;

/// The margin added to the largest floored accelerometer angle for the atan table's
/// error, rad: `kalman_init`'s input range must hold what `accel_angle` outputs.
const ACCEL_ANGLE_TABLE_MARGIN: f64 = 1e-3;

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
    /// A parameter the firmware reads by its role is missing (validation requires it, so
    /// this is a spec changed after validation).
    #[error("{part}: the spec has no parameter `{name}` (README, required names)")]
    MissingParameter {
        /// Which part of the firmware.
        part: String,
        /// The parameter's name.
        name: String,
    },
}

/// The real-valued firmware: one program per module.
#[derive(Clone, Debug)]
pub struct Firmware {
    /// The modules, in the order the `Balancer` runs them.
    pub programs: Vec<Program>,
}

/// The pitch laws that run inside the shared position module unless they have their own
/// position gains (pole placement has its K3, K4).
const SHARED_POSITION_LAWS: &[&str] = &["pid", "backstepping", "sliding_mode"];

/// The sentence a law's doc gains when it runs its own position PD.
fn own_position_doc(own_position: &Option<Expr>) -> &'static str {
    if own_position.is_some() {
        " Its own position PD C_X = kp·(x − x_ref) + kd·ẋ, designed for this law and clamped like the shared one, is added to C_T."
    } else {
        ""
    }
}

/// Writes every module of the firmware for a spec and its design.
pub fn firmware(spec: &Spec, design: &DesignReport) -> Result<Firmware, FirmwareError> {
    let writer = Writer { spec, design };
    let controllers = &spec.controllers;
    let mut programs = vec![
        writer.accel_angle(),
        writer.kalman_init()?,
        writer.kalman()?,
        writer.odometry()?,
    ];
    if let Some(observer) = &spec.estimator.accel_bias {
        programs.push(writer.accel_bias(observer));
    }
    if controllers.pole_placement.is_some() {
        programs.push(writer.pole_placement()?);
    }
    if let Some((position, shared)) = controllers
        .position
        .as_ref()
        .and_then(|p| p.shared.map(|shared| (p, shared)))
        && SHARED_POSITION_LAWS
            .iter()
            .any(|law| controllers.declares(law) && position.own_gains(law).is_none())
    {
        programs.push(writer.position(position, shared));
    }
    if let Some(pid) = &controllers.pid {
        programs.push(writer.pid(pid));
    }
    if let Some(gains) = &controllers.backstepping {
        programs.push(writer.backstepping(gains)?);
    }
    if let Some(gains) = &controllers.sliding_mode {
        programs.push(writer.sliding_mode(gains)?);
    }
    if let Some(yaw) = &controllers.yaw {
        programs.push(writer.yaw(yaw));
    }
    programs.push(writer.torque_split());
    Ok(Firmware { programs })
}

struct Writer<'a> {
    spec: &'a Spec,
    design: &'a DesignReport,
}

/// The named constants of one program as it is written: `add` declares one and returns
/// the expression that refers to it.
#[derive(Default)]
struct Constants(Vec<Constant>);

impl Constants {
    fn add(&mut self, name: &str, value: f64, unit: &str, origin: &str) -> Expr {
        if !self.0.iter().any(|c| c.name == name) {
            self.0.push(Constant {
                name: name.into(),
                value,
                unit: unit.into(),
                origin: origin.into(),
            });
        }
        Expr::var(name)
    }
}

fn var(name: &str) -> Expr {
    Expr::var(name)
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

fn binding(name: &str, expr: Expr, unit: &str, doc: &str) -> Binding {
    Binding {
        name: name.into(),
        expr,
        unit: unit.into(),
        doc: doc.into(),
    }
}

fn output(name: &str, expr: Expr, unit: &str, doc: &str) -> Output {
    Output {
        name: name.into(),
        expr,
        unit: unit.into(),
        doc: doc.into(),
    }
}

fn update(state: &str, expr: Expr) -> StateUpdate {
    StateUpdate {
        state: state.into(),
        expr,
    }
}

/// An ADC code input of `bits` resolution, held in a 16-bit register.
fn adc_code(name: &str, bits: u32, doc: &str) -> InputSignal {
    InputSignal {
        name: name.into(),
        range: interval(0.0, f64::from((1u32 << bits) - 1)),
        kind: InputKind::RawCode {
            bits: 16,
            unsigned: true,
        },
        unit: "LSB".into(),
        doc: doc.into(),
    }
}

/// `clamp(value, lo, hi)` to the declared range of `state`, its bounds named after it:
/// `<STATE>_LIMIT` for a symmetric range (the lower bound is its negation), otherwise
/// `<STATE>_LOWER` and `<STATE>_UPPER`.
fn clamp_to(constants: &mut Constants, value: Expr, state: &str, range: Interval) -> Expr {
    let name = crate::emit::upper(state);
    if range.lo == -range.hi && range.hi > 0.0 {
        let limit = constants.add(
            &format!("{name}_LIMIT"),
            range.hi,
            "",
            &format!("states.{state}.range (symmetric)"),
        );
        value.clamp(-limit.clone(), limit)
    } else {
        let lo = constants.add(
            &format!("{name}_LOWER"),
            range.lo,
            "",
            &format!("states.{state}.range[0]"),
        );
        let hi = constants.add(
            &format!("{name}_UPPER"),
            range.hi,
            "",
            &format!("states.{state}.range[1]"),
        );
        value.clamp(lo, hi)
    }
}

impl Writer<'_> {
    /// The range of a state. A state the spec does not declare (the heading of a robot
    /// that does not model yaw) is identically 0.
    fn state_range(&self, name: &str) -> Interval {
        self.spec
            .state_index(name)
            .map(|i| interval(self.spec.states[i].range[0], self.spec.states[i].range[1]))
            .unwrap_or(Interval::point(0.0))
    }

    /// The range of an input; an undeclared one (`Cd` without yaw) is identically 0.
    fn input_range(&self, name: &str) -> Interval {
        self.spec
            .input_index(name)
            .map(|i| interval(self.spec.inputs[i].range[0], self.spec.inputs[i].range[1]))
            .unwrap_or(Interval::point(0.0))
    }

    fn ts(&self) -> f64 {
        self.spec.target.sample_time
    }

    /// A parameter read by its role (validation guarantees it).
    fn role(&self, name: &str, part: &str) -> Result<f64, FirmwareError> {
        self.spec
            .parameter(name)
            .ok_or_else(|| FirmwareError::MissingParameter {
                part: part.into(),
                name: name.into(),
            })
    }

    /// The pitch inputs every pitch law takes: θ, θ̇ and θ_ref.
    fn pitch_inputs(&self, origin: &str) -> Vec<InputSignal> {
        let lean = self.spec.commands.max_lean;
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
                symmetric(lean),
                "rad",
                &format!(
                    "pitch reference: 0 to balance, +-lean to move forward or backward, within commands.max_lean = {} rad",
                    number(lean)
                ),
            ),
        ]
    }

    /// The limits of C as constants: `-TORQUE_LIMIT` and `TORQUE_LIMIT` for a symmetric
    /// range (one constant, so that the two bounds and the quotient clamp share it), else
    /// `TORQUE_MIN` and `TORQUE_MAX`; and the larger magnitude of the two.
    fn torque_limits(&self, constants: &mut Constants) -> (Expr, Expr, Expr) {
        let range = self.input_range("C");
        if range.lo == -range.hi {
            let limit = constants.add(
                "TORQUE_LIMIT",
                range.hi,
                "N*m",
                "inputs.C.range (symmetric): the limit of the total torque",
            );
            return (-limit.clone(), limit.clone(), limit);
        }
        let lo = constants.add("TORQUE_MIN", range.lo, "N*m", "inputs.C.range[0]");
        let hi = constants.add("TORQUE_MAX", range.hi, "N*m", "inputs.C.range[1]");
        let bound = constants.add(
            "TORQUE_BOUND",
            range.mag(),
            "N*m",
            "the larger magnitude of inputs.C.range",
        );
        (lo, hi, bound)
    }

    /// `inner` clamped to the limits of C.
    fn clamp_torque(&self, constants: &mut Constants, inner: Expr) -> Expr {
        let (lo, hi, _) = self.torque_limits(constants);
        inner.clamp(lo, hi)
    }

    /// `clamp(numerator/denominator)` to the torque limits, written as
    /// `clamp(clamp(n, −L·|d|, L·|d|)/d)` with L the larger limit: the same function (the
    /// inner clamp only cuts quotients the outer clamp cuts anyway), but the division sees
    /// a numerator bounded by L·|d| instead of its whole range, which is what bounds the
    /// quotient's sensitivity to the error of `d`.
    fn clamped_quotient(
        &self,
        constants: &mut Constants,
        numerator: Expr,
        denominator: Expr,
    ) -> Expr {
        let (_, _, limit) = self.torque_limits(constants);
        let bound = denominator.clone().abs();
        let inner = numerator.clamp(-limit.clone() * bound.clone(), limit * bound);
        self.clamp_torque(constants, inner / denominator)
    }

    /// The spec's equation for `state`'s derivative, definitions inlined and the nominal
    /// parameters substituted.
    fn numeric_dynamics(&self, state: &str, part: &str) -> Result<Expr, FirmwareError> {
        let index = self
            .spec
            .state_index(state)
            .ok_or_else(|| FirmwareError::Dynamics {
                part: part.into(),
                reason: format!("the spec has no `{state}` state"),
            })?;
        let expanded = self.spec.expand(&self.spec.states[index].derivative);
        Ok(expanded.substitute(&|name: &str| self.spec.parameter(name).map(Expr::Num)))
    }

    /// f(θ, θ̇) = θ̈|_{C=0} and g(θ) = ∂θ̈/∂C from the spec's dynamics, nominal parameters.
    fn affine_pitch_dynamics(&self, part: &str) -> Result<(Expr, Expr), FirmwareError> {
        self.spec
            .affine_pitch_dynamics()
            .map_err(|reason| FirmwareError::Dynamics {
                part: part.into(),
                reason,
            })
    }

    /// The spec's `x_dot` equation with θ, θ̇ and C replaced by the given expressions,
    /// nominal parameters: the base acceleration the accelerometer compensation adds back.
    fn base_acceleration(
        &self,
        theta: Expr,
        rate: Expr,
        torque: Expr,
    ) -> Result<Expr, FirmwareError> {
        let numeric = self.numeric_dynamics("x_dot", "kalman")?;
        let stray: Vec<String> = numeric
            .free_variables()
            .into_iter()
            .filter(|v| !matches!(v.as_str(), "theta" | "theta_dot" | "C"))
            .collect();
        if !stray.is_empty() {
            return Err(FirmwareError::Dynamics {
                part: "kalman".into(),
                reason: format!(
                    "the accelerometer compensation evaluates x_ddot from theta, theta_dot and C only, but it depends on {}",
                    stray.join(", ")
                ),
            });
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
    fn init_chord_slope(&self, gravity: f64) -> Result<f64, FirmwareError> {
        let a41 = self
            .spec
            .state_index("x_dot")
            .zip(self.spec.state_index("theta"))
            .and_then(|(row, column)| self.design.linearization.a.get(row)?.get(column))
            .copied()
            .ok_or_else(|| FirmwareError::Design {
                part: "kalman_init".into(),
                reason: "the design's linearization has no d(x_ddot)/d(theta)".into(),
            })?;
        Ok(1.0 - a41 / gravity)
    }

    /// The largest |θ_raw| the floored atan2 can give, atan(full scale / floor) (< π/2),
    /// with a margin for the table's error: `kalman_init`'s declared input range.
    fn accel_angle_limit(&self) -> f64 {
        (self.spec.sensors.accelerometer.full_scale / self.spec.estimator.accel_z_floor).atan()
            + ACCEL_ANGLE_TABLE_MARGIN
    }

    /// The accelerometer's two axes as specific forces, `(code − mid)·scale`.
    fn accelerometer_axes(&self, constants: &mut Constants) -> Vec<Binding> {
        let accelerometer = &self.spec.sensors.accelerometer;
        let mid = f64::from(1u32 << (accelerometer.adc_bits - 1));
        let mid = constants.add(
            "ACCEL_MID",
            mid,
            "LSB",
            "2^(sensors.accelerometer.adc_bits - 1), the code that reads 0",
        );
        let scale = constants.add(
            "ACCEL_SCALE",
            accelerometer.full_scale / f64::from(1u32 << (accelerometer.adc_bits - 1)),
            "m/s^2",
            "sensors.accelerometer.full_scale / 2^(adc_bits - 1), one LSB",
        );
        vec![
            binding(
                "accel_x",
                (var("accel_x_code") - mid.clone()) * scale.clone(),
                "m/s^2",
                "forward-axis specific force",
            ),
            binding(
                "accel_z",
                (var("accel_z_code") - mid) * scale,
                "m/s^2",
                "up-axis specific force",
            ),
        ]
    }

    /// The floor of the compensated up-axis reading (`estimator.accel_z_floor`).
    fn accel_z_floor(&self, constants: &mut Constants) -> Expr {
        constants.add(
            "ACCEL_Z_FLOOR",
            self.spec.estimator.accel_z_floor,
            "m/s^2",
            "estimator.accel_z_floor",
        )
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
        let mut c = Constants::default();
        let gyro_mid = c.add(
            "GYRO_MID",
            f64::from(1u32 << (sensors.gyro.adc_bits - 1)),
            "LSB",
            "2^(sensors.gyro.adc_bits - 1), the code that reads 0",
        );
        let gyro_scale = c.add(
            "GYRO_SCALE",
            sensors.gyro.full_scale / f64::from(1u32 << (sensors.gyro.adc_bits - 1)),
            "rad/s",
            "sensors.gyro.full_scale / 2^(adc_bits - 1), one LSB",
        );
        let ts = c.add("TS", self.ts(), "s", "target.sample_time");
        let l_theta = c.add(
            "L_THETA",
            l_theta,
            "1",
            "the design's Kalman gain, kalman.gain[0]",
        );
        let l_bias = c.add(
            "L_BIAS",
            l_bias,
            "1/s",
            "the design's Kalman gain, kalman.gain[1]",
        );
        let floor = self.accel_z_floor(&mut c);
        let bias_limit = self.spec.estimator.bias_limit;
        let theta_range = self.state_range("theta");
        let rate_range = self.state_range("theta_dot");
        let theta_pred = var("theta_pred");
        let x_ddot = var("x_ddot");
        let mut bindings = vec![binding(
            "omega",
            (var("gyro_code") - gyro_mid) * gyro_scale,
            "rad/s",
            "gyro rate from its ADC code",
        )];
        bindings.extend(self.accelerometer_axes(&mut c));
        bindings.extend([
            binding("rate", var("omega") - var("bias"), "rad/s", "bias-corrected pitch rate"),
            binding(
                "theta_pred",
                var("theta") + ts * var("rate"),
                "rad",
                "predicted pitch, θ⁻ = θ̂ + Ts·(ω − b̂)",
            ),
            binding(
                "x_ddot",
                self.base_acceleration(theta_pred.clone(), var("rate"), var("torque_prev"))?,
                "m/s^2",
                "base acceleration predicted by dynamics.x_dot at (θ⁻, θ̇̂, C_prev)",
            ),
            binding(
                "theta_acc",
                (var("accel_x") + x_ddot.clone() * theta_pred.clone().cos())
                    .atan2((var("accel_z") - x_ddot * theta_pred.clone().sin()).max(floor)),
                "rad",
                "accelerometer pitch angle with the predicted base acceleration added back (a_z floored at estimator.accel_z_floor)",
            ),
            binding(
                "innovation",
                var("theta_acc") - theta_pred.clone(),
                "rad",
                "accelerometer angle minus prediction",
            ),
            binding(
                "theta_new",
                theta_pred + l_theta * var("innovation"),
                "rad",
                "corrected pitch, θ̂⁺ = θ⁻ + L_θ·ν (kalman.gain[0])",
            ),
            binding(
                "bias_new",
                var("bias") + l_bias * var("innovation"),
                "rad/s",
                "corrected bias, b̂⁺ = b̂ + L_b·ν (kalman.gain[1])",
            ),
        ]);
        let theta_out = clamp_to(&mut c, var("theta_new"), "theta", theta_range);
        let rate_out = clamp_to(
            &mut c,
            var("omega") - var("bias_new"),
            "theta_dot",
            rate_range,
        );
        Ok(Program {
            name: "kalman".into(),
            doc: "Steady-state angle / gyro-bias Kalman filter: predict with the bias-corrected gyro, correct with the accelerometer angle atan2(a_x, a_z) after adding back the base acceleration the model predicts from the previous torque.".into(),
            origin: "estimator, sensors.gyro, sensors.accelerometer".into(),
            constants: c.0,
            inputs: vec![
                adc_code("gyro_code", sensors.gyro.adc_bits, "gyro ADC code, offset binary (sensors.gyro)"),
                adc_code("accel_x_code", sensors.accelerometer.adc_bits, "accelerometer forward-axis ADC code (sensors.accelerometer)"),
                adc_code("accel_z_code", sensors.accelerometer.adc_bits, "accelerometer up-axis ADC code (sensors.accelerometer)"),
                quantity("torque_prev", self.input_range("C"), "N*m", "total torque C commanded at the previous sample, for the accelerometer compensation"),
            ],
            states: vec![
                StateVariable {
                    name: "theta".into(),
                    range: theta_range,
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
                    doc: format!(
                        "gyro bias estimate b̂, held within ±{} rad/s (estimator.bias_limit)",
                        number(bias_limit)
                    ),
                },
            ],
            bindings,
            outputs: vec![
                output("theta", theta_out, "rad", "pitch estimate"),
                output("theta_dot", rate_out, "rad/s", "pitch-rate estimate"),
            ],
            updates: vec![update("theta", var("theta_new")), update("bias", var("bias_new"))],
            // The compensation's sensitivities vary with θ⁻: bound them piecewise.
            splits: vec![("theta".into(), PITCH_SPLITS)],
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
        let gravity = self.role(GRAVITY, "kalman_init")?;
        let slope = self.init_chord_slope(gravity)?;
        let range = self.state_range("theta");
        let mut c = Constants::default();
        let g = c.add("G", gravity, "m/s^2", "parameters.g (gravity)");
        let chord_gain = c.add(
            "CHORD_GAIN",
            1.0 / slope,
            "1",
            "1/(1 - A41/g), A41 = d(x_ddot)/d(theta) at upright (the design's linearization)",
        );
        let mut bindings = vec![binding(
            "theta_0",
            Expr::num(0.0),
            "rad",
            "the chord iteration starts upright",
        )];
        for step in 0..INIT_CHORD_STEPS {
            let current = var(&format!("theta_{step}"));
            let acceleration =
                self.base_acceleration(current.clone(), Expr::num(0.0), Expr::num(0.0))?;
            bindings.push(binding(
                &format!("x_ddot_{step}"),
                acceleration,
                "m/s^2",
                &format!("base acceleration at rest at θ_{step}"),
            ));
            bindings.push(binding(
                &format!("theta_acc_{step}"),
                var("theta_raw") + var(&format!("x_ddot_{step}")).atan2(g.clone()),
                "rad",
                &format!("the at-rest angle the reading implies at θ_{step}"),
            ));
            let residual = var(&format!("theta_acc_{step}")) - current.clone();
            bindings.push(binding(
                &format!("theta_{}", step + 1),
                clamp_to(
                    &mut c,
                    current + residual * chord_gain.clone(),
                    "theta",
                    range,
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
            constants: c.0,
            inputs: vec![quantity(
                "theta_raw",
                symmetric(self.accel_angle_limit()),
                "rad",
                "uncompensated accelerometer angle atan2(a_x, max(a_z, estimator.accel_z_floor)) (accel_angle)",
            )],
            states: Vec::new(),
            bindings,
            outputs: vec![output(
                "theta",
                var(&format!("theta_{INIT_CHORD_STEPS}")),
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
        let bits = self.spec.sensors.accelerometer.adc_bits;
        let mut c = Constants::default();
        let bindings = self.accelerometer_axes(&mut c);
        let floor = self.accel_z_floor(&mut c);
        Program {
            name: "accel_angle".into(),
            doc: "The accelerometer's pitch angle without compensation, atan2(a_x, max(a_z, estimator.accel_z_floor)): the first sample's input to kalman_init.".into(),
            origin: "sensors.accelerometer, estimator.accel_z_floor".into(),
            constants: c.0,
            inputs: vec![
                adc_code("accel_x_code", bits, "accelerometer forward-axis ADC code (sensors.accelerometer)"),
                adc_code("accel_z_code", bits, "accelerometer up-axis ADC code (sensors.accelerometer)"),
            ],
            states: Vec::new(),
            bindings,
            outputs: vec![output(
                "theta_raw",
                var("accel_x").atan2(var("accel_z").max(floor)),
                "rad",
                "uncompensated accelerometer angle (a_z floored at estimator.accel_z_floor)",
            )],
            updates: Vec::new(),
            splits: Vec::new(),
        }
    }

    fn odometry(&self) -> Result<Program, FirmwareError> {
        let r = self.role(WHEEL_RADIUS, "odometry")?;
        // The heading exists only where the spec models it; then the track width is a
        // required parameter.
        let track = if self.spec.has_heading() {
            Some(self.role(TRACK_WIDTH, "odometry")?)
        } else {
            None
        };
        let counts = f64::from(self.spec.sensors.encoders.counts_per_rev);
        let radians_per_count = std::f64::consts::TAU / counts;
        let ts = self.ts();
        let x_range = self.state_range("x");
        let delta_range = self.state_range("delta");
        // Relative wheel angle at the edges of the declared x and θ ranges, plus the yaw
        // difference: the accumulated counts the front end saturates to.
        let heading_angle = track.map_or(0.0, |d| delta_range.mag() * d / (2.0 * r));
        let wheel_limit = ((x_range.mag() / r + self.state_range("theta").mag()) + heading_angle)
            / radians_per_count;
        let wheel_limit = wheel_limit.ceil().min(f64::from(i16::MAX));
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
        let clamp_rate = |rate: &str, difference: Expr| {
            let range = self.state_range(rate);
            difference.clamp(range.lo * ts, range.hi * ts)
        };
        let mut c = Constants::default();
        let m_per_count = c.add(
            "M_PER_COUNT",
            r * radians_per_count / 2.0,
            "m/count",
            "R·2π/counts_per_rev/2: one count of one wheel in the mean wheel travel",
        );
        let wheel_radius = c.add("R", r, "m", "parameters.R (wheel radius)");
        let inverse_ts = c.add("INV_TS", 1.0 / ts, "1/s", "1/target.sample_time");
        let heading = match track {
            Some(d) => {
                let rad_per_count = c.add(
                    "RAD_PER_COUNT",
                    r * radians_per_count / d,
                    "rad/count",
                    "R·2π/counts_per_rev/D: one count of one wheel in the heading",
                );
                var("wheel_right") * rad_per_count.clone() - var("wheel_left") * rad_per_count
            }
            None => Expr::num(0.0),
        };
        let x_now = clamp_to(
            &mut c,
            var("wheel_left") * m_per_count.clone()
                + var("wheel_right") * m_per_count
                + wheel_radius * var("theta"),
            "x",
            x_range,
        );
        let delta_now = clamp_to(&mut c, heading, "delta", delta_range);
        Ok(Program {
            name: "odometry".into(),
            doc: "Wheel counts (relative to the body) to position, heading and their rates: x = R·(φ_rel + θ), δ = R·(φ_R − φ_L)/D, rates by differencing over Ts.".into(),
            origin: "sensors.encoders, parameters.R, parameters.D".into(),
            constants: c.0,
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
            // the 1/Ts gain does not amplify a coarse format.
            bindings: vec![
                binding(
                    "x_now",
                    x_now,
                    "m",
                    "position x = R·(φ_rel + θ), φ_rel the mean wheel angle relative to the body",
                ),
                binding("delta_now", delta_now, "rad", "heading δ = R·(φ_R − φ_L)/D"),
                binding("x_step", clamp_rate("x_dot", var("x_now") - var("x_prev")), "m", "position change over one sample, within the x_dot range times Ts"),
                binding("delta_step", clamp_rate("delta_dot", var("delta_now") - var("delta_prev")), "rad", "heading change over one sample, within the delta_dot range times Ts"),
            ],
            outputs: vec![
                output("x", var("x_now"), "m", "position"),
                output("x_dot", var("x_step") * inverse_ts.clone(), "m/s", "velocity by differencing"),
                output("delta", var("delta_now"), "rad", "heading"),
                output("delta_dot", var("delta_step") * inverse_ts, "rad/s", "yaw rate by differencing"),
            ],
            updates: vec![update("x_prev", var("x_now")), update("delta_prev", var("delta_now"))],
            splits: Vec::new(),
        })
    }

    /// The observer of the pitch estimate's offset (`estimator.accel_bias_poles`; the law
    /// and its error dynamics are [`AccelBiasObserver`]'s).
    fn accel_bias(&self, observer: &AccelBiasObserver) -> Program {
        let ts = self.ts();
        let theta_range = self.state_range("theta");
        let rate_range = self.state_range("theta_dot");
        let velocity_range = self.state_range("x_dot");
        let mut c = Constants::default();
        let c_v = c.add(
            "C_V",
            observer.velocity_weight,
            "rad*s^2/m",
            "c_v = b2/(b2·a41 − b4·a21), the balance plant linearized at upright (estimator.accel_bias_poles)",
        );
        let c_w = c.add(
            "C_W",
            observer.rate_weight,
            "s^2",
            "c_w = −b4/(b2·a41 − b4·a21), the balance plant linearized at upright (estimator.accel_bias_poles)",
        );
        let step = c.add("TS", ts, "s", "target.sample_time");
        let step_gain_q = c.add(
            "TS_GAIN_Q",
            ts * observer.discrepancy_gain,
            "",
            "Ts·g_q, g_q = −(p1 + p2) of estimator.accel_bias_poles",
        );
        let step_gain_offset = c.add(
            "TS_GAIN_OFFSET",
            ts * observer.offset_gain,
            "1/s",
            "Ts·g_δ, g_δ = p1·p2 of estimator.accel_bias_poles",
        );
        let inverse_window = c.add(
            "INV_WINDOW",
            1.0 / observer.window,
            "1/rad",
            "1/estimator.accel_bias_window",
        );
        let discrepancy_limit = c.add(
            "DISCREPANCY_LIMIT",
            observer.discrepancy_limit,
            "rad*s",
            "ACCEL_BIAS_DISCREPANCY_ROOM·accel_bias_limit/g_q (model_spec::spec::defaults)",
        );
        let offset_limit = c.add(
            "OFFSET_LIMIT",
            observer.offset_limit,
            "rad",
            "estimator.accel_bias_limit",
        );
        let q_bound = observer.q_bound(
            [velocity_range.lo, velocity_range.hi],
            [rate_range.lo, rate_range.hi],
        );
        let q_limit = c.add(
            "Q_LIMIT",
            q_bound,
            "rad*s",
            "the largest |c_v·ẋ + c_w·θ̇| over the declared ranges of x_dot and theta_dot",
        );
        let scaled_pitch = var("theta") * inverse_window;
        let weight = Expr::call(
            model_spec::expr::Func::Max,
            vec![
                Expr::num(1.0) - scaled_pitch.clone() * scaled_pitch,
                Expr::num(0.0),
            ],
        );
        let corrected = clamp_to(&mut c, var("theta") - var("offset"), "theta", theta_range);
        Program {
            name: "accel_bias".into(),
            doc: "Observer of the pitch estimate's offset δ from an accelerometer bias: q = c_v·ẋ + c_w·θ̇ has q̇ = θ on the balance plant linearized at upright, so p⁺ = p + Ts·(θ̂ − δ̂) + Ts·g_q·(q − p) and δ̂⁺ = δ̂ − Ts·g_δ·w·clamp(q − p) (p tracks q whole, the offset learns at a bounded rate), with the learning weight w = max(0, 1 − (θ̂/window)²); the pitch out is θ̂ − δ̂.".into(),
            origin: "estimator.accel_bias_poles, estimator.accel_bias_limit, estimator.accel_bias_window".into(),
            constants: c.0,
            inputs: vec![
                quantity("theta", theta_range, "rad", "estimated pitch angle (Kalman filter), offset by the accelerometer bias"),
                quantity("theta_dot", rate_range, "rad/s", "estimated pitch rate (Kalman filter)"),
                quantity("x_dot", velocity_range, "m/s", "velocity (odometry)"),
            ],
            states: vec![
                StateVariable { name: "integral".into(), range: symmetric(q_bound), initial: 0.0, bits: 32, unit: "rad*s".into(), doc: "p, the integral of the corrected pitch that tracks q".into() },
                StateVariable { name: "offset".into(), range: symmetric(observer.offset_limit), initial: 0.0, bits: 32, unit: "rad".into(), doc: "δ̂, the estimated pitch offset, held within ±estimator.accel_bias_limit".into() },
            ],
            bindings: vec![
                binding("q", c_v * var("x_dot") + c_w * var("theta_dot"), "rad*s", "q = c_v·ẋ + c_w·θ̇"),
                binding("discrepancy", var("q") - var("integral"), "rad*s", "q − p"),
                binding("learned", var("discrepancy").clamp(-discrepancy_limit.clone(), discrepancy_limit), "rad*s", "the discrepancy the offset learns from, within ±DISCREPANCY_LIMIT"),
                binding("weight", weight, "", "learning weight w = max(0, 1 − (θ̂/window)²)"),
            ],
            outputs: vec![output("theta", corrected.clone(), "rad", "pitch angle with the offset removed, θ̂ − δ̂")],
            updates: vec![
                update("integral", (var("integral") + step * corrected + step_gain_q * var("discrepancy")).clamp(-q_limit.clone(), q_limit)),
                update("offset", (var("offset") - step_gain_offset * var("weight") * var("learned")).clamp(-offset_limit.clone(), offset_limit)),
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
        inputs.extend(self.position_inputs());
        let mut c = Constants::default();
        let origin = "the design's pole-placement gain K (controllers.pole_placement)";
        let k_theta = c.add("K_THETA", k0, "N*m/rad", &format!("K[0], {origin}"));
        let k_theta_dot = c.add("K_THETA_DOT", k1, "N*m*s/rad", &format!("K[1], {origin}"));
        let k_x = c.add("K_X", k2, "N*m/m", &format!("K[2], {origin}"));
        let k_x_dot = c.add("K_X_DOT", k3, "N*m*s/m", &format!("K[3], {origin}"));
        let pitch = k_theta * (var("theta") - var("theta_ref")) + k_theta_dot * var("theta_dot");
        let (x_term, x_dot_term) = (k_x * var("x_error"), k_x_dot * var("x_dot"));
        let torque = match self.position_clamp(&mut c) {
            // The position part is this law's position loop: it takes the same clamp as the
            // position PD of the other laws (the paper's clamped inner loop).
            Some(clamp) => -pitch + (-(x_term + x_dot_term)).clamp(-clamp.clone(), clamp),
            None => -(pitch + x_term + x_dot_term),
        };
        let torque = self.clamp_torque(&mut c, torque);
        Ok(Program {
            name: "pole_placement".into(),
            doc: "Full-state feedback C = −K·[θ − θ_ref, θ̇, x − x_ref, ẋ], K from Ackermann's formula for the requested poles; its position part −K3·(x − x_ref) − K4·ẋ is clamped like the position loop (controllers.position.clamp_pct), the sum to the torque limits.".into(),
            origin: "controllers.pole_placement".into(),
            constants: c.0,
            inputs,
            states: Vec::new(),
            bindings: Vec::new(),
            outputs: vec![output("torque", torque, "N*m", "total wheel torque C")],
            updates: Vec::new(),
            splits: Vec::new(),
        })
    }

    /// The position loop's torque clamp, ±clamp_pct of the rated torque of both wheels, as
    /// the constant `POSITION_CLAMP`; `None` without a position loop.
    fn position_clamp(&self, constants: &mut Constants) -> Option<Expr> {
        self.spec.controllers.position.as_ref().map(|p| {
            constants.add(
                "POSITION_CLAMP",
                p.clamp_torque(&self.spec.actuators),
                "N*m",
                "controllers.position.clamp_pct % of 2·actuators.wheel.rated_torque",
            )
        })
    }

    /// The position inputs of a program that runs a position PD: `x_error`, `x_dot`.
    fn position_inputs(&self) -> [InputSignal; 2] {
        [
            quantity(
                "x_error",
                symmetric(2.0 * self.state_range("x").mag()),
                "m",
                "x − x_ref; 0 while the position loop is off",
            ),
            quantity(
                "x_dot",
                self.state_range("x_dot"),
                "m/s",
                "velocity; 0 while the position loop is off",
            ),
        ]
    }

    /// The position PD designed for `law` alone, run inside it: its inputs are added to
    /// `inputs`, and the clamped torque `kp·x_error + kd·x_dot` returned, to be added to the
    /// law's clamped pitch torque as the Balancer adds the shared module's. `None` when
    /// the law runs inside the shared position module.
    fn own_position(
        &self,
        law: &str,
        c: &mut Constants,
        inputs: &mut Vec<InputSignal>,
    ) -> Option<Expr> {
        let position = self.spec.controllers.position.as_ref()?;
        let gains = position.own_gains(law)?;
        // From the PID's own poles, or from controllers.position.poles for this law.
        let source =
            |key: &str| {
                let from_pid =
                    self.spec.controllers.synthesized.iter().any(|s| {
                        s.controller == "pid" && s.gain(&format!("position.{key}")).is_some()
                    });
                if law == "pid" && from_pid {
                    self.gain_source("pid", &format!("position.{key}"))
                } else {
                    self.gain_source("position", &format!("{law}.{key}"))
                }
            };
        let kp = c.add("POSITION_KP", gains.kp, "N*m/m", &source("kp"));
        let kd = c.add("POSITION_KD", gains.kd, "N*m*s/m", &source("kd"));
        let clamp = self.position_clamp(c)?;
        inputs.extend(self.position_inputs());
        Some((kp * var("x_error") + kd * var("x_dot")).clamp(-clamp.clone(), clamp))
    }

    /// A law's torque output: its clamped pitch torque, plus its own position PD when it
    /// has one.
    fn law_torque(pitch: Expr, own_position: Option<Expr>) -> Output {
        match own_position {
            Some(position) => output(
                "torque",
                pitch + position,
                "N*m",
                "pitch torque C_T plus this law's own position torque C_X",
            ),
            None => output("torque", pitch, "N*m", "pitch torque C_T"),
        }
    }

    fn position(&self, position: &PositionLoop, gains: PositionGains) -> Program {
        let mut c = Constants::default();
        let kp = c.add("KP", gains.kp, "N*m/m", "controllers.position.kp");
        let kd = c.add("KD", gains.kd, "N*m*s/m", "controllers.position.kd");
        let clamp = c.add(
            "POSITION_CLAMP",
            position.clamp_torque(&self.spec.actuators),
            "N*m",
            "controllers.position.clamp_pct % of 2·actuators.wheel.rated_torque",
        );
        Program {
            name: "position".into(),
            doc: "Position PD C_X = −(kp·(x_ref − x) + kd·(0 − ẋ)), clamped to ±clamp_pct of the rated torque (the paper's \"wrong-way\" signs).".into(),
            origin: "controllers.position".into(),
            constants: c.0,
            inputs: self.position_inputs().to_vec(),
            states: Vec::new(),
            bindings: Vec::new(),
            outputs: vec![output(
                "torque",
                (kp * var("x_error") + kd * var("x_dot")).clamp(-clamp.clone(), clamp),
                "N*m",
                "position torque C_X",
            )],
            updates: Vec::new(),
            splits: Vec::new(),
        }
    }

    fn pid(&self, gains: &Pid) -> Program {
        let mut c = Constants::default();
        let kp = c.add("KP", gains.kp, "N*m/rad", &self.gain_source("pid", "kp"));
        let ki = c.add("KI", gains.ki, "N*m/(rad*s)", "controllers.pid.ki");
        let kd = c.add("KD", gains.kd, "N*m*s/rad", &self.gain_source("pid", "kd"));
        let ts = c.add("TS", self.ts(), "s", "target.sample_time");
        let torque = self.clamp_torque(
            &mut c,
            -(kp * var("error") + ki * var("integral") - kd * var("theta_dot")),
        );
        let limit = gains.integral_limit;
        let mut inputs = self.pitch_inputs("controllers.pid");
        let own_position = self.own_position("pid", &mut c, &mut inputs);
        let doc = own_position_doc(&own_position);
        Program {
            name: "pid".into(),
            doc: "Pitch PID of the multi-loop controller: C_T = −(kp·e + ki·z + kd·ė) with e = θ_ref − θ, ė = −θ̇ (derivative on the measured rate), z⁺ = z + Ts·e, clamped (anti-windup).".to_string() + doc,
            origin: "controllers.pid".into(),
            constants: c.0,
            inputs,
            states: vec![StateVariable {
                name: "integral".into(),
                range: symmetric(limit),
                initial: 0.0,
                bits: 32,
                unit: "rad*s".into(),
                doc: format!(
                    "integral z of the pitch error, held within ±{} rad·s (controllers.pid.integral_limit, anti-windup)",
                    number(limit)
                ),
            }],
            bindings: vec![binding("error", var("theta_ref") - var("theta"), "rad", "pitch error e = θ_ref − θ")],
            outputs: vec![Self::law_torque(torque, own_position)],
            updates: vec![update("integral", var("integral") + ts * var("error"))],
            splits: Vec::new(),
        }
    }

    /// The spec entry of a law's gain, for its constant's documentation: the key, or the
    /// `poles` it was designed from.
    fn gain_source(&self, controller: &str, key: &str) -> String {
        self.spec.controllers.gain_source(controller, key)
    }

    fn backstepping(&self, gains: &Backstepping) -> Result<Program, FirmwareError> {
        let (f, g) = self.affine_pitch_dynamics("backstepping")?;
        let (k1, k2, c1) = (gains.k1, gains.k2, gains.c1);
        let mut c = Constants::default();
        let k1_gain = c.add("K1", k1, "1/s", &self.gain_source("backstepping", "k1"));
        let c1_gain = c.add("C1", c1, "1/s^2", &self.gain_source("backstepping", "c1"));
        let e1_gain = c.add(
            "K_E1",
            1.0 + c1 - k1 * k1,
            "1/s^2",
            "1 + c1 − k1² (controllers.backstepping)",
        );
        let e2_gain = c.add("K_E2", k1 + k2, "1/s", "k1 + k2 (controllers.backstepping)");
        let z1_gain = c.add("K_Z1", k1 * c1, "1/s^3", "k1·c1 (controllers.backstepping)");
        let ts = c.add("TS", self.ts(), "s", "target.sample_time");
        let numerator = e1_gain * var("e1") + e2_gain * var("e2") - z1_gain * var("z1") - var("f");
        let torque = self.clamped_quotient(&mut c, numerator, var("g"));
        let limit = gains.integral_limit;
        let mut inputs = self.pitch_inputs("controllers.backstepping");
        let own_position = self.own_position("backstepping", &mut c, &mut inputs);
        let doc = own_position_doc(&own_position);
        Ok(Program {
            name: "backstepping".into(),
            doc: "PD-backstepping: e1 = θ_ref − θ, z1 = ∫e1, α = k1·e1 + c1·z1, e2 = α − θ̇, C_T = [(1 + c1 − k1²)·e1 + (k1 + k2)·e2 − k1·c1·z1 − f1 − f2]/g1 with f1 + f2 and g1 from the spec's dynamics, evaluated on the target.".to_string() + doc,
            origin: "controllers.backstepping, dynamics.theta_dot".into(),
            constants: c.0,
            inputs,
            states: vec![StateVariable {
                name: "z1".into(),
                range: symmetric(limit),
                initial: 0.0,
                bits: 32,
                unit: "rad*s".into(),
                doc: format!(
                    "integral of e1, held within ±{} rad·s (controllers.backstepping.integral_limit, anti-windup)",
                    number(limit)
                ),
            }],
            bindings: vec![
                binding("e1", var("theta_ref") - var("theta"), "rad", "pitch error e1"),
                binding("e2", k1_gain * var("e1") + c1_gain * var("z1") - var("theta_dot"), "rad/s", "virtual-control error e2 = α − θ̇"),
                binding("f", f, "rad/s^2", "f1 + f2: θ̈ at zero torque (dynamics.theta_dot with C = 0)"),
                binding("g", g, "rad/(N*m*s^2)", "g1 = dθ̈/dC (dynamics.theta_dot)"),
            ],
            outputs: vec![Self::law_torque(torque, own_position)],
            updates: vec![update("z1", var("z1") + ts * var("e1"))],
            splits: vec![("theta".into(), PITCH_SPLITS)],
        })
    }

    fn sliding_mode(&self, gains: &SlidingMode) -> Result<Program, FirmwareError> {
        let (f, g) = self.affine_pitch_dynamics("sliding_mode")?;
        let mut c = Constants::default();
        let tau = c.add(
            "TAU",
            gains.tau,
            "s",
            &self.gain_source("sliding_mode", "tau"),
        );
        let k = c.add("K", gains.k, "1/s", &self.gain_source("sliding_mode", "k"));
        let sat_limit = c.add(
            "SAT_LIMIT",
            gains.sat_limit,
            "rad",
            "controllers.sliding_mode.sat_limit",
        );
        let inverse_tau = c.add(
            "INV_TAU",
            1.0 / gains.tau,
            "1/s",
            "1/controllers.sliding_mode.tau",
        );
        let numerator =
            (k * var("surface").sat(sat_limit) - var("theta_dot")) * inverse_tau - var("f");
        let torque = self.clamped_quotient(&mut c, numerator, var("g"));
        let mut inputs = self.pitch_inputs("controllers.sliding_mode");
        let own_position = self.own_position("sliding_mode", &mut c, &mut inputs);
        let doc = own_position_doc(&own_position);
        Ok(Program {
            name: "sliding_mode".into(),
            doc: "PD-sliding mode: e = θ_ref − θ, S = τ·ė + e, C_T = [−f1 − f2 + (K·sat(S) + ė)/τ]/g1, which imposes dS/dt = −K·sat(S); f1 + f2 and g1 from the spec's dynamics.".to_string() + doc,
            origin: "controllers.sliding_mode, dynamics.theta_dot".into(),
            constants: c.0,
            inputs,
            states: Vec::new(),
            bindings: vec![
                binding("error", var("theta_ref") - var("theta"), "rad", "pitch error e"),
                binding("surface", tau * (-var("theta_dot")) + var("error"), "rad", "sliding surface S = τ·ė + e"),
                binding("f", f, "rad/s^2", "f1 + f2: θ̈ at zero torque (dynamics.theta_dot with C = 0)"),
                binding("g", g, "rad/(N*m*s^2)", "g1 = dθ̈/dC (dynamics.theta_dot)"),
            ],
            outputs: vec![Self::law_torque(torque, own_position)],
            updates: Vec::new(),
            splits: vec![("theta".into(), PITCH_SPLITS), ("theta_dot".into(), RATE_SPLITS)],
        })
    }

    // ---- yaw and torque split ----------------------------------------------------------

    fn yaw(&self, gains: &YawLoop) -> Program {
        let limits = self.spec.commands;
        let cd = self.input_range("Cd");
        let mut c = Constants::default();
        let kp = c.add("KP", gains.kp, "N*m/rad", &self.gain_source("yaw", "kp"));
        let kd = c.add("KD", gains.kd, "N*m*s/rad", &self.gain_source("yaw", "kd"));
        let lo = c.add("CD_MIN", cd.lo, "N*m", "inputs.Cd.range[0]");
        let hi = c.add("CD_MAX", cd.hi, "N*m", "inputs.Cd.range[1]");
        Program {
            name: "yaw".into(),
            doc: "Yaw PD: Cd = kp·(δ_ref − δ) + kd·(δ̇_ref − δ̇), clamped to the range of Cd.".into(),
            origin: "controllers.yaw".into(),
            constants: c.0,
            inputs: vec![
                quantity(
                    "delta_error",
                    symmetric(limits.max_heading_error),
                    "rad",
                    &format!(
                        "δ_ref − δ (the Balancer holds it within commands.max_heading_error = ±{} rad)",
                        number(limits.max_heading_error)
                    ),
                ),
                quantity(
                    "rate_ref",
                    symmetric(limits.max_yaw_rate),
                    "rad/s",
                    &format!(
                        "yaw-rate reference: ± for turning, 0 otherwise (within commands.max_yaw_rate = {} rad/s)",
                        number(limits.max_yaw_rate)
                    ),
                ),
                quantity(
                    "delta_dot",
                    self.state_range("delta_dot"),
                    "rad/s",
                    "yaw rate",
                ),
            ],
            states: Vec::new(),
            bindings: Vec::new(),
            outputs: vec![output(
                "torque",
                (kp * var("delta_error") + kd * (var("rate_ref") - var("delta_dot"))).clamp(lo, hi),
                "N*m",
                "difference of the wheel torques Cd = CR − CL",
            )],
            updates: Vec::new(),
            splits: Vec::new(),
        }
    }

    fn torque_split(&self) -> Program {
        let mut c = Constants::default();
        let limit = c.add(
            "WHEEL_TORQUE_LIMIT",
            self.spec.actuators.wheel.torque_limit,
            "N*m",
            "actuators.wheel.torque_limit",
        );
        let half = |sum: Expr| (sum * 0.5).clamp(-limit.clone(), limit.clone());
        Program {
            name: "torque_split".into(),
            doc: "Split of the total and difference torques into wheel commands, CL = (C − Cd)/2, CR = (C + Cd)/2, each clamped to the wheel's torque limit.".into(),
            origin: "actuators.wheel, inputs.C, inputs.Cd".into(),
            constants: c.0,
            inputs: vec![
                quantity("total", self.input_range("C"), "N*m", "total torque C = C_T + C_X"),
                quantity("difference", self.input_range("Cd"), "N*m", "difference torque Cd from the yaw loop"),
            ],
            states: Vec::new(),
            bindings: Vec::new(),
            outputs: vec![
                output("left", half(var("total") - var("difference")), "N*m", "left wheel torque CL"),
                output("right", half(var("total") + var("difference")), "N*m", "right wheel torque CR"),
            ],
            updates: Vec::new(),
            splits: Vec::new(),
        }
    }
}
