//! Deterministic test vectors for processor-in-the-loop runs.
//!
//! Vector `i` of seed `s` is a pure function of `(s, i)`: the firmware build script
//! links the vectors into `.rodata` and the host runner regenerates the same ones to
//! compute the reference outputs. Every vector has [`VEC_WORDS`] `i16` words; a
//! controller with fewer inputs reads the first ones.
#![no_std]

#[cfg(feature = "std")]
extern crate std;

/// Words per test vector (the widest controller input the harness supports).
pub const VEC_WORDS: usize = 8;
/// Default number of vectors per run.
pub const DEFAULT_COUNT: usize = 64;
/// Default seed.
pub const DEFAULT_SEED: u64 = 0x7715_b0b0_2011_0001;

/// The leading vectors are fixed corner cases (zero, extremes, mixed signs); after
/// them the vectors are pseudo-random with a random magnitude (random bits shifted
/// right by 0..=9), so both saturating and small-signal paths are exercised.
pub const N_CORNER: usize = 8;

/// SplitMix64 finaliser: a good 64-bit mix, cheap, with no state.
fn mix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Vector `index` of the set generated from `seed`.
pub fn vector(seed: u64, index: usize) -> [i16; VEC_WORDS] {
    let mut v = [0i16; VEC_WORDS];
    match index {
        0 => {}
        1 => v = [i16::MAX; VEC_WORDS],
        2 => v = [i16::MIN; VEC_WORDS],
        3 | 4 => {
            for (j, w) in v.iter_mut().enumerate() {
                let hi = (j % 2 == 0) == (index == 3);
                *w = if hi { i16::MAX } else { i16::MIN };
            }
        }
        5 => v = [1; VEC_WORDS],
        6 => v = [-1; VEC_WORDS],
        7 => {
            for (j, w) in v.iter_mut().enumerate() {
                *w = if j % 2 == 0 { 0x4000 } else { -0x4000 };
            }
        }
        _ => {
            let base = mix(seed ^ mix(index as u64));
            let shift = (base % 10) as u32;
            for (j, w) in v.iter_mut().enumerate() {
                let r = mix(base.wrapping_add(j as u64 + 1));
                *w = ((r as u16) as i16) >> shift;
            }
        }
    }
    v
}

/// Rust source for `static` arrays holding `count` vectors of `seed`, for the
/// firmware build script (`include!`d into the firmware, so the data lands in `.rodata`).
#[cfg(feature = "std")]
pub fn rust_source(seed: u64, count: usize) -> std::string::String {
    use core::fmt::Write;
    let mut s = std::string::String::new();
    writeln!(s, "/// Seed the vectors were generated from.").unwrap();
    writeln!(s, "#[allow(dead_code)]").unwrap();
    writeln!(s, "pub const SEED: u64 = {seed:#x};").unwrap();
    writeln!(s, "/// Number of vectors.").unwrap();
    writeln!(s, "pub const COUNT: usize = {count};").unwrap();
    writeln!(s, "/// The vectors (in .rodata).").unwrap();
    writeln!(s, "#[unsafe(no_mangle)]").unwrap();
    writeln!(
        s,
        "pub static PIL_VECTORS: [[i16; {VEC_WORDS}]; {count}] = ["
    )
    .unwrap();
    for i in 0..count {
        let v = vector(seed, i);
        write!(s, "    [").unwrap();
        for w in v {
            write!(s, "{w}, ").unwrap();
        }
        writeln!(s, "],").unwrap();
    }
    writeln!(s, "];").unwrap();
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn deterministic_and_seed_dependent() {
        assert_eq!(vector(1, 20), vector(1, 20));
        assert_ne!(vector(1, 20), vector(2, 20));
        assert_eq!(vector(1, 2), [i16::MIN; VEC_WORDS]);
    }
}
