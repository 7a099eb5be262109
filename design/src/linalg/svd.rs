//! Singular value decomposition by one-sided Jacobi rotations (Hestenes' method).
//!
//! Used for numerical rank decisions and least-squares solves. It replaces nalgebra's
//! bidiagonal-QR `SVD`, whose `try_new` was measured to lose accuracy on moderately
//! ill-conditioned matrices (reconstruction errors around `1e-5` relative). One-sided Jacobi
//! orthogonalises the columns of `A` by plane rotations `A ← A·J` until every pair is
//! orthogonal to working precision; it is simple, backward stable and known for its high
//! relative accuracy on small singular values (Demmel & Veselić 1992). The matrix is scaled
//! by its largest entry first so that squared column norms cannot overflow.

use nalgebra::DMatrix;

use super::{LinalgError, Result};

/// Jacobi sweeps allowed (convergence is quadratic; a handful of sweeps is typical).
const MAX_SWEEPS: usize = 80;

/// Thin SVD `A = U·diag(s)·Vᵀ` of an `m × n` matrix, `k = min(m, n)`.
pub(crate) struct Svd {
    /// `m × k` left singular vectors. Columns belonging to singular values at rounding level
    /// (`≲ ε‖A‖_F`) are not reliable (zero for exactly zero singular values).
    pub u: DMatrix<f64>,
    /// The `k` singular values, descending.
    pub s: Vec<f64>,
    /// `n × k` right singular vectors (same caveat as `u`).
    pub v: DMatrix<f64>,
}

/// Thin SVD of a non-empty finite matrix.
pub(crate) fn svd(a: &DMatrix<f64>, what: &'static str) -> Result<Svd> {
    if a.is_empty() {
        return Err(LinalgError::Empty { what });
    }
    if a.nrows() < a.ncols() {
        let t = svd_tall(&a.transpose(), what)?;
        return Ok(Svd {
            u: t.v,
            s: t.s,
            v: t.u,
        });
    }
    svd_tall(a, what)
}

/// Singular values (descending) of a non-empty finite matrix.
pub(crate) fn singular_values(a: &DMatrix<f64>, what: &'static str) -> Result<Vec<f64>> {
    Ok(svd(a, what)?.s)
}

fn svd_tall(a: &DMatrix<f64>, what: &'static str) -> Result<Svd> {
    let (m, n) = a.shape();
    let scale = a.amax();
    if !scale.is_finite() {
        return Err(LinalgError::NonFinite { what });
    }
    if scale == 0.0 {
        return Ok(Svd {
            u: DMatrix::zeros(m, n),
            s: vec![0.0; n],
            v: DMatrix::identity(n, n),
        });
    }
    let mut u = a / scale;
    let mut v = DMatrix::<f64>::identity(n, n);
    // Pairs count as orthogonal when |u_pᵀu_q| ≤ tol·‖u_p‖‖u_q‖; `tol` sits above the
    // rounding noise of the computed dot product, O(m·ε)·‖u_p‖‖u_q‖.
    let tol = 4.0 * (m as f64) * f64::EPSILON;
    // Columns below ε·‖A‖_F are rounding noise (a numerically dependent column); rotating
    // them cannot make progress, so they are left alone and reported as tiny singular values.
    let negligible = (f64::EPSILON * u.norm()).powi(2);
    let mut converged = false;
    for _ in 0..MAX_SWEEPS {
        let mut rotated = false;
        for p in 0..n {
            for q in (p + 1)..n {
                let alpha = u.column(p).norm_squared();
                let beta = u.column(q).norm_squared();
                let gamma = u.column(p).dot(&u.column(q));
                if alpha <= negligible
                    || beta <= negligible
                    || gamma.abs() <= tol * (alpha * beta).sqrt()
                {
                    continue;
                }
                rotated = true;
                let zeta = (beta - alpha) / (2.0 * gamma);
                let t = zeta.signum() / (zeta.abs() + (1.0 + zeta * zeta).sqrt());
                let c = 1.0 / (1.0 + t * t).sqrt();
                let s = c * t;
                rotate(&mut u, p, q, c, s);
                rotate(&mut v, p, q, c, s);
            }
        }
        if !rotated {
            converged = true;
            break;
        }
    }
    if !converged {
        return Err(LinalgError::NotConverged {
            what,
            iterations: MAX_SWEEPS,
            residual: f64::NAN,
        });
    }
    let norms: Vec<f64> = u.column_iter().map(|c| c.norm()).collect();
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&i, &j| {
        let (ni, nj) = (norms.get(i).copied(), norms.get(j).copied());
        nj.unwrap_or(0.0).total_cmp(&ni.unwrap_or(0.0))
    });
    let mut u_sorted = DMatrix::<f64>::zeros(m, n);
    let mut v_sorted = DMatrix::<f64>::zeros(n, n);
    let mut s = Vec::with_capacity(n);
    for (dst, &src) in order.iter().enumerate() {
        let sigma = norms.get(src).copied().unwrap_or(0.0);
        if sigma > 0.0 {
            u_sorted.column_mut(dst).copy_from(&(u.column(src) / sigma));
        }
        v_sorted.column_mut(dst).copy_from(&v.column(src));
        s.push(sigma * scale);
    }
    Ok(Svd {
        u: u_sorted,
        s,
        v: v_sorted,
    })
}

/// Columns `p`, `q` of `m` ← `[c·m_p − s·m_q, s·m_p + c·m_q]`.
fn rotate(m: &mut DMatrix<f64>, p: usize, q: usize, c: f64, s: f64) {
    for i in 0..m.nrows() {
        let (x, y) = (m[(i, p)], m[(i, q)]);
        m[(i, p)] = c * x - s * y;
        m[(i, q)] = s * x + c * y;
    }
}

impl Svd {
    /// Minimum-norm least-squares solution of `A·X = B`, ignoring singular values `≤ tol`.
    pub(crate) fn solve(&self, b: &DMatrix<f64>, tol: f64) -> DMatrix<f64> {
        let utb = self.u.transpose() * b;
        let mut scaled = DMatrix::<f64>::zeros(utb.nrows(), utb.ncols());
        for (i, sigma) in self.s.iter().enumerate() {
            if *sigma > tol {
                scaled.row_mut(i).copy_from(&(utb.row(i) / *sigma));
            }
        }
        &self.v * scaled
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    struct Rng(u64);
    impl Rng {
        fn next(&mut self) -> f64 {
            self.0 ^= self.0 << 13;
            self.0 ^= self.0 >> 7;
            self.0 ^= self.0 << 17;
            (self.0 >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        }
    }

    /// `Q` factor of a random matrix (orthonormal columns).
    fn orthonormal(rng: &mut Rng, rows: usize, cols: usize) -> DMatrix<f64> {
        DMatrix::from_fn(rows, cols, |_, _| rng.next()).qr().q()
    }

    #[test]
    fn recovers_prescribed_singular_values_and_reconstructs() {
        let mut rng = Rng(31);
        for trial in 0..400 {
            let k = 1 + trial % 5;
            let m = k + trial % 4;
            let decay = 10f64.powi(-((trial % 7) as i32));
            let sigma: Vec<f64> = (0..k).map(|i| 3.0 * decay.powi(i as i32)).collect();
            let a = orthonormal(&mut rng, m, k)
                * DMatrix::from_diagonal(&nalgebra::DVector::from_vec(sigma.clone()))
                * orthonormal(&mut rng, k, k).transpose();
            for mat in [a.clone(), a.transpose()] {
                let d = svd(&mat, "test").unwrap();
                for (got, want) in d.s.iter().zip(&sigma) {
                    // absolute accuracy O(ε‖A‖) is what any backward-stable SVD guarantees
                    assert!((got - want).abs() <= 1e-14 * sigma[0], "{got} vs {want}");
                }
                let rec = &d.u
                    * DMatrix::from_diagonal(&nalgebra::DVector::from_vec(d.s.clone()))
                    * d.v.transpose();
                assert!((&rec - &mat).norm() <= 1e-14 * mat.norm());
                // Singular vectors are meaningful for singular values above rounding level.
                let r = d.s.iter().filter(|&&x| x > 1e-12 * d.s[0]).count();
                for w in [&d.u, &d.v] {
                    let lead = w.columns(0, r);
                    let gram = lead.transpose() * lead;
                    assert!((gram - DMatrix::identity(r, r)).amax() < 1e-13);
                }
            }
        }
    }

    #[test]
    fn least_squares_matches_normal_equations() {
        let mut rng = Rng(5);
        let a = DMatrix::from_fn(7, 3, |_, _| rng.next());
        let b = DMatrix::from_fn(7, 2, |_, _| rng.next());
        let x = svd(&a, "test").unwrap().solve(&b, 0.0);
        let normal = a.transpose() * (&a * &x - &b);
        assert!(normal.amax() < 1e-14);
    }

    #[test]
    fn zero_and_rank_deficient() {
        let d = svd(&DMatrix::zeros(3, 2), "test").unwrap();
        assert_eq!(d.s, vec![0.0, 0.0]);
        let a = DMatrix::from_row_slice(3, 3, &[1.0, 2.0, 3.0, 2.0, 4.0, 6.0, 1.0, 0.0, 1.0]);
        let d = svd(&a, "test").unwrap();
        assert!(d.s[2] < 1e-14 * d.s[0], "{:?}", d.s);
        assert!(matches!(
            svd(&DMatrix::zeros(0, 3), "test"),
            Err(LinalgError::Empty { .. })
        ));
    }
}
