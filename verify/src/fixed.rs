//! The generated fixed-point firmware behind the [`Controller`] trait.
//!
//! The firmware is a `Balancer` module with a fixed public API (`balancer::Balancer`,
//! `PitchLaw`, `Command`, `SensorReadings`, `WheelTorques` and the `*_FRAC` constants).
//! [`firmware_adapter!`](crate::firmware_adapter) implements the object-safe [`Firmware`]
//! for any module with that API: the firmware of a spec in the runner `twsbr verify` builds
//! for it, the `generated` crate in `verify`'s own tests, and mutated copies of the
//! committed firmware in the fault-injection tests. The suite takes a `&dyn Firmware`, so
//! all of its code is compiled once here and a runner adds only the adapter.
//! [`FixedController`] runs any [`Firmware`] in the closed loop exactly as the float
//! reference runs:
//!
//! - readings go in as the raw codes and counters (ADC codes are at most 16 bits on a
//!   spec the firmware accepts; counters arrive wrapped at the spec's `counter_bits`, and
//!   the adapter hands them over in the firmware's register type, `u16` up to 16 bits and
//!   `u32` above);
//! - an operation is handed to `Balancer::command` when it changes, before the step,
//!   with its argument rounded to the published format (`POSITION_FRAC`, `LEAN_FRAC`,
//!   `RATE_FRAC`) and saturated to 16 bits;
//! - the wheel torques come back as `raw / 2^TORQUE_FRAC` N·m.
//!
//! Nothing here reads codegen, nor links any firmware: the firmware comes in at run time.

use model_spec::spec::Operation;

use crate::controller::Controller;
use crate::float::ControllerKind;
use crate::plant::WheelTorques;
use crate::sensors::SensorReadings;

/// The published fixed-point formats of a firmware's interface (fraction bits).
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
pub struct Formats {
    /// Position commands, `x = raw / 2^position_frac` m.
    pub position_frac: i32,
    /// Lean commands, rad.
    pub lean_frac: i32,
    /// Yaw-rate commands, rad/s.
    pub rate_frac: i32,
    /// Wheel torques, N·m.
    pub torque_frac: i32,
}

/// An operation with its argument raw in the firmware's formats.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RawCommand {
    /// Balance and hold.
    Balance,
    /// Lean forward by `lean` (raw).
    Forward {
        /// Raw lean.
        lean: i16,
    },
    /// Lean backward by `lean` (raw).
    Backward {
        /// Raw lean.
        lean: i16,
    },
    /// Turn left at `rate` (raw).
    TurnLeft {
        /// Raw yaw rate.
        rate: i16,
    },
    /// Turn right at `rate` (raw).
    TurnRight {
        /// Raw yaw rate.
        rate: i16,
    },
    /// Go to `x` (raw).
    GoTo {
        /// Raw position.
        x: i16,
    },
}

/// The raw readings as the firmware's registers.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct RawReadings {
    /// Gyro ADC code.
    pub gyro: u16,
    /// Accelerometer fore–aft code.
    pub accel_x: u16,
    /// Accelerometer up code.
    pub accel_z: u16,
    /// Left encoder counter, wrapped at the spec's `counter_bits` (≤ 32).
    pub encoder_left: u32,
    /// Right encoder counter, wrapped at the spec's `counter_bits`.
    pub encoder_right: u32,
}

impl RawReadings {
    /// The registers of a reading: codes saturate at `u16::MAX` (never reached by a spec
    /// of ≤ 16-bit ADCs); counters are the sensor model's, already wrapped at the counter's
    /// width, so they fit the firmware's register type unchanged.
    pub fn of(readings: &SensorReadings) -> RawReadings {
        let code = |value: u32| u16::try_from(value).unwrap_or(u16::MAX);
        RawReadings {
            gyro: code(readings.gyro),
            accel_x: code(readings.accel_x),
            accel_z: code(readings.accel_z),
            encoder_left: readings.encoder_left,
            encoder_right: readings.encoder_right,
        }
    }
}

/// One firmware controller instance, as [`firmware_adapter!`](crate::firmware_adapter)
/// wraps the firmware's own `Balancer`.
pub trait Balancer: Send {
    /// Gives an operation.
    fn command(&mut self, command: RawCommand);
    /// One sample: raw torques `(left, right)` in the torque format.
    fn step(&mut self, readings: &RawReadings) -> (i16, i16);
}

/// A firmware with the Balancer API, given at run time: a factory of [`Balancer`]s per
/// pitch law, its interface formats and the spec it was generated from. Object-safe, so
/// that the suite is compiled once in `verify` and a per-spec runner only implements this
/// (through [`firmware_adapter!`](crate::firmware_adapter)).
pub trait Firmware: Sync {
    /// Its interface formats.
    fn formats(&self) -> Formats;
    /// The SHA-256 (hex) of the spec text the firmware was generated from.
    fn spec_sha256(&self) -> String;
    /// A balancer at power-up with the pitch law of `kind`, or `None` when the firmware has
    /// no such law.
    fn balancer(&self, kind: ControllerKind) -> Option<Box<dyn Balancer>>;
}

/// Implements [`Firmware`](crate::fixed::Firmware) on a new unit struct `$name` for the
/// firmware at the module path `$root` (which holds `balancer::Balancer`), generated from
/// the spec whose SHA-256 (hex) the expression `$sha` gives.
///
/// The readings are converted with `as _`, so the firmware's `SensorReadings` may hold the
/// encoder counters as `u16` or `u32` (the counter's declared width is the firmware's
/// business: it wraps the difference at that width).
#[macro_export]
macro_rules! firmware_adapter {
    ($(#[$meta:meta])* $name:ident, $($root:ident)::+, spec_sha256 = $sha:expr $(,)?) => {
        $(#[$meta])*
        #[derive(Clone, Copy, Debug, Default)]
        pub struct $name;

        const _: () = {
            // The firmware's own `Balancer`, behind verify's trait of the same name.
            struct Instance($($root)::+::balancer::Balancer);

            impl $crate::fixed::Balancer for Instance {
                fn command(&mut self, command: $crate::fixed::RawCommand) {
                    use $($root)::+::balancer::Command;
                    use $crate::fixed::RawCommand;
                    self.0.command(match command {
                        RawCommand::Balance => Command::Balance,
                        RawCommand::Forward { lean } => Command::Forward { lean },
                        RawCommand::Backward { lean } => Command::Backward { lean },
                        RawCommand::TurnLeft { rate } => Command::TurnLeft { rate },
                        RawCommand::TurnRight { rate } => Command::TurnRight { rate },
                        RawCommand::GoTo { x } => Command::GoTo { x },
                    });
                }

                #[allow(clippy::unnecessary_cast)]
                fn step(&mut self, readings: &$crate::fixed::RawReadings) -> (i16, i16) {
                    let torques = self.0.step(&$($root)::+::balancer::SensorReadings {
                        gyro: readings.gyro as _,
                        accel_x: readings.accel_x as _,
                        accel_z: readings.accel_z as _,
                        encoder_left: readings.encoder_left as _,
                        encoder_right: readings.encoder_right as _,
                    });
                    (torques.left, torques.right)
                }
            }

            impl $crate::fixed::Firmware for $name {
                fn formats(&self) -> $crate::fixed::Formats {
                    $crate::fixed::Formats {
                        position_frac: $($root)::+::balancer::POSITION_FRAC,
                        lean_frac: $($root)::+::balancer::LEAN_FRAC,
                        rate_frac: $($root)::+::balancer::RATE_FRAC,
                        torque_frac: $($root)::+::balancer::TORQUE_FRAC,
                    }
                }

                fn spec_sha256(&self) -> ::std::string::String {
                    ::std::string::ToString::to_string(&$sha)
                }

                fn balancer(
                    &self,
                    kind: $crate::ControllerKind,
                ) -> ::std::option::Option<::std::boxed::Box<dyn $crate::fixed::Balancer>> {
                    use $($root)::+::balancer::{Balancer, PitchLaw};
                    // By name: the firmware has only the laws its spec declares (and no LQR).
                    let law = PitchLaw::from_spec_name(kind.name())?;
                    ::std::option::Option::Some(::std::boxed::Box::new(Instance(Balancer::new(law))))
                }
            }
        };
    };
}

/// The SHA-256 of a text, hex.
pub fn sha256_hex(bytes: &[u8]) -> String {
    use sha2::Digest;
    sha2::Sha256::digest(bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

/// Checks that a spec is the one the firmware was generated from (same SHA-256); the error
/// names both hashes and the command that builds the firmware of this spec.
pub fn check_spec(firmware: &dyn Firmware, spec_text: &str, spec_path: &str) -> Result<(), String> {
    let this = sha256_hex(spec_text.as_bytes());
    let generated_from = firmware.spec_sha256();
    if this == generated_from {
        return Ok(());
    }
    Err(format!(
        "{spec_path}: this firmware was not generated from this spec\n  \
         this spec: SHA-256 {this}\n  \
         the firmware under test: generated from the spec with SHA-256 {generated_from}\n  \
         `twsbr verify {spec_path}` generates and builds the firmware of this spec"
    ))
}

/// `value · 2^frac` rounded and saturated to i16 (NaN gives 0).
pub fn to_raw(value: f64, frac: i32) -> i16 {
    let scaled = (value * 2f64.powi(frac)).round();
    if scaled.is_nan() {
        0
    } else {
        scaled.clamp(f64::from(i16::MIN), f64::from(i16::MAX)) as i16
    }
}

/// `raw / 2^frac`.
pub fn from_raw(raw: i16, frac: i32) -> f64 {
    f64::from(raw) * 2f64.powi(-frac)
}

/// An operation in a firmware's formats.
pub fn raw_command(operation: &Operation, formats: &Formats) -> RawCommand {
    match *operation {
        Operation::Balance => RawCommand::Balance,
        Operation::Forward { theta } => RawCommand::Forward {
            lean: to_raw(theta, formats.lean_frac),
        },
        Operation::Backward { theta } => RawCommand::Backward {
            lean: to_raw(theta, formats.lean_frac),
        },
        Operation::TurnLeft { yaw_rate } => RawCommand::TurnLeft {
            rate: to_raw(yaw_rate, formats.rate_frac),
        },
        Operation::TurnRight { yaw_rate } => RawCommand::TurnRight {
            rate: to_raw(yaw_rate, formats.rate_frac),
        },
        Operation::Goto { x } => RawCommand::GoTo {
            x: to_raw(x, formats.position_frac),
        },
    }
}

/// A firmware in the closed loop.
pub struct FixedController<'a> {
    firmware: &'a dyn Firmware,
    formats: Formats,
    kind: ControllerKind,
    name: String,
    balancer: Box<dyn Balancer>,
    last: Option<Operation>,
}

impl<'a> FixedController<'a> {
    /// The firmware's controller of `kind`, named `name` in reports; `None` when the
    /// firmware has no such law (LQR).
    pub fn new(
        firmware: &'a dyn Firmware,
        kind: ControllerKind,
        name: &str,
    ) -> Option<FixedController<'a>> {
        Some(FixedController {
            firmware,
            formats: firmware.formats(),
            kind,
            name: name.to_string(),
            balancer: firmware.balancer(kind)?,
            last: None,
        })
    }

    /// The firmware's controller of `kind`, named `<kind>(fixed)` as in every report.
    pub fn named(firmware: &'a dyn Firmware, kind: ControllerKind) -> Option<FixedController<'a>> {
        FixedController::new(firmware, kind, &format!("{}(fixed)", kind.name()))
    }

    /// Which controller this is.
    pub fn kind(&self) -> ControllerKind {
        self.kind
    }
}

impl Controller for FixedController<'_> {
    fn name(&self) -> &str {
        &self.name
    }

    fn reset(&mut self) {
        // `new` succeeded for this kind, so it succeeds again.
        if let Some(balancer) = self.firmware.balancer(self.kind) {
            self.balancer = balancer;
        }
        self.last = None;
    }

    fn step(&mut self, sensors: &SensorReadings, command: &Operation) -> WheelTorques {
        if self.last.as_ref() != Some(command) {
            self.balancer.command(raw_command(command, &self.formats));
            self.last = Some(command.clone());
        }
        let (left, right) = self.balancer.step(&RawReadings::of(sensors));
        let frac = self.formats.torque_frac;
        WheelTorques {
            left: from_raw(left, frac),
            right: from_raw(right, frac),
        }
    }
}
