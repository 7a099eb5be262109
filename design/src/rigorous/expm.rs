//! Rigorous enclosures of the matrix exponential and of the zero-order-hold discretization.
//!
//! For an interval matrix `[X]`, [`expm_enclosure`] returns an interval matrix that contains
//! e^X for every real X in `[X]`: X is scaled by 2^−s so that ‖X/2^s‖∞ ≤ 1/2, the Taylor
//! polynomial of degree N is evaluated in outward-rounded interval arithmetic, the remainder
//! is added as a rigorous entrywise bound, and the result is squared s times.
//!
//! The remainder bound keeps the matrix's zero columns exact. With Y = X/2^s, |Y| ≤ Ym
//! entrywise and G = Ym/(N+2), β = ‖G‖∞ < 1:
//!
//! ```text
//! |Σ_{k>N} Y^k/k!| ≤ Σ_{j≥0} G^j·Z,   Z = Ym^{N+1}/(N+1)!
//!                  ≤ Z + β/(1−β)·colmax(Z)      (row sums of G^j are at most β^j)
//! ```
//!
//! where colmax(Z) is the largest entry of each column of Z, added to every row. A column of
//! X that is exactly zero (a state nothing depends on) gives a zero column of Z, so e^X keeps
//! the exact unit column that the structure implies; the conserved-quantity proofs rely on it.

use model_spec::interval::Interval;

use super::interval_matrix::{IntervalMatrix, add_exact_aware, is_exact_zero};

/// The scaled matrix's ∞-norm is brought to at most this before the Taylor series.
const SCALED_NORM: f64 = 0.5;

/// The Taylor degree grows until the remainder term Ym^{N+1}/(N+1)! has norm below this.
const REMAINDER_TARGET: f64 = 1.0 / (1u64 << 60) as f64;

/// Most squarings accepted (a norm of 2^64 would overflow long before).
const MAX_SQUARINGS: u32 = 64;

/// Most Taylor terms.
const MAX_DEGREE: u32 = 40;

/// Why an enclosure could not be computed.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum EnclosureError {
    /// The matrix is not square.
    #[error("{what}: expected a square matrix, got {rows}x{cols}")]
    NotSquare {
        /// Which matrix.
        what: &'static str,
        /// Its rows.
        rows: usize,
        /// Its columns.
        cols: usize,
    },
    /// Shapes that do not fit together.
    #[error("{what}: shapes do not match")]
    Shape {
        /// Which operation.
        what: &'static str,
    },
    /// An unbounded entry, or a norm too large to scale.
    #[error("{what}: the enclosure is unbounded or too large")]
    Unbounded {
        /// Which matrix.
        what: &'static str,
    },
    /// The sample time is not a positive finite number.
    #[error("the sample time must be finite and > 0, got {ts}")]
    SampleTime {
        /// The sample time given.
        ts: f64,
    },
}

/// Every entry divided by the point `divisor` (> 0), exact where the quotient of a point is
/// an f64 (checked with a fused multiply-add: quotient·divisor − entry = 0).
fn divide_by(matrix: &IntervalMatrix, divisor: f64) -> IntervalMatrix {
    IntervalMatrix::from_fn(matrix.nrows(), matrix.ncols(), |i, j| {
        let entry = matrix.get(i, j);
        if is_exact_zero(entry) || divisor == 1.0 {
            return entry;
        }
        if entry.lo == entry.hi {
            let quotient = entry.lo / divisor;
            if quotient.is_finite() && quotient.mul_add(divisor, -entry.lo) == 0.0 {
                return Interval::point(quotient);
            }
        }
        entry
            .div(Interval::point(divisor))
            .unwrap_or(Interval::ENTIRE)
    })
}

/// An enclosure of e^X for every X in `x`.
pub fn expm_enclosure(x: &IntervalMatrix) -> Result<IntervalMatrix, EnclosureError> {
    let n = x.nrows();
    if x.ncols() != n {
        return Err(EnclosureError::NotSquare {
            what: "expm",
            rows: n,
            cols: x.ncols(),
        });
    }
    if !x.is_finite() {
        return Err(EnclosureError::Unbounded { what: "expm" });
    }
    let norm = x.infinity_norm_upper();
    let mut squarings = 0u32;
    let mut scaled_norm = norm;
    while scaled_norm > SCALED_NORM {
        squarings += 1;
        if squarings > MAX_SQUARINGS {
            return Err(EnclosureError::Unbounded { what: "expm" });
        }
        // Halving is exact in binary floating point (no underflow at these magnitudes).
        scaled_norm = norm / 2f64.powi(squarings as i32);
    }
    let y = if squarings == 0 {
        x.clone()
    } else {
        x.scale(Interval::point(2f64.powi(-(squarings as i32))))
    };
    // The degree: the first N with scaled_norm^{N+1}/(N+1)! below the target (f64 is fine
    // here: N only has to be large enough, the bound below is rigorous for any N).
    let mut degree = 1u32;
    let mut estimate = scaled_norm * scaled_norm / 2.0;
    while estimate > REMAINDER_TARGET && degree < MAX_DEGREE {
        degree += 1;
        estimate *= scaled_norm / f64::from(degree + 1);
    }

    let shape_error = EnclosureError::Shape { what: "expm" };
    let mut sum = IntervalMatrix::identity(n);
    let mut term = IntervalMatrix::identity(n);
    for k in 1..=degree {
        term = divide_by(&term.mul(&y).ok_or(shape_error.clone())?, f64::from(k));
        sum = sum.add(&term).ok_or(shape_error.clone())?;
    }

    // Z = Ym^{N+1}/(N+1)!, rounded up.
    let magnitudes = y.magnitudes();
    let mut power = magnitudes.clone();
    let mut factorial = Interval::point(1.0);
    for k in 2..=degree + 1 {
        power = power.mul(&magnitudes).ok_or(shape_error.clone())?;
        factorial = factorial * Interval::point(f64::from(k));
    }
    let z = IntervalMatrix::from_fn(n, n, |i, j| {
        let entry = power.get(i, j);
        if entry.hi == 0.0 {
            Interval::point(0.0)
        } else {
            Interval::point(entry.div(factorial).map_or(f64::INFINITY, |q| q.hi))
        }
    });
    let beta = (Interval::point(magnitudes.infinity_norm_upper())
        .div(Interval::point(f64::from(degree + 2))))
    .map_or(f64::INFINITY, |q| q.hi);
    if beta.is_nan() || beta >= 1.0 {
        return Err(EnclosureError::Unbounded { what: "expm" });
    }
    let tail_factor = Interval::point(beta)
        .div(Interval::point(1.0) - Interval::point(beta))
        .map_or(f64::INFINITY, |q| q.hi);
    for j in 0..n {
        let column_max = (0..n).map(|i| z.get(i, j).hi).fold(0.0, f64::max);
        for i in 0..n {
            let bound = (Interval::point(z.get(i, j).hi)
                + Interval::point(tail_factor) * Interval::point(column_max))
            .hi;
            if column_max > 0.0 {
                sum.set(
                    i,
                    j,
                    add_exact_aware(sum.get(i, j), Interval::symmetric(bound)),
                );
            }
        }
    }

    for _ in 0..squarings {
        sum = sum.mul(&sum).ok_or(shape_error.clone())?;
    }
    if !sum.is_finite() {
        return Err(EnclosureError::Unbounded { what: "expm" });
    }
    Ok(sum)
}

/// Enclosures of Ad = e^{A·Ts} and Bd = ∫₀^Ts e^{A·s} ds · B for every A, B in the given
/// enclosures, from the exponential of the augmented matrix [[A, B], [0, 0]]·Ts.
pub fn zoh_enclosure(
    a: &IntervalMatrix,
    b: &IntervalMatrix,
    ts: f64,
) -> Result<(IntervalMatrix, IntervalMatrix), EnclosureError> {
    if !(ts.is_finite() && ts > 0.0) {
        return Err(EnclosureError::SampleTime { ts });
    }
    let n = a.nrows();
    if a.ncols() != n {
        return Err(EnclosureError::NotSquare {
            what: "zoh: A",
            rows: n,
            cols: a.ncols(),
        });
    }
    if b.nrows() != n {
        return Err(EnclosureError::Shape { what: "zoh: B" });
    }
    let m = b.ncols();
    let step = Interval::point(ts);
    let mut augmented = IntervalMatrix::zeros(n + m, n + m);
    augmented.set_block(0, 0, &a.scale(step));
    augmented.set_block(0, n, &b.scale(step));
    let exponential = expm_enclosure(&augmented)?;
    Ok((exponential.block(0, 0, n, n), exponential.block(0, n, n, m)))
}
