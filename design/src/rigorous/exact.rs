//! Exact dyadic arithmetic (m·2^e with big-integer m) and the exact positive-definiteness
//! test: fraction-free (Bareiss) elimination on the integer matrix 2^E·S, whose leading
//! principal minors are all positive exactly when S ≻ 0 (Sylvester's criterion).
//!
//! Every f64 is a dyadic rational, so the enclosures' bounds, the rounded Lyapunov matrix and
//! the decay rate enter exactly; sums and products of dyadics stay dyadic, and no rounding
//! happens anywhere here.

use std::cmp::Ordering;

use num_bigint::BigInt;
use num_integer::Integer;
use num_traits::{One, Signed, ToPrimitive, Zero};

/// An exact dyadic rational `mantissa · 2^exponent`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Dyadic {
    mantissa: BigInt,
    exponent: i64,
}

impl Dyadic {
    /// Zero.
    pub fn zero() -> Dyadic {
        Dyadic {
            mantissa: BigInt::zero(),
            exponent: 0,
        }
    }

    /// `mantissa · 2^exponent`.
    pub fn new(mantissa: BigInt, exponent: i64) -> Dyadic {
        Dyadic { mantissa, exponent }
    }

    /// The exact value of a finite f64 (`None` for ∞ or NaN).
    pub fn from_f64(value: f64) -> Option<Dyadic> {
        if !value.is_finite() {
            return None;
        }
        if value == 0.0 {
            return Some(Dyadic::zero());
        }
        let bits = value.to_bits();
        let sign = if bits >> 63 == 1 { -1 } else { 1 };
        let biased = ((bits >> 52) & 0x7ff) as i64;
        let fraction = bits & ((1u64 << 52) - 1);
        let (mantissa, exponent) = if biased == 0 {
            (fraction, -1074)
        } else {
            (fraction | (1u64 << 52), biased - 1075)
        };
        Some(Dyadic::new(
            BigInt::from(sign) * BigInt::from(mantissa),
            exponent,
        ))
    }

    /// The mantissa and exponent, with the mantissa odd (or zero).
    pub fn normalized(&self) -> (BigInt, i64) {
        if self.mantissa.is_zero() {
            return (BigInt::zero(), 0);
        }
        let shift = self.mantissa.trailing_zeros().unwrap_or(0);
        (&self.mantissa >> shift, self.exponent + shift as i64)
    }

    /// The value as `p/q` text (q a power of two), the format of the certificate files.
    pub fn to_rational_string(&self) -> String {
        let (mantissa, exponent) = self.normalized();
        if exponent >= 0 {
            (mantissa << exponent as usize).to_string()
        } else {
            format!("{}/{}", mantissa, BigInt::one() << (-exponent) as usize)
        }
    }

    /// The nearest f64 (for reports; overflows to ±∞).
    pub fn to_f64(&self) -> f64 {
        let (mantissa, exponent) = self.normalized();
        let bits = mantissa.bits() as i64;
        // Keep 64 significant bits so that the conversion of the mantissa does not overflow.
        let drop = (bits - 64).max(0);
        let head = (&mantissa >> drop as usize).to_f64().unwrap_or(f64::NAN);
        ldexp(head, exponent + drop)
    }

    /// The sign: −1, 0 or 1.
    pub fn signum(&self) -> i32 {
        if self.mantissa.is_positive() {
            1
        } else if self.mantissa.is_negative() {
            -1
        } else {
            0
        }
    }

    /// Both operands' mantissas at their common (smaller) exponent.
    fn aligned(&self, other: &Dyadic) -> (BigInt, BigInt, i64) {
        let exponent = self.exponent.min(other.exponent);
        (
            &self.mantissa << (self.exponent - exponent) as usize,
            &other.mantissa << (other.exponent - exponent) as usize,
            exponent,
        )
    }

    /// `self + other`, exactly.
    pub fn add(&self, other: &Dyadic) -> Dyadic {
        if self.mantissa.is_zero() {
            return other.clone();
        }
        if other.mantissa.is_zero() {
            return self.clone();
        }
        let (a, b, exponent) = self.aligned(other);
        Dyadic::new(a + b, exponent)
    }

    /// `self − other`, exactly.
    pub fn sub(&self, other: &Dyadic) -> Dyadic {
        self.add(&other.neg())
    }

    /// `self · other`, exactly.
    pub fn mul(&self, other: &Dyadic) -> Dyadic {
        Dyadic::new(
            &self.mantissa * &other.mantissa,
            self.exponent + other.exponent,
        )
    }

    /// `−self`.
    pub fn neg(&self) -> Dyadic {
        Dyadic::new(-&self.mantissa, self.exponent)
    }

    /// `|self|`.
    pub fn abs(&self) -> Dyadic {
        Dyadic::new(self.mantissa.abs(), self.exponent)
    }

    /// `self · 2^shift`, exactly.
    pub fn scale_pow2(&self, shift: i64) -> Dyadic {
        Dyadic::new(self.mantissa.clone(), self.exponent + shift)
    }

    /// Exact comparison.
    pub fn compare(&self, other: &Dyadic) -> Ordering {
        let (a, b, _) = self.aligned(other);
        a.cmp(&b)
    }
}

/// A dense row-major matrix of dyadics.
#[derive(Clone, Debug, PartialEq)]
pub struct DyadicMatrix {
    rows: usize,
    cols: usize,
    entries: Vec<Dyadic>,
}

impl DyadicMatrix {
    /// The matrix with entry (i, j) = `f(i, j)`.
    pub fn from_fn(rows: usize, cols: usize, mut f: impl FnMut(usize, usize) -> Dyadic) -> Self {
        let mut entries = Vec::with_capacity(rows * cols);
        for i in 0..rows {
            for j in 0..cols {
                entries.push(f(i, j));
            }
        }
        DyadicMatrix {
            rows,
            cols,
            entries,
        }
    }

    /// Number of rows.
    pub fn nrows(&self) -> usize {
        self.rows
    }

    /// Number of columns.
    pub fn ncols(&self) -> usize {
        self.cols
    }

    /// Entry (i, j).
    pub fn get(&self, i: usize, j: usize) -> &Dyadic {
        &self.entries[i * self.cols + j]
    }

    /// `self · other` (the shapes must match; callers build them so).
    pub fn mul(&self, other: &DyadicMatrix) -> DyadicMatrix {
        DyadicMatrix::from_fn(self.rows, other.cols, |i, j| {
            (0..self.cols).fold(Dyadic::zero(), |sum, k| {
                sum.add(&self.get(i, k).mul(other.get(k, j)))
            })
        })
    }

    /// The transpose.
    pub fn transpose(&self) -> DyadicMatrix {
        DyadicMatrix::from_fn(self.cols, self.rows, |i, j| self.get(j, i).clone())
    }

    /// `self − other`.
    pub fn sub(&self, other: &DyadicMatrix) -> DyadicMatrix {
        DyadicMatrix::from_fn(self.rows, self.cols, |i, j| {
            self.get(i, j).sub(other.get(i, j))
        })
    }

    /// Every entry times `factor`.
    pub fn scale(&self, factor: &Dyadic) -> DyadicMatrix {
        DyadicMatrix::from_fn(self.rows, self.cols, |i, j| self.get(i, j).mul(factor))
    }

    /// `self − shift·I`.
    pub fn shift_diagonal(&self, shift: &Dyadic) -> DyadicMatrix {
        DyadicMatrix::from_fn(self.rows, self.cols, |i, j| {
            if i == j {
                self.get(i, j).sub(shift)
            } else {
                self.get(i, j).clone()
            }
        })
    }

    /// The nearest f64 matrix, row-major rows.
    pub fn to_f64_rows(&self) -> Vec<Vec<f64>> {
        (0..self.rows)
            .map(|i| (0..self.cols).map(|j| self.get(i, j).to_f64()).collect())
            .collect()
    }

    /// Row-major rows as exact `p/q` strings.
    pub fn to_rational_rows(&self) -> Vec<Vec<String>> {
        (0..self.rows)
            .map(|i| {
                (0..self.cols)
                    .map(|j| self.get(i, j).to_rational_string())
                    .collect()
            })
            .collect()
    }
}

/// The outcome of the exact LDLᵀ test of a symmetric matrix.
#[derive(Clone, Debug, PartialEq)]
pub struct ExactLdlt {
    /// The pivots d₁, d₂, … of S = L·D·Lᵀ (nearest f64), up to the first non-positive one.
    pub pivots: Vec<f64>,
    /// The first pivot that is not > 0 (1-based), or `None` when S ≻ 0.
    pub failing_pivot: Option<usize>,
}

impl ExactLdlt {
    /// True when every pivot is positive, i.e. the matrix is positive definite.
    pub fn positive_definite(&self) -> bool {
        self.failing_pivot.is_none()
    }
}

/// The exact LDLᵀ pivots of a symmetric dyadic matrix by fraction-free elimination.
///
/// S is scaled to the integer matrix N = 2^E·S; Bareiss's elimination leaves the leading
/// principal minors Δₖ of N on the diagonal (every division is exact), and the pivots of S are
/// dₖ = Δₖ / (Δₖ₋₁·2^E). The elimination stops at the first Δₖ ≤ 0.
pub fn exact_ldlt(matrix: &DyadicMatrix) -> ExactLdlt {
    let n = matrix.nrows();
    let exponent = matrix
        .entries
        .iter()
        .filter(|d| !d.mantissa.is_zero())
        .map(|d| d.exponent)
        .min()
        .unwrap_or(0);
    let mut work: Vec<BigInt> = matrix
        .entries
        .iter()
        .map(|d| {
            if d.mantissa.is_zero() {
                BigInt::zero()
            } else {
                &d.mantissa << (d.exponent - exponent) as usize
            }
        })
        .collect();
    let mut previous = BigInt::one();
    let mut pivots = Vec::with_capacity(n);
    for k in 0..n {
        let minor = work[k * n + k].clone();
        let pivot = ratio_to_f64(&minor, &previous, exponent);
        if !minor.is_positive() {
            pivots.push(pivot);
            return ExactLdlt {
                pivots,
                failing_pivot: Some(k + 1),
            };
        }
        pivots.push(pivot);
        for i in k + 1..n {
            for j in k + 1..n {
                let updated = &work[i * n + j] * &minor - &work[i * n + k] * &work[k * n + j];
                let (quotient, remainder) = updated.div_rem(&previous);
                debug_assert!(remainder.is_zero(), "Bareiss divisions are exact");
                work[i * n + j] = quotient;
            }
        }
        previous = minor;
    }
    ExactLdlt {
        pivots,
        failing_pivot: None,
    }
}

/// `x · 2^exponent` without intermediate overflow or underflow of the power.
fn ldexp(x: f64, exponent: i64) -> f64 {
    let exponent = exponent.clamp(-3000, 3000) as i32;
    let half = exponent / 2;
    x * 2f64.powi(half) * 2f64.powi(exponent - half)
}

/// About `numerator / denominator · 2^exponent` (denominator ≠ 0) as an f64, for big integers
/// of any size (for reports).
fn ratio_to_f64(numerator: &BigInt, denominator: &BigInt, exponent: i64) -> f64 {
    let shift = numerator.bits() as i64 - denominator.bits() as i64;
    // Scale so that the quotient keeps 64 bits, then divide in integers.
    let (scaled, power) = if shift < 64 {
        (numerator << (64 - shift) as usize, shift - 64)
    } else {
        (numerator.clone(), 0)
    };
    let quotient = scaled / denominator;
    let bits = quotient.bits() as i64;
    let drop = (bits - 64).max(0);
    let head = (&quotient >> drop as usize).to_f64().unwrap_or(f64::NAN);
    ldexp(head, power + drop + exponent)
}
