//! The generated fixed-point firmware behind the [`Controller`] trait.
//!
//! The firmware is a `Balancer` module with a fixed public API (`balancer::Balancer`,
//! `PitchLaw`, `Command`, `SensorReadings`, `WheelTorques` and the `*_FRAC` constants).
//! [`firmware_adapter!`](crate::firmware_adapter) implements [`Firmware`] for any module
//! with that API: the firmware linked from the bundled spec ([`Linked`], the `generated`
//! crate) and, in the fault-injection tests, mutated copies of it. [`FixedController`] then
//! runs any [`Firmware`] in the closed loop exactly as the float reference runs:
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
//! Nothing here reads codegen: `verify` links the generated crate only.

use std::marker::PhantomData;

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

/// A firmware with the Balancer API, as [`firmware_adapter!`](crate::firmware_adapter)
/// implements it.
pub trait Firmware {
    /// The firmware's controller state.
    type Balancer;
    /// Its interface formats.
    const FORMATS: Formats;
    /// A balancer at power-up with the pitch law of `kind`, or `None` when the firmware has
    /// no such law.
    fn new(kind: ControllerKind) -> Option<Self::Balancer>;
    /// Gives an operation.
    fn command(balancer: &mut Self::Balancer, command: RawCommand);
    /// One sample: raw torques `(left, right)` in the torque format.
    fn step(balancer: &mut Self::Balancer, readings: &RawReadings) -> (i16, i16);
}

/// Implements [`Firmware`](crate::fixed::Firmware) on a new unit struct `$name` for the
/// firmware at the module path `$root` (which holds `balancer::Balancer`).
#[macro_export]
macro_rules! firmware_adapter {
    ($(#[$meta:meta])* $name:ident, $($root:ident)::+) => {
        $(#[$meta])*
        #[derive(Clone, Copy, Debug, Default)]
        pub struct $name;

        impl $crate::fixed::Firmware for $name {
            type Balancer = $($root)::+::balancer::Balancer;
            const FORMATS: $crate::fixed::Formats = $crate::fixed::Formats {
                position_frac: $($root)::+::balancer::POSITION_FRAC,
                lean_frac: $($root)::+::balancer::LEAN_FRAC,
                rate_frac: $($root)::+::balancer::RATE_FRAC,
                torque_frac: $($root)::+::balancer::TORQUE_FRAC,
            };

            fn new(kind: $crate::ControllerKind) -> Option<Self::Balancer> {
                use $($root)::+::balancer::{Balancer, PitchLaw};
                let law = match kind {
                    $crate::ControllerKind::PolePlacement => PitchLaw::PolePlacement,
                    $crate::ControllerKind::Pid => PitchLaw::Pid,
                    $crate::ControllerKind::Backstepping => PitchLaw::Backstepping,
                    $crate::ControllerKind::SlidingMode => PitchLaw::SlidingMode,
                    $crate::ControllerKind::Lqr => return None,
                };
                Some(Balancer::new(law))
            }

            fn command(balancer: &mut Self::Balancer, command: $crate::fixed::RawCommand) {
                use $($root)::+::balancer::Command;
                use $crate::fixed::RawCommand;
                balancer.command(match command {
                    RawCommand::Balance => Command::Balance,
                    RawCommand::Forward { lean } => Command::Forward { lean },
                    RawCommand::Backward { lean } => Command::Backward { lean },
                    RawCommand::TurnLeft { rate } => Command::TurnLeft { rate },
                    RawCommand::TurnRight { rate } => Command::TurnRight { rate },
                    RawCommand::GoTo { x } => Command::GoTo { x },
                });
            }

            fn step(
                balancer: &mut Self::Balancer,
                readings: &$crate::fixed::RawReadings,
            ) -> (i16, i16) {
                let torques = balancer.step(&$($root)::+::balancer::SensorReadings {
                    gyro: readings.gyro,
                    accel_x: readings.accel_x,
                    accel_z: readings.accel_z,
                    // The register type is u16 up to 16 counter bits, u32 above; the
                    // counter is wrapped at its width, so the cast keeps every bit.
                    encoder_left: readings.encoder_left as _,
                    encoder_right: readings.encoder_right as _,
                });
                (torques.left, torques.right)
            }
        }
    };
}

firmware_adapter!(
    /// The firmware linked at build time from the bundled spec (the `generated` crate).
    Linked,
    generated
);

/// The spec text the linked firmware was generated from.
pub fn linked_spec_toml() -> &'static [u8] {
    generated::SPEC_TOML
}

/// The SHA-256 of a text, hex.
pub fn sha256_hex(bytes: &[u8]) -> String {
    use sha2::Digest;
    sha2::Sha256::digest(bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

/// Checks that a spec is the one the linked firmware was generated from (same content);
/// the error says which one it was and how to regenerate.
pub fn check_linked(spec_text: &str, spec_path: &str) -> Result<(), String> {
    let linked = linked_spec_toml();
    if spec_text.as_bytes() == linked {
        return Ok(());
    }
    Err(format!(
        "{spec_path}: the linked firmware was not generated from this spec\n  \
         this spec: SHA-256 {}\n  \
         the firmware linked into twsbr: SHA-256 {}, generated at build time from \
         model-spec/robots/asac2011.toml by the `generated` crate\n  \
         to verify this spec, copy it over model-spec/robots/asac2011.toml and rebuild \
         (`cargo run --release -- verify`); `twsbr generate {spec_path} --out DIR` writes its \
         firmware as a standalone crate",
        sha256_hex(spec_text.as_bytes()),
        sha256_hex(linked)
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
pub struct FixedController<F: Firmware> {
    kind: ControllerKind,
    name: String,
    balancer: F::Balancer,
    last: Option<Operation>,
    firmware: PhantomData<F>,
}

impl<F: Firmware> FixedController<F> {
    /// The firmware's controller of `kind`, named `name` in reports; `None` when the
    /// firmware has no such law (LQR).
    pub fn new(kind: ControllerKind, name: &str) -> Option<FixedController<F>> {
        Some(FixedController {
            kind,
            name: name.to_string(),
            balancer: F::new(kind)?,
            last: None,
            firmware: PhantomData,
        })
    }

    /// Which controller this is.
    pub fn kind(&self) -> ControllerKind {
        self.kind
    }
}

impl FixedController<Linked> {
    /// The linked firmware's controller of `kind`, named `<kind>(fixed)`.
    pub fn linked(kind: ControllerKind) -> Option<FixedController<Linked>> {
        FixedController::new(kind, &format!("{}(fixed)", kind.name()))
    }
}

impl<F: Firmware> Controller for FixedController<F> {
    fn name(&self) -> &str {
        &self.name
    }

    fn reset(&mut self) {
        // `new` succeeded for this kind, so it succeeds again.
        if let Some(balancer) = F::new(self.kind) {
            self.balancer = balancer;
        }
        self.last = None;
    }

    fn step(&mut self, sensors: &SensorReadings, command: &Operation) -> WheelTorques {
        if self.last.as_ref() != Some(command) {
            F::command(&mut self.balancer, raw_command(command, &F::FORMATS));
            self.last = Some(command.clone());
        }
        let (left, right) = F::step(&mut self.balancer, &RawReadings::of(sensors));
        let frac = F::FORMATS.torque_frac;
        WheelTorques {
            left: from_raw(left, frac),
            right: from_raw(right, frac),
        }
    }
}
