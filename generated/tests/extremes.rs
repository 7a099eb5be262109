//! Inputs at the extremes (sensor faults, ADC rails, wrapped counters) never overflow, and
//! the wheel torques always stay within the torque limits, for every pitch law and every
//! combination of boundary readings, held over many steps.

use generated::balancer::{Balancer, Command, PitchLaw, SensorReadings, TORQUE_FRAC};

const LAWS: [PitchLaw; 4] = [
    PitchLaw::PolePlacement,
    PitchLaw::Pid,
    PitchLaw::Backstepping,
    PitchLaw::SlidingMode,
];

#[test]
fn every_boundary_combination_keeps_the_torques_within_the_limits() {
    let codes: [u16; 6] = [0, 1, 511, 512, 1023, u16::MAX];
    let counters: [u16; 4] = [0, 1, 0x7FFF, u16::MAX];
    let limit = 2.5f64; // actuators.wheel.torque_limit of the bundled spec
    let raw_limit = (limit * f64::from(1u32 << TORQUE_FRAC)).round() as i32;
    let mut combinations = 0u32;
    for law in LAWS {
        for gyro in codes {
            for accel_x in codes {
                for accel_z in codes {
                    for left in counters {
                        for right in counters {
                            let mut balancer = Balancer::new(law);
                            balancer.command(Command::GoTo { x: i16::MAX });
                            for step in 0..4u16 {
                                let readings = SensorReadings {
                                    gyro,
                                    accel_x,
                                    accel_z,
                                    encoder_left: left.wrapping_add(step.wrapping_mul(9000)),
                                    encoder_right: right.wrapping_sub(step.wrapping_mul(9000)),
                                };
                                let torques = balancer.step(&readings);
                                assert!(
                                    i32::from(torques.left).abs() <= raw_limit
                                        && i32::from(torques.right).abs() <= raw_limit,
                                    "{law:?} {readings:?}: torques {torques:?} beyond ±{raw_limit}"
                                );
                            }
                            combinations += 1;
                        }
                    }
                }
            }
        }
    }
    assert_eq!(combinations, 4 * 6 * 6 * 6 * 4 * 4);
}
