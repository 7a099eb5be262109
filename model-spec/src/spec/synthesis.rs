//! Gains from desired closed-loop poles (issue 12, point 3). Where a law's structure fixes
//! its error dynamics, by formula:
//!
//! - **sliding mode**: inside the boundary layer `Ṡ = −k·S` with `S = τ·ė + e`, so the error
//!   obeys `(τ·s + 1)(s + k) = 0`: two real poles, `−1/τ` and `−k`. The faster becomes `k`
//!   (the reaching rate), the slower the surface's `1/τ`, as in the paper's 9.7 and 4.76.
//! - **backstepping**: with `z1 = ∫e1`, `ė1 = e2 − k1·e1 − c1·z1` and the law's
//!   `ė2 = −e1 − k2·e2`, the error obeys `s³ + (k1 + k2)s² + (k1·k2 + 1 + c1)s + c1·k2`.
//!   Up to three gain sets give one polynomial, and they all give the same state feedback
//!   (so the same linear loop); they differ in `V2 = c1/2·z1² + e1²/2 + e2²/2`, whose decay
//!   `V̇2 = −k1·e1² − k2·e2²` the certificates use. The set with the largest `min(k1, k2)`
//!   is taken: the strongest decay of that Lyapunov function.
//!
//! Elsewhere by fixed-structure pole assignment ([`place_poles`]): the feedback has rank one,
//! so the closed loop's characteristic polynomial is affine in the gains and each requested
//! pole is a linear equation in them.
//!
//! - **yaw**: `Cd = −kp·δ − kd·δ̇` on the spec's linearized yaw block, full state.
//! - **PID with its position PD**: `kp`, `kd` and the position `kp`, `kd` for a given `ki`,
//!   four poles of the balance plant with the integral ([`pid_from_poles`]).
//! - **a law's position PD**: two poles among those of the law's loop linearized at upright
//!   with ideal state feedback ([`PitchLoop`]). A model-inverting law imposes its error
//!   polynomial on `θ̈`, and `C_X` enters after the inversion, so the pitch loop sees it
//!   through `1/g1`: a model-inverting law and a torque-space law need different position
//!   gains.
//!
//! These run at validation, as the derived defaults do, so that every consumer (design,
//! codegen, verify, the PIL) reads one set of gains; [`GainSynthesis`] records where they
//! came from, for the design report and the firmware's documentation.

use nalgebra::{Complex, DMatrix, DVector};
use serde::Serialize;

use super::Pole;

/// Gains one controller took from the spec's `poles`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct GainSynthesis {
    /// The controller's section, `controllers.<name>`.
    pub controller: String,
    /// The requested closed-loop poles.
    pub poles: Vec<Pole>,
    /// The gains computed, by their spec key (`k1`, `tau`, ...), in the law's order.
    pub gains: Vec<(String, f64)>,
    /// How they follow from the poles.
    pub method: String,
}

impl GainSynthesis {
    /// The record of `gains` (by their spec `keys`) designed for `controller` from `poles`.
    pub fn new<const N: usize>(
        controller: &str,
        poles: Vec<Pole>,
        keys: [&str; N],
        gains: [f64; N],
        method: &str,
    ) -> GainSynthesis {
        GainSynthesis {
            controller: controller.into(),
            poles,
            gains: keys.iter().map(|k| k.to_string()).zip(gains).collect(),
            method: method.into(),
        }
    }

    /// The record of `controller`'s poles whose gains the validation designs once the
    /// dynamics are known to linearize.
    pub fn pending(controller: &str, poles: Vec<Pole>) -> GainSynthesis {
        GainSynthesis {
            controller: controller.into(),
            poles,
            gains: Vec::new(),
            method: String::new(),
        }
    }

    /// The gain `key` when it was designed.
    pub fn gain(&self, key: &str) -> Option<f64> {
        self.gains.iter().find(|(k, _)| k == key).map(|(_, v)| *v)
    }
}

/// The coefficients `[a_{n−1}, …, a_0]` of the monic polynomial with these roots (a set
/// closed under conjugation, so the coefficients are real).
pub fn monic_coefficients(poles: &[Pole]) -> Vec<f64> {
    // Complex coefficients, highest power first.
    let mut coefficients = vec![(1.0_f64, 0.0_f64)];
    for pole in poles {
        let mut next = vec![(0.0, 0.0); coefficients.len() + 1];
        for (i, &(re, im)) in coefficients.iter().enumerate() {
            next[i].0 += re;
            next[i].1 += im;
            // − pole · c
            next[i + 1].0 -= pole.re * re - pole.im * im;
            next[i + 1].1 -= pole.re * im + pole.im * re;
        }
        coefficients = next;
    }
    coefficients.iter().skip(1).map(|c| c.0).collect()
}

/// `(τ, k)` of the sliding-mode law from its two (real) error poles.
pub fn sliding_mode_from_poles(poles: &[Pole]) -> Result<(f64, f64), String> {
    if poles.len() != 2 {
        return Err(format!(
            "takes 2 poles (the error obeys (tau*s + 1)(s + k) = 0), got {}",
            poles.len()
        ));
    }
    if poles.iter().any(|p| p.im != 0.0) {
        return Err(
            "takes real poles only: (tau*s + 1)(s + k) = 0 has the roots -1/tau and -k".into(),
        );
    }
    let fast = poles[0].re.min(poles[1].re);
    let slow = poles[0].re.max(poles[1].re);
    finite_gains(&[("tau", -1.0 / slow), ("k", -fast)])?;
    Ok((-1.0 / slow, -fast))
}

/// `(k1, k2, c1)` of the backstepping law from its three error poles; see the module doc
/// for the choice among the solutions.
pub fn backstepping_from_poles(poles: &[Pole]) -> Result<(f64, f64, f64), String> {
    if poles.len() != 3 {
        return Err(format!(
            "takes 3 poles (the error (z1, e1, e2) is third order), got {}",
            poles.len()
        ));
    }
    let a = monic_coefficients(poles);
    finite_gains(&[
        ("s^2 coefficient", a[0]),
        ("s coefficient", a[1]),
        ("constant", a[2]),
    ])?;
    let (a2, a1, a0) = (a[0], a[1], a[2]);
    // k2 is a root of q(k) = k³ − a2·k² + (a1 − 1)·k − a0 in (0, a2), so that k1 = a2 − k2
    // is positive; c1 = a0/k2 then is too.
    let q = |k: f64| ((k - a2) * k + (a1 - 1.0)) * k - a0;
    let mut cuts = vec![0.0, a2];
    let discriminant = a2 * a2 - 3.0 * (a1 - 1.0);
    if discriminant > 0.0 {
        for critical in [
            (a2 - discriminant.sqrt()) / 3.0,
            (a2 + discriminant.sqrt()) / 3.0,
        ] {
            if critical > 0.0 && critical < a2 {
                cuts.push(critical);
            }
        }
    }
    cuts.sort_by(f64::total_cmp);
    let mut best: Option<(f64, f64, f64)> = None;
    for pair in cuts.windows(2) {
        let Some(k2) = bisect_root(&q, pair[0], pair[1]) else {
            continue;
        };
        let (k1, c1) = (a2 - k2, a0 / k2);
        if k1 <= 0.0 || k2 <= 0.0 || c1 < 0.0 {
            continue;
        }
        if best.is_none_or(|(b1, b2, _)| k1.min(k2) > b1.min(b2)) {
            best = Some((k1, k2, c1));
        }
    }
    let Some((k1, k2, c1)) = best else {
        let why = if a1 <= 1.0 {
            format!(
                "its s coefficient k1*k2 + 1 + c1 would be {a1:.6}, and it exceeds 1 for any positive gains (faster poles raise it)"
            )
        } else {
            format!(
                "k1 + k2 = {a2:.6}, k1*k2 + 1 + c1 = {a1:.6} and c1*k2 = {a0:.6} have no such solution"
            )
        };
        return Err(format!(
            "no k1, k2 > 0 and c1 >= 0 give these poles (the polynomial s^3 + {a2:.6}s^2 + {a1:.6}s + {a0:.6}): {why}"
        ));
    };
    finite_gains(&[("k1", k1), ("k2", k2), ("c1", c1)])?;
    // Re-check: the gains give the polynomial asked for.
    let back = [k1 + k2, k1 * k2 + 1.0 + c1, c1 * k2];
    for (got, want) in back.iter().zip(&a) {
        if (got - want).abs() > 1e-9 * want.abs().max(1.0) {
            return Err(format!(
                "the gains found (k1 = {k1}, k2 = {k2}, c1 = {c1}) give the coefficients {back:?}, not {a:?}"
            ));
        }
    }
    Ok((k1, k2, c1))
}

/// An error naming the first value that is not a finite number (poles so far apart that
/// the arithmetic overflows).
fn finite_gains(values: &[(&str, f64)]) -> Result<(), String> {
    match values.iter().find(|(_, value)| !value.is_finite()) {
        Some((name, value)) => Err(format!(
            "these poles give {name} = {value}: not a finite number (the poles are too far from 0 or from each other)"
        )),
        None => Ok(()),
    }
}

/// The root of `f` in `[low, high]` when `f` changes sign there (a root at an end counts).
fn bisect_root(f: &dyn Fn(f64) -> f64, low: f64, high: f64) -> Option<f64> {
    let (mut low, mut high) = (low, high);
    let (f_low, f_high) = (f(low), f(high));
    if f_low == 0.0 {
        return Some(low);
    }
    if f_high == 0.0 {
        return Some(high);
    }
    if f_low.signum() == f_high.signum() {
        return None;
    }
    // 200 halvings take any f64 interval below its last bit.
    for _ in 0..200 {
        let middle = 0.5 * (low + high);
        if middle <= low || middle >= high {
            break;
        }
        if f(middle).signum() == f_low.signum() {
            low = middle;
        } else {
            high = middle;
        }
    }
    Some(0.5 * (low + high))
}

/// Gains `g`, one per row of `e`, with which the loop `ẋ = A·x + b·u`, `u = gᵀ·E·x`, has
/// `poles` among its closed-loop poles: fixed-structure pole assignment. The feedback has
/// rank one, so the closed loop's characteristic polynomial `p(s) = p₀(s) + Σ gⱼ·qⱼ(s)` is
/// affine in `g`, and each requested pole `λ` of multiplicity `r` gives the linear
/// equations `p⁽ᵈ⁾(λ) = 0`, `d < r` (a complex pair one complex equation, so two real
/// ones). With as many gains as states (`E = I`) that is full-state pole placement; with
/// fewer, the other poles go where the structure puts them, and the caller's analysis of
/// the whole loop says whether that is good.
pub fn place_poles(
    a: &DMatrix<f64>,
    b: &DVector<f64>,
    e: &DMatrix<f64>,
    poles: &[Pole],
) -> Result<Vec<f64>, String> {
    let n = a.nrows();
    let m = e.nrows();
    if poles.len() != m {
        return Err(format!(
            "takes {m} poles (one per gain: {m} gains), got {}",
            poles.len()
        ));
    }
    let open = characteristic_polynomial(a);
    let columns: Vec<Vec<f64>> = (0..m)
        .map(|j| {
            let closed = characteristic_polynomial(&(a + b * e.row(j)));
            closed.iter().zip(&open).map(|(c, o)| c - o).collect()
        })
        .collect();
    // Distinct poles of the upper half plane, with their multiplicities.
    let mut distinct: Vec<(Complex<f64>, usize)> = Vec::new();
    for pole in poles.iter().filter(|p| p.im >= 0.0) {
        let lambda = Complex::new(pole.re, pole.im);
        let scale = lambda.norm().max(1.0);
        match distinct
            .iter_mut()
            .find(|(other, _)| (other - lambda).norm() <= 1e-9 * scale)
        {
            Some((_, count)) => *count += 1,
            None => distinct.push((lambda, 1)),
        }
    }
    let mut rows: Vec<Vec<f64>> = Vec::new();
    let mut rhs: Vec<f64> = Vec::new();
    for &(lambda, multiplicity) in &distinct {
        // Each equation scaled by |λ|^(n − d), the size of its leading term.
        let scale = lambda.norm().max(1.0);
        for d in 0..multiplicity {
            let weight = scale.powi(i32::try_from(n - d.min(n)).unwrap_or(0));
            let value = |poly: &[f64]| derivative_at(poly, d, lambda) / weight;
            let q: Vec<Complex<f64>> = columns.iter().map(|c| value(c)).collect();
            let p0 = value(&open);
            rows.push(q.iter().map(|c| c.re).collect());
            rhs.push(-p0.re);
            if lambda.im != 0.0 {
                rows.push(q.iter().map(|c| c.im).collect());
                rhs.push(-p0.im);
            }
        }
    }
    if rows.len() != m {
        return Err(format!(
            "the poles are not closed under conjugation ({} equations for {m} gains)",
            rows.len()
        ));
    }
    let matrix = DMatrix::from_fn(m, m, |i, j| rows[i][j]);
    let singular = || {
        "these gains cannot place these poles: the loop's characteristic polynomial does not depend on them independently there (the input does not reach the modes, or a pole is asked twice of a structure that cannot repeat it)".to_string()
    };
    let gains = matrix
        .clone()
        .lu()
        .solve(&DVector::from_vec(rhs.clone()))
        .ok_or_else(singular)?;
    let names: Vec<String> = (0..m).map(|j| format!("gain {j}")).collect();
    let named: Vec<(&str, f64)> = names
        .iter()
        .map(String::as_str)
        .zip(gains.iter().copied())
        .collect();
    finite_gains(&named)?;
    // Re-check: every equation holds to a few ulps of its largest term.
    let residual = (&matrix * &gains - DVector::from_vec(rhs.clone())).amax();
    let size = matrix.amax() * gains.amax().max(1.0) + DVector::from_vec(rhs).amax();
    if residual > 1e-8 * size {
        return Err(singular());
    }
    Ok(gains.iter().copied().collect())
}

/// The characteristic polynomial `det(s·I − A)`, coefficients from `s⁰` up (the last is 1),
/// by the Faddeev–LeVerrier recursion (exact in real arithmetic; the loops here have at
/// most a handful of states).
fn characteristic_polynomial(a: &DMatrix<f64>) -> Vec<f64> {
    let n = a.nrows();
    let mut coefficients = vec![0.0; n + 1];
    coefficients[n] = 1.0;
    let mut m = DMatrix::<f64>::zeros(n, n);
    let identity = DMatrix::<f64>::identity(n, n);
    for k in 1..=n {
        m = a * &m + &identity * coefficients[n - k + 1];
        let trace = (a * &m).trace();
        coefficients[n - k] = -trace / k as f64;
    }
    coefficients
}

/// The `d`-th derivative at `s` of the polynomial with these coefficients (from `s⁰` up).
fn derivative_at(coefficients: &[f64], d: usize, s: Complex<f64>) -> Complex<f64> {
    let mut value = Complex::new(0.0, 0.0);
    for (power, &c) in coefficients.iter().enumerate().skip(d).rev() {
        // d/ds^d of s^power = power!/(power − d)! · s^(power − d).
        let falling: f64 = (power - d + 1..=power).map(|f| f as f64).product();
        value = value * s + Complex::new(c * falling, 0.0);
    }
    value
}

/// The linear design model of a pitch law with the position PD around it, at upright with
/// ideal state feedback: `ξ̇ = A·ξ + b·C_X` on `[θ, θ̇, x, ẋ]` and, when the law integrates
/// the pitch error, `z = ∫(θ_ref − θ)` last. `C_X = kp·x + kd·ẋ` (the firmware's
/// `kp·(x − x_ref) + kd·ẋ` at `x_ref = 0`) is the gain [`place_poles`] then assigns, on
/// the rows `x` and `ẋ`.
#[derive(Clone, Debug)]
pub struct PitchLoop {
    /// The loop with the law closed and the position PD open.
    pub a: DMatrix<f64>,
    /// Where the torque enters (the plant's `∂f/∂C`, and 0 on the integral).
    pub b: DVector<f64>,
}

/// The balance plant linearized at upright, on `[θ, θ̇, x, ẋ]` and the torque sum `C`.
#[derive(Clone, Copy, Debug)]
pub struct BalancePlant {
    /// `∂f/∂ξ`.
    pub a: [[f64; 4]; 4],
    /// `∂f/∂C`.
    pub b: [f64; 4],
}

/// The pitch law a [`PitchLoop`] closes, with its linear gains.
#[derive(Clone, Debug)]
pub enum LinearLaw {
    /// Torque-space: `C_T = kp·θ + kd·θ̇ − ki·z` (the PID at `θ_ref = 0`).
    Torque {
        /// Gain on `[θ, θ̇, x, ẋ, z]`.
        gain: [f64; 5],
    },
    /// Model-inverting: `C_T = (v − a_θ̇·ξ)/b_θ̇`, imposing `θ̈ = v` with `v` from the error
    /// polynomial `sⁿ + c₁·sⁿ⁻¹ + … + cₙ` (`[c₁, …]`): `θ̈ = −c₂·θ − c₁·θ̇` for sliding
    /// mode inside its layer, `θ̈ = −c₂·θ − c₁·θ̇ + c₃·z` for backstepping.
    Inverting {
        /// The error polynomial's coefficients after the leading 1.
        error_polynomial: Vec<f64>,
    },
}

impl PitchLoop {
    /// The open plant on `[θ, θ̇, x, ẋ]`, with the integral `ż = −θ` when `integral`.
    pub fn open(plant: &BalancePlant, integral: bool) -> PitchLoop {
        let n = if integral { 5 } else { 4 };
        let mut a = DMatrix::zeros(n, n);
        let mut b = DVector::zeros(n);
        for i in 0..4 {
            for j in 0..4 {
                a[(i, j)] = plant.a[i][j];
            }
            b[i] = plant.b[i];
        }
        if integral {
            a[(4, 0)] = -1.0;
        }
        PitchLoop { a, b }
    }

    /// The loop of `law` on `plant`.
    pub fn new(plant: &BalancePlant, law: &LinearLaw) -> Result<PitchLoop, String> {
        let integral = match law {
            LinearLaw::Torque { gain } => gain[4] != 0.0,
            LinearLaw::Inverting { error_polynomial } => error_polynomial.len() == 3,
        };
        let PitchLoop { mut a, b } = PitchLoop::open(plant, integral);
        let n = a.nrows();
        // The law's torque C_T = t·ξ.
        let mut t = DVector::zeros(n);
        match law {
            LinearLaw::Torque { gain } => {
                for (i, g) in gain.iter().take(n).enumerate() {
                    t[i] = *g;
                }
            }
            LinearLaw::Inverting { error_polynomial } => {
                let b_pitch = plant.b[1];
                if b_pitch == 0.0 || !b_pitch.is_finite() {
                    return Err("the torque does not reach theta_ddot at upright".into());
                }
                // θ̈ = v·ξ.
                let mut v = DVector::zeros(n);
                match error_polynomial.as_slice() {
                    [c1, c2] => {
                        v[0] = -c2;
                        v[1] = -c1;
                    }
                    [c1, c2, c3] => {
                        v[0] = -c2;
                        v[1] = -c1;
                        v[4] = *c3;
                    }
                    other => {
                        return Err(format!("an error polynomial of degree {}", other.len()));
                    }
                }
                for j in 0..n {
                    let plant_row = if j < 4 { plant.a[1][j] } else { 0.0 };
                    t[j] = (v[j] - plant_row) / b_pitch;
                }
            }
        }
        a += &b * t.transpose();
        Ok(PitchLoop { a, b })
    }

    /// The position PD `(kp, kd)` placing `poles` (two) among this loop's poles.
    pub fn position_gains(&self, poles: &[Pole]) -> Result<(f64, f64), String> {
        let n = self.a.nrows();
        let mut e = DMatrix::zeros(2, n);
        e[(0, 2)] = 1.0;
        e[(1, 3)] = 1.0;
        match place_poles(&self.a, &self.b, &e, poles)?.as_slice() {
            &[kp, kd] => Ok((kp, kd)),
            _ => Err("expected two position gains".into()),
        }
    }
}

/// The PID with its position PD, `[kp, kd, position kp, position kd]` for a given `ki`,
/// placing the four `poles` of the loop on `[θ, θ̇, x, ẋ, z]`: fixed-structure
/// assignment, `ki` fixed. The integral's own mode is not among them: where the pitch
/// and position rows depend on θ and C alone (the bundled robots), a combination of
/// `θ̇`, `ẋ` and `z` is conserved whatever the gains (the line of equilibria the
/// certificates speak of), so no gain moves that pole from 0, and `ki` only trades `z`
/// against the other states on the line.
pub fn pid_from_poles(plant: &BalancePlant, ki: f64, poles: &[Pole]) -> Result<[f64; 4], String> {
    let open = PitchLoop::new(
        plant,
        &LinearLaw::Torque {
            gain: [0.0, 0.0, 0.0, 0.0, -ki],
        },
    )?;
    let n = open.a.nrows();
    let e = DMatrix::from_fn(4, n, |i, j| if i == j { 1.0 } else { 0.0 });
    match place_poles(&open.a, &open.b, &e, poles)?.as_slice() {
        &[kp, kd, kpx, kdx] => Ok([kp, kd, kpx, kdx]),
        _ => Err("expected four gains".into()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn real(values: &[f64]) -> Vec<Pole> {
        values.iter().map(|&re| Pole { re, im: 0.0 }).collect()
    }

    /// The error poles of the paper's backstepping gains.
    fn backstepping_poles(k1: f64, k2: f64, c1: f64) -> [f64; 3] {
        // Companion matrix eigenvalues would need nalgebra; the three real roots of the
        // paper's polynomial are found by the same bisection as the synthesis uses.
        let (a2, a1, a0) = (k1 + k2, k1 * k2 + 1.0 + c1, c1 * k2);
        let p = |s: f64| ((s + a2) * s + a1) * s + a0;
        let mut roots = Vec::new();
        let grid: Vec<f64> = (0..=4000).map(|i| -40.0 + f64::from(i) * 0.01).collect();
        for pair in grid.windows(2) {
            if let Some(root) = bisect_root(&p, pair[0], pair[1])
                && roots.iter().all(|r: &f64| (r - root).abs() > 1e-6)
            {
                roots.push(root);
            }
        }
        assert_eq!(roots.len(), 3, "{roots:?}");
        [roots[0], roots[1], roots[2]]
    }

    #[test]
    fn the_paper_sliding_mode_gains_come_back_from_their_poles() {
        let (tau, k) = match sliding_mode_from_poles(&real(&[-1.0 / 0.21, -9.7])) {
            Ok(gains) => gains,
            Err(error) => panic!("{error}"),
        };
        assert!(
            (tau - 0.21).abs() < 1e-12 && (k - 9.7).abs() < 1e-12,
            "{tau} {k}"
        );
        assert!(
            sliding_mode_from_poles(&[Pole { re: -1.0, im: 1.0 }, Pole { re: -1.0, im: -1.0 }])
                .is_err()
        );
    }

    #[test]
    fn backstepping_gains_give_the_polynomial_of_their_poles_with_the_strongest_decay() {
        let poles = real(&backstepping_poles(17.0, 3.8, 10.1));
        let (k1, k2, c1) = match backstepping_from_poles(&poles) {
            Ok(gains) => gains,
            Err(error) => panic!("{error}"),
        };
        let a = monic_coefficients(&poles);
        // The expansion of the roots found by bisection is the paper's polynomial.
        let paper = [17.0 + 3.8, 17.0 * 3.8 + 1.0 + 10.1, 10.1 * 3.8];
        assert!(
            a.iter()
                .zip(paper)
                .all(|(got, want)| (got - want).abs() < 1e-6 * want),
            "{a:?}"
        );
        assert!((k1 + k2 - a[0]).abs() < 1e-9);
        assert!((k1 * k2 + 1.0 + c1 - a[1]).abs() < 1e-9);
        assert!((c1 * k2 - a[2]).abs() < 1e-9);
        // The paper's set (17, 3.8, 10.1) is one of three; (4.42, 16.38, 2.34) has the
        // larger min(k1, k2).
        assert!(k1.min(k2) > 3.8, "{k1} {k2} {c1}");
    }

    #[test]
    fn poles_that_overflow_are_refused_not_turned_into_gains() {
        assert!(backstepping_from_poles(&real(&[-1e200, -1e200, -1.0])).is_err());
        assert!(sliding_mode_from_poles(&real(&[-1e-320, -1.0])).is_err());
    }

    #[test]
    fn slow_backstepping_poles_are_refused_with_the_reason() {
        let error = backstepping_from_poles(&real(&[-0.1, -0.1, -0.1]));
        assert!(error.is_err_and(|e| e.contains("exceeds 1")));
        // s coefficient 1.08 > 1, yet q(k) = k^3 - 1.8k^2 + 0.08k - 0.216 < 0 on (0, 1.8).
        let error = backstepping_from_poles(&real(&[-0.6, -0.6, -0.6]));
        assert!(error.is_err_and(|e| e.contains("no such solution")));
    }

    /// The closed loop `A + b·gᵀ·E` of a placement.
    fn closed(a: &DMatrix<f64>, b: &DVector<f64>, e: &DMatrix<f64>, g: &[f64]) -> DMatrix<f64> {
        a + b * (DVector::from_column_slice(g).transpose() * e)
    }

    /// The relative distance of `det(s·I − M)` from the polynomial of `poles`.
    fn polynomial_miss(m: &DMatrix<f64>, poles: &[Pole]) -> f64 {
        let got = characteristic_polynomial(m);
        let want: Vec<f64> = monic_coefficients(poles)
            .into_iter()
            .rev()
            .chain([1.0])
            .collect();
        let scale = want.iter().map(|w| w.abs()).fold(1.0, f64::max);
        got.iter()
            .zip(&want)
            .map(|(g, w)| (g - w).abs() / scale)
            .fold(0.0, f64::max)
    }

    #[test]
    fn a_double_integrator_pd_places_its_poles() {
        // ẍ = 2·u with u = −kp·x − kd·ẋ: s² + 2·kd·s + 2·kp.
        let a = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, 0.0, 0.0]);
        let b = DVector::from_column_slice(&[0.0, 2.0]);
        let poles = [Pole { re: -3.0, im: 1.0 }, Pole { re: -3.0, im: -1.0 }];
        let g = match place_poles(&a, &b, &DMatrix::identity(2, 2), &poles) {
            Ok(g) => g,
            Err(error) => panic!("{error}"),
        };
        assert!(
            (g[1] + 3.0).abs() < 1e-12 && (g[0] + 5.0).abs() < 1e-12,
            "{g:?}"
        );
        // A double pole needs the derivative equation too.
        let double = [Pole { re: -4.0, im: 0.0 }, Pole { re: -4.0, im: 0.0 }];
        let g = match place_poles(&a, &b, &DMatrix::identity(2, 2), &double) {
            Ok(g) => g,
            Err(error) => panic!("{error}"),
        };
        assert!(
            (g[1] + 4.0).abs() < 1e-12 && (g[0] + 8.0).abs() < 1e-12,
            "{g:?}"
        );
    }

    /// The paper's balance plant at upright (shared/notes/model.md's a21, a41, b2, b4).
    fn paper_plant() -> BalancePlant {
        BalancePlant {
            a: [
                [0.0, 1.0, 0.0, 0.0],
                [74.2, 0.0, 0.0, 0.0],
                [0.0, 0.0, 0.0, 1.0],
                [-4.3, 0.0, 0.0, 0.0],
            ],
            b: [0.0, -17.0, 0.0, 2.1],
        }
    }

    #[test]
    fn the_pid_with_its_position_pd_places_four_poles_and_keeps_the_conserved_one() {
        let poles = [
            Pole { re: -10.0, im: 0.0 },
            Pole { re: -6.0, im: 2.0 },
            Pole { re: -6.0, im: -2.0 },
            Pole { re: -1.5, im: 0.0 },
        ];
        let ki = 0.5;
        let [kp, kd, kpx, kdx] = match pid_from_poles(&paper_plant(), ki, &poles) {
            Ok(gains) => gains,
            Err(error) => panic!("{error}"),
        };
        let law = LinearLaw::Torque {
            gain: [kp, kd, 0.0, 0.0, -ki],
        };
        let pitch = match PitchLoop::new(&paper_plant(), &law) {
            Ok(pitch) => pitch,
            Err(error) => panic!("{error}"),
        };
        let e = DMatrix::from_row_slice(2, 5, &[0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0]);
        // The four poles asked for, and the conserved mode at 0.
        let mut all = poles.to_vec();
        all.push(Pole { re: 0.0, im: 0.0 });
        let miss = polynomial_miss(&closed(&pitch.a, &pitch.b, &e, &[kpx, kdx]), &all);
        assert!(miss < 1e-10, "{miss} with {kp} {kd} {kpx} {kdx}");
        assert!(
            kp > 0.0 && kd > 0.0 && kpx > 0.0 && kdx > 0.0,
            "{kp} {kd} {kpx} {kdx}"
        );
    }

    #[test]
    fn position_gains_place_two_poles_around_a_model_inverting_law() {
        // Backstepping's error polynomial of the paper's gains, and a slow position pair.
        let (k1, k2, c1) = (17.0, 3.8, 10.1);
        let law = LinearLaw::Inverting {
            error_polynomial: vec![k1 + k2, k1 * k2 + 1.0 + c1, c1 * k2],
        };
        let pitch = match PitchLoop::new(&paper_plant(), &law) {
            Ok(pitch) => pitch,
            Err(error) => panic!("{error}"),
        };
        let wanted = [Pole { re: -1.0, im: 0.8 }, Pole { re: -1.0, im: -0.8 }];
        let (kp, kd) = match pitch.position_gains(&wanted) {
            Ok(gains) => gains,
            Err(error) => panic!("{error}"),
        };
        let e = DMatrix::from_row_slice(2, 5, &[0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0]);
        let loop_matrix = closed(&pitch.a, &pitch.b, &e, &[kp, kd]);
        let p = characteristic_polynomial(&loop_matrix);
        let at = derivative_at(&p, 0, Complex::new(-1.0, 0.8));
        assert!(at.norm() < 1e-9 * 1e3, "p(λ) = {at} with kp {kp}, kd {kd}");
    }

    proptest::proptest! {
        /// Three stable real poles give positive gains whose error polynomial is the
        /// poles', or are refused only when no k2 in (0, k1 + k2) solves it: a sampled scan
        /// of the cubic finds no sign change there.
        #[test]
        fn backstepping_gains_place_real_poles_or_none_exist(
            p in proptest::collection::vec(-40.0_f64..-0.05, 3)
        ) {
            let poles = real(&p);
            let a = monic_coefficients(&poles);
            match backstepping_from_poles(&poles) {
                Ok((k1, k2, c1)) => {
                    proptest::prop_assert!(k1 > 0.0 && k2 > 0.0 && c1 >= 0.0);
                    proptest::prop_assert!((k1 * k2 + 1.0 + c1 - a[1]).abs() <= 1e-8 * a[1]);
                }
                Err(reason) => {
                    let q = |k: f64| ((k - a[0]) * k + (a[1] - 1.0)) * k - a[2];
                    let samples: Vec<f64> =
                        (1..10_000).map(|i| q(a[0] * f64::from(i) / 10_000.0)).collect();
                    proptest::prop_assert!(samples.iter().all(|v| *v < 0.0), "{reason} for {a:?}");
                }
            }
        }

        /// Full-state assignment on any controllable 4-state loop gives the closed loop the
        /// poles' polynomial.
        #[test]
        fn full_state_assignment_places_the_poles_of_any_controllable_loop(
            a in proptest::collection::vec(-5.0_f64..5.0, 16),
            b in proptest::collection::vec(0.5_f64..20.0, 4),
            re in proptest::collection::vec(-20.0_f64..-0.1, 2),
            im in 0.1_f64..10.0,
        ) {
            let a = DMatrix::from_row_slice(4, 4, &a);
            let b = DVector::from_column_slice(&b);
            let poles = [
                Pole { re: re[0], im },
                Pole { re: re[0], im: -im },
                Pole { re: re[1], im: 0.0 },
                Pole { re: re[1] - 1.0, im: 0.0 },
            ];
            let e = DMatrix::identity(4, 4);
            // Controllability, measured: [b, Ab, A²b, A³b] well conditioned enough.
            let mut columns = vec![b.clone()];
            for k in 1..4 {
                let next = &a * &columns[k - 1];
                columns.push(next);
            }
            let reach = DMatrix::from_columns(&columns);
            let singular = reach.clone().svd(false, false).singular_values;
            proptest::prop_assume!(singular.min() > 1e-6 * singular.max());
            match place_poles(&a, &b, &e, &poles) {
                Ok(g) => {
                    let miss = polynomial_miss(&closed(&a, &b, &e, &g), &poles);
                    let size = g.iter().fold(1.0_f64, |m, v| m.max(v.abs())) * 20.0 * 5.0;
                    proptest::prop_assert!(miss <= 1e-9 * size, "miss {miss} with {g:?}");
                }
                Err(reason) => proptest::prop_assert!(false, "{reason}"),
            }
        }
    }
}
