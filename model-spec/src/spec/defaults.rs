//! The defaults of the optional robot-dependent limits, derived from the spec's own values.
//!
//! Every limit the firmware and the float reference hold a value to is a spec entry
//! (`[commands]`, `[estimator] accel_z_floor` and `bias_limit`, the integral limits of
//! `[controllers.pid]` and `[controllers.backstepping]`). When the spec leaves one out, it
//! is derived here from the spec's ranges, sensors and gains, so that a small robot gets
//! limits sized to it. The ratios below are analysis settings, not properties of any robot.

/// `[commands] max_lean` by default: this fraction of the smaller bound of the `theta`
/// range, so that a commanded lean leaves most of the operating region for recovery
/// (0.6 rad / 6 = 0.1 rad on the bundled robot).
pub const LEAN_FRACTION_OF_PITCH_RANGE: f64 = 1.0 / 6.0;

/// `[commands] max_yaw_rate` by default: this fraction of the smaller bound of the
/// `delta_dot` range, so that a turn leaves a third of the range for the yaw loop's
/// transients (3 rad/s · 2/3 = 2 rad/s on the bundled robot).
pub const YAW_RATE_FRACTION_OF_RANGE: f64 = 2.0 / 3.0;

/// `[commands] max_heading_error` by default: the heading the robot turns at
/// `max_yaw_rate` in this time, s (2 rad/s · 0.5 s = 1 rad on the bundled robot).
pub const HEADING_ERROR_HORIZON: f64 = 0.5;

/// `[estimator] accel_z_floor` by default: this fraction of gravity (0.2 g). Upright,
/// the up axis reads about g·cos θ, so the floor only acts on wild predictions, sensor
/// faults and free fall, where it keeps atan2 away from its singular point.
pub const ACCEL_Z_FLOOR_FRACTION_OF_G: f64 = 0.2;

/// `[estimator] bias_limit` by default: this multiple of `sensors.gyro.bias`, the largest
/// bias the gyro is declared to have, so that the estimate can reach every true bias with
/// margin.
pub const BIAS_LIMIT_FACTOR: f64 = 2.0;

/// `[estimator] accel_bias_limit` by default: this multiple of the pitch offset of the
/// largest declared accelerometer bias, `sensors.accelerometer.bias / g`.
pub const ACCEL_BIAS_LIMIT_FACTOR: f64 = 2.0;

/// The smallest default `accel_bias_limit`, in accelerometer LSBs over g.
pub const ACCEL_BIAS_LIMIT_MIN_LSB: f64 = 4.0;

/// `[estimator] accel_bias_window` by default, rad: the offset is learned only where the
/// pitch estimate is within this of upright (the weight `1 − (θ̂/window)²`). At 0.1 rad
/// sin θ differs from θ by 0.17 %, so the linear combination the observer integrates is a
/// fair model of the robot inside it, and a recovery from a large tilt teaches it nothing.
pub const ACCEL_BIAS_WINDOW: f64 = 0.1;

/// The discrepancy the offset estimate moves by is clamped to this multiple of the
/// discrepancy the largest offset holds at rest, `accel_bias_limit / g_q`: the observer is
/// linear for every offset it may estimate, and a transient moves it at a bounded rate.
pub const ACCEL_BIAS_DISCREPANCY_ROOM: f64 = 4.0;

/// `accel_bias_limit` by default, rad: [`ACCEL_BIAS_LIMIT_FACTOR`] times the offset of the
/// declared bias, and at least [`ACCEL_BIAS_LIMIT_MIN_LSB`] accelerometer LSBs over g.
pub fn accel_bias_limit(bias: f64, lsb: f64, gravity: f64) -> f64 {
    (ACCEL_BIAS_LIMIT_FACTOR * bias).max(ACCEL_BIAS_LIMIT_MIN_LSB * lsb) / gravity
}

/// The smallest default `bias_limit`, in gyro LSBs: a gyro declared without bias still
/// gets a few codes of room, which noise alone moves the estimate through.
pub const BIAS_LIMIT_MIN_LSB: f64 = 4.0;

/// The default integral limit of an integral that no gain reads (`ki = 0`, or `c1 = 0` in
/// backstepping), s: the integral of the largest pitch error over this time. Any finite
/// range would do; this one keeps the state's format ordinary.
pub const IDLE_INTEGRAL_HORIZON: f64 = 1.0;

/// The smaller magnitude of the two bounds of a range (the largest symmetric limit inside).
pub fn inner_magnitude(range: [f64; 2]) -> f64 {
    range[0].abs().min(range[1].abs())
}

/// The larger magnitude of the two bounds of a range.
pub fn outer_magnitude(range: [f64; 2]) -> f64 {
    range[0].abs().max(range[1].abs())
}

/// The default `max_lean`, rad, from the `theta` range.
pub fn max_lean(theta_range: [f64; 2]) -> f64 {
    LEAN_FRACTION_OF_PITCH_RANGE * inner_magnitude(theta_range)
}

/// The default `max_yaw_rate`, rad/s, from the `delta_dot` range.
pub fn max_yaw_rate(delta_dot_range: [f64; 2]) -> f64 {
    YAW_RATE_FRACTION_OF_RANGE * inner_magnitude(delta_dot_range)
}

/// The default `max_heading_error`, rad, from the yaw-rate limit.
pub fn max_heading_error(max_yaw_rate: f64) -> f64 {
    max_yaw_rate * HEADING_ERROR_HORIZON
}

/// The default `accel_z_floor`, m/s², from gravity.
pub fn accel_z_floor(gravity: f64) -> f64 {
    ACCEL_Z_FLOOR_FRACTION_OF_G * gravity
}

/// The default `bias_limit`, rad/s, from the gyro's declared bias and its LSB.
pub fn bias_limit(gyro_bias: f64, gyro_lsb: f64) -> f64 {
    (BIAS_LIMIT_FACTOR * gyro_bias).max(BIAS_LIMIT_MIN_LSB * gyro_lsb)
}

/// The default PID integral limit, rad·s: the integral through which `ki` alone commands
/// the largest torque, `C_max/ki`.
pub fn pid_integral_limit(torque_max: f64, ki: f64, theta_range: [f64; 2]) -> f64 {
    if ki > 0.0 {
        torque_max / ki
    } else {
        idle_integral_limit(theta_range)
    }
}

/// The default backstepping integral limit, rad·s: the integral through which the law's
/// `k1·c1·z1` term alone commands the largest torque at upright,
/// `C_max·|g1(0)|/(k1·c1)` with `g1(0) = ∂θ̈/∂C` at upright.
pub fn backstepping_integral_limit(
    torque_max: f64,
    g1_upright: f64,
    k1: f64,
    c1: f64,
    theta_range: [f64; 2],
) -> f64 {
    let limit = torque_max * g1_upright.abs() / (k1 * c1);
    if limit.is_finite() && limit > 0.0 {
        limit
    } else {
        idle_integral_limit(theta_range)
    }
}

/// The limit of an integral no gain reads: the largest pitch error over
/// [`IDLE_INTEGRAL_HORIZON`].
fn idle_integral_limit(theta_range: [f64; 2]) -> f64 {
    outer_magnitude(theta_range) * IDLE_INTEGRAL_HORIZON
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_bundled_robot_gets_its_historical_limits() {
        let theta = [-0.6, 0.6];
        assert!((max_lean(theta) - 0.1).abs() < 1e-12);
        let rate = max_yaw_rate([-3.0, 3.0]);
        assert!((rate - 2.0).abs() < 1e-12);
        assert!((max_heading_error(rate) - 1.0).abs() < 1e-12);
        assert!((accel_z_floor(9.8) - 1.96).abs() < 1e-12);
        assert!((bias_limit(0.05, 5.236 / 512.0) - 0.1).abs() < 1e-12);
        assert!((pid_integral_limit(5.0, 0.8, theta) - 6.25).abs() < 1e-12);
    }

    #[test]
    fn integrals_without_a_gain_get_a_finite_limit() {
        assert_eq!(pid_integral_limit(5.0, 0.0, [-0.6, 0.6]), 0.6);
        assert_eq!(
            backstepping_integral_limit(5.0, -17.0, 17.0, 0.0, [-0.5, 0.6]),
            0.6
        );
        assert!(bias_limit(0.0, 0.01) > 0.0);
    }
}
