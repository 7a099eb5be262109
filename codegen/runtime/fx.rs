//! Fixed-point runtime support for the generated firmware modules.
//!
//! Every generated module calls these functions and nothing else for its arithmetic, and
//! the compiler's host interpreter calls the very same functions, so host interpretation is
//! bit-exact with the firmware. The file is compiled into the `codegen` crate (type-checked
//! and unit-tested there) and spliced verbatim into the generated crate as `pub mod fx`.
//!
//! Rules this file keeps, so that the firmware has no panic path and runs on a 16-bit MCU:
//! `i16`/`i32`/`u16`/`u32` only (no floats, no 64-bit integers), no `unsafe`, no slice
//! indexing that can panic (`.get()` with a fallback), no division without a zero guard, no
//! arithmetic that can overflow (each plain operation says why its operands are bounded;
//! elsewhere saturating operations), no loops. Rounding is always round-half-up (towards
//! `+inf`) for shifts and round-half-away-from-zero for division; both err by at most half
//! an LSB of the result.

/// The two's-complement reading of a 32-bit pattern (an unsigned raw code as the `i32` the
/// module computes with).
#[inline]
pub fn i32_of_bits(x: u32) -> i32 {
    x as i32
}

/// Saturates an `i32` to the `i16` range.
///
/// Written on the two 16-bit halves (`x` fits an `i16` exactly when its high half is the
/// sign extension of its low half), so that a 16-bit CPU tests two words instead of
/// comparing 32-bit values.
#[inline]
pub fn sat16(x: i32) -> i16 {
    let low = x as i16;
    let high = (x >> 16) as i16;
    if high < 0 {
        if high == -1 && low < 0 { low } else { i16::MIN }
    } else if high == 0 && low >= 0 {
        low
    } else {
        i16::MAX
    }
}

/// `min(max(x, lo), hi)` on `i16` (total: `hi` wins when `lo > hi`, as in the spec language).
#[inline]
pub fn clamp16(x: i16, lo: i16, hi: i16) -> i16 {
    let raised = if x < lo { lo } else { x };
    if raised > hi { hi } else { raised }
}

/// `min(max(x, lo), hi)` on `i32` (total: `hi` wins when `lo > hi`).
#[inline]
pub fn clamp32(x: i32, lo: i32, hi: i32) -> i32 {
    let raised = if x < lo { lo } else { x };
    if raised > hi { hi } else { raised }
}

/// `min(max(x, lo), hi)` on `u16` raw codes (total: `hi` wins when `lo > hi`).
#[inline]
pub fn clamp_u16(x: u16, lo: u16, hi: u16) -> u16 {
    let raised = if x < lo { lo } else { x };
    if raised > hi { hi } else { raised }
}

/// `min(max(x, lo), hi)` on `u32` raw codes (total: `hi` wins when `lo > hi`).
#[inline]
pub fn clamp_u32(x: u32, lo: u32, hi: u32) -> u32 {
    let raised = if x < lo { lo } else { x };
    if raised > hi { hi } else { raised }
}

/// The smaller of two `i16` values.
#[inline]
pub fn min16(a: i16, b: i16) -> i16 {
    if a < b { a } else { b }
}

/// The larger of two `i16` values.
#[inline]
pub fn max16(a: i16, b: i16) -> i16 {
    if a > b { a } else { b }
}

/// The smaller of two `i32` values.
#[inline]
pub fn min32(a: i32, b: i32) -> i32 {
    if a < b { a } else { b }
}

/// The larger of two `i32` values.
#[inline]
pub fn max32(a: i32, b: i32) -> i32 {
    if a > b { a } else { b }
}

/// Saturating `a + b` on `i32` (the compiler proves it never saturates; the saturation
/// only makes a wrong proof fail safe instead of wrapping).
#[inline]
pub fn add32(a: i32, b: i32) -> i32 {
    a.saturating_add(b)
}

/// Saturating `a - b` on `i32`.
#[inline]
pub fn sub32(a: i32, b: i32) -> i32 {
    a.saturating_sub(b)
}

/// Saturating `-a` on `i16` (`-(-32768)` gives `32767`).
#[inline]
pub fn neg16(a: i16) -> i16 {
    a.saturating_neg()
}

/// Saturating `-a` on `i32`.
#[inline]
pub fn neg32(a: i32) -> i32 {
    a.saturating_neg()
}

/// Saturating `|a|` on `i16` (`|-32768|` gives `32767`).
#[inline]
pub fn abs16(a: i16) -> i16 {
    a.saturating_abs()
}

/// Saturating `|a|` on `i32`.
#[inline]
pub fn abs32(a: i32) -> i32 {
    a.saturating_abs()
}

/// Exact 16×16→32 product (one `EMULS` on the HCS12). Cannot overflow: the largest
/// magnitude is `(-32768)·(-32768) = 2^30`.
#[inline]
pub fn mul16(a: i16, b: i16) -> i32 {
    (a as i32) * (b as i32)
}

/// `a·b / 2^16` rounded to nearest (ties towards `+inf`): a 16-bit value times a 32-bit
/// constant from two 16×16 products (`EMULS` for the high half, `EMUL` for the low), so a
/// gain keeps 31 significant bits without a 64-bit product. `b = bh·2^16 + bl` with `bh`
/// signed and `bl` in `0..2^16`; `a·bh` is a multiple of 2^16 of the result, so rounding
/// `a·bl / 2^16` rounds the whole. The result, `a·bh + floor((a·bl + 2^15) / 2^16)`, fits an
/// `i32`: `|a·bh| ≤ 2^30` and the rounded low part is at most 2^15 in magnitude.
///
/// Computed from the unsigned 16-bit patterns (`a = au - 2^16·[a<0]`, `bh = bhu -
/// 2^16·[b<0]`) in `u32` arithmetic modulo 2^32, which is exact because the true result
/// fits an `i32`: `a·bh = au·bhu - 2^16·(bhu·[a<0] + au·[b<0])` mod 2^32, and
/// `floor((a·bl + 2^15) / 2^16) = floor((au·bl + 2^15) / 2^16) - bl·[a<0]` (a multiple of
/// 2^16 leaves the floor). So the multiply helper of a 16-bit CPU gets zero high words,
/// and the rounded low part is a high half (`au·bl + 2^15 < 2^32`) with no sign extension.
#[inline]
pub fn mul16x32(a: i16, b: i32) -> i32 {
    let a_bits = a as u16 as u32;
    let high = (b >> 16) as u16 as u32;
    let low = b as u16 as u32;
    // Both products are below 2^32 - 2^17 + 2: the rounding offset cannot overflow.
    let rounded_low = (a_bits * low + 0x8000) >> 16;
    let result = (a_bits * high).wrapping_add(rounded_low);
    let result = if a < 0 {
        result.wrapping_sub(high << 16).wrapping_sub(low)
    } else {
        result
    };
    let result = if b < 0 {
        result.wrapping_sub(a_bits << 16)
    } else {
        result
    };
    result as i32
}

/// `x / 2^k` rounded to nearest (ties towards `+inf`): requantizes to `k` fewer fraction
/// bits with an error of at most half an LSB of the result. `k = 0` is the identity and
/// `k >= 32` gives 0 (the exact quotient is then in `[-1/2, 1/2)`). Cannot overflow: the
/// rounding bit is added to `x >> k`, which is at most `2^(31-k) - 1`.
#[inline]
pub fn shr_round32(x: i32, k: u32) -> i32 {
    if k == 0 {
        x
    } else if k >= 32 {
        0
    } else {
        (x >> k) + ((x >> (k - 1)) & 1)
    }
}

/// [`shr_round32`] followed by [`sat16`]: requantizes an `i32` to an `i16` with `k` fewer
/// fraction bits.
///
/// For `16 <= k < 32`, `x >> k` is the high half shifted by `k - 16`, which always fits an
/// `i16`, and only the rounding bit can take it past `i16::MAX` (when `k = 16`): one
/// 16-bit shift and a saturating increment instead of a 32-bit shift and a saturation.
///
/// For `1 <= k <= 15`, `x >> k` fits an `i16` exactly when the high half of `x` is in
/// `[-2^(k-1), 2^(k-1))` (`2^(15+k)` is a multiple of 2^16), so the saturation tests the
/// high half and only the low half of the shift is computed.
#[inline]
pub fn shr_round_sat16(x: i32, k: u32) -> i16 {
    if (1..=15).contains(&k) {
        let high = (x >> 16) as i16;
        let bound = 1i16 << (k - 1);
        if high >= bound {
            i16::MAX
        } else if high < -bound {
            i16::MIN
        } else {
            let quotient = (x >> k) as i16;
            if (x >> (k - 1)) & 1 != 0 && quotient != i16::MAX {
                quotient + 1
            } else {
                quotient
            }
        }
    } else if (16..32).contains(&k) {
        let quotient = ((x >> 16) as i16) >> (k - 16);
        if (x >> (k - 1)) & 1 != 0 && quotient != i16::MAX {
            quotient + 1
        } else {
            quotient
        }
    } else {
        sat16(shr_round32(x, k))
    }
}

/// `x · 2^k`, saturating to the `i32` range (exact whenever it does not saturate).
#[inline]
pub fn shl_sat32(x: i32, k: u32) -> i32 {
    if x == 0 || k == 0 {
        x
    } else if k >= 31 {
        if x > 0 { i32::MAX } else { i32::MIN }
    } else if x > (i32::MAX >> k) {
        i32::MAX
    } else if x < (i32::MIN >> k) {
        i32::MIN
    } else {
        // In range: |x| · 2^k fits, checked just above.
        x << k
    }
}

/// [`shl_sat32`] followed by [`sat16`]: requantizes an `i32` to an `i16` with `k` more
/// fraction bits.
#[inline]
pub fn shl_sat16(x: i32, k: u32) -> i16 {
    sat16(shl_sat32(x, k))
}

/// `n / d` rounded to nearest (ties away from zero) and saturated to `i16` (one `EDIVS`
/// on the HCS12). A zero divisor, which the compiler proves impossible, gives the
/// saturated value of the numerator's sign instead of a panic.
///
/// Computed on magnitudes with one unsigned division and no remainder: if the high half of
/// `|n|` is at least `|d|` the quotient is at least 2^16 and saturates; otherwise
/// `round(|n| / |d|) = floor((|n| + floor(|d|/2)) / |d|)` (for an even `|d|` this is
/// `floor(|n|/|d| + 1/2)`; for an odd one a tie cannot occur and the added `1/(2|d|)`
/// cannot cross an integer). The dividend is then below `2^31 + 2^14` and the divisor below
/// 2^16, a 32/16 division with a 16-bit quotient (at most 2^16) on a 16-bit CPU.
#[inline]
pub fn div32_16(n: i32, d: i16) -> i16 {
    if d == 0 {
        return if n < 0 { i16::MIN } else { i16::MAX };
    }
    let negative = (n < 0) != (d < 0);
    let saturated = if negative { i16::MIN } else { i16::MAX };
    let num = n.unsigned_abs();
    let den = d.unsigned_abs();
    if (num >> 16) as u16 >= den {
        return saturated;
    }
    // num < den * 2^16 <= 2^31 and den / 2 <= 2^14: the sum cannot overflow.
    let Some(magnitude) = (num + (den >> 1) as u32).checked_div(den as u32) else {
        return saturated;
    };
    if negative {
        if magnitude >= 0x8000 {
            i16::MIN
        } else {
            0i16 - magnitude as i16
        }
    } else if magnitude >= 0x7FFF {
        i16::MAX
    } else {
        magnitude as i16
    }
}

/// Linear interpolation in a table of equally spaced entries: `offset` is the distance from
/// the first entry in raw argument units, `shift` the log2 of the spacing (at most 15).
/// Offsets below zero use the first entry, offsets past the end the last entry. The result
/// lies between two adjacent entries; its rounding error is at most half an LSB.
#[inline]
pub fn interpolate(table: &[i16], offset: i32, shift: u32) -> i32 {
    let shift = if shift > 15 { 15 } else { shift };
    let offset = if offset < 0 { 0 } else { offset };
    let index = offset >> shift;
    let fraction = offset & ((1 << shift) - 1);
    let first = match table.first() {
        Some(first) => *first as i32,
        None => return 0,
    };
    let last = match table.last() {
        Some(last) => *last as i32,
        None => first,
    };
    let Some(y0) = table.get(index as usize) else {
        return last;
    };
    let y0 = *y0 as i32;
    let y1 = match table.get(index.saturating_add(1) as usize) {
        Some(y1) => *y1 as i32,
        None => y0,
    };
    // |y1 - y0| <= 65535 and fraction < 2^15, so the product is below 2^31.
    y0 + shr_round32((y1 - y0) * fraction, shift)
}

/// Table lookup of a function of an `i16` argument: `x0` is the raw argument of the first
/// entry and `shift` the log2 of the entry spacing in raw argument units. Arguments
/// outside the table's domain use the nearest end.
#[inline]
pub fn lookup(table: &[i16], x: i16, x0: i16, shift: u32) -> i16 {
    // The difference of two i16 values fits an i32.
    sat16(interpolate(table, (x as i32) - (x0 as i32), shift))
}

/// Four-quadrant arctangent of `(y, x)`, both in the same fixed-point format.
///
/// Octant reduction: `r = min(|y|, |x|) / max(|y|, |x|)` as a Q0.15 ratio in `[0, 1]`
/// (rounded to nearest; one 32/16 `EDIV`), `atan(r)` by interpolation in `table`, which
/// holds `atan` on `[0, 1]` at spacing `2^shift / 2^15` in the fraction format of `pi` and
/// `half_pi`; then `pi/2 - t` if `|y| > |x|`, `pi - t` if `x < 0`, and `-t` if `y < 0`.
/// The result is in `[-pi, pi]` with `atan2(0, x < 0) = pi` and `atan2(0, 0) = 0`, as the
/// spec language defines it.
#[inline]
pub fn atan2(y: i16, x: i16, table: &[i16], shift: u32, half_pi: i32, pi: i32) -> i32 {
    let abs_y = (y as i32).unsigned_abs();
    let abs_x = (x as i32).unsigned_abs();
    let (small, large) = if abs_y > abs_x {
        (abs_x, abs_y)
    } else {
        (abs_y, abs_x)
    };
    // small <= large <= 32768: the shifted numerator is at most 2^30 and the ratio at
    // most 2^15.
    // A zero `large` means y = x = 0, whose angle is 0.
    let ratio = ((small << 15) + large / 2).checked_div(large).unwrap_or(0);
    let mut angle = interpolate(table, ratio as i32, shift);
    if abs_y > abs_x {
        angle = half_pi.saturating_sub(angle);
    }
    if x < 0 {
        angle = pi.saturating_sub(angle);
    }
    if y < 0 {
        angle = angle.saturating_neg();
    }
    angle
}

// The operations below are what the emitter uses where the range analysis proved that the
// exact result fits its type, so that the saturating forms above would return the same
// value; they are cheaper on a 16-bit CPU. Wrapping arithmetic keeps them free of panics
// even if that proof were wrong (and the bit-exactness test against the interpreter, which
// runs the saturating forms, would then fail).

/// `a + b` where the compiler proved it fits `i32` (two's-complement wrap otherwise).
#[inline]
pub fn add32_exact(a: i32, b: i32) -> i32 {
    a.wrapping_add(b)
}

/// `a − b` where the compiler proved it fits `i32` (two's-complement wrap otherwise).
#[inline]
pub fn sub32_exact(a: i32, b: i32) -> i32 {
    a.wrapping_sub(b)
}

/// `−a` where the compiler proved it fits `i32` (`a ≠ i32::MIN`).
#[inline]
pub fn neg32_exact(a: i32) -> i32 {
    a.wrapping_neg()
}

/// `x · 2^k` where the compiler proved it fits `i32` (`k < 32`).
#[inline]
pub fn shl32(x: i32, k: u32) -> i32 {
    x.wrapping_shl(k)
}

/// `x` as `i16` where the compiler proved it fits (the low half otherwise).
#[inline]
pub fn narrow16(x: i32) -> i16 {
    x as i16
}

/// [`shr_round32`] to `i16` where the compiler proved the result fits.
#[inline]
pub fn shr_round16(x: i32, k: u32) -> i16 {
    shr_round32(x, k) as i16
}
