//! The sliding-mode reaching condition `S·Ṡ < 0` outside the boundary layer, under the
//! torque limit, on the full nonlinear pitch model.
//!
//! With `e = −θ`, `ė = −θ̇` (θref = 0), `S = τ·ė + e` and the law
//! `C_T = [−f + (k·sat(S, l) + ė)/τ]/g`, the unsaturated closed loop has `Ṡ = −k·sat(S)`,
//! so outside the layer `|S| ≤ l` (where `sat(S) = ±l`) `S·Ṡ = −k·l·|S| ≤ −k·l²`. A
//! saturated torque `C_s` gives `Ṡ = −τ·(f + g·C_s) − θ̇ = −k·sat(S) + τ·g·(C_T − C_s)`;
//! both forms are enclosed and intersected, the second with `C_T − C_s` of the sign that
//! saturation implies. A box straddling the layer is bounded on its part outside the layer
//! (each side separately), which is where the condition is required.

use model_spec::flat::Registers;
use model_spec::interval::Interval;
use model_spec::spec::SlidingMode;

use super::plant::PitchPlant;
use super::search::{Issue, PointVerdict, Problem, Verdict};
use super::{Counterexample, OutwardExt};

/// The closed loop at one state, evaluated in `f64` on the spec's expression of `θ̈`.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct SlidingPoint {
    /// Pitch angle, rad.
    pub theta: f64,
    /// Pitch rate, rad/s.
    pub theta_dot: f64,
    /// `S = τ·ė + e = −τ·θ̇ − θ`.
    pub s: f64,
    /// The law's torque `C_T`, N·m.
    pub torque_demand: f64,
    /// The torque applied (clamped when saturating), N·m.
    pub torque: f64,
    /// `Ṡ = −τ·θ̈ − θ̇` with `θ̈ = F(θ, θ̇, C)`.
    pub s_dot: f64,
    /// `S·Ṡ`.
    pub s_s_dot: f64,
}

/// Evaluates the sliding-mode closed loop at `(θ, θ̇)`; with `saturate` the torque is
/// clamped to the plant's limit, otherwise `C_T` is applied as is.
pub fn sliding_point(
    plant: &PitchPlant,
    gains: &SlidingMode,
    theta: f64,
    theta_dot: f64,
    saturate: bool,
) -> Result<SlidingPoint, String> {
    let SlidingMode { tau, k, sat_limit } = *gains;
    let (e, e_dot) = (-theta, -theta_dot);
    let s = tau * e_dot + e;
    let sat = s.max(-sat_limit).min(sat_limit);
    let f = plant.drift(theta, theta_dot)?;
    let g = plant.input_gain(theta, theta_dot)?;
    if g == 0.0 || tau == 0.0 {
        return Err(format!(
            "the law is undefined at theta = {theta} (g = {g}, tau = {tau})"
        ));
    }
    let torque_demand = (-f + (k * sat + e_dot) / tau) / g;
    let [lo, hi] = plant.torque_range();
    let torque = if saturate {
        torque_demand.max(lo).min(hi)
    } else {
        torque_demand
    };
    let accel = plant.accel(theta, theta_dot, torque)?;
    let s_dot = -tau * accel + e_dot;
    let point = SlidingPoint {
        theta,
        theta_dot,
        s,
        torque_demand,
        torque,
        s_dot,
        s_s_dot: s * s_dot,
    };
    if [s, torque_demand, s_dot, point.s_s_dot]
        .iter()
        .all(|v| v.is_finite())
    {
        Ok(point)
    } else {
        Err(format!("non-finite closed-loop value at {point:?}"))
    }
}

/// The scale `s` below which the box `s × declared ranges` lies inside the boundary layer
/// (`max |S|` over a box is attained at a corner, since `S` is linear).
pub(crate) fn layer_scale(plant: &PitchPlant, gains: &SlidingMode) -> f64 {
    let [t_lo, t_hi] = plant.theta_range();
    let [r_lo, r_hi] = plant.rate_range();
    let mut peak: f64 = 0.0;
    for theta in [t_lo, t_hi] {
        for rate in [r_lo, r_hi] {
            peak = peak.max((gains.tau * rate + theta).abs());
        }
    }
    if peak > 0.0 {
        gains.sat_limit / peak
    } else {
        f64::INFINITY
    }
}

/// The check of one box.
pub(crate) struct ReachingProblem<'a> {
    pub plant: &'a PitchPlant,
    pub gains: SlidingMode,
}

impl Problem<2> for ReachingProblem<'_> {
    fn scratch(&self) -> Registers<Interval> {
        self.plant.interval_registers()
    }

    fn classify(&self, cell: &[Interval; 2], scratch: &mut Registers<Interval>) -> Verdict {
        let [theta, rate] = *cell;
        let SlidingMode { tau, k, sat_limit } = self.gains;
        let p = Interval::point;
        let s = -(p(tau) * rate + theta);
        if s.lo >= -sat_limit && s.hi <= sat_limit {
            return Verdict::Skip;
        }
        let (f, g) = match self.plant.drift_gain_interval(theta, rate, scratch) {
            Ok(pair) => pair,
            Err(error) => return Verdict::Refine(Issue::Eval(error.to_string())),
        };
        if g.contains(0.0) || !g.is_finite() || !f.is_finite() {
            return Verdict::Refine(Issue::Eval(format!(
                "input gain {g} may vanish or f = {f} is unbounded"
            )));
        }
        let [c_min, c_max] = self.plant.torque_range();
        let mut worst = f64::NEG_INFINITY;
        let parts = [
            (Interval::new(s.lo.max(sat_limit), s.hi), sat_limit),
            (Interval::new(s.lo, s.hi.min(-sat_limit)), -sat_limit),
        ];
        for (part, sat) in parts {
            // An empty part, or only the layer's edge |S| = l (inside the layer).
            let Some(part) = part.filter(|part| part.width() > 0.0 || part.lo.abs() > sat_limit)
            else {
                continue;
            };
            let reach = p(k) * p(sat);
            let torque_demand = match (p(0.0) - f
                + (reach - rate).div(p(tau)).unwrap_or(Interval::ENTIRE))
            .div(g)
            {
                Ok(value) => value,
                Err(error) => return Verdict::Refine(Issue::Eval(error.to_string())),
            };
            if torque_demand.hi >= c_min && torque_demand.lo <= c_max {
                // Exact closed form: Ṡ = −k·sat(S) = −k·(±l).
                let bound = part * -reach;
                if bound.hi >= 0.0 {
                    return Verdict::Refine(Issue::NotProven);
                }
                worst = worst.max(bound.hi);
            }
            for (limit, upper) in [(c_max, true), (c_min, false)] {
                let possible = if upper {
                    torque_demand.hi > limit
                } else {
                    torque_demand.lo < limit
                };
                if !possible {
                    continue;
                }
                let direct = -(p(tau) * (f + g * p(limit))) - rate;
                let excess = if upper {
                    Interval::new(torque_demand.lo.max(limit), torque_demand.hi)
                        .map(|x| (x - p(limit)).nonnegative())
                } else {
                    Interval::new(torque_demand.lo, torque_demand.hi.min(limit))
                        .map(|x| (x - p(limit)).nonpositive())
                };
                let Some(by_sign) = excess.map(|x| p(tau) * (g * x) - reach) else {
                    continue;
                };
                let Some(s_dot) = direct.intersect(by_sign) else {
                    continue;
                };
                let bound = part * s_dot;
                if bound.hi >= 0.0 || !bound.is_finite() {
                    return Verdict::Refine(Issue::NotProven);
                }
                worst = worst.max(bound.hi);
            }
        }
        Verdict::Certified { worst }
    }

    fn point(&self, x: &[f64; 2]) -> PointVerdict {
        let [theta, rate] = *x;
        let SlidingMode { tau, k, sat_limit } = self.gains;
        // Screen with the compiled f and g; confirm anything suspicious on the spec's tree.
        let s = -tau * rate - theta;
        if s.abs() <= sat_limit * (1.0 - 1e-9) {
            return PointVerdict::Irrelevant;
        }
        if let Some((f, g)) = self.plant.drift_gain_fast(theta, rate) {
            let [lo, hi] = self.plant.torque_range();
            let demand = (-f + (k * s.max(-sat_limit).min(sat_limit) - rate) / tau) / g;
            let s_dot = -tau * (f + g * demand.max(lo).min(hi)) - rate;
            let product = s * s_dot;
            if product.is_finite() && product < -1e-9 * (1.0 + s * s) {
                return PointVerdict::Fine;
            }
        }
        let point = match sliding_point(self.plant, &self.gains, theta, rate, true) {
            Ok(point) => point,
            Err(reason) => return PointVerdict::Error(reason),
        };
        if point.s.abs() <= self.gains.sat_limit {
            return PointVerdict::Irrelevant;
        }
        if point.s_s_dot >= 0.0 {
            return PointVerdict::Violates(Counterexample {
                point: vec![
                    (self.plant.theta_name().to_string(), theta),
                    (self.plant.rate_name().to_string(), rate),
                ],
                value: point.s_s_dot,
            });
        }
        PointVerdict::Fine
    }
}
