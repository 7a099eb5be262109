//! Exact rational matrices and rational interval matrices on `num-rational`'s `BigRational`,
//! and the exact LDLᵀ test. No rounding happens anywhere here.

use num_bigint::BigInt;
use num_rational::BigRational;
use num_traits::{Signed, ToPrimitive, Zero};

use crate::CheckError;
use crate::format::{TextEnclosure, TextMatrix};

/// An exact rational.
pub type Q = BigRational;

/// A dense row-major matrix of rationals.
pub type Matrix = Vec<Vec<Q>>;

/// An interval matrix: every entry between `lo` and `hi`.
#[derive(Clone, Debug, PartialEq)]
pub struct Enclosure {
    /// Lower bounds.
    pub lo: Matrix,
    /// Upper bounds.
    pub hi: Matrix,
}

/// A number from its text, or an error naming the field.
pub fn parse(text: &str, field: &str) -> Result<Q, CheckError> {
    text.trim().parse::<Q>().map_err(|_| CheckError::Number {
        field: field.into(),
        text: text.into(),
    })
}

/// A matrix from its text; every row must have `cols` entries (`None`: as the first row).
pub fn parse_matrix(
    rows: &TextMatrix,
    field: &str,
    cols: Option<usize>,
) -> Result<Matrix, CheckError> {
    let width = cols.or_else(|| rows.first().map(Vec::len)).unwrap_or(0);
    rows.iter()
        .enumerate()
        .map(|(i, row)| {
            if row.len() != width {
                return Err(CheckError::Shape {
                    field: format!("{field}[{i}]"),
                    message: format!("{} entries, expected {width}", row.len()),
                });
            }
            row.iter()
                .enumerate()
                .map(|(j, text)| parse(text, &format!("{field}[{i}][{j}]")))
                .collect()
        })
        .collect()
}

/// The number of columns of a matrix (0 for none).
pub fn cols(matrix: &Matrix) -> usize {
    matrix.first().map_or(0, Vec::len)
}

/// An enclosure from its text, with lo ≤ hi checked.
pub fn parse_enclosure(text: &TextEnclosure, field: &str) -> Result<Enclosure, CheckError> {
    let lo = parse_matrix(&text.lo, &format!("{field}.lo"), None)?;
    let hi = parse_matrix(&text.hi, &format!("{field}.hi"), Some(cols(&lo)))?;
    if lo.len() != hi.len() {
        return Err(CheckError::Shape {
            field: field.into(),
            message: "lo and hi have different shapes".into(),
        });
    }
    for (i, (l, h)) in lo.iter().zip(&hi).enumerate() {
        for (j, (l, h)) in l.iter().zip(h).enumerate() {
            if l > h {
                return Err(CheckError::Shape {
                    field: format!("{field}[{i}][{j}]"),
                    message: "lo > hi".into(),
                });
            }
        }
    }
    Ok(Enclosure { lo, hi })
}

/// `a·b` for exact matrices (shapes already checked).
pub fn mul(a: &Matrix, b: &Matrix) -> Matrix {
    let (n, m, p) = (a.len(), cols(b), b.len());
    (0..n)
        .map(|i| {
            (0..m)
                .map(|j| (0..p).fold(Q::zero(), |sum, k| sum + &a[i][k] * &b[k][j]))
                .collect()
        })
        .collect()
}

/// The transpose.
pub fn transpose(a: &Matrix) -> Matrix {
    (0..cols(a))
        .map(|j| a.iter().map(|row| row[j].clone()).collect())
        .collect()
}

/// The interval [lo, hi] of x·y over x in [a_lo, a_hi], y in [b_lo, b_hi].
fn interval_product(a_lo: &Q, a_hi: &Q, b_lo: &Q, b_hi: &Q) -> (Q, Q) {
    let corners = [a_lo * b_lo, a_lo * b_hi, a_hi * b_lo, a_hi * b_hi];
    let lo = corners.iter().min().cloned().unwrap_or_else(Q::zero);
    let hi = corners.iter().max().cloned().unwrap_or_else(Q::zero);
    (lo, hi)
}

impl Enclosure {
    /// Number of rows.
    pub fn rows(&self) -> usize {
        self.lo.len()
    }

    /// Number of columns.
    pub fn cols(&self) -> usize {
        cols(&self.lo)
    }

    /// The exact point enclosure of a matrix.
    pub fn point(matrix: &Matrix) -> Enclosure {
        Enclosure {
            lo: matrix.clone(),
            hi: matrix.clone(),
        }
    }

    /// The exact hull of {X·Y : X ∈ self, Y ∈ other} entrywise (sums of interval products).
    pub fn mul(&self, other: &Enclosure) -> Enclosure {
        let (n, m, p) = (self.rows(), other.cols(), other.rows());
        let mut lo = vec![vec![Q::zero(); m]; n];
        let mut hi = vec![vec![Q::zero(); m]; n];
        for i in 0..n {
            for j in 0..m {
                for k in 0..p {
                    let (l, h) = interval_product(
                        &self.lo[i][k],
                        &self.hi[i][k],
                        &other.lo[k][j],
                        &other.hi[k][j],
                    );
                    lo[i][j] += l;
                    hi[i][j] += h;
                }
            }
        }
        Enclosure { lo, hi }
    }

    /// The exact hull of {X − Y}.
    pub fn sub(&self, other: &Enclosure) -> Enclosure {
        let combine = |a: &Matrix, b: &Matrix| -> Matrix {
            a.iter()
                .zip(b)
                .map(|(x, y)| x.iter().zip(y).map(|(x, y)| x - y).collect())
                .collect()
        };
        Enclosure {
            lo: combine(&self.lo, &other.hi),
            hi: combine(&self.hi, &other.lo),
        }
    }

    /// The block of rows `rows` and columns `cols`.
    pub fn select(&self, rows: &[usize], cols: &[usize]) -> Enclosure {
        let pick = |m: &Matrix| -> Matrix {
            rows.iter()
                .map(|&i| cols.iter().map(|&j| m[i][j].clone()).collect())
                .collect()
        };
        Enclosure {
            lo: pick(&self.lo),
            hi: pick(&self.hi),
        }
    }

    /// The first entry (i, j) of `inner` that `self` does not contain, if any.
    pub fn first_not_containing(&self, inner: &Enclosure) -> Option<(usize, usize)> {
        for i in 0..self.rows() {
            for j in 0..self.cols() {
                if self.lo[i][j] > inner.lo[i][j] || inner.hi[i][j] > self.hi[i][j] {
                    return Some((i, j));
                }
            }
        }
        None
    }

    /// Whether every entry contains 0.
    pub fn contains_zero(&self) -> bool {
        self.lo
            .iter()
            .flatten()
            .zip(self.hi.iter().flatten())
            .all(|(l, h)| !l.is_positive() && !h.is_negative())
    }

    /// The exact centre (lo + hi)/2 and radius (hi − lo)/2.
    pub fn centre_radius(&self) -> (Matrix, Matrix) {
        let two = Q::from_integer(BigInt::from(2));
        let centre = self
            .lo
            .iter()
            .zip(&self.hi)
            .map(|(l, h)| l.iter().zip(h).map(|(l, h)| (l + h) / &two).collect())
            .collect();
        let radius = self
            .lo
            .iter()
            .zip(&self.hi)
            .map(|(l, h)| l.iter().zip(h).map(|(l, h)| (h - l) / &two).collect())
            .collect();
        (centre, radius)
    }
}

/// The entrywise absolute value.
pub fn abs(a: &Matrix) -> Matrix {
    a.iter()
        .map(|row| row.iter().map(Signed::abs).collect())
        .collect()
}

/// The ∞-norm (largest row sum of absolute values).
pub fn infinity_norm(a: &Matrix) -> Q {
    a.iter()
        .map(|row| row.iter().fold(Q::zero(), |sum, x| sum + x.abs()))
        .max()
        .unwrap_or_else(Q::zero)
}

/// The exact LDLᵀ of a symmetric matrix: the pivots up to the first one that is not > 0,
/// and its 1-based index.
pub fn ldlt(s: &Matrix) -> (Vec<Q>, Option<usize>) {
    let n = s.len();
    let mut l = vec![vec![Q::zero(); n]; n];
    let mut d: Vec<Q> = Vec::with_capacity(n);
    for k in 0..n {
        let mut pivot = s[k][k].clone();
        for j in 0..k {
            pivot -= &l[k][j] * &l[k][j] * &d[j];
        }
        if !pivot.is_positive() {
            d.push(pivot);
            return (d, Some(k + 1));
        }
        for i in k + 1..n {
            let mut value = s[i][k].clone();
            for j in 0..k {
                value -= &l[i][j] * &l[k][j] * &d[j];
            }
            l[i][k] = value / &pivot;
        }
        d.push(pivot);
    }
    (d, None)
}

/// The nearest f64 of a rational, for messages.
pub fn approx(q: &Q) -> f64 {
    q.to_f64().unwrap_or(f64::NAN)
}
