//! Discrete decay-rate certificates: P ≻ 0 with AᵢᵀPAᵢ ⪯ ρ²P for every Aᵢ, and the best ρ.
//!
//! For a fixed ρ the conditions are LMIs in P; the best ρ is found by bisection between the
//! spectral radius (no certificate can beat it) and 1, after one try at the rate the
//! bisection would end at (for a single loop, by the Stein equation when the solver fails
//! there). Each candidate P is re-verified from
//! eigenvalues before the bisection accepts it, so the reported ρ is one that was checked,
//! not one the solver claimed.
//!
//! A loop with a structural eigenvalue at exactly 1 that no feedback can move (a conserved
//! quantity wᵀx, with wᵀA = wᵀ and wᵀB = 0) cannot have ρ < 1. Such a loop converges to
//! an equilibrium set instead; [`reduce_conserved_modes`] restricts it to the invariant
//! subspace wᵀx = 0, on which the certificate is then sought. The PID multi-loop of the
//! paper has one (see ARCHITECTURE.md, "PID line of equilibria").

use nalgebra::{DMatrix, DVector, SymmetricEigen};

use super::{Certificate, max_eigenvalue, min_eigenvalue};
use crate::gains::DiscreteLoop;
use crate::lmi::{AffineMatrix, AffineScalar, LmiProblem, SolveOptions};
use crate::rigorous::reduction::p_in_kept_coordinates;
use crate::rigorous::{Claim, PreparedLoop, Rigorous, prove_decay};

/// How close to 1 an eigenvalue must be to count as a structural one (absolute).
pub const EIGENVALUE_AT_ONE: f64 = 1e-9;

/// Settings of the decay certificates.
#[derive(Clone, Debug)]
pub struct DecayOptions {
    /// The LMIs are made strict by this much: ρ²P − AᵀPA ⪰ strictness·I with P ⪰ I.
    pub strictness: f64,
    /// Bisection steps on ρ.
    pub bisection_steps: usize,
    /// The solver's settings.
    pub solver: SolveOptions,
}

impl Default for DecayOptions {
    fn default() -> Self {
        DecayOptions {
            strictness: 1e-7,
            bisection_steps: 12,
            solver: SolveOptions::default(),
        }
    }
}

/// A decay certificate and, when it holds, its Lyapunov matrix.
#[derive(Clone, Debug)]
pub struct DecayResult {
    /// The reported certificate.
    pub certificate: Certificate,
    /// The certified P (in the coordinates of the matrices given).
    pub p: Option<DMatrix<f64>>,
}

/// The relative margin of ρ²P − AᵀPA ⪰ 0: its smallest eigenvalue over the largest of P.
pub fn decay_margin(a: &DMatrix<f64>, p: &DMatrix<f64>, rho: f64) -> f64 {
    let difference = p * (rho * rho) - a.transpose() * p * a;
    min_eigenvalue(&difference) / max_eigenvalue(p).max(f64::MIN_POSITIVE)
}

/// Solves the LMIs at one rate and re-verifies the result; `Ok(P)` only if it checks.
pub(crate) fn solve_at_rate(
    matrices: &[DMatrix<f64>],
    rho: f64,
    options: &DecayOptions,
) -> Result<DMatrix<f64>, String> {
    let n = matrices.first().map_or(0, DMatrix::nrows);
    let mut problem = LmiProblem::new();
    let p = problem.add_symmetric("P", n);
    let identity = DMatrix::<f64>::identity(n, n);
    let built = (|| -> Result<(), crate::lmi::LmiError> {
        problem.require_psd(
            "P - I",
            p.expr().sub(&AffineMatrix::constant(identity.clone()))?,
        )?;
        for (index, a) in matrices.iter().enumerate() {
            let lyapunov = p
                .expr()
                .scale(rho * rho)
                .sub(&p.expr().left_mul(&a.transpose())?.right_mul(a)?)?
                .sub(&AffineMatrix::constant(&identity * options.strictness))?;
            problem.require_psd(&format!("decay[{index}]"), lyapunov)?;
        }
        problem.minimize(AffineScalar::trace(&p))
    })();
    if let Err(error) = built {
        return Err(format!("cannot build the LMI: {error}"));
    }
    let solution = problem
        .solve(&options.solver)
        .map_err(|error| format!("solver setup failed: {error}"))?;
    if !solution.status.is_solved() {
        return Err(solution.status.to_string());
    }
    let value = solution.value_of_symmetric(&p);
    let value = (&value + value.transpose()) * 0.5;
    // Re-verify from eigenvalues, independently of the solver's residuals.
    if min_eigenvalue(&value) <= 0.0 {
        return Err("re-check failed: P is not positive definite".into());
    }
    let worst = matrices
        .iter()
        .map(|a| decay_margin(a, &value, rho))
        .fold(f64::INFINITY, f64::min);
    if worst.is_nan() || worst < 0.0 {
        return Err(format!(
            "re-check failed: rho^2 P - A'PA has relative margin {worst:.3e}"
        ));
    }
    Ok(value)
}

/// Where the Stein equation stands in for the solver, its rate is this fraction of the way
/// from the spectral radius to 1: P grows like 1/(ρ² − radius²), and this far from the
/// radius its conditioning leaves the interval proof room (at the bisection's own tightest
/// rate, 2⁻¹² of the way, the proofs of the second robot's PID and backstepping loops
/// failed).
const STEIN_GAP_FRACTION: f64 = 1.0 / 16.0;

/// For one loop, the solution of the Stein equation `(A/ρ)ᵀ·P·(A/ρ) − P = −I` at the rate ρ,
/// re-verified like an LMI solution: the unique P = Σₖ (Aᵀ/ρ)ᵏ(A/ρ)ᵏ ⪰ I whenever ρ exceeds
/// the spectral radius, with ρ²P − AᵀPA = ρ²I. A linear solve of size n², it holds at rates
/// so close to the spectral radius that the interior-point solver's P, minimizing its trace
/// on the boundary, no longer passes the re-check (a loop with an observer's near-repeated
/// poles).
fn stein_at_rate(a: &DMatrix<f64>, rho: f64) -> Result<DMatrix<f64>, String> {
    let n = a.nrows();
    let scaled = (a / rho).transpose();
    // vec(Xᵀ·P·X) = (Xᵀ ⊗ Xᵀ)·vec(P) with column-major vec.
    let system = DMatrix::<f64>::identity(n * n, n * n) - scaled.kronecker(&scaled);
    let identity = DMatrix::<f64>::identity(n, n);
    let right = DVector::from_column_slice(identity.as_slice());
    let solution = system
        .lu()
        .solve(&right)
        .ok_or("the Stein equation is singular at this rate")?;
    let p = DMatrix::from_column_slice(n, n, solution.as_slice());
    let p = (&p + p.transpose()) * 0.5;
    if p.iter().any(|v| !v.is_finite()) || min_eigenvalue(&p) <= 0.0 {
        return Err("re-check failed: the Stein solution is not positive definite".into());
    }
    let margin = decay_margin(a, &p, rho);
    if margin.is_nan() || margin < 0.0 {
        return Err(format!(
            "re-check failed: rho^2 P - A'PA has relative margin {margin:.3e}"
        ));
    }
    Ok(p)
}

/// The best common decay rate of a set of discrete closed loops, certified.
pub fn common_decay(name: &str, matrices: &[DMatrix<f64>], options: &DecayOptions) -> DecayResult {
    let failed = |detail: String| DecayResult {
        certificate: Certificate::failed(name, detail),
        p: None,
    };
    let Some(first) = matrices.first() else {
        return failed("no closed loop to certify".into());
    };
    if matrices
        .iter()
        .any(|a| a.shape() != first.shape() || !a.is_square())
    {
        return failed("the closed-loop matrices are not square or not all the same size".into());
    }
    let spectral_radius = matrices
        .iter()
        .map(|a| crate::linalg::spectral_radius(a).unwrap_or(f64::INFINITY))
        .fold(0.0, f64::max);
    // Bisection over [spectral radius, 1] ends, when every step is feasible, at `tightest`.
    // One loop is feasible at every rate above its spectral radius, so that rate is tried
    // first: when it holds it is the bisection's own answer, in one solve instead of 13.
    let tightest = spectral_radius
        + (1.0 - spectral_radius) * 0.5f64.powi(options.bisection_steps.min(64) as i32);
    // A single loop that the solver cannot certify there gets the Stein solution at a rate
    // [`STEIN_GAP_FRACTION`] of the way from its spectral radius to 1, which exists whenever
    // the rate exceeds the spectral radius.
    let stein_rate = spectral_radius + (1.0 - spectral_radius) * STEIN_GAP_FRACTION;
    let galloped = if spectral_radius < 1.0 {
        solve_at_rate(matrices, tightest, options)
            .map(|p| (tightest, p))
            .or_else(|reason| match matrices {
                [single] => stein_at_rate(single, stein_rate).map(|p| (stein_rate, p)),
                _ => Err(reason),
            })
            .ok()
    } else {
        None
    };
    let (rho, p) = match galloped {
        Some(found) => found,
        None => match bisect_rate(name, matrices, spectral_radius, tightest, options) {
            Ok(best) => best,
            Err(result) => return *result,
        },
    };
    let margin = matrices
        .iter()
        .map(|a| decay_margin(a, &p, rho))
        .fold(f64::INFINITY, f64::min);
    let condition = max_eigenvalue(&p) / min_eigenvalue(&p);
    DecayResult {
        certificate: Certificate {
            name: name.into(),
            holds: rho < 1.0 && margin >= 0.0,
            margin,
            detail: format!(
                "P > 0 and A'PA <= rho^2 P hold with rho = {rho:.6} (spectral radius {spectral_radius:.6}, so at most {:.2e} from the best possible) for {} closed loop(s); cond(P) = {condition:.3e}",
                rho - spectral_radius,
                matrices.len()
            ),
            value: Some(rho),
            theta0_deg: None,
            theta_bound_deg: None,
            theta_measured_deg: None,
            solver_status: "solved".into(),
            rigorous: Rigorous::unproven("no interval enclosure was given to prove it"),
            relied_on: false,
            reported_only: false,
            proof: None,
        },
        p: Some(p),
    }
}

/// The best rate by bisection between `infeasible` (a rate known to fail: the spectral radius,
/// or a tighter one the solver refused) and 1, or the failed certificate when ρ = 1 fails.
fn bisect_rate(
    name: &str,
    matrices: &[DMatrix<f64>],
    spectral_radius: f64,
    infeasible: f64,
    options: &DecayOptions,
) -> Result<(f64, DMatrix<f64>), Box<DecayResult>> {
    let failed = |detail: String| {
        Box::new(DecayResult {
            certificate: Certificate::failed(name, detail),
            p: None,
        })
    };
    // The LMI is solved even when the spectral radius already says no, so that the verdict
    // is the certificate's own and the eigenvalues only explain it.
    let mut best = match solve_at_rate(matrices, 1.0, options) {
        Ok(p) if spectral_radius < 1.0 => (1.0, p),
        Ok(_) => {
            return Err(failed(format!(
                "the LMI solver returned a P at rho = 1, but a closed loop has spectral radius {spectral_radius:.6} >= 1; rejected"
            )));
        }
        Err(reason) => {
            let explanation = if spectral_radius >= 1.0 {
                format!(
                    "a closed loop is unstable (spectral radius {spectral_radius:.6} >= 1), so no Lyapunov matrix exists"
                )
            } else {
                format!("largest spectral radius {spectral_radius:.6}")
            };
            let mut result = failed(format!(
                "no common Lyapunov matrix at rho = 1 for {} closed loop(s): {reason}; {explanation}",
                matrices.len()
            ));
            result.certificate.solver_status = reason;
            return Err(result);
        }
    };
    let (mut low, mut high) = (infeasible.max(spectral_radius), 1.0);
    for _ in 0..options.bisection_steps {
        let middle = 0.5 * (low + high);
        match solve_at_rate(matrices, middle, options) {
            Ok(p) => {
                high = middle;
                best = (middle, p);
            }
            Err(_) => low = middle,
        }
    }
    Ok(best)
}

/// Proves a decay certificate that holds in f64 rigorously over the loops' enclosures
/// (P in the coordinates of the loops' decay matrices), and records the verdict.
pub fn prove_decay_certificate(
    result: &mut DecayResult,
    claim: &str,
    states: Vec<String>,
    p: Option<&DMatrix<f64>>,
    loops: Result<Vec<PreparedLoop>, String>,
) {
    let certificate = &mut result.certificate;
    let (Some(p), Some(rho)) = (p, certificate.value) else {
        certificate.rigorous =
            Rigorous::unproven("the f64 certificate did not hold: nothing to prove");
        return;
    };
    if !certificate.holds {
        certificate.rigorous =
            Rigorous::unproven("the f64 certificate did not hold: nothing to prove");
        return;
    }
    match loops {
        Ok(loops) => {
            let name = certificate.name.clone();
            let claim = Claim {
                name: &name,
                text: claim.into(),
                states,
            };
            certificate.set_proof(prove_decay(claim, p, rho, &loops));
        }
        Err(reason) => {
            certificate.rigorous = Rigorous::unproven(format!("no rigorous enclosure: {reason}"))
        }
    }
}

/// A loop restricted to the complement of its conserved quantities.
#[derive(Clone, Debug)]
pub struct Reduction {
    /// The closed loop on the invariant subspace wᵀx = 0, in an orthonormal basis of it.
    pub reduced: DMatrix<f64>,
    /// The conserved directions w (wᵀA_cl = wᵀ, wᵀB = 0), normalized.
    pub conserved: Vec<DVector<f64>>,
    /// An orthonormal basis of the invariant subspace (its columns), so that
    /// `A_cl·basis = basis·reduced`.
    pub basis: DMatrix<f64>,
}

/// Finds structural eigenvalues at 1 that feedback cannot move and restricts the closed
/// loop to the invariant subspace where the conserved quantity is zero.
///
/// Returns `None` when the loop has no such mode (use it as it is), and `Some(Err)` when it
/// has an eigenvalue at 1 that the input could move (a design error, not a structure).
pub fn reduce_conserved_modes(
    acl: &DMatrix<f64>,
    b: &DMatrix<f64>,
) -> Option<Result<Reduction, String>> {
    let n = acl.nrows();
    let at_one = crate::linalg::eigenvalues(acl)
        .ok()?
        .iter()
        .filter(|z| (*z - nalgebra::Complex::new(1.0, 0.0)).norm() <= EIGENVALUE_AT_ONE)
        .count();
    if at_one == 0 {
        return None;
    }
    // The left null space of A_cl − I: eigenvectors of M·Mᵀ, M = A_clᵀ − I, for its smallest
    // eigenvalues. (nalgebra's SVD with vectors is avoided: see lapack-abi's notes.)
    let shifted = acl.transpose() - DMatrix::<f64>::identity(n, n);
    let eigen = SymmetricEigen::new(shifted.transpose() * &shifted);
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&i, &j| eigen.eigenvalues[i].total_cmp(&eigen.eigenvalues[j]));
    let scale = acl.norm().max(1.0);
    let mut conserved = Vec::new();
    for &index in order.iter().take(at_one) {
        let w: DVector<f64> = eigen.eigenvectors.column(index).into_owned().normalize();
        let residual = (acl.transpose() * &w - &w).norm();
        if residual > 1e-8 * scale {
            return Some(Err(format!(
                "an eigenvalue at 1 has no clean left eigenvector (residual {residual:.3e}): a Jordan block, not a conserved quantity"
            )));
        }
        let leak = (b.transpose() * &w).norm();
        if leak > 1e-9 * b.norm().max(1.0) {
            return Some(Err(format!(
                "the closed loop has an eigenvalue at 1 that the input reaches (|w'B| = {leak:.3e}): not stable"
            )));
        }
        conserved.push(w);
    }
    if conserved.is_empty() {
        return None;
    }
    // An orthonormal basis of {x : wᵀx = 0 for every conserved w}: the unit eigenvectors of
    // the projector onto that subspace.
    let mut projector = DMatrix::<f64>::identity(n, n);
    for w in &conserved {
        projector -= w * w.transpose();
    }
    let eigen = SymmetricEigen::new(projector);
    let columns: Vec<DVector<f64>> = eigen
        .eigenvalues
        .iter()
        .enumerate()
        .filter(|(_, value)| **value > 0.5)
        .map(|(index, _)| eigen.eigenvectors.column(index).into_owned())
        .collect();
    if columns.is_empty() {
        return Some(Err("every direction is conserved: nothing converges".into()));
    }
    let basis = DMatrix::from_columns(&columns);
    let reduced = basis.transpose() * acl * &basis;
    let invariance_error = (acl * &basis - &basis * &reduced).norm();
    if invariance_error > 1e-8 * scale {
        return Some(Err(format!(
            "the subspace w'x = 0 is not invariant to working precision (error {invariance_error:.3e})"
        )));
    }
    Some(Ok(Reduction {
        reduced,
        conserved,
        basis,
    }))
}

/// The decay certificate of one linear loop, restricted to the complement of its conserved
/// quantities when it has any, and its rigorous proof over the loop's enclosure.
pub fn loop_certificate(
    name: &str,
    control_loop: &DiscreteLoop,
    options: &DecayOptions,
) -> DecayResult {
    let closed = control_loop.closed_loop();
    let claim = format!(
        "V(x) = x'Px with P > 0 decreases by at least the factor rho^2 at every step of the closed loop x+ = (A - B K) x of {} for every A, B in the enclosures (the exact ZOH of the spec's linearization lies in them) and the exact gain K",
        control_loop.name
    );
    match reduce_conserved_modes(&closed, &control_loop.b) {
        None => {
            let mut result = common_decay(name, &[closed], options);
            let loops = control_loop
                .loop_enclosure("nominal")
                .and_then(|l| PreparedLoop::new(l, None))
                .map(|l| vec![l]);
            let p = result.p.clone();
            prove_decay_certificate(
                &mut result,
                &claim,
                control_loop.state_names.clone(),
                p.as_ref(),
                loops,
            );
            result
        }
        Some(Err(reason)) => DecayResult {
            certificate: Certificate::failed(name, reason),
            p: None,
        },
        Some(Ok(reduction)) => {
            let mut result = common_decay(name, std::slice::from_ref(&reduction.reduced), options);
            let described: Vec<String> = reduction
                .conserved
                .iter()
                .map(|w| {
                    let terms: Vec<String> = w
                        .iter()
                        .zip(&control_loop.state_names)
                        .filter(|(c, _)| c.abs() > 1e-9)
                        .map(|(c, s)| format!("{c:+.4}*{s}"))
                        .collect();
                    terms.join(" ")
                })
                .collect();
            result.certificate.detail = format!(
                "the loop conserves {} (an eigenvalue at exactly 1 that no feedback can move), so it converges to a line of equilibria, not to the origin; on the invariant subspace where that quantity is 0: {}",
                described.join(" and "),
                result.certificate.detail
            );
            let rows: Vec<Vec<f64>> = reduction
                .conserved
                .iter()
                .map(|w| w.iter().copied().collect())
                .collect();
            let prepared = control_loop
                .loop_enclosure("nominal")
                .and_then(|l| PreparedLoop::new(l, Some(&rows)));
            let (states, p) = match &prepared {
                Ok(prepared) => {
                    let kept = prepared
                        .reduction
                        .as_ref()
                        .map(|r| r.kept.clone())
                        .unwrap_or_default();
                    let states = kept
                        .iter()
                        .map(|&i| control_loop.state_names[i].clone())
                        .collect();
                    let p = result
                        .p
                        .as_ref()
                        .and_then(|p| p_in_kept_coordinates(p, &reduction.basis, &kept));
                    (states, p)
                }
                Err(_) => (Vec::new(), None),
            };
            let claim = format!(
                "{claim}, restricted to the invariant subspace W x = 0 of its conserved quantities (W [A - I, B] = 0 for the exact matrices, W in the enclosure), in the coordinates of the kept states"
            );
            prove_decay_certificate(
                &mut result,
                &claim,
                states,
                p.as_ref(),
                prepared.map(|l| vec![l]),
            );
            result
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The Stein solution certifies a loop at rates just above its spectral radius, with
    /// ρ²P − AᵀPA = ρ²I, where it exists, and is refused below it.
    #[test]
    fn the_stein_solution_certifies_every_rate_above_the_spectral_radius() {
        // A rotation scaled to radius 0.99 beside a defective (Jordan) block at 0.98.
        let a = DMatrix::from_row_slice(
            4,
            4,
            &[
                0.99 * 0.6,
                -0.99 * 0.8,
                0.0,
                0.0, //
                0.99 * 0.8,
                0.99 * 0.6,
                0.0,
                0.0, //
                0.0,
                0.0,
                0.98,
                1.0, //
                0.0,
                0.0,
                0.0,
                0.98,
            ],
        );
        for gap in [1e-2, 1e-4, 1e-6] {
            let rho = 0.99 + gap;
            let p = match stein_at_rate(&a, rho) {
                Ok(p) => p,
                Err(reason) => panic!("rho = {rho}: {reason}"),
            };
            assert!(min_eigenvalue(&p) >= 1.0 - 1e-9, "P >= I");
            let residual = &p * (rho * rho)
                - a.transpose() * &p * &a
                - DMatrix::<f64>::identity(4, 4) * (rho * rho);
            assert!(
                residual.amax() <= 1e-9 * max_eigenvalue(&p),
                "rho = {rho}: residual {}",
                residual.amax()
            );
        }
        assert!(
            stein_at_rate(&a, 0.985).is_err(),
            "below the spectral radius"
        );
    }
}
