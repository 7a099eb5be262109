//! The checked robot spec: what every later stage reads.
//!
//! A [`Spec`] only exists once its source has been decoded and validated as a whole
//! ([`Spec::load`], [`Spec::parse`]). Every expression in it has been parsed, its names
//! resolved, its definitions made acyclic, its units checked, and its dynamics shown to be
//! differentiable at the upright equilibrium, so later stages need not re-check any of it.

mod decode;
pub mod defaults;
pub(crate) mod raw;
pub mod synthesis;
mod validate;

use std::ops::Range;

use indexmap::IndexMap;
use serde::Serialize;

use crate::diagnostic::{Diagnostics, SourceFile};
use crate::expr::Expr;
use crate::units::Dimension;
pub use synthesis::GainSynthesis;

/// The path of the bundled spec inside the workspace, relative to the `model-spec` crate.
pub const BUNDLED_SPEC_RELATIVE_PATH: &str = "robots/asac2011.toml";

/// The bundled spec's absolute path. It is read at run time, not compiled in, so that
/// editing the spec recompiles nothing that depends on this crate.
pub const BUNDLED_SPEC_PATH: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/robots/asac2011.toml");

/// The bundled spec's text, read from [`BUNDLED_SPEC_PATH`].
pub fn bundled_spec_text() -> std::io::Result<String> {
    std::fs::read_to_string(BUNDLED_SPEC_PATH)
}

/// The bundled spec's path as printed in diagnostics.
pub const BUNDLED_SPEC_DISPLAY_PATH: &str = "model-spec/robots/asac2011.toml";

/// The parameter that is gravity, m/s² (a required name; README "Required names").
pub const GRAVITY: &str = "g";

/// The parameter that is the wheel radius, m (a required name).
pub const WHEEL_RADIUS: &str = "R";

/// The parameter that is the distance between the wheels' contact patches, m (a required
/// name when the spec declares the heading state `delta`).
pub const TRACK_WIDTH: &str = "D";

/// A validated robot spec.
///
/// It exists only through validation: the struct is `#[non_exhaustive]`, so no other crate
/// can write one, not even as a modified copy of a valid one. Its fields stay public for
/// reading and for the Monte Carlo draws, which clone a spec and change parameter values:
///
/// ```
/// let mut spec = model_spec::Spec::bundled().map_err(|d| d.to_string())?;
/// if let Some(body) = spec.parameters.get_mut("Mb") {
///     body.value *= 1.1;
/// }
/// # Ok::<(), String>(())
/// ```
///
/// Building one by hand does not compile:
///
/// ```compile_fail,E0639
/// let valid = model_spec::Spec::bundled().map_err(|d| d.to_string())?;
/// let forged = model_spec::Spec { ..valid };
/// # Ok::<(), String>(())
/// ```
#[derive(Clone, Debug)]
#[non_exhaustive]
pub struct Spec {
    /// The source it was read from.
    pub source: SourceFile,
    /// `[robot]`.
    pub robot: Robot,
    /// `[parameters]`, in file order.
    pub parameters: IndexMap<String, Parameter>,
    /// `[definitions]`, in dependency order: each uses only parameters, states, inputs and
    /// definitions before it.
    pub definitions: IndexMap<String, Definition>,
    /// `[states]`, in state-vector order, each with its dynamics.
    pub states: Vec<State>,
    /// `[inputs]`, in input-vector order.
    pub inputs: Vec<Input>,
    /// `[sensors]`.
    pub sensors: Sensors,
    /// `[actuators]`.
    pub actuators: Actuators,
    /// `[controllers]`.
    pub controllers: Controllers,
    /// `[commands]`, with the derived defaults filled in.
    pub commands: CommandLimits,
    /// `[estimator]`.
    pub estimator: Estimator,
    /// `[target]`.
    pub target: Target,
    /// `[[scenarios]]`, in file order.
    pub scenarios: Vec<Scenario>,
}

/// Where a value was written: a byte span of the spec's source.
pub type SourceSpan = Range<usize>;

/// `[robot]`.
#[derive(Clone, Debug, Serialize)]
pub struct Robot {
    /// A short name.
    pub name: String,
    /// A one-line description.
    pub doc: String,
}

/// A physical parameter.
#[derive(Clone, Debug, Serialize)]
pub struct Parameter {
    /// Nominal value, in `unit`.
    pub value: f64,
    /// The unit as written, e.g. `m/s^2`.
    pub unit: String,
    /// The unit's dimension.
    #[serde(skip)]
    pub dimension: Dimension,
    /// One-line description.
    pub doc: String,
    /// The absolute +/- uncertainty, when the spec declares one (either form).
    pub uncertainty: Option<f64>,
}

impl Parameter {
    /// The range `[value - uncertainty, value + uncertainty]`, or the nominal point.
    pub fn range(&self) -> (f64, f64) {
        let spread = self.uncertainty.unwrap_or(0.0);
        (self.value - spread, self.value + spread)
    }
}

/// A named expression.
#[derive(Clone, Debug)]
pub struct Definition {
    /// The expression as written.
    pub text: String,
    /// The parsed expression.
    pub expr: Expr,
    /// Its dimension, inferred from its operands.
    pub dimension: Dimension,
}

/// A state variable.
#[derive(Clone, Debug, Serialize)]
pub struct State {
    /// The name used in expressions.
    pub name: String,
    /// The unit as written.
    pub unit: String,
    /// The unit's dimension.
    #[serde(skip)]
    pub dimension: Dimension,
    /// The operating range `[min, max]`.
    pub range: [f64; 2],
    /// One-line description.
    pub doc: String,
    /// Its time derivative, as written in `[dynamics]`.
    pub derivative_text: String,
    /// Its time derivative, parsed.
    #[serde(skip)]
    pub derivative: Expr,
}

/// An input variable.
#[derive(Clone, Debug, Serialize)]
pub struct Input {
    /// The name used in expressions.
    pub name: String,
    /// The unit as written.
    pub unit: String,
    /// The unit's dimension.
    #[serde(skip)]
    pub dimension: Dimension,
    /// The hard limit `[min, max]`.
    pub range: [f64; 2],
    /// One-line description.
    pub doc: String,
}

/// `[sensors]`.
#[derive(Clone, Debug, Serialize)]
pub struct Sensors {
    /// The rate gyro.
    pub gyro: Gyro,
    /// The two-axis accelerometer.
    pub accelerometer: Accelerometer,
    /// The wheel encoders.
    pub encoders: Encoders,
}

/// One LSB of a signed ADC reading of `bits` bits spanning ±`full_scale`.
pub fn adc_lsb(full_scale: f64, bits: u32) -> f64 {
    full_scale / f64::from(1u32 << (bits.max(1) - 1))
}

/// A rate gyro read through an ADC.
#[derive(Clone, Debug, Serialize)]
pub struct Gyro {
    /// The state it measures (a rate).
    pub measures: String,
    /// Full scale, +/- in the measured state's unit.
    pub full_scale: f64,
    /// ADC resolution.
    pub adc_bits: u32,
    /// White noise standard deviation per sample.
    pub noise_std: f64,
    /// The largest constant bias.
    pub bias: f64,
}

/// A two-axis accelerometer read through an ADC.
#[derive(Clone, Debug, Serialize)]
pub struct Accelerometer {
    /// Full scale, +/- m/s^2.
    pub full_scale: f64,
    /// ADC resolution.
    pub adc_bits: u32,
    /// White noise standard deviation per sample and axis, m/s^2.
    pub noise_std: f64,
    /// The largest constant bias per axis, m/s^2.
    pub bias: f64,
}

/// The incremental wheel encoders.
#[derive(Clone, Debug, Serialize)]
pub struct Encoders {
    /// Counts per wheel revolution, after decoding.
    pub counts_per_rev: u32,
    /// Width of the hardware counter; it wraps.
    pub counter_bits: u32,
}

/// `[actuators]`.
#[derive(Clone, Debug, Serialize)]
pub struct Actuators {
    /// Each of the two wheel motors.
    pub wheel: Wheel,
}

/// One wheel motor.
#[derive(Clone, Debug, Serialize)]
pub struct Wheel {
    /// The largest torque it delivers, N*m.
    pub torque_limit: f64,
    /// Its rated torque, N*m.
    pub rated_torque: f64,
}

/// `[controllers]`: every controller the spec declares.
#[derive(Clone, Debug, Default, Serialize)]
pub struct Controllers {
    /// Full-state feedback by pole placement.
    pub pole_placement: Option<PolePlacement>,
    /// Full-state feedback by LQR.
    pub lqr: Option<Lqr>,
    /// Pitch PID of the multi-loop controller.
    pub pid: Option<Pid>,
    /// PD-backstepping pitch law.
    pub backstepping: Option<Backstepping>,
    /// PD-sliding-mode pitch law.
    pub sliding_mode: Option<SlidingMode>,
    /// The slow position PD shared by the pitch laws.
    pub position: Option<PositionLoop>,
    /// The yaw PD.
    pub yaw: Option<YawLoop>,
    /// The gains computed from the spec's `poles`, one entry per controller so given.
    pub synthesized: Vec<GainSynthesis>,
}

impl Controllers {
    /// Whether the spec declares the controller of section `controllers.<name>`
    /// (`pole_placement`, `lqr`, `pid`, `backstepping`, `sliding_mode`, `position`, `yaw`).
    pub fn declares(&self, name: &str) -> bool {
        match name {
            "pole_placement" => self.pole_placement.is_some(),
            "lqr" => self.lqr.is_some(),
            "pid" => self.pid.is_some(),
            "backstepping" => self.backstepping.is_some(),
            "sliding_mode" => self.sliding_mode.is_some(),
            "position" => self.position.is_some(),
            "yaw" => self.yaw.is_some(),
            _ => false,
        }
    }

    /// The index of `controller`'s record among [`Controllers::synthesized`].
    pub fn synthesis_index(&self, controller: &str) -> Option<usize> {
        self.synthesized
            .iter()
            .position(|s| s.controller == controller)
    }

    /// The spec entry a gain came from: `controllers.<controller>.<key>` as written, or
    /// the `poles` it was designed from.
    pub fn gain_source(&self, controller: &str, key: &str) -> String {
        match self
            .synthesized
            .iter()
            .find(|s| s.controller == controller && s.gain(key).is_some())
        {
            Some(_) => format!("controllers.{controller}.poles (`{key}` designed from them)"),
            None => format!("controllers.{controller}.{key}"),
        }
    }
}

/// A subsystem a linear controller acts on: states and one input, by index.
#[derive(Clone, Debug, Serialize)]
pub struct Subsystem {
    /// State names, in the controller's order.
    pub states: Vec<String>,
    /// Indices of those states in the spec's state vector.
    pub state_indices: Vec<usize>,
    /// The input name.
    pub input: String,
    /// Index of the input in the spec's input vector.
    pub input_index: usize,
}

/// A complex pole `re + i*im`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Pole {
    /// Real part, 1/s.
    pub re: f64,
    /// Imaginary part, rad/s.
    pub im: f64,
}

/// Pole placement.
#[derive(Clone, Debug, Serialize)]
pub struct PolePlacement {
    /// The states and input it acts on.
    pub subsystem: Subsystem,
    /// The requested closed-loop poles.
    pub poles: Vec<Pole>,
    /// The paper's published gain, audited only.
    pub published_gain: Option<Vec<f64>>,
}

/// LQR.
#[derive(Clone, Debug, Serialize)]
pub struct Lqr {
    /// The states and input it acts on.
    pub subsystem: Subsystem,
    /// Diagonal state weights.
    pub q: Vec<f64>,
    /// Input weight.
    pub r: f64,
}

/// Pitch PID gains.
#[derive(Clone, Debug, Serialize)]
pub struct Pid {
    /// Proportional gain, N*m/rad.
    pub kp: f64,
    /// Integral gain, N*m/(rad*s).
    pub ki: f64,
    /// Derivative gain, N*m*s/rad.
    pub kd: f64,
    /// Anti-windup: the integral of the pitch error is held within +/- this, rad*s
    /// (default C_max/ki, [`defaults::pid_integral_limit`]).
    pub integral_limit: f64,
}

/// PD-backstepping gains.
#[derive(Clone, Debug, Serialize)]
pub struct Backstepping {
    /// Gain on e1, 1/s.
    pub k1: f64,
    /// Gain on e2, 1/s.
    pub k2: f64,
    /// Gain on the integral z1, 1/s^2.
    pub c1: f64,
    /// Anti-windup: z1 is held within +/- this, rad*s (default C_max*|g1(0)|/(k1*c1),
    /// [`defaults::backstepping_integral_limit`]).
    pub integral_limit: f64,
}

/// PD-sliding-mode gains.
#[derive(Clone, Debug, Serialize)]
pub struct SlidingMode {
    /// Time constant of the sliding surface S = tau*de/dt + e, s.
    pub tau: f64,
    /// Reaching gain, 1/s.
    pub k: f64,
    /// Clipping of sat(S), rad.
    pub sat_limit: f64,
}

/// How the position torque combines with the pitch torque.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum PositionCombine {
    /// C = C_X + C_T, C_T the pitch law alone (erratum 1 fixed).
    Additive,
    /// The paper's printed C_T = [...]/g1 - C_X, which cancels the position loop.
    Printed,
}

/// The position PD.
#[derive(Clone, Debug, Serialize)]
pub struct PositionLoop {
    /// The gains `[controllers.position]` gives every law without its own; `None` when it
    /// gives `poles` instead.
    pub shared: Option<PositionGains>,
    /// Gains a law takes instead of the shared ones, by law (`pid`, `backstepping`,
    /// `sliding_mode`): designed from the PID's `poles`, or for each law from
    /// `[controllers.position].poles`. The firmware runs them inside that law.
    pub own: Vec<(String, PositionGains)>,
    /// Clamp on C_X, percent of the rated torque of both wheels.
    pub clamp_pct: f64,
    /// How C_X enters the total torque.
    pub combine: PositionCombine,
}

/// The position PD's gains: `C_X = kp·(x − x_ref) + kd·ẋ` (the paper's
/// `−(kp·(x_ref − x) + kd·(0 − ẋ))`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct PositionGains {
    /// Proportional gain, N*m/m.
    pub kp: f64,
    /// Derivative gain, N*m*s/m.
    pub kd: f64,
}

impl PositionLoop {
    /// The clamp on C_X in N*m, given the actuators.
    pub fn clamp_torque(&self, actuators: &Actuators) -> f64 {
        self.clamp_pct / 100.0 * 2.0 * actuators.wheel.rated_torque
    }

    /// The gains `law` runs with: its own, or the shared ones.
    pub fn gains(&self, law: &str) -> Option<PositionGains> {
        self.own_gains(law).or(self.shared)
    }

    /// The gains designed for `law` alone, when it has them.
    pub fn own_gains(&self, law: &str) -> Option<PositionGains> {
        self.own
            .iter()
            .find(|(name, _)| name == law)
            .map(|(_, gains)| *gains)
    }
}

/// The yaw PD.
#[derive(Clone, Debug, Serialize)]
pub struct YawLoop {
    /// Proportional gain, N*m/rad.
    pub kp: f64,
    /// Derivative gain, N*m*s/rad.
    pub kd: f64,
}

/// The limits the firmware (and the float reference) hold the robot's operations to.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct CommandLimits {
    /// The largest lean a `forward`/`backward` may ask, rad (default a sixth of the smaller
    /// bound of the `theta` range, [`defaults::max_lean`]).
    pub max_lean: f64,
    /// The largest yaw rate a turn may ask, rad/s (default two thirds of the smaller bound
    /// of the `delta_dot` range, [`defaults::max_yaw_rate`]; 0 when the spec has no
    /// `delta_dot`, i.e. the robot does not turn).
    pub max_yaw_rate: f64,
    /// The largest heading error the yaw PD acts on, rad (default the heading turned in
    /// half a second at `max_yaw_rate`, [`defaults::max_heading_error`]).
    pub max_heading_error: f64,
}

/// The angle / gyro-bias Kalman filter: its noise parameters and its limits.
#[derive(Clone, Debug, Serialize)]
pub struct Estimator {
    /// Angle process noise spectral density, rad^2/s.
    pub q_angle: f64,
    /// Bias random-walk spectral density, (rad/s)^2/s.
    pub q_bias: f64,
    /// Variance of the accelerometer angle, rad^2.
    pub r_angle: f64,
    /// The floor on the compensated up-axis acceleration before the accelerometer angle is
    /// taken, m/s^2 (default 0.2 g, [`defaults::accel_z_floor`]).
    pub accel_z_floor: f64,
    /// The gyro-bias estimate is held within +/- this, rad/s (default twice
    /// `sensors.gyro.bias`, at least a few gyro LSBs, [`defaults::bias_limit`]).
    pub bias_limit: f64,
    /// The observer of the pitch offset an accelerometer bias puts in the estimate
    /// (`estimator.accel_bias_poles`); `None` when the spec asks for none.
    pub accel_bias: Option<AccelBiasObserver>,
}

/// The observer of the pitch estimate's offset δ (an accelerometer bias b reads as a lean
/// of about b/g), from the encoders: on the balance plant linearized at upright the
/// combination `q = c_v·ẋ + c_w·θ̇` has `q̇ = θ` whatever the torque, so integrating the
/// corrected pitch must reproduce q, and the discrepancy reveals the offset:
///
/// `p⁺ = p + Ts·(θ̂ − δ̂) + Ts·g_q·(q − p)`, `δ̂⁺ = δ̂ − Ts·g_δ·w(θ̂)·clamp(q − p)`,
///
/// with the error dynamics `s² + g_q·s + g_δ` (the spec's two poles). The weight
/// `w(θ̂) = max(0, 1 − (θ̂/window)²)` keeps the offset still away from upright, where the
/// linear q is no model of the robot; it is 1 with zero slope at upright, so the loop's
/// linearization does not see it. At rest θ = 0, so the estimate there is exact whatever
/// the model's error.
#[derive(Clone, Debug, Serialize)]
pub struct AccelBiasObserver {
    /// The error dynamics' poles (`estimator.accel_bias_poles`).
    pub poles: Vec<Pole>,
    /// g_q = −(p₁ + p₂), 1/s.
    pub discrepancy_gain: f64,
    /// g_δ = p₁·p₂, 1/s².
    pub offset_gain: f64,
    /// c_v, rad·s²/m (filled once the dynamics are known to linearize; 0 until then).
    pub velocity_weight: f64,
    /// c_w, s² (likewise).
    pub rate_weight: f64,
    /// δ̂ is held within ± this, rad (`estimator.accel_bias_limit`, default
    /// [`defaults::accel_bias_limit`]).
    pub offset_limit: f64,
    /// The discrepancy the offset moves by is held within ± this, rad·s
    /// ([`defaults::ACCEL_BIAS_DISCREPANCY_ROOM`] times the steady discrepancy of the
    /// largest offset, `offset_limit/g_q`).
    pub discrepancy_limit: f64,
    /// The pitch estimate beyond which the offset is not learned, rad
    /// (`estimator.accel_bias_window`, default [`defaults::ACCEL_BIAS_WINDOW`]).
    pub window: f64,
}

impl AccelBiasObserver {
    /// The largest |q| = |c_v·ẋ + c_w·θ̇| over the ranges of ẋ and θ̇: p is held within it.
    pub fn q_bound(&self, velocity: [f64; 2], rate: [f64; 2]) -> f64 {
        let mut bound: f64 = 0.0;
        for v in velocity {
            for r in rate {
                bound = bound.max((self.velocity_weight * v + self.rate_weight * r).abs());
            }
        }
        bound
    }
}

/// The microcontroller the firmware targets.
#[derive(Clone, Debug, Serialize)]
pub struct Target {
    /// Part name.
    pub mcu: String,
    /// Native word size in bits.
    pub word_bits: u32,
    /// Bus clock, Hz.
    pub bus_clock_hz: f64,
    /// Controller sample time, s.
    pub sample_time: f64,
    /// The fraction of the CPU the full `Balancer` step may take at `sample_time`, for
    /// every declared pitch law (`target.cpu_load_budget`; default
    /// [`Target::DEFAULT_CPU_LOAD_BUDGET`]). `twsbr pil` checks it against the cost of
    /// the declared part ([`Target::cost_model`]).
    pub cpu_load_budget: f64,
    /// The steady pitch wobble, rad, the firmware's number formats may cost
    /// (`target.wobble_budget`, a number or an expression such as `"2*deg"`). With it,
    /// codegen keeps a module's cheaper 16-bit constants instead of the 1-LSB rule's 32-bit
    /// ones whenever every law that runs the module keeps an ultimate bound that holds and
    /// stays within it; without it (`None`) the 1-LSB rule decides.
    pub wobble_budget: Option<f64>,
}

/// Where `twsbr pil` takes a part's cycles per step from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum CostModel {
    /// An HCS12/HCS12X (`MC9S12…`): codegen's static CPU12 estimate.
    Hcs12x,
    /// An MSP430 (`MSP430…`): the cycles measured in the PIL's simulator.
    Msp430,
}

impl Target {
    /// The budget when the spec gives none: 5 % of the CPU, the paper robot's target
    /// (its HCS12X runs much besides the controller).
    pub const DEFAULT_CPU_LOAD_BUDGET: f64 = 0.05;

    /// The cost model for the declared part, by its name's family prefix, or `None` for a
    /// part with no cost model (the load is then reported as not estimated).
    pub fn cost_model(&self) -> Option<CostModel> {
        let mcu = self.mcu.to_ascii_uppercase();
        if mcu.starts_with("MC9S12") {
            Some(CostModel::Hcs12x)
        } else if mcu.starts_with("MSP430") {
            Some(CostModel::Msp430)
        } else {
            None
        }
    }
}

/// One of the robot's operations, as a scenario commands it.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(rename_all = "snake_case", tag = "op")]
pub enum Operation {
    /// Stand and hold the current position.
    Balance,
    /// Lean forward by `theta` with the position loop off.
    Forward {
        /// Lean angle, rad (> 0).
        theta: f64,
    },
    /// Lean backward by `theta` with the position loop off.
    Backward {
        /// Lean angle, rad (> 0).
        theta: f64,
    },
    /// Turn left at `yaw_rate`.
    TurnLeft {
        /// Yaw rate, rad/s (> 0).
        yaw_rate: f64,
    },
    /// Turn right at `yaw_rate`.
    TurnRight {
        /// Yaw rate, rad/s (> 0).
        yaw_rate: f64,
    },
    /// Go to position `x`.
    Goto {
        /// Target position, m.
        x: f64,
    },
}

/// A command at a time.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Command {
    /// When it is given, s.
    pub at: f64,
    /// What it asks.
    pub operation: Operation,
}

/// What a disturbance does.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum DisturbanceKind {
    /// An impulse: the named states jump by the given amounts (state index, change).
    Kick(Vec<(usize, f64)>),
    /// The named inputs are offset by the given amounts for `duration` (input index, offset).
    Input {
        /// The offsets.
        offsets: Vec<(usize, f64)>,
        /// How long, s.
        duration: f64,
    },
}

/// A disturbance at a time.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Disturbance {
    /// When it starts, s.
    pub at: f64,
    /// What it does.
    pub kind: DisturbanceKind,
}

/// A scenario's pass criteria (defaults filled in).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PassCriteria {
    /// |theta| must stay below this, rad. Default 45 deg.
    pub max_theta: f64,
    /// |theta - theta_ref| must be within `settle_band` from this time on, s.
    pub settle_time: f64,
    /// The pitch settling band, rad. Default 1 deg.
    pub settle_band: f64,
    /// |x - x_ref| at the end, m, when the scenario ends on a position command.
    pub final_position_error: Option<f64>,
    /// Largest |theta_fixed - theta_float|, rad. Default 0.1 deg.
    pub max_theta_deviation: f64,
}

/// A verification scenario.
#[derive(Clone, Debug, Serialize)]
pub struct Scenario {
    /// A short unique name.
    pub name: String,
    /// What it reproduces.
    pub doc: String,
    /// Simulated time, s.
    pub duration: f64,
    /// The initial state (zeros where not given), in state-vector order.
    pub initial_state: Vec<f64>,
    /// The commands, in time order.
    pub commands: Vec<Command>,
    /// The disturbances, in time order.
    pub disturbances: Vec<Disturbance>,
    /// When it passes.
    pub pass: PassCriteria,
}

/// The symbolic Jacobians of the dynamics, definitions inlined: entry (i, j) of `a` is
/// d(dx_i/dt)/dx_j, of `b` d(dx_i/dt)/du_j.
#[derive(Clone, Debug)]
pub struct Jacobian {
    /// With respect to the states.
    pub a: Vec<Vec<Expr>>,
    /// With respect to the inputs.
    pub b: Vec<Vec<Expr>>,
}

/// The linearization of the dynamics at an operating point: dx/dt = A*dx + B*du.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Linearization {
    /// State Jacobian, row-major, n x n.
    #[serde(rename = "A")]
    pub a: Vec<Vec<f64>>,
    /// Input Jacobian, row-major, n x m.
    #[serde(rename = "B")]
    pub b: Vec<Vec<f64>>,
}

impl Spec {
    /// Reads and validates the spec at `path`; every problem is reported at once.
    pub fn load(path: &std::path::Path) -> Result<Spec, Diagnostics> {
        Spec::load_as(path, &path.display().to_string())
    }

    /// [`Spec::load`], with `display` as the path in diagnostics and in the spec's source.
    fn load_as(path: &std::path::Path, display: &str) -> Result<Spec, Diagnostics> {
        let display = display.to_string();
        match std::fs::read_to_string(path) {
            Ok(text) => Spec::parse(&display, &text),
            Err(error) => Err(Diagnostics {
                items: vec![crate::diagnostic::Diagnostic {
                    file: display,
                    line: 1,
                    column: 1,
                    field: "(file)".into(),
                    message: format!("cannot read the spec: {error}"),
                }],
            }),
        }
    }

    /// The bundled spec of the paper's robot, read from [`BUNDLED_SPEC_PATH`].
    pub fn bundled() -> Result<Spec, Diagnostics> {
        Spec::load_as(
            std::path::Path::new(BUNDLED_SPEC_PATH),
            BUNDLED_SPEC_DISPLAY_PATH,
        )
    }

    /// Validates spec text; `path` is only used in diagnostics.
    pub fn parse(path: &str, text: &str) -> Result<Spec, Diagnostics> {
        let source = SourceFile::new(path, text);
        validate::validate(source)
    }

    /// The balance subsystem every pitch law acts on: `theta, theta_dot, x, x_dot` and `C`
    /// (validation guarantees these names exist).
    pub fn balance_subsystem(&self) -> Subsystem {
        let states: Vec<String> = ["theta", "theta_dot", "x", "x_dot"]
            .map(String::from)
            .to_vec();
        Subsystem {
            state_indices: states
                .iter()
                .filter_map(|name| self.state_index(name))
                .collect(),
            states,
            input: "C".into(),
            input_index: self.input_index("C").unwrap_or(0),
        }
    }

    /// The yaw subsystem, `delta, delta_dot` and `Cd`, when the spec has all three.
    pub fn yaw_subsystem(&self) -> Option<Subsystem> {
        let states: Vec<String> = ["delta", "delta_dot"].map(String::from).to_vec();
        let state_indices = states
            .iter()
            .map(|name| self.state_index(name))
            .collect::<Option<Vec<_>>>()?;
        Some(Subsystem {
            states,
            state_indices,
            input: "Cd".into(),
            input_index: self.input_index("Cd")?,
        })
    }

    /// The index of a state by name.
    pub fn state_index(&self, name: &str) -> Option<usize> {
        self.states.iter().position(|state| state.name == name)
    }

    /// The index of an input by name.
    pub fn input_index(&self, name: &str) -> Option<usize> {
        self.inputs.iter().position(|input| input.name == name)
    }

    /// The nominal value of a parameter by name.
    pub fn parameter(&self, name: &str) -> Option<f64> {
        self.parameters.get(name).map(|parameter| parameter.value)
    }

    /// Whether the spec models the heading: it declares the state `delta` (and then, by
    /// validation, the parameter [`TRACK_WIDTH`]).
    pub fn has_heading(&self) -> bool {
        self.state_index("delta").is_some()
    }

    /// Inlines every definition into `expr`, leaving parameters, states and inputs.
    pub fn expand(&self, expr: &Expr) -> Expr {
        // Definitions are stored in dependency order, so inlining from the last to the
        // first removes every definition name in one pass each.
        self.definitions
            .iter()
            .rev()
            .fold(expr.clone(), |acc, (name, definition)| {
                acc.substitute(&|variable: &str| {
                    (variable == name).then(|| definition.expr.clone())
                })
            })
    }

    /// The pitch dynamics split as the nonlinear pitch laws use it, nominal parameters:
    /// `f(θ, θ̇) = θ̈|_{C=0}` and `g(θ, θ̇) = ∂θ̈/∂C`. One split for the firmware the
    /// laws compile to and for design's linearization of that firmware. `Err` says why the
    /// split does not exist: no `theta_dot` state, θ̈ not affine in `C`, or `f` or `g`
    /// depending on more than θ and θ̇.
    pub fn affine_pitch_dynamics(&self) -> Result<(Expr, Expr), String> {
        let index = self
            .state_index("theta_dot")
            .ok_or("the spec has no `theta_dot` state")?;
        let numeric = self
            .expand(&self.states[index].derivative)
            .substitute(&|name: &str| self.parameter(name).map(Expr::Num));
        let g = numeric
            .derivative("C")
            .map_err(|error| format!("d(theta_ddot)/dC: {error}"))?
            .simplify();
        if g.depends_on("C") {
            return Err(format!(
                "theta_ddot is not affine in C (d/dC = {g}); the laws divide by g = d(theta_ddot)/dC"
            ));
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
                return Err(format!(
                    "{name} depends on {} besides theta and theta_dot; the pitch laws cannot evaluate it",
                    stray.join(", ")
                ));
            }
        }
        Ok((f, g))
    }

    /// Each state's time derivative with every definition inlined.
    pub fn expanded_dynamics(&self) -> Vec<Expr> {
        self.states
            .iter()
            .map(|state| self.expand(&state.derivative))
            .collect()
    }

    /// Every symbolic partial derivative of the dynamics: (dF/dx, dF/du), definitions
    /// inlined and simplified. Validation has shown these exist.
    pub fn jacobian(&self) -> Result<Jacobian, crate::expr::DiffError> {
        let dynamics = self.expanded_dynamics();
        let by = |names: Vec<&str>| -> Result<Vec<Vec<Expr>>, crate::expr::DiffError> {
            dynamics
                .iter()
                .map(|f| names.iter().map(|name| f.derivative(name)).collect())
                .collect()
        };
        let a = by(self.states.iter().map(|s| s.name.as_str()).collect())?;
        let b = by(self.inputs.iter().map(|u| u.name.as_str()).collect())?;
        Ok(Jacobian { a, b })
    }

    /// The linearization at an operating point (state and input vectors) with the nominal
    /// parameters.
    pub fn linearize_at(&self, state: &[f64], input: &[f64]) -> Result<Linearization, String> {
        self.linearize_with(state, input, &|name| self.parameter(name))
    }

    /// The linearization at an operating point with parameters from `parameter_value`
    /// (for the vertices of the uncertainty box).
    pub fn linearize_with(
        &self,
        state: &[f64],
        input: &[f64],
        parameter_value: &dyn Fn(&str) -> Option<f64>,
    ) -> Result<Linearization, String> {
        let Jacobian { a, b } = self.jacobian().map_err(|error| error.to_string())?;
        let env = |name: &str| -> Option<f64> {
            if let Some(index) = self.state_index(name) {
                return state.get(index).copied();
            }
            if let Some(index) = self.input_index(name) {
                return input.get(index).copied();
            }
            parameter_value(name)
        };
        let evaluate = |rows: &Vec<Vec<Expr>>| -> Result<Vec<Vec<f64>>, String> {
            rows.iter()
                .map(|row| {
                    row.iter()
                        // `+ 0.0` turns a -0.0 entry into 0.0 for printing.
                        .map(|entry| {
                            entry
                                .eval(&env)
                                .map(|v| v + 0.0)
                                .map_err(|error| error.to_string())
                        })
                        .collect()
                })
                .collect()
        };
        Ok(Linearization {
            a: evaluate(&a)?,
            b: evaluate(&b)?,
        })
    }

    /// The linearization at the upright equilibrium (all states and inputs zero).
    pub fn linearize_upright(&self) -> Result<Linearization, String> {
        self.linearize_at(&vec![0.0; self.states.len()], &vec![0.0; self.inputs.len()])
    }
}
