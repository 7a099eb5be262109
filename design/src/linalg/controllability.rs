//! Controllability and observability matrices and their numerical rank.
//!
//! The numerical rank is computed from the singular values `σ₁ ≥ … ≥ σₙ` of the
//! controllability matrix `𝒞 = [B, AB, …, Aⁿ⁻¹B]` (or the observability matrix
//! `𝒪 = [C; CA; …; CAⁿ⁻¹]`) as the number of singular values strictly above
//!
//! ```text
//! tol = max(rows, cols) · ε · σ₁        (ε = f64::EPSILON)
//! ```
//!
//! the same convention as MATLAB's `rank` and NumPy's `matrix_rank`. This tolerance only
//! detects rank deficiency at the level of rounding errors; *how* controllable a pair is
//! is better judged by [`RankProfile::condition_number`] `= σ₁/σₙ` (large means some
//! directions are barely reachable and pole placement needs large, inaccurate gains).
//! Both depend on the scaling of the state variables.

use nalgebra::DMatrix;

use super::Result;
use super::checks;
use super::svd::singular_values;

/// Singular-value profile of a controllability or observability matrix.
#[derive(Debug, Clone, PartialEq)]
pub struct RankProfile {
    /// Numerical rank (number of singular values above [`RankProfile::tolerance`]).
    pub rank: usize,
    /// State dimension `n` (full rank means `rank == n`).
    pub n: usize,
    /// The `n` singular values, in descending order.
    pub singular_values: Vec<f64>,
    /// `σ₁/σₙ`; `f64::INFINITY` when `σₙ = 0`.
    pub condition_number: f64,
    /// The rank tolerance `max(rows, cols)·ε·σ₁` that was used.
    pub tolerance: f64,
}

impl RankProfile {
    /// `true` when the matrix has full rank `n` (the pair is controllable / observable).
    pub fn is_full_rank(&self) -> bool {
        self.rank == self.n
    }
}

/// Controllability of a pair `(A, B)` (see [`RankProfile`]).
pub type Controllability = RankProfile;

/// Observability of a pair `(A, C)` (see [`RankProfile`]).
pub type Observability = RankProfile;

/// The controllability matrix `[B, AB, …, Aⁿ⁻¹B]` (`n × n·m`) of `A` (`n × n`) and `B` (`n × m`).
///
/// # Errors
/// Shape mismatches, empty matrices and non-finite entries.
pub fn controllability_matrix(a: &DMatrix<f64>, b: &DMatrix<f64>) -> Result<DMatrix<f64>> {
    let n = checks::square(a, "controllability: A")?;
    let m = checks::rows(b, n, "controllability: B")?;
    checks::finite(a, "controllability: A")?;
    checks::finite(b, "controllability: B")?;
    let mut out = DMatrix::zeros(n, n * m);
    let mut block = b.clone();
    for k in 0..n {
        out.view_mut((0, k * m), (n, m)).copy_from(&block);
        block = a * &block;
    }
    checks::finite(&out, "controllability matrix (overflow)")?;
    Ok(out)
}

/// The observability matrix `[C; CA; …; CAⁿ⁻¹]` (`p·n × n`) of `A` (`n × n`) and `C` (`p × n`).
///
/// # Errors
/// Shape mismatches, empty matrices and non-finite entries.
pub fn observability_matrix(a: &DMatrix<f64>, c: &DMatrix<f64>) -> Result<DMatrix<f64>> {
    let n = checks::square(a, "observability: A")?;
    let p = checks::cols(c, n, "observability: C")?;
    checks::finite(a, "observability: A")?;
    checks::finite(c, "observability: C")?;
    let mut out = DMatrix::zeros(n * p, n);
    let mut block = c.clone();
    for k in 0..n {
        out.view_mut((k * p, 0), (p, n)).copy_from(&block);
        block = &block * a;
    }
    checks::finite(&out, "observability matrix (overflow)")?;
    Ok(out)
}

/// Rank, singular values and condition number of the controllability matrix of `(A, B)`.
///
/// # Errors
/// As [`controllability_matrix`]; `NotConverged` if the SVD fails.
pub fn controllability(a: &DMatrix<f64>, b: &DMatrix<f64>) -> Result<Controllability> {
    let ctrb = controllability_matrix(a, b)?;
    rank_profile(&ctrb, a.nrows(), "controllability (SVD)")
}

/// Rank, singular values and condition number of the observability matrix of `(A, C)`.
///
/// `(A, C)` is observable exactly when `(Aᵀ, Cᵀ)` is controllable (duality).
///
/// # Errors
/// As [`observability_matrix`]; `NotConverged` if the SVD fails.
pub fn observability(a: &DMatrix<f64>, c: &DMatrix<f64>) -> Result<Observability> {
    let obsv = observability_matrix(a, c)?;
    rank_profile(&obsv, a.nrows(), "observability (SVD)")
}

fn rank_profile(m: &DMatrix<f64>, n: usize, what: &'static str) -> Result<RankProfile> {
    let sv = singular_values(m, what)?;
    let largest = sv.first().copied().unwrap_or(0.0);
    let smallest = sv.get(n.saturating_sub(1)).copied().unwrap_or(0.0);
    let tolerance = (m.nrows().max(m.ncols()) as f64) * f64::EPSILON * largest;
    let rank = sv.iter().filter(|&&s| s > tolerance).count();
    let condition_number = if smallest > 0.0 {
        largest / smallest
    } else {
        f64::INFINITY
    };
    Ok(RankProfile {
        rank,
        n,
        singular_values: sv,
        condition_number,
        tolerance,
    })
}
