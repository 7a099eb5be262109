//! A link-time proof that no step function of the generated firmware can panic.
//!
//! Each wrapper below carries `#[no_panic]`: in an optimized build, the `no-panic` crate makes
//! the link fail if the optimizer cannot prove that the wrapped call never unwinds, that is,
//! if any panic path (an overflow check, an out-of-bounds index, a division by zero, an
//! `unwrap`) survives in it. The attribute is only meaningful with optimizations, so it is
//! applied in release builds; `cargo test --profile panic-proof -p panic-proof` (run by `.ci/run`, with fat LTO) links
//! a test that calls every wrapper, which is the proof. Debug builds compile the wrappers
//! without the attribute.
#![no_std]

use generated::*;

macro_rules! proven {
    ($($module:ident),* $(,)?) => {
        $(
            /// `step` of the module of the same name, proven panic-free at link time.
            #[cfg_attr(not(debug_assertions), no_panic::no_panic)]
            pub fn $module(state: &mut $module::State, inputs: &$module::Inputs) -> $module::Outputs {
                $module::step(state, inputs)
            }
        )*
    };
}

proven!(
    accel_angle,
    kalman_init,
    kalman,
    odometry,
    pole_placement,
    position,
    pid,
    backstepping,
    sliding_mode,
    yaw,
    torque_split
);

/// `Balancer::step`, proven panic-free at link time.
#[cfg_attr(not(debug_assertions), no_panic::no_panic)]
pub fn balancer_step(
    balancer: &mut balancer::Balancer,
    readings: &balancer::SensorReadings,
) -> balancer::WheelTorques {
    balancer.step(readings)
}

/// `Balancer::command`, proven panic-free at link time.
#[cfg_attr(not(debug_assertions), no_panic::no_panic)]
pub fn balancer_command(balancer: &mut balancer::Balancer, command: balancer::Command) {
    balancer.command(command)
}
