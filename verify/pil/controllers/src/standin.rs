//! Stand-in controller: the shape of a pole-placement step, `u = -K x`, with four
//! states in `i16`, gains in Q3.12, an `i32` saturating accumulator, a round-half-up
//! shift back to `i16` and a clamp to the actuator range. The same law is written four
//! ways, to compare their cost on a 16-bit MCU.

use crate::{Controller, MAX_OUT, VEC_WORDS};

/// Fractional bits of the gains.
pub const SHIFT: u32 = 12;
/// Gains `K` in Q3.12 (1.25, -5.75, 0.4375, 7.5).
pub const K_Q12: [i16; 4] = [5120, -23552, 1792, 30720];
/// Actuator limits (output units).
pub const U_MAX: i16 = 12000;
/// Actuator limits (output units).
pub const U_MIN: i16 = -12000;

/// No work at all: measures the harness overhead per step.
pub struct Null;

impl Controller for Null {
    const NAME: &'static str = "null";
    const N_IN: usize = 1;
    const N_OUT: usize = 1;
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
    const N_IN: usize = 4;
    const N_OUT: usize = 1;
    fn new() -> Self {
        FixedDot
    }
    fn step(&mut self, x: &[i16; VEC_WORDS], u: &mut [i16; MAX_OUT]) {
        let mut acc: i32 = 0;
        for i in 0..4 {
            acc = acc.saturating_add(K_Q12[i] as i32 * x[i] as i32);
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
    const N_IN: usize = 4;
    const N_OUT: usize = 1;
    fn new() -> Self {
        FixedDotWide
    }
    fn step(&mut self, x: &[i16; VEC_WORDS], u: &mut [i16; MAX_OUT]) {
        let mut acc: i32 = 0;
        for i in 0..4 {
            acc = acc.saturating_add(mul_wide(K_Q12[i], x[i]));
        }
        u[0] = finish_i32(acc);
    }
}

/// Gains as f32.
const K_F32: [f32; 4] = [
    K_Q12[0] as f32 / 4096.0,
    K_Q12[1] as f32 / 4096.0,
    K_Q12[2] as f32 / 4096.0,
    K_Q12[3] as f32 / 4096.0,
];

/// The same law in f32 (software floating point on the MSP430): products and sum in
/// f32, then the same round-half-up (floor(v + 0.5)) and clamp. Differs from the
/// integer law only where f32's 24-bit mantissa rounds a product or a partial sum.
pub struct F32Dot;

impl Controller for F32Dot {
    const NAME: &'static str = "f32";
    const N_IN: usize = 4;
    const N_OUT: usize = 1;
    fn new() -> Self {
        F32Dot
    }
    fn step(&mut self, x: &[i16; VEC_WORDS], u: &mut [i16; MAX_OUT]) {
        let mut acc = 0.0f32;
        for i in 0..4 {
            acc += K_F32[i] * x[i] as f32;
        }
        let v = (-acc).clamp(U_MIN as f32, U_MAX as f32) + 0.5;
        // floor() is not in core: truncate, then correct negative non-integers.
        let t = v as i32;
        let f = if (t as f32) > v { t - 1 } else { t };
        u[0] = f as i16;
    }
}

/// The same law with the `fixed` crate: gains `I4F12`, states `I16F0`, widening
/// multiply to `I20F12`, saturating sum, round half up, clamp. Bit-exact with
/// [`FixedDot`] by construction.
pub struct FixedCrateDot;

mod fx {
    use fixed::types::{I4F12, I16F0, I20F12};

    pub const K: [I4F12; 4] = [
        I4F12::from_bits(super::K_Q12[0]),
        I4F12::from_bits(super::K_Q12[1]),
        I4F12::from_bits(super::K_Q12[2]),
        I4F12::from_bits(super::K_Q12[3]),
    ];
    pub const HALF: I20F12 = I20F12::from_bits(1 << 11);
    pub const LO: I20F12 = I20F12::from_bits((super::U_MIN as i32) << 12);
    pub const HI: I20F12 = I20F12::from_bits((super::U_MAX as i32) << 12);

    #[inline(always)]
    pub fn step(x: &[i16]) -> i16 {
        let mut acc = I20F12::ZERO;
        for i in 0..4 {
            acc = acc.saturating_add(K[i].wide_mul(I16F0::from_bits(x[i])));
        }
        let r = acc.saturating_neg().saturating_add(HALF).floor();
        r.clamp(LO, HI).to_num::<i16>()
    }
}

impl Controller for FixedCrateDot {
    const NAME: &'static str = "fixed_crate";
    const N_IN: usize = 4;
    const N_OUT: usize = 1;
    fn new() -> Self {
        FixedCrateDot
    }
    fn step(&mut self, x: &[i16; VEC_WORDS], u: &mut [i16; MAX_OUT]) {
        u[0] = fx::step(x);
    }
}
