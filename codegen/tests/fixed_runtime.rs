//! The runtime support functions (`codegen/runtime/fx.rs`) against exact integer and f64
//! references: rounding, saturation, division, interpolation, and the `atan2` octant logic.

mod fixed_common;

use codegen::fixed::runtime as fx;
use fixed_common::{Rng, compiled, tilt};

/// `round(x / 2^k)` with ties towards +inf, exactly (in i64).
fn reference_shift(x: i32, k: u32) -> i64 {
    let x = i64::from(x);
    if k >= 40 {
        return 0;
    }
    (x + (1i64 << k) / 2).div_euclid(1i64 << k)
}

fn samples(rng: &mut Rng) -> Vec<i32> {
    let mut values = vec![
        i32::MIN,
        i32::MIN + 1,
        -65536,
        -32769,
        -32768,
        -3,
        -2,
        -1,
        0,
        1,
        2,
        3,
        32767,
        32768,
        i32::MAX - 1,
        i32::MAX,
    ];
    values.extend((0..2000).map(|_| rng.next_u64() as i32));
    values.extend((0..2000).map(|_| (rng.next_u64() as i32) >> (rng.integer(0, 30) as u32)));
    values
}

#[test]
fn shifts_round_to_nearest_and_saturate() {
    let mut rng = Rng::new(1);
    for x in samples(&mut rng) {
        for k in 0..40 {
            let exact = reference_shift(x, k);
            assert_eq!(
                i64::from(fx::shr_round32(x, k)),
                exact,
                "shr_round32({x}, {k})"
            );
            let saturated = exact.clamp(i64::from(i16::MIN), i64::from(i16::MAX));
            assert_eq!(
                i64::from(fx::shr_round_sat16(x, k)),
                saturated,
                "shr_round_sat16({x}, {k})"
            );
            let shifted = i128::from(x) << k;
            let wide = shifted.clamp(i128::from(i32::MIN), i128::from(i32::MAX)) as i64;
            assert_eq!(i64::from(fx::shl_sat32(x, k)), wide, "shl_sat32({x}, {k})");
            assert_eq!(
                i64::from(fx::shl_sat16(x, k)),
                wide.clamp(i64::from(i16::MIN), i64::from(i16::MAX)),
                "shl_sat16({x}, {k})"
            );
        }
    }
}

#[test]
fn division_rounds_half_away_from_zero_saturates_and_survives_zero() {
    let mut rng = Rng::new(2);
    let divisors: Vec<i16> = [i16::MIN, -32767, -3, -2, -1, 1, 2, 3, 7, 32767]
        .into_iter()
        .chain((0..500).map(|_| rng.next_u64() as i16))
        .filter(|&d| d != 0)
        .collect();
    for n in samples(&mut rng) {
        for &d in &divisors {
            let (n64, d64) = (i64::from(n), i64::from(d));
            let q = n64 / d64;
            let r = n64 % d64;
            let rounded = if 2 * r.abs() >= d64.abs() {
                q + (n64.signum() * d64.signum())
            } else {
                q
            };
            let expected = rounded.clamp(i64::from(i16::MIN), i64::from(i16::MAX));
            assert_eq!(
                i64::from(fx::div32_16(n, d)),
                expected,
                "div32_16({n}, {d})"
            );
        }
        assert_eq!(fx::div32_16(n, 0), if n < 0 { i16::MIN } else { i16::MAX });
    }
}

#[test]
fn saturating_arithmetic_and_total_clamps() {
    assert_eq!(fx::mul16(i16::MIN, i16::MIN), 1 << 30);
    assert_eq!(fx::mul16(i16::MIN, i16::MAX), -(1 << 30) + 32768);
    assert_eq!(fx::add32(i32::MAX, 1), i32::MAX);
    assert_eq!(fx::sub32(i32::MIN, 1), i32::MIN);
    assert_eq!(fx::neg16(i16::MIN), i16::MAX);
    assert_eq!(fx::abs16(i16::MIN), i16::MAX);
    assert_eq!(fx::neg32(i32::MIN), i32::MAX);
    assert_eq!(fx::abs32(i32::MIN), i32::MAX);
    assert_eq!(fx::sat16(70000), i16::MAX);
    assert_eq!(fx::sat16(-70000), i16::MIN);
    // clamp(x, lo, hi) = min(max(x, lo), hi): `hi` wins when lo > hi.
    assert_eq!(fx::clamp16(0, 5, 3), 3);
    assert_eq!(fx::clamp32(9, 5, 3), 3);
    assert_eq!(fx::clamp_u16(1, 5, 3), 3);
    assert_eq!(fx::clamp_u32(7, 2, 6), 6);
    assert_eq!(fx::clamp16(-9, -4, 4), -4);
    assert_eq!(
        (
            fx::min16(3, -2),
            fx::max16(3, -2),
            fx::min32(3, -2),
            fx::max32(3, -2)
        ),
        (-2, 3, -2, 3)
    );
}

#[test]
fn interpolation_is_exact_on_a_line_and_clamps_at_the_ends() {
    // y = 3x + 100 sampled every 2^4 raw steps from x0 = -64.
    let table: Vec<i16> = (0..9).map(|k| (3 * (-64 + 16 * k) + 100) as i16).collect();
    for x in -64..=64i16 {
        assert_eq!(fx::lookup(&table, x, -64, 4), 3 * x + 100, "x = {x}");
    }
    assert_eq!(fx::lookup(&table, i16::MIN, -64, 4), table[0]);
    assert_eq!(fx::lookup(&table, i16::MAX, -64, 4), table[8]);
    assert_eq!(fx::lookup(&[], 5, 0, 4), 0);
    assert_eq!(fx::interpolate(&table, i32::MAX, 0), i32::from(table[8]));
    assert_eq!(fx::interpolate(&table, 8, 40), i32::from(table[0]));
    // Rounding of the interpolation: between 0 and 1 at spacing 2^2.
    let steps = [0i16, 1];
    let got: Vec<i32> = (0..4).map(|o| fx::interpolate(&steps, o, 2)).collect();
    assert_eq!(got, [0, 0, 1, 1]);
}

#[test]
fn atan2_follows_the_octants_within_its_table_error() {
    let module = compiled(&tilt());
    let table = &module.tables()[0];
    let (half_pi, pi) = (51472, 102944);
    let bound = table.max_error + 2f64.powi(-16) + 2e-5;
    let mut worst: f64 = 0.0;
    let mut values: Vec<i16> = (-32768..=32767).step_by(257).map(|v| v as i16).collect();
    values.extend([i16::MIN, -1, 0, 1, i16::MAX]);
    for &y in &values {
        for &x in &values {
            let angle = fx::atan2(y, x, &table.entries, table.shift, half_pi, pi);
            let got = f64::from(angle) / 32768.0;
            let want = (f64::from(y) + 0.0).atan2(f64::from(x));
            let want = if y == 0 && x == 0 { 0.0 } else { want };
            worst = worst.max((got - want).abs());
            assert!(
                (got - want).abs() <= bound,
                "atan2({y}, {x}) = {got}, want {want}"
            );
        }
    }
    assert_eq!(
        fx::atan2(0, -5, &table.entries, table.shift, half_pi, pi),
        pi
    );
    assert_eq!(fx::atan2(0, 0, &table.entries, table.shift, half_pi, pi), 0);
    assert_eq!(
        fx::atan2(7, 0, &table.entries, table.shift, half_pi, pi),
        half_pi
    );
    println!(
        "atan2 worst error {worst:.3e} (bound {bound:.3e}, table of {} entries)",
        table.entries.len()
    );
}
