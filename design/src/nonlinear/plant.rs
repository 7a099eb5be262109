//! The pitch subsystem of the full nonlinear model, `θ̈ = F(θ, θ̇, C)`, split into
//! `f(θ, θ̇) + g(θ, θ̇)·C`.
//!
//! [`PitchPlant::from_spec`] takes the spec's dynamics entry of the pitch rate, inlines every
//! definition, substitutes the nominal parameters as numbers and holds every other state
//! and input at zero (the position equilibrium with `C_X = 0`, no yaw torque). It derives
//! `f = F|_{C=0}` and `g = ∂F/∂C` symbolically and checks that `F` is affine in `C`:
//! symbolically (`∂g/∂C` simplifies to 0) and numerically on a grid of the declared region
//! and torque range. Point values ([`PitchPlant::accel`], [`PitchPlant::drift`],
//! [`PitchPlant::input_gain`]) use the tree evaluator of `model-spec`; cell bounds and
//! fast point screening use `f` and `g` compiled once into an exact
//! [`FlatProgram`] (the same values and enclosures as the tree evaluators, with shared
//! subexpressions computed once).

use model_spec::Spec;
use model_spec::expr::Expr;
use model_spec::flat::{Arithmetic, FlatError, FlatProgram, Registers, Signature};
use model_spec::interval::Interval;

/// The pitch dynamics `θ̈ = f(θ, θ̇) + g(θ, θ̇)·C` of a spec, with its declared region and
/// torque limit.
#[derive(Clone, Debug)]
pub struct PitchPlant {
    theta: String,
    rate: String,
    input: String,
    theta_range: [f64; 2],
    rate_range: [f64; 2],
    torque_range: [f64; 2],
    full: Expr,
    drift: Expr,
    gain: Expr,
    /// `[f, g]` over `[θ, θ̇]`.
    program: FlatProgram,
    /// Registers of `program` with its constants loaded, cloned for each use.
    points: Registers<f64>,
    boxes: Registers<Interval>,
    affinity: String,
}

/// Points per axis of the numerical affinity check.
const AFFINITY_GRID: usize = 7;

impl PitchPlant {
    /// Extracts the pitch subsystem: the state `theta`, its rate (the state that `theta`'s
    /// dynamics names), and the input `C` (the pole-placement or LQR subsystem's input when
    /// declared). Fails, with the reason, when the states or the input are missing, when
    /// the pitch acceleration depends on a name that is none of these, or when it is not
    /// affine in the input.
    pub fn from_spec(spec: &Spec) -> Result<PitchPlant, String> {
        let theta_index = spec
            .state_index("theta")
            .ok_or("the spec has no state 'theta' (pitch)")?;
        let theta_state = spec
            .states
            .get(theta_index)
            .ok_or("state index out of range")?;
        let rate = match spec.expand(&theta_state.derivative).simplify() {
            Expr::Var(name) if spec.state_index(&name).is_some() => name,
            other => {
                return Err(format!(
                    "the dynamics of 'theta' must be a rate state, got '{other}'"
                ));
            }
        };
        let rate_index = spec.state_index(&rate).ok_or("rate state missing")?;
        let rate_state = spec
            .states
            .get(rate_index)
            .ok_or("state index out of range")?;
        let input = spec
            .controllers
            .pole_placement
            .as_ref()
            .map(|p| p.subsystem.input.clone())
            .or_else(|| {
                spec.controllers
                    .lqr
                    .as_ref()
                    .map(|l| l.subsystem.input.clone())
            })
            .unwrap_or_else(|| "C".to_string());
        let input_index = spec
            .input_index(&input)
            .ok_or_else(|| format!("the spec has no input '{input}' (wheel torque)"))?;
        let input_decl = spec
            .inputs
            .get(input_index)
            .ok_or("input index out of range")?;

        let theta_range = theta_state.range;
        let rate_range = rate_state.range;
        let torque_range = input_decl.range;
        for (what, range) in [
            ("theta range", theta_range),
            ("rate range", rate_range),
            ("torque range", torque_range),
        ] {
            if !(range[0].is_finite() && range[1].is_finite() && range[0] < range[1]) {
                return Err(format!(
                    "the {what} [{}, {}] is not a finite interval",
                    range[0], range[1]
                ));
            }
        }

        let (theta_name, rate_name) = (theta_state.name.clone(), rate.clone());
        let full = spec
            .expand(&rate_state.derivative)
            .substitute(&|name: &str| {
                if name == theta_name || name == rate_name || name == input {
                    None
                } else if let Some(value) = spec.parameter(name) {
                    Some(Expr::Num(value))
                } else if spec.state_index(name).is_some() || spec.input_index(name).is_some() {
                    Some(Expr::Num(0.0))
                } else {
                    None
                }
            });
        let unknown: Vec<String> = full
            .free_variables()
            .into_iter()
            .filter(|name| *name != theta_name && *name != rate_name && *name != input)
            .collect();
        if !unknown.is_empty() {
            return Err(format!("the pitch dynamics use unknown names {unknown:?}"));
        }
        let drift = full.substitute(&|name: &str| (name == input).then_some(Expr::Num(0.0)));
        let gain = full
            .derivative(&input)
            .map_err(|error| format!("the pitch dynamics are not affine in {input}: {error}"))?;
        let (gain, affinity) = if gain.depends_on(&input) {
            let second = gain.derivative(&input).map_err(|error| {
                format!("the pitch dynamics are not affine in {input}: {error}")
            })?;
            if second == Expr::Num(0.0) {
                (
                    gain.substitute(&|name: &str| (name == input).then_some(Expr::Num(0.0))),
                    format!(
                        "affine in {input}: the second derivative simplifies to 0, and a numerical check agrees"
                    ),
                )
            } else {
                (
                    gain.substitute(&|name: &str| (name == input).then_some(Expr::Num(0.0))),
                    format!(
                        "affine in {input}: checked numerically on a grid only (the symbolic second derivative did not simplify to 0)"
                    ),
                )
            }
        } else {
            (
                gain,
                format!(
                    "affine in {input}: ∂F/∂{input} does not depend on {input} (symbolic), and a numerical check agrees"
                ),
            )
        };
        let variables = [theta_name.as_str(), rate_name.as_str()];
        let compiled = FlatProgram::compile(
            &[&drift, &gain],
            &Signature::new(&variables),
            Arithmetic::Exact,
        )
        .and_then(|program| {
            let points = program.registers(&[])?;
            let boxes = program.registers(&[])?;
            Ok((program, points, boxes))
        });
        let (program, points, boxes) =
            compiled.map_err(|error| format!("the pitch dynamics cannot be compiled: {error}"))?;
        let plant = PitchPlant {
            theta: theta_name,
            rate: rate_name,
            input,
            theta_range,
            rate_range,
            torque_range,
            full,
            drift,
            gain,
            program,
            points,
            boxes,
            affinity,
        };
        plant.check_affine_numerically()?;
        Ok(plant)
    }

    /// `|F(θ, θ̇, C) − f − g·C|` small on a grid of the declared region and torque range.
    fn check_affine_numerically(&self) -> Result<(), String> {
        let points = |range: [f64; 2]| -> Vec<f64> {
            (0..AFFINITY_GRID)
                .map(|i| range[0] + (range[1] - range[0]) * i as f64 / (AFFINITY_GRID - 1) as f64)
                .collect()
        };
        for &theta in &points(self.theta_range) {
            for &rate in &points(self.rate_range) {
                let f = self.drift(theta, rate)?;
                let g = self.input_gain(theta, rate)?;
                for &torque in &points(self.torque_range) {
                    let full = self.accel(theta, rate, torque)?;
                    let affine = f + g * torque;
                    let scale = 1.0 + full.abs() + f.abs() + (g * torque).abs();
                    if (full - affine).abs() > 1e-9 * scale {
                        return Err(format!(
                            "the pitch dynamics are not affine in {}: at {}={theta}, {}={rate}, {}={torque}, F = {full} but f + g·C = {affine}",
                            self.input, self.theta, self.rate, self.input
                        ));
                    }
                }
            }
        }
        Ok(())
    }

    /// The pitch state's name.
    pub fn theta_name(&self) -> &str {
        &self.theta
    }

    /// The pitch rate state's name.
    pub fn rate_name(&self) -> &str {
        &self.rate
    }

    /// The torque input's name.
    pub fn input_name(&self) -> &str {
        &self.input
    }

    /// The declared range of the pitch angle, rad.
    pub fn theta_range(&self) -> [f64; 2] {
        self.theta_range
    }

    /// The declared range of the pitch rate, rad/s.
    pub fn rate_range(&self) -> [f64; 2] {
        self.rate_range
    }

    /// The torque limit `[C_min, C_max]` (the input's declared range), N·m.
    pub fn torque_range(&self) -> [f64; 2] {
        self.torque_range
    }

    /// The same plant with another torque limit (for what-if studies and tests); `None`
    /// unless `lo < hi`, both finite.
    pub fn with_torque_range(&self, lo: f64, hi: f64) -> Option<PitchPlant> {
        (lo.is_finite() && hi.is_finite() && lo < hi).then(|| PitchPlant {
            torque_range: [lo, hi],
            ..self.clone()
        })
    }

    /// How affinity in the input was established.
    pub fn affinity(&self) -> &str {
        &self.affinity
    }

    /// The full pitch acceleration `F(θ, θ̇, C)`, as written in the spec (parameters nominal).
    pub fn full_expr(&self) -> &Expr {
        &self.full
    }

    /// `f(θ, θ̇) = F|_{C=0}`.
    pub fn drift_expr(&self) -> &Expr {
        &self.drift
    }

    /// `g(θ, θ̇) = ∂F/∂C`.
    pub fn gain_expr(&self) -> &Expr {
        &self.gain
    }

    fn eval(&self, expr: &Expr, theta: f64, rate: f64, torque: f64) -> Result<f64, String> {
        expr.eval(&|name: &str| {
            if name == self.theta {
                Some(theta)
            } else if name == self.rate {
                Some(rate)
            } else if name == self.input {
                Some(torque)
            } else {
                None
            }
        })
        .map_err(|error| {
            format!(
                "evaluation at {}={theta}, {}={rate}: {error}",
                self.theta, self.rate
            )
        })
    }

    /// `θ̈ = F(θ, θ̇, C)` from the spec's expression (not from the split into f and g).
    pub fn accel(&self, theta: f64, rate: f64, torque: f64) -> Result<f64, String> {
        self.eval(&self.full, theta, rate, torque)
    }

    /// `f(θ, θ̇)`.
    pub fn drift(&self, theta: f64, rate: f64) -> Result<f64, String> {
        self.eval(&self.drift, theta, rate, 0.0)
    }

    /// `g(θ, θ̇)`.
    pub fn input_gain(&self, theta: f64, rate: f64) -> Result<f64, String> {
        self.eval(&self.gain, theta, rate, 0.0)
    }

    /// Registers for [`PitchPlant::drift_gain_interval`], one per search.
    pub(crate) fn interval_registers(&self) -> Registers<Interval> {
        self.boxes.clone()
    }

    /// Sound enclosures of `f` and `g` over the box `theta × rate`.
    pub(crate) fn drift_gain_interval(
        &self,
        theta: Interval,
        rate: Interval,
        registers: &mut Registers<Interval>,
    ) -> Result<(Interval, Interval), FlatError> {
        let mut out = [Interval::ENTIRE; 2];
        self.program.eval(registers, &[theta, rate], &mut out)?;
        Ok((out[0], out[1]))
    }

    /// `(f, g)` at a point from the compiled program (fast screening; `None` on any
    /// evaluation problem).
    pub(crate) fn drift_gain_fast(&self, theta: f64, rate: f64) -> Option<(f64, f64)> {
        let mut registers = self.points.clone();
        let mut out = [0.0; 2];
        self.program
            .eval(&mut registers, &[theta, rate], &mut out)
            .ok()?;
        Some((out[0], out[1]))
    }

    /// The number of compiled instructions evaluating `f` and `g` together.
    pub fn compiled_len(&self) -> usize {
        self.program.n_instructions()
    }
}
