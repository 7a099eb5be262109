//! The minimal hand-written routine a pole-placement step is compared with: `u = -K x`
//! with four states in `i16`, the design's pole-placement gains `K` (the firmware
//! program's `K_THETA`, `K_THETA_DOT`, `K_X`, `K_X_DOT`) in `i16` with [`SHIFT`] fraction
//! bits, four multiply-accumulates into a saturating `i32`, a round-half-up shift back to
//! `i16` and a clamp to the actuator range. Written two ways (the generic `i32` multiply
//! and the 16x16->32 helper). Also [`Null`], the harness's own overhead.

use crate::{Controller, MAX_OUT, Range, Role, VEC_WORDS, image};

/// Four full-range `i16` inputs.
const FOUR_WORDS: &[Range] = &[Range::FULL_I16; 4];

/// The design's pole-placement gains `K`, real (zeros when the firmware has no pole
/// placement: the stand-ins are then not listed).
#[cfg(firmware_has_pole_placement)]
const K_REAL: [f32; 4] = {
    use crate::baseline::f32_programs::pole_placement as p;
    [p::K_THETA, p::K_THETA_DOT, p::K_X, p::K_X_DOT]
};
#[cfg(not(firmware_has_pole_placement))]
const K_REAL: [f32; 4] = [0.0; 4];

/// Fractional bits of the gains: the most (at least 1) that keep every `|K|` within `i16`.
pub const SHIFT: u32 = {
    let mut largest = 0.0_f32;
    let mut k = 0;
    while k < 4 {
        let magnitude = if K_REAL[k] < 0.0 {
            -K_REAL[k]
        } else {
            K_REAL[k]
        };
        if magnitude > largest {
            largest = magnitude;
        }
        k += 1;
    }
    let mut shift = 14;
    while shift > 1 && largest * (1u32 << shift) as f32 >= 32767.0 {
        shift -= 1;
    }
    shift
};

/// The gains `K` with [`SHIFT`] fraction bits (rounded to nearest).
pub const K_RAW: [i16; 4] = {
    let mut raw = [0i16; 4];
    let mut k = 0;
    while k < 4 {
        let scaled = K_REAL[k] * (1u32 << SHIFT) as f32;
        raw[k] = (if scaled >= 0.0 {
            scaled + 0.5
        } else {
            scaled - 0.5
        }) as i16;
        k += 1;
    }
    raw
};
/// Actuator limits (output units).
pub const U_MAX: i16 = 12000;
/// Actuator limits (output units).
pub const U_MIN: i16 = -12000;

/// No work at all: measures the harness overhead per step.
pub struct Null;

impl Controller for Null {
    const NAME: &'static str = "null";
    const INPUTS: &'static [Range] = &[Range::FULL_I16];
    const N_OUT: usize = 1;
    const ROLE: Role = Role::Harness;
    const IMAGES: u8 = image::ALL;
    fn new() -> Self {
        Null
    }
    fn step(&mut self, x: &[i16; VEC_WORDS], u: &mut [i16; MAX_OUT]) {
        u[0] = x[0];
    }
}

/// Round-half-up shift right by [`SHIFT`], then clamp to the actuator range.
#[inline(always)]
fn finish_i32(acc: i32) -> i16 {
    let r = acc.saturating_neg().saturating_add(1 << (SHIFT - 1)) >> SHIFT;
    r.clamp(U_MIN as i32, U_MAX as i32) as i16
}

/// Plain integer Rust, as generated code would write it: `(k as i32) * (x as i32)`.
/// LLVM lowers the widening multiply to a full 32x32 `__mspabi_mpyl` call.
pub struct FixedDot;

impl Controller for FixedDot {
    const NAME: &'static str = "fixed";
    const INPUTS: &'static [Range] = FOUR_WORDS;
    const N_OUT: usize = 1;
    const ROLE: Role = Role::Baseline;
    fn new() -> Self {
        FixedDot
    }
    fn step(&mut self, x: &[i16; VEC_WORDS], u: &mut [i16; MAX_OUT]) {
        let mut acc: i32 = 0;
        for i in 0..4 {
            acc = acc.saturating_add(K_RAW[i] as i32 * x[i] as i32);
        }
        u[0] = finish_i32(acc);
    }
}

/// 16x16 -> 32 signed multiply. On the MSP430 it calls the EABI helper
/// `__mspabi_mpysl` (provided by the firmware, software or hardware multiplier);
/// LLVM never emits that helper by itself. On the host it is the plain product.
#[inline(always)]
pub fn mul_wide(a: i16, b: i16) -> i32 {
    #[cfg(target_arch = "msp430")]
    {
        unsafe extern "C" {
            fn __mspabi_mpysl(a: i16, b: i16) -> i32;
        }
        // SAFETY: a pure function of its arguments, defined by the firmware.
        unsafe { __mspabi_mpysl(a, b) }
    }
    #[cfg(not(target_arch = "msp430"))]
    {
        a as i32 * b as i32
    }
}

/// Same as [`FixedDot`], but with an explicit 16x16 -> 32 multiply ([`mul_wide`]):
/// the lever a code generator can pull on a 16-bit target.
pub struct FixedDotWide;

impl Controller for FixedDotWide {
    const NAME: &'static str = "fixed_wide";
    const INPUTS: &'static [Range] = FOUR_WORDS;
    const N_OUT: usize = 1;
    const ROLE: Role = Role::Baseline;
    fn new() -> Self {
        FixedDotWide
    }
    fn step(&mut self, x: &[i16; VEC_WORDS], u: &mut [i16; MAX_OUT]) {
        let mut acc: i32 = 0;
        for i in 0..4 {
            acc = acc.saturating_add(mul_wide(K_RAW[i], x[i]));
        }
        u[0] = finish_i32(acc);
    }
}
