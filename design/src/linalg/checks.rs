//! Input validation and small numerical helpers shared by the `linalg` submodules.

use nalgebra::{DMatrix, linalg::Cholesky};

use super::{LinalgError, Result};

/// Relative tolerance on `‖M − Mᵀ‖_F / ‖M‖_F` for matrices that must be symmetric.
pub(crate) const SYMMETRY_TOLERANCE_REL: f64 = 1e-10;

/// A symmetric matrix counts as positive semidefinite when its smallest eigenvalue is at least
/// `−PSD_TOLERANCE_REL · max |λ|`.
pub(crate) const PSD_TOLERANCE_REL: f64 = 1e-10;

/// Checks that `m` is non-empty and square; returns its dimension.
pub(crate) fn square(m: &DMatrix<f64>, what: &'static str) -> Result<usize> {
    let (rows, cols) = m.shape();
    if rows == 0 || cols == 0 {
        return Err(LinalgError::Empty { what });
    }
    if rows != cols {
        return Err(LinalgError::NotSquare { what, rows, cols });
    }
    Ok(rows)
}

/// Checks that `m` has exactly `rows × cols`.
pub(crate) fn shape(m: &DMatrix<f64>, rows: usize, cols: usize, what: &'static str) -> Result<()> {
    if m.shape() != (rows, cols) {
        return Err(LinalgError::DimensionMismatch {
            what,
            expected_rows: rows,
            expected_cols: cols,
            rows: m.nrows(),
            cols: m.ncols(),
        });
    }
    Ok(())
}

/// Checks that `m` has `rows` rows and at least one column; returns the number of columns.
pub(crate) fn rows(m: &DMatrix<f64>, rows: usize, what: &'static str) -> Result<usize> {
    if m.ncols() == 0 || m.nrows() == 0 {
        return Err(LinalgError::Empty { what });
    }
    if m.nrows() != rows {
        return Err(LinalgError::DimensionMismatch {
            what,
            expected_rows: rows,
            expected_cols: m.ncols(),
            rows: m.nrows(),
            cols: m.ncols(),
        });
    }
    Ok(m.ncols())
}

/// Checks that `m` has `cols` columns and at least one row; returns the number of rows.
pub(crate) fn cols(m: &DMatrix<f64>, cols: usize, what: &'static str) -> Result<usize> {
    if m.ncols() == 0 || m.nrows() == 0 {
        return Err(LinalgError::Empty { what });
    }
    if m.ncols() != cols {
        return Err(LinalgError::DimensionMismatch {
            what,
            expected_rows: m.nrows(),
            expected_cols: cols,
            rows: m.nrows(),
            cols: m.ncols(),
        });
    }
    Ok(m.nrows())
}

/// Checks that every entry of `m` is finite.
pub(crate) fn finite(m: &DMatrix<f64>, what: &'static str) -> Result<()> {
    if m.iter().all(|v| v.is_finite()) {
        Ok(())
    } else {
        Err(LinalgError::NonFinite { what })
    }
}

/// `(M + Mᵀ)/2`.
pub(crate) fn symmetrize(m: &DMatrix<f64>) -> DMatrix<f64> {
    (m + m.transpose()) * 0.5
}

/// Checks that `m` is symmetric to [`SYMMETRY_TOLERANCE_REL`]; returns its symmetric part.
pub(crate) fn symmetric(m: &DMatrix<f64>, what: &'static str) -> Result<DMatrix<f64>> {
    let norm = m.norm();
    let asym = (m - m.transpose()).norm();
    if asym > SYMMETRY_TOLERANCE_REL * norm {
        return Err(LinalgError::NotSymmetric {
            what,
            asymmetry: if norm > 0.0 {
                asym / norm
            } else {
                f64::INFINITY
            },
        });
    }
    Ok(symmetrize(m))
}

/// Cholesky factorisation of a symmetric matrix, or `NotPositiveDefinite`.
pub(crate) fn cholesky(
    m: &DMatrix<f64>,
    what: &'static str,
) -> Result<Cholesky<f64, nalgebra::Dyn>> {
    Cholesky::new(m.clone()).ok_or(LinalgError::NotPositiveDefinite { what })
}

/// Checks that the symmetric matrix `m` is positive semidefinite to [`PSD_TOLERANCE_REL`].
///
/// The eigenvalues come from the general Hessenberg-QR solver (backward stable, so each is
/// accurate to `O(ε‖M‖)` for a symmetric matrix); their imaginary parts are rounding noise.
pub(crate) fn positive_semidefinite(m: &DMatrix<f64>, what: &'static str) -> Result<()> {
    let eig = super::eigen::eigenvalues(m)?;
    let largest = eig.iter().fold(0.0_f64, |acc, z| acc.max(z.norm()));
    let smallest = eig.iter().fold(f64::INFINITY, |acc, z| acc.min(z.re));
    if smallest < -PSD_TOLERANCE_REL * largest {
        return Err(LinalgError::NotPositiveSemidefinite {
            what,
            min_eigenvalue: smallest,
        });
    }
    Ok(())
}

/// Solves `A·X = B` for square `A` by LU with full pivoting.
///
/// Fails with `Singular` when the smallest pivot is below `n·ε` times the largest (the
/// full-pivot LU is rank revealing enough for that test), and with `NonFinite` when the
/// solution overflows.
pub(crate) fn solve(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    what: &'static str,
) -> Result<DMatrix<f64>> {
    solve_with_pivot_floor(a, b, what, (a.nrows() as f64) * f64::EPSILON)
}

/// As [`solve`], but only an exactly zero pivot counts as singular. For callers that verify
/// the solution by other means (e.g. a residual that must decrease), where a badly scaled
/// but solvable system should not be rejected.
pub(crate) fn solve_unguarded(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    what: &'static str,
) -> Result<DMatrix<f64>> {
    solve_with_pivot_floor(a, b, what, 0.0)
}

fn solve_with_pivot_floor(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    what: &'static str,
    floor: f64,
) -> Result<DMatrix<f64>> {
    let n = square(a, what)?;
    shape(b, n, b.ncols(), what)?;
    let lu = a.clone().full_piv_lu();
    let u = lu.u();
    let diag = u.diagonal();
    let max_pivot = diag.iter().fold(0.0_f64, |acc, v| acc.max(v.abs()));
    let min_pivot = diag.iter().fold(f64::INFINITY, |acc, v| acc.min(v.abs()));
    let ratio = if max_pivot > 0.0 {
        min_pivot / max_pivot
    } else {
        0.0
    };
    if !ratio.is_finite() || ratio <= floor || min_pivot == 0.0 {
        return Err(LinalgError::Singular {
            what,
            pivot_ratio: ratio,
        });
    }
    let singular = LinalgError::Singular {
        what,
        pivot_ratio: ratio,
    };
    let mut x = lu.solve(b).ok_or(singular.clone())?;
    finite(&x, what)?;
    // One step of iterative refinement in working precision: it restores a small
    // componentwise backward error for badly scaled systems (Skeel 1980) at the cost of one
    // extra pair of triangular solves; kept only if the residual shrinks.
    let r = b - a * &x;
    if let Some(dx) = lu.solve(&r) {
        let candidate = &x + dx;
        if candidate.iter().all(|v| v.is_finite()) && (b - a * &candidate).norm() < r.norm() {
            x = candidate;
        }
    }
    Ok(x)
}

/// Maximum absolute column sum.
pub(crate) fn one_norm(m: &DMatrix<f64>) -> f64 {
    m.column_iter()
        .map(|c| c.iter().map(|v| v.abs()).sum::<f64>())
        .fold(0.0, f64::max)
}

/// `numerator / denominator`, with `0/0 = 0`.
pub(crate) fn ratio(numerator: f64, denominator: f64) -> f64 {
    if numerator == 0.0 {
        0.0
    } else {
        numerator / denominator
    }
}
