//! The closed-loop scenario whose sensor stream the target replays: the host's generated
//! `Balancer` balancing a simulated robot, recorded sample by sample.
//!
//! The plant is the bundled spec's model, written out here (the pil workspace does not
//! link the host workspace's `verify` crate, whose plant compiles the spec at run time and
//! pulls in the whole design stack): the `[definitions]` `f1..f4`, `g1`, `g2`, the yaw
//! equation, the `[parameters]` values, integrated with RK4 under a zero-order hold. The
//! sensors are ideal (no noise, no bias), as `verify`'s sensor model describes them: ADC
//! codes `round(v / lsb) + mid` clipped to 10 bits, the accelerometer at the axle
//! (`a_x = g·sinθ − ẍ·cosθ`, `a_z = g·cosθ + ẍ·sinθ`), 16-bit encoder counters of the wheel
//! angle relative to the body. Deterministic, so the stream is the same on every run.

use pil_controllers::asac2011::balancer::{Balancer, SensorReadings, TORQUE_FRAC};
use pil_controllers::generated::REPLAY_LAW;

/// The spec's `[parameters]` (model-spec/robots/asac2011.toml).
const MW: f64 = 0.5;
const MB: f64 = 7.0;
const R: f64 = 0.07;
const L: f64 = 0.3;
const D: f64 = 0.41;
const G: f64 = 9.8;
const BODY_DEPTH: f64 = 0.1;
/// `[target] sample_time`, s.
const TS: f64 = 0.005;
/// RK4 substeps per sample.
const SUBSTEPS: usize = 10;
/// `[sensors]`: full scales, ADC mid-scale and largest code (10 bits), encoder counts.
const GYRO_FULL_SCALE: f64 = 5.236;
const ACCEL_FULL_SCALE: f64 = 19.6;
const ADC_MID: f64 = 512.0;
const ADC_MAX: f64 = 1023.0;
const COUNTS_PER_REV: f64 = 2000.0;

/// The scenario: the spec's `tilt_5deg` (Fig. 10: θ0 = 5°, stay at x = 0, 6 s).
pub const SCENARIO: &str = "tilt_5deg";
const THETA0_DEG: f64 = 5.0;
const DURATION: f64 = 6.0;

/// State `[θ, θ̇, x, ẋ, δ, δ̇]`.
type State = [f64; 6];

/// `d/dt` of the state under total torque `c` and difference torque `cd` (N·m); also
/// returns `ẍ` for the accelerometer.
fn derivative(s: &State, c: f64, cd: f64) -> (State, f64) {
    let (theta, theta_dot) = (s[0], s[1]);
    let (sin, cos) = theta.sin_cos();
    let m = 2.0 * MW + MB;
    let q = MW * R + MB * L;
    let d1 = 0.75 * q * cos * cos / (m * L) - 1.0;
    let f1 = -(0.75 * G * sin / L) / d1;
    let f2 = (0.75 * MB * L * sin * cos * theta_dot * theta_dot / (m * L)) / d1;
    let g1 = (0.75 / (MB * L * L) + 0.75 * cos / (m * R * L)) / d1;
    let d2 = m - 0.75 * q * cos * cos / L;
    let f3 = -(0.75 * G * q * sin * cos / L) / d2;
    let f4 = (MB * L * sin * theta_dot * theta_dot) / d2;
    let g2 = (1.0 / R + 0.75 * q * cos / (MB * L * L)) / d2;
    let jy = MB * (D * D + BODY_DEPTH * BODY_DEPTH) / 12.0 + 2.0 * MW * (D / 2.0).powi(2);
    let x_ddot = f3 + f4 + g2 * c;
    (
        [
            theta_dot,
            f1 + f2 + g1 * c,
            s[3],
            x_ddot,
            s[5],
            D / (2.0 * R) * cd / jy,
        ],
        x_ddot,
    )
}

/// One RK4 step of `h` seconds.
fn rk4(s: &State, c: f64, cd: f64, h: f64) -> State {
    let add = |a: &State, k: &State, f: f64| -> State { std::array::from_fn(|i| a[i] + f * k[i]) };
    let (k1, _) = derivative(s, c, cd);
    let (k2, _) = derivative(&add(s, &k1, h / 2.0), c, cd);
    let (k3, _) = derivative(&add(s, &k2, h / 2.0), c, cd);
    let (k4, _) = derivative(&add(s, &k3, h), c, cd);
    std::array::from_fn(|i| s[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]))
}

/// An ADC code of a value.
fn adc(value: f64, full_scale: f64) -> u16 {
    ((value / (full_scale / ADC_MID)).round() + ADC_MID).clamp(0.0, ADC_MAX) as u16
}

/// The 16-bit counter of a relative wheel angle (floor to whole counts, wrapped).
fn counter(phi_rel: f64) -> u16 {
    let count = (phi_rel * COUNTS_PER_REV / std::f64::consts::TAU).floor() as i64;
    count.rem_euclid(1 << 16) as u16
}

/// What the sensors read in state `s`, with the axle's acceleration `x_ddot`.
fn sense(s: &State, x_ddot: f64) -> SensorReadings {
    let (theta, x, delta) = (s[0], s[2], s[4]);
    let (sin, cos) = theta.sin_cos();
    let half_track = delta * D / 2.0;
    SensorReadings {
        gyro: adc(s[1], GYRO_FULL_SCALE),
        accel_x: adc(G * sin - x_ddot * cos, ACCEL_FULL_SCALE),
        accel_z: adc(G * cos + x_ddot * sin, ACCEL_FULL_SCALE),
        encoder_left: counter((x - half_track) / R - theta),
        encoder_right: counter((x + half_track) / R - theta),
    }
}

/// The recorded scenario.
pub struct Recording {
    /// The sensor readings of every sample, as the five words of a replay vector.
    pub readings: Vec<[u16; 5]>,
    /// The host `Balancer`'s wheel torques `[left, right]` (raw) at every sample.
    pub torques: Vec<[i16; 2]>,
    /// The pitch at the end, rad (to show that the loop balanced).
    pub final_theta: f64,
    /// The largest |pitch| over the last second, rad.
    pub last_second_max_theta: f64,
}

/// Runs the scenario with the host's generated `Balancer` ([`REPLAY_LAW`]).
pub fn record() -> Recording {
    let mut balancer = Balancer::new(REPLAY_LAW);
    let mut s: State = [THETA0_DEG.to_radians(), 0.0, 0.0, 0.0, 0.0, 0.0];
    let (mut c, mut cd) = (0.0, 0.0);
    let samples = (DURATION / TS).round() as usize;
    let mut rec = Recording {
        readings: Vec::with_capacity(samples),
        torques: Vec::with_capacity(samples),
        final_theta: 0.0,
        last_second_max_theta: 0.0,
    };
    let scale = f64::from(1u32 << TORQUE_FRAC);
    for k in 0..samples {
        // The accelerometer sees the acceleration under the torque still being applied.
        let (_, x_ddot) = derivative(&s, c, cd);
        let r = sense(&s, x_ddot);
        let t = balancer.step(&r);
        rec.readings.push([
            r.gyro,
            r.accel_x,
            r.accel_z,
            r.encoder_left,
            r.encoder_right,
        ]);
        rec.torques.push([t.left, t.right]);
        let (left, right) = (f64::from(t.left) / scale, f64::from(t.right) / scale);
        (c, cd) = (left + right, right - left);
        for _ in 0..SUBSTEPS {
            s = rk4(&s, c, cd, TS / SUBSTEPS as f64);
        }
        if (k as f64) * TS >= DURATION - 1.0 {
            rec.last_second_max_theta = rec.last_second_max_theta.max(s[0].abs());
        }
    }
    rec.final_theta = s[0];
    rec
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_recorded_scenario_balances_and_is_deterministic() {
        let a = record();
        let b = record();
        assert_eq!(a.readings, b.readings);
        assert_eq!(a.torques, b.torques);
        assert_eq!(a.readings.len(), 1200);
        // From 5 degrees the loop must bring the pitch back near upright.
        assert!(
            a.last_second_max_theta < 1f64.to_radians(),
            "pitch over the last second up to {} rad",
            a.last_second_max_theta
        );
    }

    #[test]
    fn sensors_at_rest_read_mid_scale_and_one_g() {
        let r = sense(&[0.0; 6], 0.0);
        assert_eq!((r.gyro, r.accel_x), (512, 512));
        assert_eq!(r.accel_z, adc(G, ACCEL_FULL_SCALE));
        assert_eq!((r.encoder_left, r.encoder_right), (0, 0));
    }
}
