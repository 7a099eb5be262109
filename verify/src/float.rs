//! The floating-point reference controllers, written from the design and the paper's laws.
//!
//! Each is one [`FloatController`] of a [`ControllerKind`]: the same estimator
//! ([`crate::estimation`]: Kalman filter with the design's gain, accelerometer compensated
//! for the base's acceleration by default, encoder odometry), operation handling, position
//! PD, yaw PD and torque split around one pitch law. Nothing here reads codegen's IR: the
//! reference must be able to catch its bugs.
//!
//! # Signs
//! The spec's conventions throughout: θ > 0 leans toward +x, C > 0 drives the wheels
//! toward +x and pitches the body back. Errors are `e = ref − measured`; linear laws are
//! `u = −K·x` on the state (or `−gain·e` on an error), so the gains look "wrong-way".
//!
//! # The laws
//! With `θr` the pitch reference (`θ̇r = θ̈r = 0`: references are steps), `θ̂, θ̇̂, x̂, ẋ̂` the
//! estimates, `f = f1 + f2` and `g1` the spec's pitch dynamics `θ̈ = f + g1·C` evaluated at
//! the estimates (nominal parameters; compiled once from the spec's `theta_dot` equation, with
//! `f` its value at `C = 0` and `g1` its symbolic derivative in `C`):
//!
//! - **Position PD** (position loop on): `C_X = sat(−(kp·(x_ref − x̂) + kd·(0 − ẋ̂)), clamp)`,
//!   clamp = `clamp_pct`% of the rated torque of both wheels (from the design).
//! - **Pole placement / LQR:** full-state `C = −K·(x̂ − x_ref)` with `K` from the design;
//!   its position part `−K3·(x̂ − x_ref) − K4·ẋ̂` is this law's position loop and takes the
//!   same clamp (the paper: all four laws share the clamped inner position loop); it is
//!   dropped when the position loop is off.
//! - **PID multi-loop:** `C_T = −(kp·e + ki·z + kd·ė)`, `e = θr − θ̂`, `ė = −θ̇̂` (derivative on
//!   the measurement, as the design's loop), `z ← sat(z + Ts·e, integral_limit)` after use
//!   (forward Euler; the spec's `controllers.pid.integral_limit` is the anti-windup);
//!   gains from the design's PID loop `K = [−kp, −kd, −kpx, −kdx, ki]`. `C = C_T + C_X`.
//! - **PD-backstepping:** `e1 = θr − θ̂`, `z1 ← sat(z1 + Ts·e1, integral_limit)` after use
//!   (`controllers.backstepping.integral_limit`),
//!   `e2 = k1·e1 + c1·z1 − θ̇̂`, law `[(1 + c1 − k1²)·e1 + (k1 + k2)·e2 − k1·c1·z1 − f]/g1`.
//! - **PD-sliding mode:** `e = θr − θ̂`, `ė = −θ̇̂`, `S = τ·ė + e`,
//!   law `[−f + (K·sat(S, sat_limit) + ė)/τ]/g1`.
//! - **Combining** (backstepping and sliding mode, the laws of the paper's eq. 16/25):
//!   `additive` gives `C = C_X + law`; `printed` gives `C_T = law − C_X` and so
//!   `C = C_X + C_T = law`: the position loop cancels (erratum 1). Pole placement and PID
//!   are always additive.
//! - **Yaw PD:** `Cd = kp·(δ_ref − δ̂) + kd·(δ̇_ref − δ̇̂)`, gains from the design.
//! - **Split and limits:** `CL = (C − Cd)/2`, `CR = (C + Cd)/2`, each clipped to
//!   `±torque_limit`. The paper has no anti-windup; the integral limits are the spec's.
//!
//! # Operations
//! - `balance`: `θr = 0`, position loop on, holding the position and heading at the time of
//!   the command (the last estimate before it; 0 at power-up).
//! - `forward` / `backward`: `θr = ±theta`, position loop off, heading held.
//! - `turn_left` / `turn_right`: a rate command, `δ̇_ref = ±yaw_rate` (δ > 0 turns left); the
//!   heading reference follows the heading while turning, so only the rate is regulated;
//!   position held as for `balance` (or, coming from a free motion, from the command on).
//! - `goto`: `θr = 0`, position loop on with `x_ref = x`.
//!
//! Commands are clamped to the spec's `[commands]` limits (lean, yaw rate, and the heading
//! error the yaw PD acts on), which the firmware holds them to as well.
//!
//! A step whose torque is not finite (a singular `g1`, a corrupted reading) outputs zero
//! torque and flags a fault in [`StepInfo`].

use design::DesignReport;
use model_spec::Spec;
use model_spec::expr::Expr;
use model_spec::flat::{Arithmetic, FlatProgram, Registers, Signature};
use model_spec::spec::{CommandLimits, Operation, PositionCombine};

use crate::VerifyError;
use crate::controller::{Controller, StateEstimate, StepInfo};
use crate::estimation::{AccelerationModel, Compensation, Estimator, SensorDecoding};
use crate::plant::{Layout, WheelTorques};
use crate::sensors::{Adc, EncoderGeometry, SensorReadings};

/// The reference controllers.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ControllerKind {
    /// Full-state feedback with the design's pole-placement gain.
    PolePlacement,
    /// Full-state feedback with the design's discrete LQR gain (not in the paper).
    Lqr,
    /// The pitch PID plus the position PD.
    Pid,
    /// PD-backstepping plus the position PD.
    Backstepping,
    /// PD-sliding mode plus the position PD.
    SlidingMode,
}

impl ControllerKind {
    /// The paper's four controllers.
    pub const PAPER: [ControllerKind; 4] = [
        ControllerKind::PolePlacement,
        ControllerKind::Pid,
        ControllerKind::Backstepping,
        ControllerKind::SlidingMode,
    ];

    /// The paper's controllers that `spec` declares, in [`ControllerKind::PAPER`] order: the
    /// firmware has only these laws, so the suite runs only these.
    pub fn declared(spec: &Spec) -> Vec<ControllerKind> {
        ControllerKind::PAPER
            .into_iter()
            .filter(|kind| spec.controllers.declares(kind.name()))
            .collect()
    }

    /// Every kind.
    pub const ALL: [ControllerKind; 5] = [
        ControllerKind::PolePlacement,
        ControllerKind::Lqr,
        ControllerKind::Pid,
        ControllerKind::Backstepping,
        ControllerKind::SlidingMode,
    ];

    /// Its name in reports.
    pub fn name(self) -> &'static str {
        match self {
            ControllerKind::PolePlacement => "pole_placement",
            ControllerKind::Lqr => "lqr",
            ControllerKind::Pid => "pid",
            ControllerKind::Backstepping => "backstepping",
            ControllerKind::SlidingMode => "sliding_mode",
        }
    }
}

impl std::fmt::Display for ControllerKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// The spec's pitch dynamics `θ̈ = f(x) + g1(x)·C`, compiled for the nonlinear laws.
#[derive(Clone, Debug)]
struct PitchModel {
    program: FlatProgram,
    registers: Registers<f64>,
    state: Vec<f64>,
    layout: Layout,
}

impl PitchModel {
    fn new(spec: &Spec, layout: Layout) -> Result<PitchModel, VerifyError> {
        let theta_ddot = spec.expand(&spec.states[layout.theta_dot].derivative);
        let g1 = theta_ddot
            .derivative(&spec.inputs[layout.total].name)
            .map_err(|error| VerifyError::Design(format!("d(theta_ddot)/dC: {error}")))?;
        let zero_inputs = |expr: &Expr| {
            expr.substitute(&|name: &str| spec.input_index(name).map(|_| Expr::Num(0.0)))
        };
        let names: Vec<&str> = spec.states.iter().map(|s| s.name.as_str()).collect();
        let nominal = |name: &str| spec.parameter(name);
        let program = FlatProgram::compile(
            &[zero_inputs(&theta_ddot), zero_inputs(&g1)],
            &Signature::new(&names).with_constants(&nominal),
            Arithmetic::Fused,
        )?;
        let registers = program.registers(&[])?;
        Ok(PitchModel {
            program,
            registers,
            state: vec![0.0; layout.n_states],
            layout,
        })
    }

    /// `(f, g1)` at the estimate, or `None` where it cannot be evaluated.
    fn eval(&mut self, estimate: &StateEstimate) -> Option<(f64, f64)> {
        let layout = self.layout;
        self.state[layout.theta] = estimate.theta;
        self.state[layout.theta_dot] = estimate.theta_dot;
        self.state[layout.x] = estimate.x;
        self.state[layout.x_dot] = estimate.x_dot;
        if let Some(index) = layout.delta {
            self.state[index] = estimate.delta;
        }
        if let Some(index) = layout.delta_dot {
            self.state[index] = estimate.delta_dot;
        }
        let mut out = [0.0; 2];
        self.program
            .eval(&mut self.registers, &self.state, &mut out)
            .ok()?;
        (out[1] != 0.0).then_some((out[0], out[1]))
    }
}

/// The pitch law of one controller kind.
#[derive(Clone, Debug)]
enum PitchLaw {
    FullState {
        k: [f64; 4],
    },
    Pid {
        kp: f64,
        ki: f64,
        kd: f64,
        integral_limit: f64,
    },
    Backstepping {
        k1: f64,
        k2: f64,
        c1: f64,
        integral_limit: f64,
        model: Box<PitchModel>,
    },
    SlidingMode {
        tau: f64,
        k: f64,
        sat_limit: f64,
        model: Box<PitchModel>,
    },
}

/// The position PD.
#[derive(Clone, Copy, Debug)]
struct PositionGains {
    kp: f64,
    kd: f64,
    clamp: f64,
    combine: PositionCombine,
}

/// The references and modes the operations set.
#[derive(Clone, Debug, Default)]
struct Mode {
    last: Option<Operation>,
    theta_ref: f64,
    position_on: bool,
    x_ref: f64,
    turning: bool,
    delta_ref: f64,
    delta_rate_ref: f64,
}

/// A floating-point reference controller.
#[derive(Clone, Debug)]
pub struct FloatController {
    kind: ControllerKind,
    name: String,
    law: PitchLaw,
    position: Option<PositionGains>,
    yaw: Option<[f64; 2]>,
    limits: CommandLimits,
    torque_limit: f64,
    ts: f64,
    estimator: Estimator,
    integral: f64,
    mode: Mode,
    info: StepInfo,
    /// `(C, Cd)` commanded at the previous step, after the wheel limits.
    previous: (f64, f64),
}

fn finite(values: &[f64], what: &str) -> Result<(), VerifyError> {
    if values.iter().all(|v| v.is_finite()) {
        Ok(())
    } else {
        Err(VerifyError::Design(format!(
            "{what} has a non-finite gain: {values:?}"
        )))
    }
}

impl FloatController {
    /// The reference controller of `kind` for a spec and its design. Fails when the spec
    /// does not declare the controller or the design has no gain for it.
    pub fn new(
        kind: ControllerKind,
        spec: &Spec,
        design: &DesignReport,
    ) -> Result<FloatController, VerifyError> {
        FloatController::with_compensation(kind, spec, design, Compensation::default())
    }

    /// [`FloatController::new`] with a choice of accelerometer compensation
    /// ([`crate::estimation`] explains why the default compensates).
    pub fn with_compensation(
        kind: ControllerKind,
        spec: &Spec,
        design: &DesignReport,
        compensation: Compensation,
    ) -> Result<FloatController, VerifyError> {
        let layout = Layout::of(spec)?;
        let missing = |what: &str| VerifyError::Design(format!("the design has no {what}"));
        let full_state = |k: &[f64], what: &str| -> Result<PitchLaw, VerifyError> {
            match *k {
                [k0, k1, k2, k3] => {
                    finite(k, what)?;
                    Ok(PitchLaw::FullState {
                        k: [k0, k1, k2, k3],
                    })
                }
                _ => Err(VerifyError::Design(format!(
                    "{what} must act on [theta, theta_dot, x, x_dot], got {} gains",
                    k.len()
                ))),
            }
        };
        let law =
            match kind {
                ControllerKind::PolePlacement => {
                    let design = design
                        .controllers
                        .pole_placement
                        .as_ref()
                        .ok_or_else(|| missing("pole-placement gain"))?;
                    if design.states != spec.balance_subsystem().states {
                        return Err(VerifyError::Design(
                            "the pole-placement gain is not on [theta, theta_dot, x, x_dot]".into(),
                        ));
                    }
                    full_state(&design.k, "the pole-placement gain")?
                }
                ControllerKind::Lqr => {
                    let design = design
                        .controllers
                        .lqr
                        .as_ref()
                        .ok_or_else(|| missing("LQR gain"))?;
                    if design.states != spec.balance_subsystem().states {
                        return Err(VerifyError::Design(
                            "the LQR gain is not on [theta, theta_dot, x, x_dot]".into(),
                        ));
                    }
                    full_state(&design.k_discrete, "the LQR gain")?
                }
                ControllerKind::Pid => {
                    let design = design
                        .controllers
                        .pid
                        .as_ref()
                        .ok_or_else(|| missing("PID loop"))?;
                    let integral_limit = spec
                        .controllers
                        .pid
                        .as_ref()
                        .ok_or_else(|| VerifyError::Design("the spec has no PID".into()))?
                        .integral_limit;
                    match design.k.as_slice() {
                        &[k_theta, k_rate, _, _, k_integral] => {
                            finite(&design.k, "the PID loop")?;
                            PitchLaw::Pid {
                                kp: -k_theta,
                                kd: -k_rate,
                                ki: k_integral,
                                integral_limit,
                            }
                        }
                        other => {
                            return Err(VerifyError::Design(format!(
                                "the PID loop must have 5 gains, got {}",
                                other.len()
                            )));
                        }
                    }
                }
                ControllerKind::Backstepping => {
                    let gains = spec.controllers.backstepping.as_ref().ok_or_else(|| {
                        VerifyError::Design("the spec has no backstepping".into())
                    })?;
                    finite(&[gains.k1, gains.k2, gains.c1], "backstepping")?;
                    PitchLaw::Backstepping {
                        k1: gains.k1,
                        k2: gains.k2,
                        c1: gains.c1,
                        integral_limit: gains.integral_limit,
                        model: Box::new(PitchModel::new(spec, layout)?),
                    }
                }
                ControllerKind::SlidingMode => {
                    let gains = spec.controllers.sliding_mode.as_ref().ok_or_else(|| {
                        VerifyError::Design("the spec has no sliding mode".into())
                    })?;
                    finite(&[gains.tau, gains.k, gains.sat_limit], "sliding mode")?;
                    if gains.tau == 0.0 {
                        return Err(VerifyError::Design("sliding mode needs tau != 0".into()));
                    }
                    PitchLaw::SlidingMode {
                        tau: gains.tau,
                        k: gains.k,
                        sat_limit: gains.sat_limit.abs(),
                        model: Box::new(PitchModel::new(spec, layout)?),
                    }
                }
            };
        let position = match &spec.controllers.position {
            Some(position) => {
                let clamp = design
                    .controllers
                    .position_clamp_torque
                    .unwrap_or_else(|| position.clamp_torque(&spec.actuators))
                    .abs();
                // The law's own gains, or the shared ones; the full-state laws use only the
                // clamp (their position part is K3, K4).
                let gains = match kind {
                    ControllerKind::PolePlacement | ControllerKind::Lqr => position
                        .gains(kind.name())
                        .unwrap_or(model_spec::spec::PositionGains { kp: 0.0, kd: 0.0 }),
                    _ => position.gains(kind.name()).ok_or_else(|| {
                        VerifyError::Design(format!(
                            "the spec has no position gains for {}",
                            kind.name()
                        ))
                    })?,
                };
                finite(&[gains.kp, gains.kd, clamp], "the position loop")?;
                Some(PositionGains {
                    kp: gains.kp,
                    kd: gains.kd,
                    clamp,
                    combine: position.combine,
                })
            }
            None => None,
        };
        let yaw = match &design.controllers.yaw {
            Some(yaw) => match yaw.k.as_slice() {
                &[kp, kd] if kp.is_finite() && kd.is_finite() => Some([kp, kd]),
                other => {
                    return Err(VerifyError::Design(format!(
                        "the yaw gain must be two finite numbers, got {other:?}"
                    )));
                }
            },
            None => None,
        };
        let kalman = design
            .kalman
            .as_ref()
            .ok_or_else(|| missing("Kalman gain"))?;
        let decoding = SensorDecoding {
            gyro: Adc::new(spec.sensors.gyro.adc_bits, spec.sensors.gyro.full_scale)?,
            accelerometer: Adc::new(
                spec.sensors.accelerometer.adc_bits,
                spec.sensors.accelerometer.full_scale,
            )?,
            encoders: EncoderGeometry::of(spec)?,
        };
        let ts = spec.target.sample_time;
        Ok(FloatController {
            kind,
            name: kind.name().to_string(),
            law,
            position,
            yaw,
            limits: spec.commands,
            torque_limit: spec.actuators.wheel.torque_limit,
            ts,
            estimator: Estimator::new(
                spec,
                decoding,
                kalman,
                match compensation {
                    Compensation::Model => Some(AccelerationModel::new(spec)?),
                    Compensation::Off => None,
                },
            )?,
            integral: 0.0,
            mode: Mode::default(),
            info: StepInfo::default(),
            previous: (0.0, 0.0),
        })
    }

    /// Which controller this is.
    pub fn kind(&self) -> ControllerKind {
        self.kind
    }

    /// The combine rule of the position loop (None without one).
    pub fn combine(&self) -> Option<PositionCombine> {
        self.position.map(|p| p.combine)
    }

    /// Overrides how the position torque combines (erratum 1: `printed` shows the
    /// cancellation).
    pub fn with_combine(mut self, combine: PositionCombine) -> FloatController {
        if let Some(position) = &mut self.position {
            position.combine = combine;
        }
        if combine == PositionCombine::Printed {
            self.name = format!("{}(printed)", self.kind.name());
        } else {
            self.name = self.kind.name().to_string();
        }
        self
    }

    /// Sets the references for an operation when it changes; `before` is the estimate of
    /// the previous sample (the state at the time of the command).
    fn apply(&mut self, command: &Operation, before: &StateEstimate) {
        if self.mode.last.as_ref() == Some(command) {
            return;
        }
        let limits = self.limits;
        let mode = &mut self.mode;
        let hold_position_from_free_motion = |mode: &mut Mode| {
            if !mode.position_on {
                mode.x_ref = before.x;
            }
            mode.position_on = true;
        };
        let stop_turning = |mode: &mut Mode| {
            mode.turning = false;
            mode.delta_rate_ref = 0.0;
        };
        match *command {
            Operation::Balance => {
                mode.theta_ref = 0.0;
                mode.position_on = true;
                mode.x_ref = before.x;
                mode.delta_ref = before.delta;
                stop_turning(mode);
            }
            Operation::Forward { theta } | Operation::Backward { theta } => {
                let sign = if matches!(command, Operation::Forward { .. }) {
                    1.0
                } else {
                    -1.0
                };
                mode.theta_ref = sign * theta.clamp(0.0, limits.max_lean);
                mode.position_on = false;
                stop_turning(mode);
            }
            Operation::TurnLeft { yaw_rate } | Operation::TurnRight { yaw_rate } => {
                let sign = if matches!(command, Operation::TurnLeft { .. }) {
                    1.0
                } else {
                    -1.0
                };
                mode.theta_ref = 0.0;
                hold_position_from_free_motion(mode);
                mode.turning = true;
                mode.delta_rate_ref = sign * yaw_rate.clamp(0.0, limits.max_yaw_rate);
            }
            Operation::Goto { x } => {
                mode.theta_ref = 0.0;
                mode.position_on = true;
                mode.x_ref = x;
                stop_turning(mode);
            }
        }
        mode.last = Some(command.clone());
    }

    /// The position PD's torque and whether it clamped (zero with the loop off).
    fn position_torque(&self, estimate: &StateEstimate) -> (f64, bool) {
        match (self.position, self.mode.position_on) {
            (Some(gains), true) => {
                let raw = -(gains.kp * (self.mode.x_ref - estimate.x)
                    + gains.kd * (0.0 - estimate.x_dot));
                clamp_flag(raw, gains.clamp)
            }
            _ => (0.0, false),
        }
    }

    /// The total torque C.
    fn total_torque(&mut self, estimate: &StateEstimate) -> f64 {
        let theta_ref = self.mode.theta_ref;
        let (c_x, clamped) = self.position_torque(estimate);
        let combine = self
            .position
            .map_or(PositionCombine::Additive, |p| p.combine);
        let ts = self.ts;
        let (total, c_x, clamped) = match &mut self.law {
            PitchLaw::FullState { k } => {
                let pitch = -k[0] * (estimate.theta - theta_ref) - k[1] * estimate.theta_dot;
                let (c_x, clamped) = if self.mode.position_on {
                    let raw = -k[2] * (estimate.x - self.mode.x_ref) - k[3] * estimate.x_dot;
                    match self.position {
                        Some(gains) => clamp_flag(raw, gains.clamp),
                        None => (raw, false),
                    }
                } else {
                    (0.0, false)
                };
                (pitch + c_x, c_x, clamped)
            }
            PitchLaw::Pid {
                kp,
                ki,
                kd,
                integral_limit,
            } => {
                let e = theta_ref - estimate.theta;
                let e_dot = -estimate.theta_dot;
                let c_t = -(*kp * e + *ki * self.integral + *kd * e_dot);
                self.integral = (self.integral + ts * e).clamp(-*integral_limit, *integral_limit);
                (c_t + c_x, c_x, clamped)
            }
            PitchLaw::Backstepping {
                k1,
                k2,
                c1,
                integral_limit,
                model,
            } => {
                let e1 = theta_ref - estimate.theta;
                let z1 = self.integral;
                let e2 = *k1 * e1 + *c1 * z1 - estimate.theta_dot;
                self.integral = (self.integral + ts * e1).clamp(-*integral_limit, *integral_limit);
                let law = model.eval(estimate).map_or(f64::NAN, |(f, g1)| {
                    ((1.0 + *c1 - *k1 * *k1) * e1 + (*k1 + *k2) * e2 - *k1 * *c1 * z1 - f) / g1
                });
                (combined(law, c_x, combine), c_x, clamped)
            }
            PitchLaw::SlidingMode {
                tau,
                k,
                sat_limit,
                model,
            } => {
                let e = theta_ref - estimate.theta;
                let e_dot = -estimate.theta_dot;
                let s = *tau * e_dot + e;
                let law = model.eval(estimate).map_or(f64::NAN, |(f, g1)| {
                    (-f + (*k * s.max(-*sat_limit).min(*sat_limit) + e_dot) / *tau) / g1
                });
                (combined(law, c_x, combine), c_x, clamped)
            }
        };
        self.info.position_torque = c_x;
        self.info.position_clamped = clamped;
        total
    }

    /// The yaw PD's torque difference Cd.
    fn yaw_torque(&self, estimate: &StateEstimate) -> f64 {
        match self.yaw {
            Some([kp, kd]) => {
                let limit = self.limits.max_heading_error;
                kp * (self.mode.delta_ref - estimate.delta).clamp(-limit, limit)
                    + kd * (self.mode.delta_rate_ref - estimate.delta_dot)
            }
            None => 0.0,
        }
    }
}

/// `(sat(value, limit), clamped?)` (never panics: NaN limits pass the value through).
fn clamp_flag(value: f64, limit: f64) -> (f64, bool) {
    let clamped = value.max(-limit).min(limit);
    (clamped, clamped != value)
}

/// The total torque of a nonlinear law with the position torque.
fn combined(law: f64, c_x: f64, combine: PositionCombine) -> f64 {
    match combine {
        PositionCombine::Additive => c_x + law,
        // C_T = law − C_X as printed; C = C_X + C_T.
        PositionCombine::Printed => c_x + (law - c_x),
    }
}

impl Controller for FloatController {
    fn name(&self) -> &str {
        &self.name
    }

    fn reset(&mut self) {
        self.estimator.reset();
        self.previous = (0.0, 0.0);
        self.integral = 0.0;
        self.mode = Mode::default();
        self.info = StepInfo::default();
    }

    fn step(&mut self, sensors: &SensorReadings, command: &Operation) -> WheelTorques {
        let before = self.estimator.last();
        let estimate = self.estimator.update(sensors, self.previous);
        self.apply(command, &before);
        if self.mode.turning {
            // A turn regulates the rate only: the heading reference follows the heading.
            self.mode.delta_ref = estimate.delta;
        }
        let total = self.total_torque(&estimate);
        let difference = self.yaw_torque(&estimate);
        self.info.theta_ref = self.mode.theta_ref;
        self.info.x_ref = self.mode.position_on.then_some(self.mode.x_ref);
        let requested = WheelTorques::from_total_and_difference(total, difference);
        self.info.fault = !(requested.left.is_finite() && requested.right.is_finite());
        let applied = if self.info.fault {
            WheelTorques::default()
        } else {
            requested.limited(self.torque_limit)
        };
        self.previous = (applied.total(), applied.difference());
        applied
    }

    fn estimate(&self) -> Option<StateEstimate> {
        Some(self.estimator.last())
    }

    fn info(&self) -> Option<StepInfo> {
        Some(self.info)
    }
}
