//! Eigenvalues of real square matrices and pole matching.
//!
//! [`eigenvalues`] is a self-contained implementation of the classical EISPACK pipeline:
//!
//! 1. Parlett–Reinsch balancing with powers of two (an exact similarity, no rounding);
//! 2. Householder reduction to upper Hessenberg form (backward stable);
//! 3. the Francis implicit double-shift QR iteration (`hqr`) with small-subdiagonal
//!    deflation and exceptional shifts every ten iterations.
//!
//! It is written here rather than taken from nalgebra's `Schur` because that one can loop
//! without bound on some companion-like matrices and unwraps internally; this version has a
//! hard iteration cap and reports [`LinalgError::NotConverged`] instead. Complex eigenvalues
//! come out as exact conjugate pairs (identical real parts, opposite imaginary parts).
//!
//! [`match_poles`] computes the *bottleneck assignment* distance between two multisets of
//! complex numbers: the smallest `d` such that a one-to-one pairing exists in which every
//! pair is within `d`. It is exact for any size (threshold search over the sorted pairwise
//! distances plus bipartite matching), so it is also correct for conjugate pairs and repeated
//! poles.

use nalgebra::{Complex, DMatrix, DVector};

use super::checks;
use super::{LinalgError, Result};

/// QR iterations allowed per deflation before giving up.
const MAX_QR_ITERATIONS_PER_EIGENVALUE: usize = 100;

/// Balancing sweeps allowed (balancing normally converges in a few).
const MAX_BALANCE_SWEEPS: usize = 100;

/// The eigenvalues of the real square matrix `a`, sorted by real part, then imaginary part.
///
/// # Errors
/// `Empty`/`NotSquare` for bad shapes, `NonFinite` for NaN/∞ entries, `NotConverged` if the
/// QR iteration hits its cap (not observed in practice for finite input).
pub fn eigenvalues(a: &DMatrix<f64>) -> Result<Vec<Complex<f64>>> {
    checks::square(a, "eigenvalues: matrix")?;
    checks::finite(a, "eigenvalues: matrix")?;
    let mut h = a.clone();
    let _ = balance(&mut h);
    hessenberg(&mut h);
    let mut eig = hqr(&h)?;
    sort_poles(&mut eig);
    Ok(eig)
}

/// Largest real part of the eigenvalues of `a` (the spectral abscissa; `< 0` ⇔ Hurwitz).
///
/// # Errors
/// As [`eigenvalues`].
pub fn spectral_abscissa(a: &DMatrix<f64>) -> Result<f64> {
    Ok(eigenvalues(a)?
        .iter()
        .map(|z| z.re)
        .fold(f64::NEG_INFINITY, f64::max))
}

/// Largest modulus of the eigenvalues of `a` (the spectral radius; `< 1` ⇔ Schur stable).
///
/// # Errors
/// As [`eigenvalues`].
pub fn spectral_radius(a: &DMatrix<f64>) -> Result<f64> {
    Ok(eigenvalues(a)?.iter().map(|z| z.norm()).fold(0.0, f64::max))
}

/// Sorts complex numbers by real part, then by imaginary part (total order, deterministic).
pub(crate) fn sort_poles(poles: &mut [Complex<f64>]) {
    poles.sort_by(|x, y| x.re.total_cmp(&y.re).then(x.im.total_cmp(&y.im)));
}

/// Distance between two pole sets under the best one-to-one pairing.
///
/// Returns `min over bijections σ of max_i |actual[i] − requested[σ(i)]|` (bottleneck
/// assignment), which is the natural "all poles are within d" measure and is insensitive to
/// ordering, conjugate pairs and multiplicities. Returns `0` for two empty sets and
/// `f64::INFINITY` when the lengths differ or any entry is non-finite.
pub fn match_poles(actual: &[Complex<f64>], requested: &[Complex<f64>]) -> f64 {
    let cost: Vec<Vec<f64>> = actual
        .iter()
        .map(|a| requested.iter().map(|r| (a - r).norm()).collect())
        .collect();
    bottleneck_assignment(&cost, requested.len()).unwrap_or(f64::INFINITY)
}

/// Bottleneck assignment value for a square cost matrix given as rows (`cols` columns each).
///
/// Returns `None` if the matrix is not square or contains non-finite costs.
pub(crate) fn bottleneck_assignment(cost: &[Vec<f64>], cols: usize) -> Option<f64> {
    let n = cost.len();
    if n != cols || cost.iter().any(|row| row.len() != n) {
        return None;
    }
    if n == 0 {
        return Some(0.0);
    }
    let mut values: Vec<f64> = cost.iter().flatten().copied().collect();
    if values.iter().any(|v| !v.is_finite()) {
        return None;
    }
    values.sort_by(f64::total_cmp);
    values.dedup();
    // Smallest threshold admitting a perfect matching; the largest value always does.
    let (mut lo, mut hi) = (0usize, values.len().checked_sub(1)?);
    while lo < hi {
        let mid = lo + (hi - lo) / 2;
        let threshold = *values.get(mid)?;
        if has_perfect_matching(cost, threshold) {
            hi = mid;
        } else {
            lo = mid + 1;
        }
    }
    values.get(lo).copied()
}

/// Whether the bipartite graph `{(i, j) : cost[i][j] ≤ threshold}` has a perfect matching
/// (Kuhn's augmenting paths).
fn has_perfect_matching(cost: &[Vec<f64>], threshold: f64) -> bool {
    let n = cost.len();
    let mut match_of_col: Vec<Option<usize>> = vec![None; n];
    for row in 0..n {
        let mut visited = vec![false; n];
        if !augment(cost, threshold, row, &mut visited, &mut match_of_col) {
            return false;
        }
    }
    true
}

fn augment(
    cost: &[Vec<f64>],
    threshold: f64,
    row: usize,
    visited: &mut [bool],
    match_of_col: &mut [Option<usize>],
) -> bool {
    let Some(costs) = cost.get(row) else {
        return false;
    };
    for (col, &c) in costs.iter().enumerate() {
        if c > threshold {
            continue;
        }
        match visited.get_mut(col) {
            Some(seen) if !*seen => *seen = true,
            _ => continue,
        }
        let current = match_of_col.get(col).copied().flatten();
        let free = match current {
            None => true,
            Some(other) => augment(cost, threshold, other, visited, match_of_col),
        };
        if free {
            if let Some(slot) = match_of_col.get_mut(col) {
                *slot = Some(row);
            }
            return true;
        }
    }
    false
}

/// The Parlett–Reinsch balancing of `a`: `(D⁻¹·A·D, diag(D))` with `D` a diagonal of powers
/// of two, so the similarity is exact. Certificates use it to condition their LMIs.
pub fn balanced(a: &DMatrix<f64>) -> (DMatrix<f64>, DVector<f64>) {
    let mut b = a.clone();
    let d = balance(&mut b);
    (b, d)
}

/// Parlett–Reinsch balancing `A ← D⁻¹·A·D` with `D` a diagonal of powers of two; returns
/// `diag(D)`.
fn balance(a: &mut DMatrix<f64>) -> DVector<f64> {
    const RADIX: f64 = 2.0;
    const RADIX2: f64 = RADIX * RADIX;
    const F_MAX: f64 = 1e150;
    let n = a.nrows();
    let mut scale = DVector::from_element(n, 1.0);
    for _ in 0..MAX_BALANCE_SWEEPS {
        let mut converged = true;
        for i in 0..n {
            let mut c = 0.0;
            let mut r = 0.0;
            for j in 0..n {
                if j != i {
                    c += a[(j, i)].abs();
                    r += a[(i, j)].abs();
                }
            }
            if c == 0.0 || r == 0.0 {
                continue;
            }
            let s = c + r;
            let mut f = 1.0;
            let g = r / RADIX;
            while c < g && f < F_MAX {
                f *= RADIX;
                c *= RADIX2;
            }
            let g = r * RADIX;
            while c >= g && f > 1.0 / F_MAX {
                f /= RADIX;
                c /= RADIX2;
            }
            if (c + r) / f < 0.95 * s {
                converged = false;
                let mut row = a.row_mut(i);
                row /= f;
                let mut col = a.column_mut(i);
                col *= f;
                scale[i] *= f;
            }
        }
        if converged {
            break;
        }
    }
    scale
}

/// In-place Householder reduction to upper Hessenberg form (entries below the subdiagonal
/// are set to exactly zero).
fn hessenberg(h: &mut DMatrix<f64>) {
    let n = h.nrows();
    for k in 0..n.saturating_sub(2) {
        let x = h.view((k + 1, k), (n - k - 1, 1)).clone_owned();
        let alpha_abs = x.norm();
        if alpha_abs == 0.0 {
            continue;
        }
        let x0 = x[(0, 0)];
        let alpha = if x0 >= 0.0 { -alpha_abs } else { alpha_abs };
        let mut v = x;
        v[(0, 0)] -= alpha;
        let vnorm2 = v.norm_squared();
        if vnorm2 == 0.0 {
            continue;
        }
        let beta = 2.0 / vnorm2;
        // Left: rows k+1.., columns k..
        {
            let mut block = h.view_mut((k + 1, k), (n - k - 1, n - k));
            let w = v.transpose() * &block; // 1 × (n−k)
            block -= &v * w * beta;
        }
        // Right: all rows, columns k+1..
        {
            let mut block = h.view_mut((0, k + 1), (n, n - k - 1));
            let w = &block * &v; // n × 1
            block -= w * v.transpose() * beta;
        }
        h[(k + 1, k)] = alpha;
        for i in (k + 2)..n {
            h[(i, k)] = 0.0;
        }
    }
}

/// 1-based scratch storage for the Hessenberg QR iteration, mirroring the classical
/// formulation; out-of-range reads yield NaN (caught later) and writes are ignored, so no
/// indexing can panic.
struct Work {
    w: usize,
    d: Vec<f64>,
}

impl Work {
    fn get(&self, i: usize, j: usize) -> f64 {
        self.d.get(i * self.w + j).copied().unwrap_or(f64::NAN)
    }
    fn set(&mut self, i: usize, j: usize, v: f64) {
        if let Some(x) = self.d.get_mut(i * self.w + j) {
            *x = v;
        }
    }
    fn sub(&mut self, i: usize, j: usize, v: f64) {
        let old = self.get(i, j);
        self.set(i, j, old - v);
    }
}

/// `|a|` with the sign of `b` (`b ≥ 0` ⇒ positive), as Fortran's `SIGN`.
fn sign(a: f64, b: f64) -> f64 {
    if b >= 0.0 { a.abs() } else { -a.abs() }
}

/// Eigenvalues of an upper Hessenberg matrix by the Francis double-shift QR iteration
/// (EISPACK `hqr`).
#[allow(clippy::many_single_char_names)]
fn hqr(h: &DMatrix<f64>) -> Result<Vec<Complex<f64>>> {
    let n = h.nrows();
    let mut a = Work {
        w: n + 1,
        d: vec![0.0; (n + 1) * (n + 1)],
    };
    let mut anorm = 0.0;
    for i in 0..n {
        for j in i.saturating_sub(1)..n {
            let v = h[(i, j)];
            a.set(i + 1, j + 1, v);
            anorm += v.abs();
        }
    }
    let mut wr = vec![0.0; n + 1];
    let mut wi = vec![0.0; n + 1];
    let mut t = 0.0;
    let mut nn = n;
    while nn >= 1 {
        let mut its = 0usize;
        loop {
            // Look for a single small subdiagonal element.
            let mut l = nn;
            while l >= 2 {
                let mut s = a.get(l - 1, l - 1).abs() + a.get(l, l).abs();
                if s == 0.0 {
                    s = anorm;
                }
                if a.get(l, l - 1).abs() <= f64::EPSILON * s {
                    a.set(l, l - 1, 0.0);
                    break;
                }
                l -= 1;
            }
            let mut x = a.get(nn, nn);
            if l == nn {
                // One root found.
                set(&mut wr, nn, x + t);
                set(&mut wi, nn, 0.0);
                nn -= 1;
                break;
            }
            let mut y = a.get(nn - 1, nn - 1);
            let mut w = a.get(nn, nn - 1) * a.get(nn - 1, nn);
            if l == nn - 1 {
                // Two roots found.
                let p = 0.5 * (y - x);
                let q = p * p + w;
                let z = q.abs().sqrt();
                x += t;
                if q >= 0.0 {
                    let z = p + sign(z, p);
                    set(&mut wr, nn - 1, x + z);
                    set(&mut wr, nn, if z != 0.0 { x - w / z } else { x + z });
                    set(&mut wi, nn - 1, 0.0);
                    set(&mut wi, nn, 0.0);
                } else {
                    set(&mut wr, nn - 1, x + p);
                    set(&mut wr, nn, x + p);
                    set(&mut wi, nn - 1, -z);
                    set(&mut wi, nn, z);
                }
                nn -= 2;
                break;
            }
            // No roots found yet: a double-shift QR sweep on rows/columns l..nn.
            if its >= MAX_QR_ITERATIONS_PER_EIGENVALUE {
                return Err(LinalgError::NotConverged {
                    what: "eigenvalues (Hessenberg QR)",
                    iterations: its,
                    residual: a.get(nn, nn - 1).abs(),
                });
            }
            if its > 0 && its.is_multiple_of(10) {
                // Exceptional shift.
                t += x;
                for i in 1..=nn {
                    a.sub(i, i, x);
                }
                let s = a.get(nn, nn - 1).abs() + a.get(nn - 1, nn - 2).abs();
                x = 0.75 * s;
                y = x;
                w = -0.4375 * s * s;
            }
            its += 1;
            // Form the shift and look for two consecutive small subdiagonal elements.
            let mut m = nn - 2;
            let (mut p, mut q, mut r);
            let mut z;
            loop {
                z = a.get(m, m);
                let rr = x - z;
                let ss = y - z;
                p = (rr * ss - w) / a.get(m + 1, m) + a.get(m, m + 1);
                q = a.get(m + 1, m + 1) - z - rr - ss;
                r = a.get(m + 2, m + 1);
                let s = p.abs() + q.abs() + r.abs();
                if s != 0.0 {
                    p /= s;
                    q /= s;
                    r /= s;
                }
                if m == l {
                    break;
                }
                let u = a.get(m, m - 1).abs() * (q.abs() + r.abs());
                let v = p.abs() * (a.get(m - 1, m - 1).abs() + z.abs() + a.get(m + 1, m + 1).abs());
                if u <= f64::EPSILON * v {
                    break;
                }
                m -= 1;
            }
            for i in (m + 2)..=nn {
                a.set(i, i - 2, 0.0);
                if i != m + 2 {
                    a.set(i, i - 3, 0.0);
                }
            }
            // Double QR step on rows l..nn and columns m..nn.
            for k in m..nn {
                if k != m {
                    p = a.get(k, k - 1);
                    q = a.get(k + 1, k - 1);
                    r = if k != nn - 1 {
                        a.get(k + 2, k - 1)
                    } else {
                        0.0
                    };
                    x = p.abs() + q.abs() + r.abs();
                    if x != 0.0 {
                        p /= x;
                        q /= x;
                        r /= x;
                    }
                }
                let s = sign((p * p + q * q + r * r).sqrt(), p);
                if s == 0.0 {
                    continue;
                }
                if k == m {
                    if l != m {
                        let v = a.get(k, k - 1);
                        a.set(k, k - 1, -v);
                    }
                } else {
                    a.set(k, k - 1, -s * x);
                }
                p += s;
                x = p / s;
                y = q / s;
                z = r / s;
                q /= p;
                r /= p;
                for j in k..=nn {
                    p = a.get(k, j) + q * a.get(k + 1, j);
                    if k != nn - 1 {
                        p += r * a.get(k + 2, j);
                        a.sub(k + 2, j, p * z);
                    }
                    a.sub(k + 1, j, p * y);
                    a.sub(k, j, p * x);
                }
                let mmin = nn.min(k + 3);
                for i in l..=mmin {
                    p = x * a.get(i, k) + y * a.get(i, k + 1);
                    if k != nn - 1 {
                        p += z * a.get(i, k + 2);
                        a.sub(i, k + 2, p * r);
                    }
                    a.sub(i, k + 1, p * q);
                    a.sub(i, k, p);
                }
            }
        }
    }
    let eig: Vec<Complex<f64>> = wr
        .iter()
        .zip(wi.iter())
        .skip(1)
        .map(|(&re, &im)| Complex::new(re, im))
        .collect();
    if eig.len() != n || eig.iter().any(|z| !z.re.is_finite() || !z.im.is_finite()) {
        return Err(LinalgError::NotConverged {
            what: "eigenvalues (Hessenberg QR produced non-finite values)",
            iterations: 0,
            residual: f64::NAN,
        });
    }
    Ok(eig)
}

fn set(v: &mut [f64], i: usize, x: f64) {
    if let Some(slot) = v.get_mut(i) {
        *slot = x;
    }
}
