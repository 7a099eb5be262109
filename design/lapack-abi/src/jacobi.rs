//! Jacobi methods for the symmetric eigenproblem and the SVD.
//!
//! nalgebra 0.35's own `SVD` returns wrong singular values for some inputs when singular
//! vectors are requested (dimforge/nalgebra#1172: e.g. the 3×5 all-ones matrix gives
//! σ₁ = 4.54 instead of √15, and the result depends on `eps`), and its `SymmetricEigen`
//! has had similar reports (#1109). Clarabel's PSD cone trusts these decompositions
//! every iteration, so both are done here with the classic Jacobi methods, which are
//! simple, unconditionally convergent and accurate to a few ulps of ‖A‖. nalgebra still
//! provides storage, column dot products and norms. Sizes in clarabel's SDPs are the
//! PSD block orders, so the O(n³)-per-sweep cost is irrelevant.

use nalgebra::DMatrix;

/// Sweeps after which a decomposition is declared non-convergent (Jacobi converges
/// quadratically; well under 20 sweeps are needed in practice).
const MAX_SWEEPS: usize = 80;

/// Below this (on data scaled to max |entry| = 1) an off-diagonal entry or column inner
/// product is negligible for any purpose, which guarantees termination.
const TINY: f64 = f64::EPSILON * f64::EPSILON * 1e-3;

/// Tangent of the smaller Jacobi rotation angle solving `t² + 2ζt − 1 = 0`.
fn rotation_tangent(zeta: f64) -> f64 {
    if zeta.abs() > 1e150 {
        0.5 / zeta
    } else {
        let sign = if zeta >= 0.0 { 1.0 } else { -1.0 };
        sign / (zeta.abs() + (zeta * zeta + 1.0).sqrt())
    }
}

/// Rotates columns `p`, `q` of `m`: `(m_p, m_q) ← (c·m_p − s·m_q, s·m_p + c·m_q)`.
fn rotate_columns(m: &mut DMatrix<f64>, p: usize, q: usize, c: f64, s: f64) {
    for k in 0..m.nrows() {
        let (mp, mq) = (m[(k, p)], m[(k, q)]);
        m[(k, p)] = c * mp - s * mq;
        m[(k, q)] = s * mp + c * mq;
    }
}

/// Eigen-decomposition of a symmetric matrix (cyclic two-sided Jacobi): returns the
/// eigenvalues (unordered) and the orthogonal matrix whose columns are the matching
/// eigenvectors, or `None` if it did not converge. `a` must be symmetric and finite.
pub(crate) fn symmetric_eigen(mut a: DMatrix<f64>) -> Option<(Vec<f64>, DMatrix<f64>)> {
    let n = a.nrows();
    let mut v = DMatrix::identity(n, n);
    let scale = a.amax();
    if scale == 0.0 || n <= 1 {
        return Some((a.diagonal().iter().copied().collect(), v));
    }
    a /= scale;
    let mut converged = false;
    for _ in 0..MAX_SWEEPS {
        let mut rotated = false;
        for p in 0..n {
            for q in p + 1..n {
                let apq = a[(p, q)];
                let (app, aqq) = (a[(p, p)], a[(q, q)]);
                if apq.abs() <= TINY || apq.abs() <= f64::EPSILON * (app * aqq).abs().sqrt() {
                    continue;
                }
                rotated = true;
                let t = rotation_tangent((aqq - app) / (2.0 * apq));
                let c = 1.0 / (t * t + 1.0).sqrt();
                let s = t * c;
                for k in 0..n {
                    if k == p || k == q {
                        continue;
                    }
                    let (akp, akq) = (a[(k, p)], a[(k, q)]);
                    let (nkp, nkq) = (c * akp - s * akq, s * akp + c * akq);
                    a[(k, p)] = nkp;
                    a[(p, k)] = nkp;
                    a[(k, q)] = nkq;
                    a[(q, k)] = nkq;
                }
                a[(p, p)] = app - t * apq;
                a[(q, q)] = aqq + t * apq;
                a[(p, q)] = 0.0;
                a[(q, p)] = 0.0;
                rotate_columns(&mut v, p, q, c, s);
            }
        }
        if !rotated {
            converged = true;
            break;
        }
    }
    converged.then(|| (a.diagonal().iter().map(|d| d * scale).collect(), v))
}

/// Economy SVD of a finite `m × n` matrix with `m ≥ n ≥ 1` (one-sided Hestenes Jacobi):
/// returns `(σ, U, V)` with `σ` descending, `U` `m × n` with orthonormal columns and `V`
/// `n × n` orthogonal, `A = U·diag(σ)·Vᵀ`; `None` if it did not converge.
fn svd_tall(a: &DMatrix<f64>) -> Option<(Vec<f64>, DMatrix<f64>, DMatrix<f64>)> {
    let (m, n) = a.shape();
    let scale = a.amax();
    let mut u = if scale > 0.0 { a / scale } else { a.clone() };
    let mut v = DMatrix::identity(n, n);
    let mut converged = false;
    for _ in 0..MAX_SWEEPS {
        let mut rotated = false;
        for p in 0..n {
            for q in p + 1..n {
                let alpha = u.column(p).norm_squared();
                let beta = u.column(q).norm_squared();
                let gamma = u.column(p).dot(&u.column(q));
                if gamma.abs() <= TINY || gamma.abs() <= f64::EPSILON * (alpha * beta).sqrt() {
                    continue;
                }
                rotated = true;
                let t = rotation_tangent((beta - alpha) / (2.0 * gamma));
                let c = 1.0 / (t * t + 1.0).sqrt();
                let s = t * c;
                rotate_columns(&mut u, p, q, c, s);
                rotate_columns(&mut v, p, q, c, s);
            }
        }
        if !rotated {
            converged = true;
            break;
        }
    }
    if !converged {
        return None;
    }
    let norms: Vec<f64> = (0..n).map(|j| u.column(j).norm()).collect();
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&i, &j| norms[j].total_cmp(&norms[i]));
    let sigma: Vec<f64> = order.iter().map(|&j| norms[j] * scale).collect();
    let mut u_out = DMatrix::zeros(m, n);
    let mut v_out = DMatrix::zeros(n, n);
    let mut missing = Vec::new();
    for (dst, &src) in order.iter().enumerate() {
        v_out.set_column(dst, &v.column(src));
        if norms[src] > 0.0 {
            u_out.set_column(dst, &(u.column(src) / norms[src]));
        } else {
            missing.push(dst);
        }
    }
    complete_orthonormal(&mut u_out, &missing);
    Some((sigma, u_out, v_out))
}

/// Fills the columns `missing` of `q` (whose other columns are orthonormal) with unit
/// vectors orthogonal to all the others, taken from the standard basis by Gram–Schmidt
/// (applied twice for stability). These are the left singular vectors of exactly zero
/// singular values, where any orthonormal completion is correct.
fn complete_orthonormal(q: &mut DMatrix<f64>, missing: &[usize]) {
    let m = q.nrows();
    let mut filled: Vec<usize> = (0..q.ncols()).filter(|j| !missing.contains(j)).collect();
    let mut basis = 0..m;
    for &j in missing {
        for i in basis.by_ref() {
            let mut w = nalgebra::DVector::zeros(m);
            w[i] = 1.0;
            for _ in 0..2 {
                for &k in &filled {
                    let proj = q.column(k).dot(&w);
                    w -= q.column(k) * proj;
                }
            }
            let norm = w.norm();
            if norm > 0.5 {
                q.set_column(j, &(w / norm));
                filled.push(j);
                break;
            }
        }
    }
}

/// Economy SVD of a finite `m × n` matrix (`m, n ≥ 1`): `(σ, U, Vᵀ)` with `σ`
/// descending (`min(m, n)` values), `U` `m × min(m, n)`, `Vᵀ` `min(m, n) × n`;
/// `None` if it did not converge.
pub(crate) fn svd(a: &DMatrix<f64>) -> Option<(Vec<f64>, DMatrix<f64>, DMatrix<f64>)> {
    if a.nrows() >= a.ncols() {
        let (s, u, v) = svd_tall(a)?;
        Some((s, u, v.transpose()))
    } else {
        // Aᵀ = U'·Σ·V'ᵀ  ⇒  A = V'·Σ·U'ᵀ.
        let (s, u_t, v_t) = svd_tall(&a.transpose())?;
        Some((s, v_t, u_t.transpose()))
    }
}
