//! Deterministic test vectors for processor-in-the-loop runs, generated on both sides.
//!
//! A controller's vectors are the sequence [`Vectors::new`]`(seed, ranges)` yields. The
//! MSP430 firmware generates them on the target before every step (so the number of
//! vectors is not limited by the 64 KiB address space), and the host runner runs the same
//! code to compute the reference outputs. Both also fold the input words into a
//! [`Fletcher32`] checksum, so the runner can tell "the target generated other vectors"
//! from "the controller computed other outputs".
//!
//! The generator is a xorshift32 stream: shifts and xors only, no multiply, because on a
//! 16-bit CPU without a multiplier a hash per word would cost more than most controllers.
#![no_std]

/// Words per test vector (the widest controller input the harness supports).
pub const VEC_WORDS: usize = 8;
/// Default number of vectors per controller and run.
pub const DEFAULT_COUNT: usize = 10_000;
/// Default seed.
pub const DEFAULT_SEED: u32 = 0x2011_b0b0;

/// The range of one input word: the declared range `lo..=hi` that the module clamps to,
/// and the rails of the word's integer type (`i16`, or `u16` for ADC codes and counters),
/// which the vectors also hit. Values are the word's integer value (`u16` as 0..=65535).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Range {
    /// Smallest declared value.
    pub lo: i32,
    /// Largest declared value.
    pub hi: i32,
    /// Whether the word is a `u16` (rails 0 and 65535) rather than an `i16`.
    pub unsigned: bool,
}

impl Range {
    /// An `i16` word declared over `lo..=hi`.
    pub const fn i16(lo: i16, hi: i16) -> Range {
        Range {
            lo: lo as i32,
            hi: hi as i32,
            unsigned: false,
        }
    }
    /// A `u16` word declared over `lo..=hi` (ADC codes, encoder counters).
    pub const fn u16(lo: u16, hi: u16) -> Range {
        Range {
            lo: lo as i32,
            hi: hi as i32,
            unsigned: true,
        }
    }
    /// An `i16` word with no declared range narrower than the type.
    pub const FULL_I16: Range = Range::i16(i16::MIN, i16::MAX);

    /// The type's rails.
    const fn rails(self) -> (i32, i32) {
        if self.unsigned {
            (0, u16::MAX as i32)
        } else {
            (i16::MIN as i32, i16::MAX as i32)
        }
    }

    /// The corner values of the leading vectors: the declared ends and the rails.
    fn corner(self, digit: u32) -> i32 {
        let (rail_lo, rail_hi) = self.rails();
        match digit {
            0 => self.lo,
            1 => self.hi,
            2 => rail_lo,
            _ => rail_hi,
        }
    }

    /// Special values among the random vectors: the corners, just outside the declared
    /// range, and its midpoint.
    fn special(self, k: u32) -> i32 {
        let (rail_lo, rail_hi) = self.rails();
        match k {
            0..=3 => self.corner(k),
            4 => (self.lo - 1).max(rail_lo),
            5 => (self.hi + 1).min(rail_hi),
            _ => self.lo + (self.hi - self.lo) / 2,
        }
    }

    /// A value uniform in the declared range, from 16 random bits.
    fn uniform(self, bits16: u32) -> i32 {
        // span <= 2^16 and bits16 < 2^16, so the product fits in a u32.
        let span = (self.hi - self.lo + 1) as u32;
        self.lo + ((bits16 * span) >> 16) as i32
    }
}

/// Corner vectors come first: every combination of {declared lo, declared hi, rail lo,
/// rail hi} over the first `CORNER_WORDS` words (the others take random values), so
/// `4^min(n, CORNER_WORDS)` leading vectors.
pub const CORNER_WORDS: usize = 5;

/// The number of leading corner vectors for `n` input words.
pub const fn corner_count(n: usize) -> usize {
    let k = if n < CORNER_WORDS { n } else { CORNER_WORDS };
    1 << (2 * k)
}

/// The vectors of one controller, in order.
#[derive(Clone, Debug)]
pub struct Vectors<'a> {
    ranges: &'a [Range],
    index: u32,
    corners: u32,
    state: u32,
}

impl<'a> Vectors<'a> {
    /// The sequence for seed `seed` and inputs `ranges` (at most [`VEC_WORDS`]; the other
    /// words are 0). The leading [`corner_count`] vectors are the corners; after them each
    /// word is, with probability 1/8, one of seven special values (corners, just outside
    /// the declared range, midpoint), and otherwise uniform in the declared range.
    pub fn new(seed: u32, ranges: &'a [Range]) -> Vectors<'a> {
        let ranges = &ranges[..ranges.len().min(VEC_WORDS)];
        Vectors {
            ranges,
            index: 0,
            corners: corner_count(ranges.len()) as u32,
            // xorshift32 has the fixed point 0.
            state: if seed == 0 { 0x9e37_79b9 } else { seed },
        }
    }

    /// The next 32 random bits (Marsaglia's xorshift32, shifts 13, 17, 5).
    fn bits(&mut self) -> u32 {
        let mut x = self.state;
        x ^= x << 13;
        x ^= x >> 17;
        x ^= x << 5;
        self.state = x;
        x
    }

    /// The next vector.
    pub fn next_vector(&mut self) -> [i16; VEC_WORDS] {
        let mut v = [0i16; VEC_WORDS];
        let (index, corners, ranges) = (self.index, self.corners, self.ranges);
        for (j, (w, r)) in v.iter_mut().zip(ranges).enumerate() {
            let value = if index < corners && j < CORNER_WORDS {
                r.corner((index >> (2 * j)) & 3)
            } else {
                let h = self.bits();
                if h & 7 == 0 {
                    r.special(((h >> 3) & 0xff) % 7)
                } else {
                    r.uniform(h >> 16)
                }
            };
            // The i16 bit pattern of the word (a u16 value above i16::MAX wraps, as intended).
            *w = value as u16 as i16;
        }
        self.index = index.wrapping_add(1);
        v
    }
}

/// Fletcher-32 over 16-bit words (sums modulo 65535): detects any single changed word
/// and any swap of two words, with adds only.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Fletcher32 {
    a: u16,
    b: u16,
}

impl Fletcher32 {
    /// A checksum of nothing.
    pub const fn new() -> Fletcher32 {
        Fletcher32 { a: 0, b: 0 }
    }
    /// Folds one word in.
    pub fn push(&mut self, w: i16) {
        self.a = add_mod(self.a, w as u16);
        self.b = add_mod(self.b, self.a);
    }
    /// Folds words in.
    pub fn extend(&mut self, ws: &[i16]) {
        for &w in ws {
            self.push(w);
        }
    }
    /// The checksum as two words `[a, b]`.
    pub fn words(&self) -> [u16; 2] {
        [self.a, self.b]
    }
}

/// `(a + b) mod 65535` for `a, b < 65536`, with an end-around carry.
fn add_mod(a: u16, b: u16) -> u16 {
    let (s, carry) = a.overflowing_add(b);
    let s = s.wrapping_add(carry as u16);
    if s == u16::MAX { 0 } else { s }
}

#[cfg(test)]
extern crate std;

#[cfg(test)]
mod tests {
    use super::*;

    const R: [Range; 3] = [Range::i16(-100, 100), Range::u16(0, 1023), Range::FULL_I16];

    /// The first `n` vectors of seed `seed`.
    fn first(seed: u32, n: usize) -> std::vec::Vec<[i16; VEC_WORDS]> {
        let mut vs = Vectors::new(seed, &R);
        (0..n).map(|_| vs.next_vector()).collect()
    }

    #[test]
    fn deterministic_and_seed_dependent() {
        assert_eq!(first(1, 200), first(1, 200));
        assert_ne!(first(1, 200)[100..], first(2, 200)[100..]);
    }

    #[test]
    fn corners_come_first_and_cover_every_combination() {
        let n = corner_count(R.len());
        assert_eq!(n, 64);
        let vs = first(9, n);
        assert_eq!(vs[0][..3], [-100, 0, i16::MIN]);
        let mut seen = [[false; 4]; 3];
        for v in &vs {
            for j in 0..3 {
                let vals = [R[j].lo, R[j].hi, R[j].rails().0, R[j].rails().1];
                // Every corner value equal to the word counts (for a full-range word the
                // declared ends are the rails).
                for (k, &c) in vals.iter().enumerate() {
                    seen[j][k] |= c as u16 as i16 == v[j];
                }
            }
        }
        assert!(seen.iter().flatten().all(|&s| s));
    }

    #[test]
    fn random_words_stay_in_range_or_are_special() {
        let mut specials = 0;
        for v in &first(3, 20_000)[64..] {
            let x = v[0] as i32;
            let code = v[1] as u16 as i32;
            assert!(
                (-101..=101).contains(&x) || x == -32768 || x == 32767,
                "{x}"
            );
            if !(0..=1023).contains(&code) {
                assert!(code == 1024 || code == 65535, "{code}");
                specials += 1;
            }
        }
        assert!(
            specials > 100,
            "rails and range edges must be hit: {specials}"
        );
    }

    #[test]
    fn fletcher_detects_a_changed_word() {
        let mut a = Fletcher32::new();
        let mut b = Fletcher32::new();
        a.extend(&[1, 2, 3, -1]);
        b.extend(&[1, 2, 4, -1]);
        assert_ne!(a, b);
        let mut c = Fletcher32::new();
        c.extend(&[2, 1, 3, -1]);
        assert_ne!(a, c);
    }
}
