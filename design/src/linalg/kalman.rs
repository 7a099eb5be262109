//! Steady-state discrete Kalman filter from the dual DARE.
//!
//! Model: `xₖ₊₁ = A xₖ + B uₖ + wₖ`, `yₖ = C xₖ + vₖ`, with white `w ~ (0, Q)` entering every
//! state directly and `v ~ (0, R)`, uncorrelated. The filter is the *current-estimate* form
//!
//! ```text
//! predict:  x⁻ₖ = A x⁺ₖ₋₁ + B uₖ₋₁
//! correct:  x⁺ₖ = x⁻ₖ + L (yₖ − C x⁻ₖ),      L = P⁻Cᵀ(CP⁻Cᵀ + R)⁻¹
//! ```
//!
//! where the prior covariance `P⁻` is the stabilizing solution of the DARE of the dual
//! system `(Aᵀ, Cᵀ, Q, R)`:
//! `P⁻ = A P⁻ Aᵀ − A P⁻ Cᵀ (C P⁻ Cᵀ + R)⁻¹ C P⁻ Aᵀ + Q`. The posterior covariance is
//! formed in Joseph form, `P⁺ = (I − LC) P⁻ (I − LC)ᵀ + L R Lᵀ` (equal to `(I − LC)P⁻` at
//! the optimal `L`, but symmetric and positive semidefinite by construction). The one-step
//! predictor gain is `A·L`, and the prior estimation error evolves as
//! `e⁻ₖ₊₁ = (A − A L C) e⁻ₖ + noise`, whose poles are returned in [`Kalman::error_poles`].

use nalgebra::{Complex, DMatrix};

use super::Result;
use super::checks;
use super::eigen::eigenvalues;
use super::riccati::{dare, psd_weight};

/// Steady-state Kalman filter (current-estimate form; see the module docs).
#[derive(Debug, Clone, PartialEq)]
pub struct Kalman {
    /// Measurement-update gain `L = P⁻Cᵀ(CP⁻Cᵀ + R)⁻¹` (`n × p`).
    pub gain: DMatrix<f64>,
    /// Steady-state prior (a-priori, after predict) covariance `P⁻`.
    pub p_prior: DMatrix<f64>,
    /// Steady-state posterior (a-posteriori, after correct) covariance `P⁺`.
    pub p_posterior: DMatrix<f64>,
    /// Relative residual of the dual DARE solved for `P⁻` (see [`super::riccati`]).
    pub residual: f64,
    /// Eigenvalues of `A − A·L·C` (estimation-error dynamics), sorted.
    pub error_poles: Vec<Complex<f64>>,
}

/// Steady-state Kalman filter for `(A_d, C)` with process noise covariance `q_process`
/// (`n × n`, symmetric `⪰ 0`) and measurement noise covariance `r_measurement`
/// (`p × p`, symmetric `≻ 0`).
///
/// # Errors
/// Shape/finiteness errors, `NotSymmetric`, `NotPositiveSemidefinite` (Q),
/// `NotPositiveDefinite` (R), and the errors of [`dare`] — in particular
/// `NoStabilizingSolution` when `(A, C)` is not detectable.
pub fn kalman_steady(
    ad: &DMatrix<f64>,
    c: &DMatrix<f64>,
    q_process: &DMatrix<f64>,
    r_measurement: &DMatrix<f64>,
) -> Result<Kalman> {
    const WHAT: &str = "kalman_steady";
    let n = checks::square(ad, WHAT)?;
    let p = checks::cols(c, n, "kalman_steady: C")?;
    checks::shape(r_measurement, p, p, "kalman_steady: R")?;
    psd_weight(ad, q_process, "kalman_steady: Q")?;
    let ric = dare(&ad.transpose(), &c.transpose(), q_process, r_measurement)?;
    let r = checks::symmetrize(r_measurement);
    let p_prior = ric.x;
    let s = checks::symmetrize(&(c * &p_prior * c.transpose() + &r));
    let chol = checks::cholesky(&s, "kalman_steady: innovation covariance C P Cᵀ + R")?;
    let gain = chol.solve(&(c * &p_prior)).transpose();
    checks::finite(&gain, WHAT)?;
    let i_lc = DMatrix::<f64>::identity(n, n) - &gain * c;
    let p_posterior =
        checks::symmetrize(&(&i_lc * &p_prior * i_lc.transpose() + &gain * &r * gain.transpose()));
    let error_poles = eigenvalues(&(ad - ad * &gain * c))?;
    Ok(Kalman {
        gain,
        p_prior,
        p_posterior,
        residual: ric.residual_relative,
        error_poles,
    })
}
