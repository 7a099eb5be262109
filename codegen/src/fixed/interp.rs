//! The bit-exact host interpreter of a [`LoweredProgram`].
//!
//! Each operation calls the runtime function ([`super::runtime`]) that the emitted code
//! calls for it, with the same argument types, so the interpreter and the firmware agree
//! bit for bit. Values are held as `i32`; `i16` values are always within `i16`.

use super::lower::{LoweredProgram, Op};
use super::runtime as fx;
use crate::program::{InputKind, Program};

fn as16(v: i32) -> i16 {
    fx::sat16(v)
}

fn as_u16(v: i32) -> u16 {
    if v < 0 {
        0
    } else if v > i32::from(u16::MAX) {
        u16::MAX
    } else {
        v as u16
    }
}

/// Runs one step; see [`super::CompiledModule::run`].
pub(crate) fn run(
    program: &Program,
    lowered: &LoweredProgram,
    states: &mut [i32],
    inputs: &[i32],
) -> Vec<i32> {
    let mut slots: Vec<i32> = Vec::with_capacity(lowered.values.len());
    for value in &lowered.values {
        let wide = value.format.bits == 32;
        let get = |v: usize| slots.get(v).copied().unwrap_or(0);
        let result = match value.op {
            Op::Input { index, lo, hi } => {
                let raw = inputs.get(index).copied().unwrap_or(0);
                let kind = program
                    .inputs
                    .get(index)
                    .map_or(InputKind::Quantity, |i| i.kind.clone());
                match kind {
                    InputKind::Quantity
                    | InputKind::RawCode {
                        bits: 16,
                        unsigned: false,
                    } => i32::from(fx::clamp16(as16(raw), lo as i16, hi as i16)),
                    InputKind::RawCode {
                        bits: 16,
                        unsigned: true,
                    } => i32::from(fx::clamp_u16(as_u16(raw), lo as u16, hi as u16)),
                    InputKind::RawCode {
                        unsigned: false, ..
                    } => fx::clamp32(raw, lo as i32, hi as i32),
                    InputKind::RawCode { unsigned: true, .. } => {
                        fx::i32_of_bits(fx::clamp_u32(raw as u32, lo as u32, hi as u32))
                    }
                }
            }
            Op::State { index, lo, hi } => {
                let raw = states.get(index).copied().unwrap_or(0);
                if wide {
                    fx::clamp32(raw, lo, hi)
                } else {
                    i32::from(fx::clamp16(as16(raw), lo as i16, hi as i16))
                }
            }
            Op::Const { raw } => raw,
            Op::Widen { a } | Op::Rescale { a } => get(a),
            Op::ShiftRight { a, bits } => {
                if wide {
                    fx::shr_round32(get(a), bits)
                } else if bits == 0 {
                    i32::from(fx::sat16(get(a)))
                } else {
                    i32::from(fx::shr_round_sat16(get(a), bits))
                }
            }
            Op::ShiftLeft { a, bits } => {
                if wide {
                    fx::shl_sat32(get(a), bits)
                } else {
                    i32::from(fx::shl_sat16(get(a), bits))
                }
            }
            Op::Add { a, b } => fx::add32(get(a), get(b)),
            Op::Sub { a, b } => fx::sub32(get(a), get(b)),
            Op::Neg { a } => {
                if wide {
                    fx::neg32(get(a))
                } else {
                    i32::from(fx::neg16(as16(get(a))))
                }
            }
            Op::Abs { a } => {
                if wide {
                    fx::abs32(get(a))
                } else {
                    i32::from(fx::abs16(as16(get(a))))
                }
            }
            Op::Mul { a, b } => fx::mul16(as16(get(a)), as16(get(b))),
            Op::MulWide { a, b } => fx::mul16x32(as16(get(a)), get(b)),
            Op::Div { n, d } => i32::from(fx::div32_16(get(n), as16(get(d)))),
            Op::Min { a, b } => {
                if wide {
                    fx::min32(get(a), get(b))
                } else {
                    i32::from(fx::min16(as16(get(a)), as16(get(b))))
                }
            }
            Op::Max { a, b } => {
                if wide {
                    fx::max32(get(a), get(b))
                } else {
                    i32::from(fx::max16(as16(get(a)), as16(get(b))))
                }
            }
            Op::Clamp { x, lo, hi } => {
                if wide {
                    fx::clamp32(get(x), get(lo), get(hi))
                } else {
                    i32::from(fx::clamp16(as16(get(x)), as16(get(lo)), as16(get(hi))))
                }
            }
            Op::Lookup { table, a } => match lowered.tables.get(table) {
                Some(table) => i32::from(table.lookup_raw(as16(get(a)))),
                None => 0,
            },
            Op::Atan2 {
                table,
                y,
                x,
                half_pi,
                pi,
            } => match lowered.tables.get(table) {
                Some(table) => fx::atan2(
                    as16(get(y)),
                    as16(get(x)),
                    &table.entries,
                    table.shift,
                    half_pi,
                    pi,
                ),
                None => 0,
            },
        };
        slots.push(result);
    }
    for (index, next) in lowered.next_states.iter().enumerate() {
        if let (Some(v), Some(slot)) = (next, states.get_mut(index)) {
            *slot = slots.get(*v).copied().unwrap_or(0);
        }
    }
    lowered
        .outputs
        .iter()
        .map(|&v| slots.get(v).copied().unwrap_or(0))
        .collect()
}
