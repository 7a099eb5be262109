//! The spec as serde reads it: every field as written, with its byte span.
//!
//! Nothing here is validated beyond TOML types and known keys; [`super::validate`] turns
//! these into the checked [`super::Spec`]. Each top-level section and each entry of a map
//! section is decoded on its own, so that one bad entry does not hide the others.

use indexmap::IndexMap;
use serde::Deserialize;
use toml::Spanned;

/// Exactly two numbers, `[a, b]`. serde's `[f64; 2]` ignores extra elements, so a range
/// written with three numbers would pass unnoticed; this rejects it.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Pair(pub [f64; 2]);

impl<'de> Deserialize<'de> for Pair {
    fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        struct PairVisitor;
        impl<'de> serde::de::Visitor<'de> for PairVisitor {
            type Value = Pair;
            fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str("an array of exactly two numbers")
            }
            fn visit_seq<A: serde::de::SeqAccess<'de>>(self, mut seq: A) -> Result<Pair, A::Error> {
                use serde::de::Error;
                let first: f64 = seq
                    .next_element()?
                    .ok_or_else(|| A::Error::invalid_length(0, &self))?;
                let second: f64 = seq
                    .next_element()?
                    .ok_or_else(|| A::Error::invalid_length(1, &self))?;
                let mut count = 2;
                while seq.next_element::<serde::de::IgnoredAny>()?.is_some() {
                    count += 1;
                }
                if count != 2 {
                    return Err(A::Error::invalid_length(count, &self));
                }
                Ok(Pair([first, second]))
            }
        }
        deserializer.deserialize_seq(PairVisitor)
    }
}

/// `[robot]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawRobot {
    pub name: Spanned<String>,
    #[serde(default)]
    pub doc: Option<Spanned<String>>,
}

/// One entry of `[parameters]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawParameter {
    pub value: Spanned<f64>,
    pub unit: Spanned<String>,
    pub doc: Spanned<String>,
    #[serde(default)]
    pub uncertainty: Option<Spanned<f64>>,
    #[serde(default)]
    pub uncertainty_pct: Option<Spanned<f64>>,
}

/// One entry of `[states]` or `[inputs]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawSignal {
    pub unit: Spanned<String>,
    pub range: Spanned<Pair>,
    pub doc: Spanned<String>,
}

/// `[sensors.gyro]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawGyro {
    pub measures: Spanned<String>,
    pub full_scale: Spanned<f64>,
    pub adc_bits: Spanned<i64>,
    pub noise_std: Spanned<f64>,
    pub bias: Spanned<f64>,
}

/// `[sensors.accelerometer]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawAccelerometer {
    pub full_scale: Spanned<f64>,
    pub adc_bits: Spanned<i64>,
    pub noise_std: Spanned<f64>,
    pub bias: Spanned<f64>,
}

/// `[sensors.encoders]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawEncoders {
    pub counts_per_rev: Spanned<i64>,
    pub counter_bits: Spanned<i64>,
}

/// `[sensors]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawSensors {
    pub gyro: Spanned<RawGyro>,
    pub accelerometer: Spanned<RawAccelerometer>,
    pub encoders: Spanned<RawEncoders>,
}

/// `[actuators.wheel]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawWheel {
    pub torque_limit: Spanned<f64>,
    pub rated_torque: Spanned<f64>,
}

/// `[actuators]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawActuators {
    pub wheel: Spanned<RawWheel>,
}

/// `[controllers.pole_placement]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawPolePlacement {
    pub states: Spanned<Vec<Spanned<String>>>,
    pub input: Spanned<String>,
    pub poles: Spanned<Vec<Spanned<Pair>>>,
    #[serde(default)]
    pub published_gain: Option<Spanned<Vec<f64>>>,
}

/// `[controllers.lqr]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawLqr {
    pub states: Spanned<Vec<Spanned<String>>>,
    pub input: Spanned<String>,
    pub q: Spanned<Vec<Spanned<f64>>>,
    pub r: Spanned<f64>,
}

/// `[controllers.pid]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawPid {
    #[serde(default)]
    pub kp: Option<Spanned<f64>>,
    #[serde(default)]
    pub ki: Option<Spanned<f64>>,
    #[serde(default)]
    pub kd: Option<Spanned<f64>>,
    /// Four poles of the PID with its position PD, instead of `kp` and `kd` (`ki` is still
    /// given; see `synthesis`): they set this law's position gains too.
    #[serde(default)]
    pub poles: Option<Spanned<Vec<Spanned<Pair>>>>,
    #[serde(default)]
    pub integral_limit: Option<Spanned<f64>>,
}

/// `[controllers.backstepping]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawBackstepping {
    #[serde(default)]
    pub k1: Option<Spanned<f64>>,
    #[serde(default)]
    pub k2: Option<Spanned<f64>>,
    #[serde(default)]
    pub c1: Option<Spanned<f64>>,
    /// The error poles, instead of `k1`, `k2` and `c1` (see `synthesis`).
    #[serde(default)]
    pub poles: Option<Spanned<Vec<Spanned<Pair>>>>,
    #[serde(default)]
    pub integral_limit: Option<Spanned<f64>>,
}

/// `[controllers.sliding_mode]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawSlidingMode {
    #[serde(default)]
    pub tau: Option<Spanned<f64>>,
    #[serde(default)]
    pub k: Option<Spanned<f64>>,
    /// The error poles, instead of `tau` and `k` (see `synthesis`).
    #[serde(default)]
    pub poles: Option<Spanned<Vec<Spanned<Pair>>>>,
    pub sat_limit: Spanned<f64>,
}

/// `[controllers.position]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawPosition {
    #[serde(default)]
    pub kp: Option<Spanned<f64>>,
    #[serde(default)]
    pub kd: Option<Spanned<f64>>,
    /// Two position poles, instead of `kp` and `kd`: each pitch law's position PD is
    /// designed for them on that law's loop (see `synthesis`).
    #[serde(default)]
    pub poles: Option<Spanned<Vec<Spanned<Pair>>>>,
    pub clamp_pct: Spanned<f64>,
    pub combine: Spanned<String>,
}

/// `[controllers.yaw]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawYaw {
    #[serde(default)]
    pub kp: Option<Spanned<f64>>,
    #[serde(default)]
    pub kd: Option<Spanned<f64>>,
    /// The yaw poles, instead of `kp` and `kd` (see `synthesis`).
    #[serde(default)]
    pub poles: Option<Spanned<Vec<Spanned<Pair>>>>,
}

/// `[estimator]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawEstimator {
    pub q_angle: Spanned<f64>,
    pub q_bias: Spanned<f64>,
    pub r_angle: Spanned<f64>,
    #[serde(default)]
    pub accel_z_floor: Option<Spanned<f64>>,
    #[serde(default)]
    pub bias_limit: Option<Spanned<f64>>,
    #[serde(default)]
    pub accel_bias_poles: Option<Spanned<Vec<Spanned<Pair>>>>,
    #[serde(default)]
    pub accel_bias_limit: Option<Spanned<f64>>,
    #[serde(default)]
    pub accel_bias_window: Option<Spanned<f64>>,
}

/// `[commands]`: the limits the firmware holds operations to (each optional).
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawCommandLimits {
    #[serde(default)]
    pub max_lean: Option<Spanned<f64>>,
    #[serde(default)]
    pub max_yaw_rate: Option<Spanned<f64>>,
    #[serde(default)]
    pub max_heading_error: Option<Spanned<f64>>,
}

/// `[target]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawTarget {
    pub mcu: Spanned<String>,
    pub word_bits: Spanned<i64>,
    pub bus_clock_hz: Spanned<f64>,
    pub sample_time: Spanned<f64>,
    pub cpu_load_budget: Option<Spanned<f64>>,
    #[serde(default)]
    pub wobble_budget: Option<Spanned<RawQuantity>>,
}

/// A number, or an expression string over the constants `pi` and `deg`.
#[derive(Debug, Deserialize)]
#[serde(untagged)]
pub(crate) enum RawQuantity {
    Number(f64),
    Expression(String),
}

/// One entry of a scenario's `commands`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawCommand {
    pub at: Spanned<f64>,
    pub op: Spanned<String>,
    #[serde(default)]
    pub x: Option<Spanned<RawQuantity>>,
    #[serde(default)]
    pub theta: Option<Spanned<RawQuantity>>,
    #[serde(default)]
    pub yaw_rate: Option<Spanned<RawQuantity>>,
}

/// One entry of a scenario's `disturbances`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawDisturbance {
    pub at: Spanned<f64>,
    #[serde(default)]
    pub duration: Option<Spanned<f64>>,
    #[serde(default)]
    pub kick: Option<Spanned<IndexMap<Spanned<String>, Spanned<RawQuantity>>>>,
    #[serde(default)]
    pub input: Option<Spanned<IndexMap<Spanned<String>, Spanned<RawQuantity>>>>,
}

/// A scenario's `pass` criteria.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawPass {
    #[serde(default)]
    pub settle_time: Option<Spanned<f64>>,
    #[serde(default)]
    pub settle_band: Option<Spanned<RawQuantity>>,
    #[serde(default)]
    pub max_theta: Option<Spanned<RawQuantity>>,
    #[serde(default)]
    pub final_position_error: Option<Spanned<f64>>,
    #[serde(default)]
    pub max_theta_deviation: Option<Spanned<RawQuantity>>,
}

/// One `[[scenarios]]` entry.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawScenario {
    pub name: Spanned<String>,
    #[serde(default)]
    pub doc: Option<Spanned<String>>,
    pub duration: Spanned<f64>,
    #[serde(default)]
    pub initial: Option<Spanned<IndexMap<Spanned<String>, Spanned<RawQuantity>>>>,
    pub commands: Spanned<Vec<Spanned<RawCommand>>>,
    #[serde(default)]
    pub disturbances: Option<Spanned<Vec<Spanned<RawDisturbance>>>>,
    #[serde(default)]
    pub pass: Option<Spanned<RawPass>>,
}
