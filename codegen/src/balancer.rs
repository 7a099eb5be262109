//! The top-level `Balancer`: raw sensor readings in, wheel torque commands out.
//!
//! It wires the compiled modules the way the paper's robot runs them, every sample:
//!
//! 1. encoder front end: the wrapping hardware counters (`sensors.encoders.counter_bits`
//!    wide, in a `u16` up to 16 bits and a `u32` above) are differenced modulo 2^bits,
//!    sign-extended, and accumulated, saturating at the range odometry declares;
//! 2. `kalman`: pitch and pitch rate from the gyro and accelerometer codes;
//! 3. `odometry`: position, heading and their rates;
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

use model_spec::Spec;
use model_spec::spec::PositionCombine;
use proc_macro2::{Ident, Literal, Span, TokenStream};
use quote::quote;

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
}

fn ident(name: &str) -> Ident {
    Ident::new(name, Span::call_site())
}

fn doc(text: &str) -> TokenStream {
    quote! { #[doc = #text] }
}

/// Tokens converting `value` (an integer expression in `from`) to the format `to`, with
/// round-to-nearest and saturation. Both formats are signed here.
pub fn convert(value: TokenStream, from: Format, to: Format) -> TokenStream {
    let wide = quote! { i32::from(#value) };
    let source = if from.bits == 32 { value } else { wide };
    let shift = from.frac - to.frac;
    let amount = shift.unsigned_abs();
    match (to.bits == 32, shift.signum()) {
        (true, 1) => quote! { fx::shr_round32(#source, #amount) },
        (true, -1) => quote! { fx::shl_sat32(#source, #amount) },
        (true, _) => source,
        (false, 1) => quote! { fx::shr_round_sat16(#source, #amount) },
        (false, -1) => quote! { fx::shl_sat16(#source, #amount) },
        (false, _) => quote! { fx::sat16(#source) },
    }
}

/// What the Balancer needs to know of one module.
struct Module<'a> {
    compiled: &'a CompiledModule,
}

impl Module<'_> {
    fn name(&self) -> Ident {
        ident(&self.compiled.program().name)
    }

    fn input_format(&self, name: &str) -> Option<Format> {
        self.compiled
            .inputs()
            .iter()
            .find(|i| i.name == name)
            .map(|i| i.format)
    }

    fn output_format(&self, name: &str) -> Option<Format> {
        self.compiled
            .outputs()
            .iter()
            .find(|o| o.name == name)
            .map(|o| o.format)
    }
}

/// The `balancer` module, or why it cannot be wired.
pub fn balancer_module(
    spec: &Spec,
    modules: &[CompiledModule],
) -> Result<TokenStream, WiringError> {
    Emitter::new(spec, modules).emit()
}

struct Emitter<'a> {
    spec: &'a Spec,
    modules: Vec<Module<'a>>,
}

/// A pitch law the Balancer can select.
struct Law {
    variant: Ident,
    module: String,
    doc: &'static str,
}

impl<'a> Emitter<'a> {
    fn new(spec: &'a Spec, modules: &'a [CompiledModule]) -> Self {
        Emitter {
            spec,
            modules: modules.iter().map(|compiled| Module { compiled }).collect(),
        }
    }

    fn module(&self, name: &str) -> Result<&Module<'a>, WiringError> {
        self.modules
            .iter()
            .find(|m| m.compiled.program().name == name)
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
            .input_format(input)
            .ok_or_else(|| Self::missing(module, "input", input))
    }

    fn output(&self, module: &str, output: &str) -> Result<Format, WiringError> {
        self.module(module)?
            .output_format(output)
            .ok_or_else(|| Self::missing(module, "output", output))
    }

    fn laws(&self) -> Vec<Law> {
        [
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
        ]
        .into_iter()
        .filter(|(_, module, _)| self.module(module).is_ok())
        .map(|(variant, module, doc)| Law {
            variant: ident(variant),
            module: module.into(),
            doc,
        })
        .collect()
    }

    fn emit(&self) -> Result<TokenStream, WiringError> {
        let laws = self.laws();
        let Some(first_law) = laws.first() else {
            return Err(WiringError::NoPitchLaw);
        };
        let limits = self.spec.commands;
        let has_yaw = self.module("yaw").is_ok();
        let has_position = self.module("position").is_ok();
        let additive = self
            .spec
            .controllers
            .position
            .as_ref()
            .is_some_and(|p| p.combine == PositionCombine::Additive);

        let theta_format = self.output("kalman", "theta")?;
        let rate_format = self.output("kalman", "theta_dot")?;
        let x_format = self.output("odometry", "x")?;
        let x_dot_format = self.output("odometry", "x_dot")?;
        let delta_format = self.output("odometry", "delta")?;
        let delta_dot_format = self.output("odometry", "delta_dot")?;
        let total_format = self.input("torque_split", "total")?;
        let difference_format = self.input("torque_split", "difference")?;
        let wheel_format = self.output("torque_split", "left")?;
        let odometry_theta = self.input("odometry", "theta")?;
        let wheel_limit = i16::try_from(
            self.module("odometry")?
                .compiled
                .inputs()
                .iter()
                .find(|i| i.name == "wheel_left")
                .map_or(0, |i| i.raw_max),
        )
        .unwrap_or(i16::MAX);
        // Commands are given in the formats of the values they set.
        let lean_format = self.input(&first_law.module, "theta_ref")?;
        let rate_ref_format = if has_yaw {
            self.input("yaw", "rate_ref")?
        } else {
            delta_dot_format
        };
        let position_frac = x_format.frac;
        let lean_frac = lean_format.frac;
        let rate_frac = rate_ref_format.frac;
        let torque_frac = wheel_format.frac;
        let lean_limit = lean_format
            .quantize(limits.max_lean)
            .clamp(1, i64::from(i16::MAX));
        let lean_limit = i16::try_from(lean_limit).unwrap_or(i16::MAX);
        let rate_limit = i16::try_from(
            rate_ref_format
                .quantize(limits.max_yaw_rate)
                .clamp(1, i64::from(i16::MAX)),
        )
        .unwrap_or(i16::MAX);

        let total = convert(
            quote! { fx::add32(pitch_torque, position_torque) },
            x_format_wide(total_format),
            total_format,
        );
        let torque_prev = convert(
            quote! { self.torque_prev },
            total_format,
            self.input("kalman", "torque_prev")?,
        );
        let init_format = self.output("kalman_init", "theta")?;
        let theta_raw = convert(
            quote! { raw.theta_raw },
            self.output("accel_angle", "theta_raw")?,
            self.input("kalman_init", "theta_raw")?,
        );
        let kalman_theta = self
            .module("kalman")?
            .compiled
            .states()
            .iter()
            .find(|state| state.name == "theta")
            .ok_or_else(|| Self::missing("kalman", "state", "theta"))?;
        let kalman_theta_field = ident(&kalman_theta.field);
        let initial_theta = convert(quote! { initial.theta }, init_format, kalman_theta.format);
        let total_type = ident(total_format.rust_type());
        let theta = quote! { estimate.theta };
        let theta_for_odometry = convert(theta.clone(), theta_format, odometry_theta);

        // One arm per pitch law: its call, with each input converted into its format.
        let mut arms = Vec::new();
        for law in &laws {
            let module = ident(&law.module);
            let variant = &law.variant;
            let t = convert(
                theta.clone(),
                theta_format,
                self.input(&law.module, "theta")?,
            );
            let r = convert(
                quote! { estimate.theta_dot },
                rate_format,
                self.input(&law.module, "theta_dot")?,
            );
            let reference = convert(
                quote! { theta_ref },
                lean_format,
                self.input(&law.module, "theta_ref")?,
            );
            let state_field = ident(&law.module);
            let torque_format = self.output(&law.module, "torque")?;
            let torque = convert(
                quote! { out.torque },
                torque_format,
                x_format_wide(total_format),
            );
            let call = if law.module == "pole_placement" {
                let xe = convert(
                    quote! { x_error },
                    x_format_wide(x_format),
                    self.input("pole_placement", "x_error")?,
                );
                let xd = convert(
                    quote! { x_dot },
                    x_dot_format,
                    self.input("pole_placement", "x_dot")?,
                );
                quote! {
                    let out = #module::step(&mut self.#state_field, &#module::Inputs {
                        theta: #t, theta_dot: #r, theta_ref: #reference, x_error: #xe, x_dot: #xd,
                    });
                    (#torque, false)
                }
            } else {
                quote! {
                    let out = #module::step(&mut self.#state_field, &#module::Inputs {
                        theta: #t, theta_dot: #r, theta_ref: #reference,
                    });
                    (#torque, true)
                }
            };
            arms.push(quote! { PitchLaw::#variant => { #call } });
        }

        let position_torque = if has_position && additive {
            let xe = convert(
                quote! { x_error },
                x_format_wide(x_format),
                self.input("position", "x_error")?,
            );
            let xd = convert(
                quote! { x_dot },
                x_dot_format,
                self.input("position", "x_dot")?,
            );
            let out_format = self.output("position", "torque")?;
            let torque = convert(
                quote! { out.torque },
                out_format,
                x_format_wide(total_format),
            );
            quote! {
                if uses_position_pd {
                    let out = position::step(&mut self.position, &position::Inputs { x_error: #xe, x_dot: #xd });
                    #torque
                } else {
                    0
                }
            }
        } else {
            // "printed": C_T = [...]/g1 − C_X, so C = C_X + C_T does not depend on C_X.
            quote! { { let _ = uses_position_pd; 0 } }
        };

        let yaw_torque = if has_yaw {
            let error_format = self.input("yaw", "delta_error")?;
            let delta_error = convert(
                quote! { delta_error },
                x_format_wide(delta_format),
                error_format,
            );
            let rate = convert(
                quote! { rate_ref },
                rate_ref_format,
                self.input("yaw", "rate_ref")?,
            );
            let measured = convert(
                quote! { delta_dot },
                delta_dot_format,
                self.input("yaw", "delta_dot")?,
            );
            let out_format = self.output("yaw", "torque")?;
            let torque = convert(quote! { out.torque }, out_format, difference_format);
            quote! {
                {
                    let delta_error = fx::sub32(i32::from(self.delta_ref), i32::from(delta));
                    let out = yaw::step(&mut self.yaw, &yaw::Inputs { delta_error: #delta_error, rate_ref: #rate, delta_dot: #measured });
                    #torque
                }
            }
        } else {
            quote! { { let _ = (delta, delta_dot, rate_ref); 0 } }
        };

        let state_fields: Vec<TokenStream> = self
            .modules
            .iter()
            .map(|m| {
                let name = m.name();
                let text = format!(
                    "State of the `{name}` module ({} bytes).",
                    m.compiled.ram_bytes()
                );
                quote! { #[doc = #text] #name: #name::State, }
            })
            .collect();
        let state_inits: Vec<TokenStream> = self
            .modules
            .iter()
            .map(|m| {
                let name = m.name();
                quote! { #name: #name::State::INIT, }
            })
            .collect();
        let law_variants: Vec<TokenStream> = laws
            .iter()
            .map(|law| {
                let variant = &law.variant;
                let text = doc(law.doc);
                quote! { #text #variant, }
            })
            .collect();
        let first_variant = &first_law.variant;

        let x_type = ident(x_format.rust_type());
        let delta_type = ident(delta_format.rust_type());
        let lean_type = ident(lean_format.rust_type());
        let rate_type = ident(rate_ref_format.rust_type());
        let wheel_type = ident(wheel_format.rust_type());

        let module_doc = format!(
            "The top-level controller: raw sensor readings in, wheel torque commands out.\n\n\
             Every sample it runs the encoder front end, `kalman`, `odometry`, the selected pitch \
             law, the position PD (combined {}), `yaw` and `torque_split`. Commands are the \
             robot's operations (section II of the paper). Values pass between modules through \
             `fx` shifts with round-to-nearest and saturation.",
            if additive {
                "additively, C = C_X + C_T"
            } else {
                "as printed in the paper, which cancels it"
            }
        );
        let position_doc = format!(
            "Position format: `value = raw / 2^{position_frac}` m ({}).",
            x_format
        );
        let lean_doc = format!(
            "Lean format: `value = raw / 2^{lean_frac}` rad ({lean_format}); commands are clamped to ±{} rad (commands.max_lean).",
            limits.max_lean
        );
        let rate_doc = format!(
            "Yaw-rate format: `value = raw / 2^{rate_frac}` rad/s ({rate_ref_format}); commands are clamped to ±{} rad/s (commands.max_yaw_rate).",
            limits.max_yaw_rate
        );
        let counters = CounterFrontEnd::of(self.spec);
        let counter_type = &counters.register;
        let counter_fn = counters.sign_extend();
        let torque_doc = format!(
            "Wheel-torque format: `value = raw / 2^{torque_frac}` N·m ({wheel_format}), within ±{} N·m (actuators.wheel.torque_limit).",
            self.spec.actuators.wheel.torque_limit
        );
        let wheel_limit_doc = format!(
            "The accumulated wheel counts saturate at ±{wheel_limit} (odometry's declared range)."
        );
        let counter_doc = |side: &str| {
            format!(
                "{side} encoder hardware counter: {} bits (sensors.encoders.counter_bits), wrapping; the bits above are ignored.",
                counters.bits
            )
        };
        let (counter_doc_left, counter_doc_right) = (counter_doc("Left"), counter_doc("Right"));

        Ok(quote! {
            #[doc = #module_doc]
            pub mod balancer {
                use super::*;

                #[doc = #position_doc]
                pub const POSITION_FRAC: i32 = #position_frac;
                #[doc = #lean_doc]
                pub const LEAN_FRAC: i32 = #lean_frac;
                #[doc = #rate_doc]
                pub const RATE_FRAC: i32 = #rate_frac;
                #[doc = #torque_doc]
                pub const TORQUE_FRAC: i32 = #torque_frac;
                #[doc = #wheel_limit_doc]
                pub const WHEEL_COUNT_LIMIT: i16 = #wheel_limit;
                /// The largest lean a command may ask, raw in the lean format.
                pub const LEAN_LIMIT: i16 = #lean_limit;
                /// The largest yaw rate a command may ask, raw in the yaw-rate format.
                pub const RATE_LIMIT: i16 = #rate_limit;

                #counter_fn

                /// Which pitch law runs.
                #[derive(Clone, Copy, Debug, PartialEq, Eq)]
                pub enum PitchLaw {
                    #(#law_variants)*
                }

                /// The robot's operations, with their arguments in the formats above.
                #[derive(Clone, Copy, Debug, PartialEq, Eq)]
                pub enum Command {
                    /// Stand up and hold the position and heading at the time of the command.
                    Balance,
                    /// Lean forward by `lean` (LEAN_FRAC, > 0) with the position loop off.
                    Forward {
                        /// The lean angle, raw.
                        lean: #lean_type,
                    },
                    /// Lean backward by `lean` (LEAN_FRAC, > 0) with the position loop off.
                    Backward {
                        /// The lean angle, raw.
                        lean: #lean_type,
                    },
                    /// Turn left (yaw rate > 0) at `rate` (RATE_FRAC).
                    TurnLeft {
                        /// The yaw rate, raw.
                        rate: #rate_type,
                    },
                    /// Turn right (yaw rate < 0) at `rate` (RATE_FRAC).
                    TurnRight {
                        /// The yaw rate, raw.
                        rate: #rate_type,
                    },
                    /// Go to position `x` (POSITION_FRAC) and hold it.
                    GoTo {
                        /// The target position, raw.
                        x: #x_type,
                    },
                }

                /// One sample of raw sensor readings.
                #[derive(Clone, Copy, Debug, PartialEq, Eq)]
                pub struct SensorReadings {
                    /// Gyro ADC code, offset binary (sensors.gyro).
                    pub gyro: u16,
                    /// Accelerometer forward-axis ADC code (sensors.accelerometer).
                    pub accel_x: u16,
                    /// Accelerometer up-axis ADC code (sensors.accelerometer).
                    pub accel_z: u16,
                    #[doc = #counter_doc_left]
                    pub encoder_left: #counter_type,
                    #[doc = #counter_doc_right]
                    pub encoder_right: #counter_type,
                }

                /// The torque commands of one sample, in TORQUE_FRAC.
                #[derive(Clone, Copy, Debug, PartialEq, Eq)]
                pub struct WheelTorques {
                    /// Left wheel torque CL, raw.
                    pub left: #wheel_type,
                    /// Right wheel torque CR, raw.
                    pub right: #wheel_type,
                }

                /// The controller with all its state.
                pub struct Balancer {
                    /// The selected pitch law.
                    law: PitchLaw,
                    /// The operation in force.
                    command: Command,
                    /// False until the first sample has set the encoder baselines.
                    started: bool,
                    /// Previous left encoder counter.
                    last_left: #counter_type,
                    /// Previous right encoder counter.
                    last_right: #counter_type,
                    /// The total torque commanded at the previous sample (torque_split's input
                    /// format), for the accelerometer compensation.
                    torque_prev: #total_type,
                    /// Accumulated left-wheel counts.
                    wheel_left: i16,
                    /// Accumulated right-wheel counts.
                    wheel_right: i16,
                    /// The position to hold, POSITION_FRAC.
                    x_ref: #x_type,
                    /// The heading to hold, in odometry's heading format.
                    delta_ref: #delta_type,
                    /// The last position, for commands that hold it.
                    x_last: #x_type,
                    /// The last heading, for commands that hold it.
                    delta_last: #delta_type,
                    #(#state_fields)*
                }

                impl Balancer {
                    /// A balancer at rest with the given pitch law, commanded to balance.
                    pub const fn new(law: PitchLaw) -> Balancer {
                        Balancer {
                            law,
                            command: Command::Balance,
                            started: false,
                            last_left: 0,
                            last_right: 0,
                            torque_prev: 0,
                            wheel_left: 0,
                            wheel_right: 0,
                            x_ref: 0,
                            delta_ref: 0,
                            x_last: 0,
                            delta_last: 0,
                            #(#state_inits)*
                        }
                    }

                    /// The pitch law in use.
                    pub fn law(&self) -> PitchLaw {
                        self.law
                    }

                    /// Gives an operation; it takes effect at the next step.
                    pub fn command(&mut self, command: Command) {
                        // Forward and backward run with the position loop off: the position
                        // to hold after them is where the robot is, not where it was.
                        let free_motion = matches!(self.command, Command::Forward { .. } | Command::Backward { .. });
                        self.command = command;
                        match command {
                            Command::Balance => {
                                self.x_ref = self.x_last;
                                self.delta_ref = self.delta_last;
                            }
                            Command::GoTo { x } => self.x_ref = x,
                            Command::TurnLeft { .. } | Command::TurnRight { .. } if free_motion => {
                                self.x_ref = self.x_last;
                            }
                            _ => {}
                        }
                    }

                    /// Runs one sample: sensors in, wheel torques out.
                    pub fn step(&mut self, readings: &SensorReadings) -> WheelTorques {
                        let first_sample = !self.started;
                        // Encoder front end: wrapping counters to saturating accumulated counts.
                        if first_sample {
                            // The counters read zero upright at the origin: the first reading
                            // is the wheel angle itself (sign-extended), not a baseline.
                            self.last_left = readings.encoder_left;
                            self.last_right = readings.encoder_right;
                            self.wheel_left = fx::clamp16(fx::sat16(counter_value(readings.encoder_left)), -WHEEL_COUNT_LIMIT, WHEEL_COUNT_LIMIT);
                            self.wheel_right = fx::clamp16(fx::sat16(counter_value(readings.encoder_right)), -WHEEL_COUNT_LIMIT, WHEEL_COUNT_LIMIT);
                            // The filter starts from the accelerometer angle at rest.
                            let raw = accel_angle::step(&mut self.accel_angle, &accel_angle::Inputs {
                                accel_x_code: readings.accel_x,
                                accel_z_code: readings.accel_z,
                            });
                            let initial = kalman_init::step(&mut self.kalman_init, &kalman_init::Inputs {
                                theta_raw: #theta_raw,
                            });
                            self.kalman.#kalman_theta_field = #initial_theta;
                            self.started = true;
                        }
                        // The change since the last reading, modulo the counter's width.
                        let step_left = counter_value(readings.encoder_left.wrapping_sub(self.last_left));
                        let step_right = counter_value(readings.encoder_right.wrapping_sub(self.last_right));
                        self.last_left = readings.encoder_left;
                        self.last_right = readings.encoder_right;
                        self.wheel_left = fx::clamp16(fx::sat16(fx::add32(i32::from(self.wheel_left), step_left)), -WHEEL_COUNT_LIMIT, WHEEL_COUNT_LIMIT);
                        self.wheel_right = fx::clamp16(fx::sat16(fx::add32(i32::from(self.wheel_right), step_right)), -WHEEL_COUNT_LIMIT, WHEEL_COUNT_LIMIT);

                        let estimate = kalman::step(&mut self.kalman, &kalman::Inputs {
                            gyro_code: readings.gyro,
                            accel_x_code: readings.accel_x,
                            accel_z_code: readings.accel_z,
                            torque_prev: #torque_prev,
                        });
                        let motion_inputs = odometry::Inputs {
                            wheel_left: self.wheel_left,
                            wheel_right: self.wheel_right,
                            theta: #theta_for_odometry,
                        };
                        let mut motion = odometry::step(&mut self.odometry, &motion_inputs);
                        if first_sample {
                            // Odometry differentiates from its previous sample: run it again on
                            // the same sample, so that the rates start at zero rather than at
                            // the first position over Ts.
                            motion = odometry::step(&mut self.odometry, &motion_inputs);
                        }
                        let (x, x_dot, delta, delta_dot) = (motion.x, motion.x_dot, motion.delta, motion.delta_dot);
                        self.x_last = x;
                        self.delta_last = delta;

                        // References from the operation in force.
                        let (theta_ref, position_loop, rate_ref): (#lean_type, bool, #rate_type) = match self.command {
                            Command::Balance | Command::GoTo { .. } => (0, true, 0),
                            Command::Forward { lean } => (fx::clamp16(lean, 0, LEAN_LIMIT), false, 0),
                            Command::Backward { lean } => (fx::neg16(fx::clamp16(lean, 0, LEAN_LIMIT)), false, 0),
                            Command::TurnLeft { rate } => (0, true, fx::clamp16(rate, 0, RATE_LIMIT)),
                            Command::TurnRight { rate } => (0, true, fx::neg16(fx::clamp16(rate, 0, RATE_LIMIT))),
                        };
                        if rate_ref != 0 {
                            // While turning, the heading reference follows the heading.
                            self.delta_ref = delta;
                        }
                        // Position error x − x_ref, zero while the position loop is off.
                        let (x_error, x_dot) = if position_loop {
                            (fx::sub32(i32::from(x), i32::from(self.x_ref)), x_dot)
                        } else {
                            (0, 0)
                        };

                        let (pitch_torque, uses_position_pd): (i32, bool) = match self.law {
                            #(#arms)*
                        };
                        let position_torque: i32 = #position_torque;
                        let total = #total;
                        self.torque_prev = total;
                        let difference = #yaw_torque;
                        let wheels = torque_split::step(&mut self.torque_split, &torque_split::Inputs { total, difference });
                        WheelTorques { left: wheels.left, right: wheels.right }
                    }
                }

                impl Default for Balancer {
                    fn default() -> Self {
                        Balancer::new(PitchLaw::#first_variant)
                    }
                }
            }
        })
    }
}

/// The encoder front end for the spec's counter width.
struct CounterFrontEnd {
    /// Counter width, bits (8 to 32).
    bits: u32,
    /// The register type the readings arrive in: `u16` up to 16 bits, `u32` above.
    register: Ident,
}

impl CounterFrontEnd {
    fn of(spec: &Spec) -> CounterFrontEnd {
        let bits = spec.sensors.encoders.counter_bits;
        let register = if bits <= 16 { "u16" } else { "u32" };
        CounterFrontEnd {
            bits,
            register: ident(register),
        }
    }

    /// The register's width in bits.
    fn register_bits(&self) -> u32 {
        if self.bits <= 16 { 16 } else { 32 }
    }

    /// `counter_value(register) -> i32`: the low `bits` bits of a register as a signed
    /// count (two's complement, sign-extended). It serves both the first reading, which is
    /// the count itself, and the difference of two readings, which is correct modulo
    /// 2^bits whatever the higher bits hold.
    fn sign_extend(&self) -> TokenStream {
        let register = &self.register;
        let spare = self.register_bits() - self.bits;
        let shift = Literal::u32_unsuffixed(spare);
        let body = match (self.register_bits(), spare) {
            (16, 0) => quote! { i32::from(value as i16) },
            (16, _) => quote! { i32::from(((value << #shift) as i16) >> #shift) },
            (_, 0) => quote! { value as i32 },
            _ => quote! { ((value << #shift) as i32) >> #shift },
        };
        let text = format!(
            "The low {bits} bits of an encoder register as a signed count: the hardware counter is {bits} bits wide (sensors.encoders.counter_bits) and wraps, so a reading is the count modulo 2^{bits}, and so is the `wrapping_sub` of two readings; both are sign-extended from bit {top}. Range ±2^{top}.",
            bits = self.bits,
            top = self.bits - 1
        );
        quote! {
            #[doc = #text]
            fn counter_value(value: #register) -> i32 {
                #body
            }
        }
    }
}

/// The format of a difference of two values in `format`, held in 32 bits.
fn x_format_wide(format: Format) -> Format {
    Format { bits: 32, ..format }
}
