//! The region of attraction of the implemented loop on the full nonlinear dynamics:
//! `<law>.implemented.region`, the largest initial pitch from which the loop is proven to
//! recover.
//!
//! **What is proven.** Take the balance loop of [`super::Scope::Balance`] (the yaw loop at
//! rest, which its dynamics keep at rest) in real arithmetic with ideal sensors (no noise,
//! bias or quantization, exact encoders, the accelerometer at the axle), the plant the
//! spec's nominal nonlinear dynamics under the zero-order hold, the firmware's sample step
//! exactly ([`super::build`]). Its one-sample map is written exactly as
//!
//! ```text
//! ξ⁺ = Ã·ξ + G·r,     r_j² ≤ zⱼᵀ·Wⱼ·zⱼ  on the box B,
//! ```
//!
//! where `r` are the residual errors of three nonlinear stages — the accelerometer angle
//! (the sensor physics and the compensation), the law's model inversion (backstepping and
//! sliding mode) and the plant's flow over one sample — after their box-averaged slopes
//! are moved into `Ã`, and `zⱼ` are each stage's inputs. The bounds come from a sequential
//! mean-value form, every slope enclosed with interval arithmetic on grid cells of the
//! stage's inputs; the flow's slopes from the Jacobian of the dynamics on an interval
//! enclosure of the trajectories over the sample and a Grönwall-type bound of the
//! variational equation. An S-procedure LMI then gives `P` with `V(ξ) = ξᵀPξ`:
//!
//! ```text
//! V(ξ⁺) ≤ ρ²·V(ξ)  for every ξ in E = {V ≤ 1},   E ⊂ B,
//! ```
//!
//! and every clamp of the firmware (torque limits, position clamp, anti-windup, ADC ranges,
//! the a_z floor, the declared ranges, sliding mode's boundary layer) idle on E. So E is
//! invariant and every trajectory from it converges to upright at rate ρ; the certified
//! figure is the largest initial pitch on E: the robot at rest at θ0, the filter
//! initialized at θ0 (the first-sample estimate, exact without quantization), odometry at
//! zero, no torque held.
//!
//! **Lines of equilibria.** PID and backstepping rest anywhere on a line (position and
//! integral in balance, see [`super::certify`]). For them `V` is taken on the coordinates
//! transverse to the line, their nonlinear errors vanish on the line (checked
//! symbolically), and the position β along the line is bounded separately: its change per
//! sample is bounded by `λ·√V`, so it moves at most `λ·√V₀/(1 − ρ)` in all; the box must
//! hold with that bound. Convergence is then to the line, at rest, with θ = 0.
//!
//! **Not covered.** Sensor noise, biases and the fixed-point arithmetic (the ultimate
//! bound is a later certificate), parameter uncertainty, and the first sample's
//! quantized initialization. The saturations are required idle on E rather than modelled.
//!
//! Everything but the LMI's solution is computed in `f64` with outward-rounded intervals;
//! the LMI is re-checked from eigenvalues of matrices rebuilt from P and the multipliers.

use model_spec::Spec;
use model_spec::expr::Expr;
use model_spec::interval::Interval;
use nalgebra::{DMatrix, DVector, SymmetricEigen};

use super::compiled::Compiled;
use super::program::{LinearStep, LoopProgram, unit_row};
use super::{ImplementedLoop, LoopGains, PitchLaw, Scope};
use crate::certificates::Certificate;
use crate::certificates::decay::EIGENVALUE_AT_ONE;
use crate::lmi::{AffineMatrix, LmiProblem, SolveOptions};
use crate::rigorous::Rigorous;

/// The contraction asked of the region's Lyapunov function: ρ² = 1 − this.
pub const REGION_CONTRACTION: f64 = 1e-4;

/// The contraction asked on the lines of equilibria, where the drift bound divides by
/// 1 − ρ: ρ² = 1 − this.
pub const LINE_CONTRACTION: f64 = 2e-3;

/// The box of the nonlinear bounds is the linear region's shape times this.
pub const BOX_SLACK: f64 = 1.25;

/// Candidate box scales tried, as fractions of the linear region's pitch.
const SCALES: [f64; 7] = [1.0, 0.75, 0.55, 0.4, 0.3, 0.22, 0.16];

/// Bisection steps between the best feasible and the first infeasible scale.
const REFINE_STEPS: usize = 3;

/// Grid cells per stage input, in the stage's order (the rest are whole).
const CELLS: [usize; 3] = [16, 4, 2];

/// What a region run found.
#[derive(Clone, Debug)]
pub struct RegionResult {
    /// The certificate.
    pub certificate: Certificate,
    /// The data that make the claim, when it holds.
    pub data: Option<RegionData>,
}

/// The data behind a region certificate, for re-checks.
#[derive(Clone, Debug)]
pub struct RegionData {
    /// The certified initial pitch, rad.
    pub theta0: f64,
    /// The Lyapunov matrix, in the certificate's coordinates (difference coordinates of
    /// the balance loop, transverse to the line of equilibria when there is one, balanced).
    pub p: DMatrix<f64>,
    /// The loop-state coordinates of `P`: ξ = `basis`·ζ (+ β·`line` for a line law).
    pub basis: DMatrix<f64>,
    /// The direction of the line of equilibria in loop-state coordinates, if any.
    pub line: Option<DVector<f64>>,
    /// The box the nonlinear bounds hold on: (coordinate, half-width).
    pub box_half_widths: Vec<(String, f64)>,
    /// The multipliers of the residual bounds.
    pub multipliers: Vec<f64>,
    /// ρ.
    pub rho: f64,
}

/// An input of a nonlinear stage: a linear function of the loop state and earlier errors.
#[derive(Clone, Debug)]
struct StageInput {
    name: String,
    /// Over `[ξ; e]`.
    row: DMatrix<f64>,
}

/// A scalar nonlinear stage: `value = linear part + φ(z)`, with `φ(0) = 0`.
#[derive(Clone, Debug)]
struct Stage {
    what: String,
    /// The error column it feeds.
    error: usize,
    inputs: Vec<StageInput>,
    /// `∇φ(0)`, over the inputs.
    gradient: Vec<f64>,
    model: StageModel,
}

/// How a stage's slopes are bounded.
#[derive(Clone, Debug)]
enum StageModel {
    /// Any smooth φ: sequential mean-value slopes from its derivatives (a secant for the
    /// first input, which needs no derivative).
    Generic {
        derivatives: Vec<Expr>,
        /// `[φ, ∂φ/∂z_1, ...]`.
        tape: Compiled,
    },
    /// The compensated accelerometer angle, `φ = atan2(Y, X)` with
    /// `Y = δ + ẍ̂·(cos ε⁻ − 1)`, `X = g − ẍ̂·sin ε⁻` and `δ = ẍ̂ − ẍ`, bounded through
    /// the mean value theorem of the base acceleration F(θ, θ̇, C).
    Accelerometer {
        /// `[F, ∂F/∂θ, ∂F/∂θ̇, ∂F/∂C]` over (θ, θ̇, C).
        tape: Compiled,
        /// Its value at upright (the gradient of F there).
        gradient: [f64; 3],
        gravity: f64,
        floor: f64,
        full_scale: f64,
    },
}

/// The plant's flow over one sample, for its errors.
#[derive(Clone, Debug)]
struct Flow {
    /// The error columns of the plant states, in order.
    errors: Vec<usize>,
    /// (s, u) inputs: plant states, then inputs.
    inputs: Vec<StageInput>,
    /// The dynamics, compiled over (s, u).
    field: Compiled,
    /// The Jacobian of the dynamics over (s, u), row-major, compiled.
    jacobian: Compiled,
    /// The continuous Jacobian at upright, extended with zero rows for u.
    a_ext: DMatrix<f64>,
    n_states: usize,
    ts: f64,
}

/// Slope enclosures of one stage: `value − linear = Σ_k c_k·z_k`, c_k in these intervals.
#[derive(Clone, Debug)]
struct Slopes {
    coefficients: Vec<Interval>,
    /// Bounds on the nonlinear part of signals the stage evaluates on the way whose clamps
    /// must stay idle (signal, bound): their room is their limit minus this.
    allowances: Vec<(String, f64)>,
}

impl Slopes {
    /// The part moved into the linear map: none. (Moving the box-averaged slope there makes
    /// the map wrong near upright, where the slopes are the linearization's; on the bundled
    /// robot it even makes it unstable.)
    fn mid(&self, _k: usize) -> f64 {
        0.0
    }

    /// The residual's slope bound: the largest |c_k| on the box.
    fn rad(&self, k: usize) -> f64 {
        self.coefficients[k].mag()
    }
}

/// The bound of one residual error: `|res| ≤ Σ_k rad_k·|z_k|` with `|z_k| ≤ half_k`.
#[derive(Clone, Debug)]
struct Residual {
    column: usize,
    /// (z_k's row over [ξ; residuals], rad_k, half_k).
    terms: Vec<(DMatrix<f64>, f64, f64)>,
    bound: f64,
}

impl Residual {
    fn new(column: usize, terms: Vec<(DMatrix<f64>, f64, f64)>) -> Residual {
        let bound = terms.iter().map(|(_, rad, half)| rad * half).sum();
        Residual {
            column,
            terms,
            bound,
        }
    }
}

/// A coordinate of the box: a linear function of the loop state and the errors that must
/// stay within `half_width` (nonlinear-stage inputs) or within `[lo, hi]` (clamps, ranges).
#[derive(Clone, Debug)]
struct Coordinate {
    name: String,
    row: DMatrix<f64>,
    /// Limits from a clamp or a declared range, relative to the value at upright.
    limit: Option<f64>,
    /// Whether it is an input of a nonlinear stage (its half-width scales with the box).
    stage_input: bool,
    /// The clamped signal, for an idle limit.
    signal: Option<String>,
}

fn failed(name: &str, detail: String) -> RegionResult {
    RegionResult {
        certificate: Certificate::failed(name, detail),
        data: None,
    }
}

/// `<law>.implemented.region`.
pub fn region_certificate(spec: &Spec, gains: &LoopGains, law: PitchLaw) -> RegionResult {
    let name = format!("{}.implemented.region", law.name());
    let built = match ImplementedLoop::build(spec, gains, law, Scope::Balance) {
        Ok(built) => built,
        Err(error) => return failed(&name, format!("cannot build the balance loop: {error}")),
    };
    match Region::new(spec, &built) {
        Ok(region) => region.certify(&name),
        Err(reason) => failed(&name, reason),
    }
}

/// Everything the search needs, set up once.
struct Region {
    law: PitchLaw,
    n: usize,
    /// Linearization with error columns, saturations passed (idle), over `[ξ; e]`.
    next: DMatrix<f64>,
    stages: Vec<Stage>,
    flow: Flow,
    coordinates: Vec<Coordinate>,
    /// Difference coordinates.
    s: DMatrix<f64>,
    s_inverse: DMatrix<f64>,
    initial: DVector<f64>,
    m: usize,
    solver: SolveOptions,
}

/// One solved candidate.
struct Candidate {
    theta0: f64,
    p: DMatrix<f64>,
    basis: DMatrix<f64>,
    line: Option<DVector<f64>>,
    multipliers: Vec<f64>,
    margin: f64,
    rho: f64,
    drift: Option<(f64, f64)>,
    half_widths: Vec<(String, f64)>,
    residual_bounds: Vec<f64>,
}

impl Region {
    fn new(spec: &Spec, built: &ImplementedLoop) -> Result<Region, String> {
        let program = &built.program;
        let nonlinear_law = matches!(built.law, PitchLaw::Backstepping | PitchLaw::SlidingMode);
        let mut error_signals = vec!["@theta_acc"];
        if nonlinear_law {
            error_signals.push("@pitch_torque");
        }
        let linear = program
            .linearize_with_errors(&error_signals, true)
            .map_err(|e| e.to_string())?;
        let n = linear.n;
        let m = linear.errors.len();
        let flat = |row: &DMatrix<f64>| linear.without_saturation(row);
        let signal = |name: &str| -> Result<DMatrix<f64>, String> {
            linear
                .signal_row(name)
                .map(flat)
                .ok_or_else(|| format!("the loop has no signal `{name}`"))
        };
        let state = |name: &str| -> Result<DMatrix<f64>, String> {
            program
                .state_index(name)
                .map(|i| unit_row(n + m, i))
                .ok_or_else(|| format!("the loop has no state `{name}`"))
        };
        let next = linear.next_without_saturation();

        let mut stages = vec![accelerometer_stage(spec, program, &signal, &state)?];
        if nonlinear_law {
            stages.push(law_stage(program, &linear, &signal, &state)?);
        }
        let flow = flow_stage(program, &linear, &flat, n, m)?;

        // The box: every stage input, every clamp (saturations idle here), and the
        // declared range of every plant state.
        let mut coordinates: Vec<Coordinate> = Vec::new();
        for stage in &stages {
            for input in &stage.inputs {
                coordinates.push(Coordinate {
                    name: format!("{}: {}", stage.what, input.name),
                    row: input.row.clone(),
                    limit: None,
                    stage_input: true,
                    signal: None,
                });
            }
        }
        for input in &flow.inputs {
            coordinates.push(Coordinate {
                name: format!("plant flow: {}", input.name),
                row: input.row.clone(),
                limit: None,
                stage_input: true,
                signal: None,
            });
        }
        for limit in &linear.idle {
            coordinates.push(Coordinate {
                name: format!("{} ({})", limit.signal, limit.reason),
                row: flat(&limit.row),
                limit: Some(limit.room()),
                stage_input: false,
                signal: Some(limit.signal.clone()),
            });
        }
        for channel in &linear.channels {
            coordinates.push(Coordinate {
                name: format!("{} ({}, required idle)", channel.signal, channel.name),
                row: flat(&channel.input),
                limit: Some(channel.room()),
                stage_input: false,
                signal: Some(channel.signal.clone()),
            });
        }
        for plant_state in &program.plant.state_names {
            let declared = spec
                .state_index(plant_state)
                .map(|i| spec.states[i].range)
                .unwrap_or([f64::NEG_INFINITY, f64::INFINITY]);
            coordinates.push(Coordinate {
                name: format!("{plant_state} (declared range)"),
                row: state(plant_state)?,
                limit: Some(declared[0].abs().min(declared[1].abs())),
                stage_input: false,
                signal: None,
            });
        }

        let s = program.difference_coordinates();
        let s_inverse = s
            .clone()
            .try_inverse()
            .ok_or("the difference coordinates are singular")?;
        let mut initial = DVector::zeros(n);
        for name in ["theta", "@theta_hat"] {
            let index = program
                .state_index(name)
                .ok_or_else(|| format!("the loop has no state `{name}`"))?;
            initial[index] = 1.0;
        }
        Ok(Region {
            law: built.law,
            n,
            next,
            stages,
            flow,
            coordinates,
            s,
            s_inverse,
            initial,
            m,
            solver: SolveOptions::default(),
        })
    }

    /// Slopes of every stage and the flow on the box `half` (indexed like `coordinates`).
    fn slopes(&self, half: &[f64]) -> Result<(Vec<Slopes>, Vec<Slopes>), String> {
        let mut offset = 0;
        let mut stage_slopes = Vec::new();
        for stage in &self.stages {
            let widths = &half[offset..offset + stage.inputs.len()];
            offset += stage.inputs.len();
            stage_slopes.push(stage.slopes(widths)?);
        }
        let widths = &half[offset..offset + self.flow.inputs.len()];
        let flow = self.flow.slopes(widths)?;
        Ok((stage_slopes, flow))
    }

    fn certify(&self, name: &str) -> RegionResult {
        // The linear region gives the box's shape.
        let zero_box: Vec<f64> = self.coordinates.iter().map(|_| 0.0).collect();
        let linear = match self.solve(&zero_box, None, true) {
            Ok(Some(candidate)) => candidate,
            Ok(None) => {
                return failed(
                    name,
                    "no ellipsoid of the linearized implemented loop keeps every clamp idle and contracts: the loop has no certified region even without its nonlinearity".into(),
                );
            }
            Err(reason) => return failed(name, reason),
        };
        let shape: Vec<f64> = self
            .coordinates
            .iter()
            .map(|c| self.extent(&linear, c) / linear.theta0)
            .collect();
        let mut best: Option<Candidate> = None;
        let mut reasons = Vec::new();
        let mut tried = 0;
        let try_scale = |theta: f64, reasons: &mut Vec<String>| -> Option<Candidate> {
            let half: Vec<f64> = self
                .coordinates
                .iter()
                .zip(&shape)
                .map(|(c, s)| {
                    if c.stage_input {
                        BOX_SLACK * theta * s
                    } else {
                        0.0
                    }
                })
                .collect();
            match self.solve(&half, Some(theta), false) {
                Ok(found) => found,
                Err(reason) => {
                    reasons.push(format!("at {:.2}°: {reason}", theta.to_degrees()));
                    None
                }
            }
        };
        // Shrink the box until the LMI is feasible, then bisect towards the first failure.
        let (mut low, mut high) = (0.0, None);
        for fraction in SCALES {
            let theta = fraction * linear.theta0;
            tried += 1;
            match try_scale(theta, &mut reasons) {
                Some(found) => {
                    best = Some(found);
                    low = theta;
                    break;
                }
                None => high = Some(theta),
            }
        }
        if let (Some(_), Some(mut high)) = (&best, high) {
            for _ in 0..REFINE_STEPS {
                let middle = 0.5 * (low + high);
                tried += 1;
                match try_scale(middle, &mut reasons) {
                    Some(candidate) => {
                        low = middle;
                        if best.as_ref().is_none_or(|b| candidate.theta0 > b.theta0) {
                            best = Some(candidate);
                        }
                    }
                    None => high = middle,
                }
            }
        }
        let head = format!(
            "The implemented {} balance loop on the nominal nonlinear dynamics (the plant under the ZOH, the firmware's sample step in real arithmetic, ideal sensors, the yaw loop at rest): V(ξ⁺) ≤ ρ²·V(ξ) on E = {{ξᵀPξ ≤ 1}} with the accelerometer, law and plant-flow nonlinearities bounded by intervals on the box E lies in, every clamp idle on E",
            self.law.name()
        );
        match best {
            Some(candidate) => {
                let degrees = candidate.theta0.to_degrees();
                let drift = match candidate.drift {
                    Some((drift, limit)) => format!(
                        "; the loop has a line of equilibria: V is transverse to it, the position along it moves at most {drift:.3e} in all (within the box's {limit:.3e}), and the loop converges to rest on the line"
                    ),
                    None => String::new(),
                };
                let widths: Vec<String> = candidate
                    .half_widths
                    .iter()
                    .filter(|(_, w)| *w > 0.0)
                    .take(6)
                    .map(|(n, w)| format!("{n} ±{w:.3}"))
                    .collect();
                RegionResult {
                    certificate: Certificate {
                        name: name.into(),
                        holds: candidate.margin >= 0.0 && degrees > 0.0,
                        margin: candidate.margin,
                        detail: format!(
                            "{head}, ρ = {:.5}: E contains every initial pitch up to {degrees:.2}° (at rest, the filter initialized there, no torque held){drift}. The linearized loop alone gives {:.2}°; box {} ...; {tried} candidate box(es) tried. Assumes noise-free, unbiased, unquantized sensors and real arithmetic (the fixed-point error is the ultimate bound's)",
                            candidate.rho,
                            linear.theta0.to_degrees(),
                            widths.join(", "),
                        ),
                        value: Some(degrees),
                        theta0_deg: Some(degrees),
                        theta_bound_deg: None,
                        theta_measured_deg: None,
                        solver_status: "solved".into(),
                        rigorous: Rigorous::unproven(
                            "the region is not proven in interval arithmetic",
                        ),
                        relied_on: false,
                        reported_only: false,
                        proof: None,
                    },
                    data: Some(RegionData {
                        theta0: candidate.theta0,
                        p: candidate.p,
                        basis: candidate.basis,
                        line: candidate.line,
                        box_half_widths: candidate.half_widths,
                        multipliers: candidate.multipliers,
                        rho: candidate.rho,
                    }),
                }
            }
            None => failed(
                name,
                format!(
                    "{head}: no box was certified ({tried} tried; the linearized loop alone gives {:.2}°): {}",
                    linear.theta0.to_degrees(),
                    reasons.join("; ")
                ),
            ),
        }
    }

    /// The largest |coordinate| over E of a solved candidate (linear part only).
    fn extent(&self, candidate: &Candidate, coordinate: &Coordinate) -> f64 {
        let row = coordinate.row.columns(0, self.n).into_owned();
        let c = &row * &candidate.basis;
        let p_inverse = candidate
            .p
            .clone()
            .try_inverse()
            .unwrap_or_else(|| DMatrix::zeros(candidate.p.nrows(), candidate.p.ncols()));
        let along = (&c * p_inverse * c.transpose())[(0, 0)].max(0.0).sqrt();
        let line = candidate
            .line
            .as_ref()
            .map_or(0.0, |v| (&row * v)[(0, 0)].abs());
        along + line * candidate.drift.map_or(0.0, |(_, limit)| limit)
    }

    /// Solves the region LMI on the box `half`; `None` when infeasible, `Err` when the box
    /// itself is not admissible (a stage's checks fail). `linear_only` drops the nonlinear
    /// errors (the shape run).
    fn solve(
        &self,
        half: &[f64],
        scale: Option<f64>,
        linear_only: bool,
    ) -> Result<Option<Candidate>, String> {
        let (n, m) = (self.n, self.m);
        // Slopes, moved into the linear part (midpoints) and the residuals (radii).
        let (stage_slopes, flow_slopes) = if linear_only {
            (
                self.stages
                    .iter()
                    .map(|s| Slopes {
                        coefficients: vec![Interval::point(0.0); s.inputs.len()],
                        allowances: Vec::new(),
                    })
                    .collect(),
                vec![
                    Slopes {
                        coefficients: vec![Interval::point(0.0); self.flow.inputs.len()],
                        allowances: Vec::new(),
                    };
                    self.flow.errors.len()
                ],
            )
        } else {
            self.slopes(half)?
        };
        if std::env::var("REGION_DEBUG").is_ok() && !linear_only {
            let mut offset = 0;
            for (stage, slopes) in self.stages.iter().zip(&stage_slopes) {
                for (k, input) in stage.inputs.iter().enumerate() {
                    eprintln!(
                        "  {} / {}: half {:.3e} grad {:.3e} slope {:?}",
                        stage.what,
                        input.name,
                        half[offset + k],
                        stage.gradient[k],
                        slopes.coefficients[k]
                    );
                }
                offset += stage.inputs.len();
            }
            for (row, slopes) in flow_slopes.iter().enumerate() {
                for (k, input) in self.flow.inputs.iter().enumerate() {
                    eprintln!(
                        "  flow row {row} / {}: half {:.3e} a {:.3e} slope {:?}",
                        input.name,
                        half[offset + k],
                        self.flow.a_ext[(row, k)],
                        slopes.coefficients[k]
                    );
                }
            }
        }
        // Rows over [ξ; residuals]: substitute e_j = mid_j·z_j + res_j in stage order.
        let mut next = self.next.clone();
        let mut rows: Vec<DMatrix<f64>> = self.coordinates.iter().map(|c| c.row.clone()).collect();
        let mut stage_inputs: Vec<Vec<DMatrix<f64>>> = self
            .stages
            .iter()
            .map(|s| s.inputs.iter().map(|i| i.row.clone()).collect())
            .collect();
        let mut flow_inputs: Vec<DMatrix<f64>> =
            self.flow.inputs.iter().map(|i| i.row.clone()).collect();
        let mut residual_rows: Vec<Residual> = Vec::new();
        let substitute = |target: &mut DMatrix<f64>, column: usize, by: &DMatrix<f64>| {
            let weight = target[(0, n + column)];
            if weight != 0.0 {
                *target += by * weight;
                // The residual keeps the error's coefficient.
            }
        };
        for (index, stage) in self.stages.iter().enumerate() {
            let slopes = &stage_slopes[index];
            let inputs = stage_inputs[index].clone();
            let mut correction = DMatrix::zeros(1, n + m);
            for (k, row) in inputs.iter().enumerate() {
                correction += row * slopes.mid(k);
            }
            for i in 0..n {
                let mut row = next.rows(i, 1).into_owned();
                substitute(&mut row, stage.error, &correction);
                next.row_mut(i).copy_from(&row);
            }
            for row in rows.iter_mut() {
                substitute(row, stage.error, &correction);
            }
            for later in stage_inputs.iter_mut().skip(index + 1) {
                for row in later.iter_mut() {
                    substitute(row, stage.error, &correction);
                }
            }
            for row in flow_inputs.iter_mut() {
                substitute(row, stage.error, &correction);
            }
            let terms: Vec<(DMatrix<f64>, f64, f64)> = inputs
                .iter()
                .enumerate()
                .map(|(k, row)| {
                    (
                        row.clone(),
                        slopes.rad(k),
                        half_of(half, &self.coordinates, &stage.inputs[k].name, &stage.what),
                    )
                })
                .collect();
            residual_rows.push(Residual::new(stage.error, terms));
        }
        for (row_index, column) in self.flow.errors.iter().enumerate() {
            let slopes = &flow_slopes[row_index];
            let mut correction = DMatrix::zeros(1, n + m);
            for (k, row) in flow_inputs.iter().enumerate() {
                correction += row * slopes.mid(k);
            }
            for i in 0..n {
                let mut row = next.rows(i, 1).into_owned();
                substitute(&mut row, *column, &correction);
                next.row_mut(i).copy_from(&row);
            }
            for row in rows.iter_mut() {
                substitute(row, *column, &correction);
            }
            let terms: Vec<(DMatrix<f64>, f64, f64)> = flow_inputs
                .iter()
                .enumerate()
                .map(|(k, row)| {
                    (
                        row.clone(),
                        slopes.rad(k),
                        half_of(
                            half,
                            &self.coordinates,
                            &self.flow.inputs[k].name,
                            "plant flow",
                        ),
                    )
                })
                .collect();
            residual_rows.push(Residual::new(*column, terms));
        }
        let allowances: Vec<(String, f64)> = stage_slopes
            .iter()
            .flat_map(|s| s.allowances.iter().cloned())
            .collect();
        if allowances.iter().any(|(_, a)| !a.is_finite())
            || residual_rows.iter().any(|r| !r.bound.is_finite())
        {
            return Err("a nonlinear error is unbounded on the box".into());
        }
        self.lmi(
            &next,
            &rows,
            half,
            &residual_rows,
            &allowances,
            scale,
            linear_only,
        )
    }

    /// The LMI on given rows (over `[ξ; residuals]`); see the module doc. `scale` is the
    /// box's pitch scale (it sizes the room along a line of equilibria).
    fn lmi(
        &self,
        next: &DMatrix<f64>,
        rows: &[DMatrix<f64>],
        half: &[f64],
        residuals: &[Residual],
        allowances: &[(String, f64)],
        scale: Option<f64>,
        linear_only: bool,
    ) -> Result<Option<Candidate>, String> {
        let (n, m) = (self.n, self.m);
        // The map in difference coordinates: ξ̃⁺ = a·ξ̃ + g·res.
        let a_full = &self.s * next.columns(0, n) * &self.s_inverse;
        let g_full = &self.s * next.columns(n, m);
        // A coordinate whose next value is identically 0 (the held input minus the
        // commanded torque, with the wheel limits idle) and that starts at 0 stays 0: it is
        // left out.
        let xi0_full = &self.s * &self.initial;
        let keep: Vec<usize> = (0..n)
            .filter(|&i| {
                xi0_full[i] != 0.0
                    || a_full.row(i).iter().any(|v| *v != 0.0)
                    || g_full.row(i).iter().any(|v| *v != 0.0)
            })
            .collect();
        let n_k = keep.len();
        let embed = DMatrix::from_fn(n, n_k, |i, j| if keep[j] == i { 1.0 } else { 0.0 });
        let a = embed.transpose() * &a_full * &embed;
        let g = embed.transpose() * &g_full;
        let to_xi = &self.s_inverse * &embed;
        // Lines of equilibria: ξ̃ = U·η + β·v, η = Π·ξ̃, β = ℓ·ξ̃.
        let (basis, projector, line, along_row) = match transverse(&a)? {
            None => (
                DMatrix::<f64>::identity(n_k, n_k),
                DMatrix::<f64>::identity(n_k, n_k),
                None,
                None,
            ),
            Some((u, v, w)) => {
                let coupling = w.dot(&v);
                let oblique = DMatrix::<f64>::identity(n_k, n_k) - &v * w.transpose() / coupling;
                let projector = u.transpose() * oblique;
                (u, projector, Some(v), Some(w.transpose() / coupling))
            }
        };
        let n_t = basis.ncols();
        let rho_squared = 1.0
            - if line.is_some() {
                LINE_CONTRACTION
            } else {
                REGION_CONTRACTION
            };
        let reduced = &projector * &a * &basis;
        let g_reduced = &projector * &g;
        if let Some(v) = &line {
            let stray = (&projector * &a * v).norm();
            if stray > 1e-9 * (1.0 + a.norm()) {
                return Err(format!(
                    "the line of equilibria is not invariant under the recentred map (residual {stray:.3e})"
                ));
            }
        }
        // Scaling: balance the reduced map (an exact similarity by powers of two), then
        // scale each coordinate by the size a Lyapunov matrix of the map gives it, so that
        // P is near the identity and the LMI well conditioned.
        let radius = crate::linalg::spectral_radius(&reduced).map_err(|e| e.to_string())?;
        if std::env::var("REGION_DEBUG").is_ok() {
            eprintln!("   reduced map spectral radius {radius:.6}");
        }
        if radius >= rho_squared.sqrt() {
            // The box-averaged linear part already fails to contract.
            return Ok(None);
        }
        let (_, balance) = crate::linalg::balanced(&reduced);
        let balanced = DMatrix::from_fn(n_t, n_t, |i, j| reduced[(i, j)] * balance[j] / balance[i]);
        let stein = crate::linalg::lyap_discrete(
            &(balanced.transpose() / rho_squared.sqrt()),
            &DMatrix::identity(n_t, n_t),
        )
        .map_err(|e| format!("the reduced loop has no Lyapunov matrix: {e}"))?;
        let d = DVector::from_fn(n_t, |i, _| {
            let size = stein.x[(i, i)].max(f64::MIN_POSITIVE).sqrt();
            balance[i] / 2f64.powi(size.log2().round() as i32)
        });
        let reduced = DMatrix::from_fn(n_t, n_t, |i, j| reduced[(i, j)] * d[j] / d[i]);
        // Residual variables in units of their bounds; only those with a positive bound.
        let active: Vec<&Residual> = if linear_only {
            Vec::new()
        } else {
            residuals.iter().filter(|r| r.bound > 0.0).collect()
        };
        let k = active.len();
        let width = n_t + k;
        let mut map = DMatrix::zeros(n_t, width);
        map.columns_mut(0, n_t).copy_from(&reduced);
        for (jj, residual) in active.iter().enumerate() {
            for i in 0..n_t {
                map[(i, n_t + jj)] = g_reduced[(i, residual.column)] * residual.bound / d[i];
            }
        }
        // A row over [ξ; residuals] in these coordinates, and its coefficient on β.
        let reduce = |row: &DMatrix<f64>| -> (DMatrix<f64>, f64) {
            let xi = row.columns(0, n).into_owned() * &to_xi;
            let along = line.as_ref().map_or(0.0, |v| (&xi * v)[(0, 0)]);
            let c = &xi * &basis;
            let mut out = DMatrix::zeros(1, width);
            for j in 0..n_t {
                out[(0, j)] = c[(0, j)] * d[j];
            }
            for (jj, residual) in active.iter().enumerate() {
                out[(0, n_t + jj)] = row[(0, n + residual.column)] * residual.bound;
            }
            (out, along)
        };
        // res_j² ≤ Σ_k w_k·z_k², in units of the bound: w_k = rad_k/(half_k·bound).
        let mut forms = Vec::with_capacity(k);
        let mut form_terms: Vec<Vec<(DMatrix<f64>, f64)>> = Vec::with_capacity(k);
        for (jj, residual) in active.iter().enumerate() {
            let mut form = DMatrix::zeros(width, width);
            let mut terms = Vec::new();
            for (row, rad, half) in &residual.terms {
                if *rad == 0.0 || *half == 0.0 {
                    continue;
                }
                let (z, along) = reduce(row);
                if along.abs() > 1e-9 * (1.0 + z.norm()) {
                    return Err(format!(
                        "a nonlinear error depends on the position along the line of equilibria (coefficient {along:.3e}): the line is not an equilibrium set of the nonlinear loop"
                    ));
                }
                let weight = rad / (half * residual.bound);
                form += z.transpose() * &z * weight;
                terms.push((z, weight));
            }
            form[(n_t + jj, n_t + jj)] -= 1.0;
            forms.push(form);
            form_terms.push(terms);
        }
        // The initial direction (per radian of pitch) and its position along the line.
        let xi0 = embed.transpose() * &xi0_full;
        let zeta0 = &projector * &xi0;
        let zeta0 = DVector::from_fn(n_t, |i, _| zeta0[i] / d[i]);
        let beta0 = along_row.as_ref().map_or(0.0, |l| (l * &xi0)[(0, 0)]);
        // Room along the line: twice its initial value at the box's scale.
        let beta_max = 2.0 * beta0.abs() * scale.unwrap_or(0.0);

        // The size P takes is set by the box: (row/room)², at most this; the LMIs are made
        // strict relative to it.
        let mut scale_hint: f64 = 0.0;
        for (index, coordinate) in self.coordinates.iter().enumerate() {
            if let Some(limit) = coordinate.limit.filter(|l| l.is_finite() && *l > 0.0) {
                let (row, _) = reduce(&rows[index]);
                scale_hint = scale_hint.max(row.columns(0, n_t).norm() / limit);
            }
        }
        if !(scale_hint.is_finite() && scale_hint > 0.0) {
            return Err("the box gives the ellipsoid no scale".into());
        }
        let strictness = 1e-8 * scale_hint * scale_hint;
        let direction = &zeta0 / zeta0.norm();

        let mut problem = LmiProblem::new();
        let p = problem.add_symmetric("P", n_t);
        let multipliers: Vec<_> = (0..k)
            .map(|i| problem.add_scalar(&format!("s{i}")))
            .collect();
        let mut room = Vec::new();
        let built = (|| -> Result<(), crate::lmi::LmiError> {
            problem.require_psd(
                "P > 0",
                p.expr().sub(&AffineMatrix::constant(
                    DMatrix::identity(n_t, n_t) * strictness,
                ))?,
            )?;
            let lyapunov = AffineMatrix::block(vec![
                vec![p.expr().scale(rho_squared), AffineMatrix::zeros(n_t, k)],
                vec![AffineMatrix::zeros(k, n_t), AffineMatrix::zeros(k, k)],
            ])?;
            let mut decrease =
                lyapunov.sub(&p.expr().left_mul(&map.transpose())?.right_mul(&map)?)?;
            for (multiplier, form) in multipliers.iter().zip(&forms) {
                decrease = decrease.sub(&multiplier.times(form))?;
                problem.require_nonneg("multiplier", multiplier.expr())?;
            }
            problem.require_psd(
                "V decreases",
                decrease.sub(&AffineMatrix::constant(
                    DMatrix::identity(width, width) * strictness,
                ))?,
            )?;
            // The box: each coordinate's linear part on E, plus its residual and line parts,
            // within its half-width or limit.
            for (index, coordinate) in self.coordinates.iter().enumerate() {
                let allowed = match (coordinate.limit, coordinate.stage_input) {
                    (Some(limit), _) => limit,
                    (None, true) if !linear_only => half[index],
                    (None, _) => continue,
                };
                let (row, along) = reduce(&rows[index]);
                let residual: f64 = row.columns(n_t, k).iter().map(|x| x.abs()).sum();
                let allowance: f64 = allowances
                    .iter()
                    .filter(|(signal, _)| coordinate.signal.as_deref() == Some(signal.as_str()))
                    .map(|(_, a)| *a)
                    .sum();
                let left = allowed - residual - allowance - along.abs() * beta_max;
                let c = row.columns(0, n_t).into_owned();
                if c.norm() == 0.0 && left >= 0.0 {
                    continue;
                }
                room.push((c.clone(), left, coordinate.name.clone()));
                if left <= 0.0 {
                    continue;
                }
                let block = AffineMatrix::block(vec![
                    vec![
                        AffineMatrix::constant(DMatrix::from_element(1, 1, left * left)),
                        AffineMatrix::constant(c.clone()),
                    ],
                    vec![AffineMatrix::constant(c.transpose()), p.expr()],
                ])?;
                problem.require_psd(&coordinate.name, block)?;
            }
            problem.minimize(p.expr().dot(&(&direction * direction.transpose()))?)
        })();
        if let Err(error) = built {
            return Err(format!("cannot build the region LMI: {error}"));
        }
        if let Some((_, _, name)) = room.iter().find(|(_, left, _)| *left <= 0.0) {
            return Err(format!(
                "the nonlinear errors alone fill the room of {name}"
            ));
        }
        let solution = problem
            .solve(&self.solver)
            .map_err(|error| format!("solver setup failed: {error}"))?;
        if std::env::var("REGION_DEBUG").is_ok() {
            eprintln!("scales d {:?}", d.as_slice());
            eprintln!(
                "stein diag {:?}",
                (0..n_t).map(|i| stein.x[(i, i)]).collect::<Vec<_>>()
            );
            for (c, left, name) in &room {
                eprintln!(
                    "  room {name}: |c|/left {:.3e} left {left:.3e} c {:?}",
                    c.norm() / left,
                    c.iter().map(|x| format!("{x:.2e}")).collect::<Vec<_>>()
                );
            }
            eprintln!("zeta0 {:?}", zeta0.as_slice());
            eprintln!(
                "region lmi: n_t {n_t} k {k} boxes {} status {} iters {} time {:.3}",
                room.len(),
                solution.status,
                solution.iterations,
                solution.solve_time
            );
        }
        if !solution.status.is_solved() {
            return Ok(None);
        }
        let p_value = solution.value_of_symmetric(&p);
        let p_value = (&p_value + p_value.transpose()) * 0.5;
        let multiplier_values: Vec<f64> = multipliers
            .iter()
            .map(|v| solution.value_of_scalar(v))
            .collect();
        // Re-verify from eigenvalues of the rebuilt matrices, without the solver.
        if multiplier_values.iter().any(|s| *s < 0.0) || min_eigenvalue(&p_value) <= 0.0 {
            return Ok(None);
        }
        let mut decrease = DMatrix::zeros(width, width);
        decrease
            .view_mut((0, 0), (n_t, n_t))
            .copy_from(&(&p_value * rho_squared));
        decrease -= map.transpose() * &p_value * &map;
        for (s, form) in multiplier_values.iter().zip(&forms) {
            decrease -= form * *s;
        }
        let p_max = max_eigenvalue(&p_value);
        let decrease_margin = min_eigenvalue(&decrease) / p_max;
        let Some(p_inverse) = p_value.clone().try_inverse() else {
            return Ok(None);
        };
        let reach = |c: &DMatrix<f64>| (c * &p_inverse * c.transpose())[(0, 0)].max(0.0).sqrt();
        let box_margin = room
            .iter()
            .map(|(c, left, _)| (left - reach(c)) / left)
            .fold(f64::INFINITY, f64::min);
        let extent = (zeta0.transpose() * &p_value * &zeta0)[(0, 0)];
        let margin = decrease_margin.min(box_margin);
        if std::env::var("REGION_DEBUG").is_ok() {
            eprintln!(
                "   margins decrease {decrease_margin:.3e} box {box_margin:.3e} extent {extent:.3e}"
            );
        }
        if margin < 0.0 || !(extent > 0.0) {
            return Ok(None);
        }
        let theta0 = 1.0 / extent.sqrt();
        // Along a line of equilibria: β moves by at most λ·√V per sample, so by λ/(1 − ρ)
        // in all from V ≤ 1; it must stay within the room the box was given.
        let rho = rho_squared.sqrt();
        let drift = match &along_row {
            None => None,
            Some(l) => {
                let leak = l * (&a - DMatrix::<f64>::identity(n_k, n_k)) * &basis;
                let leak = DMatrix::from_fn(1, n_t, |_, j| leak[(0, j)] * d[j]);
                let leak_r = l * &g;
                // |res_j| ≤ γ_j·√V, in order (a residual's inputs use earlier ones only).
                let mut gammas: Vec<f64> = Vec::with_capacity(k);
                for terms in &form_terms {
                    let mut gamma = 0.0;
                    for (z, weight) in terms {
                        let linear_part = reach(&z.columns(0, n_t).into_owned());
                        let earlier: f64 = gammas
                            .iter()
                            .enumerate()
                            .map(|(i, gm)| z[(0, n_t + i)].abs() * gm)
                            .sum();
                        gamma += weight.sqrt() * (linear_part + earlier);
                    }
                    gammas.push(gamma);
                }
                let lambda = reach(&leak)
                    + active
                        .iter()
                        .zip(&gammas)
                        .map(|(r, gm)| (leak_r[(0, r.column)] * r.bound).abs() * gm)
                        .sum::<f64>();
                let total = lambda / (1.0 - rho);
                if beta0.abs() * theta0 + total > beta_max {
                    return Ok(None);
                }
                Some((total, beta_max))
            }
        };
        let basis_xi = &to_xi * &basis * DMatrix::from_diagonal(&d);
        Ok(Some(Candidate {
            theta0,
            p: p_value,
            basis: basis_xi,
            line: line.map(|v| &to_xi * v),
            multipliers: multiplier_values,
            margin,
            rho,
            drift,
            half_widths: self
                .coordinates
                .iter()
                .enumerate()
                .filter(|(_, c)| c.stage_input)
                .map(|(i, c)| (c.name.clone(), half[i]))
                .collect(),
            residual_bounds: residuals.iter().map(|r| r.bound).collect(),
        }))
    }
}

fn half_of(half: &[f64], coordinates: &[Coordinate], input: &str, stage: &str) -> f64 {
    let name = format!("{stage}: {input}");
    coordinates
        .iter()
        .zip(half)
        .find(|(c, _)| c.name == name)
        .map_or(0.0, |(_, h)| *h)
}

fn min_eigenvalue(m: &DMatrix<f64>) -> f64 {
    SymmetricEigen::new((m + m.transpose()) * 0.5)
        .eigenvalues
        .iter()
        .copied()
        .fold(f64::INFINITY, f64::min)
}

fn max_eigenvalue(m: &DMatrix<f64>) -> f64 {
    SymmetricEigen::new((m + m.transpose()) * 0.5)
        .eigenvalues
        .iter()
        .copied()
        .fold(f64::NEG_INFINITY, f64::max)
}

/// The line of equilibria of a loop map, if any: an orthonormal basis U of the subspace
/// transverse to it (wᵀξ = 0), the line v and the conserved direction w.
#[allow(clippy::type_complexity)]
fn transverse(
    a: &DMatrix<f64>,
) -> Result<Option<(DMatrix<f64>, DVector<f64>, DVector<f64>)>, String> {
    let n = a.nrows();
    let at_one = crate::linalg::eigenvalues(a)
        .map_err(|e| e.to_string())?
        .iter()
        .filter(|z| (*z - nalgebra::Complex::new(1.0, 0.0)).norm() <= EIGENVALUE_AT_ONE * 1e3)
        .count();
    match at_one {
        0 => return Ok(None),
        1 => {}
        more => {
            return Err(format!(
                "{more} eigenvalues at 1: only a single line of equilibria is handled"
            ));
        }
    }
    let shifted = a - DMatrix::<f64>::identity(n, n);
    let null = |m: &DMatrix<f64>| -> DVector<f64> {
        let eigen = SymmetricEigen::new(m.transpose() * m);
        let index = (0..n)
            .min_by(|&i, &j| eigen.eigenvalues[i].total_cmp(&eigen.eigenvalues[j]))
            .unwrap_or(0);
        eigen.eigenvectors.column(index).into_owned()
    };
    let v = null(&shifted);
    let w = null(&shifted.transpose());
    let scale = a.norm().max(1.0);
    if (&shifted * &v).norm() > 1e-8 * scale || (shifted.transpose() * &w).norm() > 1e-8 * scale {
        return Err("the eigenvalue at 1 has no clean eigenvectors (a Jordan block)".into());
    }
    if (w.dot(&v)).abs() < 1e-9 {
        return Err("the line of equilibria is orthogonal to its conserved quantity".into());
    }
    let projector = DMatrix::<f64>::identity(n, n) - &w * w.transpose() / w.dot(&w);
    let eigen = SymmetricEigen::new(projector);
    let columns: Vec<DVector<f64>> = (0..n)
        .filter(|&i| eigen.eigenvalues[i] > 0.5)
        .map(|i| eigen.eigenvectors.column(i).into_owned())
        .collect();
    Ok(Some((DMatrix::from_columns(&columns), v, w)))
}

// ---- the stages ------------------------------------------------------------------------

/// The accelerometer angle's error `φ = θ_acc − θ` over θ, θ̇, the held torque T, the
/// prediction error ε⁻ = θ⁻ − θ, the rate error ε_r = (ω − b̂) − θ̇ and the held-input error
/// ε_u = C_prev − T. The firmware's `atan2(a_x + ẍ̂·cosθ⁻, a_z − ẍ̂·sinθ⁻)` with the sensor
/// at the axle is, rotated by −θ, exactly `θ + atan2(Y, X)` with `Y = ẍ̂·cos ε⁻ − ẍ` and
/// `X = g − ẍ̂·sin ε⁻` (while X > 0 and the a_z floor is idle, both checked on the box):
/// with every ε zero the compensation is exact and φ = 0.
fn accelerometer_stage(
    spec: &Spec,
    program: &LoopProgram,
    signal: &dyn Fn(&str) -> Result<DMatrix<f64>, String>,
    state: &dyn Fn(&str) -> Result<DMatrix<f64>, String>,
) -> Result<Stage, String> {
    let nominal = |name: &str| spec.parameter(name);
    let x_dot = spec
        .state_index("x_dot")
        .ok_or("the spec has no `x_dot` state")?;
    let base = spec
        .expand(&spec.states[x_dot].derivative)
        .substitute(&|name: &str| nominal(name).map(Expr::Num));
    let stray: Vec<String> = base
        .free_variables()
        .into_iter()
        .filter(|v| !matches!(v.as_str(), "theta" | "theta_dot" | "C"))
        .collect();
    if !stray.is_empty() {
        return Err(format!(
            "the base acceleration depends on {} besides theta, theta_dot and C",
            stray.join(", ")
        ));
    }
    let gravity = nominal("g").unwrap_or(9.80665);
    let inputs = vec![
        ("theta".to_string(), state("theta")?),
        ("theta_dot".to_string(), state("theta_dot")?),
        ("T".to_string(), state("@torque_prev")?),
        (
            "eps_pred".to_string(),
            signal("@theta_pred")? - state("theta")?,
        ),
        (
            "eps_rate".to_string(),
            signal("@rate")? - state("theta_dot")?,
        ),
        (
            "eps_u".to_string(),
            state("@u_prev.C")? - state("@torque_prev")?,
        ),
    ];
    let names = ["theta", "theta_dot", "C"];
    let mut outputs = vec![base.clone()];
    for name in names {
        outputs.push(
            base.derivative(name)
                .map_err(|e| format!("accelerometer: d x_ddot/d{name}: {e}"))?,
        );
    }
    let zero = |_: &str| Some(0.0);
    let at_zero: Vec<f64> = outputs
        .iter()
        .map(|e| e.eval(&zero).map_err(|e| e.to_string()))
        .collect::<Result<_, _>>()?;
    let references: Vec<&Expr> = outputs.iter().collect();
    let tape = Compiled::compile(&references, &names)?;
    let slope = [at_zero[1], at_zero[2], at_zero[3]];
    let stage = Stage {
        what: "accelerometer angle".into(),
        error: 0,
        inputs: inputs
            .into_iter()
            .map(|(name, row)| StageInput { name, row })
            .collect(),
        gradient: vec![
            0.0,
            0.0,
            0.0,
            slope[0] / gravity,
            slope[1] / gravity,
            -slope[2] / gravity,
        ],
        model: StageModel::Accelerometer {
            tape,
            gradient: slope,
            gravity,
            floor: super::FirmwareLimits::of(spec).accel_z_floor,
            full_scale: spec.sensors.accelerometer.full_scale,
        },
    };
    // The program's linearization of the angle must be θ plus the stage's.
    let mut expected = state("theta")?;
    for (input, slope) in stage.inputs.iter().zip(&stage.gradient) {
        expected += &input.row * *slope;
    }
    let mut actual = signal("@theta_acc")?;
    // The row carries the stage's own error column; the rest must agree.
    actual[(0, program.n())] -= 1.0;
    if (&actual - &expected).norm() > 1e-9 * (1.0 + expected.norm()) {
        return Err(format!(
            "the accelerometer stage does not reproduce the firmware's linearized angle (difference {:.3e})",
            (&actual - &expected).norm()
        ));
    }
    Ok(stage)
}

/// The law's torque before its clamp, over the signals it reads: the loop states it reads
/// first (the integrator: it moves along a line of equilibria, where the law is linear
/// in it), then the estimates.
fn law_stage(
    program: &LoopProgram,
    linear: &LinearStep,
    signal: &dyn Fn(&str) -> Result<DMatrix<f64>, String>,
    state: &dyn Fn(&str) -> Result<DMatrix<f64>, String>,
) -> Result<Stage, String> {
    let torque = program
        .signals
        .iter()
        .find(|s| s.name == "@pitch_torque")
        .ok_or("the loop has no pitch torque")?;
    let error = linear
        .errors
        .iter()
        .position(|e| e == "@pitch_torque")
        .ok_or("no error column for the pitch torque")?;
    let mut names: Vec<String> = torque.expr.free_variables().into_iter().collect();
    names.sort_by_key(|name| program.state_index(name).is_none());
    let mut inputs = Vec::new();
    for name in names {
        let row = if program.state_index(&name).is_some() {
            state(&name)?
        } else {
            signal(&name)?
        };
        inputs.push((name, row));
    }
    Stage::generic("law", error, inputs, &torque.expr)
}

impl Stage {
    fn generic(
        what: &str,
        error: usize,
        inputs: Vec<(String, DMatrix<f64>)>,
        function: &Expr,
    ) -> Result<Stage, String> {
        let names: Vec<&str> = inputs.iter().map(|(n, _)| n.as_str()).collect();
        let mut derivatives = Vec::new();
        let mut gradient = Vec::new();
        let zero = |_: &str| Some(0.0);
        for name in &names {
            let derivative = function
                .derivative(name)
                .map_err(|e| format!("{what}: d/d{name}: {e}"))?;
            gradient.push(
                derivative
                    .eval(&zero)
                    .map_err(|e| format!("{what}: d/d{name} at upright: {e}"))?,
            );
            derivatives.push(derivative);
        }
        let value = function
            .eval(&zero)
            .map_err(|e| format!("{what} at upright: {e}"))?;
        if value.abs() > 1e-12 {
            return Err(format!("{what} is {value} at upright, not 0"));
        }
        let references: Vec<&Expr> = std::iter::once(function).chain(&derivatives).collect();
        let tape = Compiled::compile(&references, &names)?;
        Ok(Stage {
            what: what.into(),
            error,
            inputs: inputs
                .into_iter()
                .map(|(name, row)| StageInput { name, row })
                .collect(),
            gradient,
            model: StageModel::Generic { derivatives, tape },
        })
    }

    /// Slopes on the box `half`: `φ(z) − ∇φ(0)·z = Σ_k c_k·z_k` with each c_k in an interval.
    fn slopes(&self, half: &[f64]) -> Result<Slopes, String> {
        match &self.model {
            StageModel::Generic { derivatives, tape } => {
                self.generic_slopes(derivatives, tape, half)
            }
            StageModel::Accelerometer {
                tape,
                gradient,
                gravity,
                floor,
                full_scale,
            } => accelerometer_slopes(tape, *gradient, *gravity, *floor, *full_scale, half),
        }
    }

    /// The sequential mean-value form: c_k is the slope in z_k over (z_1..z_{k−1} on the
    /// box, z_k on its segment, the rest at 0). The first input's is its secant `φ(z_1)/z_1`
    /// on each cell away from 0 (tighter than the derivative's range), the others the
    /// derivative's range; a derivative that the zero inputs make constant is exact.
    fn generic_slopes(
        &self,
        derivatives: &[Expr],
        tape: &Compiled,
        half: &[f64],
    ) -> Result<Slopes, String> {
        let p = self.inputs.len();
        let mut coefficients = Vec::with_capacity(p);
        let mut scratch = tape.interval_scratch();
        for k in 0..p {
            let later: Vec<&str> = self.inputs[k + 1..]
                .iter()
                .map(|i| i.name.as_str())
                .collect();
            let restricted = derivatives[k]
                .substitute(&|name: &str| later.contains(&name).then_some(Expr::Num(0.0)))
                .simplify();
            if restricted.free_variables().is_empty()
                && let Ok(value) = restricted.eval(&|_| None)
                && value == self.gradient[k]
            {
                coefficients.push(Interval::point(0.0));
                continue;
            }
            let domains: Vec<Vec<Interval>> = (0..p)
                .map(|i| {
                    if i > k || half[i] == 0.0 {
                        vec![Interval::point(0.0)]
                    } else {
                        let cells = CELLS.get(i).copied().unwrap_or(1);
                        Interval::symmetric(half[i]).split(cells)
                    }
                })
                .collect();
            let mut hull: Option<Interval> = None;
            let mut point = vec![Interval::point(0.0); p];
            let mut failure = None;
            for_each_cell(&domains, &mut point, &mut |cell| {
                if failure.is_some() {
                    return;
                }
                if let Err(error) = tape.eval_interval(cell, &mut scratch) {
                    failure = Some(error.to_string());
                    return;
                }
                let secant = (k == 0 && !cell[0].contains(0.0))
                    .then(|| tape.output(0, &scratch).div(cell[0]).ok())
                    .flatten();
                let value = secant.unwrap_or_else(|| tape.output(k + 1, &scratch));
                hull = Some(hull.map_or(value, |h| h.hull(value)));
            });
            if let Some(error) = failure {
                return Err(format!(
                    "{}: slope in {}: {error}",
                    self.what, self.inputs[k].name
                ));
            }
            let slope = hull.unwrap_or(Interval::point(0.0)) - Interval::point(self.gradient[k]);
            if !slope.is_finite() {
                return Err(format!(
                    "{}: the slope in {} is unbounded",
                    self.what, self.inputs[k].name
                ));
            }
            coefficients.push(slope);
        }
        Ok(Slopes {
            coefficients,
            allowances: Vec::new(),
        })
    }
}

/// The accelerometer stage's slopes (see [`StageModel::Accelerometer`]): with
/// `φ − lin = [atan q − q] + [Y/X − Y/g] + [Y − δ]/g + [δ − g·lin]/g`, q = Y/X, every bracket
/// is bounded by a multiple of |ε⁻|, |ε_r|, |ε_u|, the last through the ranges of F's
/// partial derivatives on the box. The firmware's clamps on the way (the ADC ranges, the
/// a_z floor) and the rotated form's X > 0 are checked on the same box.
fn accelerometer_slopes(
    tape: &Compiled,
    gradient: [f64; 3],
    gravity: f64,
    floor: f64,
    full_scale: f64,
    half: &[f64],
) -> Result<Slopes, String> {
    let [h_theta, h_rate, h_torque, h_pred, h_error_rate, h_u] =
        [half[0], half[1], half[2], half[3], half[4], half[5]];
    // Ranges of F and its partials where F or F̂ is evaluated (the hull of both boxes).
    let boxes = [
        Interval::symmetric(h_theta + h_pred),
        Interval::symmetric(h_rate + h_error_rate),
        Interval::symmetric(h_torque + h_u),
    ];
    let domains: Vec<Vec<Interval>> = boxes
        .iter()
        .zip([16usize, 4, 8])
        .map(|(b, cells)| {
            if b.width() == 0.0 {
                vec![*b]
            } else {
                b.split(cells)
            }
        })
        .collect();
    let mut ranges: Option<[Interval; 4]> = None;
    let mut scratch = tape.interval_scratch();
    let mut failure = None;
    let mut point = vec![Interval::point(0.0); 3];
    for_each_cell(&domains, &mut point, &mut |cell| {
        if failure.is_some() {
            return;
        }
        if let Err(error) = tape.eval_interval(cell, &mut scratch) {
            failure = Some(error.to_string());
            return;
        }
        let values = [0, 1, 2, 3].map(|i| tape.output(i, &scratch));
        ranges = Some(match ranges {
            None => values,
            Some(r) => [0, 1, 2, 3].map(|i| r[i].hull(values[i])),
        });
    });
    if let Some(error) = failure {
        return Err(format!("accelerometer angle: {error}"));
    }
    let Some([f, f_theta, f_rate, f_torque]) = ranges else {
        return Err("accelerometer angle: empty box".into());
    };
    if !(f.is_finite() && f_theta.is_finite() && f_rate.is_finite() && f_torque.is_finite()) {
        return Err("accelerometer angle: the base acceleration is unbounded on the box".into());
    }
    let f_max = f.mag();
    let x_min = gravity - f_max * h_pred.sin();
    if x_min <= 0.0 {
        return Err("accelerometer angle: the rotated form's X may reach 0".into());
    }
    // |Y| ≤ Σ|F_k|·|ε_k| + F_max·ε⁻²/2 on the box.
    let partial_max = [f_theta.mag(), f_rate.mag(), f_torque.mag()];
    let y_max = partial_max[0] * h_pred
        + partial_max[1] * h_error_rate
        + partial_max[2] * h_u
        + f_max * h_pred * h_pred / 2.0;
    let q_max = y_max / x_min;
    if q_max >= 1.0 {
        return Err(
            "accelerometer angle: the compensated angle error is not small on the box".into(),
        );
    }
    // The checks, on the same box: the a_z floor (a_z' = X·cosθ − Y·sinθ) and |θ| < π/2.
    // The raw readings' ADC ranges are coordinates of the box; their nonlinear parts are
    // bounded here: a_x − (gθ − F_lin) and a_z − g, with F − F_lin by the mean value of F.
    if h_theta >= 1.5 {
        return Err("accelerometer angle: |θ| may reach π/2".into());
    }
    let _ = full_scale;
    let widths = [h_theta, h_rate, h_torque + h_u];
    let partial_deviation = [
        (f_theta - Interval::point(gradient[0])).mag(),
        (f_rate - Interval::point(gradient[1])).mag(),
        (f_torque - Interval::point(gradient[2])).mag(),
    ];
    let f_nonlinear: f64 = (0..3).map(|k| partial_deviation[k] * widths[k]).sum();
    let f_linear: f64 = (0..3).map(|k| gradient[k].abs() * widths[k]).sum();
    let accel_x =
        gravity * h_theta.powi(3) / 6.0 + f_nonlinear + f_linear * h_theta * h_theta / 2.0;
    let accel_z = gravity * h_theta * h_theta / 2.0 + f_max * h_theta.sin();
    let compensated_z = x_min * h_theta.cos() - y_max * h_theta.sin();
    if compensated_z < floor {
        return Err(format!(
            "accelerometer angle: the a_z floor {floor} may be reached ({compensated_z:.3})"
        ));
    }
    // |atan q − q| + |Y/X − Y/g| ≤ κ·|Y|, κ = q_max²/(3·X_min) + F_max·sin ε⁻/(g·X_min).
    let kappa = q_max * q_max / (3.0 * x_min) + f_max * h_pred.sin() / (gravity * x_min);
    let quadratic = f_max * h_pred / 2.0;
    let spread = |k: usize| {
        kappa * partial_max[k]
            + if k == 0 {
                (kappa + 1.0 / gravity) * quadratic
            } else {
                0.0
            }
    };
    let pred = (f_theta - Interval::point(gradient[0])) * Interval::point(1.0 / gravity)
        + Interval::symmetric(spread(0));
    let rate = (f_rate - Interval::point(gradient[1])) * Interval::point(1.0 / gravity)
        + Interval::symmetric(spread(1));
    let held = (f_torque - Interval::point(gradient[2])) * Interval::point(-1.0 / gravity)
        + Interval::symmetric(spread(2));
    Ok(Slopes {
        coefficients: vec![
            Interval::point(0.0),
            Interval::point(0.0),
            Interval::point(0.0),
            pred,
            rate,
            held,
        ],
        allowances: vec![("@accel_x".into(), accel_x), ("@accel_z".into(), accel_z)],
    })
}

/// Calls `f` on every cell of the product of `domains`.
fn for_each_cell(
    domains: &[Vec<Interval>],
    point: &mut Vec<Interval>,
    f: &mut dyn FnMut(&[Interval]),
) {
    fn recurse(
        domains: &[Vec<Interval>],
        depth: usize,
        point: &mut Vec<Interval>,
        f: &mut dyn FnMut(&[Interval]),
    ) {
        if depth == domains.len() {
            f(point);
            return;
        }
        for cell in &domains[depth] {
            point[depth] = *cell;
            recurse(domains, depth + 1, point, f);
        }
    }
    recurse(domains, 0, point, f);
}

fn flow_stage(
    program: &LoopProgram,
    linear: &LinearStep,
    flat: &dyn Fn(&DMatrix<f64>) -> DMatrix<f64>,
    n: usize,
    m: usize,
) -> Result<Flow, String> {
    let plant = &program.plant;
    let states = &plant.state_names;
    let names: Vec<&str> = states
        .iter()
        .chain(&plant.input_names)
        .map(String::as_str)
        .collect();
    let mut inputs = Vec::new();
    for (index, name) in states.iter().enumerate() {
        inputs.push(StageInput {
            name: name.clone(),
            row: unit_row(n + m, index),
        });
    }
    for (name, row) in plant.input_names.iter().zip(&linear.input_rows) {
        inputs.push(StageInput {
            name: name.clone(),
            row: flat(row),
        });
    }
    let mut jacobian = Vec::new();
    for f in &plant.dynamics {
        for name in &names {
            jacobian.push(
                f.derivative(name)
                    .map_err(|e| format!("plant flow: d/d{name}: {e}"))?,
            );
        }
    }
    let field_refs: Vec<&Expr> = plant.dynamics.iter().collect();
    let jacobian_refs: Vec<&Expr> = jacobian.iter().collect();
    let width = names.len();
    let zero = |_: &str| Some(0.0);
    let mut a_ext = DMatrix::zeros(width, width);
    for (i, _) in plant.dynamics.iter().enumerate() {
        for j in 0..width {
            a_ext[(i, j)] = jacobian[i * width + j]
                .eval(&zero)
                .map_err(|e| format!("plant flow at upright: {e}"))?;
        }
    }
    let errors = states
        .iter()
        .map(|s| {
            linear
                .errors
                .iter()
                .position(|e| *e == format!("flow.{s}"))
                .ok_or_else(|| format!("no flow error for `{s}`"))
        })
        .collect::<Result<Vec<_>, String>>()?;
    Ok(Flow {
        errors,
        inputs,
        field: Compiled::compile(&field_refs, &names)?,
        jacobian: Compiled::compile(&jacobian_refs, &names)?,
        a_ext,
        n_states: states.len(),
        ts: plant.ts,
    })
}

impl Flow {
    /// Slopes of every plant state's next value minus its ZOH linearization, on the box
    /// `half` of (s, u), sequentially by column.
    fn slopes(&self, half: &[f64]) -> Result<Vec<Slopes>, String> {
        let width = self.inputs.len();
        let n_s = self.n_states;
        let mut columns: Vec<Vec<Interval>> = Vec::with_capacity(width);
        let abs_a = self.a_ext.map(f64::abs);
        let exp_abs_a = crate::linalg::expm(&(&abs_a * self.ts)).map_err(|e| e.to_string())?;
        let identity = DMatrix::<f64>::identity(width, width);
        for k in 0..width {
            // Initial box: inputs up to k on the box, the rest at 0; inputs held constant.
            let start: Vec<Interval> = (0..width)
                .map(|i| {
                    if i <= k {
                        Interval::symmetric(half[i])
                    } else {
                        Interval::point(0.0)
                    }
                })
                .collect();
            if half[k] == 0.0 {
                columns.push(vec![Interval::point(0.0); n_s]);
                continue;
            }
            let enclosure = self.enclosure(&start)?;
            // The Jacobian's deviation from upright on the enclosure, cell by cell.
            let domains: Vec<Vec<Interval>> = (0..width)
                .map(|i| {
                    let cells = CELLS.get(i).copied().unwrap_or(1);
                    if enclosure[i].width() == 0.0 {
                        vec![enclosure[i]]
                    } else {
                        enclosure[i].split(cells)
                    }
                })
                .collect();
            let mut deviation: Vec<Interval> = vec![Interval::point(0.0); n_s * width];
            let mut first = true;
            let mut scratch = self.jacobian.interval_scratch();
            let mut failure = None;
            let mut point = vec![Interval::point(0.0); width];
            for_each_cell(&domains, &mut point, &mut |cell| {
                if failure.is_some() {
                    return;
                }
                if let Err(error) = self.jacobian.eval_interval(cell, &mut scratch) {
                    failure = Some(error.to_string());
                    return;
                }
                for (index, slot) in deviation.iter_mut().enumerate() {
                    let value = self.jacobian.output(index, &scratch);
                    *slot = if first { value } else { slot.hull(value) };
                }
                first = false;
            });
            if let Some(error) = failure {
                return Err(format!("plant flow: {error}"));
            }
            // The first column starts from upright, so its slope is the secant of the
            // field's remainder ρ = f − A·z in that input (the others at 0), not the range
            // of its derivative.
            let secant: Option<Vec<Interval>> = if k == 0 {
                let cells = enclosure[0].split(CELLS[0] * 2);
                let mut hull: Option<Vec<Interval>> = None;
                let mut field_scratch = self.field.interval_scratch();
                for cell in cells {
                    let mut at = vec![Interval::point(0.0); width];
                    at[0] = cell;
                    // On a cell touching 0 the secant is a derivative on that cell.
                    let values: Vec<Interval> = if cell.contains(0.0) {
                        self.jacobian
                            .eval_interval(&at, &mut scratch)
                            .map_err(|e| format!("plant flow: {e}"))?;
                        (0..n_s)
                            .map(|i| self.jacobian.output(i * width, &scratch))
                            .collect()
                    } else {
                        self.field
                            .eval_interval(&at, &mut field_scratch)
                            .map_err(|e| format!("plant flow: {e}"))?;
                        (0..n_s)
                            .map(|i| {
                                self.field
                                    .output(i, &field_scratch)
                                    .div(cell)
                                    .unwrap_or(Interval::ENTIRE)
                            })
                            .collect()
                    };
                    hull = Some(match hull {
                        None => values,
                        Some(h) => h.iter().zip(&values).map(|(a, b)| a.hull(*b)).collect(),
                    });
                }
                hull
            } else {
                None
            };
            let mut delta = DMatrix::zeros(width, width);
            let mut lower = DMatrix::zeros(width, width);
            let mut upper = DMatrix::zeros(width, width);
            for i in 0..n_s {
                for j in 0..width {
                    let range = match (&secant, j) {
                        (Some(secant), 0) => secant[i],
                        _ => deviation[i * width + j],
                    };
                    let d = range - Interval::point(self.a_ext[(i, j)]);
                    if !d.is_finite() {
                        return Err("plant flow: the Jacobian is unbounded on the box".into());
                    }
                    lower[(i, j)] = d.lo;
                    upper[(i, j)] = d.hi;
                    delta[(i, j)] = d.lo.abs().max(d.hi.abs());
                }
            }
            // Grönwall: J(Ts) − e^{A·Ts} = ∫ e^{A(Ts−τ)}·ΔA(τ)·J(τ) dτ, within
            // Ts·[ΔA] ± Ts·[(e^{|A|Ts} − I)|ΔA|e^{M·Ts} + |ΔA|(e^{M·Ts} − I)], M = |A| + |ΔA|.
            let exp_m =
                crate::linalg::expm(&((&abs_a + &delta) * self.ts)).map_err(|e| e.to_string())?;
            let second = ((&exp_abs_a - &identity) * &delta * &exp_m
                + &delta * (&exp_m - &identity))
                * self.ts;
            if std::env::var("REGION_DEBUG").is_ok() && k == 0 {
                eprintln!(
                    "   flow col 0: enclosure {:?}",
                    enclosure
                        .iter()
                        .map(|e| format!("{:.3e}", e.mag()))
                        .collect::<Vec<_>>()
                );
                eprintln!("   flow col 0: secant {:?}", secant);
                eprintln!(
                    "   flow col 0: lower {:?} upper {:?}",
                    lower.column(0).as_slice(),
                    upper.column(0).as_slice()
                );
                eprintln!("   flow col 0: second {:?}", second.column(0).as_slice());
            }
            let column: Vec<Interval> = (0..n_s)
                .map(|i| {
                    let spread = second[(i, k)] * (1.0 + 1e-9) + f64::MIN_POSITIVE;
                    Interval {
                        lo: lower[(i, k)] * self.ts - spread,
                        hi: upper[(i, k)] * self.ts + spread,
                    }
                })
                .collect();
            columns.push(column);
        }
        // Columns whose variable nothing depends on are exact: the flow moves it alone.
        Ok((0..n_s)
            .map(|i| Slopes {
                allowances: Vec::new(),
                coefficients: (0..width)
                    .map(|k| {
                        if self.a_ext.column(k).iter().all(|v| *v == 0.0) && self.untouched(k) {
                            Interval::point(0.0)
                        } else {
                            columns[k][i]
                        }
                    })
                    .collect(),
            })
            .collect())
    }

    /// Whether no dynamics depend on variable `k` anywhere (its Jacobian column is 0).
    fn untouched(&self, k: usize) -> bool {
        let width = self.inputs.len();
        let mut scratch = self.jacobian.interval_scratch();
        let entire = vec![Interval::symmetric(1e3); width];
        if self.jacobian.eval_interval(&entire, &mut scratch).is_err() {
            return false;
        }
        (0..self.n_states).all(|i| {
            let v = self.jacobian.output(i * width + k, &scratch);
            v.lo == 0.0 && v.hi == 0.0
        })
    }

    /// A box holding every trajectory over one sample from `start` (inputs held): the
    /// smallest S with `start + [0, Ts]·f(S) ⊆ S` found by iteration.
    fn enclosure(&self, start: &[Interval]) -> Result<Vec<Interval>, String> {
        let width = self.inputs.len();
        let n_s = self.n_states;
        let mut candidate: Vec<Interval> = start
            .iter()
            .map(|x| *x + Interval::symmetric(1e-6 + 0.1 * x.mag()))
            .collect();
        let span = Interval {
            lo: 0.0,
            hi: self.ts,
        };
        let mut scratch = self.field.interval_scratch();
        for _ in 0..30 {
            self.field
                .eval_interval(&candidate, &mut scratch)
                .map_err(|e| format!("plant flow enclosure: {e}"))?;
            let mut image = start.to_vec();
            for i in 0..n_s {
                image[i] = start[i] + span * self.field.output(i, &scratch);
            }
            if (0..width).all(|i| candidate[i].contains_interval(image[i])) {
                return Ok(candidate);
            }
            // The next candidate is the image, inflated (the Picard iteration on boxes).
            for i in 0..n_s {
                candidate[i] = image[i] + Interval::symmetric(0.05 * image[i].mag() + 1e-9);
            }
        }
        Err(format!(
            "plant flow: no enclosure of the trajectories over one sample from {start:?} (last {candidate:?})"
        ))
    }
}
