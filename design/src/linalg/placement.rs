//! Single-input pole placement by Ackermann's formula, with an a-posteriori check.
//!
//! For a controllable single-input pair `(A, b)` and a desired characteristic polynomial
//! `φ(s) = Π (s − pᵢ) = sⁿ + c_{n−1}sⁿ⁻¹ + … + c₀`, the unique gain with
//! `det(sI − (A − bK)) = φ(s)` is
//!
//! ```text
//! K = eₙᵀ · 𝒞⁻¹ · φ(A),      𝒞 = [b, Ab, …, Aⁿ⁻¹b].
//! ```
//!
//! [`ackermann`] evaluates `φ(A)` by Horner's rule, obtains the row `eₙᵀ𝒞⁻¹` by solving
//! `𝒞ᵀ w = eₙ` with a full-pivot LU factorisation (no explicit inverse), and then *verifies*
//! the result: the eigenvalues of `A − bK` are computed and paired with the requested poles
//! (bottleneck assignment, see [`super::match_poles`]). Ackermann's formula is not backward
//! stable — its error grows with the condition number of `𝒞` — so the check is what makes
//! the result trustworthy; for the small `n` of a balancing robot it passes with a wide
//! margin.
//!
//! ## Acceptance tolerance
//!
//! A requested pole `p` of multiplicity `k` (counting requested poles within
//! [`POLE_CLUSTER_REL`]`·max(1, |p|)` of it, itself included) may be missed by at most
//!
//! ```text
//! POLE_TOLERANCE_REL^(1/k) · max(1, |p|)
//! ```
//!
//! i.e. `1e-6·max(1, |p|)` for simple poles. The `1/k` root is intrinsic, not a weakness of
//! the method: a single-input closed loop is non-derogatory, so a `k`-fold pole is a single
//! `k×k` Jordan block, and any perturbation of size `δ` (rounding included) moves its
//! eigenvalues by `O(δ^{1/k})`, even though the gain itself is accurate.

use model_spec::spec::Pole;
use model_spec::spec::synthesis::monic_coefficients;
use nalgebra::{Complex, DMatrix};

use super::checks;
use super::controllability::controllability;
use super::eigen::{bottleneck_assignment, eigenvalues, match_poles};
use super::{LinalgError, Result};

/// Relative tolerance on the closed-loop pole error for simple poles (see the module docs).
pub const POLE_TOLERANCE_REL: f64 = 1e-6;

/// Requested poles closer than `POLE_CLUSTER_REL·max(1, |p|)` count as one repeated pole
/// when choosing the acceptance tolerance.
pub const POLE_CLUSTER_REL: f64 = 1e-3;

/// The requested pole set is accepted as conjugate-closed when pairing it with its own
/// conjugates leaves every pair within `CONJUGATE_TOLERANCE_REL·max(1, |p|)`.
pub const CONJUGATE_TOLERANCE_REL: f64 = 1e-9;

/// Result of [`ackermann`].
#[derive(Debug, Clone, PartialEq)]
pub struct PolePlacement {
    /// The `1 × n` state-feedback gain, convention `u = −K·x`.
    pub k: DMatrix<f64>,
    /// The eigenvalues of `A − b·K`, sorted by real then imaginary part.
    pub achieved_poles: Vec<Complex<f64>>,
    /// `match_poles(achieved, requested)`: worst absolute pole error under the best pairing.
    pub max_pole_error: f64,
    /// Condition number of the controllability matrix (sensitivity of the computation).
    pub controllability_condition: f64,
}

/// Places the poles of `A − b·K` at `poles` (single input, Ackermann's formula).
///
/// `a` is `n × n`, `b_col` is `n × 1`, `poles` holds `n` values closed under conjugation.
///
/// # Errors
/// * shape errors, `NonFinite` (matrices or poles), `WrongPoleCount`;
/// * `NotConjugateClosed` when no real gain can realise the poles;
/// * `UncontrollablePair` when `rank 𝒞 < n` (tolerance of [`super::controllability()`]);
/// * `Singular` when `𝒞` is singular to working precision;
/// * `PolePlacementInaccurate` when the verified closed-loop poles miss the requested ones
///   by more than the tolerance described in the module docs.
pub fn ackermann(
    a: &DMatrix<f64>,
    b_col: &DMatrix<f64>,
    poles: &[Complex<f64>],
) -> Result<PolePlacement> {
    let n = checks::square(a, "ackermann: A")?;
    checks::shape(b_col, n, 1, "ackermann: b (single input column)")?;
    checks::finite(a, "ackermann: A")?;
    checks::finite(b_col, "ackermann: b")?;
    if poles.len() != n {
        return Err(LinalgError::WrongPoleCount {
            expected: n,
            found: poles.len(),
        });
    }
    if poles.iter().any(|p| !p.re.is_finite() || !p.im.is_finite()) {
        return Err(LinalgError::NonFinite {
            what: "ackermann: poles",
        });
    }
    let mismatch = conjugate_mismatch(poles);
    if mismatch.is_nan() || mismatch > CONJUGATE_TOLERANCE_REL {
        return Err(LinalgError::NotConjugateClosed { mismatch });
    }

    let ctrb_info = controllability(a, b_col)?;
    if !ctrb_info.is_full_rank() {
        return Err(LinalgError::UncontrollablePair {
            rank: ctrb_info.rank,
            n,
            condition_number: ctrb_info.condition_number,
        });
    }
    let ctrb = super::controllability_matrix(a, b_col)?;

    // φ(A) by Horner: ((A + c_{n−1}I)A + c_{n−2}I)A + … + c₀I.
    // [c₀, …, c_{n−1}] of the monic Π (s − pᵢ): the spec's own expansion, lowest power first.
    let spec_poles: Vec<Pole> = poles.iter().map(|p| Pole { re: p.re, im: p.im }).collect();
    let mut coeffs = monic_coefficients(&spec_poles);
    coeffs.reverse();
    let ident = DMatrix::<f64>::identity(n, n);
    let mut phi = a.clone();
    for (i, c) in coeffs.iter().enumerate().rev() {
        if i + 1 == n {
            phi += &ident * *c;
        } else {
            phi = &phi * a + &ident * *c;
        }
    }
    checks::finite(&phi, "ackermann: φ(A) (overflow)")?;

    // Row w = eₙᵀ𝒞⁻¹ from 𝒞ᵀ w = eₙ.
    let mut e_n = DMatrix::<f64>::zeros(n, 1);
    e_n[(n - 1, 0)] = 1.0;
    let w = checks::solve(&ctrb.transpose(), &e_n, "ackermann: controllability matrix")?;
    let k = w.transpose() * phi;
    checks::finite(&k, "ackermann: gain (overflow)")?;

    let closed = a - b_col * &k;
    let achieved_poles = eigenvalues(&closed)?;
    let max_pole_error = match_poles(&achieved_poles, poles);

    // Acceptance: scaled bottleneck assignment ≤ 1.
    let tolerances: Vec<f64> = poles.iter().map(|p| pole_tolerance(*p, poles)).collect();
    let scaled: Vec<Vec<f64>> = achieved_poles
        .iter()
        .map(|z| {
            poles
                .iter()
                .zip(&tolerances)
                .map(|(p, tol)| (z - p).norm() / tol)
                .collect()
        })
        .collect();
    let worst = bottleneck_assignment(&scaled, n).unwrap_or(f64::INFINITY);
    if worst.is_nan() || worst > 1.0 {
        let tolerance = tolerances.iter().fold(f64::INFINITY, |acc, t| acc.min(*t));
        return Err(LinalgError::PolePlacementInaccurate {
            max_pole_error,
            tolerance,
            condition_number: ctrb_info.condition_number,
        });
    }
    Ok(PolePlacement {
        k,
        achieved_poles,
        max_pole_error,
        controllability_condition: ctrb_info.condition_number,
    })
}

/// Allowed error for requested pole `p` given the whole requested set.
fn pole_tolerance(p: Complex<f64>, poles: &[Complex<f64>]) -> f64 {
    let scale = p.norm().max(1.0);
    let multiplicity = poles
        .iter()
        .filter(|q| (p - **q).norm() <= POLE_CLUSTER_REL * scale)
        .count()
        .max(1);
    let k = i32::try_from(multiplicity).unwrap_or(i32::MAX);
    POLE_TOLERANCE_REL.powf(1.0 / f64::from(k)) * scale
}

/// Scaled distance between the pole set and its conjugate under the best pairing.
fn conjugate_mismatch(poles: &[Complex<f64>]) -> f64 {
    let cost: Vec<Vec<f64>> = poles
        .iter()
        .map(|p| {
            poles
                .iter()
                .map(|q| (p - q.conj()).norm() / q.norm().max(1.0))
                .collect()
        })
        .collect();
    bottleneck_assignment(&cost, poles.len()).unwrap_or(f64::INFINITY)
}
