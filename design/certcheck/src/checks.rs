//! What the checker verifies in a certificate file, all in exact rational arithmetic:
//!
//! - P is square and exactly symmetric;
//! - every loop's `closed_loop` contains A − B·gain computed from its open-loop and gain
//!   enclosures (the gain a point for a designed one), and the open loop's top-left block (top rows of B) contains the `Ad`
//!   (`Bd`) of the discretization it names;
//! - a reduced loop: W is the identity on its pivot states, W·[A − I] and W·B contain 0, and
//!   the `reduced` enclosure contains A_cl[kept, :]·U(W) with U the basis x_pivots = −W·x_kept
//!   (that the exact conserved rows lie in the W enclosure is the writer's verified interval
//!   solve; the checker says so in a note);
//! - `positive`: P − margin·I has positive exact LDLᵀ pivots;
//! - `decay`: rho_squared = rho² < 1, the claimed radius bound δ is at least ‖E‖∞ with
//!   E = Rᵀ|P||A_c| + |A_c|ᵀ|P|R + Rᵀ|P|R (A_c, R the exact centre and radius of the loop's
//!   enclosure), and ρ²P − A_cᵀPA_c − (δ + margin)·I has positive exact LDLᵀ pivots, which
//!   proves ρ²P − AᵀPA ⪰ margin·I for every A of the enclosure;
//! - `quadratic_bound`: bound²·P − level·gᵀg − margin·I has positive pivots;
//! - `point_inside`: pointᵀ·P·point ≤ level;
//! - the claimed pivots agree with the recomputed ones, every margin is ≥ 0, and the file
//!   has the conditions its claim needs (P positive, a decay condition for every loop, and
//!   for a region the bounds and the point).

use num_traits::{One, Signed, Zero};

use crate::CheckError;
use crate::format::{FORMAT, Kind, TextCertificate, TextLoop};
use crate::rational::{
    Enclosure, Matrix, Q, abs, approx, cols, infinity_norm, ldlt, mul, parse, parse_enclosure,
    parse_matrix, transpose,
};

/// The outcome of checking one file.
#[derive(Clone, Debug, Default)]
pub struct Verdict {
    /// The certificate's name.
    pub certificate: String,
    /// The checks that passed.
    pub passed: Vec<String>,
    /// The checks that failed, each naming the condition (and pivot).
    pub failures: Vec<String>,
    /// What the checker takes from the file without re-deriving it.
    pub notes: Vec<String>,
}

impl Verdict {
    /// True when every check passed.
    pub fn accepted(&self) -> bool {
        self.failures.is_empty() && !self.passed.is_empty()
    }

    /// The verdict as text lines.
    pub fn render(&self, path: &str) -> String {
        let mut out = format!(
            "{} {} ({path}): {} check(s) passed\n",
            if self.accepted() {
                "ACCEPTED"
            } else {
                "REJECTED"
            },
            self.certificate,
            self.passed.len()
        );
        for failure in &self.failures {
            out.push_str(&format!("  rejected: {failure}\n"));
        }
        for note in &self.notes {
            out.push_str(&format!("  note: {note}\n"));
        }
        out
    }
}

fn identity_shift(s: &Matrix, shift: &Q) -> Matrix {
    s.iter()
        .enumerate()
        .map(|(i, row)| {
            row.iter()
                .enumerate()
                .map(|(j, x)| if i == j { x - shift } else { x.clone() })
                .collect()
        })
        .collect()
}

/// A loop with its parsed enclosures and the matrix its decay conditions are about.
struct CheckedLoop {
    label: String,
    decay_matrix: Enclosure,
}

/// The exact LDLᵀ test of `s`, recorded in the verdict with the claimed pivots compared.
fn record_ldlt(verdict: &mut Verdict, label: &str, s: &Matrix, claimed: &[f64]) {
    let (pivots, failing) = ldlt(s);
    match failing {
        Some(k) => {
            verdict.failures.push(format!(
                "{label}: LDL' pivot {k} is {:.6e} <= 0, so the matrix is not positive definite",
                approx(&pivots[k - 1])
            ));
            return;
        }
        None => verdict
            .passed
            .push(format!("{label}: {} positive LDL' pivots", pivots.len())),
    }
    // The file's pivots are a trace of the writer's proof: they must be these.
    for (k, (computed, claimed)) in pivots.iter().zip(claimed).enumerate() {
        let computed = approx(computed);
        let tolerance = 1e-9 * computed.abs().max(claimed.abs()) + f64::MIN_POSITIVE;
        if (computed - claimed).abs().is_nan() || (computed - claimed).abs() > tolerance {
            verdict.failures.push(format!(
                "{label}: LDL' pivot {} is {computed:.9e}, the file claims {claimed:.9e}",
                k + 1
            ));
            break;
        }
    }
}

/// Checks a loop's derivation and returns the matrix its decay is about.
fn check_loop(
    verdict: &mut Verdict,
    index: usize,
    text: &TextLoop,
    discretizations: &[(Enclosure, Enclosure)],
) -> Result<CheckedLoop, CheckError> {
    let field = format!("loops[{index}]");
    let a = parse_enclosure(&text.a, &format!("{field}.A"))?;
    let b = parse_enclosure(&text.b, &format!("{field}.B"))?;
    let gain = parse_enclosure(&text.gain, &format!("{field}.gain"))?;
    let closed = parse_enclosure(&text.closed_loop, &format!("{field}.closed_loop"))?;
    let n = a.rows();
    let shape = |message: &str| CheckError::Shape {
        field: field.clone(),
        message: message.into(),
    };
    if a.cols() != n || b.rows() != n || gain.rows() != b.cols() || gain.cols() != n {
        return Err(shape("A, B and gain do not fit together"));
    }
    if closed.rows() != n || closed.cols() != n {
        return Err(shape("closed_loop is not n x n"));
    }
    let label = &text.label;
    let computed = a.sub(&b.mul(&gain));
    match closed.first_not_containing(&computed) {
        Some((i, j)) => verdict.failures.push(format!(
            "loop {label}: closed_loop does not contain A - B*gain at ({i}, {j})"
        )),
        None => verdict
            .passed
            .push(format!("loop {label}: closed_loop contains A - B*gain")),
    }
    if let Some(d) = text.discretization {
        let (ad, bd) = discretizations
            .get(d)
            .ok_or_else(|| shape("names a discretization that does not exist"))?;
        let nd = ad.rows();
        if nd > n || bd.cols() != b.cols() {
            return Err(shape("the discretization does not fit the open loop"));
        }
        let top: Vec<usize> = (0..nd).collect();
        let inputs: Vec<usize> = (0..b.cols()).collect();
        let contains = a.select(&top, &top).first_not_containing(ad).is_none()
            && b.select(&top, &inputs).first_not_containing(bd).is_none();
        if contains {
            verdict.passed.push(format!(
                "loop {label}: open loop contains the discretization's Ad, Bd"
            ));
        } else {
            verdict.failures.push(format!(
                "loop {label}: the open loop does not contain the discretization's Ad, Bd"
            ));
        }
    }
    let Some(reduction) = &text.reduction else {
        return Ok(CheckedLoop {
            label: label.clone(),
            decay_matrix: closed,
        });
    };
    let w = parse_enclosure(
        &reduction.conserved,
        &format!("{field}.reduction.conserved"),
    )?;
    let reduced = parse_enclosure(&reduction.reduced, &format!("{field}.reduction.reduced"))?;
    let (kept, pivots) = (&reduction.kept, &reduction.pivots);
    let mut all: Vec<usize> = kept.iter().chain(pivots).copied().collect();
    all.sort_unstable();
    if all != (0..n).collect::<Vec<_>>() || w.rows() != pivots.len() || w.cols() != n {
        return Err(shape(
            "the reduction's kept and pivot states do not partition the states",
        ));
    }
    if reduced.rows() != kept.len() || reduced.cols() != kept.len() {
        return Err(shape("the reduced loop is not kept x kept"));
    }
    let identity_on_pivots = pivots.iter().enumerate().all(|(r, &p)| {
        pivots.iter().enumerate().all(|(c, &q)| {
            let expected = if r == c { Q::one() } else { Q::zero() };
            w.lo[r][q] == expected && w.hi[r][q] == expected
        }) && p < n
    });
    if !identity_on_pivots {
        verdict.failures.push(format!(
            "loop {label}: W is not exactly the identity on its pivot states"
        ));
    }
    let minus_identity: Matrix = (0..n)
        .map(|i| {
            (0..n)
                .map(|j| if i == j { -Q::one() } else { Q::zero() })
                .collect()
        })
        .collect();
    let shifted = Enclosure {
        lo: a
            .lo
            .iter()
            .zip(&minus_identity)
            .map(|(r, s)| r.iter().zip(s).map(|(x, y)| x + y).collect())
            .collect(),
        hi: a
            .hi
            .iter()
            .zip(&minus_identity)
            .map(|(r, s)| r.iter().zip(s).map(|(x, y)| x + y).collect())
            .collect(),
    };
    if w.mul(&shifted).contains_zero() && w.mul(&b).contains_zero() {
        verdict
            .passed
            .push(format!("loop {label}: W [A - I, B] contains 0"));
    } else {
        verdict.failures.push(format!(
            "loop {label}: W [A - I, B] does not contain 0: W is not conserved"
        ));
    }
    // U: rows `kept` the identity, rows `pivots` = −W[:, kept].
    let mut basis = Enclosure {
        lo: vec![vec![Q::zero(); kept.len()]; n],
        hi: vec![vec![Q::zero(); kept.len()]; n],
    };
    for (column, &state) in kept.iter().enumerate() {
        basis.lo[state][column] = Q::one();
        basis.hi[state][column] = Q::one();
    }
    for (row, &pivot) in pivots.iter().enumerate() {
        for (column, &state) in kept.iter().enumerate() {
            basis.lo[pivot][column] = -w.hi[row][state].clone();
            basis.hi[pivot][column] = -w.lo[row][state].clone();
        }
    }
    let every: Vec<usize> = (0..n).collect();
    let computed_reduced = closed.select(kept, &every).mul(&basis);
    match reduced.first_not_containing(&computed_reduced) {
        Some((i, j)) => verdict.failures.push(format!(
            "loop {label}: the reduced loop does not contain A_cl[kept, :] U(W) at ({i}, {j})"
        )),
        None => verdict.passed.push(format!(
            "loop {label}: the reduced loop contains A_cl[kept, :] U(W)"
        )),
    }
    verdict.notes.push(format!(
        "loop {label}: that the exact conserved rows lie in the W enclosure is the writer's verified interval solve; checked here: W is the identity on its pivots, W [A - I, B] contains 0, and the reduced loop"
    ));
    Ok(CheckedLoop {
        label: label.clone(),
        decay_matrix: reduced,
    })
}

/// Checks a parsed certificate file.
pub fn check(certificate: &TextCertificate) -> Result<Verdict, CheckError> {
    if certificate.format != FORMAT {
        return Err(CheckError::Format {
            found: certificate.format.clone(),
            expected: FORMAT,
        });
    }
    let mut verdict = Verdict {
        certificate: certificate.certificate.clone(),
        ..Verdict::default()
    };
    let p = parse_matrix(&certificate.p, "P", None)?;
    let n = p.len();
    if n == 0 || cols(&p) != n {
        return Err(CheckError::Shape {
            field: "P".into(),
            message: "P is not a non-empty square matrix".into(),
        });
    }
    if (0..n).any(|i| (0..n).any(|j| p[i][j] != p[j][i])) {
        verdict.failures.push("P is not exactly symmetric".into());
    }
    let rho = certificate
        .rho
        .as_deref()
        .map(|t| parse(t, "rho"))
        .transpose()?;
    let level = certificate
        .level
        .as_deref()
        .map(|t| parse(t, "level"))
        .transpose()?;
    if let Some(rho) = &rho
        && (rho >= &Q::one() || !rho.is_positive())
    {
        verdict
            .failures
            .push(format!("rho = {} is not in (0, 1)", approx(rho)));
    }
    let discretizations = certificate
        .discretizations
        .iter()
        .enumerate()
        .map(|(i, d)| {
            Ok((
                parse_enclosure(&d.ad, &format!("discretizations[{i}].Ad"))?,
                parse_enclosure(&d.bd, &format!("discretizations[{i}].Bd"))?,
            ))
        })
        .collect::<Result<Vec<_>, CheckError>>()?;
    if !certificate.discretizations.is_empty() {
        verdict.notes.push(
            "the Ad, Bd enclosures of the zero-order hold are taken from the file (the writer's interval Taylor series with a remainder bound); the checker verifies that the loops are built on them".into(),
        );
    }
    let loops = certificate
        .loops
        .iter()
        .enumerate()
        .map(|(i, l)| check_loop(&mut verdict, i, l, &discretizations))
        .collect::<Result<Vec<_>, CheckError>>()?;
    let p_abs = abs(&p);
    let mut has_positive = false;
    let mut decay_loops = vec![false; loops.len()];
    let (mut has_bound, mut has_point) = (false, false);
    for (index, condition) in certificate.conditions.iter().enumerate() {
        let field = format!("conditions[{index}]");
        let label = &condition.label;
        let margin = parse(&condition.margin, &format!("{field}.margin"))?;
        if margin.is_negative() {
            verdict.failures.push(format!("{label}: negative margin"));
        }
        let vector = |values: &Option<Vec<String>>, name: &str| -> Result<Vec<Q>, CheckError> {
            let values = values.as_ref().ok_or_else(|| CheckError::Shape {
                field: format!("{field}.{name}"),
                message: "missing".into(),
            })?;
            if values.len() != n {
                return Err(CheckError::Shape {
                    field: format!("{field}.{name}"),
                    message: format!("{} entries for a {n}x{n} P", values.len()),
                });
            }
            values
                .iter()
                .enumerate()
                .map(|(i, t)| parse(t, &format!("{field}.{name}[{i}]")))
                .collect()
        };
        let need_level = || {
            level.clone().ok_or_else(|| CheckError::Shape {
                field: "level".into(),
                message: format!("{label} needs the file's level"),
            })
        };
        match condition.kind {
            Kind::Positive => {
                has_positive = true;
                record_ldlt(
                    &mut verdict,
                    label,
                    &identity_shift(&p, &margin),
                    &condition.pivots,
                );
            }
            Kind::Decay => {
                let loop_index = condition
                    .loop_index
                    .filter(|&i| i < loops.len())
                    .ok_or_else(|| CheckError::Shape {
                        field: format!("{field}.loop"),
                        message: "missing or out of range".into(),
                    })?;
                decay_loops[loop_index] = true;
                let rho_squared = parse(
                    condition.rho_squared.as_deref().unwrap_or(""),
                    &format!("{field}.rho_squared"),
                )?;
                if let Some(rho) = &rho
                    && rho * rho != rho_squared
                {
                    verdict
                        .failures
                        .push(format!("{label}: rho_squared is not rho^2"));
                }
                if rho_squared >= Q::one() {
                    verdict.failures.push(format!("{label}: rho^2 >= 1"));
                }
                let matrix = &loops[loop_index].decay_matrix;
                if matrix.rows() != n || matrix.cols() != n {
                    return Err(CheckError::Shape {
                        field: format!("{field}.loop"),
                        message: format!("loop {} is not {n}x{n}", loops[loop_index].label),
                    });
                }
                let (centre, radius) = matrix.centre_radius();
                let quadratic = mul(&mul(&transpose(&centre), &p), &centre);
                let centre_abs = abs(&centre);
                let cross = mul(&mul(&transpose(&radius), &p_abs), &centre_abs);
                let second = mul(&mul(&transpose(&radius), &p_abs), &radius);
                let spread: Matrix = (0..n)
                    .map(|i| {
                        (0..n)
                            .map(|j| &cross[i][j] + &cross[j][i] + &second[i][j])
                            .collect()
                    })
                    .collect();
                let needed = infinity_norm(&spread);
                let claimed = parse(&condition.radius_bound, &format!("{field}.radius_bound"))?;
                if claimed < needed {
                    verdict.failures.push(format!(
                        "{label}: the radius bound {:.3e} is below the enclosure's {:.3e}",
                        approx(&claimed),
                        approx(&needed)
                    ));
                }
                let centre_condition: Matrix = (0..n)
                    .map(|i| {
                        (0..n)
                            .map(|j| &rho_squared * &p[i][j] - &quadratic[i][j])
                            .collect()
                    })
                    .collect();
                let shifted = identity_shift(&centre_condition, &(claimed.max(needed) + &margin));
                record_ldlt(&mut verdict, label, &shifted, &condition.pivots);
            }
            Kind::QuadraticBound => {
                has_bound = true;
                let row = vector(&condition.row, "row")?;
                let bound = parse(
                    condition.bound.as_deref().unwrap_or(""),
                    &format!("{field}.bound"),
                )?;
                let level = need_level()?;
                let bound_squared = &bound * &bound;
                let s: Matrix = (0..n)
                    .map(|i| {
                        (0..n)
                            .map(|j| &bound_squared * &p[i][j] - &level * &row[i] * &row[j])
                            .collect()
                    })
                    .collect();
                record_ldlt(
                    &mut verdict,
                    label,
                    &identity_shift(&s, &margin),
                    &condition.pivots,
                );
            }
            Kind::PointInside => {
                has_point = true;
                let point = vector(&condition.point, "point")?;
                let level = need_level()?;
                let mut value = Q::zero();
                for i in 0..n {
                    for j in 0..n {
                        value += &point[i] * &p[i][j] * &point[j];
                    }
                }
                if value <= level {
                    verdict.passed.push(format!("{label}: x'Px <= level"));
                } else {
                    verdict.failures.push(format!(
                        "{label}: x'Px = {:.6e} exceeds the level {:.6e}",
                        approx(&value),
                        approx(&level)
                    ));
                }
            }
        }
    }
    if !has_positive {
        verdict.failures.push("no condition proves P > 0".into());
    }
    for (index, covered) in decay_loops.iter().enumerate() {
        if !covered {
            verdict
                .failures
                .push(format!("loop {}: no decay condition", loops[index].label));
        }
    }
    if level.is_some() && !(has_bound && has_point) {
        verdict
            .failures
            .push("a region certificate needs its bounds and its pitch point".into());
    }
    Ok(verdict)
}
