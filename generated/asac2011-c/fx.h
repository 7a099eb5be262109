/**
 * @file fx.h
 * @brief Fixed-point runtime support for the generated C firmware modules.
 *
 * The C twin of `codegen/runtime/fx.rs`: one `static inline` function per Rust helper,
 * named `fx_<helper>`, with the same arguments and the same result for every input (the
 * codegen tests check them against each other bit for bit, exhaustively over 16-bit
 * domains and on 10^6 random 32-bit cases each). The generated modules call these
 * functions and nothing else for their arithmetic.
 *
 * What this file assumes of the compiler: C99 and <stdint.h> with the exact-width types
 * int16_t, int32_t, uint16_t and uint32_t (which C99 defines as two's complement without
 * padding). Nothing else: the results do not depend on the width of `int` (16 or 32
 * bits), on how `>>` treats a negative value, or on how a value that does not fit is
 * narrowed to a signed type, because
 * - every operand is converted to its exact width before an operation, so no product or
 *   sum is computed in an `int` that is too narrow;
 * - shifts, masks and wrapping arithmetic are done on unsigned types, and unsigned words
 *   become signed ones only through fx_i32_of_bits and fx_i16_of_bits, which are defined
 *   for every input;
 * - no signed operation can overflow: each says why its operands are bounded, or tests
 *   them first (the saturating forms).
 * No floats, no 64-bit types, no heap, no recursion, no loops, no mutable globals.
 * Rounding is round-half-up (towards +inf) for shifts and round-half-away-from-zero for
 * division, as in fx.rs.
 */
#ifndef TWSBR_FX_H
#define TWSBR_FX_H

#include <stdbool.h>
#include <stdint.h>

#if !defined(__STDC_VERSION__) || (__STDC_VERSION__ < 199901L)
#error "fx.h needs a C99 compiler (the generated firmware uses <stdint.h> and inline functions)"
#endif
#if !defined(INT16_MAX) || !defined(INT32_MAX) || !defined(UINT16_MAX) || !defined(UINT32_MAX)
#error "fx.h needs the exact-width types int16_t, int32_t, uint16_t and uint32_t of <stdint.h>"
#endif

/** The smallest `int32_t`, written so that its essential type is that of `int32_t` on every `int` width. */
#define FX_INT32_MIN ((int32_t)-2147483647 - (int32_t)1)

/** The two's-complement reading of a 32-bit pattern: `b` when it is below 2^31, else `b - 2^32` (Rust's `b as i32`). Defined for every input: `~b` is then below 2^31. */
static inline int32_t fx_i32_of_bits(uint32_t b)
{
    int32_t result;
    if (b <= 0x7FFFFFFFu) {
        result = (int32_t)b;
    } else {
        const uint32_t complement = ~b;
        result = -(int32_t)complement - 1;
    }
    return result;
}

/** The two's-complement reading of a 16-bit pattern: `b` when it is below 2^15, else `b - 2^16` (Rust's `b as i16`). Defined for every input. */
static inline int16_t fx_i16_of_bits(uint16_t b)
{
    int16_t result;
    if (b <= 0x7FFFu) {
        result = (int16_t)b;
    } else {
        const uint16_t complement = (uint16_t)(0xFFFFu - b);
        const int16_t magnitude = (int16_t)complement;
        result = (int16_t)(-magnitude - 1);
    }
    return result;
}

/** floor(x / 2^k) for `k` in 0..=31 (an arithmetic right shift, written so that it does not depend on how `>>` treats a negative value): for a negative `x`, floor(x / 2^k) = -1 - floor((-1 - x) / 2^k), and -1 - x is not negative. */
static inline int32_t fx_asr32(int32_t x, uint32_t k)
{
    int32_t result;
    if (x >= 0) {
        const uint32_t bits = (uint32_t)x;
        const uint32_t shifted = bits >> k;
        result = (int32_t)shifted;
    } else {
        const int32_t flipped = -1 - x;
        const uint32_t bits = (uint32_t)flipped;
        const uint32_t shifted = bits >> k;
        result = -1 - (int32_t)shifted;
    }
    return result;
}

/** Saturates an `int32_t` to the `int16_t` range. */
static inline int16_t fx_sat16(int32_t x)
{
    int16_t result;
    if (x > (int32_t)INT16_MAX) {
        result = INT16_MAX;
    } else if (x < (int32_t)INT16_MIN) {
        result = INT16_MIN;
    } else {
        result = (int16_t)x;
    }
    return result;
}

/** min(max(x, lo), hi) on `int16_t` (total: `hi` wins when lo > hi, as in the spec language). */
static inline int16_t fx_clamp16(int16_t x, int16_t lo, int16_t hi)
{
    const int16_t raised = (x < lo) ? lo : x;
    return (raised > hi) ? hi : raised;
}

/** min(max(x, lo), hi) on `int32_t` (total: `hi` wins when lo > hi). */
static inline int32_t fx_clamp32(int32_t x, int32_t lo, int32_t hi)
{
    const int32_t raised = (x < lo) ? lo : x;
    return (raised > hi) ? hi : raised;
}

/** min(max(x, lo), hi) on `uint16_t` raw codes (total: `hi` wins when lo > hi). */
static inline uint16_t fx_clamp_u16(uint16_t x, uint16_t lo, uint16_t hi)
{
    const uint16_t raised = (x < lo) ? lo : x;
    return (raised > hi) ? hi : raised;
}

/** min(max(x, lo), hi) on `uint32_t` raw codes (total: `hi` wins when lo > hi). */
static inline uint32_t fx_clamp_u32(uint32_t x, uint32_t lo, uint32_t hi)
{
    const uint32_t raised = (x < lo) ? lo : x;
    return (raised > hi) ? hi : raised;
}

/** The smaller of two `int16_t` values. */
static inline int16_t fx_min16(int16_t a, int16_t b)
{
    return (a < b) ? a : b;
}

/** The larger of two `int16_t` values. */
static inline int16_t fx_max16(int16_t a, int16_t b)
{
    return (a > b) ? a : b;
}

/** The smaller of two `int32_t` values. */
static inline int32_t fx_min32(int32_t a, int32_t b)
{
    return (a < b) ? a : b;
}

/** The larger of two `int32_t` values. */
static inline int32_t fx_max32(int32_t a, int32_t b)
{
    return (a > b) ? a : b;
}

/** Saturating a + b on `int32_t` (the compiler proves it never saturates; the saturation only makes a wrong proof fail safe). The tests keep the signed sum from overflowing. */
static inline int32_t fx_add32(int32_t a, int32_t b)
{
    int32_t result;
    if ((b > 0) && (a > (INT32_MAX - b))) {
        result = INT32_MAX;
    } else if ((b < 0) && (a < (FX_INT32_MIN - b))) {
        result = FX_INT32_MIN;
    } else {
        result = a + b;
    }
    return result;
}

/** Saturating a - b on `int32_t`. */
static inline int32_t fx_sub32(int32_t a, int32_t b)
{
    int32_t result;
    if ((b < 0) && (a > (INT32_MAX + b))) {
        result = INT32_MAX;
    } else if ((b > 0) && (a < (FX_INT32_MIN + b))) {
        result = FX_INT32_MIN;
    } else {
        result = a - b;
    }
    return result;
}

/** Saturating -a on `int16_t` (-(-32768) gives 32767). */
static inline int16_t fx_neg16(int16_t a)
{
    return (a == INT16_MIN) ? INT16_MAX : (int16_t)(-a);
}

/** Saturating -a on `int32_t`. */
static inline int32_t fx_neg32(int32_t a)
{
    return (a == FX_INT32_MIN) ? INT32_MAX : -a;
}

/** Saturating |a| on `int16_t` (|-32768| gives 32767). */
static inline int16_t fx_abs16(int16_t a)
{
    return (a < 0) ? fx_neg16(a) : a;
}

/** Saturating |a| on `int32_t`. */
static inline int32_t fx_abs32(int32_t a)
{
    return (a < 0) ? fx_neg32(a) : a;
}

/** Exact 16x16->32 product (one EMULS on the HCS12): both operands are widened before the multiply, so a 16-bit `int` cannot lose the high half. The largest magnitude is 2^30. */
static inline int32_t fx_mul16(int16_t a, int16_t b)
{
    return (int32_t)a * (int32_t)b;
}

/** a*b / 2^16 rounded to nearest (ties towards +inf) for a 16-bit value and a 32-bit constant, from two 16x16 products of the unsigned 16-bit patterns in `uint32_t` arithmetic modulo 2^32, exactly as fx.rs computes it (see `mul16x32` there for why the result is exact). */
static inline int32_t fx_mul16x32(int16_t a, int32_t b)
{
    const uint16_t a_pattern = (uint16_t)a;
    const uint32_t a_bits = (uint32_t)a_pattern;
    const uint32_t b_bits = (uint32_t)b;
    const uint32_t high = b_bits >> 16;
    const uint32_t low = b_bits & 0xFFFFu;
    /* Both products are below 2^32 - 2^17 + 2: the rounding offset cannot wrap. */
    const uint32_t rounded_low = ((a_bits * low) + 0x8000u) >> 16;
    uint32_t result = (a_bits * high) + rounded_low;
    if (a < 0) {
        result = (result - (high << 16)) - low;
    }
    if (b < 0) {
        result = result - (a_bits << 16);
    }
    return fx_i32_of_bits(result);
}

/** x / 2^k rounded to nearest (ties towards +inf): k = 0 is the identity and k >= 32 gives 0. Cannot overflow: the rounding bit is added to floor(x / 2^k), at most 2^(31-k) - 1. */
static inline int32_t fx_shr_round32(int32_t x, uint32_t k)
{
    int32_t result;
    if (k == 0u) {
        result = x;
    } else if (k >= 32u) {
        result = 0;
    } else {
        const uint32_t bits = (uint32_t)x;
        const uint32_t rounding = (bits >> (k - 1u)) & 1u;
        result = fx_asr32(x, k) + (int32_t)rounding;
    }
    return result;
}

/** fx_shr_round32 followed by fx_sat16: requantizes an `int32_t` to an `int16_t` with `k` fewer fraction bits. */
static inline int16_t fx_shr_round_sat16(int32_t x, uint32_t k)
{
    return fx_sat16(fx_shr_round32(x, k));
}

/** x * 2^k, saturating to the `int32_t` range (exact whenever it does not saturate). The in-range shift is done on the unsigned pattern, so a negative `x` is never shifted. */
static inline int32_t fx_shl_sat32(int32_t x, uint32_t k)
{
    int32_t result;
    if ((x == 0) || (k == 0u)) {
        result = x;
    } else if (k >= 31u) {
        result = (x > 0) ? INT32_MAX : FX_INT32_MIN;
    } else {
        const uint32_t limit_bits = 0x7FFFFFFFu >> k;
        const int32_t limit = (int32_t)limit_bits;
        if (x > limit) {
            result = INT32_MAX;
        } else if (x < (-limit - 1)) {
            result = FX_INT32_MIN;
        } else {
            const uint32_t bits = (uint32_t)x;
            result = fx_i32_of_bits(bits << k);
        }
    }
    return result;
}

/** fx_shl_sat32 followed by fx_sat16: requantizes an `int32_t` to an `int16_t` with `k` more fraction bits. */
static inline int16_t fx_shl_sat16(int32_t x, uint32_t k)
{
    return fx_sat16(fx_shl_sat32(x, k));
}

/** n / d rounded to nearest (ties away from zero) and saturated to `int16_t` (one EDIVS on the HCS12). A zero divisor, which the compiler proves impossible, gives the saturated value of the numerator's sign. Computed on magnitudes with one unsigned division, as in fx.rs. */
static inline int16_t fx_div32_16(int32_t n, int16_t d)
{
    int16_t result;
    if (d == 0) {
        result = (n < 0) ? INT16_MIN : INT16_MAX;
    } else {
        const bool negative = (n < 0) != (d < 0);
        const int16_t saturated = negative ? INT16_MIN : INT16_MAX;
        uint32_t num = (uint32_t)n;
        int32_t d_wide = (int32_t)d;
        if (n < 0) {
            num = 0u - num;
        }
        if (d_wide < 0) {
            d_wide = -d_wide;
        }
        {
            const uint32_t den = (uint32_t)d_wide;
            if ((num >> 16) >= den) {
                result = saturated;
            } else {
                /* num < den * 2^16 <= 2^31 and den / 2 <= 2^14: the sum cannot wrap. */
                const uint32_t magnitude = (num + (den >> 1)) / den;
                if (negative) {
                    if (magnitude >= 0x8000u) {
                        result = INT16_MIN;
                    } else {
                        const int16_t positive = (int16_t)magnitude;
                        result = (int16_t)(-positive);
                    }
                } else if (magnitude >= 0x7FFFu) {
                    result = INT16_MAX;
                } else {
                    result = (int16_t)magnitude;
                }
            }
        }
    }
    return result;
}

/** Linear interpolation in a table of `length` equally spaced entries: `offset` is the distance from the first entry in raw argument units, `shift` the log2 of the spacing (at most 15). Offsets below zero use the first entry, offsets past the end the last entry; an empty table gives 0. */
static inline int32_t fx_interpolate(const int16_t table[], uint16_t length, int32_t offset, uint32_t shift)
{
    int32_t result;
    const uint32_t spacing_log2 = (shift > 15u) ? 15u : shift;
    const int32_t start = (offset < 0) ? 0 : offset;
    const uint32_t distance = (uint32_t)start;
    const uint32_t index = distance >> spacing_log2;
    const uint32_t fraction = distance & (((uint32_t)1u << spacing_log2) - 1u);
    if (length == 0u) {
        result = 0;
    } else if (index >= (uint32_t)length) {
        result = (int32_t)table[length - 1u];
    } else {
        const int32_t y0 = (int32_t)table[index];
        const int32_t y1 = ((index + 1u) < (uint32_t)length) ? (int32_t)table[index + 1u] : y0;
        /* |y1 - y0| <= 65535 and fraction < 2^15, so the product is below 2^31. */
        const int32_t slope_part = (y1 - y0) * (int32_t)fraction;
        result = y0 + fx_shr_round32(slope_part, spacing_log2);
    }
    return result;
}

/** Table lookup of a function of an `int16_t` argument: `x0` is the raw argument of the first entry and `shift` the log2 of the entry spacing in raw argument units. Arguments outside the table's domain use the nearest end. */
static inline int16_t fx_lookup(const int16_t table[], uint16_t length, int16_t x, int16_t x0, uint32_t shift)
{
    /* The difference of two int16_t values fits an int32_t. */
    return fx_sat16(fx_interpolate(table, length, (int32_t)x - (int32_t)x0, shift));
}

/** Four-quadrant arctangent of (y, x), both in the same fixed-point format, by octant reduction and interpolation in `table` (atan on [0, 1]), exactly as fx.rs computes it. The result is in [-pi, pi] with atan2(0, x < 0) = pi and atan2(0, 0) = 0. */
static inline int32_t fx_atan2(int16_t y, int16_t x, const int16_t table[], uint16_t length, uint32_t shift, int32_t half_pi, int32_t pi)
{
    const int32_t y_wide = (int32_t)y;
    const int32_t x_wide = (int32_t)x;
    const int32_t magnitude_y = (y_wide < 0) ? -y_wide : y_wide;
    const int32_t magnitude_x = (x_wide < 0) ? -x_wide : x_wide;
    const uint32_t abs_y = (uint32_t)magnitude_y;
    const uint32_t abs_x = (uint32_t)magnitude_x;
    const uint32_t small = (abs_y > abs_x) ? abs_x : abs_y;
    const uint32_t large = (abs_y > abs_x) ? abs_y : abs_x;
    /* small <= large <= 32768: the shifted numerator is at most 2^30 and the ratio at most 2^15. A zero `large` means y = x = 0, whose angle is 0. */
    const uint32_t ratio = (large == 0u) ? 0u : (((small << 15) + (large / 2u)) / large);
    int32_t angle = fx_interpolate(table, length, (int32_t)ratio, shift);
    if (abs_y > abs_x) {
        angle = fx_sub32(half_pi, angle);
    }
    if (x < 0) {
        angle = fx_sub32(pi, angle);
    }
    if (y < 0) {
        angle = fx_neg32(angle);
    }
    return angle;
}

/* The operations below are what the emitter uses where the range analysis proved that the
 * exact result fits its type; they wrap (on the unsigned pattern) otherwise, like the Rust
 * runtime's wrapping forms, so they are defined for every input. */

/** a + b where the compiler proved it fits `int32_t` (two's-complement wrap otherwise). */
static inline int32_t fx_add32_exact(int32_t a, int32_t b)
{
    return fx_i32_of_bits((uint32_t)a + (uint32_t)b);
}

/** a - b where the compiler proved it fits `int32_t` (two's-complement wrap otherwise). */
static inline int32_t fx_sub32_exact(int32_t a, int32_t b)
{
    return fx_i32_of_bits((uint32_t)a - (uint32_t)b);
}

/** -a where the compiler proved it fits `int32_t` (a != FX_INT32_MIN; wraps otherwise). */
static inline int32_t fx_neg32_exact(int32_t a)
{
    return fx_i32_of_bits(0u - (uint32_t)a);
}

/** x * 2^k where the compiler proved it fits `int32_t` (Rust's wrapping_shl: the count is taken modulo 32). */
static inline int32_t fx_shl32(int32_t x, uint32_t k)
{
    const uint32_t bits = (uint32_t)x;
    return fx_i32_of_bits(bits << (k & 31u));
}

/** `x` as `int16_t` where the compiler proved it fits (the low half otherwise). */
static inline int16_t fx_narrow16(int32_t x)
{
    const uint32_t bits = (uint32_t)x;
    return fx_i16_of_bits((uint16_t)(bits & 0xFFFFu));
}

/** fx_shr_round32 to `int16_t` where the compiler proved the result fits (the low half otherwise). */
static inline int16_t fx_shr_round16(int32_t x, uint32_t k)
{
    return fx_narrow16(fx_shr_round32(x, k));
}

#endif /* TWSBR_FX_H */
