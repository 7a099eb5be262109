//! The sensor models: the accelerometer angle at rest, ADC coding and clipping, gyro bias
//! draws, and encoder counts that reconstruct the position within one count through
//! counter wrap-around.

mod common;

use verify::sensors::{
    Adc, BodyMotion, EncoderGeometry, SensorModel, SensorOptions, specific_force,
};

fn at_rest(theta: f64) -> BodyMotion {
    BodyMotion {
        theta,
        ..BodyMotion::default()
    }
}

#[test]
fn accelerometer_angle_is_theta_at_rest() {
    for i in -150..=150 {
        let theta = f64::from(i) * 0.01;
        let (ax, az) = specific_force(&at_rest(theta), 9.8, 0.0);
        assert!((ax.atan2(az) - theta).abs() < 1e-12, "{theta}");
        // Mounted higher it reads the same at rest.
        let (ax, az) = specific_force(&at_rest(theta), 9.8, 0.25);
        assert!((ax.atan2(az) - theta).abs() < 1e-12, "{theta}");
    }
    // Accelerating forward reads as leaning back, by about ẍ/g.
    let moving = BodyMotion {
        x_ddot: 0.98,
        ..BodyMotion::default()
    };
    let (ax, az) = specific_force(&moving, 9.8, 0.0);
    assert!((ax.atan2(az) + (0.1f64).atan()).abs() < 1e-12);
}

#[test]
fn accelerometer_codes_give_theta_within_quantization() {
    let (spec, _) = common::bundled();
    let mut sensors = SensorModel::new(spec, 1, SensorOptions::ideal()).expect("sensors");
    let adc = sensors.accelerometer;
    // One LSB on either axis moves the angle by at most LSB/g (rounding: half of it).
    let bound = adc.lsb() / sensors.gravity;
    for i in -40..=40 {
        let theta = f64::from(i) * 0.02;
        let readings = sensors.sample(&at_rest(theta));
        let angle = adc
            .decode(readings.accel_x)
            .atan2(adc.decode(readings.accel_z));
        assert!((angle - theta).abs() <= bound, "{theta}: {angle}");
    }
    let upright = sensors.sample(&at_rest(0.0));
    assert_eq!(upright.accel_x, adc.mid());
}

#[test]
fn adc_rounds_clips_and_decodes() {
    let adc = Adc::new(10, 5.236).expect("valid");
    assert_eq!((adc.mid(), adc.max_code()), (512, 1023));
    assert_eq!(adc.encode(0.0), 512);
    assert_eq!(adc.encode(1e9), 1023);
    assert_eq!(adc.encode(-1e9), 0);
    assert_eq!(adc.encode(f64::NAN), 512);
    for i in -500..=500 {
        let value = f64::from(i) * 0.0103;
        let decoded = adc.decode(adc.encode(value));
        assert!(
            (decoded - value).abs() <= adc.lsb() / 2.0 + 1e-15,
            "{value}"
        );
    }
    assert!(Adc::new(0, 1.0).is_err());
    assert!(Adc::new(32, 1.0).is_err());
    assert!(Adc::new(10, -1.0).is_err());
}

#[test]
fn gyro_bias_stays_within_the_spec_and_clips() {
    let (spec, _) = common::bundled();
    let limit = spec.sensors.gyro.bias;
    let mut spread: f64 = 0.0;
    for seed in 0..200 {
        let sensors = SensorModel::new(spec, seed, SensorOptions::default()).expect("sensors");
        let biases = sensors.biases();
        assert!(biases.gyro.abs() <= limit, "{seed}: {biases:?}");
        assert!(biases.accel_x.abs() <= spec.sensors.accelerometer.bias);
        spread = spread.max(biases.gyro.abs());
    }
    assert!(spread > 0.8 * limit, "the draws cover the range: {spread}");
    let mut sensors = SensorModel::new(spec, 3, SensorOptions::default()).expect("sensors");
    let spinning = BodyMotion {
        gyro_state: 100.0,
        ..BodyMotion::default()
    };
    assert_eq!(sensors.sample(&spinning).gyro, sensors.gyro.max_code());
    let ideal = SensorModel::new(spec, 3, SensorOptions::ideal()).expect("sensors");
    assert_eq!(ideal.biases().gyro, 0.0);
}

#[test]
fn encoders_reconstruct_position_within_one_count_across_wraps() {
    let (spec, _) = common::bundled();
    let geometry = EncoderGeometry::of(spec).expect("geometry");
    let one_count = geometry.wheel_radius * geometry.radians_per_count();
    let mut sensors = SensorModel::new(spec, 9, SensorOptions::ideal()).expect("sensors");
    // Drive 40 m forward and back with a wobbling lean and a slow turn: 16-bit counters
    // wrap every 14.4 m of travel.
    let mut previous = None;
    let mut counts = [0i64; 2];
    let mut wrapped = false;
    for k in 0..=40_000 {
        let t = f64::from(k) * 0.005;
        let x = 20.0 * (1.0 - (t * 0.05 * std::f64::consts::PI).cos());
        let theta = 0.1 * (3.0 * t).sin();
        let delta = 0.3 * (0.2 * t).sin();
        let motion = BodyMotion {
            theta,
            x,
            delta,
            ..BodyMotion::default()
        };
        let readings = sensors.sample(&motion);
        let raw = [readings.encoder_left, readings.encoder_right];
        match previous {
            None => counts = raw.map(|r| geometry.difference(r, 0)),
            Some(old) => {
                let old: [u32; 2] = old;
                for ((count, new), old) in counts.iter_mut().zip(raw).zip(old) {
                    *count += geometry.difference(new, old);
                    wrapped |= new < old && old - new > 30_000;
                }
            }
        }
        previous = Some(raw);
        let phi = |count: i64| count as f64 * geometry.radians_per_count();
        let mean = (phi(counts[0]) + phi(counts[1])) / 2.0;
        let x_hat = geometry.wheel_radius * (mean + theta);
        assert!((x_hat - x).abs() <= one_count, "t = {t}: {x_hat} vs {x}");
        let delta_hat = geometry.wheel_radius * (phi(counts[1]) - phi(counts[0])) / geometry.track;
        assert!(
            (delta_hat - delta).abs() <= 2.0 * one_count / geometry.track,
            "t = {t}: {delta_hat} vs {delta}"
        );
    }
    assert!(wrapped, "the counters wrapped during the drive");
}

#[test]
fn wrapping_difference_is_signed() {
    let (spec, _) = common::bundled();
    let geometry = EncoderGeometry::of(spec).expect("geometry");
    assert_eq!(geometry.modulus(), 1 << 16);
    assert_eq!(geometry.difference(3, 65_533), 6);
    assert_eq!(geometry.difference(65_533, 3), -6);
    assert_eq!(geometry.wrap(-1), 65_535);
    assert_eq!(geometry.count(-1e-9), -1);
}

/// The bundled spec with `sensors.encoders.counter_bits` set to `bits`.
fn with_counter_bits(bits: u32) -> model_spec::Spec {
    let text = model_spec::spec::bundled_spec_text()
        .expect("the bundled spec is readable")
        .replace("counter_bits = 16 #", &format!("counter_bits = {bits} #"));
    model_spec::Spec::parse("counter_bits.toml", &text).expect("the spec validates")
}

#[test]
fn counters_wrap_at_the_declared_width() {
    for bits in [8u32, 12, 16, 32] {
        let spec = with_counter_bits(bits);
        let geometry = EncoderGeometry::of(&spec).expect("geometry");
        let modulus = 1i64 << bits;
        for count in [
            -3 * modulus - 5,
            -modulus / 2,
            -1,
            0,
            1,
            modulus / 2 - 1,
            5 * modulus + 7,
        ] {
            let register = geometry.wrap(count);
            assert!(i64::from(register) < modulus, "{bits} bits: {register}");
            assert_eq!((i64::from(register) - count).rem_euclid(modulus), 0);
        }
        // A change of less than half the range is recovered across the wrap.
        for (old, step) in [(modulus - 3, 10), (2, -7), (modulus / 2, modulus / 2 - 1)] {
            let new = geometry.wrap(old + step);
            assert_eq!(
                geometry.difference(new, geometry.wrap(old)),
                step,
                "{bits} bits"
            );
        }
        // The firmware's registers get the counter unchanged (no 16-bit truncation).
        let readings = verify::sensors::SensorReadings {
            encoder_left: geometry.wrap(modulus - 1),
            ..Default::default()
        };
        let raw = verify::fixed::RawReadings::of(&readings);
        assert_eq!(i64::from(raw.encoder_left), modulus - 1);
    }
}
