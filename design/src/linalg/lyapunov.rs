//! Continuous and discrete Lyapunov (Stein) equations for small dimensions.
//!
//! Both equations are linear in `X` and are solved by vectorisation (column-major `vec`):
//!
//! ```text
//! AᵀX + XA + Q = 0      ⇔  (I ⊗ Aᵀ + Aᵀ ⊗ I) vec X = −vec Q
//! AᵀXA − X + Q = 0      ⇔  (Aᵀ ⊗ Aᵀ − I)     vec X = −vec Q
//! ```
//!
//! The `n² × n²` system is solved with LU and full pivoting plus one step of iterative
//! refinement, costing `O(n⁶)` flops; that is trivial for the state dimensions met here and
//! limited to `n ≤` [`MAX_KRONECKER_DIM`] (a Bartels–Stewart solver would be the tool for
//! larger `n`). A pivot ratio below `n²·ε` counts as singular. The operator is singular
//! exactly when `λᵢ + λⱼ = 0` (continuous) or `λᵢλⱼ = 1` (discrete) for eigenvalues of `A`,
//! which is reported as [`LinalgError::Singular`]. Stability of `A` is not required; when `A`
//! is stable and `Q ⪰ 0`, the solution is the (positive semidefinite) Gramian-type integral.
//!
//! The returned relative residual is the normwise backward-error measure (Frobenius norms)
//! `‖AᵀX + XA + Q‖ / (2‖A‖‖X‖ + ‖Q‖)` and `‖AᵀXA − X + Q‖ / (‖A‖²‖X‖ + ‖X‖ + ‖Q‖)`.

use nalgebra::DMatrix;

use super::checks;
use super::{LinalgError, Result};

/// Largest state dimension accepted by the Kronecker-product solvers.
pub const MAX_KRONECKER_DIM: usize = 16;

/// Accepted relative residual of a Lyapunov solve.
const LYAPUNOV_RESIDUAL_TOLERANCE: f64 = 1e-10;

/// Solution of a Lyapunov equation.
#[derive(Debug, Clone, PartialEq)]
pub struct Lyapunov {
    /// The symmetric solution `X`.
    pub x: DMatrix<f64>,
    /// Relative residual as defined in the module docs.
    pub residual_relative: f64,
}

/// Solves `AᵀX + XA + Q = 0` for symmetric `X` (`Q` must be symmetric).
///
/// # Errors
/// Shape errors, `NonFinite`, `NotSymmetric` (Q), `TooLarge` (`n > MAX_KRONECKER_DIM`),
/// `Singular` (an eigenvalue pair with `λᵢ + λⱼ = 0`), `ResidualTooLarge` (relative residual
/// above 1e-10).
pub fn lyap_continuous(a: &DMatrix<f64>, q: &DMatrix<f64>) -> Result<Lyapunov> {
    let q = validate(a, q, "lyap_continuous")?;
    let x = solve_continuous(a, &q, true)?;
    let residual_relative = residual_continuous(a, &q, &x);
    accept(x, residual_relative, "lyap_continuous")
}

/// Solves `AᵀXA − X + Q = 0` for symmetric `X` (`Q` must be symmetric).
///
/// # Errors
/// Shape errors, `NonFinite`, `NotSymmetric` (Q), `TooLarge` (`n > MAX_KRONECKER_DIM`),
/// `Singular` (an eigenvalue pair with `λᵢλⱼ = 1`), `ResidualTooLarge` (relative residual
/// above 1e-10).
pub fn lyap_discrete(a: &DMatrix<f64>, q: &DMatrix<f64>) -> Result<Lyapunov> {
    let q = validate(a, q, "lyap_discrete")?;
    let x = solve_discrete(a, &q, true)?;
    let residual_relative = residual_discrete(a, &q, &x);
    accept(x, residual_relative, "lyap_discrete")
}

fn validate(a: &DMatrix<f64>, q: &DMatrix<f64>, what: &'static str) -> Result<DMatrix<f64>> {
    let n = checks::square(a, what)?;
    checks::shape(q, n, n, what)?;
    checks::finite(a, what)?;
    checks::finite(q, what)?;
    checks::symmetric(q, what)
}

fn accept(x: DMatrix<f64>, residual_relative: f64, what: &'static str) -> Result<Lyapunov> {
    if residual_relative.is_nan() || residual_relative > LYAPUNOV_RESIDUAL_TOLERANCE {
        return Err(LinalgError::ResidualTooLarge {
            what,
            residual: residual_relative,
            tolerance: LYAPUNOV_RESIDUAL_TOLERANCE,
        });
    }
    Ok(Lyapunov {
        x,
        residual_relative,
    })
}

/// Kronecker solve of `AᵀX + XA + Q = 0` (no input validation beyond size; symmetrised).
///
/// With `guarded`, a numerically singular operator (pivot ratio ≤ n²·ε) is an error;
/// without, only an exactly singular one is (for callers that verify the result).
pub(crate) fn solve_continuous(
    a: &DMatrix<f64>,
    q: &DMatrix<f64>,
    guarded: bool,
) -> Result<DMatrix<f64>> {
    let n = size_ok(a, "Lyapunov (continuous)")?;
    let at = a.transpose();
    let ident = DMatrix::<f64>::identity(n, n);
    let op = ident.kronecker(&at) + at.kronecker(&ident);
    solve_vec(&op, q, n, guarded, "Lyapunov operator I⊗Aᵀ + Aᵀ⊗I")
}

/// Kronecker solve of `AᵀXA − X + Q = 0` (no input validation beyond size; symmetrised).
///
/// `guarded` as in [`solve_continuous`].
pub(crate) fn solve_discrete(
    a: &DMatrix<f64>,
    q: &DMatrix<f64>,
    guarded: bool,
) -> Result<DMatrix<f64>> {
    let n = size_ok(a, "Lyapunov (discrete)")?;
    let at = a.transpose();
    let op = at.kronecker(&at) - DMatrix::<f64>::identity(n * n, n * n);
    solve_vec(&op, q, n, guarded, "Stein operator Aᵀ⊗Aᵀ − I")
}

fn size_ok(a: &DMatrix<f64>, what: &'static str) -> Result<usize> {
    let n = checks::square(a, what)?;
    if n > MAX_KRONECKER_DIM {
        return Err(LinalgError::TooLarge {
            what,
            n,
            max: MAX_KRONECKER_DIM,
        });
    }
    Ok(n)
}

fn solve_vec(
    op: &DMatrix<f64>,
    q: &DMatrix<f64>,
    n: usize,
    guarded: bool,
    what: &'static str,
) -> Result<DMatrix<f64>> {
    checks::shape(q, n, n, what)?;
    let rhs = DMatrix::from_column_slice(n * n, 1, (-q).as_slice());
    let v = if guarded {
        checks::solve(op, &rhs, what)?
    } else {
        checks::solve_unguarded(op, &rhs, what)?
    };
    let x = DMatrix::from_column_slice(n, n, v.as_slice());
    Ok(checks::symmetrize(&x))
}

/// Relative residual of `AᵀX + XA + Q = 0`.
pub(crate) fn residual_continuous(a: &DMatrix<f64>, q: &DMatrix<f64>, x: &DMatrix<f64>) -> f64 {
    let res = a.transpose() * x + x * a + q;
    checks::ratio(res.norm(), 2.0 * a.norm() * x.norm() + q.norm())
}

/// Relative residual of `AᵀXA − X + Q = 0`.
pub(crate) fn residual_discrete(a: &DMatrix<f64>, q: &DMatrix<f64>, x: &DMatrix<f64>) -> f64 {
    let res = a.transpose() * x * a - x + q;
    let nx = x.norm();
    checks::ratio(res.norm(), a.norm_squared() * nx + nx + q.norm())
}
