//! Links every `#[no_panic]` wrapper into a binary: in a release build this test existing
//! and linking is the proof that none of them can panic. It also runs them once.

use generated::balancer::{Balancer, Command, PitchLaw, SensorReadings};

/// A fresh, owned copy of a module's reset state.
fn fresh<T>(state: T) -> T {
    state
}

#[test]
fn every_proven_step_links_and_runs() {
    let mut balancer = Balancer::new(PitchLaw::Backstepping);
    panic_proof::balancer_command(&mut balancer, Command::GoTo { x: 100 });
    let readings = SensorReadings {
        gyro: 512,
        accel_x: 512,
        accel_z: 768,
        encoder_left: 0,
        encoder_right: 0,
    };
    let torques = panic_proof::balancer_step(&mut balancer, &readings);
    assert!(torques.left.abs() < i16::MAX && torques.right.abs() < i16::MAX);

    let mut state = generated::kalman::State::INIT;
    let inputs = generated::kalman::Inputs {
        gyro_code: 512,
        accel_x_code: 512,
        accel_z_code: 768,
        torque_prev: 0,
    };
    let estimate = panic_proof::kalman(&mut state, &inputs);
    assert!(estimate.theta.abs() < i16::MAX);
    let mut state = generated::torque_split::State::INIT;
    let out = panic_proof::torque_split(
        &mut state,
        &generated::torque_split::Inputs {
            total: 100,
            difference: -50,
        },
    );
    assert!(
        out.left > out.right,
        "CL = (C − Cd)/2 > CR = (C + Cd)/2 for Cd < 0"
    );

    // The remaining wrappers, so that each is linked (and so proven) on its own too.
    use generated::*;
    let raw = panic_proof::accel_angle(
        &mut fresh(accel_angle::State::INIT),
        &accel_angle::Inputs {
            accel_x_code: 512,
            accel_z_code: 768,
        },
    );
    assert!(
        raw.theta_raw.abs() < 100,
        "upright reading gives an upright angle, got {}",
        raw.theta_raw
    );
    let init = panic_proof::kalman_init(
        &mut fresh(kalman_init::State::INIT),
        &kalman_init::Inputs {
            theta_raw: raw.theta_raw,
        },
    );
    assert!(
        init.theta.abs() < 100,
        "upright reading gives an upright estimate, got {}",
        init.theta
    );
    let _ = panic_proof::odometry(
        &mut fresh(odometry::State::INIT),
        &odometry::Inputs {
            wheel_left: i16::MAX,
            wheel_right: i16::MIN,
            theta: i16::MIN,
        },
    );
    let pitch = (i16::MAX, i16::MIN, i16::MAX);
    let _ = panic_proof::pole_placement(
        &mut fresh(pole_placement::State::INIT),
        &pole_placement::Inputs {
            theta: pitch.0,
            theta_dot: pitch.1,
            theta_ref: pitch.2,
            x_error: i16::MIN,
            x_dot: i16::MAX,
        },
    );
    let _ = panic_proof::position(
        &mut fresh(position::State::INIT),
        &position::Inputs {
            x_error: i16::MIN,
            x_dot: i16::MIN,
        },
    );
    let _ = panic_proof::pid(
        &mut fresh(pid::State::INIT),
        &pid::Inputs {
            theta: pitch.0,
            theta_dot: pitch.1,
            theta_ref: pitch.2,
        },
    );
    let _ = panic_proof::backstepping(
        &mut fresh(backstepping::State::INIT),
        &backstepping::Inputs {
            theta: pitch.0,
            theta_dot: pitch.1,
            theta_ref: pitch.2,
        },
    );
    let _ = panic_proof::sliding_mode(
        &mut fresh(sliding_mode::State::INIT),
        &sliding_mode::Inputs {
            theta: pitch.0,
            theta_dot: pitch.1,
            theta_ref: pitch.2,
        },
    );
    let _ = panic_proof::yaw(
        &mut fresh(yaw::State::INIT),
        &yaw::Inputs {
            delta_error: i16::MAX,
            rate_ref: i16::MIN,
            delta_dot: i16::MAX,
        },
    );
}
