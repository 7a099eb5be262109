//! Rigorous certificates: every LMI result re-proven in interval and exact rational
//! arithmetic, and written out for an independent checker.
//!
//! The f64 certificates (`certificates/`) find P and ρ with the solver and re-check them from
//! eigenvalues. This module proves them:
//!
//! 1. the certified matrices are enclosed: the spec's symbolic Jacobian evaluated in
//!    outward-rounded intervals ([`crate::plant`]), its zero-order hold by a Taylor series with
//!    a rigorous remainder ([`expm`]), the closed loops with the exact (f64 or fixed-point)
//!    gains, and, for a loop with a conserved quantity, its restriction ([`reduction`]);
//! 2. P is rounded to a dyadic grid and ρ to 2⁻³²; every condition (P ≻ 0, ρ²P − AᵀPA ⪰ 0
//!    for every A of every enclosure, the region conditions) is proven by exact LDLᵀ pivots
//!    of its exact centre minus a rigorous radius bound ([`conditions`], [`exact`]);
//! 3. a ρ that does not survive is backed off upward on the 2⁻³² grid until the proof
//!    passes (or ρ reaches 1: then the certificate is only f64-checked);
//! 4. each proof becomes a [`proof::CertificateFile`].
//!
//! The API is for any loop: [`LoopEnclosure`] is an open loop's enclosures and an exact
//! gain; [`prove_decay`] proves a common decay rate for a set of them, [`prove_region`] the
//! saturation-region conditions.

pub mod conditions;
pub mod exact;
pub mod expm;
pub mod interval_matrix;
pub mod proof;
pub mod reduction;

use nalgebra::DMatrix;
use serde::Serialize;

use self::conditions::{
    ConditionProof, DecayCentre, decay_centre, dyadic_matrix, point_inside,
    prove_decay as prove_decay_at, prove_positive, prove_quadratic_bound, round_symmetric,
};
use self::exact::{Dyadic, DyadicMatrix};
use self::interval_matrix::IntervalMatrix;
use self::proof::{
    CertificateFile, ConditionRecord, DiscretizationRecord, EnclosureRecord, FORMAT, LoopRecord,
    RecordKind, ReductionRecord, exact, exact_rows,
};
use self::reduction::{ReducedEnclosure, reduce_enclosure};

/// The method of every proof made here.
pub const METHOD: &str = "interval enclosures + exact rational LDL'";

/// The method of a certificate that is only re-checked from f64 eigenvalues.
pub const F64_ONLY: &str = "f64 eigenvalues only";

/// ρ is rounded up to this grid, and backed off on it.
const RHO_GRID_BITS: i32 = 32;

/// The first back-off step of ρ above its rounding (then doubled).
const FIRST_BACKOFF: f64 = 1.0 / (1u64 << 24) as f64;

/// Bisection steps between the last failing and the first passing ρ.
const BACKOFF_BISECTIONS: usize = 12;

/// A certificate's rigorous verdict, the `rigorous` field of the report.
#[derive(Clone, Debug, Serialize)]
pub struct Rigorous {
    /// True when every condition was proven.
    pub holds: bool,
    /// The proven decay rate (null where ρ is not the figure, or nothing was proven).
    pub rho_proven: Option<f64>,
    /// The proven figure of merit, in the units of the certificate's `value` (ρ, or the
    /// certified pitch angle in degrees), when proven.
    pub value_proven: Option<f64>,
    /// The smallest proven margin over the conditions: each condition matrix ⪰ this·I
    /// (absolute, in the scale of its P).
    pub margin_proven: Option<f64>,
    /// How it was proven, or [`F64_ONLY`].
    pub method: String,
    /// What was proven, or why not.
    pub detail: String,
}

impl Rigorous {
    /// Not proven, and why.
    pub fn unproven(detail: impl Into<String>) -> Rigorous {
        Rigorous {
            holds: false,
            rho_proven: None,
            value_proven: None,
            margin_proven: None,
            method: F64_ONLY.into(),
            detail: detail.into(),
        }
    }
}

/// The enclosures of a zero-order-hold discretization and what they came from.
#[derive(Clone, Debug)]
pub struct DiscretizationEnclosure {
    /// The sample time, s.
    pub ts: f64,
    /// Continuous A.
    pub a: IntervalMatrix,
    /// Continuous B.
    pub b: IntervalMatrix,
    /// e^{A·Ts}.
    pub ad: IntervalMatrix,
    /// ∫₀^Ts e^{A·s} ds · B.
    pub bd: IntervalMatrix,
}

/// An open loop's enclosures and the gain that closes it.
#[derive(Clone, Debug)]
pub struct LoopEnclosure {
    /// Which loop, for reports.
    pub label: String,
    /// Open-loop A.
    pub a: IntervalMatrix,
    /// Open-loop B.
    pub b: IntervalMatrix,
    /// The gain, u = −gain·x: exact (a point enclosure) for a designed gain, an enclosure
    /// for a loop opened at one of its own signals (`implemented::program`).
    pub gain: IntervalMatrix,
    /// The discretization whose Ad, Bd are the top-left block of `a` and the top rows of
    /// `b`, when the loop is built on one.
    pub discretization: Option<DiscretizationEnclosure>,
}

impl LoopEnclosure {
    /// The enclosure of A − B·gain.
    pub fn closed(&self) -> Option<IntervalMatrix> {
        self.a.sub(&self.b.mul(&self.gain)?)
    }
}

/// A loop ready for a decay proof: the matrix the proof is about (its closed loop, or the
/// restriction to the complement of its conserved quantities).
#[derive(Clone, Debug)]
pub struct PreparedLoop {
    /// The loop.
    pub enclosure: LoopEnclosure,
    /// Its closed loop.
    pub closed: IntervalMatrix,
    /// The restriction, when the loop has conserved quantities.
    pub reduction: Option<ReducedEnclosure>,
}

impl PreparedLoop {
    /// Prepares a loop; `conserved` are the f64 conserved rows W when it has any.
    pub fn new(enclosure: LoopEnclosure, conserved: Option<&[Vec<f64>]>) -> Result<Self, String> {
        let closed = enclosure
            .closed()
            .ok_or("the loop's enclosures do not fit together")?;
        let reduction = match conserved {
            None => None,
            Some(rows) => Some(reduce_enclosure(&enclosure.a, &enclosure.b, &closed, rows)?),
        };
        Ok(PreparedLoop {
            enclosure,
            closed,
            reduction,
        })
    }

    /// The matrix the decay proof is about.
    fn decay_matrix(&self) -> &IntervalMatrix {
        self.reduction
            .as_ref()
            .map_or(&self.closed, |reduction| &reduction.reduced)
    }
}

/// The proven conditions of a certificate and its file.
#[derive(Clone, Debug)]
pub struct Proven {
    /// The verdict.
    pub rigorous: Rigorous,
    /// The file, when a proof was attempted (also for a failed one, for inspection).
    pub file: Option<CertificateFile>,
}

/// What a certificate file says it proves.
#[derive(Clone, Debug)]
pub struct Claim<'a> {
    /// The certificate's name.
    pub name: &'a str,
    /// The claim in words.
    pub text: String,
    /// The coordinates of P.
    pub states: Vec<String>,
}

/// A decay rate on the 2⁻³² grid, rounded up.
fn rho_on_grid(rho: f64) -> f64 {
    let scale = 2f64.powi(RHO_GRID_BITS);
    (rho * scale).ceil() / scale
}

/// The decay conditions of every loop at one ρ.
fn decay_conditions(
    p: &DyadicMatrix,
    rho: f64,
    loops: &[PreparedLoop],
    centres: &[DecayCentre],
) -> Vec<ConditionProof> {
    let rho_exact = Dyadic::from_f64(rho).unwrap_or_else(Dyadic::zero);
    loops
        .iter()
        .zip(centres)
        .map(|(prepared, centre)| {
            prove_decay_at(
                &format!("decay[{}]", prepared.enclosure.label),
                p,
                &rho_exact,
                centre,
            )
        })
        .collect()
}

/// The smallest ρ on the grid at or above `rho_f64` (and below 1) at which every decay
/// condition is proven, with the proofs; or the failed proofs at the rounded `rho_f64`.
fn backed_off_rho(
    p: &DyadicMatrix,
    rho_f64: f64,
    loops: &[PreparedLoop],
    centres: &[DecayCentre],
) -> Result<(f64, Vec<ConditionProof>), (f64, Vec<ConditionProof>)> {
    let all_hold = |proofs: &[ConditionProof]| proofs.iter().all(ConditionProof::holds);
    let start = rho_on_grid(rho_f64);
    let first = decay_conditions(p, start, loops, centres);
    if all_hold(&first) {
        return Ok((start, first));
    }
    let mut failing = start;
    let mut step = FIRST_BACKOFF;
    let (mut passing, mut proofs) = loop {
        let candidate = rho_on_grid(start + step);
        if candidate >= 1.0 {
            return Err((start, first));
        }
        let attempt = decay_conditions(p, candidate, loops, centres);
        if all_hold(&attempt) {
            break (candidate, attempt);
        }
        failing = candidate;
        step *= 2.0;
    };
    for _ in 0..BACKOFF_BISECTIONS {
        let middle = rho_on_grid(0.5 * (failing + passing));
        if middle >= passing || middle <= failing {
            break;
        }
        let attempt = decay_conditions(p, middle, loops, centres);
        if all_hold(&attempt) {
            passing = middle;
            proofs = attempt;
        } else {
            failing = middle;
        }
    }
    Ok((passing, proofs))
}

/// A rigorous check's outcome before it is filed.
struct Outcome {
    holds: bool,
    /// The decay rate the check is about, where ρ is the figure.
    rho_proven: Option<f64>,
    /// The figure of merit (ρ, or the certified pitch angle in degrees).
    value: f64,
    margin: f64,
    detail: String,
}

/// The verdict and the certificate file of a check: the figures count as proven only
/// when it holds.
fn proven(
    claim: Claim<'_>,
    outcome: Outcome,
    p: &DMatrix<f64>,
    rho: f64,
    level: Option<f64>,
    loops: &[PreparedLoop],
    conditions: Vec<ConditionRecord>,
) -> Proven {
    let holds = outcome.holds;
    let (discretizations, loop_records) = loop_records(loops);
    Proven {
        rigorous: Rigorous {
            holds,
            rho_proven: outcome.rho_proven.filter(|_| holds),
            value_proven: holds.then_some(outcome.value),
            margin_proven: holds.then_some(outcome.margin),
            method: if holds { METHOD } else { F64_ONLY }.into(),
            detail: outcome.detail,
        },
        file: Some(CertificateFile {
            format: FORMAT.into(),
            certificate: claim.name.into(),
            claim: claim.text,
            states: claim.states,
            p: exact_rows(p.nrows(), p.ncols(), |i, j| p[(i, j)]),
            rho: Some(exact(rho)),
            level: level.map(exact),
            discretizations,
            loops: loop_records,
            conditions,
        }),
    }
}

/// The file records of the loops and their discretizations.
fn loop_records(loops: &[PreparedLoop]) -> (Vec<DiscretizationRecord>, Vec<LoopRecord>) {
    let mut discretizations = Vec::new();
    let records = loops
        .iter()
        .map(|prepared| {
            let enclosure = &prepared.enclosure;
            let discretization = enclosure.discretization.as_ref().map(|d| {
                discretizations.push(DiscretizationRecord {
                    label: enclosure.label.clone(),
                    ts: exact(d.ts),
                    a: EnclosureRecord::of(&d.a),
                    b: EnclosureRecord::of(&d.b),
                    ad: EnclosureRecord::of(&d.ad),
                    bd: EnclosureRecord::of(&d.bd),
                });
                discretizations.len() - 1
            });
            LoopRecord {
                label: enclosure.label.clone(),
                discretization,
                a: EnclosureRecord::of(&enclosure.a),
                b: EnclosureRecord::of(&enclosure.b),
                gain: EnclosureRecord::of(&enclosure.gain),
                closed_loop: EnclosureRecord::of(&prepared.closed),
                reduction: prepared.reduction.as_ref().map(|r| ReductionRecord {
                    kept: r.kept.clone(),
                    pivots: r.pivots.clone(),
                    conserved: EnclosureRecord::of(&r.conserved),
                    reduced: EnclosureRecord::of(&r.reduced),
                }),
            }
        })
        .collect();
    (discretizations, records)
}

/// A condition's file record.
fn condition_record(proof: &ConditionProof) -> ConditionRecord {
    ConditionRecord {
        label: proof.label.clone(),
        kind: RecordKind::from(proof.kind),
        loop_index: None,
        rho_squared: None,
        row: None,
        bound: None,
        point: None,
        margin: exact(proof.margin),
        radius_bound: exact(proof.radius_bound),
        pivots: proof.ldlt.pivots.clone(),
    }
}

/// The decay conditions' records at the proven ρ.
fn decay_records(proofs: &[ConditionProof], rho: f64) -> Vec<ConditionRecord> {
    let rho_squared = Dyadic::from_f64(rho)
        .map(|r| r.mul(&r).to_rational_string())
        .unwrap_or_default();
    proofs
        .iter()
        .enumerate()
        .map(|(index, proof)| ConditionRecord {
            loop_index: Some(index),
            rho_squared: Some(rho_squared.clone()),
            ..condition_record(proof)
        })
        .collect()
}

/// The shared start of every proof: P rounded, P ≻ 0 proven, each loop's centre prepared.
fn prepare(
    p_f64: &DMatrix<f64>,
    loops: &[PreparedLoop],
) -> Result<(DMatrix<f64>, DyadicMatrix, ConditionProof, Vec<DecayCentre>), String> {
    let p = round_symmetric(p_f64);
    let p_exact = dyadic_matrix(&p).ok_or("P has a non-finite entry")?;
    let positive = prove_positive("P", &p);
    let centres = loops
        .iter()
        .map(|prepared| {
            let matrix = prepared.decay_matrix();
            if matrix.nrows() != p.nrows() || matrix.ncols() != p.nrows() {
                return Err(format!(
                    "loop {}: a {}x{} matrix for a {}x{} P",
                    prepared.enclosure.label,
                    matrix.nrows(),
                    matrix.ncols(),
                    p.nrows(),
                    p.nrows()
                ));
            }
            decay_centre(&p, matrix).ok_or_else(|| {
                format!(
                    "loop {}: the enclosure is unbounded",
                    prepared.enclosure.label
                )
            })
        })
        .collect::<Result<Vec<_>, String>>()?;
    Ok((p, p_exact, positive, centres))
}

/// The smallest margin and the first failure over a set of proofs.
fn summarize(proofs: &[&ConditionProof]) -> (f64, Option<String>) {
    let margin = proofs
        .iter()
        .map(|p| p.margin)
        .fold(f64::INFINITY, f64::min);
    let failure = proofs.iter().find_map(|p| p.failure());
    (margin, failure)
}

/// Proves P ≻ 0 and ρ²P − AᵀPA ⪰ margin·I for every A of every loop's enclosure, with ρ
/// backed off upward from `rho_f64` until the proof passes.
pub fn prove_decay(
    claim: Claim<'_>,
    p_f64: &DMatrix<f64>,
    rho_f64: f64,
    loops: &[PreparedLoop],
) -> Proven {
    let (p, p_exact, positive, centres) = match prepare(p_f64, loops) {
        Ok(prepared) => prepared,
        Err(reason) => {
            return Proven {
                rigorous: Rigorous::unproven(reason),
                file: None,
            };
        }
    };
    let (rho, decay, passed) = match backed_off_rho(&p_exact, rho_f64, loops, &centres) {
        Ok((rho, proofs)) => (rho, proofs, true),
        Err((rho, proofs)) => (rho, proofs, false),
    };
    let all: Vec<&ConditionProof> = std::iter::once(&positive).chain(&decay).collect();
    let (margin, failure) = summarize(&all);
    let holds = passed && failure.is_none() && rho < 1.0;
    let detail = if holds {
        format!(
            "proven: P > 0 and rho^2 P - A'PA >= {margin:.3e} I for every A of {} interval enclosure(s), rho = {rho:.9} (f64 rho {rho_f64:.9}, gap {:.2e})",
            loops.len(),
            rho - rho_f64
        )
    } else {
        format!(
            "not proven below rho = 1 (f64 rho {rho_f64:.9}): {}",
            failure.unwrap_or_else(|| "rho reached 1".into())
        )
    };
    let mut conditions = vec![condition_record(&positive)];
    conditions.extend(decay_records(&decay, rho));
    proven(
        claim,
        Outcome {
            holds,
            rho_proven: Some(rho),
            value: rho,
            margin,
            detail,
        },
        &p,
        rho,
        None,
        loops,
        conditions,
    )
}

/// A bound |g·x| ≤ bound that a region certificate's ellipsoid must satisfy.
#[derive(Clone, Debug)]
pub struct RegionBound {
    /// What it is.
    pub label: String,
    /// g.
    pub row: Vec<f64>,
    /// The bound.
    pub bound: f64,
}

/// A proven region: the level of the sublevel set and the largest proven pitch angle.
#[derive(Clone, Debug)]
pub struct ProvenRegion {
    /// The proof.
    pub proven: Proven,
    /// The proven initial pitch angle, rad (when proven).
    pub theta0: Option<f64>,
}

/// Proves a saturation-region certificate: P ≻ 0, the vertex loops contract P at ρ (backed
/// off from `rho_f64` if needed), every `bounds` row satisfies |g·x| ≤ bound on
/// {xᵀPx ≤ level} (the level backed off below 1 if needed), and the pitch point θ₀·e_pitch
/// lies in it, with θ₀ as large as the exact test allows.
pub fn prove_region(
    claim: Claim<'_>,
    p_f64: &DMatrix<f64>,
    rho_f64: f64,
    loops: &[PreparedLoop],
    bounds: &[RegionBound],
    pitch_index: usize,
) -> ProvenRegion {
    let unproven = |reason: String| ProvenRegion {
        proven: Proven {
            rigorous: Rigorous::unproven(reason),
            file: None,
        },
        theta0: None,
    };
    let (p, p_exact, positive, centres) = match prepare(p_f64, loops) {
        Ok(prepared) => prepared,
        Err(reason) => return unproven(reason),
    };
    if pitch_index >= p.nrows() {
        return unproven("the pitch index is outside P".into());
    }
    let (rho, decay, decay_passed) = match backed_off_rho(&p_exact, rho_f64, loops, &centres) {
        Ok((rho, proofs)) => (rho, proofs, true),
        Err((rho, proofs)) => (rho, proofs, false),
    };
    // The level: 1 (the solver's), backed off by 2^-30, 2^-29, ... until every bound holds.
    let bound_proofs = |level: &Dyadic| -> Vec<ConditionProof> {
        bounds
            .iter()
            .map(|b| prove_quadratic_bound(&b.label, &p_exact, &b.row, level, b.bound))
            .collect()
    };
    let mut level_f64 = 1.0;
    let mut level = Dyadic::from_f64(1.0).unwrap_or_else(Dyadic::zero);
    let mut region = bound_proofs(&level);
    let mut backoff = 2f64.powi(-30);
    while !region.iter().all(ConditionProof::holds) && backoff < 0.5 {
        level_f64 = 1.0 - backoff;
        level = Dyadic::from_f64(level_f64).unwrap_or_else(Dyadic::zero);
        region = bound_proofs(&level);
        backoff *= 2.0;
    }
    // θ₀ = sqrt(level / P_pp), rounded down until θ₀²·P_pp ≤ level holds exactly.
    let mut theta0 = (level_f64 / p[(pitch_index, pitch_index)]).sqrt();
    let mut point_holds = false;
    let mut point = Vec::new();
    for _ in 0..8 {
        if !theta0.is_finite() {
            break;
        }
        point = (0..p.nrows())
            .map(|i| if i == pitch_index { theta0 } else { 0.0 })
            .collect::<Vec<f64>>();
        let exact_point: Vec<Dyadic> = point
            .iter()
            .map(|x| Dyadic::from_f64(*x).unwrap_or_else(Dyadic::zero))
            .collect();
        if point_inside(&p_exact, &exact_point, &level) {
            point_holds = true;
            break;
        }
        theta0 = theta0.next_down();
    }
    let all: Vec<&ConditionProof> = std::iter::once(&positive)
        .chain(&decay)
        .chain(&region)
        .collect();
    let (margin, failure) = summarize(&all);
    let holds = decay_passed && failure.is_none() && rho < 1.0 && point_holds;
    let detail = if holds {
        format!(
            "proven: P > 0, both vertex loops contract P at rho = {rho:.9} (asked {rho_f64:.9}), every bound holds on x'Px <= {level_f64:.12}, and the pitch {:.4} deg lies in it; smallest margin {margin:.3e}",
            theta0.to_degrees()
        )
    } else {
        format!(
            "not proven: {}",
            failure.unwrap_or_else(|| if point_holds {
                "rho reached 1".into()
            } else {
                "the pitch point is not inside the ellipsoid".into()
            })
        )
    };
    let mut conditions = vec![condition_record(&positive)];
    conditions.extend(decay_records(&decay, rho));
    conditions.extend(
        region
            .iter()
            .zip(bounds)
            .map(|(proof, bound)| ConditionRecord {
                row: Some(bound.row.iter().map(|x| exact(*x)).collect()),
                bound: Some(exact(bound.bound)),
                ..condition_record(proof)
            }),
    );
    conditions.push(ConditionRecord {
        label: "pitch point inside".into(),
        kind: RecordKind::PointInside,
        loop_index: None,
        rho_squared: None,
        row: None,
        bound: None,
        point: Some(point.iter().map(|x| exact(*x)).collect()),
        margin: "0".into(),
        radius_bound: "0".into(),
        pivots: Vec::new(),
    });
    ProvenRegion {
        proven: proven(
            claim,
            Outcome {
                holds,
                rho_proven: None,
                value: theta0.to_degrees(),
                margin,
                detail,
            },
            &p,
            rho,
            Some(level_f64),
            loops,
            conditions,
        ),
        theta0: holds.then_some(theta0),
    }
}
