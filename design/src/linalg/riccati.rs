//! Algebraic Riccati equations and linear-quadratic regulators.
//!
//! ## Equations
//!
//! ```text
//! CARE:  AᵀX + XA − XBR⁻¹BᵀX + Q = 0,                    K = R⁻¹BᵀX,           A − BK Hurwitz
//! DARE:  AᵀXA − X − AᵀXB(R + BᵀXB)⁻¹BᵀXA + Q = 0,       K = (R + BᵀXB)⁻¹BᵀXA,  ρ(A − BK) < 1
//! ```
//!
//! with `Q` symmetric, `R` symmetric positive definite; the *stabilizing* solution is
//! returned (it exists and is unique, symmetric and `⪰ 0` when `(A, B)` is stabilizable,
//! `Q ⪰ 0` and `(Q, A)` has no unobservable modes on the stability boundary).
//!
//! ## Methods
//!
//! * **CARE**: Newton iteration for the sign function of the Hamiltonian
//!   `H = [[A, −G], [−Q, −Aᵀ]]`, `G = BR⁻¹Bᵀ`, with determinant scaling
//!   `Z ← (Z/c + c Z⁻¹)/2`, `c = |det Z|^{1/2n}` (Byers 1987), re-imposing Hamiltonian
//!   structure after every step. `X` then solves the overdetermined system
//!   `[S₁₂; S₂₂ + I] X = −[S₁₁ + I; S₂₁]` (least squares by SVD), since `[I; X]` spans the
//!   stable invariant subspace `ker(sign(H) + I)`. No initial stabilizing gain is needed.
//! * **DARE**: the structure-preserving doubling algorithm (SDA; Chu, Fan, Lin 2005)
//!   `A ← A(I + GH)⁻¹A`, `G ← G + A(I + GH)⁻¹GAᵀ`, `H ← H + AᵀH(I + GH)⁻¹A` from
//!   `(A, BR⁻¹Bᵀ, Q)`, where `H → X` quadratically (error `O(ρ(A − BK)^{2^k})`). It needs
//!   neither `A` nor an initial gain to be invertible/stabilizing.
//! * **Refinement** (both, for `n ≤` [`super::MAX_KRONECKER_DIM`]): Newton steps in
//!   defect-correction form — Kleinman for CARE (`A_cᵀΔ + ΔA_c = −Res(X)`), Hewer for DARE
//!   (`A_cᵀΔA_c − Δ = −Res(X)`), `A_c = A − BK(X)` — starting from the doubling/sign
//!   solution; a step is kept only if it lowers the residual and does not make a stabilizing
//!   iterate non-stabilizing. This polishes well-conditioned problems to rounding level.
//!
//! On ill-conditioned problems (nearly uncontrollable modes, `‖X‖` many orders above the
//! data) the residual stays small — the methods are backward stable in practice — but the
//! forward error of `X`, and hence the closed-loop poles, degrade with the conditioning.
//!
//! Every iterate is symmetrised. The final solution is accepted only if its relative residual
//! is at most [`RICCATI_RESIDUAL_TOLERANCE`] and the closed loop is stable with the margin
//! [`STABILITY_MARGIN_REL`].
//!
//! ## Relative residual
//!
//! `‖Res(X)‖_F` divided by the norm-product bound of the terms of the equation (Frobenius
//! norms, `G = BR⁻¹Bᵀ`):
//!
//! ```text
//! CARE:  ‖Res‖ / (‖Q‖ + 2‖A‖‖X‖ + ‖G‖‖X‖²)
//! DARE:  ‖Res‖ / (‖Q‖ + ‖X‖ + ‖A‖²‖X‖ + ‖A‖²‖G‖‖X‖²)
//! ```
//!
//! (the DARE's correction term satisfies `0 ⪯ AᵀXB(R+BᵀXB)⁻¹BᵀXA ⪯ AᵀXGXA`). This is a
//! normwise backward-error measure: rounding the exact solution to `f64` already yields a
//! value of order `ε`, whereas dividing by the norms of the individual terms would not be
//! scale-safe when they cancel (ill-conditioned, nearly uncontrollable problems). It is `0`
//! when the residual is exactly zero.

use nalgebra::{Complex, DMatrix};

use super::checks;
use super::eigen::eigenvalues;
use super::lyapunov::{MAX_KRONECKER_DIM, solve_continuous, solve_discrete};
use super::svd::svd;
use super::{LinalgError, Result};

/// Largest accepted relative residual of a Riccati solution.
pub const RICCATI_RESIDUAL_TOLERANCE: f64 = 1e-10;

/// Required stability margin of the closed loop, relative to `max(1, ‖A − BK‖_F)`:
/// continuous `max Re λ < −STABILITY_MARGIN_REL·max(1, ‖A_c‖)`, discrete
/// `ρ < 1 − STABILITY_MARGIN_REL·max(1, ‖A_c‖)`.
pub const STABILITY_MARGIN_REL: f64 = 1e-10;

const MAX_SIGN_ITERATIONS: usize = 100;
const MAX_SDA_ITERATIONS: usize = 100;
const MAX_REFINEMENT_STEPS: usize = 10;
/// Convergence threshold on the relative change of the sign / doubling iterates.
const ITERATION_TOLERANCE: f64 = 1e-13;
/// Below this relative change, an iteration that stops contracting has reached rounding level.
const STAGNATION_THRESHOLD: f64 = 1e-8;

/// Stabilizing solution of an algebraic Riccati equation.
#[derive(Debug, Clone, PartialEq)]
pub struct Riccati {
    /// The symmetric stabilizing solution `X`.
    pub x: DMatrix<f64>,
    /// The associated gain `K` (`m × n`, convention `u = −K·x`).
    pub gain: DMatrix<f64>,
    /// Eigenvalues of `A − B·K`, sorted by real then imaginary part.
    pub closed_loop_poles: Vec<Complex<f64>>,
    /// Relative residual as defined in the module docs.
    pub residual_relative: f64,
    /// Sign-function (CARE) or doubling (DARE) iterations performed.
    pub iterations: usize,
    /// Newton refinement steps accepted after the main iteration.
    pub refinement_steps: usize,
}

struct Problem {
    a: DMatrix<f64>,
    b: DMatrix<f64>,
    q: DMatrix<f64>,
    r: DMatrix<f64>,
    /// `G = B R⁻¹ Bᵀ` (symmetric).
    g: DMatrix<f64>,
    n: usize,
}

fn validate(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    what: &'static str,
) -> Result<Problem> {
    let n = checks::square(a, what)?;
    let m = checks::rows(b, n, what)?;
    checks::shape(q, n, n, what)?;
    checks::shape(r, m, m, what)?;
    for mat in [a, b, q, r] {
        checks::finite(mat, what)?;
    }
    let q = checks::symmetric(q, what)?;
    let r = checks::symmetric(r, what)?;
    let chol = checks::cholesky(&r, what)?;
    let rinv_bt = chol.solve(&b.transpose());
    let g = checks::symmetrize(&(b * rinv_bt));
    checks::finite(&g, what)?;
    Ok(Problem {
        a: a.clone(),
        b: b.clone(),
        q,
        r,
        g,
        n,
    })
}

/// Stabilizing solution of the continuous-time algebraic Riccati equation.
///
/// `a`: `n × n`, `b`: `n × m`, `q`: `n × n` symmetric, `r`: `m × m` symmetric positive definite.
///
/// # Errors
/// Shape/finiteness errors, `NotSymmetric`, `NotPositiveDefinite` (R),
/// `NoStabilizingSolution` (Hamiltonian eigenvalues on/near the imaginary axis, or the
/// result does not stabilize), `NotConverged` (iteration cap or residual above
/// [`RICCATI_RESIDUAL_TOLERANCE`]).
pub fn care(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
) -> Result<Riccati> {
    const WHAT: &str = "care";
    let p = validate(a, b, q, r, WHAT)?;
    let n = p.n;
    let mut h = DMatrix::<f64>::zeros(2 * n, 2 * n);
    h.view_mut((0, 0), (n, n)).copy_from(&p.a);
    h.view_mut((0, n), (n, n)).copy_from(&(-&p.g));
    h.view_mut((n, 0), (n, n)).copy_from(&(-&p.q));
    h.view_mut((n, n), (n, n)).copy_from(&(-p.a.transpose()));
    let (sign, iterations) = hamiltonian_sign(&h, n)?;

    // [S12; S22 + I] X = −[S11 + I; S21]
    let ident = DMatrix::<f64>::identity(n, n);
    let mut lhs = DMatrix::<f64>::zeros(2 * n, n);
    lhs.view_mut((0, 0), (n, n))
        .copy_from(&sign.view((0, n), (n, n)));
    lhs.view_mut((n, 0), (n, n))
        .copy_from(&(sign.view((n, n), (n, n)) + &ident));
    let mut rhs = DMatrix::<f64>::zeros(2 * n, n);
    rhs.view_mut((0, 0), (n, n))
        .copy_from(&(-(sign.view((0, 0), (n, n)) + &ident)));
    rhs.view_mut((n, 0), (n, n))
        .copy_from(&(-sign.view((n, 0), (n, n))));
    let x0 = least_squares(&lhs, &rhs, WHAT)?;
    let x0 = checks::symmetrize(&x0);

    let (x, rel, steps) = refine(&p, x0, care_residual, false, |p, x, res| {
        let ac = &p.a - &p.g * x;
        solve_continuous(&ac, res, false)
    });
    finish(&p, x, rel, iterations, steps, false, WHAT)
}

/// Stabilizing solution of the discrete-time algebraic Riccati equation.
///
/// `a`: `n × n`, `b`: `n × m`, `q`: `n × n` symmetric, `r`: `m × m` symmetric positive definite.
///
/// # Errors
/// Shape/finiteness errors, `NotSymmetric`, `NotPositiveDefinite` (R),
/// `NoStabilizingSolution` (no stabilizing solution / closed loop not Schur stable),
/// `NotConverged` (iteration cap or residual above [`RICCATI_RESIDUAL_TOLERANCE`]).
pub fn dare(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
) -> Result<Riccati> {
    const WHAT: &str = "dare";
    let p = validate(a, b, q, r, WHAT)?;
    let (x0, iterations) = sda(&p, WHAT)?;
    let (x, rel, steps) = refine(&p, x0, dare_residual, true, |p, x, res| {
        let k = dare_gain(p, x)?;
        let ac = &p.a - &p.b * k;
        solve_discrete(&ac, res, false)
    });
    finish(&p, x, rel, iterations, steps, true, WHAT)
}

/// Continuous-time LQR: minimises `∫ xᵀQx + uᵀRu dt` for `ẋ = Ax + Bu`.
///
/// Returns `(K, X)` with `u = −K·x`, `K = R⁻¹BᵀX`, `X` the stabilizing CARE solution;
/// `A − BK` is verified Hurwitz.
///
/// # Errors
/// As [`care`], plus `NotPositiveSemidefinite` when `Q` is not `⪰ 0`.
pub fn lqr(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
) -> Result<(DMatrix<f64>, DMatrix<f64>)> {
    psd_weight(a, q, "lqr: Q")?;
    let ric = care(a, b, q, r)?;
    Ok((ric.gain, ric.x))
}

/// Discrete-time LQR: minimises `Σ xₖᵀQxₖ + uₖᵀRuₖ` for `xₖ₊₁ = A_d xₖ + B_d uₖ`.
///
/// Returns `(K, X)` with `u = −K·x`, `K = (R + BᵀXB)⁻¹BᵀXA`, `X` the stabilizing DARE
/// solution; `A_d − B_dK` is verified Schur stable.
///
/// # Errors
/// As [`dare`], plus `NotPositiveSemidefinite` when `Q` is not `⪰ 0`.
pub fn dlqr(
    ad: &DMatrix<f64>,
    bd: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
) -> Result<(DMatrix<f64>, DMatrix<f64>)> {
    psd_weight(ad, q, "dlqr: Q")?;
    let ric = dare(ad, bd, q, r)?;
    Ok((ric.gain, ric.x))
}

/// Checks that a weight is a finite symmetric positive semidefinite `n × n` matrix.
pub(crate) fn psd_weight(a: &DMatrix<f64>, q: &DMatrix<f64>, what: &'static str) -> Result<()> {
    let n = checks::square(a, what)?;
    checks::shape(q, n, n, what)?;
    checks::finite(q, what)?;
    let q = checks::symmetric(q, what)?;
    checks::positive_semidefinite(&q, what)
}

/// Newton iteration for `sign(H)` of a Hamiltonian `H` with determinant scaling.
fn hamiltonian_sign(h: &DMatrix<f64>, n: usize) -> Result<(DMatrix<f64>, usize)> {
    let dim = 2 * n;
    let mut z = h.clone();
    let mut scaling = true;
    let mut prev_change = f64::INFINITY;
    let mut change = f64::INFINITY;
    for it in 1..=MAX_SIGN_ITERATIONS {
        let lu = z.clone().lu();
        let inv = match lu.try_inverse() {
            Some(inv) if inv.iter().all(|v| v.is_finite()) => inv,
            _ => {
                return Err(LinalgError::NoStabilizingSolution {
                    what: "care",
                    detail: "a sign-function iterate of the Hamiltonian is singular \
                             (eigenvalues on the imaginary axis: (A, B) not stabilizable or \
                             (Q, A) with unobservable imaginary-axis modes)"
                        .into(),
                });
            }
        };
        let c = if scaling {
            let log_det: f64 = lu.u().diagonal().iter().map(|d| d.abs().ln()).sum();
            let c = (log_det / dim as f64).exp();
            if c.is_finite() && c > 0.0 { c } else { 1.0 }
        } else {
            1.0
        };
        let next = hamiltonian_part(&((&z / c + inv * c) * 0.5), n);
        if !next.iter().all(|v| v.is_finite()) {
            return Err(LinalgError::NotConverged {
                what: "care (matrix sign function)",
                iterations: it,
                residual: f64::INFINITY,
            });
        }
        let norm = checks::one_norm(&next);
        change = checks::ratio(checks::one_norm(&(&next - &z)), norm);
        z = next;
        if change < 1e-2 {
            scaling = false;
        }
        if change <= ITERATION_TOLERANCE
            || (change <= STAGNATION_THRESHOLD && change > 0.5 * prev_change)
        {
            return Ok((z, it));
        }
        prev_change = change;
    }
    Err(LinalgError::NotConverged {
        what: "care (matrix sign function; Hamiltonian eigenvalues near the imaginary axis?)",
        iterations: MAX_SIGN_ITERATIONS,
        residual: change,
    })
}

/// Nearest Hamiltonian matrix in the sense of symmetrising `J·Z`:
/// `Z₁₂, Z₂₁` symmetric and `Z₂₂ = −Z₁₁ᵀ`.
fn hamiltonian_part(z: &DMatrix<f64>, n: usize) -> DMatrix<f64> {
    let z11 = z.view((0, 0), (n, n)).clone_owned();
    let z12 = z.view((0, n), (n, n)).clone_owned();
    let z21 = z.view((n, 0), (n, n)).clone_owned();
    let z22 = z.view((n, n), (n, n)).clone_owned();
    let new11 = (&z11 - z22.transpose()) * 0.5;
    let mut out = DMatrix::<f64>::zeros(2 * n, 2 * n);
    out.view_mut((0, 0), (n, n)).copy_from(&new11);
    out.view_mut((0, n), (n, n))
        .copy_from(&checks::symmetrize(&z12));
    out.view_mut((n, 0), (n, n))
        .copy_from(&checks::symmetrize(&z21));
    out.view_mut((n, n), (n, n))
        .copy_from(&(-new11.transpose()));
    out
}

/// Least-squares solution of a full-column-rank overdetermined system by SVD.
fn least_squares(
    lhs: &DMatrix<f64>,
    rhs: &DMatrix<f64>,
    what: &'static str,
) -> Result<DMatrix<f64>> {
    let dec = svd(lhs, what)?;
    let largest = dec.s.first().copied().unwrap_or(0.0);
    let smallest = dec.s.last().copied().unwrap_or(0.0);
    let tol = (lhs.nrows().max(lhs.ncols()) as f64) * f64::EPSILON * largest;
    if smallest.is_nan() || smallest <= tol {
        return Err(LinalgError::NoStabilizingSolution {
            what,
            detail: "the stable invariant subspace of the Hamiltonian is not a graph [I; X] \
                     (rank-deficient projection)"
                .into(),
        });
    }
    let x = dec.solve(rhs, tol);
    checks::finite(&x, what)?;
    Ok(x)
}

/// SDA for the DARE; returns `(X, iterations)`.
fn sda(p: &Problem, what: &'static str) -> Result<(DMatrix<f64>, usize)> {
    let n = p.n;
    let ident = DMatrix::<f64>::identity(n, n);
    let mut ak = p.a.clone();
    let mut gk = p.g.clone();
    let mut hk = p.q.clone();
    let mut prev_change = f64::INFINITY;
    let mut change = f64::INFINITY;
    for it in 1..=MAX_SDA_ITERATIONS {
        let w = &ident + &gk * &hk;
        let mut rhs = DMatrix::<f64>::zeros(n, 2 * n);
        rhs.view_mut((0, 0), (n, n)).copy_from(&ak);
        rhs.view_mut((0, n), (n, n)).copy_from(&gk);
        let y = checks::solve_unguarded(&w, &rhs, "dare (doubling: I + G·H)").map_err(|_| {
            LinalgError::NoStabilizingSolution {
                what,
                detail: "doubling step I + G·H became singular".into(),
            }
        })?;
        let y1 = y.view((0, 0), (n, n)).clone_owned(); // (I + GH)⁻¹ A
        let y2 = y.view((0, n), (n, n)).clone_owned(); // (I + GH)⁻¹ G
        let a_next = &ak * &y1;
        let g_next = checks::symmetrize(&(&gk + &ak * &y2 * ak.transpose()));
        let h_next = checks::symmetrize(&(&hk + ak.transpose() * &hk * &y1));
        if ![&a_next, &g_next, &h_next]
            .iter()
            .all(|m| m.iter().all(|v| v.is_finite()))
        {
            return Err(LinalgError::NotConverged {
                what: "dare (doubling diverged)",
                iterations: it,
                residual: f64::INFINITY,
            });
        }
        change = checks::ratio((&h_next - &hk).norm(), h_next.norm());
        ak = a_next;
        gk = g_next;
        hk = h_next;
        if change <= ITERATION_TOLERANCE
            || (change <= STAGNATION_THRESHOLD && change > 0.5 * prev_change)
        {
            return Ok((hk, it));
        }
        prev_change = change;
    }
    Err(LinalgError::NotConverged {
        what: "dare (doubling; closed-loop poles near the unit circle?)",
        iterations: MAX_SDA_ITERATIONS,
        residual: change,
    })
}

type ResidualFn = fn(&Problem, &DMatrix<f64>) -> Option<(DMatrix<f64>, f64)>;

/// Newton refinement in defect-correction form.
///
/// A step is kept only if it lowers the relative residual and does not turn a stabilizing
/// iterate into a non-stabilizing one (in exact arithmetic Newton–Kleinman/Hewer iterates
/// stay stabilizing; with inexact Lyapunov solves on ill-conditioned problems this guard
/// stops a drift towards another solution branch).
fn refine<F>(
    p: &Problem,
    x0: DMatrix<f64>,
    residual: ResidualFn,
    discrete: bool,
    correction: F,
) -> (DMatrix<f64>, f64, usize)
where
    F: Fn(&Problem, &DMatrix<f64>, &DMatrix<f64>) -> Result<DMatrix<f64>>,
{
    let Some((mut res, mut rel)) = residual(p, &x0) else {
        return (x0, f64::INFINITY, 0);
    };
    let mut x = x0;
    let mut steps = 0;
    if p.n > MAX_KRONECKER_DIM {
        return (x, rel, steps);
    }
    let mut stable = closed_loop(p, &x, discrete).is_ok_and(|cl| cl.stable);
    for _ in 0..MAX_REFINEMENT_STEPS {
        if rel <= 4.0 * f64::EPSILON {
            break;
        }
        let Ok(delta) = correction(p, &x, &res) else {
            break;
        };
        let candidate = checks::symmetrize(&(&x + delta));
        let Some((res_new, rel_new)) = residual(p, &candidate) else {
            break;
        };
        if rel_new >= rel {
            break;
        }
        let candidate_stable = closed_loop(p, &candidate, discrete).is_ok_and(|cl| cl.stable);
        if stable && !candidate_stable {
            break;
        }
        x = candidate;
        res = res_new;
        rel = rel_new;
        stable = candidate_stable;
        steps += 1;
    }
    (x, rel, steps)
}

/// CARE residual `AᵀX + XA − XGX + Q` (symmetrised) and its relative size.
fn care_residual(p: &Problem, x: &DMatrix<f64>) -> Option<(DMatrix<f64>, f64)> {
    let res = checks::symmetrize(&(p.a.transpose() * x + x * &p.a - x * &p.g * x + &p.q));
    let nx = x.norm();
    let rel = checks::ratio(
        res.norm(),
        p.q.norm() + 2.0 * p.a.norm() * nx + p.g.norm() * nx * nx,
    );
    rel.is_finite().then_some((res, rel))
}

/// DARE gain `(R + BᵀXB)⁻¹BᵀXA`.
fn dare_gain(p: &Problem, x: &DMatrix<f64>) -> Result<DMatrix<f64>> {
    let btx = p.b.transpose() * x;
    let s = checks::symmetrize(&(&p.r + &btx * &p.b));
    checks::solve_unguarded(&s, &(btx * &p.a), "dare: R + BᵀXB")
}

/// DARE residual `AᵀXA − X − AᵀXB·K + Q` (symmetrised) and its relative size.
fn dare_residual(p: &Problem, x: &DMatrix<f64>) -> Option<(DMatrix<f64>, f64)> {
    let k = dare_gain(p, x).ok()?;
    let atx = p.a.transpose() * x;
    let res = checks::symmetrize(&(&atx * &p.a - x - &atx * &p.b * k + &p.q));
    let (nx, na2) = (x.norm(), p.a.norm_squared());
    let rel = checks::ratio(
        res.norm(),
        p.q.norm() + nx + na2 * nx + na2 * p.g.norm() * nx * nx,
    );
    rel.is_finite().then_some((res, rel))
}

/// Gain, closed-loop poles and stability verdict for a candidate solution.
struct ClosedLoop {
    gain: DMatrix<f64>,
    poles: Vec<Complex<f64>>,
    /// Spectral abscissa (continuous) or spectral radius (discrete).
    measure: f64,
    stable: bool,
}

fn closed_loop(p: &Problem, x: &DMatrix<f64>, discrete: bool) -> Result<ClosedLoop> {
    let gain = if discrete {
        dare_gain(p, x)?
    } else {
        let chol = checks::cholesky(&p.r, "riccati: R")?;
        chol.solve(&(p.b.transpose() * x))
    };
    checks::finite(&gain, "riccati: gain")?;
    let ac = &p.a - &p.b * &gain;
    let poles = eigenvalues(&ac)?;
    let margin = STABILITY_MARGIN_REL * ac.norm().max(1.0);
    let (measure, stable) = if discrete {
        let rho = poles.iter().map(|z| z.norm()).fold(0.0, f64::max);
        (rho, rho < 1.0 - margin)
    } else {
        let abscissa = poles.iter().map(|z| z.re).fold(f64::NEG_INFINITY, f64::max);
        (abscissa, abscissa < -margin)
    };
    Ok(ClosedLoop {
        gain,
        poles,
        measure,
        stable,
    })
}

/// Final acceptance: residual, gain, closed-loop stability.
fn finish(
    p: &Problem,
    x: DMatrix<f64>,
    rel: f64,
    iterations: usize,
    refinement_steps: usize,
    discrete: bool,
    what: &'static str,
) -> Result<Riccati> {
    if rel.is_nan() || rel > RICCATI_RESIDUAL_TOLERANCE {
        return Err(LinalgError::NotConverged {
            what,
            iterations: iterations + refinement_steps,
            residual: rel,
        });
    }
    let cl = closed_loop(p, &x, discrete)?;
    if !cl.stable {
        let detail = if discrete {
            format!("closed-loop spectral radius {} is not below 1", cl.measure)
        } else {
            format!(
                "closed-loop spectral abscissa {} is not below 0",
                cl.measure
            )
        };
        return Err(LinalgError::NoStabilizingSolution { what, detail });
    }
    Ok(Riccati {
        x,
        gain: cl.gain,
        closed_loop_poles: cl.poles,
        residual_relative: rel,
        iterations,
        refinement_steps,
    })
}
