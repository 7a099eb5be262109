//! Not a controller: integer arithmetic that makes LLVM call every integer EABI helper
//! the firmware defines (16/32/64-bit multiply, 16x16->32 multiply, 32-bit variable
//! shifts, 16- and 32-bit division and remainder), so that the bit-exact comparison
//! with the host checks the helpers (software and hardware-multiplier variants).

use crate::standin::mul_wide;
use crate::{Controller, MAX_OUT, Range, Role, VEC_WORDS};

/// See the module documentation.
pub struct AbiSelfTest;

#[inline(always)]
fn nz16(v: i16) -> i16 {
    if v == 0 { 1 } else { v }
}

#[inline(always)]
fn nz32(v: i32) -> i32 {
    if v == 0 { 1 } else { v }
}

#[inline(always)]
fn fold64(v: i64) -> i16 {
    (v ^ (v >> 16) ^ (v >> 32) ^ (v >> 48)) as i16
}

#[inline(always)]
fn fold32(v: i32) -> i16 {
    (v ^ (v >> 16)) as i16
}

impl Controller for AbiSelfTest {
    const NAME: &'static str = "abi_selftest";
    const INPUTS: &'static [Range] = &[Range::FULL_I16; 4];
    const N_OUT: usize = 8;
    const ROLE: Role = Role::Harness;
    fn new() -> Self {
        AbiSelfTest
    }
    fn step(&mut self, x: &[i16; VEC_WORDS], u: &mut [i16; MAX_OUT]) {
        // black_box keeps LLVM from seeing constant or related operands.
        let [a, b, c, d] = core::hint::black_box([x[0], x[1], x[2], x[3]]);
        // 16x16 -> 16 (__mspabi_mpyi)
        u[0] = a.wrapping_mul(b);
        // 32x32 -> 32 on full-width operands (__mspabi_mpyl)
        let wa = ((a as i32) << 16) | (b as u16 as i32);
        let wb = ((c as i32) << 16) | (d as u16 as i32);
        let m32 = core::hint::black_box(wa).wrapping_mul(core::hint::black_box(wb));
        u[1] = m32 as i16;
        u[2] = (m32 >> 16) as i16;
        // 64x64 -> 64 (__mspabi_mpyll) and 16x16 -> 32 (__mspabi_mpysl)
        let w = mul_wide(a, d);
        let p64 = (m32 as i64).wrapping_mul(((w as i64) << 17) ^ (wb as i64));
        u[3] = fold64(p64);
        // variable 32-bit shifts (__mspabi_sral, srll, slll)
        let sh = (m32 >> (d & 31)) ^ ((m32 as u32 >> (c & 31)) as i32) ^ (wa << (b & 31));
        u[4] = fold32(sh);
        // 16-bit division (__mspabi_divi, remi, divu, remu)
        let q = a.wrapping_div(nz16(b));
        let r = a.wrapping_rem(nz16(c));
        let qu = (a as u16) / (nz16(d) as u16);
        let ru = (b as u16) % (nz16(a) as u16);
        u[5] = q.wrapping_add(r.rotate_left(7));
        u[6] = (qu ^ ru.rotate_left(3)) as i16;
        // 32-bit division (__mspabi_divli, remli, divul, remul)
        let q32 = m32.wrapping_div(nz32(wb >> (a & 15)));
        let r32 = wa.wrapping_rem(nz32(w));
        let qu32 = (m32 as u32) / (nz32(wa >> 8) as u32);
        let ru32 = (wb as u32) % (nz32(w) as u32);
        u[7] = fold32(q32 ^ r32.rotate_left(5) ^ (qu32 as i32).rotate_left(11) ^ ru32 as i32);
    }
}
