//! The backstepping certificate: a sublevel set of `V2` on which `V̇2 ≤ 0` under the torque
//! limit, on the full nonlinear pitch model.
//!
//! Coordinates `(e1, e2, z1)` with `e1 = −θ`, `z1 = ∫e1`, `α = k1·e1 + c1·z1`,
//! `e2 = α − θ̇` (θref = θ̇ref = θ̈ref = 0), so `θ = −e1`, `θ̇ = α − e2`. The law is
//! `C_T = [(1 + c1 − k1²)·e1 + (k1 + k2)·e2 − k1·c1·z1 − f]/g`, applied as
//! `C = clamp(C_T, C_min, C_max)`. Writing `N` for the bracket without `−f`, the unsaturated
//! closed loop has `θ̈ = N` and `V̇2 = −k1·e1² − k2·e2²`; a saturated torque `C_s` adds
//! `−e2·(f + g·C_s − N) = e2·g·(C_T − C_s)`, which this module bounds with the intersection
//! of two enclosures: `N − f − g·C_s` directly, and `g·(C_T − C_s)` with `C_T − C_s` of
//! the sign that saturation implies.

use model_spec::flat::Registers;
use model_spec::interval::Interval;
use model_spec::spec::Backstepping;

use super::plant::PitchPlant;
use super::search::{Issue, PointVerdict, Problem, Verdict};
use super::{Counterexample, OutwardExt};

/// The closed loop at one state, evaluated in `f64` on the spec's expression of `θ̈`.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct BacksteppingPoint {
    /// Pitch angle, rad.
    pub theta: f64,
    /// Pitch rate, rad/s.
    pub theta_dot: f64,
    /// Integral of the pitch error, rad·s.
    pub z1: f64,
    /// `e1 = −θ`.
    pub e1: f64,
    /// `e2 = k1·e1 + c1·z1 − θ̇`.
    pub e2: f64,
    /// `V2 = c1/2·z1² + e1²/2 + e2²/2`.
    pub v2: f64,
    /// The law's torque `C_T`, N·m.
    pub torque_demand: f64,
    /// The torque applied (clamped when saturating), N·m.
    pub torque: f64,
    /// `V̇2 = c1·z1·e1 + e1·ė1 + e2·ė2` with `θ̈ = F(θ, θ̇, C)`.
    pub v2_dot: f64,
}

/// Evaluates the backstepping closed loop at the state `(θ, θ̇, z1)`; with `saturate` the
/// torque is clamped to the plant's limit, otherwise `C_T` is applied as is.
pub fn backstepping_point(
    plant: &PitchPlant,
    gains: &Backstepping,
    theta: f64,
    theta_dot: f64,
    z1: f64,
    saturate: bool,
) -> Result<BacksteppingPoint, String> {
    let Backstepping { k1, k2, c1, .. } = *gains;
    let e1 = -theta;
    let e2 = k1 * e1 + c1 * z1 - theta_dot;
    let v2 = c1 / 2.0 * z1 * z1 + e1 * e1 / 2.0 + e2 * e2 / 2.0;
    let f = plant.drift(theta, theta_dot)?;
    let g = plant.input_gain(theta, theta_dot)?;
    if g == 0.0 {
        return Err(format!("the input gain vanishes at theta = {theta}"));
    }
    let torque_demand = ((1.0 + c1 - k1 * k1) * e1 + (k1 + k2) * e2 - k1 * c1 * z1 - f) / g;
    let [lo, hi] = plant.torque_range();
    let torque = if saturate {
        torque_demand.max(lo).min(hi)
    } else {
        torque_demand
    };
    let accel = plant.accel(theta, theta_dot, torque)?;
    let e1_dot = -theta_dot;
    let e2_dot = k1 * e1_dot + c1 * e1 - accel;
    let v2_dot = c1 * z1 * e1 + e1 * e1_dot + e2 * e2_dot;
    let point = BacksteppingPoint {
        theta,
        theta_dot,
        z1,
        e1,
        e2,
        v2,
        torque_demand,
        torque,
        v2_dot,
    };
    if [v2, torque_demand, v2_dot].iter().all(|v| v.is_finite()) {
        Ok(point)
    } else {
        Err(format!("non-finite closed-loop value at {point:?}"))
    }
}

/// The largest `c` with `Ω_c = {V2 ≤ c}` inside the declared ranges, from the exact
/// support function of the ellipsoid: `max |θ| = √(2c)`, `max |θ̇| = √(2c·(k1² + 1 + c1))`.
pub(crate) fn region_limit(plant: &PitchPlant, gains: &Backstepping) -> f64 {
    let [t_lo, t_hi] = plant.theta_range();
    let [r_lo, r_hi] = plant.rate_range();
    let theta_room = (-t_lo).min(t_hi);
    let rate_room = (-r_lo).min(r_hi);
    if theta_room <= 0.0 || rate_room <= 0.0 {
        return 0.0;
    }
    let spread = gains.k1 * gains.k1 + 1.0 + gains.c1;
    let c = (theta_room * theta_room / 2.0).min(rate_room * rate_room / (2.0 * spread));
    // Round down, so rounding never puts the tangent point outside.
    c * (1.0 - 1e-12)
}

/// The check of one sublevel set `Ω_c`.
pub(crate) struct SublevelProblem<'a> {
    pub plant: &'a PitchPlant,
    pub gains: Backstepping,
    pub c: f64,
    /// Require points of `Ω_c` to lie in the declared region (off for exploration).
    pub check_region: bool,
    /// `c ≤` [`region_limit`]: `Ω_c` is inside the declared region analytically.
    pub inside_analytically: bool,
}

impl SublevelProblem<'_> {
    /// `[c]` as an interval with the exact real value of `c` (an `f64`).
    fn coefficient(value: f64) -> Interval {
        Interval::point(value)
    }

    fn in_region(&self, theta: Interval, rate: Interval) -> bool {
        let [t_lo, t_hi] = self.plant.theta_range();
        let [r_lo, r_hi] = self.plant.rate_range();
        theta.lo >= t_lo && theta.hi <= t_hi && rate.lo >= r_lo && rate.hi <= r_hi
    }
}

impl Problem<3> for SublevelProblem<'_> {
    fn scratch(&self) -> Registers<Interval> {
        self.plant.interval_registers()
    }

    fn classify(&self, cell: &[Interval; 3], scratch: &mut Registers<Interval>) -> Verdict {
        let [e1, e2, z1] = *cell;
        let Backstepping { k1, k2, c1, .. } = self.gains;
        let k = Self::coefficient;
        let (e1_sq, e2_sq) = (e1.sq(), e2.sq());
        let v2 = k(c1) * k(0.5) * z1.sq() + k(0.5) * e1_sq + k(0.5) * e2_sq;
        if v2.lo > self.c {
            return Verdict::Skip;
        }
        let theta = -e1;
        let rate = k(k1) * e1 + k(c1) * z1 - e2;
        if self.check_region && !self.inside_analytically && !self.in_region(theta, rate) {
            return Verdict::Refine(Issue::Region);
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
        // N with its coefficients enclosed exactly as reals.
        let a = k(1.0) + k(c1) - k(k1) * k(k1);
        let b = k(k1) + k(k2);
        let d = k(k1) * k(c1);
        let n = a * e1 + b * e2 - d * z1;
        let torque_demand = match (n - f).div(g) {
            Ok(value) => value,
            Err(error) => return Verdict::Refine(Issue::Eval(error.to_string())),
        };
        let [c_min, c_max] = self.plant.torque_range();
        let unsaturated = -(k(k1) * e1_sq) - k(k2) * e2_sq;
        let mut worst = f64::NEG_INFINITY;
        if torque_demand.hi >= c_min && torque_demand.lo <= c_max {
            // Exact closed form: V̇2 = −k1·e1² − k2·e2² ≤ −min(k1, k2)·(e1² + e2²).
            let lambda = -(k1.min(k2));
            if lambda <= 0.0 {
                worst = worst.max(lambda);
            } else if unsaturated.hi <= 0.0 {
                worst = worst.max(0.0);
            } else {
                return Verdict::Refine(Issue::NotProven);
            }
        }
        let norm = e1_sq + e2_sq;
        for (limit, upper) in [(c_max, true), (c_min, false)] {
            let possible = if upper {
                torque_demand.hi > limit
            } else {
                torque_demand.lo < limit
            };
            if !possible {
                continue;
            }
            let direct = n - f - g * k(limit);
            // On saturated points C_T − C_s has the sign of the excess.
            let excess = if upper {
                Interval::new(torque_demand.lo.max(limit), torque_demand.hi)
                    .map(|part| (part - k(limit)).nonnegative())
            } else {
                Interval::new(torque_demand.lo, torque_demand.hi.min(limit))
                    .map(|part| (part - k(limit)).nonpositive())
            };
            let h = match excess.map(|x| g * x) {
                Some(by_sign) => match direct.intersect(by_sign) {
                    Some(h) => h,
                    // Both enclose h on saturated points: none exist.
                    None => continue,
                },
                None => continue,
            };
            let v2_dot = unsaturated + e2 * h;
            if v2_dot.hi >= 0.0 || !v2_dot.is_finite() {
                return Verdict::Refine(Issue::NotProven);
            }
            // V̇2 ≤ hi ≤ (hi / max(e1² + e2²))·(e1² + e2²) since hi < 0.
            let lambda = (v2_dot.hi / norm.hi).next_up();
            worst = worst.max(lambda);
        }
        Verdict::Certified { worst }
    }

    fn point(&self, x: &[f64; 3]) -> PointVerdict {
        let [e1, e2, z1] = *x;
        let Backstepping { k1, k2, c1, .. } = self.gains;
        let theta = -e1;
        let rate = k1 * e1 + c1 * z1 - e2;
        // Screen with the compiled f and g; confirm anything suspicious on the spec's tree.
        if let Some((f, g)) = self.plant.drift_gain_fast(theta, rate) {
            let (e1, e2) = (-theta, k1 * -theta + c1 * z1 - rate);
            let v2 = c1 / 2.0 * z1 * z1 + e1 * e1 / 2.0 + e2 * e2 / 2.0;
            if v2 > self.c * (1.0 + 1e-9) {
                return PointVerdict::Irrelevant;
            }
            let [lo, hi] = self.plant.torque_range();
            let demand = ((1.0 + c1 - k1 * k1) * e1 + (k1 + k2) * e2 - k1 * c1 * z1 - f) / g;
            let accel = f + g * demand.max(lo).min(hi);
            let v2_dot = c1 * z1 * e1 - e1 * rate + e2 * (-k1 * rate + c1 * e1 - accel);
            let [t_lo, t_hi] = self.plant.theta_range();
            let [r_lo, r_hi] = self.plant.rate_range();
            let inside = (t_lo..=t_hi).contains(&theta) && (r_lo..=r_hi).contains(&rate);
            if v2_dot.is_finite() && v2_dot < -1e-9 * (1.0 + v2) && (inside || !self.check_region) {
                return PointVerdict::Fine;
            }
        }
        let point = match backstepping_point(self.plant, &self.gains, theta, rate, z1, true) {
            Ok(point) => point,
            Err(reason) => return PointVerdict::Error(reason),
        };
        if point.v2 > self.c {
            return PointVerdict::Irrelevant;
        }
        if self.check_region {
            let [t_lo, t_hi] = self.plant.theta_range();
            let [r_lo, r_hi] = self.plant.rate_range();
            if !(t_lo..=t_hi).contains(&theta) || !(r_lo..=r_hi).contains(&rate) {
                return PointVerdict::Leaves;
            }
        }
        if point.v2_dot >= 0.0 && (point.e1 != 0.0 || point.e2 != 0.0) {
            return PointVerdict::Violates(Counterexample {
                point: vec![
                    (self.plant.theta_name().to_string(), point.theta),
                    (self.plant.rate_name().to_string(), point.theta_dot),
                    ("z1".to_string(), point.z1),
                ],
                value: point.v2_dot,
            });
        }
        PointVerdict::Fine
    }
}
