//! Region of attraction under actuator saturation, by the polytopic saturation LMI.
//!
//! The sampled loop is x⁺ = A·x + B·sat(−K·x) with |u| ≤ u_max (single input). Following
//! Hu and Lin's polytopic form: if an auxiliary gain H has |H·x| ≤ u_max on the ellipsoid
//! E(P) = {xᵀPx ≤ 1}, then sat(−K·x) lies in the convex hull of {−K·x, H·x} there, and E(P)
//! is invariant and attractive when both vertex loops A − B·K and A + B·H contract P:
//! (A + B·M)ᵀP(A + B·M) ⪯ ρ²P with ρ < 1. With Q = P⁻¹ and Y = H·Q these are LMIs:
//!
//! ```text
//! [ρ²Q, (AQ + BM)ᵀ; AQ + BM, Q] ⪰ 0   for M ∈ {−K·Q, Y}
//! [u_max², Y; Yᵀ, Q] ⪰ 0              (|H·x| ≤ u_max on E)
//! Q − t·x₀x₀ᵀ ⪰ 0                      (√t·x₀ ∈ E), maximize t
//! Qᵢᵢ ≤ rᵢ²                            (E inside the declared state region)
//! ```
//!
//! The last row keeps the ellipsoid inside the operating region the spec declares (rᵢ the
//! smaller end of each state's range): without it the ellipsoid grows without bound along
//! the weakly controlled position directions, and the problem becomes ill-posed.
//!
//! with x₀ the unit pitch direction, so √t is the largest initial pitch angle (at zero
//! rates and position) the ellipsoid certifies. This is a certificate for the linearized
//! sampled plant; the verify stage checks the nonlinear plant in closed loop.

use nalgebra::DMatrix;

use super::decay::decay_margin;
use super::{Certificate, max_eigenvalue, min_eigenvalue};
use crate::gains::DiscreteLoop;
use crate::lmi::{AffineMatrix, AffineScalar, LmiError, LmiProblem, SolveOptions};
use crate::rigorous::interval_matrix::IntervalMatrix;
use crate::rigorous::{Claim, LoopEnclosure, PreparedLoop, RegionBound, Rigorous, prove_region};

/// The contraction rate asked of the vertex loops: ρ² = 1 − this.
pub const CONTRACTION: f64 = 1e-4;

/// The LMIs are made strict by this much (times I), so that the solution re-verifies with
/// a positive margin rather than sitting on the boundary within solver tolerance.
pub const STRICTNESS: f64 = 1e-6;

/// The largest saturation-certified ellipsoid of a sampled single-input loop.
///
/// `control_loop` is the sampled plant and its gain K, `pitch_index` the position of θ in
/// the state vector, `u_max` the torque limit, and `state_bounds` the half-width of the
/// declared region along each state. The f64 result is then proven rigorously over the
/// loop's enclosure ([`prove_region`]).
pub fn saturation_certificate(
    name: &str,
    control_loop: &DiscreteLoop,
    pitch_index: usize,
    u_max: f64,
    state_bounds: &[f64],
    solver: &SolveOptions,
) -> Certificate {
    let (a, b, k) = (&control_loop.a, &control_loop.b, &control_loop.k);
    let n = a.nrows();
    if b.ncols() != 1
        || k.nrows() != 1
        || k.ncols() != n
        || pitch_index >= n
        || u_max.is_nan()
        || u_max <= 0.0
        || state_bounds.len() != n
        || state_bounds.iter().any(|r| r.is_nan() || *r <= 0.0)
    {
        return Certificate::failed(
            name,
            "the saturation certificate needs a single-input loop and a positive limit",
        );
    }
    let rho_squared = 1.0 - CONTRACTION;
    let mut direction = DMatrix::<f64>::zeros(n, 1);
    direction[(pitch_index, 0)] = 1.0;

    let mut problem = LmiProblem::new();
    let q = problem.add_symmetric("Q", n);
    let y = problem.add_matrix("Y", 1, n);
    let t = problem.add_scalar("t");
    let built = (|| -> Result<(), LmiError> {
        problem.require_psd(
            "Q > 0",
            q.expr()
                .sub(&AffineMatrix::constant(DMatrix::identity(n, n) * 1e-9))?,
        )?;
        let vertices = [
            ("unsaturated", q.expr().left_mul(&(-k))?),
            ("saturated", y.expr()),
        ];
        for (vertex, m) in vertices {
            let closed = q.expr().left_mul(a)?.add(&m.left_mul(b)?)?;
            let block = AffineMatrix::block(vec![
                vec![q.expr().scale(rho_squared), closed.transpose()],
                vec![closed, q.expr()],
            ])?;
            let strict = block.sub(&AffineMatrix::constant(
                DMatrix::identity(2 * n, 2 * n) * STRICTNESS,
            ))?;
            problem.require_psd(&format!("contraction ({vertex})"), strict)?;
        }
        let limit = AffineMatrix::block(vec![
            vec![
                AffineMatrix::constant(DMatrix::from_element(1, 1, u_max * u_max)),
                y.expr(),
            ],
            vec![y.expr().transpose(), q.expr()],
        ])?;
        problem.require_psd("|Hx| <= u_max on E", limit)?;
        problem.require_psd(
            "pitch direction in E",
            q.expr()
                .sub(&t.times(&(&direction * direction.transpose())))?,
        )?;
        for (index, bound) in state_bounds.iter().enumerate() {
            let room = AffineScalar::constant(bound * bound).sub(&q.expr().entry(index, index)?);
            problem.require_nonneg(&format!("E inside the region along state {index}"), room)?;
        }
        problem.maximize(AffineScalar::from(t))
    })();
    if let Err(error) = built {
        return Certificate::failed(name, format!("cannot build the LMI: {error}"));
    }
    let solution = match problem.solve(solver) {
        Ok(solution) => solution,
        Err(error) => return Certificate::failed(name, format!("solver setup failed: {error}")),
    };
    if !solution.status.is_solved() {
        let mut failed = Certificate::failed(
            name,
            format!("the saturation LMI was not solved: {}", solution.status),
        );
        failed.solver_status = solution.status.to_string();
        return failed;
    }
    let q_value = solution.value_of_symmetric(&q);
    let q_value = (&q_value + q_value.transpose()) * 0.5;
    let y_value = solution.value_of_matrix(&y);

    // Re-verify in P coordinates, from eigenvalues, without the solver.
    if min_eigenvalue(&q_value) <= 0.0 {
        return Certificate::failed(name, "re-check failed: Q is not positive definite");
    }
    let Some(p) = q_value.clone().try_inverse() else {
        return Certificate::failed(name, "re-check failed: Q is singular");
    };
    let p = (&p + p.transpose()) * 0.5;
    let h = &y_value * &p;
    let rho = rho_squared.sqrt();
    let unsaturated = decay_margin(&(a - b * k), &p, rho);
    let saturated = decay_margin(&(a + b * &h), &p, rho);
    // max over E of |H·x| is √(H·Q·Hᵀ).
    let reach = (&h * &q_value * h.transpose())[(0, 0)].max(0.0).sqrt();
    let limit_margin = (u_max - reach) / u_max;
    let pitch = 1.0 / p[(pitch_index, pitch_index)].sqrt();
    let region_margin = state_bounds
        .iter()
        .enumerate()
        .map(|(index, bound)| (bound * bound - q_value[(index, index)]) / (bound * bound))
        .fold(f64::INFINITY, f64::min);
    let margin = unsaturated
        .min(saturated)
        .min(limit_margin)
        .min(region_margin);
    let holds = margin >= 0.0 && pitch.is_finite();
    let degrees = pitch.to_degrees();
    let mut certificate = Certificate {
        name: name.into(),
        holds,
        margin,
        detail: format!(
            "the ellipsoid x'Px <= 1 is invariant and attractive under |u| <= {u_max} N*m (vertex loops contract at rho = {rho:.5}, relative margins {unsaturated:.2e} and {saturated:.2e}; max |Hx| on it = {reach:.4} N*m); it contains every initial pitch angle up to {degrees:.2} deg at zero rates and position (linearized sampled plant); cond(P) = {:.3e}",
            max_eigenvalue(&p) / min_eigenvalue(&p)
        ),
        value: Some(degrees),
        theta0_deg: None,
        theta_bound_deg: None,
        theta_measured_deg: None,
        solver_status: solution.status.to_string(),
        rigorous: Rigorous::unproven("the f64 certificate did not hold: nothing to prove"),
        relied_on: false,
        reported_only: false,
        proof: None,
    };
    if holds {
        prove_saturation(
            &mut certificate,
            control_loop,
            &p,
            &h,
            rho,
            pitch_index,
            u_max,
            state_bounds,
        );
    }
    certificate
}

/// The rigorous proof of a saturation certificate that holds in f64: both vertex loops over
/// the plant's enclosure, |H·x| ≤ u_max and the state bounds on the ellipsoid, and the pitch
/// angle inside it.
#[allow(clippy::too_many_arguments)]
fn prove_saturation(
    certificate: &mut Certificate,
    control_loop: &DiscreteLoop,
    p: &DMatrix<f64>,
    h: &DMatrix<f64>,
    rho: f64,
    pitch_index: usize,
    u_max: f64,
    state_bounds: &[f64],
) {
    let n = p.nrows();
    let loops: Result<Vec<PreparedLoop>, String> = (|| {
        let unsaturated = control_loop.loop_enclosure("unsaturated")?;
        let saturated = LoopEnclosure {
            label: "saturated".into(),
            gain: IntervalMatrix::from_points(&-h),
            ..unsaturated.clone()
        };
        Ok(vec![
            PreparedLoop::new(unsaturated, None)?,
            PreparedLoop::new(saturated, None)?,
        ])
    })();
    let loops = match loops {
        Ok(loops) => loops,
        Err(reason) => {
            certificate.rigorous = Rigorous::unproven(format!("no rigorous enclosure: {reason}"));
            return;
        }
    };
    let mut bounds = vec![RegionBound {
        label: "|Hx| <= u_max".into(),
        row: h.iter().copied().collect(),
        bound: u_max,
    }];
    for (index, bound) in state_bounds.iter().enumerate() {
        let state = control_loop
            .state_names
            .get(index)
            .cloned()
            .unwrap_or_else(|| format!("x{index}"));
        bounds.push(RegionBound {
            label: format!("|{state}| <= {bound}"),
            row: (0..n).map(|i| if i == index { 1.0 } else { 0.0 }).collect(),
            bound: *bound,
        });
    }
    let claim = Claim {
        name: &certificate.name,
        text: format!(
            "the ellipsoid E = {{x'Px <= level}} is invariant and attractive for x+ = A x + B sat(-K x), |u| <= {u_max}: both vertex loops A - B K and A + B H contract P at rho < 1 for every A, B in the enclosures, |H x| <= u_max on E (so sat(-K x) lies between -K x and H x there), E lies inside the declared state region, and it contains the pitch point"
        ),
        states: control_loop.state_names.clone(),
    };
    let region = prove_region(claim, p, rho, &loops, &bounds, pitch_index);
    certificate.set_proof(region.proven);
    if let Some(theta0) = region.theta0 {
        let degrees = theta0.to_degrees();
        certificate.detail.push_str(&format!(
            "; proven in exact arithmetic: {degrees:.4} deg ({:.2e} below the f64 figure)",
            certificate.value.unwrap_or(degrees) - degrees
        ));
    }
}
