//! The `Balancer` as a Rust module (`pub mod balancer`), printed from the [`Wiring`].

use model_spec::Spec;
use proc_macro2::{Ident, Literal, Span, TokenStream};
use quote::quote;

use super::{Convert, CounterFrontEnd, Operation, Wiring, WiringError};
use crate::fixed::CompiledModule;

fn ident(name: &str) -> Ident {
    Ident::new(name, Span::call_site())
}

impl Convert {
    /// `value` (an integer expression in `from`) converted to `to`, as Rust tokens.
    pub fn rust(self, value: TokenStream) -> TokenStream {
        let source = if self.widens() {
            quote! { i32::from(#value) }
        } else {
            value
        };
        match self.operation() {
            Operation::Identity => source,
            Operation::Narrow(helper) => {
                let helper = ident(helper);
                quote! { fx::#helper(#source) }
            }
            Operation::Shift(helper, amount) => {
                let helper = ident(helper);
                quote! { fx::#helper(#source, #amount) }
            }
        }
    }
}

impl CounterFrontEnd {
    /// The register type the readings arrive in: `u16` up to 16 bits, `u32` above.
    fn register(self) -> Ident {
        ident(if self.register_bits() == 16 {
            "u16"
        } else {
            "u32"
        })
    }

    /// `counter_value(register) -> i32`: the low `bits` bits of a register as a signed
    /// count (two's complement, sign-extended). It serves both the first reading, which is
    /// the count itself, and the difference of two readings, which is correct modulo
    /// 2^bits whatever the higher bits hold.
    fn sign_extend(self) -> TokenStream {
        let register = self.register();
        let spare = self.spare_bits();
        let shift = Literal::u32_unsuffixed(spare);
        let body = match (self.register_bits(), spare) {
            (16, 0) => quote! { i32::from(value as i16) },
            (16, _) => quote! { i32::from(((value << #shift) as i16) >> #shift) },
            (_, 0) => quote! { value as i32 },
            _ => quote! { ((value << #shift) as i32) >> #shift },
        };
        let text = self.doc();
        quote! {
            #[doc = #text]
            fn counter_value(value: #register) -> i32 {
                #body
            }
        }
    }
}

/// The `balancer` module, or why it cannot be wired.
pub fn balancer_module(
    spec: &Spec,
    modules: &[CompiledModule],
) -> Result<TokenStream, WiringError> {
    Ok(Wiring::of(spec, modules)?.rust())
}

impl Wiring {
    /// The `balancer` module.
    pub fn rust(&self) -> TokenStream {
        let theta = quote! { estimate.theta };
        // One arm per pitch law: its call, with each input converted into its format.
        let arms: Vec<TokenStream> = self
            .laws
            .iter()
            .map(|law| {
                let module = ident(&law.module);
                let variant = ident(law.variant);
                let t = law.theta.rust(theta.clone());
                let r = law.theta_dot.rust(quote! { estimate.theta_dot });
                let reference = law.theta_ref.rust(quote! { theta_ref });
                let torque = law.torque.rust(quote! { out.torque });
                let call = match law.position {
                    Some((x_error, x_dot)) => {
                        let xe = x_error.rust(quote! { x_error });
                        let xd = x_dot.rust(quote! { x_dot });
                        quote! {
                            let out = #module::step(&mut self.#module, &#module::Inputs {
                                theta: #t, theta_dot: #r, theta_ref: #reference, x_error: #xe, x_dot: #xd,
                            });
                            (#torque, false)
                        }
                    }
                    None => quote! {
                        let out = #module::step(&mut self.#module, &#module::Inputs {
                            theta: #t, theta_dot: #r, theta_ref: #reference,
                        });
                        (#torque, true)
                    },
                };
                quote! { PitchLaw::#variant => { #call } }
            })
            .collect();

        let position_torque = match self.position {
            Some(position) => {
                let xe = position.x_error.rust(quote! { x_error });
                let xd = position.x_dot.rust(quote! { x_dot });
                let torque = position.torque.rust(quote! { out.torque });
                quote! {
                    if uses_position_pd {
                        let out = position::step(&mut self.position, &position::Inputs { x_error: #xe, x_dot: #xd });
                        #torque
                    } else {
                        0
                    }
                }
            }
            // "printed": C_T = [...]/g1 − C_X, so C = C_X + C_T does not depend on C_X; or
            // every law runs a position PD of its own.
            None => quote! { { let _ = uses_position_pd; 0 } },
        };

        let yaw_torque = match self.yaw {
            Some(yaw) => {
                let delta_error = yaw.delta_error.rust(quote! { delta_error });
                let rate = yaw.rate_ref.rust(quote! { rate_ref });
                let measured = yaw.delta_dot.rust(quote! { delta_dot });
                let torque = yaw.torque.rust(quote! { out.torque });
                quote! {
                    {
                        let delta_error = fx::sub32(i32::from(self.delta_ref), i32::from(delta));
                        let out = yaw::step(&mut self.yaw, &yaw::Inputs { delta_error: #delta_error, rate_ref: #rate, delta_dot: #measured });
                        #torque
                    }
                }
            }
            None => quote! { { let _ = (delta, delta_dot, rate_ref); 0 } },
        };

        let state_fields: Vec<TokenStream> = self
            .states
            .iter()
            .map(|state| {
                let name = ident(&state.name);
                let text = format!("State of the `{name}` module ({} bytes).", state.ram_bytes);
                quote! { #[doc = #text] #name: #name::State, }
            })
            .collect();
        let state_inits: Vec<TokenStream> = self
            .states
            .iter()
            .map(|state| {
                let name = ident(&state.name);
                quote! { #name: #name::State::INIT, }
            })
            .collect();
        let law_variants: Vec<TokenStream> = self
            .laws
            .iter()
            .map(|law| {
                let variant = ident(law.variant);
                let text = law.doc;
                quote! { #[doc = #text] #variant, }
            })
            .collect();
        let law_names: Vec<TokenStream> = self
            .laws
            .iter()
            .map(|law| {
                let variant = ident(law.variant);
                let name = &law.module;
                quote! { #name => ::core::option::Option::Some(PitchLaw::#variant), }
            })
            .collect();
        let first_variant = ident(self.default_law().variant);

        let total = self
            .total_in
            .rust(quote! { fx::add32(pitch_torque, position_torque) });
        let torque_prev = self.torque_prev.rust(quote! { self.torque_prev });
        let theta_raw = self.theta_raw.rust(quote! { raw.theta_raw });
        let kalman_theta_field = ident(&self.kalman_theta_field);
        let initial_theta = self.initial_theta.rust(quote! { initial.theta });
        let theta_for_odometry = self.theta_for_odometry.rust(theta);
        let (estimate_binding, remove_offset) = match self.accel_bias {
            Some(observer) => {
                let t = observer.theta.rust(quote! { estimate.theta });
                let r = observer.theta_dot.rust(quote! { estimate.theta_dot });
                let v = observer.x_dot.rust(quote! { motion.x_dot });
                let corrected = observer.corrected.rust(quote! { corrected.theta });
                (
                    quote! { mut estimate },
                    quote! {
                        // The pitch offset of the accelerometer bias, removed before the law
                        // sees the pitch (odometry keeps the filter's, which it was given).
                        let corrected = accel_bias::step(&mut self.accel_bias, &accel_bias::Inputs {
                            theta: #t, theta_dot: #r, x_dot: #v,
                        });
                        estimate.theta = #corrected;
                    },
                )
            }
            None => (quote! { estimate }, quote! {}),
        };
        let total_type = ident(self.total.rust_type());
        let x_type = ident(self.x.rust_type());
        let delta_type = ident(self.delta.rust_type());
        let lean_type = ident(self.lean.rust_type());
        let rate_type = ident(self.rate.rust_type());
        let wheel_type = ident(self.wheel.rust_type());
        let (position_frac, lean_frac, rate_frac, torque_frac) =
            (self.x.frac, self.lean.frac, self.rate.frac, self.wheel.frac);
        let (wheel_limit, lean_limit, rate_limit) =
            (self.wheel_count_limit, self.lean_limit, self.rate_limit);
        let docs = &self.docs;
        let (module_doc, position_doc, lean_doc, rate_doc, torque_doc, wheel_limit_doc) = (
            &docs.summary,
            &docs.position,
            &docs.lean,
            &docs.rate,
            &docs.torque,
            &docs.wheel_limit,
        );
        let counter_type = self.counters.register();
        let counter_fn = self.counters.sign_extend();
        let counter_doc_left = self.counters.register_doc("Left");
        let counter_doc_right = self.counters.register_doc("Right");

        quote! {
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

                impl PitchLaw {
                    /// The law of a spec section (`controllers.<name>`), when this firmware
                    /// has it: a harness can then ask for any law without knowing which the
                    /// spec declares.
                    pub fn from_spec_name(name: &str) -> ::core::option::Option<PitchLaw> {
                        match name {
                            #(#law_names)*
                            _ => ::core::option::Option::None,
                        }
                    }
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

                        let #estimate_binding = kalman::step(&mut self.kalman, &kalman::Inputs {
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
                        #remove_offset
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
        }
    }
}
