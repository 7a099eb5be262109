//! Decay and robust certificates of the implemented loop: P ≻ 0 with AᵀPA ⪯ ρ²P for the
//! linearized loop the firmware runs, nominally (`<law>.implemented.decay`) and with one
//! common P at every vertex of the parameter box (`<law>.implemented.robust`).
//!
//! Both reuse [`crate::certificates::decay`]: the best ρ by bisection, each candidate P
//! re-verified from eigenvalues without the solver. Two structures of the implemented loop
//! are used, each exact:
//! - **Decoupled blocks.** The yaw loop does not touch the balance loop in the
//!   linearization (zero entries, not small ones), so each connected block of the loop
//!   matrix is certified on its own and the block-diagonal P certifies the whole with the
//!   largest of the blocks' ρ.
//! - **Lines of equilibria.** A law with an integrator of the pitch error beside the
//!   position PD (PID, backstepping) has an eigenvalue at exactly 1 that no gain moves: at
//!   rest, the integral's torque and the position torque cancel at any position, so the
//!   robot can come to rest anywhere on a line (x, z). Such a block is certified on the
//!   complement of its conserved quantity wᵀξ (the invariant subspace wᵀξ = 0): it
//!   converges to the line, not to the origin, and the detail says so. At the vertices of
//!   the parameter box each loop has its own line; its transverse dynamics are written in
//!   the nominal transverse coordinates projected along its own line, and one P is sought
//!   for all of them.

use nalgebra::{DMatrix, DVector, SymmetricEigen};

use super::program::OpenLoopEnclosure;
use super::{ImplementedLoop, LoopGains, PitchLaw, Scope};
use crate::certificates::Certificate;
use crate::certificates::decay::{
    DecayOptions, EIGENVALUE_AT_ONE, common_decay, reduce_conserved_modes,
};
use crate::certificates::robust::{box_vertices, parameter_at};
use crate::gains::continuous_equivalent;
use crate::rigorous::interval_matrix::{IntervalMatrix, mul_exact_aware};
use crate::rigorous::{Claim, LoopEnclosure, PreparedLoop, Proven, Rigorous, prove_decay};
use model_spec::Spec;
use model_spec::interval::Interval;

/// A certified block of the loop, with the data that make the claim (for re-checks).
#[derive(Clone, Debug)]
pub struct CertifiedBlock {
    /// The loop states of the block.
    pub states: Vec<String>,
    /// Their indices in the loop state.
    pub indices: Vec<usize>,
    /// For a block with a line of equilibria: the transverse basis U (block coordinates
    /// ξ_b = U·η on the invariant subspace of the nominal loop).
    pub transverse: Option<DMatrix<f64>>,
    /// The balancing scale `diag(D)` (powers of two) of the certified coordinates: the
    /// matrices and P below are in `D⁻¹·η` (η the block's, or transverse, coordinates).
    pub scale: DVector<f64>,
    /// The matrices certified (one per loop; the transverse ones when reduced), balanced.
    pub matrices: Vec<DMatrix<f64>>,
    /// The Lyapunov matrix, when found.
    pub p: Option<DMatrix<f64>>,
    /// The certified rate.
    pub rho: Option<f64>,
}

/// A certificate of the implemented loop with the blocks behind it.
#[derive(Clone, Debug)]
pub struct LoopCertificate {
    /// The reported certificate.
    pub certificate: Certificate,
    /// The blocks, each with its matrices and P.
    pub blocks: Vec<CertifiedBlock>,
    /// The coordinates `S` the blocks are in (`S·ξ`, the loop's difference coordinates).
    pub coordinates: DMatrix<f64>,
}

/// The connected blocks of the union of the matrices' sparsity patterns (i ~ j when an
/// entry (i, j) or (j, i) is nonzero in any of them), each sorted.
pub fn decoupled_blocks(matrices: &[&DMatrix<f64>]) -> Vec<Vec<usize>> {
    let n = matrices.first().map_or(0, |m| m.nrows());
    let mut label: Vec<usize> = (0..n).collect();
    fn root(label: &mut [usize], mut i: usize) -> usize {
        while label[i] != i {
            label[i] = label[label[i]];
            i = label[i];
        }
        i
    }
    for m in matrices {
        for i in 0..n {
            for j in 0..n {
                if m[(i, j)] != 0.0 {
                    let (a, b) = (root(&mut label, i), root(&mut label, j));
                    if a != b {
                        label[a.max(b)] = a.min(b);
                    }
                }
            }
        }
    }
    let mut blocks: Vec<Vec<usize>> = Vec::new();
    let mut roots: Vec<usize> = Vec::new();
    for i in 0..n {
        let r = root(&mut label, i);
        match roots.iter().position(|&x| x == r) {
            Some(k) => blocks[k].push(i),
            None => {
                roots.push(r);
                blocks.push(vec![i]);
            }
        }
    }
    blocks
}

fn sub_block(m: &DMatrix<f64>, indices: &[usize]) -> DMatrix<f64> {
    DMatrix::from_fn(indices.len(), indices.len(), |i, j| {
        m[(indices[i], indices[j])]
    })
}

/// Null vectors of `m` for its `count` smallest singular values (eigenvectors of mᵀm).
fn null_vectors(m: &DMatrix<f64>, count: usize) -> Vec<DVector<f64>> {
    let eigen = SymmetricEigen::new(m.transpose() * m);
    let mut order: Vec<usize> = (0..m.ncols()).collect();
    order.sort_by(|&i, &j| eigen.eigenvalues[i].total_cmp(&eigen.eigenvalues[j]));
    order
        .iter()
        .take(count)
        .map(|&i| eigen.eigenvectors.column(i).into_owned())
        .collect()
}

/// Each matrix on the transverse subspace of its own line of equilibria, in the nominal
/// transverse coordinates (`basis`, spanning the nominal invariant subspace) projected
/// along its line: `A·U = U·A_red` with `U = (I − V(WᵀV)⁻¹Wᵀ)·basis`.
fn transverse_matrices(
    matrices: &[DMatrix<f64>],
    basis: &DMatrix<f64>,
    modes: usize,
) -> Result<Vec<DMatrix<f64>>, String> {
    let n = basis.nrows();
    matrices
        .iter()
        .map(|a| {
            let shifted = a - DMatrix::<f64>::identity(n, n);
            let right = DMatrix::from_columns(&null_vectors(&shifted, modes));
            let left = DMatrix::from_columns(&null_vectors(&shifted.transpose(), modes));
            let scale = a.norm().max(1.0);
            for (what, residual) in [
                ("right", (&shifted * &right).norm()),
                ("left", (shifted.transpose() * &left).norm()),
            ] {
                if residual > 1e-8 * scale {
                    return Err(format!(
                        "a vertex loop has no {what} eigenvector at 1 (residual {residual:.3e}): its line of equilibria is gone"
                    ));
                }
            }
            let coupling = left.transpose() * &right;
            let inverse = coupling
                .try_inverse()
                .ok_or("the line of equilibria and its conserved quantity are orthogonal (a Jordan block)")?;
            let projector = DMatrix::<f64>::identity(n, n) - &right * inverse * left.transpose();
            let u = projector * basis;
            let gram = u.transpose() * &u;
            let gram_inverse = gram
                .try_inverse()
                .ok_or("the projected transverse basis is degenerate")?;
            let reduced = &gram_inverse * u.transpose() * a * &u;
            let invariance = (a * &u - &u * &reduced).norm();
            if invariance > 1e-8 * scale {
                return Err(format!(
                    "the transverse subspace is not invariant to working precision (error {invariance:.3e})"
                ));
            }
            Ok(reduced)
        })
        .collect()
}

/// Raises each loop's entry of `radii` to the spectral radius of its matrix in `block`.
fn per_loop_radius(radii: &mut [f64], block: &[DMatrix<f64>]) {
    for (radius, a) in radii.iter_mut().zip(block) {
        let r = crate::linalg::spectral_radius(a).unwrap_or(f64::INFINITY);
        *radius = radius.max(r);
    }
}

/// The dominant poles of a loop matrix as text, ln(z)/Ts; with `skip_at_one`, the
/// structural eigenvalues at 1 are left out.
fn dominant_poles(a: &DMatrix<f64>, ts: f64, skip_at_one: bool) -> String {
    let Ok(poles) = crate::linalg::eigenvalues(a) else {
        return "eigenvalues not computed".into();
    };
    let one = nalgebra::Complex::new(1.0, 0.0);
    let mut poles: Vec<_> = poles
        .into_iter()
        .filter(|z| !(skip_at_one && (z - one).norm() <= EIGENVALUE_AT_ONE))
        .collect();
    poles.sort_by(|x, y| y.norm().total_cmp(&x.norm()));
    let top = poles.first().map_or(0.0, |p| p.norm());
    let leading: Vec<_> = poles
        .iter()
        .filter(|p| p.norm() >= top - 1e-9 && p.im >= 0.0)
        .copied()
        .collect();
    let continuous = continuous_equivalent(&leading, ts);
    let described: Vec<String> = continuous
        .iter()
        .map(|s| {
            if s.im.abs() < 1e-9 {
                format!("{:+.3}", s.re)
            } else {
                format!("{:+.3} ± {:.3}j", s.re, s.im.abs())
            }
        })
        .collect();
    format!("dominant pole(s) ln(z)/Ts = {} 1/s", described.join(", "))
}

/// How far above 1 a spectral radius must be for [`common_p_obstruction`] to call it an
/// obstruction (a margin for the eigenvalues' rounding; closer calls go to the solver).
pub const OBSTRUCTION_TOLERANCE: f64 = 1e-6;

/// Why no common P can exist for `matrices` (one per loop, named by `labels`), when a cheap
/// necessary condition shows it: with AᵢᵀPAᵢ ≺ P for every i, the map A ↦ AᵀPA is convex,
/// so the midpoint M = (Aᵢ + Aⱼ)/2 has MᵀPM ≺ P, and the product AᵢAⱼ contracts the
/// P-norm: both have spectral radius < 1. The worst midpoint and the worst product (its
/// radius as a per-step rate, √ρ(AᵢAⱼ)) over every pair are computed; `None` when
/// neither exceeds 1 by [`OBSTRUCTION_TOLERANCE`] (the LMI then decides).
pub fn common_p_obstruction(matrices: &[DMatrix<f64>], labels: &[String]) -> Option<String> {
    let label = |k: usize| labels.get(k).map_or("?", String::as_str);
    let radius = |m: &DMatrix<f64>| crate::linalg::spectral_radius(m).unwrap_or(f64::INFINITY);
    let (mut midpoint, mut product) = ((0.0_f64, 0, 0), (0.0_f64, 0, 0));
    for i in 0..matrices.len() {
        for j in i..matrices.len() {
            let r = radius(&((&matrices[i] + &matrices[j]) * 0.5));
            if r > midpoint.0 {
                midpoint = (r, i, j);
            }
            let r = radius(&(&matrices[i] * &matrices[j])).sqrt();
            if r > product.0 {
                product = (r, i, j);
            }
        }
    }
    let over = |r: f64| r > 1.0 + OBSTRUCTION_TOLERANCE;
    if !over(midpoint.0) && !over(product.0) {
        return None;
    }
    let mut reasons = Vec::new();
    if over(midpoint.0) && midpoint.1 == midpoint.2 {
        reasons.push(format!(
            "the loop at {} has spectral radius {:.6} > 1",
            label(midpoint.1),
            midpoint.0
        ));
    } else if over(midpoint.0) {
        reasons.push(format!(
            "the mean of the loop matrices at {} and at {} has spectral radius {:.6} > 1",
            label(midpoint.1),
            label(midpoint.2),
            midpoint.0
        ));
    }
    if over(product.0) && product.1 != product.2 {
        reasons.push(format!(
            "one step at {} then one at {} grows by {:.6} per step (the square root of the product's spectral radius)",
            label(product.1),
            label(product.2),
            product.0
        ));
    }
    Some(format!(
        "no common P exists: {}, while a common P would make every convex combination and every product of the loops contract",
        reasons.join(", and ")
    ))
}

/// Certifies a set of loop matrices (one per parameter point) block by block, with the
/// lines of equilibria reduced; `what` names the loops in the detail. The matrices are
/// first written in the coordinates `S·ξ` (the loop's difference coordinates), in which
/// the enclosures and the opened loops are given. `labels`
/// name the loops (`nominal`, then each vertex) in the detail. With more than one loop, a
/// block that [`common_p_obstruction`] shows to have no common P fails without a solve.
#[allow(clippy::too_many_arguments)]
pub fn certify_loops(
    name: &str,
    matrices: &[DMatrix<f64>],
    labels: &[String],
    enclosures: &[Result<IntervalMatrix, String>],
    opened: &[Result<OpenLoopEnclosure, String>],
    coordinates: &DMatrix<f64>,
    state_names: &[String],
    ts: f64,
    what: &str,
    options: &DecayOptions,
) -> LoopCertificate {
    let failed = |detail: String| LoopCertificate {
        certificate: Certificate::failed(name, detail),
        blocks: Vec::new(),
        coordinates: coordinates.clone(),
    };
    let Some(inverse) = coordinates.clone().try_inverse() else {
        return failed("the difference coordinates are singular".into());
    };
    let matrices: Vec<DMatrix<f64>> = matrices
        .iter()
        .map(|a| coordinates * a * &inverse)
        .collect();
    // The enclosures are written in these coordinates already
    // ([`super::program::LoopProgram::closed_loop_enclosure`]): transforming an enclosure
    // after the fact would lose the exact cancellation of a memory and its original.
    let enclosures: Vec<Result<IntervalMatrix, String>> = enclosures.to_vec();
    let opened: Vec<Result<OpenLoopEnclosure, String>> = opened.to_vec();
    let Some(nominal) = matrices.first() else {
        return failed("no loop to certify".into());
    };
    let radius = matrices
        .iter()
        .map(|a| crate::linalg::spectral_radius(a).unwrap_or(f64::INFINITY))
        .fold(0.0, f64::max);
    let references: Vec<&DMatrix<f64>> = matrices.iter().collect();
    let blocks = decoupled_blocks(&references);
    let mut certified = Vec::new();
    let mut texts = Vec::new();
    let (mut rho, mut margin, mut holds) = (0.0_f64, f64::INFINITY, true);
    let mut status = "solved".to_string();
    // Each loop's spectral radius off its structural eigenvalues (over its blocks, reduced).
    let mut radii = vec![0.0_f64; matrices.len()];
    // The first reason found why no common P exists, to lead the detail.
    let mut obstruction: Option<String> = None;
    // First every block's matrices (reduced and balanced) and whether a common P is ruled
    // out; then the LMIs, skipped for a set of loops once one block is ruled out (the
    // certificate fails whatever the others give).
    let mut prepared: Vec<(CertifiedBlock, String, Option<String>)> = Vec::new();
    for indices in blocks {
        let states: Vec<String> = indices.iter().map(|&i| state_names[i].clone()).collect();
        let block: Vec<DMatrix<f64>> = matrices.iter().map(|m| sub_block(m, &indices)).collect();
        let zero_input = DMatrix::zeros(indices.len(), 1);
        // The block itself, or its transverse part when it conserves a quantity.
        let reduction = match reduce_conserved_modes(&block[0], &zero_input) {
            None => Ok((block.clone(), None, String::new())),
            Some(Err(reason)) => Err(reason),
            Some(Ok(reduction)) => {
                let modes = reduction.conserved.len();
                transverse_matrices(&block, &reduction.basis, modes).map(|reduced| {
                    let described: Vec<String> = reduction
                        .conserved
                        .iter()
                        .map(|w| {
                            w.iter()
                                .zip(&states)
                                .filter(|(c, _)| c.abs() > 1e-6)
                                .map(|(c, s)| format!("{c:+.4}*{s}"))
                                .collect::<Vec<_>>()
                                .join(" ")
                        })
                        .collect();
                    (
                        reduced,
                        Some(reduction.basis.clone()),
                        format!(
                            " has a line of equilibria (an eigenvalue at exactly 1 that no gain moves: at rest the integral's torque and the position torque cancel at any position), so it converges to that line, not to the origin; it conserves {} and is certified on the subspace where that quantity is 0:",
                            described.join(" and ")
                        ),
                    )
                })
            }
        };
        let (reduced, transverse, line) = match reduction {
            Ok(reduction) => reduction,
            Err(reason) => {
                if block.len() > 1 {
                    per_loop_radius(&mut radii, &block);
                }
                let scale = DVector::from_element(block[0].nrows(), 1.0);
                let text = format!("block [{}]: {reason}", states.join(", "));
                prepared.push((
                    CertifiedBlock {
                        states,
                        indices,
                        transverse: None,
                        scale,
                        matrices: block,
                        p: None,
                        rho: None,
                    },
                    String::new(),
                    Some(text),
                ));
                continue;
            }
        };
        // Balancing (an exact similarity by powers of two) conditions the LMI: the loop
        // mixes radians, metres, newton-metres and their rates. For a set of loops it
        // balances their entrywise envelope max_k |A_k|: an entry that is nearly zero in the
        // nominal loop but not at a vertex (a transverse coordinate nearly decoupled from
        // another nominally) would otherwise be scaled up by as much as 2^21 at the vertex.
        let envelope = DMatrix::from_fn(reduced[0].nrows(), reduced[0].ncols(), |i, j| {
            reduced.iter().map(|a| a[(i, j)].abs()).fold(0.0, f64::max)
        });
        let (_, scale) = crate::linalg::balanced(&envelope);
        let reduced: Vec<DMatrix<f64>> = reduced
            .iter()
            .map(|a| DMatrix::from_fn(a.nrows(), a.ncols(), |i, j| a[(i, j)] * scale[j] / scale[i]))
            .collect();
        let mut failure = None;
        if reduced.len() > 1 {
            per_loop_radius(&mut radii, &reduced);
            if let Some(reason) = common_p_obstruction(&reduced, labels) {
                obstruction.get_or_insert_with(|| reason.clone());
                failure = Some(format!("block [{}]{line} {reason}", states.join(", ")));
            }
        }
        prepared.push((
            CertifiedBlock {
                states,
                indices,
                transverse,
                scale,
                matrices: reduced,
                p: None,
                rho: None,
            },
            line,
            failure,
        ));
    }
    let ruled_out = matrices.len() > 1 && prepared.iter().any(|(_, _, f)| f.is_some());
    for (mut block, line, failure) in prepared {
        let states = block.states.join(", ");
        if let Some(text) = failure {
            holds = false;
            margin = f64::NEG_INFINITY;
            texts.push(text);
        } else if ruled_out {
            texts.push(format!(
                "block [{states}]{line} not solved (another block has no common P)"
            ));
        } else {
            let result = common_decay(name, &block.matrices, options);
            let c = &result.certificate;
            holds &= c.holds;
            margin = margin.min(c.margin);
            rho = rho.max(c.value.unwrap_or(f64::INFINITY));
            if !c.holds {
                status = c.solver_status.clone();
            }
            texts.push(format!("block [{states}]{line} {}", c.detail));
            block.p = result.p;
            block.rho = c.value;
        }
        certified.push(block);
    }
    if ruled_out {
        holds = false;
        status = match &obstruction {
            Some(_) => "not run: no common P exists (see the detail)".into(),
            None => "not run: a block could not be reduced (see the detail)".into(),
        };
    }
    let structural = certified.iter().any(|b| b.transverse.is_some());
    let worst =
        radii.iter().enumerate().fold(
            (0, f64::NEG_INFINITY),
            |w, (k, &r)| if r > w.1 { (k, r) } else { w },
        );
    let off_one = if structural {
        " off the structural eigenvalue at 1"
    } else {
        ""
    };
    let verdict = if matrices.len() > 1 && worst.1 >= 1.0 {
        holds = false;
        format!(
            "the loop at {} has spectral radius {:.6}{off_one} >= 1: it is unstable, so no common P exists. ",
            labels.get(worst.0).map_or("?", String::as_str),
            worst.1
        )
    } else if matrices.len() > 1 {
        let stable = format!(
            "every loop is stable: spectral radius{off_one} {:.6} nominally, at most {:.6} (at {})",
            radii[0],
            worst.1,
            labels.get(worst.0).map_or("?", String::as_str)
        );
        match &obstruction {
            Some(reason) => format!("{reason}; {stable}. "),
            None => format!("{stable}. "),
        }
    } else if radius > 1.0 + 1e-9 || (radius >= 1.0 - 1e-12 && !structural) {
        format!(
            "spectral radius {radius:.6} > 1: unstable ({}). ",
            dominant_poles(&matrices[0], ts, false)
        )
    } else {
        format!(
            "spectral radius {radius:.6} ({}). ",
            dominant_poles(nominal, ts, structural)
        )
    };
    let mut certificate = Certificate {
        name: name.into(),
        holds,
        margin,
        // The verdict first, so that a failure's reason leads its line.
        detail: format!("{verdict}{what}: {}", texts.join("; ")),
        value: holds.then_some(rho),
        theta0_deg: None,
        theta_bound_deg: None,
        theta_measured_deg: None,
        solver_status: status,
        rigorous: Rigorous::unproven("the f64 certificate did not hold: nothing to prove"),
        relied_on: false,
        reported_only: false,
        proof: None,
    };
    if holds {
        let proof = if structural {
            prove_reduced(name, what, state_names, &opened, options)
        } else {
            prove_whole(name, what, state_names, &certified, &enclosures, rho)
        };
        match proof {
            Ok(proven) => certificate.set_proof(proven),
            Err(reason) => certificate.rigorous = Rigorous::unproven(reason),
        }
    }
    LoopCertificate {
        certificate,
        blocks: certified,
        coordinates: coordinates.clone(),
    }
}

/// Proves the certified blocks together over the loops' enclosures: the whole `S·A·S⁻¹`,
/// balanced by each block's powers of two (an exact similarity), with the block-diagonal P
/// of the f64 blocks and their largest ρ. The proof covers the whole matrix, so an
/// enclosure entry between blocks that is not exactly zero (a cancellation the intervals
/// cannot see, e.g. the heading in the mean of the two wheel angles) is covered too.
fn prove_whole(
    name: &str,
    what: &str,
    state_names: &[String],
    blocks: &[CertifiedBlock],
    enclosures: &[Result<IntervalMatrix, String>],
    rho: f64,
) -> Result<Proven, String> {
    let n = state_names.len();
    let mut scale = vec![1.0; n];
    let mut p = DMatrix::<f64>::zeros(n, n);
    for block in blocks {
        let block_p = block.p.as_ref().ok_or("not proven: a block has no P")?;
        for (r, &i) in block.indices.iter().enumerate() {
            scale[i] = block.scale[r];
            for (c, &j) in block.indices.iter().enumerate() {
                p[(i, j)] = block_p[(r, c)];
            }
        }
    }
    let mut loops = Vec::with_capacity(enclosures.len());
    for (index, enclosure) in enclosures.iter().enumerate() {
        let enclosure = enclosure
            .as_ref()
            .map_err(|e| format!("not proven: no enclosure of the loop: {e}"))?;
        // D⁻¹·A·D with D = diag(scale), powers of two: exact.
        let balanced = IntervalMatrix::from_fn(n, n, |i, j| {
            mul_exact_aware(enclosure.get(i, j), Interval::point(scale[j] / scale[i]))
        });
        loops.push(PreparedLoop::new(
            LoopEnclosure {
                label: if index == 0 {
                    "nominal".into()
                } else {
                    format!("vertex {index}")
                },
                a: balanced,
                b: IntervalMatrix::zeros(n, 1),
                gain: IntervalMatrix::zeros(1, n),
                discretization: None,
            },
            None,
        )?);
    }
    let claim = Claim {
        name,
        text: format!(
            "V(y) = y'Py with P > 0 decreases by at least the factor rho^2 at every step of every loop y+ = A y whose matrix lies in the enclosures: {what}, in the difference coordinates balanced by powers of two (the exact linearization lies in the enclosures: the signals' derivatives and the plant's ZOH in outward-rounded intervals)"
        ),
        states: state_names.to_vec(),
    };
    Ok(prove_decay(claim, &p, rho, &loops))
}

/// Proves a loop with a line of equilibria. The closed loop's enclosure hides the structure
/// that makes the eigenvalue at 1 exact, so the proof works on the loop opened at the total
/// torque (A_cl = A_ol + B_ol·K): there the position and the integral are read by the torque
/// alone, so their columns of [A_ol − I, B_ol] are exactly zero, which proves the conserved
/// quantity W (W·A_ol = W, W·B_ol = 0, enclosed by a verified solve) for every matrix of the
/// enclosures. [`crate::rigorous::reduction`] restricts the whole loop (every block, in the
/// difference coordinates balanced by powers of two) to the invariant subspace W·ξ = 0, and
/// a P solved anew on the restricted loop's centre is proven over its enclosure.
fn prove_reduced(
    name: &str,
    what: &str,
    state_names: &[String],
    opened: &[Result<OpenLoopEnclosure, String>],
    options: &DecayOptions,
) -> Result<Proven, String> {
    let unproven = |reason: String| format!("not proven: {reason}");
    let opened_loop = |open: &Result<OpenLoopEnclosure, String>| {
        open.clone()
            .map_err(|e| unproven(format!("the loop opened at the total torque: {e}")))
    };
    let first = opened_loop(opened.first().ok_or_else(|| unproven("no loop".into()))?)?;
    let n = first.a.nrows();
    let centre_of = |enclosure: &LoopEnclosure| {
        enclosure
            .closed()
            .map(|closed| closed.mid())
            .ok_or_else(|| unproven("the opened loop's enclosures do not fit together".into()))
    };
    // u = K·x, and the file's convention is u = −gain·x.
    let as_loop = |label: String, open: &OpenLoopEnclosure, scale: &[f64]| LoopEnclosure {
        label,
        // D⁻¹·A·D, D⁻¹·B and −K·D with D = diag(scale), powers of two: exact.
        a: IntervalMatrix::from_fn(n, n, |i, j| {
            mul_exact_aware(open.a.get(i, j), Interval::point(scale[j] / scale[i]))
        }),
        b: IntervalMatrix::from_fn(n, 1, |i, _| {
            mul_exact_aware(open.b.get(i, 0), Interval::point(1.0 / scale[i]))
        }),
        gain: IntervalMatrix::from_fn(1, n, |_, j| {
            mul_exact_aware(open.gain.get(0, j), Interval::point(-scale[j]))
        }),
        discretization: None,
    };
    let unit = vec![1.0; n];
    let (_, scale) = crate::linalg::balanced(&centre_of(&as_loop(String::new(), &first, &unit))?);
    let scale: Vec<f64> = scale.iter().copied().collect();
    let mut loops = Vec::with_capacity(opened.len());
    for (index, open) in opened.iter().enumerate() {
        let label = if index == 0 {
            "nominal".to_string()
        } else {
            format!("vertex {index}")
        };
        let enclosure = as_loop(label, &opened_loop(open)?, &scale);
        let conserved: Vec<Vec<f64>> =
            match reduce_conserved_modes(&centre_of(&enclosure)?, &DMatrix::zeros(n, 1)) {
                Some(Ok(reduction)) => reduction
                    .conserved
                    .iter()
                    .map(|w| w.iter().copied().collect())
                    .collect(),
                Some(Err(reason)) => return Err(unproven(reason)),
                None => {
                    return Err(unproven(format!(
                        "the {} loop's centre has no conserved quantity",
                        enclosure.label
                    )));
                }
            };
        loops.push(PreparedLoop::new(enclosure, Some(&conserved)).map_err(unproven)?);
    }
    let reductions: Vec<_> = loops.iter().filter_map(|l| l.reduction.as_ref()).collect();
    let Some(kept) = reductions.first().map(|r| r.kept.clone()) else {
        return Err(unproven("no reduced loop".into()));
    };
    if reductions.iter().any(|r| r.kept != kept) {
        return Err(unproven(
            "the loops keep different coordinates on their invariant subspaces".into(),
        ));
    }
    let centres: Vec<DMatrix<f64>> = reductions.iter().map(|r| r.reduced.mid()).collect();
    let solved = common_decay(name, &centres, options);
    let (Some(p), Some(rho)) = (solved.p, solved.certificate.value) else {
        return Err(unproven(format!(
            "no P on the restricted loop's centre: {}",
            solved.certificate.detail
        )));
    };
    let claim = Claim {
        name,
        text: format!(
            "V(y) = y'Py with P > 0 decreases by at least the factor rho^2 at every step of every loop y+ = R y whose matrix lies in the reduced enclosures: {what}, in the difference coordinates balanced by powers of two, opened at the total torque (A_cl = A - B*gain); R is the loop on the invariant subspace W x = 0 of its conserved quantity W (W [A - I, B] = 0, proven by the exactly-zero columns of [A - I, B] and a verified solve) in the coordinates y = x[kept], so the loop converges to its line of equilibria"
        ),
        states: kept.iter().map(|&i| state_names[i].clone()).collect(),
    };
    Ok(prove_decay(claim, &p, rho, &loops))
}

/// What the linearized implemented loop is, in words, for the certificates' details.
pub fn loop_description(law: PitchLaw, ts: f64) -> String {
    format!(
        "the implemented {} loop linearized at upright (the plant under a ZOH at Ts = {ts} s, the Kalman filter with the accelerometer compensation, odometry with the estimated pitch and one-sample differences, the law, the position PD, the yaw PD, and the one-sample memories; ideal sensors, every clamp idle)",
        law.name()
    )
}

/// `<law>.implemented.decay` of a built loop.
pub fn decay_certificate(
    spec: &Spec,
    implemented: &ImplementedLoop,
    options: &DecayOptions,
) -> LoopCertificate {
    let ts = spec.target.sample_time;
    certify_loops(
        &format!("{}.implemented.decay", implemented.law.name()),
        std::slice::from_ref(&implemented.closed_loop),
        &["nominal".to_string()],
        std::slice::from_ref(&implemented.closed_loop_enclosure),
        std::slice::from_ref(&implemented.open_loop_enclosure),
        &implemented.program.difference_coordinates(),
        &implemented.program.coordinate_names(),
        ts,
        &loop_description(implemented.law, ts),
        options,
    )
}

/// `<law>.implemented.robust`: one P for the loop at every vertex of the parameter box
/// (the plant's parameters at the vertex, the controller's nominal, as in the firmware).
pub fn robust_certificate(
    spec: &Spec,
    gains: &LoopGains,
    law: PitchLaw,
    options: &DecayOptions,
) -> LoopCertificate {
    let name = format!("{}.implemented.robust", law.name());
    let failed = |detail: String| LoopCertificate {
        certificate: Certificate::failed(&name, detail),
        blocks: Vec::new(),
        coordinates: DMatrix::zeros(0, 0),
    };
    let vertices = match box_vertices(spec) {
        Ok(vertices) => vertices,
        Err(reason) => return failed(reason),
    };
    let nominal = match ImplementedLoop::build(spec, gains, law, Scope::Full) {
        Ok(nominal) => nominal,
        Err(error) => return failed(format!("cannot build the implemented loop: {error}")),
    };
    let mut labels = vec!["nominal".to_string()];
    labels.extend(vertices.iter().map(|vertex| {
        let values: Vec<String> = vertex
            .iter()
            .map(|(name, value)| format!("{name}={value:.6}"))
            .map(|text| text.trim_end_matches('0').trim_end_matches('.').to_string())
            .collect();
        format!("vertex {}", values.join(", "))
    }));
    let mut matrices = vec![nominal.closed_loop.clone()];
    let mut enclosures = vec![nominal.closed_loop_enclosure.clone()];
    let mut opened = vec![nominal.open_loop_enclosure.clone()];
    for vertex in &vertices {
        match ImplementedLoop::build_with(spec, gains, law, Scope::Full, &|name| {
            parameter_at(spec, vertex, name)
        }) {
            Ok(built) => {
                matrices.push(built.closed_loop);
                enclosures.push(built.closed_loop_enclosure);
                opened.push(built.open_loop_enclosure);
            }
            Err(error) => {
                return failed(format!(
                    "cannot build the loop at a vertex of the box: {error}"
                ));
            }
        }
    }
    let ts = spec.target.sample_time;
    let mut result = certify_loops(
        &name,
        &matrices,
        &labels,
        &enclosures,
        &opened,
        &nominal.program.difference_coordinates(),
        &nominal.program.coordinate_names(),
        ts,
        &format!(
            "{} at the nominal point and the {} vertices of the box over {} uncertain parameters (the plant's parameters there, the controller's nominal)",
            loop_description(law, ts),
            vertices.len(),
            vertices.first().map_or(0, Vec::len)
        ),
        options,
    );
    result.certificate.detail.push_str(
        "; the vertices do not bound the family by convexity (the loop depends nonlinearly on the parameters): this certifies the vertices",
    );
    // As `.implemented.decay` is judged: it holds only when proven over the enclosures.
    let certificate = &mut result.certificate;
    if certificate.holds && !certificate.rigorous.holds {
        certificate.holds = false;
        certificate.value = None;
        certificate.detail = format!(
            "a common P is found and re-checked in f64, but the proof over the enclosures fails ({}): {}",
            certificate.rigorous.detail, certificate.detail
        );
    }
    result
}
