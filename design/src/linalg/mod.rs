//! Dense linear algebra for the design stage.
//!
//! Everything here works on `nalgebra::DMatrix<f64>` and is meant for the small
//! systems of a two-wheeled self-balancing robot (a handful of states). Every
//! public function validates its inputs (shapes, finiteness, symmetry,
//! definiteness) and reports failures as [`LinalgError`]; nothing panics on
//! caller input, and every iterative method has an iteration cap.
//!
//! | Task | Function | Method |
//! |------|----------|--------|
//! | eigenvalues | [`eigenvalues`] | balancing + Householder Hessenberg + Francis double-shift QR |
//! | pole matching | [`match_poles`] | exact bottleneck assignment |
//! | controllability / observability | [`controllability()`], [`observability()`] | one-sided Jacobi SVD rank with relative tolerance |
//! | matrix exponential | [`expm`] | scaling and squaring, Padé degree 3–13 (Higham 2005) |
//! | zero-order hold | [`zoh`] | exponential of the augmented matrix `[[A, B], [0, 0]]·Ts` |
//! | pole placement | [`ackermann`] | Ackermann's formula with an LU solve and a residual check |
//! | Lyapunov / Stein | [`lyap_continuous`], [`lyap_discrete`] | Kronecker vectorisation + full-pivot LU |
//! | CARE | [`care`], [`lqr`] | Hamiltonian matrix sign function + Newton refinement |
//! | DARE | [`dare`], [`dlqr`] | structure-preserving doubling + Newton (Hewer) refinement |
//! | steady Kalman filter | [`kalman_steady`] | DARE of the dual system |
//!
//! Gains follow the convention `u = −K·x`.

mod checks;
pub mod controllability;
pub mod discretize;
pub mod eigen;
pub mod kalman;
pub mod lyapunov;
pub mod placement;
pub mod riccati;
mod svd;

pub use controllability::{
    Controllability, Observability, RankProfile, controllability, controllability_matrix,
    observability, observability_matrix,
};
pub use discretize::{expm, zoh};
pub use eigen::{balanced, eigenvalues, match_poles, spectral_abscissa, spectral_radius};
pub use kalman::{Kalman, kalman_steady};
pub use lyapunov::{Lyapunov, MAX_KRONECKER_DIM, lyap_continuous, lyap_discrete};
pub use placement::{
    CONJUGATE_TOLERANCE_REL, POLE_CLUSTER_REL, POLE_TOLERANCE_REL, PolePlacement, ackermann,
};
pub use riccati::{
    RICCATI_RESIDUAL_TOLERANCE, Riccati, STABILITY_MARGIN_REL, care, dare, dlqr, lqr,
};

/// Complex numbers as used by nalgebra (re-exported for convenience).
pub use nalgebra::Complex;

/// Errors reported by the linear-algebra routines.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LinalgError {
    /// A matrix with zero rows or zero columns was given where a non-empty one is needed.
    #[error("{what}: matrix is empty (0 rows or 0 columns)")]
    Empty {
        /// Which argument.
        what: &'static str,
    },
    /// A square matrix was expected.
    #[error("{what}: expected a square matrix, got {rows}×{cols}")]
    NotSquare {
        /// Which argument.
        what: &'static str,
        /// Rows found.
        rows: usize,
        /// Columns found.
        cols: usize,
    },
    /// The shape of an argument does not fit the others.
    #[error("{what}: expected a {expected_rows}×{expected_cols} matrix, got {rows}×{cols}")]
    DimensionMismatch {
        /// Which argument.
        what: &'static str,
        /// Expected number of rows.
        expected_rows: usize,
        /// Expected number of columns.
        expected_cols: usize,
        /// Rows found.
        rows: usize,
        /// Columns found.
        cols: usize,
    },
    /// An argument contains NaN or ±∞.
    #[error("{what}: contains a non-finite entry (NaN or ±∞)")]
    NonFinite {
        /// Which argument.
        what: &'static str,
    },
    /// The sample time is not a finite positive number.
    #[error("sample time must be finite and > 0, got {ts}")]
    InvalidSampleTime {
        /// The offending sample time.
        ts: f64,
    },
    /// The number of requested poles differs from the state dimension.
    #[error("expected {expected} poles (one per state), got {found}")]
    WrongPoleCount {
        /// The state dimension.
        expected: usize,
        /// Number of poles given.
        found: usize,
    },
    /// The requested pole set is not closed under complex conjugation, so no real gain places it.
    #[error(
        "requested poles are not closed under complex conjugation \
         (relative mismatch {mismatch:e}); a real feedback gain cannot place them"
    )]
    NotConjugateClosed {
        /// Best-pairing distance between the poles and their conjugates, relative to `max(1, |p|)`.
        mismatch: f64,
    },
    /// `(A, B)` is not (numerically) controllable.
    #[error(
        "(A, B) is not controllable: the controllability matrix has numerical rank {rank} < {n} \
         (condition number {condition_number:e})"
    )]
    UncontrollablePair {
        /// Numerical rank of the controllability matrix.
        rank: usize,
        /// State dimension.
        n: usize,
        /// Condition number `σ_max/σ_min` of the controllability matrix.
        condition_number: f64,
    },
    /// Ackermann's formula produced a gain whose closed-loop poles miss the requested ones.
    #[error(
        "pole placement inaccurate: eig(A − B·K) misses the requested poles by {max_pole_error:e} \
         (allowed {tolerance:e}); controllability matrix condition number {condition_number:e} — \
         the closed-loop poles are too sensitive (ill-conditioned placement, very large gain) \
         to be placed and verified at this tolerance"
    )]
    PolePlacementInaccurate {
        /// Largest distance between an achieved and its paired requested pole.
        max_pole_error: f64,
        /// The allowed distance for the worst pair.
        tolerance: f64,
        /// Condition number of the controllability matrix.
        condition_number: f64,
    },
    /// A linear system is singular to working precision.
    #[error("{what}: matrix is singular to working precision (pivot ratio {pivot_ratio:e})")]
    Singular {
        /// Which system.
        what: &'static str,
        /// Smallest over largest pivot magnitude of the full-pivot LU factorisation.
        pivot_ratio: f64,
    },
    /// A matrix that must be symmetric is not.
    #[error("{what}: not symmetric (relative asymmetry ‖M − Mᵀ‖_F/‖M‖_F = {asymmetry:e})")]
    NotSymmetric {
        /// Which argument.
        what: &'static str,
        /// `‖M − Mᵀ‖_F / ‖M‖_F`.
        asymmetry: f64,
    },
    /// A matrix that must be symmetric positive definite is not.
    #[error("{what}: not positive definite (Cholesky factorisation failed)")]
    NotPositiveDefinite {
        /// Which argument.
        what: &'static str,
    },
    /// A matrix that must be symmetric positive semidefinite is not.
    #[error("{what}: not positive semidefinite (smallest eigenvalue {min_eigenvalue:e})")]
    NotPositiveSemidefinite {
        /// Which argument.
        what: &'static str,
        /// Its smallest eigenvalue.
        min_eigenvalue: f64,
    },
    /// The problem is larger than the method supports.
    #[error("{what}: dimension {n} exceeds the supported maximum {max}")]
    TooLarge {
        /// Which routine.
        what: &'static str,
        /// Dimension given.
        n: usize,
        /// Largest supported dimension.
        max: usize,
    },
    /// An iterative method did not converge within its iteration cap.
    #[error(
        "{what}: did not converge after {iterations} iterations \
         (last relative change or residual {residual:e})"
    )]
    NotConverged {
        /// Which method.
        what: &'static str,
        /// Iterations performed.
        iterations: usize,
        /// Last relative change or relative residual.
        residual: f64,
    },
    /// A direct solve finished but its relative residual is too large to trust.
    #[error("{what}: relative residual {residual:e} exceeds the tolerance {tolerance:e}")]
    ResidualTooLarge {
        /// Which equation.
        what: &'static str,
        /// Relative residual obtained.
        residual: f64,
        /// Tolerance.
        tolerance: f64,
    },
    /// A Riccati equation has no stabilizing solution (or it could not be found).
    #[error("{what}: no stabilizing solution: {detail}")]
    NoStabilizingSolution {
        /// Which equation.
        what: &'static str,
        /// Why.
        detail: String,
    },
    /// A result overflowed the floating-point range.
    #[error("{what}: result overflows the floating-point range")]
    Overflow {
        /// Which routine.
        what: &'static str,
    },
}

/// Result type of this module.
pub type Result<T> = std::result::Result<T, LinalgError>;
