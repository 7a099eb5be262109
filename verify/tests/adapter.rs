//! `firmware_adapter!` works for any module with the Balancer API, whether its encoder
//! counters are `u16` or `u32`: two stand-in firmwares (one of each) that echo what they
//! are given go through the adapter and the `Firmware` trait.

use verify::fixed::{Firmware, Formats, RawCommand, RawReadings};
use verify::{ControllerKind, FixedController};

/// A stand-in firmware module whose counters are `$counter`: it answers the sum of the
/// counters (truncated) as the left torque, and the pitch law, the last command and the
/// sum of the ADC codes as the right torque.
macro_rules! echo_firmware {
    ($module:ident, $counter:ty) => {
        // A stand-in with the generated API's names; its items need no docs of their own.
        #[allow(missing_docs)]
        mod $module {
            pub mod balancer {
                pub const POSITION_FRAC: i32 = 12;
                pub const LEAN_FRAC: i32 = 18;
                pub const RATE_FRAC: i32 = 13;
                pub const TORQUE_FRAC: i32 = 13;

                #[derive(Clone, Copy)]
                pub enum PitchLaw {
                    PolePlacement = 1,
                    Pid = 2,
                    Backstepping = 3,
                    SlidingMode = 4,
                }

                impl PitchLaw {
                    pub fn from_spec_name(name: &str) -> Option<PitchLaw> {
                        match name {
                            "pole_placement" => Some(PitchLaw::PolePlacement),
                            "pid" => Some(PitchLaw::Pid),
                            "backstepping" => Some(PitchLaw::Backstepping),
                            "sliding_mode" => Some(PitchLaw::SlidingMode),
                            _ => None,
                        }
                    }
                }

                pub enum Command {
                    Balance,
                    Forward { lean: i16 },
                    Backward { lean: i16 },
                    TurnLeft { rate: i16 },
                    TurnRight { rate: i16 },
                    GoTo { x: i16 },
                }

                pub struct SensorReadings {
                    pub gyro: u16,
                    pub accel_x: u16,
                    pub accel_z: u16,
                    pub encoder_left: $counter,
                    pub encoder_right: $counter,
                }

                pub struct WheelTorques {
                    pub left: i16,
                    pub right: i16,
                }

                pub struct Balancer {
                    law: PitchLaw,
                    command: i16,
                }

                impl Balancer {
                    pub fn new(law: PitchLaw) -> Balancer {
                        Balancer { law, command: 0 }
                    }

                    pub fn command(&mut self, command: Command) {
                        self.command = match command {
                            Command::Balance => 0,
                            Command::Forward { lean } | Command::Backward { lean } => lean,
                            Command::TurnLeft { rate } | Command::TurnRight { rate } => rate,
                            Command::GoTo { x } => x,
                        };
                    }

                    pub fn step(&mut self, readings: &SensorReadings) -> WheelTorques {
                        let codes = readings.gyro + readings.accel_x + readings.accel_z;
                        WheelTorques {
                            left: readings.encoder_left as i16 + readings.encoder_right as i16,
                            right: 100 * self.law as i16 + self.command + codes as i16,
                        }
                    }
                }
            }
        }
    };
}

echo_firmware!(counters16, u16);
echo_firmware!(counters32, u32);

verify::firmware_adapter!(
    /// The stand-in with 16-bit counters.
    Counters16,
    counters16,
    spec_sha256 = "ab".repeat(32)
);
verify::firmware_adapter!(
    /// The stand-in with 32-bit counters.
    Counters32,
    counters32,
    spec_sha256 = "cd".repeat(32)
);

#[test]
fn the_adapter_serves_firmware_with_16_and_32_bit_counters() {
    let cases: [(&dyn Firmware, &str); 2] = [(&Counters16, "ab"), (&Counters32, "cd")];
    for (firmware, hash) in cases {
        assert_eq!(
            firmware.formats(),
            Formats {
                position_frac: 12,
                lean_frac: 18,
                rate_frac: 13,
                torque_frac: 13,
            }
        );
        assert_eq!(firmware.spec_sha256(), hash.repeat(32));
        assert!(firmware.balancer(ControllerKind::Lqr).is_none());
        assert!(FixedController::named(firmware, ControllerKind::Lqr).is_none());
        for (kind, law) in [
            (ControllerKind::PolePlacement, 1),
            (ControllerKind::Pid, 2),
            (ControllerKind::Backstepping, 3),
            (ControllerKind::SlidingMode, 4),
        ] {
            let mut balancer = firmware.balancer(kind).expect("a paper law");
            let readings = RawReadings {
                gyro: 1,
                accel_x: 2,
                accel_z: 3,
                encoder_left: 1234,
                encoder_right: 5,
            };
            assert_eq!(balancer.step(&readings), (1239, 100 * law + 6));
            balancer.command(RawCommand::GoTo { x: 7 });
            assert_eq!(balancer.step(&readings), (1239, 100 * law + 13));
        }
    }
}
