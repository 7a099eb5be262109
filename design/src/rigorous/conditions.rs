//! Proofs of symmetric matrix inequalities S ⪰ margin·I, exactly, for every matrix of an
//! interval enclosure.
//!
//! Every condition is reduced to one exact test: the dyadic matrix S_c − (δ + margin)·I has
//! positive exact LDLᵀ pivots ([`exact_ldlt`]), where S_c is the condition at the centre of
//! the enclosure, computed exactly, and δ a rigorous upper bound of ‖S − S_c‖₂ over the
//! enclosure (0 for a condition without intervals). Then λ_min(S) ≥ λ_min(S_c) − δ > margin
//! for every S the enclosure allows.
//!
//! For the decay condition ρ²P − AᵀPA with A = A_c + ΔA, |ΔA| ≤ R entrywise:
//!
//! ```text
//! |AᵀPA − A_cᵀPA_c| ≤ E = Rᵀ|P||A_c| + |A_c|ᵀ|P|R + Rᵀ|P|R   (entrywise)
//! ‖ΔS‖₂ ≤ ‖E‖₂ ≤ ‖E‖∞ = δ                                  (E is symmetric and ≥ 0)
//! ```
//!
//! The margin is chosen from an f64 estimate of λ_min(S_c) and then proven; a margin that
//! does not survive is retried at 0 (S_c − δ·I ≻ 0 still proves S ≻ 0).

use model_spec::interval::Interval;
use nalgebra::{DMatrix, SymmetricEigen};

use super::exact::{Dyadic, DyadicMatrix, ExactLdlt, exact_ldlt};
use super::interval_matrix::IntervalMatrix;

/// The kind of a proven condition, as the certificate files name it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ConditionKind {
    /// P ⪰ margin·I.
    Positive,
    /// ρ²P − AᵀPA ⪰ margin·I for every A of a loop's enclosure.
    Decay,
    /// bound²·P − level·gᵀg ⪰ margin·I: |g·x| ≤ bound on {xᵀPx ≤ level}.
    QuadraticBound,
}

/// One proven (or refuted) condition.
#[derive(Clone, Debug)]
pub struct ConditionProof {
    /// What it is, e.g. `decay[nominal]`.
    pub label: String,
    /// Its kind.
    pub kind: ConditionKind,
    /// The margin claimed (exact dyadic): S ⪰ margin·I.
    pub margin: f64,
    /// The radius bound δ ≥ ‖S − S_c‖₂ over the enclosure (0 without intervals).
    pub radius_bound: f64,
    /// The exact LDLᵀ of S_c − (δ + margin)·I.
    pub ldlt: ExactLdlt,
}

impl ConditionProof {
    /// True when every pivot is positive.
    pub fn holds(&self) -> bool {
        self.ldlt.positive_definite()
    }

    /// Why it fails, naming the pivot, or `None` when it holds.
    pub fn failure(&self) -> Option<String> {
        let pivot = self.ldlt.failing_pivot?;
        let value = self.ldlt.pivots.get(pivot - 1).copied().unwrap_or(f64::NAN);
        Some(format!(
            "{}: LDL' pivot {pivot} of S_c - (delta + margin) I is {value:.3e} <= 0 (delta = {:.3e}, margin = {:.3e})",
            self.label, self.radius_bound, self.margin
        ))
    }
}

/// An exact dyadic matrix from an f64 one (every f64 is dyadic); `None` for ∞/NaN entries.
pub fn dyadic_matrix(matrix: &DMatrix<f64>) -> Option<DyadicMatrix> {
    let mut finite = true;
    let result = DyadicMatrix::from_fn(matrix.nrows(), matrix.ncols(), |i, j| {
        Dyadic::from_f64(matrix[(i, j)]).unwrap_or_else(|| {
            finite = false;
            Dyadic::zero()
        })
    });
    finite.then_some(result)
}

/// The symmetric part of `p` rounded to the grid 2^−k with the largest k that keeps every
/// entry within 52 bits, so that each entry is an exact f64 and an i64/2^k.
pub fn round_symmetric(p: &DMatrix<f64>) -> DMatrix<f64> {
    let symmetric = (p + p.transpose()) * 0.5;
    let largest = symmetric.iter().map(|x| x.abs()).fold(0.0, f64::max);
    if !(largest.is_finite() && largest > 0.0) {
        return symmetric;
    }
    let frac_bits = 52 - (largest.log2().ceil() as i32 + 1);
    let scale = 2f64.powi(frac_bits);
    let n = symmetric.nrows();
    DMatrix::from_fn(n, n, |i, j| {
        let (r, c) = if i <= j { (i, j) } else { (j, i) };
        (symmetric[(r, c)] * scale).round() / scale
    })
}

/// The exact centre (lo + hi)/2 of an enclosure.
pub fn exact_centre(enclosure: &IntervalMatrix) -> Option<DyadicMatrix> {
    let mut finite = true;
    let centre = DyadicMatrix::from_fn(enclosure.nrows(), enclosure.ncols(), |i, j| {
        let entry = enclosure.get(i, j);
        match (Dyadic::from_f64(entry.lo), Dyadic::from_f64(entry.hi)) {
            (Some(lo), Some(hi)) => lo.add(&hi).scale_pow2(-1),
            _ => {
                finite = false;
                Dyadic::zero()
            }
        }
    });
    finite.then_some(centre)
}

/// Upper bounds of the entrywise radius (hi − lo)/2 and of the centre's magnitude.
fn radius_and_magnitude(enclosure: &IntervalMatrix) -> (IntervalMatrix, IntervalMatrix) {
    let radius = IntervalMatrix::from_fn(enclosure.nrows(), enclosure.ncols(), |i, j| {
        let entry = enclosure.get(i, j);
        let width = (Interval::point(entry.hi) - Interval::point(entry.lo)).hi;
        // Halving is exact unless the width is subnormal; then round the half up.
        let half = width * 0.5;
        Interval::point(
            if half * 2.0 == width {
                half
            } else {
                half.next_up()
            }
            .max(0.0),
        )
    });
    (radius, enclosure.magnitudes())
}

/// A loop's enclosure prepared for decay proofs against one P: the exact A_cᵀPA_c and δ.
#[derive(Clone, Debug)]
pub struct DecayCentre {
    /// A_cᵀ·P·A_c, exactly.
    pub quadratic: DyadicMatrix,
    /// δ ≥ ‖AᵀPA − A_cᵀPA_c‖₂ for every A of the enclosure.
    pub radius_bound: f64,
}

/// The exact centre term and the radius bound of ρ²P − AᵀPA over `enclosure`.
pub fn decay_centre(p: &DMatrix<f64>, enclosure: &IntervalMatrix) -> Option<DecayCentre> {
    let p_exact = dyadic_matrix(p)?;
    let centre = exact_centre(enclosure)?;
    let quadratic = centre.transpose().mul(&p_exact).mul(&centre);
    let (radius, magnitude) = radius_and_magnitude(enclosure);
    let p_abs = IntervalMatrix::from_points(&p.abs());
    let radius_t = radius.transpose();
    let cross = radius_t.mul(&p_abs)?.mul(&magnitude)?;
    let second = radius_t.mul(&p_abs)?.mul(&radius)?;
    let n = p.nrows();
    let mut norm: f64 = 0.0;
    for i in 0..n {
        let row = (0..n).fold(Interval::point(0.0), |sum, j| {
            sum + Interval::point(cross.get(i, j).hi)
                + Interval::point(cross.get(j, i).hi)
                + Interval::point(second.get(i, j).hi)
        });
        norm = norm.max(row.hi);
    }
    norm.is_finite().then_some(DecayCentre {
        quadratic,
        radius_bound: norm,
    })
}

/// Proves S_c − (δ + margin)·I ≻ 0 with a margin from an f64 estimate of λ_min(S_c).
pub fn prove_shifted(
    label: &str,
    kind: ConditionKind,
    centre: &DyadicMatrix,
    radius_bound: f64,
) -> ConditionProof {
    let n = centre.nrows();
    let approximate = DMatrix::from_fn(n, n, |i, j| centre.get(i, j).to_f64());
    let symmetric = (&approximate + approximate.transpose()) * 0.5;
    let smallest = SymmetricEigen::new(symmetric.clone())
        .eigenvalues
        .iter()
        .copied()
        .fold(f64::INFINITY, f64::min);
    let scale = symmetric.iter().map(|x| x.abs()).fold(0.0, f64::max);
    // The f64 eigenvalue is off by a few ulps of the matrix's scale; stay well inside.
    let slack = 64.0 * f64::EPSILON * scale * n as f64;
    let estimate = (smallest - radius_bound) * (1.0 - 1e-6) - slack;
    let attempt = |margin: f64| -> Option<ConditionProof> {
        let shift = Dyadic::from_f64(radius_bound)?.add(&Dyadic::from_f64(margin)?);
        Some(ConditionProof {
            label: label.into(),
            kind,
            margin,
            radius_bound,
            ldlt: exact_ldlt(&centre.shift_diagonal(&shift)),
        })
    };
    let unprovable = || ConditionProof {
        label: label.into(),
        kind,
        margin: 0.0,
        radius_bound,
        ldlt: ExactLdlt {
            pivots: vec![f64::NAN],
            failing_pivot: Some(1),
        },
    };
    if estimate.is_finite()
        && estimate > 0.0
        && let Some(proof) = attempt(estimate).filter(ConditionProof::holds)
    {
        return proof;
    }
    attempt(0.0).unwrap_or_else(unprovable)
}

/// Proves P ⪰ margin·I exactly.
pub fn prove_positive(label: &str, p: &DMatrix<f64>) -> ConditionProof {
    match dyadic_matrix(p) {
        Some(exact) => prove_shifted(label, ConditionKind::Positive, &exact, 0.0),
        None => prove_shifted(
            label,
            ConditionKind::Positive,
            &DyadicMatrix::from_fn(1, 1, |_, _| Dyadic::zero()),
            0.0,
        ),
    }
}

/// Proves ρ²P − AᵀPA ⪰ margin·I over a loop's enclosure, given its prepared centre.
pub fn prove_decay(
    label: &str,
    p: &DyadicMatrix,
    rho: &Dyadic,
    centre: &DecayCentre,
) -> ConditionProof {
    let condition = p.scale(&rho.mul(rho)).sub(&centre.quadratic);
    prove_shifted(label, ConditionKind::Decay, &condition, centre.radius_bound)
}

/// Proves bound²·P − level·gᵀg ⪰ margin·I, i.e. |g·x| ≤ bound on {xᵀPx ≤ level}
/// (by the Schur complement of [bound²/level, g; gᵀ, P] ⪰ 0, with P ≻ 0).
pub fn prove_quadratic_bound(
    label: &str,
    p: &DyadicMatrix,
    row: &[f64],
    level: &Dyadic,
    bound: f64,
) -> ConditionProof {
    let n = p.nrows();
    let exact_row: Option<Vec<Dyadic>> = row.iter().map(|x| Dyadic::from_f64(*x)).collect();
    let (Some(g), Some(bound)) = (exact_row, Dyadic::from_f64(bound)) else {
        return prove_shifted(
            label,
            ConditionKind::QuadraticBound,
            &DyadicMatrix::from_fn(1, 1, |_, _| Dyadic::zero()),
            0.0,
        );
    };
    let bound_squared = bound.mul(&bound);
    let condition = DyadicMatrix::from_fn(n, n, |i, j| {
        p.get(i, j)
            .mul(&bound_squared)
            .sub(&level.mul(&g[i].mul(&g[j])))
    });
    prove_shifted(label, ConditionKind::QuadraticBound, &condition, 0.0)
}

/// Whether xᵀPx ≤ level, exactly.
pub fn point_inside(p: &DyadicMatrix, point: &[Dyadic], level: &Dyadic) -> bool {
    let n = p.nrows();
    let mut value = Dyadic::zero();
    for i in 0..n {
        for j in 0..n {
            value = value.add(&point[i].mul(p.get(i, j)).mul(&point[j]));
        }
    }
    value.compare(level) != std::cmp::Ordering::Greater
}
