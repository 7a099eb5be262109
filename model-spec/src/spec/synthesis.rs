//! Gains from desired closed-loop poles (issue 12, point 3), for the laws whose
//! closed-loop error dynamics their structure fixes:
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
//! - **yaw**: `Cd = −kp·δ − kd·δ̇` on the spec's linearized yaw block (any `2 × 2` block
//!   with an input that reaches it), by Ackermann's formula.
//!
//! The pitch PID with the position PD needs fixed-structure assignment on the whole loop
//! and per-law position gains in the firmware; it is not here yet.
//!
//! These run at validation, as the derived defaults do, so that every consumer (design,
//! codegen, verify, the PIL) reads one set of gains; [`GainSynthesis`] records where they
//! came from, for the design report and the firmware's documentation.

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

/// `(kp, kd)` with `u = −kp·x0 − kd·x1` placing the two `poles` of the block `ẋ = A·x + b·u`
/// (Ackermann: `K = [0 1]·[b, A·b]⁻¹·φ(A)`).
pub fn pd_from_poles(a: [[f64; 2]; 2], b: [f64; 2], poles: &[Pole]) -> Result<(f64, f64), String> {
    if poles.len() != 2 {
        return Err(format!(
            "takes 2 poles (the block is second order), got {}",
            poles.len()
        ));
    }
    let c = monic_coefficients(poles);
    let ab = [
        a[0][0] * b[0] + a[0][1] * b[1],
        a[1][0] * b[0] + a[1][1] * b[1],
    ];
    // The controllability matrix [b, A·b] and the last row of its inverse.
    let det = b[0] * ab[1] - ab[0] * b[1];
    let scale = b[0].abs().max(b[1].abs()) * ab[0].abs().max(ab[1].abs());
    if det.abs() <= 1e-12 * scale || det == 0.0 {
        return Err("the input does not reach the block at upright ([b, A*b] is singular)".into());
    }
    let last_row = [-b[1] / det, b[0] / det];
    // φ(A) = A² + c0·A + c1·I.
    let mut phi = [[0.0; 2]; 2];
    for (i, row) in phi.iter_mut().enumerate() {
        for (j, entry) in row.iter_mut().enumerate() {
            let square = a[i][0] * a[0][j] + a[i][1] * a[1][j];
            let identity = if i == j { 1.0 } else { 0.0 };
            *entry = square + c[0] * a[i][j] + c[1] * identity;
        }
    }
    let kp = last_row[0] * phi[0][0] + last_row[1] * phi[1][0];
    let kd = last_row[0] * phi[0][1] + last_row[1] * phi[1][1];
    finite_gains(&[("kp", kp), ("kd", kd)])?;
    Ok((kp, kd))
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

    #[test]
    fn a_double_integrator_pd_places_its_poles() {
        // ẍ = 2·u: s² + 2·kd·s + 2·kp.
        let (kp, kd) = match pd_from_poles(
            [[0.0, 1.0], [0.0, 0.0]],
            [0.0, 2.0],
            &[Pole { re: -3.0, im: 1.0 }, Pole { re: -3.0, im: -1.0 }],
        ) {
            Ok(gains) => gains,
            Err(error) => panic!("{error}"),
        };
        assert!(
            (2.0 * kd - 6.0).abs() < 1e-12 && (2.0 * kp - 10.0).abs() < 1e-12,
            "{kp} {kd}"
        );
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

        /// The PD on any controllable 2 x 2 block gives the closed loop the poles' polynomial.
        #[test]
        fn the_pd_places_the_poles_of_any_controllable_block(
            a in proptest::collection::vec(-5.0_f64..5.0, 4),
            b in proptest::collection::vec(0.5_f64..20.0, 2),
            re in -20.0_f64..-0.1, im in 0.0_f64..10.0,
        ) {
            let block = [[a[0], a[1]], [a[2], a[3]]];
            let input = [b[0], b[1]];
            let poles = [Pole { re, im }, Pole { re, im: -im }];
            if let Ok((kp, kd)) = pd_from_poles(block, input, &poles) {
                // A − b·K: trace and determinant against the wanted s + c0, c1.
                let closed = [
                    [block[0][0] - input[0] * kp, block[0][1] - input[0] * kd],
                    [block[1][0] - input[1] * kp, block[1][1] - input[1] * kd],
                ];
                let c = monic_coefficients(&poles);
                let trace = closed[0][0] + closed[1][1];
                let det = closed[0][0] * closed[1][1] - closed[0][1] * closed[1][0];
                let scale = 1.0 + c[1].abs() + kp.abs() * 20.0 + kd.abs() * 20.0;
                proptest::prop_assert!((-trace - c[0]).abs() <= 1e-9 * scale * 40.0, "trace {trace} vs {}", c[0]);
                proptest::prop_assert!((det - c[1]).abs() <= 1e-9 * scale * scale * 40.0, "det {det} vs {}", c[1]);
            }
        }
    }
}
