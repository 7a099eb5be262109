//! Sensor models: what the firmware reads, as raw ADC codes and encoder counts.
//!
//! All three follow the spec's `[sensors]`:
//!
//! - **Gyro.** Reads the state named by `measures` (`theta_dot`), plus a constant bias drawn
//!   once per run uniformly in `±bias`, plus white Gaussian noise of `noise_std` per sample,
//!   clipped to `±full_scale` and quantized to an `adc_bits` offset-binary code.
//! - **Accelerometer.** Two axes in the body frame, each with its own bias and noise, clipped
//!   and quantized like the gyro. It measures the specific force (acceleration minus
//!   gravity, +1 g upward at rest). **Mounting:** on the body at height `mount_height` above
//!   the wheel axle (default 0: at the axle, so that only gravity and the base's
//!   acceleration ẍ enter). **Axes:** `a_z` along the body's up axis; `a_x` along the
//!   body's fore–aft axis, signed so that a forward lean reads positive, which is the
//!   orientation the paper's `θ_acc = atan2(a_x, a_z)` assumes. Then
//!   `a_x = g·sinθ − ẍ·cosθ − h·θ̈` and `a_z = g·cosθ + ẍ·sinθ − h·θ̇²`, and at rest
//!   `atan2(a_x, a_z) = θ`. Under acceleration the reading is off by about `−ẍ/g`.
//! - **Encoders.** One per wheel, counting the wheel angle relative to the body,
//!   `φ_rel = s/R − θ` with `s = x ∓ δ·D/2` the left / right wheel's travel, as
//!   `floor(φ_rel·counts_per_rev/2π)` wrapped to a `counter_bits` counter. The counters read
//!   zero with the body upright at `x = 0`, `δ = 0`.
//!
//! ADC codes: mid-scale `2^(bits−1)` is zero, one LSB is `full_scale / 2^(bits−1)`, codes
//! are clipped to `[0, 2^bits − 1]`. [`Adc::decode`] inverts [`Adc::encode`] to within one
//! LSB.
//!
//! Every random draw comes from a ChaCha8 stream seeded by the run's seed, so a run is
//! reproducible bit for bit.

use model_spec::Spec;
use model_spec::spec::{GRAVITY, TRACK_WIDTH, WHEEL_RADIUS};
use rand::rngs::ChaCha8Rng;
use rand::{RngExt, SeedableRng};

use crate::VerifyError;

/// The raw readings of one sample, as the firmware receives them.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct SensorReadings {
    /// Gyro ADC code.
    pub gyro: u32,
    /// Accelerometer fore–aft axis ADC code.
    pub accel_x: u32,
    /// Accelerometer up axis ADC code.
    pub accel_z: u32,
    /// Left wheel encoder counter.
    pub encoder_left: u32,
    /// Right wheel encoder counter.
    pub encoder_right: u32,
}

/// An offset-binary ADC channel.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Adc {
    /// Resolution, bits (1 to 31).
    pub bits: u32,
    /// Full scale, ± in the measured unit.
    pub full_scale: f64,
}

impl Adc {
    /// A channel, checked: `bits` in 1..=31 and a positive, finite full scale.
    pub fn new(bits: u32, full_scale: f64) -> Result<Adc, VerifyError> {
        if !((1..=31).contains(&bits) && full_scale.is_finite() && full_scale > 0.0) {
            return Err(VerifyError::Sensor(format!(
                "an ADC needs 1..=31 bits and a positive full scale, got {bits} bits, ±{full_scale}"
            )));
        }
        Ok(Adc { bits, full_scale })
    }

    /// The mid-scale code, which reads zero.
    pub fn mid(&self) -> u32 {
        1u32 << (self.bits.clamp(1, 31) - 1)
    }

    /// The largest code.
    pub fn max_code(&self) -> u32 {
        (1u32 << self.bits.clamp(1, 31)) - 1
    }

    /// One LSB in the measured unit.
    pub fn lsb(&self) -> f64 {
        self.full_scale / f64::from(self.mid())
    }

    /// The code of a value: rounded to the nearest LSB, clipped to the code range (a NaN
    /// reads mid-scale).
    pub fn encode(&self, value: f64) -> u32 {
        if value.is_nan() {
            return self.mid();
        }
        let code = (value / self.lsb()).round() + f64::from(self.mid());
        // The clamp makes the cast exact.
        code.clamp(0.0, f64::from(self.max_code())) as u32
    }

    /// The value a code stands for.
    pub fn decode(&self, code: u32) -> f64 {
        (f64::from(code) - f64::from(self.mid())) * self.lsb()
    }
}

/// Wrapping incremental encoder counters.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct EncoderGeometry {
    /// Counts per wheel revolution.
    pub counts_per_rev: u32,
    /// Counter width, bits (1 to 32).
    pub counter_bits: u32,
    /// Wheel radius, m.
    pub wheel_radius: f64,
    /// Distance between the wheels, m.
    pub track: f64,
}

impl EncoderGeometry {
    /// The geometry of a spec with its nominal `R` and `D`.
    pub fn of(spec: &Spec) -> Result<EncoderGeometry, VerifyError> {
        EncoderGeometry::with_parameters(spec, &|name| spec.parameter(name))
    }

    /// The geometry with `R` and `D` from `parameter`.
    pub fn with_parameters(
        spec: &Spec,
        parameter: &dyn Fn(&str) -> Option<f64>,
    ) -> Result<EncoderGeometry, VerifyError> {
        let encoders = &spec.sensors.encoders;
        let required =
            |name: &str| parameter(name).ok_or_else(|| VerifyError::MissingParameter(name.into()));
        let wheel_radius = required(WHEEL_RADIUS)?;
        let track = required(TRACK_WIDTH)?;
        let usable = encoders.counts_per_rev > 0
            && (1..=32).contains(&encoders.counter_bits)
            && wheel_radius > 0.0
            && wheel_radius.is_finite()
            && track > 0.0
            && track.is_finite();
        if !usable {
            return Err(VerifyError::Sensor(format!(
                "encoders need counts_per_rev > 0, 1..=32 counter bits, R > 0 and D > 0; got {} counts, {} bits, R = {wheel_radius}, D = {track}",
                encoders.counts_per_rev, encoders.counter_bits
            )));
        }
        Ok(EncoderGeometry {
            counts_per_rev: encoders.counts_per_rev,
            counter_bits: encoders.counter_bits,
            wheel_radius,
            track,
        })
    }

    /// Radians per count.
    pub fn radians_per_count(&self) -> f64 {
        std::f64::consts::TAU / f64::from(self.counts_per_rev)
    }

    /// The modulus of the counter, `2^counter_bits`.
    pub fn modulus(&self) -> i64 {
        1i64 << self.counter_bits.clamp(1, 32)
    }

    /// The unwrapped count of a relative wheel angle (floor to whole counts; saturating for
    /// absurd angles).
    pub fn count(&self, phi_rel: f64) -> i64 {
        (phi_rel / self.radians_per_count()).floor() as i64
    }

    /// The counter register's value for an unwrapped count.
    pub fn wrap(&self, count: i64) -> u32 {
        // rem_euclid lands in [0, 2^bits), which fits u32 for bits <= 32.
        u32::try_from(count.rem_euclid(self.modulus())).unwrap_or(0)
    }

    /// The signed change between two counter readings, assuming it is less than half the
    /// counter's range (the firmware's wrapping difference).
    pub fn difference(&self, new: u32, old: u32) -> i64 {
        let modulus = self.modulus();
        let diff = (i64::from(new) - i64::from(old)).rem_euclid(modulus);
        if diff >= modulus / 2 {
            diff - modulus
        } else {
            diff
        }
    }

    /// The relative wheel angles `(left, right)` of a body pose, rad.
    pub fn relative_angles(&self, theta: f64, x: f64, delta: f64) -> (f64, f64) {
        let half_track = delta * self.track / 2.0;
        (
            (x - half_track) / self.wheel_radius - theta,
            (x + half_track) / self.wheel_radius - theta,
        )
    }
}

/// What the sensors see of the body at one instant.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct BodyMotion {
    /// Pitch, rad.
    pub theta: f64,
    /// Pitch rate, rad/s.
    pub theta_dot: f64,
    /// Pitch acceleration, rad/s².
    pub theta_ddot: f64,
    /// Position of the axle, m.
    pub x: f64,
    /// Acceleration of the axle, m/s².
    pub x_ddot: f64,
    /// Yaw, rad.
    pub delta: f64,
    /// The value of the state the gyro measures.
    pub gyro_state: f64,
}

/// The specific force `(a_x, a_z)` on the accelerometer's axes (see the module doc), m/s².
pub fn specific_force(motion: &BodyMotion, gravity: f64, mount_height: f64) -> (f64, f64) {
    let (sin, cos) = motion.theta.sin_cos();
    (
        gravity * sin - motion.x_ddot * cos - mount_height * motion.theta_ddot,
        gravity * cos + motion.x_ddot * sin - mount_height * motion.theta_dot * motion.theta_dot,
    )
}

/// Which error sources a run draws.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct SensorOptions {
    /// White noise on the gyro and accelerometer.
    pub noise: bool,
    /// Constant biases, drawn once per run.
    pub bias: bool,
    /// The accelerometer's height above the axle, m.
    pub mount_height: f64,
    /// Whether the accelerometer sees the body's motion (ẍ, θ̈, θ̇²). Off, it is a pure
    /// tilt sensor that reads gravity only: an idealization to isolate the estimator.
    pub sees_motion: bool,
}

impl Default for SensorOptions {
    /// Noise and bias on, accelerometer at the axle.
    fn default() -> SensorOptions {
        SensorOptions {
            noise: true,
            bias: true,
            mount_height: 0.0,
            sees_motion: true,
        }
    }
}

impl SensorOptions {
    /// No noise and no bias: only the physics, clipping and quantization remain.
    pub fn ideal() -> SensorOptions {
        SensorOptions {
            noise: false,
            bias: false,
            mount_height: 0.0,
            sees_motion: true,
        }
    }
}

/// The biases a run drew.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct SensorBiases {
    /// Gyro bias, rad/s.
    pub gyro: f64,
    /// Accelerometer fore–aft bias, m/s².
    pub accel_x: f64,
    /// Accelerometer up bias, m/s².
    pub accel_z: f64,
}

/// The sensors of one run.
#[derive(Debug)]
pub struct SensorModel {
    /// The gyro's ADC.
    pub gyro: Adc,
    /// The accelerometer's ADC (both axes).
    pub accelerometer: Adc,
    /// The encoders.
    pub encoders: EncoderGeometry,
    /// Gravity, m/s² (the spec's `g`).
    pub gravity: f64,
    /// The options of the run.
    pub options: SensorOptions,
    biases: SensorBiases,
    gyro_noise: f64,
    accel_noise: f64,
    rng: ChaCha8Rng,
    spare_normal: Option<f64>,
}

impl SensorModel {
    /// The sensors of a spec for one run: biases are drawn here from `seed`.
    pub fn new(spec: &Spec, seed: u64, options: SensorOptions) -> Result<SensorModel, VerifyError> {
        SensorModel::with_parameters(spec, seed, options, &|name| spec.parameter(name))
    }

    /// As [`SensorModel::new`], with the geometry and gravity from `parameter`.
    pub fn with_parameters(
        spec: &Spec,
        seed: u64,
        options: SensorOptions,
        parameter: &dyn Fn(&str) -> Option<f64>,
    ) -> Result<SensorModel, VerifyError> {
        let sensors = &spec.sensors;
        let gyro = Adc::new(sensors.gyro.adc_bits, sensors.gyro.full_scale)?;
        let accelerometer = Adc::new(
            sensors.accelerometer.adc_bits,
            sensors.accelerometer.full_scale,
        )?;
        let encoders = EncoderGeometry::with_parameters(spec, parameter)?;
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut draw = |limit: f64| {
            if options.bias && limit > 0.0 && limit.is_finite() {
                rng.random_range(-limit..=limit)
            } else {
                0.0
            }
        };
        let biases = SensorBiases {
            gyro: draw(sensors.gyro.bias),
            accel_x: draw(sensors.accelerometer.bias),
            accel_z: draw(sensors.accelerometer.bias),
        };
        let noise = |std: f64| {
            if options.noise && std.is_finite() {
                std.max(0.0)
            } else {
                0.0
            }
        };
        let gravity =
            parameter(GRAVITY).ok_or_else(|| VerifyError::MissingParameter(GRAVITY.into()))?;
        Ok(SensorModel {
            gyro,
            accelerometer,
            encoders,
            gravity,
            options,
            biases,
            gyro_noise: noise(sensors.gyro.noise_std),
            accel_noise: noise(sensors.accelerometer.noise_std),
            rng,
            spare_normal: None,
        })
    }

    /// The biases this run drew.
    pub fn biases(&self) -> SensorBiases {
        self.biases
    }

    /// A standard normal draw (Box–Muller, the second value of each pair kept).
    fn normal(&mut self) -> f64 {
        if let Some(value) = self.spare_normal.take() {
            return value;
        }
        // 1 − U lies in (0, 1], so the logarithm is finite.
        let u1 = 1.0 - self.rng.random::<f64>();
        let u2 = self.rng.random::<f64>();
        let radius = (-2.0 * u1.ln()).sqrt();
        let (sin, cos) = (std::f64::consts::TAU * u2).sin_cos();
        self.spare_normal = Some(radius * sin);
        radius * cos
    }

    /// The readings of one sample. Noise is drawn only when enabled, so an ideal run draws
    /// nothing.
    pub fn sample(&mut self, motion: &BodyMotion) -> SensorReadings {
        let noise = |std: f64, model: &mut SensorModel| {
            if std > 0.0 { std * model.normal() } else { 0.0 }
        };
        let gyro_value = motion.gyro_state + self.biases.gyro + noise(self.gyro_noise, self);
        let (ax, az) = if self.options.sees_motion {
            specific_force(motion, self.gravity, self.options.mount_height)
        } else {
            let still = BodyMotion {
                theta: motion.theta,
                ..BodyMotion::default()
            };
            specific_force(&still, self.gravity, 0.0)
        };
        let ax = ax + self.biases.accel_x + noise(self.accel_noise, self);
        let az = az + self.biases.accel_z + noise(self.accel_noise, self);
        let (left, right) = self
            .encoders
            .relative_angles(motion.theta, motion.x, motion.delta);
        SensorReadings {
            gyro: self.gyro.encode(gyro_value),
            accel_x: self.accelerometer.encode(ax),
            accel_z: self.accelerometer.encode(az),
            encoder_left: self.encoders.wrap(self.encoders.count(left)),
            encoder_right: self.encoders.wrap(self.encoders.count(right)),
        }
    }
}
