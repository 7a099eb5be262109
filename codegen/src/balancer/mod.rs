//! The top-level `Balancer`: raw sensor readings in, wheel torque commands out.
//!
//! It wires the compiled modules the way the paper's robot runs them, every sample:
//!
//! 1. encoder front end: the wrapping hardware counters (`sensors.encoders.counter_bits`
//!    wide, in a `u16` up to 16 bits and a `u32` above) are differenced modulo 2^bits,
//!    sign-extended, and accumulated, saturating at the range odometry declares;
//! 2. `kalman`: pitch and pitch rate from the gyro and accelerometer codes;
//! 3. `odometry`: position, heading and their rates; then, when the spec has one, the
//!    accelerometer-bias observer `accel_bias`, whose corrected pitch the laws read;
//! 4. the selected pitch law (pole placement, PID, backstepping or sliding mode) gives C_T;
//!    the position PD gives C_X, added to it (`combine = "additive"`) or left out
//!    (`"printed"`, the paper's self-cancelling form);
//! 5. `yaw` gives Cd; `torque_split` gives the two clamped wheel torques.
//!
//! The operations are commands: `Balance` holds the position and heading it is given at,
//! `Forward`/`Backward` lean by an angle with the position loop off, `TurnLeft`/`TurnRight`
//! track a yaw rate (holding the position; after a free motion, the position at the time of
//! the command), `GoTo` moves to a position. Commands are clamped to the spec's
//! `[commands]` limits. Values cross between modules through `fx` shifts with
//! round-to-nearest and saturation, so each module receives its input in the format its
//! own range analysis chose.
//!
//! [`Wiring`] is that plan, language-neutral: every format, conversion, limit and document
//! line, computed once from the spec and the compiled modules. Two emitters print it:
//! [`rust`] (the `balancer` module of the crate) and [`c`] (the `<robot>_` API of the C
//! output). Only the control flow is written once per language, as each module's step is.

pub mod c;
pub mod rust;

pub use rust::balancer_module;

use model_spec::Spec;
use model_spec::spec::PositionCombine;

use crate::emit::doc::number;
use crate::fixed::{CompiledModule, Format};

/// Why the `Balancer` cannot be wired from the compiled modules. Validation rejects the
/// specs that would cause the first; the others are bugs of the firmware writer.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum WiringError {
    /// The spec declares no pitch law the firmware runs.
    #[error(
        "cannot wire the Balancer: the spec declares no pitch law (controllers.pole_placement, pid, backstepping or sliding_mode)"
    )]
    NoPitchLaw,
    /// A module the Balancer calls is missing.
    #[error("cannot wire the Balancer: no `{0}` module")]
    MissingModule(String),
    /// A module lacks an input, output or state the Balancer connects.
    #[error("cannot wire the Balancer: `{module}` has no {kind} `{name}`")]
    MissingSignal {
        /// The module.
        module: String,
        /// `input`, `output` or `state`.
        kind: &'static str,
        /// The signal's name.
        name: String,
    },
    /// A command argument's format is not 16 bits wide (the commands are 16-bit words).
    #[error("cannot wire the Balancer: the {what} format {format} is not 16 bits wide")]
    WideCommand {
        /// Which argument.
        what: &'static str,
        /// Its format.
        format: Format,
    },
}

/// A move of a value from one format to another: round-to-nearest on a right shift,
/// saturation on a left shift or a narrowing. Both formats are signed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Convert {
    /// The value's format.
    pub from: Format,
    /// The format it is moved into.
    pub to: Format,
}

/// The runtime operation a [`Convert`] is (the same helper name in `fx.rs` and `fx.h`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Operation {
    /// The value itself (the same format, or a widening to 32 bits).
    Identity,
    /// `helper(value)`: a saturating narrowing.
    Narrow(&'static str),
    /// `helper(value, amount)`: a shift by `amount` bits.
    Shift(&'static str, u32),
}

impl Convert {
    /// `from` to `to`.
    pub fn new(from: Format, to: Format) -> Convert {
        Convert { from, to }
    }

    /// Whether the value is widened to 32 bits before the operation.
    pub fn widens(self) -> bool {
        self.from.bits != 32 && self.from != self.to
    }

    /// The helper that performs the move.
    pub fn operation(self) -> Operation {
        if self.from == self.to {
            return Operation::Identity;
        }
        let shift = self.from.frac - self.to.frac;
        let amount = shift.unsigned_abs();
        match (self.to.bits == 32, shift.signum()) {
            (true, 1) => Operation::Shift("shr_round32", amount),
            (true, -1) => Operation::Shift("shl_sat32", amount),
            (true, _) => Operation::Identity,
            (false, 1) => Operation::Shift("shr_round_sat16", amount),
            (false, -1) => Operation::Shift("shl_sat16", amount),
            (false, _) => Operation::Narrow("sat16"),
        }
    }
}

/// The format of a difference of two values in `format`, held in 32 bits.
fn wide(format: Format) -> Format {
    Format { bits: 32, ..format }
}

/// One pitch law the Balancer can select, with its inputs' conversions.
#[derive(Clone, Debug)]
pub struct LawWiring {
    /// The Rust variant of `PitchLaw` (`PolePlacement`).
    pub variant: &'static str,
    /// The module (`pole_placement`).
    pub module: String,
    /// One line of documentation.
    pub doc: &'static str,
    /// The estimated pitch into the law's `theta`.
    pub theta: Convert,
    /// The estimated pitch rate into `theta_dot`.
    pub theta_dot: Convert,
    /// The lean reference into `theta_ref`.
    pub theta_ref: Convert,
    /// The law's torque out, into the 32-bit sum of torques.
    pub torque: Convert,
    /// The law's own position inputs (`x_error`, `x_dot`): pole placement's, or a law's
    /// with position gains designed for it; `None` for the laws inside the shared position
    /// module.
    pub position: Option<(Convert, Convert)>,
}

/// The position PD added to the pitch torque (`combine = "additive"`).
#[derive(Clone, Copy, Debug)]
pub struct PositionWiring {
    /// The position error into `x_error`.
    pub x_error: Convert,
    /// The velocity into `x_dot`.
    pub x_dot: Convert,
    /// Its torque out, into the 32-bit sum of torques.
    pub torque: Convert,
}

/// The accelerometer-bias observer, run after odometry: the laws see its pitch.
#[derive(Clone, Copy, Debug)]
pub struct AccelBiasWiring {
    /// kalman's `theta` into its `theta`.
    pub theta: Convert,
    /// kalman's `theta_dot` into its `theta_dot`.
    pub theta_dot: Convert,
    /// odometry's `x_dot` into its `x_dot`.
    pub x_dot: Convert,
    /// Its corrected `theta` back into kalman's pitch format, which the laws read.
    pub corrected: Convert,
}

/// The yaw PD.
#[derive(Clone, Copy, Debug)]
pub struct YawWiring {
    /// The heading error into `delta_error`.
    pub delta_error: Convert,
    /// The commanded yaw rate into `rate_ref`.
    pub rate_ref: Convert,
    /// The measured yaw rate into `delta_dot`.
    pub delta_dot: Convert,
    /// Its torque out, into torque_split's `difference`.
    pub torque: Convert,
}

/// The encoder front end for the spec's counter width.
#[derive(Clone, Copy, Debug)]
pub struct CounterFrontEnd {
    /// Counter width, bits (8 to 32).
    pub bits: u32,
}

impl CounterFrontEnd {
    /// The register's width in bits: 16 up to 16 bits, 32 above.
    pub fn register_bits(self) -> u32 {
        if self.bits <= 16 { 16 } else { 32 }
    }

    /// The register bits above the counter's.
    pub fn spare_bits(self) -> u32 {
        self.register_bits() - self.bits
    }

    /// The doc of `counter_value`.
    pub fn doc(self) -> String {
        format!(
            "The low {bits} bits of an encoder register as a signed count: the hardware counter is {bits} bits wide (sensors.encoders.counter_bits) and wraps, so a reading is the count modulo 2^{bits}, and so is the wrapping difference of two readings; both are sign-extended from bit {top}. Range ±2^{top}.",
            bits = self.bits,
            top = self.bits - 1
        )
    }

    /// The doc of one side's register.
    pub fn register_doc(self, side: &str) -> String {
        format!(
            "{side} encoder hardware counter: {} bits (sensors.encoders.counter_bits), wrapping; the bits above are ignored.",
            self.bits
        )
    }
}

/// A module's state as the Balancer holds it.
#[derive(Clone, Debug)]
pub struct ModuleState {
    /// The module's name.
    pub name: String,
    /// Its RAM, bytes.
    pub ram_bytes: usize,
}

/// The whole wiring of the `Balancer`, language-neutral.
#[derive(Clone, Debug)]
pub struct Wiring {
    /// The selectable laws, the default first.
    pub laws: Vec<LawWiring>,
    /// The additive position PD; `None` when it is absent or printed (self-cancelling).
    pub position: Option<PositionWiring>,
    /// The yaw PD; `None` when the spec has none.
    pub yaw: Option<YawWiring>,
    /// The accelerometer-bias observer; `None` when the spec has none.
    pub accel_bias: Option<AccelBiasWiring>,
    /// Whether C = C_X + C_T (`combine = "additive"`).
    pub additive: bool,
    /// The encoder front end.
    pub counters: CounterFrontEnd,
    /// Odometry's position format (commands' `x`, the held position).
    pub x: Format,
    /// Odometry's velocity format.
    pub x_dot: Format,
    /// Odometry's heading format.
    pub delta: Format,
    /// The commands' lean format (the first law's `theta_ref`).
    pub lean: Format,
    /// The commands' yaw-rate format (yaw's `rate_ref`, else odometry's `delta_dot`).
    pub rate: Format,
    /// The wheel torques' format (torque_split's outputs).
    pub wheel: Format,
    /// torque_split's `total` input format (also the remembered torque).
    pub total: Format,
    /// torque_split's `difference` input format.
    pub difference: Format,
    /// The 32-bit sum of torques into `total`.
    pub total_in: Convert,
    /// The remembered total torque into kalman's `torque_prev`.
    pub torque_prev: Convert,
    /// accel_angle's `theta_raw` into kalman_init's.
    pub theta_raw: Convert,
    /// kalman_init's `theta` into kalman's state.
    pub initial_theta: Convert,
    /// The field of kalman's state the initial pitch goes to.
    pub kalman_theta_field: String,
    /// kalman's `theta` into odometry's.
    pub theta_for_odometry: Convert,
    /// The accumulated wheel counts saturate at ± this (odometry's declared range).
    pub wheel_count_limit: i16,
    /// The largest lean a command may ask, raw in the lean format.
    pub lean_limit: i16,
    /// The largest yaw rate a command may ask, raw in the yaw-rate format.
    pub rate_limit: i16,
    /// Every module's state, in the modules' order.
    pub states: Vec<ModuleState>,
    /// The public constants' documentation, by constant: position, lean, rate, torque,
    /// wheel count limit.
    pub docs: WiringDocs,
}

/// The documentation lines the two emitters share.
#[derive(Clone, Debug)]
pub struct WiringDocs {
    /// The module's (or the API's) description.
    pub summary: String,
    /// `POSITION_FRAC`.
    pub position: String,
    /// `LEAN_FRAC`.
    pub lean: String,
    /// `RATE_FRAC`.
    pub rate: String,
    /// `TORQUE_FRAC`.
    pub torque: String,
    /// `WHEEL_COUNT_LIMIT`.
    pub wheel_limit: String,
}

/// The modules' laws, in the order the Balancer offers them.
const LAWS: &[(&str, &str, &str)] = &[
    (
        "PolePlacement",
        "pole_placement",
        "Full-state feedback by pole placement (controllers.pole_placement).",
    ),
    (
        "Pid",
        "pid",
        "PID multi-loop: pitch PID inside the position PD (controllers.pid).",
    ),
    (
        "Backstepping",
        "backstepping",
        "PD-backstepping inside the position PD (controllers.backstepping).",
    ),
    (
        "SlidingMode",
        "sliding_mode",
        "PD-sliding mode inside the position PD (controllers.sliding_mode).",
    ),
];

/// Looks up the modules' signals.
struct Modules<'a>(&'a [CompiledModule]);

impl<'a> Modules<'a> {
    fn module(&self, name: &str) -> Result<&'a CompiledModule, WiringError> {
        self.0
            .iter()
            .find(|m| m.program().name == name)
            .ok_or_else(|| WiringError::MissingModule(name.into()))
    }

    fn missing(module: &str, kind: &'static str, name: &str) -> WiringError {
        WiringError::MissingSignal {
            module: module.into(),
            kind,
            name: name.into(),
        }
    }

    fn input(&self, module: &str, input: &str) -> Result<Format, WiringError> {
        self.module(module)?
            .inputs()
            .iter()
            .find(|i| i.name == input)
            .map(|i| i.format)
            .ok_or_else(|| Self::missing(module, "input", input))
    }

    fn output(&self, module: &str, output: &str) -> Result<Format, WiringError> {
        self.module(module)?
            .outputs()
            .iter()
            .find(|o| o.name == output)
            .map(|o| o.format)
            .ok_or_else(|| Self::missing(module, "output", output))
    }
}

/// A command limit, raw in `format`, at least 1 and within an `i16`.
fn command_limit(format: Format, limit: f64) -> i16 {
    i16::try_from(format.quantize(limit).clamp(1, i64::from(i16::MAX))).unwrap_or(i16::MAX)
}

fn sixteen_bits(what: &'static str, format: Format) -> Result<Format, WiringError> {
    if format.bits == 16 {
        Ok(format)
    } else {
        Err(WiringError::WideCommand { what, format })
    }
}

impl Wiring {
    /// The law a Balancer runs unless told otherwise: the first declared.
    pub fn default_law(&self) -> &LawWiring {
        // `Wiring::of` refuses a spec without a law.
        &self.laws[0]
    }

    /// The wiring of a spec's compiled modules, or why they cannot be wired.
    pub fn of(spec: &Spec, modules: &[CompiledModule]) -> Result<Wiring, WiringError> {
        let m = Modules(modules);
        if LAWS.iter().all(|(_, module, _)| m.module(module).is_err()) {
            return Err(WiringError::NoPitchLaw);
        }
        let theta = m.output("kalman", "theta")?;
        let theta_dot = m.output("kalman", "theta_dot")?;
        let x = m.output("odometry", "x")?;
        let x_dot = m.output("odometry", "x_dot")?;
        let delta = m.output("odometry", "delta")?;
        let delta_dot = m.output("odometry", "delta_dot")?;
        let total = m.input("torque_split", "total")?;
        let difference = m.input("torque_split", "difference")?;
        let wheel = m.output("torque_split", "left")?;
        let has_yaw = m.module("yaw").is_ok();
        let additive = spec
            .controllers
            .position
            .as_ref()
            .is_some_and(|p| p.combine == PositionCombine::Additive);

        let present: Vec<_> = LAWS
            .iter()
            .filter(|(_, module, _)| m.module(module).is_ok())
            .collect();
        let Some(&&(_, first, _)) = present.first() else {
            return Err(WiringError::NoPitchLaw);
        };
        // Commands give the lean in the first law's format; every law reads it from there.
        let lean = sixteen_bits("lean", m.input(first, "theta_ref")?)?;
        let mut laws = Vec::new();
        for &&(variant, module, doc) in &present {
            // Pole placement, and a law with position gains of its own, take the position
            // inputs themselves instead of running inside the shared position module.
            let position = if m.input(module, "x_error").is_ok() {
                Some((
                    Convert::new(wide(x), m.input(module, "x_error")?),
                    Convert::new(x_dot, m.input(module, "x_dot")?),
                ))
            } else {
                None
            };
            laws.push(LawWiring {
                variant,
                module: module.into(),
                doc,
                theta: Convert::new(theta, m.input(module, "theta")?),
                theta_dot: Convert::new(theta_dot, m.input(module, "theta_dot")?),
                theta_ref: Convert::new(lean, m.input(module, "theta_ref")?),
                torque: Convert::new(m.output(module, "torque")?, wide(total)),
                position,
            });
        }
        let rate = sixteen_bits(
            "yaw-rate",
            if has_yaw {
                m.input("yaw", "rate_ref")?
            } else {
                delta_dot
            },
        )?;

        let position = if additive && m.module("position").is_ok() {
            Some(PositionWiring {
                x_error: Convert::new(wide(x), m.input("position", "x_error")?),
                x_dot: Convert::new(x_dot, m.input("position", "x_dot")?),
                torque: Convert::new(m.output("position", "torque")?, wide(total)),
            })
        } else {
            None
        };
        let yaw = if has_yaw {
            Some(YawWiring {
                delta_error: Convert::new(wide(delta), m.input("yaw", "delta_error")?),
                rate_ref: Convert::new(rate, m.input("yaw", "rate_ref")?),
                delta_dot: Convert::new(delta_dot, m.input("yaw", "delta_dot")?),
                torque: Convert::new(m.output("yaw", "torque")?, difference),
            })
        } else {
            None
        };

        let accel_bias = if m.module("accel_bias").is_ok() {
            Some(AccelBiasWiring {
                theta: Convert::new(theta, m.input("accel_bias", "theta")?),
                theta_dot: Convert::new(theta_dot, m.input("accel_bias", "theta_dot")?),
                x_dot: Convert::new(x_dot, m.input("accel_bias", "x_dot")?),
                corrected: Convert::new(m.output("accel_bias", "theta")?, theta),
            })
        } else {
            None
        };
        let kalman_theta = m
            .module("kalman")?
            .states()
            .iter()
            .find(|state| state.name == "theta")
            .ok_or_else(|| Modules::missing("kalman", "state", "theta"))?;
        let wheel_count_limit = i16::try_from(
            m.module("odometry")?
                .inputs()
                .iter()
                .find(|i| i.name == "wheel_left")
                .map_or(0, |i| i.raw_max),
        )
        .unwrap_or(i16::MAX);
        let limits = spec.commands;
        let docs = WiringDocs {
            summary: format!(
                "The top-level controller: raw sensor readings in, wheel torque commands out.\n\n\
                 Every sample it runs the encoder front end, `kalman`, `odometry`{}, the selected pitch \
                 law, the position PD (combined {}), `yaw` and `torque_split`. Commands are the \
                 robot's operations (section II of the paper). Values pass between modules through \
                 `fx` shifts with round-to-nearest and saturation.",
                if accel_bias.is_some() {
                    ", `accel_bias` (the pitch offset of the accelerometer bias, removed before the law)"
                } else {
                    ""
                },
                if additive {
                    "additively, C = C_X + C_T"
                } else {
                    "as printed in the paper, which cancels it"
                }
            ),
            position: format!("Position format: `value = raw / 2^{}` m ({x}).", x.frac),
            lean: format!(
                "Lean format: `value = raw / 2^{}` rad ({lean}); commands are clamped to ±{} rad (commands.max_lean).",
                lean.frac,
                number(limits.max_lean)
            ),
            rate: format!(
                "Yaw-rate format: `value = raw / 2^{}` rad/s ({rate}); commands are clamped to ±{} rad/s (commands.max_yaw_rate).",
                rate.frac,
                number(limits.max_yaw_rate)
            ),
            torque: format!(
                "Wheel-torque format: `value = raw / 2^{}` N·m ({wheel}), within ±{} N·m (actuators.wheel.torque_limit).",
                wheel.frac,
                number(spec.actuators.wheel.torque_limit)
            ),
            wheel_limit: format!(
                "The accumulated wheel counts saturate at ±{wheel_count_limit} (odometry's declared range)."
            ),
        };
        Ok(Wiring {
            position,
            yaw,
            accel_bias,
            additive,
            counters: CounterFrontEnd {
                bits: spec.sensors.encoders.counter_bits,
            },
            x,
            x_dot,
            delta,
            lean,
            rate,
            wheel,
            total,
            difference,
            total_in: Convert::new(wide(total), total),
            torque_prev: Convert::new(total, m.input("kalman", "torque_prev")?),
            theta_raw: Convert::new(
                m.output("accel_angle", "theta_raw")?,
                m.input("kalman_init", "theta_raw")?,
            ),
            initial_theta: Convert::new(m.output("kalman_init", "theta")?, kalman_theta.format),
            kalman_theta_field: kalman_theta.field.clone(),
            theta_for_odometry: Convert::new(theta, m.input("odometry", "theta")?),
            wheel_count_limit,
            lean_limit: command_limit(lean, limits.max_lean),
            rate_limit: command_limit(rate, limits.max_yaw_rate),
            states: modules
                .iter()
                .map(|module| ModuleState {
                    name: module.program().name.clone(),
                    ram_bytes: module.ram_bytes(),
                })
                .collect(),
            docs,
            laws,
        })
    }
}
