//! Dense matrices of outward-rounded intervals ([`model_spec::interval::Interval`]) that keep
//! structural zeros and ones exact.
//!
//! The interval type widens every result by an ulp, even an exact one, so a product with a
//! structural zero would become a subnormal-wide interval around 0. Here a term with an
//! exact-zero factor is skipped and a factor that is exactly one passes the other through:
//! both are exact in real arithmetic, so the enclosures stay sound, and a zero that the
//! model's structure puts in a matrix (a state nothing depends on, a conserved quantity)
//! stays exactly zero through products, exponentials and closed loops.

use model_spec::interval::Interval;
use nalgebra::DMatrix;

/// Whether `x` is exactly the point 0.
pub fn is_exact_zero(x: Interval) -> bool {
    x.lo == 0.0 && x.hi == 0.0
}

/// Whether `x` is exactly the point 1.
fn is_exact_one(x: Interval) -> bool {
    x.lo == 1.0 && x.hi == 1.0
}

/// Whether `x` is a single point.
fn is_point(x: Interval) -> bool {
    x.lo == x.hi
}

/// `a·b`, exact when a factor is exactly 0 or 1, or when both are points whose product is
/// an f64 (checked with a fused multiply-add: the rounding error is then zero).
pub fn mul_exact_aware(a: Interval, b: Interval) -> Interval {
    if is_exact_zero(a) || is_exact_zero(b) {
        Interval::point(0.0)
    } else if is_exact_one(a) {
        b
    } else if is_exact_one(b) {
        a
    } else if is_point(a) && is_point(b) {
        let product = a.lo * b.lo;
        if product.is_finite() && a.lo.mul_add(b.lo, -product) == 0.0 {
            Interval::point(product)
        } else {
            a * b
        }
    } else {
        a * b
    }
}

/// `a + b`, exact when a term is exactly 0, or when both are points whose sum is an f64
/// (checked by Knuth's two-sum: its error term is then zero).
pub fn add_exact_aware(a: Interval, b: Interval) -> Interval {
    if is_exact_zero(a) {
        b
    } else if is_exact_zero(b) {
        a
    } else if is_point(a) && is_point(b) {
        let (x, y) = (a.lo, b.lo);
        let sum = x + y;
        let y_part = sum - x;
        let error = (x - (sum - y_part)) + (y - y_part);
        if sum.is_finite() && error == 0.0 {
            Interval::point(sum)
        } else {
            a + b
        }
    } else {
        a + b
    }
}

/// A dense row-major matrix of intervals.
#[derive(Clone, Debug, PartialEq)]
pub struct IntervalMatrix {
    rows: usize,
    cols: usize,
    entries: Vec<Interval>,
}

impl IntervalMatrix {
    /// The matrix of exact zeros.
    pub fn zeros(rows: usize, cols: usize) -> IntervalMatrix {
        IntervalMatrix {
            rows,
            cols,
            entries: vec![Interval::point(0.0); rows * cols],
        }
    }

    /// The exact identity.
    pub fn identity(n: usize) -> IntervalMatrix {
        let mut identity = IntervalMatrix::zeros(n, n);
        for i in 0..n {
            identity.set(i, i, Interval::point(1.0));
        }
        identity
    }

    /// Point intervals at the entries of `matrix` (every f64 is an exact dyadic rational).
    pub fn from_points(matrix: &DMatrix<f64>) -> IntervalMatrix {
        IntervalMatrix::from_fn(matrix.nrows(), matrix.ncols(), |i, j| {
            Interval::point(matrix[(i, j)])
        })
    }

    /// The matrix with entry (i, j) = `f(i, j)`.
    pub fn from_fn(
        rows: usize,
        cols: usize,
        mut f: impl FnMut(usize, usize) -> Interval,
    ) -> IntervalMatrix {
        let mut entries = Vec::with_capacity(rows * cols);
        for i in 0..rows {
            for j in 0..cols {
                entries.push(f(i, j));
            }
        }
        IntervalMatrix {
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
    pub fn get(&self, i: usize, j: usize) -> Interval {
        self.entries[i * self.cols + j]
    }

    /// Sets entry (i, j).
    pub fn set(&mut self, i: usize, j: usize, value: Interval) {
        self.entries[i * self.cols + j] = value;
    }

    /// The product `self · other`; `None` when the shapes do not match.
    pub fn mul(&self, other: &IntervalMatrix) -> Option<IntervalMatrix> {
        if self.cols != other.rows {
            return None;
        }
        Some(IntervalMatrix::from_fn(self.rows, other.cols, |i, j| {
            (0..self.cols).fold(Interval::point(0.0), |sum, k| {
                add_exact_aware(sum, mul_exact_aware(self.get(i, k), other.get(k, j)))
            })
        }))
    }

    /// `self + sign·other` entrywise; `None` when the shapes differ.
    fn combine(&self, other: &IntervalMatrix, subtract: bool) -> Option<IntervalMatrix> {
        if self.rows != other.rows || self.cols != other.cols {
            return None;
        }
        Some(IntervalMatrix::from_fn(self.rows, self.cols, |i, j| {
            let b = if subtract {
                -other.get(i, j)
            } else {
                other.get(i, j)
            };
            add_exact_aware(self.get(i, j), b)
        }))
    }

    /// `self + other`.
    pub fn add(&self, other: &IntervalMatrix) -> Option<IntervalMatrix> {
        self.combine(other, false)
    }

    /// `self − other`.
    pub fn sub(&self, other: &IntervalMatrix) -> Option<IntervalMatrix> {
        self.combine(other, true)
    }

    /// Every entry times `factor`.
    pub fn scale(&self, factor: Interval) -> IntervalMatrix {
        IntervalMatrix::from_fn(self.rows, self.cols, |i, j| {
            mul_exact_aware(self.get(i, j), factor)
        })
    }

    /// The transpose.
    pub fn transpose(&self) -> IntervalMatrix {
        IntervalMatrix::from_fn(self.cols, self.rows, |i, j| self.get(j, i))
    }

    /// The block of `rows × cols` entries starting at (`row`, `col`).
    pub fn block(&self, row: usize, col: usize, rows: usize, cols: usize) -> IntervalMatrix {
        IntervalMatrix::from_fn(rows, cols, |i, j| self.get(row + i, col + j))
    }

    /// Writes `block` into `self` starting at (`row`, `col`).
    pub fn set_block(&mut self, row: usize, col: usize, block: &IntervalMatrix) {
        for i in 0..block.rows {
            for j in 0..block.cols {
                self.set(row + i, col + j, block.get(i, j));
            }
        }
    }

    /// The rows and columns picked by the index lists, in their order.
    pub fn select(&self, rows: &[usize], cols: &[usize]) -> IntervalMatrix {
        IntervalMatrix::from_fn(rows.len(), cols.len(), |i, j| self.get(rows[i], cols[j]))
    }

    /// A point matrix inside the enclosure, near its middle.
    pub fn mid(&self) -> DMatrix<f64> {
        DMatrix::from_fn(self.rows, self.cols, |i, j| self.get(i, j).mid())
    }

    /// The lower bounds, row-major rows.
    pub fn lower_rows(&self) -> Vec<Vec<f64>> {
        (0..self.rows)
            .map(|i| (0..self.cols).map(|j| self.get(i, j).lo).collect())
            .collect()
    }

    /// The upper bounds, row-major rows.
    pub fn upper_rows(&self) -> Vec<Vec<f64>> {
        (0..self.rows)
            .map(|i| (0..self.cols).map(|j| self.get(i, j).hi).collect())
            .collect()
    }

    /// The largest entry width (∞ if an entry is unbounded).
    pub fn max_width(&self) -> f64 {
        self.entries.iter().map(|x| x.width()).fold(0.0, f64::max)
    }

    /// Whether every bound is finite.
    pub fn is_finite(&self) -> bool {
        self.entries.iter().all(|x| x.is_finite())
    }

    /// Whether every entry of `matrix` lies in the enclosure.
    pub fn contains(&self, matrix: &DMatrix<f64>) -> bool {
        matrix.nrows() == self.rows
            && matrix.ncols() == self.cols
            && (0..self.rows)
                .all(|i| (0..self.cols).all(|j| self.get(i, j).contains(matrix[(i, j)])))
    }

    /// The entrywise magnitudes max |x| as point intervals (for upward-rounded bounds).
    pub fn magnitudes(&self) -> IntervalMatrix {
        IntervalMatrix::from_fn(self.rows, self.cols, |i, j| {
            Interval::point(self.get(i, j).mag())
        })
    }

    /// An upper bound of the ∞-norm (largest row sum of magnitudes), rounded up.
    pub fn infinity_norm_upper(&self) -> f64 {
        (0..self.rows)
            .map(|i| {
                (0..self.cols)
                    .fold(Interval::point(0.0), |sum, j| {
                        add_exact_aware(sum, Interval::point(self.get(i, j).mag()))
                    })
                    .hi
            })
            .fold(0.0, f64::max)
    }
}
