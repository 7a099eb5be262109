//! The decay certificate re-checked with the gains rounded to fixed-point formats.
//!
//! Codegen chooses a format per gain and calls [`quantized_certificate`] with them, so the
//! firmware's gains, not the real-valued ones, are what the certificate covers.

use nalgebra::DMatrix;
use serde::Serialize;

use super::Certificate;
use super::decay::{DecayOptions, loop_certificate};
use crate::gains::DiscreteLoop;

/// A signed two's-complement fixed-point format: `bits` wide with `frac_bits` fraction bits
/// (value = integer · 2^−frac_bits).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub struct GainFormat {
    /// Total width: 16 or 32.
    pub bits: u32,
    /// Fraction bits; may be negative (coarser than 1) or exceed `bits`.
    pub frac_bits: i32,
}

impl GainFormat {
    /// The value nearest to `value` in this format, or why it does not fit.
    pub fn quantize(self, value: f64) -> Result<f64, String> {
        if !(self.bits == 16 || self.bits == 32) {
            return Err(format!("unsupported width {} (16 or 32)", self.bits));
        }
        if !value.is_finite() {
            return Err(format!("{value} is not finite"));
        }
        let scale = 2f64.powi(self.frac_bits);
        let code = (value * scale).round();
        let max = 2f64.powi(self.bits as i32 - 1) - 1.0;
        let min = -(max + 1.0);
        if code > max || code < min {
            return Err(format!(
                "{value} does not fit a signed {}-bit format with {} fraction bits (range [{}, {}])",
                self.bits,
                self.frac_bits,
                min / scale,
                max / scale
            ));
        }
        Ok(code / scale)
    }

    /// The format of `bits` width with the most fraction bits that still holds `value`.
    pub fn finest_for(value: f64, bits: u32) -> GainFormat {
        let magnitude = value.abs().max(f64::MIN_POSITIVE);
        // Integer bits needed for the magnitude, plus the sign bit.
        let integer_bits = (magnitude.log2().floor() as i32 + 1).max(0);
        let mut format = GainFormat {
            bits,
            frac_bits: bits as i32 - 1 - integer_bits,
        };
        // Rounding up can overflow by one code; step back once if it does.
        if format.quantize(value).is_err() {
            format.frac_bits -= 1;
        }
        format
    }
}

/// The decay certificate of `control_loop` with its gains rounded to `formats`.
///
/// Returns the certificate and the quantized gains it was computed with.
pub fn quantized_certificate(
    name: &str,
    control_loop: &DiscreteLoop,
    formats: &[GainFormat],
    options: &DecayOptions,
) -> (Certificate, Option<Vec<f64>>) {
    if formats.len() != control_loop.k.len() {
        return (
            Certificate::failed(
                name,
                format!(
                    "{} formats for {} gains",
                    formats.len(),
                    control_loop.k.len()
                ),
            ),
            None,
        );
    }
    let quantized: Result<Vec<f64>, String> = control_loop
        .k
        .iter()
        .zip(formats)
        .enumerate()
        .map(|(index, (gain, format))| {
            format
                .quantize(*gain)
                .map_err(|e| format!("gain K[{index}]: {e}"))
        })
        .collect();
    let quantized = match quantized {
        Ok(values) => values,
        Err(reason) => return (Certificate::failed(name, reason), None),
    };
    let gain = DMatrix::from_row_slice(1, quantized.len(), &quantized);
    let worst_rounding = control_loop
        .k
        .iter()
        .zip(&quantized)
        .map(|(real, fixed)| (real - fixed).abs())
        .fold(0.0, f64::max);
    let mut result = loop_certificate(name, &control_loop.with_gain(gain), options).certificate;
    let described: Vec<String> = formats
        .iter()
        .map(|f| format!("Q{}.{}", f.bits as i32 - 1 - f.frac_bits, f.frac_bits))
        .collect();
    result.detail = format!(
        "with the gains rounded to [{}] (largest rounding {worst_rounding:.3e}): {}",
        described.join(", "),
        result.detail
    );
    (result, Some(quantized))
}
