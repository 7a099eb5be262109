//! Fixed-point formats: a word width, a signedness and a number of fraction bits.
//!
//! A [`Format`] says how a raw integer stands for a real number: `value = raw · 2^-frac`.
//! Written the idsp way, with the integer bits first: `Q2.13 (i16)` is `[-4, 4)` in steps of
//! `2^-13`, `Q0.15 (i16)` is `[-1, 1)` in steps of `2^-15`, `UQ16.0 (u16)` is the raw codes
//! `0..=65535`. The fraction bits may exceed the word (`Q-1.16 (i16)` is `[-0.5, 0.5)`) or
//! be negative (`Q20.-5 (i16)` counts in steps of 32).

use std::fmt;

use model_spec::interval::Interval;

/// The most fraction bits any format may have.
pub const MAX_FRAC: i32 = 60;
/// The fewest fraction bits any format may have.
pub const MIN_FRAC: i32 = -60;

/// A binary fixed-point format: `value = raw · 2^-frac`, raw in a `bits`-wide integer.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Format {
    /// Whether the raw integer is two's-complement signed.
    pub signed: bool,
    /// The raw integer's width: 16 or 32.
    pub bits: u32,
    /// Fraction bits: the raw integer is the value times `2^frac`.
    pub frac: i32,
}

/// Why no format of the requested kind holds a range.
#[derive(Clone, Copy, Debug, PartialEq, thiserror::Error)]
pub enum FormatError {
    /// The range is unbounded or has a NaN bound.
    #[error("range {range} is not finite")]
    NotFinite {
        /// The range.
        range: Interval,
    },
    /// Even the coarsest format of that width overflows.
    #[error("range {range} exceeds every {bits}-bit format")]
    TooWide {
        /// The range.
        range: Interval,
        /// The width asked for.
        bits: u32,
    },
    /// An unsigned format was asked for a range reaching below zero.
    #[error("range {range} reaches below zero, so no unsigned format holds it")]
    Negative {
        /// The range.
        range: Interval,
    },
    /// Only 16 and 32 bits are supported.
    #[error("unsupported width {bits} (16 or 32 only)")]
    Width {
        /// The width asked for.
        bits: u32,
    },
}

impl Format {
    /// A signed 16-bit format with `frac` fraction bits.
    pub const fn i16(frac: i32) -> Format {
        Format {
            signed: true,
            bits: 16,
            frac,
        }
    }

    /// A signed 32-bit format with `frac` fraction bits.
    pub const fn i32(frac: i32) -> Format {
        Format {
            signed: true,
            bits: 32,
            frac,
        }
    }

    /// The same width and signedness with other fraction bits.
    pub const fn with_frac(self, frac: i32) -> Format {
        Format { frac, ..self }
    }

    /// The smallest raw value.
    pub fn raw_min(self) -> i64 {
        if self.signed {
            -(1i64 << (self.bits - 1))
        } else {
            0
        }
    }

    /// The largest raw value.
    pub fn raw_max(self) -> i64 {
        if self.signed {
            (1i64 << (self.bits - 1)) - 1
        } else {
            (1i64 << self.bits) - 1
        }
    }

    /// The value of one raw step, `2^-frac`.
    pub fn lsb(self) -> f64 {
        pow2(-self.frac)
    }

    /// The smallest representable value.
    pub fn min_real(self) -> f64 {
        self.raw_min() as f64 * self.lsb()
    }

    /// The largest representable value.
    pub fn max_real(self) -> f64 {
        self.raw_max() as f64 * self.lsb()
    }

    /// `[min_real, max_real]`.
    pub fn real_range(self) -> Interval {
        Interval {
            lo: self.min_real(),
            hi: self.max_real(),
        }
    }

    /// Whether every value of `range` is representable without saturation.
    pub fn holds(self, range: Interval) -> bool {
        range.is_finite() && self.min_real() <= range.lo && range.hi <= self.max_real()
    }

    /// The Rust type of the raw integer: `"i16"`, `"i32"`, `"u16"` or `"u32"`.
    pub fn rust_type(self) -> &'static str {
        match (self.signed, self.bits) {
            (true, 16) => "i16",
            (true, _) => "i32",
            (false, 16) => "u16",
            (false, _) => "u32",
        }
    }

    /// The real value of a raw integer (exact: an integer times a power of two).
    pub fn to_real(self, raw: i64) -> f64 {
        raw as f64 * self.lsb()
    }

    /// The raw integer nearest to `value` (ties away from zero), saturated to the format.
    /// NaN gives 0.
    pub fn quantize(self, value: f64) -> i64 {
        let scaled = (value * pow2(self.frac)).round();
        if scaled.is_nan() {
            return 0;
        }
        let clamped = scaled.clamp(self.raw_min() as f64, self.raw_max() as f64);
        clamped as i64
    }

    /// The format of this width with the most fraction bits (at most [`MAX_FRAC`]) whose
    /// representable range holds `range`. The caller widens `range` by whatever error
    /// margin the value may carry; this is the only rounding-free, sound step.
    pub fn finest_for(range: Interval, bits: u32, signed: bool) -> Result<Format, FormatError> {
        if bits != 16 && bits != 32 {
            return Err(FormatError::Width { bits });
        }
        if !range.is_finite() {
            return Err(FormatError::NotFinite { range });
        }
        if !signed && range.lo < 0.0 {
            return Err(FormatError::Negative { range });
        }
        let mut frac = MAX_FRAC;
        loop {
            let format = Format { signed, bits, frac };
            if format.holds(range) {
                return Ok(format);
            }
            if frac == MIN_FRAC {
                return Err(FormatError::TooWide { range, bits });
            }
            frac -= 1;
        }
    }

    /// Integer bits in the `Qm.n` notation: `bits - frac`, less one for the sign.
    pub fn integer_bits(self) -> i32 {
        self.bits as i32 - self.frac - i32::from(self.signed)
    }

    /// A sentence in the idsp style: "Q2.13 (i16): [-4, 4) in steps of 2^-13".
    pub fn describe(self) -> String {
        let hi = (self.raw_max() + 1) as f64 * self.lsb();
        format!(
            "{self}: [{}, {}) in steps of 2^{}",
            short(self.min_real()),
            short(hi),
            -self.frac
        )
    }
}

impl fmt::Display for Format {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let prefix = if self.signed { "Q" } else { "UQ" };
        write!(
            f,
            "{prefix}{}.{} ({})",
            self.integer_bits(),
            self.frac,
            self.rust_type()
        )
    }
}

/// `2^e` for moderate exponents (exact).
pub(crate) fn pow2(e: i32) -> f64 {
    2f64.powi(e)
}

/// A compact, deterministic rendering of a number for documentation.
pub(crate) fn short(x: f64) -> String {
    if x == 0.0 {
        return "0".to_string();
    }
    let magnitude = x.abs();
    if x.fract() == 0.0 && magnitude < 1e9 {
        return format!("{x:.0}");
    }
    if (1e-3..1e6).contains(&magnitude) {
        let text = format!("{x:.6}");
        let text = text.trim_end_matches('0').trim_end_matches('.');
        text.to_string()
    } else {
        format!("{x:.4e}")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn range(lo: f64, hi: f64) -> Interval {
        Interval { lo, hi }
    }

    #[test]
    fn finest_formats() {
        let cases: &[(f64, f64, u32, bool, &str)] = &[
            (-0.6, 0.6, 16, true, "Q0.15 (i16)"),
            (-6.0, 6.0, 16, true, "Q3.12 (i16)"),
            (-2.0, 2.0, 16, true, "Q2.13 (i16)"),
            (-1.0, 0.99, 16, true, "Q0.15 (i16)"),
            (0.0, 4095.0, 16, false, "UQ12.4 (u16)"),
            (-0.3, 0.3, 16, true, "Q-1.16 (i16)"),
            (-1e6, 1e6, 16, true, "Q20.-5 (i16)"),
            (-10.86, 10.86, 32, true, "Q4.27 (i32)"),
        ];
        for &(lo, hi, bits, signed, expected) in cases {
            let format = Format::finest_for(range(lo, hi), bits, signed);
            assert_eq!(format.map(|f| f.to_string()), Ok(expected.to_string()));
        }
        assert_eq!(
            Format::i16(13).describe(),
            "Q2.13 (i16): [-4, 4) in steps of 2^-13"
        );
        assert!(Format::finest_for(range(-1e30, 1.0), 16, true).is_err());
        assert!(Format::finest_for(range(-1.0, 1.0), 16, false).is_err());
        assert!(Format::finest_for(Interval::ENTIRE, 32, true).is_err());
    }

    #[test]
    fn quantize_rounds_and_saturates() {
        let format = Format::i16(15);
        assert_eq!(format.quantize(0.6), 19661);
        assert_eq!(format.quantize(2.0), 32767);
        assert_eq!(format.quantize(-2.0), -32768);
        assert_eq!(format.quantize(f64::NAN), 0);
        assert_eq!(format.to_real(16384), 0.5);
    }
}
