//! A rigorous restriction of a loop to the complement of its conserved quantities.
//!
//! A conserved quantity W·x (W·A_ol = W, W·B_ol = 0) is a left null vector of the n × (n+m)
//! matrix M = [A_ol − I, B_ol]. The proof rests on the model's structure: the columns of M's
//! enclosure that are exactly zero impose nothing, and on the other n − k columns C the
//! conserved rows are normalized to the identity on k pivot states J (W_J = I). Then
//! W_{J'}·M_{J',C} = −M_{J,C} is a square interval system, solved with a verified enclosure
//! (a Krawczyk/Rump-style residual bound): ‖I − R·M_{J',C}‖∞ = β < 1 proves every matrix of
//! the enclosure nonsingular and gives |x − x̃| ≤ ‖R(b − M·x̃)‖∞/(1 − β). For the true
//! matrices the solution satisfies every equation (the skipped ones are 0 = 0), so the true
//! W lies in the enclosure and {x : W·x = 0} is exactly invariant.
//!
//! On that subspace x = U·y with y = x_{J'}, U's rows J' the identity and rows J = −W_{J'},
//! and the loop is y⁺ = R·y with R = (A_cl)_{J',:}·U, enclosed by interval products.

use model_spec::interval::Interval;
use nalgebra::DMatrix;

use super::interval_matrix::{IntervalMatrix, add_exact_aware, is_exact_zero};

/// A loop restricted to {x : W·x = 0}, with the enclosures that prove it.
#[derive(Clone, Debug)]
pub struct ReducedEnclosure {
    /// The states kept as coordinates y = x_{J'} (indices into the loop's states).
    pub kept: Vec<usize>,
    /// The pivot states J on which W is the identity.
    pub pivots: Vec<usize>,
    /// The conserved rows W (k × n), W_J = I exactly.
    pub conserved: IntervalMatrix,
    /// The reduced loop R ((n − k) × (n − k)).
    pub reduced: IntervalMatrix,
}

/// Pivot columns of the f64 conserved rows by Gaussian elimination with full pivoting.
fn pivot_columns(conserved: &[Vec<f64>], n: usize) -> Vec<usize> {
    let mut rows: Vec<Vec<f64>> = conserved.to_vec();
    let mut pivots = Vec::new();
    for r in 0..rows.len() {
        let Some((column, _)) = (0..n)
            .filter(|c| !pivots.contains(c))
            .map(|c| (c, rows[r][c].abs()))
            .max_by(|a, b| a.1.total_cmp(&b.1))
        else {
            break;
        };
        pivots.push(column);
        let pivot_row = rows[r].clone();
        for row in rows.iter_mut().skip(r + 1) {
            let factor = row[column] / pivot_row[column];
            for c in 0..n {
                row[c] -= factor * pivot_row[c];
            }
        }
    }
    pivots
}

/// The verified enclosure of the solutions X (columns) of A·X = B for every A, B of the
/// enclosures, or why it cannot be verified.
fn verified_solve(a: &IntervalMatrix, b: &IntervalMatrix) -> Result<IntervalMatrix, String> {
    let n = a.nrows();
    let approximate = a.mid();
    let inverse = approximate
        .clone()
        .try_inverse()
        .ok_or("the centre of the conserved-quantity system is singular")?;
    let solution = &inverse * b.mid();
    let inverse_enclosure = IntervalMatrix::from_points(&inverse);
    let shape = || "conserved-quantity system: shapes do not match".to_string();
    let contraction = IntervalMatrix::identity(n)
        .sub(&inverse_enclosure.mul(a).ok_or_else(shape)?)
        .ok_or_else(shape)?;
    let beta = contraction.infinity_norm_upper();
    if beta.is_nan() || beta >= 1.0 {
        return Err(format!(
            "the conserved-quantity system is not verifiably regular (||I - R A|| = {beta:.3e} >= 1)"
        ));
    }
    let solution_enclosure = IntervalMatrix::from_points(&solution);
    let residual = inverse_enclosure
        .mul(
            &b.sub(&a.mul(&solution_enclosure).ok_or_else(shape)?)
                .ok_or_else(shape)?,
        )
        .ok_or_else(shape)?;
    let denominator = Interval::point(1.0) - Interval::point(beta);
    Ok(IntervalMatrix::from_fn(n, b.ncols(), |i, j| {
        let column_norm = (0..n).map(|r| residual.get(r, j).mag()).fold(0.0, f64::max);
        let error = Interval::point(column_norm)
            .div(denominator)
            .map_or(f64::INFINITY, |q| q.hi);
        add_exact_aware(
            Interval::point(solution[(i, j)]),
            Interval::symmetric(error),
        )
    }))
}

/// Restricts the closed loop A_ol − B_ol·K to the complement of the conserved rows
/// `conserved_f64` (from the f64 analysis), rigorously.
pub fn reduce_enclosure(
    open_a: &IntervalMatrix,
    open_b: &IntervalMatrix,
    closed: &IntervalMatrix,
    conserved_f64: &[Vec<f64>],
) -> Result<ReducedEnclosure, String> {
    let n = open_a.nrows();
    let m = open_b.ncols();
    let k = conserved_f64.len();
    let constraint = {
        let mut matrix = IntervalMatrix::zeros(n, n + m);
        matrix.set_block(
            0,
            0,
            &open_a
                .sub(&IntervalMatrix::identity(n))
                .ok_or("conserved-quantity system: A is not square")?,
        );
        matrix.set_block(0, n, open_b);
        matrix
    };
    let active: Vec<usize> = (0..n + m)
        .filter(|&c| (0..n).any(|r| !is_exact_zero(constraint.get(r, c))))
        .collect();
    if active.len() != n - k {
        return Err(format!(
            "the conserved quantity is not structural: [A - I, B] has {} columns that are not exactly zero, {} expected for {k} conserved quantit{} of {n} states",
            active.len(),
            n - k,
            if k == 1 { "y" } else { "ies" }
        ));
    }
    let pivots = pivot_columns(conserved_f64, n);
    if pivots.len() != k {
        return Err("the conserved rows are linearly dependent".into());
    }
    let kept: Vec<usize> = (0..n).filter(|i| !pivots.contains(i)).collect();
    // W_{J'}·M_{J',C} = −M_{J,C}, transposed: M_{J',C}ᵀ·W_{J'}ᵀ = −M_{J,C}ᵀ.
    let system = constraint.select(&kept, &active).transpose();
    let right = constraint
        .select(&pivots, &active)
        .transpose()
        .scale(Interval::point(-1.0));
    let free_part = verified_solve(&system, &right)?.transpose();
    let mut conserved = IntervalMatrix::zeros(k, n);
    for (row, &pivot) in pivots.iter().enumerate() {
        conserved.set(row, pivot, Interval::point(1.0));
        for (column, &state) in kept.iter().enumerate() {
            conserved.set(row, state, free_part.get(row, column));
        }
    }
    // U: rows J' the identity, rows J = −W_{J'}.
    let mut basis = IntervalMatrix::zeros(n, n - k);
    for (column, &state) in kept.iter().enumerate() {
        basis.set(state, column, Interval::point(1.0));
    }
    for (row, &pivot) in pivots.iter().enumerate() {
        for column in 0..n - k {
            basis.set(pivot, column, -free_part.get(row, column));
        }
    }
    let all: Vec<usize> = (0..n).collect();
    let reduced = closed
        .select(&kept, &all)
        .mul(&basis)
        .ok_or("reduced loop: shapes do not match")?;
    Ok(ReducedEnclosure {
        kept,
        pivots,
        conserved,
        reduced,
    })
}

/// P in the coordinates y = x_{J'} of a reduction, from P in the orthonormal coordinates z
/// of the f64 analysis (x = Q·z): y = T·z with T = Q_{J',:}, so P_y = T⁻ᵀ·P_z·T⁻¹.
pub fn p_in_kept_coordinates(
    p_orthonormal: &DMatrix<f64>,
    basis: &DMatrix<f64>,
    kept: &[usize],
) -> Option<DMatrix<f64>> {
    let t = DMatrix::from_fn(kept.len(), basis.ncols(), |i, j| basis[(kept[i], j)]);
    let inverse = t.try_inverse()?;
    let p = inverse.transpose() * p_orthonormal * inverse;
    Some((&p + p.transpose()) * 0.5)
}
