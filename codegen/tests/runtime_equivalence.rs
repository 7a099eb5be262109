//! The rewritten runtime functions (`codegen/runtime/fx.rs`) are bit-identical to the
//! implementations they replaced, for every input.
//!
//! The functions were rewritten to be cheaper on a 16-bit CPU (MSP430 in `verify/pil`):
//! saturation on 16-bit halves, `shr_round_sat16` without a 32-bit shift of the high half,
//! `mul16x32` from unsigned 16-bit products, `div32_16` with one unsigned division and no
//! 32/32 signed division. `reference` below is a verbatim copy of the previous
//! implementations (from the committed `fx.rs`), and every test compares the two on
//! exhaustive ranges where feasible (every `i16`, every low half for the critical high
//! halves, every divisor), on the edge values of each function, and on random inputs
//! (proptest). `TWSBR_PROPTEST_SCALE=N` runs N times as many random cases.

use codegen::fixed::runtime as fx;
use proptest::prelude::*;
use proptest::test_runner::{Config, TestRunner};

/// The previous implementations, verbatim (doc comments shortened).
mod reference {
    /// Saturates an `i32` to the `i16` range.
    pub fn sat16(x: i32) -> i16 {
        if x > i16::MAX as i32 {
            i16::MAX
        } else if x < i16::MIN as i32 {
            i16::MIN
        } else {
            x as i16
        }
    }

    /// Exact 16×16→32 product.
    pub fn mul16(a: i16, b: i16) -> i32 {
        (a as i32) * (b as i32)
    }

    /// `a·b / 2^16` rounded to nearest (ties towards `+inf`).
    pub fn mul16x32(a: i16, b: i32) -> i32 {
        let high = (b >> 16) as i16;
        let low = (b & 0xFFFF) as u16;
        // At most 32767·65535 + 2^15 < 2^31: the rounding offset cannot overflow either.
        let low_product = (a as i32) * (low as i32);
        mul16(a, high) + ((low_product + 0x8000) >> 16)
    }

    /// `x / 2^k` rounded to nearest (ties towards `+inf`).
    pub fn shr_round32(x: i32, k: u32) -> i32 {
        if k == 0 {
            x
        } else if k >= 32 {
            0
        } else {
            (x >> k) + ((x >> (k - 1)) & 1)
        }
    }

    /// [`shr_round32`] followed by [`sat16`].
    pub fn shr_round_sat16(x: i32, k: u32) -> i16 {
        sat16(shr_round32(x, k))
    }

    /// `n / d` rounded to nearest (ties away from zero) and saturated to `i16`.
    pub fn div32_16(n: i32, d: i16) -> i16 {
        if d == 0 {
            return if n < 0 { i16::MIN } else { i16::MAX };
        }
        let d = d as i32;
        // `checked_div` is `None` only for `i32::MIN / -1`, whose quotient is above `i16::MAX`.
        let Some(q) = n.checked_div(d) else {
            return i16::MAX;
        };
        let r = n.wrapping_sub(q.wrapping_mul(d));
        // |r| < |d| <= 32768, so doubling |r| cannot overflow.
        let twice_r = r.unsigned_abs() * 2;
        let q = if twice_r >= d.unsigned_abs() {
            if (n < 0) != (d < 0) {
                q.saturating_sub(1)
            } else {
                q.saturating_add(1)
            }
        } else {
            q
        };
        sat16(q)
    }
}

/// Random cases per proptest, scaled by `TWSBR_PROPTEST_SCALE` (default 1).
fn runner(cases: u32) -> TestRunner {
    let scale: u32 = std::env::var("TWSBR_PROPTEST_SCALE")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(1);
    TestRunner::new(Config {
        cases: cases.saturating_mul(scale.max(1)),
        failure_persistence: None,
        ..Config::default()
    })
}

/// An `i32` from its 16-bit halves.
fn from_halves(high: i16, low: u16) -> i32 {
    ((high as i32) << 16) | low as i32
}

/// Low halves worth testing for every high half: the ends, the sign bit of the low half
/// and its neighbourhood, and a stride through the rest.
fn low_halves() -> Vec<u16> {
    let mut lows: Vec<u16> = (0..=512u16)
        .chain(0x3F00..=0x4100)
        .chain(0x7E00..=0x8200)
        .chain(0xBF00..=0xC100)
        .chain(0xFE00..=0xFFFF)
        .chain((0..=u16::MAX).step_by(61))
        .collect();
    lows.sort_unstable();
    lows.dedup();
    lows
}

/// 32-bit edge values: the rails, small values, and every power of two (with its
/// neighbours, negated too).
fn edge_i32() -> Vec<i32> {
    let mut values = vec![i32::MIN, i32::MIN + 1, i32::MAX - 1, i32::MAX, -1, 0, 1];
    for bit in 0..31 {
        let p = 1i32 << bit;
        values.extend([p - 1, p, p + 1, -p - 1, -p, -p + 1]);
    }
    values.sort_unstable();
    values.dedup();
    values
}

#[test]
fn sat16_matches_on_every_low_half_of_the_critical_high_halves_and_at_random() {
    let mut cases = 0u64;
    for high in [
        i16::MIN,
        i16::MIN + 1,
        -2,
        -1,
        0,
        1,
        2,
        i16::MAX - 1,
        i16::MAX,
    ] {
        for low in 0..=u16::MAX {
            let x = from_halves(high, low);
            assert_eq!(fx::sat16(x), reference::sat16(x), "sat16({x})");
            cases += 1;
        }
    }
    for x in edge_i32() {
        assert_eq!(fx::sat16(x), reference::sat16(x), "sat16({x})");
        cases += 1;
    }
    assert!(cases > 9 * 65536);
    runner(100_000)
        .run(&any::<i32>(), |x| {
            prop_assert_eq!(fx::sat16(x), reference::sat16(x));
            Ok(())
        })
        .unwrap();
}

#[test]
fn shr_round_sat16_matches_for_every_shift_at_the_saturation_boundaries_and_at_random() {
    let lows = low_halves();
    let mut cases = 0u64;
    for k in 0..=40u32 {
        // The high halves where saturation starts for this shift (2^(k-1) for k <= 15,
        // the ends of the i16 range beyond), their neighbours, and a few others.
        let mut highs: Vec<i16> =
            vec![i16::MIN, i16::MIN + 1, -2, -1, 0, 1, i16::MAX - 1, i16::MAX];
        if (1..=16).contains(&k) {
            let bound = 1i32 << (k - 1);
            for h in [-bound - 1, -bound, -bound + 1, bound - 1, bound, bound + 1] {
                if let Ok(h) = i16::try_from(h) {
                    highs.push(h);
                }
            }
        }
        for high in highs {
            for &low in &lows {
                let x = from_halves(high, low);
                assert_eq!(
                    fx::shr_round_sat16(x, k),
                    reference::shr_round_sat16(x, k),
                    "shr_round_sat16({x}, {k})"
                );
                cases += 1;
            }
        }
        for x in edge_i32() {
            assert_eq!(
                fx::shr_round_sat16(x, k),
                reference::shr_round_sat16(x, k),
                "shr_round_sat16({x}, {k})"
            );
            cases += 1;
        }
        // Every i16 argument (the common case: a widened 16-bit value).
        for x in i16::MIN..=i16::MAX {
            let x = x as i32;
            assert_eq!(fx::shr_round_sat16(x, k), reference::shr_round_sat16(x, k));
            cases += 1;
        }
    }
    assert!(cases > 41 * 65536);
    runner(100_000)
        .run(&(any::<i32>(), 0..=40u32), |(x, k)| {
            prop_assert_eq!(fx::shr_round_sat16(x, k), reference::shr_round_sat16(x, k));
            Ok(())
        })
        .unwrap();
}

#[test]
fn shr_round32_and_mul16_are_unchanged() {
    // Not rewritten (the cheaper forms measured slower on the target); checked anyway,
    // since `shr_round_sat16` falls back to `shr_round32` for k = 0 and k >= 32.
    for x in edge_i32() {
        for k in 0..=40u32 {
            assert_eq!(fx::shr_round32(x, k), reference::shr_round32(x, k));
        }
    }
    for a in [i16::MIN, -1, 0, 1, i16::MAX] {
        for b in i16::MIN..=i16::MAX {
            assert_eq!(fx::mul16(a, b), reference::mul16(a, b));
        }
    }
}

#[test]
fn mul16x32_matches_for_every_i16_against_edge_constants_and_at_random() {
    let mut constants = edge_i32();
    // Every sign and magnitude combination of the two halves.
    for high in [
        i16::MIN,
        i16::MIN + 1,
        -2,
        -1,
        0,
        1,
        2,
        i16::MAX - 1,
        i16::MAX,
    ] {
        for low in [0u16, 1, 2, 0x7FFF, 0x8000, 0x8001, 0xFFFE, 0xFFFF] {
            constants.push(from_halves(high, low));
        }
    }
    constants.sort_unstable();
    constants.dedup();
    let mut cases = 0u64;
    for &b in &constants {
        for a in i16::MIN..=i16::MAX {
            assert_eq!(
                fx::mul16x32(a, b),
                reference::mul16x32(a, b),
                "mul16x32({a}, {b})"
            );
            cases += 1;
        }
    }
    assert!(cases > 200 * 65536);
    runner(200_000)
        .run(&(any::<i16>(), any::<i32>()), |(a, b)| {
            prop_assert_eq!(fx::mul16x32(a, b), reference::mul16x32(a, b));
            Ok(())
        })
        .unwrap();
}

/// Numerators worth testing for divisor `d`: the rails, and for the quotients where
/// rounding or saturation changes (0, 1, 2^15 - 1, 2^15, 2^15 + 1, 2^16 - 1, 2^16) the
/// multiples of `|d|` and the rounding ties around them, with both signs.
fn numerators(d: i16) -> Vec<i32> {
    let m = (d as i64).abs();
    let mut values = vec![i32::MIN, i32::MIN + 1, i32::MAX - 1, i32::MAX, -1, 0, 1];
    for q in [0i64, 1, 2, 32766, 32767, 32768, 32769, 65535, 65536, 65537] {
        for offset in [-1, 0, 1, m / 2 - 1, m / 2, m / 2 + 1, (m + 1) / 2, m - 1] {
            for sign in [-1i64, 1] {
                if let Ok(n) = i32::try_from(sign * (q * m + offset)) {
                    values.push(n);
                }
            }
        }
    }
    values
}

#[test]
fn div32_16_matches_for_every_divisor_at_the_rounding_and_saturation_edges_and_at_random() {
    let mut cases = 0u64;
    for d in i16::MIN..=i16::MAX {
        for n in numerators(d) {
            assert_eq!(
                fx::div32_16(n, d),
                reference::div32_16(n, d),
                "div32_16({n}, {d})"
            );
            cases += 1;
        }
    }
    // Every i16 numerator for a few divisors.
    for d in [i16::MIN, -3, -2, -1, 0, 1, 2, 3, 7, 255, 256, i16::MAX] {
        for n in i16::MIN..=i16::MAX {
            let n = n as i32;
            assert_eq!(
                fx::div32_16(n, d),
                reference::div32_16(n, d),
                "div32_16({n}, {d})"
            );
            cases += 1;
        }
    }
    assert!(cases > 100 * 65536);
    runner(200_000)
        .run(&(any::<i32>(), any::<i16>()), |(n, d)| {
            prop_assert_eq!(fx::div32_16(n, d), reference::div32_16(n, d));
            Ok(())
        })
        .unwrap();
    // Quotients in the unsaturated range, where the rounding matters.
    runner(200_000)
        .run(
            &(-40_000i32..40_000, any::<i16>(), any::<u16>()),
            |(q, d, r)| {
                let n = (q as i64 * d as i64 + (r as i64 % (d as i64).abs().max(1)))
                    .clamp(i32::MIN as i64, i32::MAX as i64) as i32;
                prop_assert_eq!(fx::div32_16(n, d), reference::div32_16(n, d));
                Ok(())
            },
        )
        .unwrap();
}
