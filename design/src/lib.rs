//! The design stage: linear analysis, gains and Lyapunov certificates for a checked spec.
//!
//! [`design`] takes a validated [`Spec`] and always returns a [`DesignReport`]: a design step
//! that cannot be made (an uncontrollable pair, poles that cannot be placed) is recorded in
//! [`DesignReport::failures`], and a certificate that does not hold is a [`Certificate`] with
//! `holds = false` and its reason. Nothing here panics on a validated spec.
//!
//! - [`linalg`]: eigenvalues, controllability, expm/ZOH, Ackermann, Lyapunov, Riccati, Kalman.
//! - [`lmi`]: LMIs on clarabel's PSD cone, with an independent re-check.
//! - [`plant`]: the spec's linearization as matrices, subsystems, discretization.
//! - [`gains`]: pole placement, LQR, PID in state space, yaw PD, the Kalman gain.
//! - [`certificates`]: decay, saturation region of attraction, robustness, quantized gains.
//! - [`rigorous`]: every LMI certificate proven in interval and exact rational arithmetic,
//!   and its certificate file for the independent checker (`design/certcheck`).
//! - [`nonlinear`]: interval-grid checks of the backstepping and sliding-mode conditions.
//! - [`audit`]: the poles published gains really achieve.

pub mod audit;
pub mod certificates;
pub mod gains;
pub mod implemented;
pub mod linalg;
pub mod lmi;
pub mod nonlinear;
pub mod plant;
pub mod report;
pub mod rigorous;

use model_spec::Spec;
use serde::Serialize;

use crate::audit::{AuditEntry, audit_pole_placement};
use crate::certificates::Certificate;
use crate::certificates::decay::{DecayOptions, loop_certificate};
use crate::certificates::quantized::{GainFormat, quantized_certificate};
use crate::certificates::robust::robust_certificate;
use crate::certificates::saturation::saturation_certificate;
use crate::gains::{
    KalmanDesign, LqrDesign, PidDesign, PolePlacementDesign, YawDesign, design_kalman, design_lqr,
    design_pid, design_pole_placement, design_yaw, pid_loop, pole_placement_loop,
};
use crate::nonlinear::{CertifiedRegion, NonlinearCheck};
use crate::plant::{LinearPlant, rows};

/// Why a design step could not be made.
#[derive(Debug, thiserror::Error)]
pub enum DesignError {
    /// The spec could not be linearized (validation makes this a bug, not bad input).
    #[error("linearization failed: {0}")]
    Linearization(String),
    /// A numerical routine refused or failed.
    #[error("{0}")]
    Linalg(#[from] linalg::LinalgError),
}

/// The whole design of a spec.
#[derive(Clone, Debug, Serialize)]
pub struct DesignReport {
    /// The spec's path.
    pub spec: String,
    /// The continuous linearization at upright.
    pub linearization: LinearizationReport,
    /// Its zero-order-hold discretization.
    pub discrete: DiscreteReport,
    /// Controllability of each subsystem a controller acts on.
    pub controllability: Vec<ControllabilityReport>,
    /// The designed gains.
    pub controllers: ControllerDesigns,
    /// The angle/gyro-bias Kalman filter.
    pub kalman: Option<KalmanDesign>,
    /// Every certificate, held or not.
    pub certificates: Vec<Certificate>,
    /// The nonlinear region checks in full (each also appears among `certificates`).
    pub nonlinear: Vec<NonlinearCheck>,
    /// Published gains and the poles they achieve.
    pub audit: Vec<AuditEntry>,
    /// Design steps that could not be made.
    pub failures: Vec<StepFailure>,
}

impl DesignReport {
    /// True when every step was made, every certificate holds (the reported-only ones
    /// aside, see [`Certificate::reported_only`]), and every certificate the user relies on
    /// is proven rigorously (exit code 0).
    pub fn complete(&self) -> bool {
        self.failures.is_empty()
            && self.certificates.iter().all(|c| c.holds || c.reported_only)
            && self.unproven_relied_on().is_empty()
    }

    /// The reported-only certificates that do not hold (they do not decide the exit code).
    pub fn failing_reported_only(&self) -> Vec<&str> {
        self.certificates
            .iter()
            .filter(|c| c.reported_only && !c.holds)
            .map(|c| c.name.as_str())
            .collect()
    }

    /// The certificates the user relies on that are only f64-checked.
    pub fn unproven_relied_on(&self) -> Vec<&str> {
        self.certificates
            .iter()
            .filter(|c| c.relied_on && !c.rigorous.holds)
            .map(|c| c.name.as_str())
            .collect()
    }
}

/// A design step that could not be made.
#[derive(Clone, Debug, Serialize)]
pub struct StepFailure {
    /// Which step.
    pub step: String,
    /// Why.
    pub reason: String,
}

/// dx/dt = A·x + B·u at upright.
#[derive(Clone, Debug, Serialize)]
pub struct LinearizationReport {
    /// Row-major A.
    #[serde(rename = "A")]
    pub a: Vec<Vec<f64>>,
    /// Row-major B.
    #[serde(rename = "B")]
    pub b: Vec<Vec<f64>>,
    /// State names in row order.
    pub state_order: Vec<String>,
    /// Input names in column order.
    pub input_order: Vec<String>,
}

/// x⁺ = Ad·x + Bd·u.
#[derive(Clone, Debug, Serialize)]
pub struct DiscreteReport {
    /// Row-major Ad.
    #[serde(rename = "Ad")]
    pub ad: Vec<Vec<f64>>,
    /// Row-major Bd.
    #[serde(rename = "Bd")]
    pub bd: Vec<Vec<f64>>,
    /// Sample time, s.
    #[serde(rename = "Ts")]
    pub ts: f64,
}

/// Controllability of one subsystem.
#[derive(Clone, Debug, Serialize)]
pub struct ControllabilityReport {
    /// Which subsystem.
    pub subsystem: String,
    /// Its states.
    pub states: Vec<String>,
    /// Numerical rank of [B, AB, ...].
    pub rank: usize,
    /// State dimension.
    pub n: usize,
    /// Condition number of the controllability matrix.
    pub condition_number: f64,
    /// Its singular values.
    pub singular_values: Vec<f64>,
}

/// The gains of every controller the spec declares.
#[derive(Clone, Debug, Default, Serialize)]
pub struct ControllerDesigns {
    /// Pole placement.
    pub pole_placement: Option<PolePlacementDesign>,
    /// LQR.
    pub lqr: Option<LqrDesign>,
    /// The PID multi-loop in state space.
    pub pid: Option<PidDesign>,
    /// The yaw PD.
    pub yaw: Option<YawDesign>,
    /// The position clamp on C_X, N·m.
    pub position_clamp_torque: Option<f64>,
    /// The gains computed from the spec's `poles` (backstepping, sliding mode, yaw): the
    /// spec's own record, shown in the report.
    pub synthesized: Vec<model_spec::spec::GainSynthesis>,
}

/// Designs everything the spec declares and certifies it.
pub fn design(spec: &Spec) -> DesignReport {
    let options = DecayOptions::default();
    let mut failures = Vec::new();
    let mut certificates = Vec::new();
    let mut audit = Vec::new();
    let mut controllers = ControllerDesigns::default();
    let ts = spec.target.sample_time;
    let mut fail = |step: &str, reason: String| {
        failures.push(StepFailure {
            step: step.into(),
            reason,
        })
    };

    let plant = match LinearPlant::upright(spec) {
        Ok(plant) => plant,
        Err(error) => {
            fail("linearization", error.to_string());
            return DesignReport::empty(spec, failures);
        }
    };
    let discrete = match plant.discretize(ts) {
        Ok(discrete) => discrete,
        Err(error) => {
            fail("discretization", error.to_string());
            return DesignReport::empty(spec, failures);
        }
    };
    let balance = plant.subsystem(&spec.balance_subsystem());
    let balance_discrete = balance.discretize(ts);

    let mut controllability = Vec::new();
    let mut subsystems = vec![("balance".to_string(), balance.clone())];
    if let Some(yaw) = spec.yaw_subsystem() {
        subsystems.push(("yaw".into(), plant.subsystem(&yaw)));
    }
    for (name, subsystem) in &subsystems {
        match linalg::controllability(&subsystem.a, &subsystem.b) {
            Ok(profile) => {
                if profile.rank < profile.n {
                    fail(
                        &format!("controllability.{name}"),
                        format!(
                            "the {name} subsystem is not controllable: rank {} < {} (condition number {:.3e})",
                            profile.rank, profile.n, profile.condition_number
                        ),
                    );
                }
                controllability.push(ControllabilityReport {
                    subsystem: name.clone(),
                    states: subsystem.state_names.clone(),
                    rank: profile.rank,
                    n: profile.n,
                    condition_number: profile.condition_number,
                    singular_values: profile.singular_values.clone(),
                });
            }
            Err(error) => fail(&format!("controllability.{name}"), error.to_string()),
        }
    }

    match &balance_discrete {
        Err(error) => fail("discretization.balance", error.to_string()),
        Ok(balance_discrete) => {
            if let Some(controller) = &spec.controllers.pole_placement {
                let subsystem = plant.subsystem(&controller.subsystem);
                match subsystem.discretize(ts).and_then(|d| {
                    design_pole_placement(&subsystem, &d, controller).map(|design| (d, design))
                }) {
                    Ok((sub_discrete, design)) => {
                        if design.discrete_spectral_radius >= 1.0 {
                            fail(
                                "pole_placement.sampling",
                                format!(
                                    "the gain places the continuous poles, but applied every Ts = {ts} s the loop is unstable (spectral radius {:.4}): the requested poles are too fast for the sample time",
                                    design.discrete_spectral_radius
                                ),
                            );
                        }
                        let control_loop = pole_placement_loop(&sub_discrete, &design);
                        let mut decay =
                            loop_certificate("pole_placement.decay", &control_loop, &options)
                                .certificate;
                        decay.relied_on = true;
                        certificates.push(decay);
                        let formats: Vec<GainFormat> = design
                            .k
                            .iter()
                            .map(|k| GainFormat::finest_for(*k, 16))
                            .collect();
                        certificates.push(
                            quantized_certificate(
                                "pole_placement.decay.quantized_i16",
                                &control_loop,
                                &formats,
                                &options,
                            )
                            .0,
                        );
                        let pitch_index = design.states.iter().position(|s| s == "theta");
                        let input = &spec.inputs[controller.subsystem.input_index];
                        let u_max = input.range[0].abs().min(input.range[1].abs());
                        let state_bounds: Vec<f64> = controller
                            .subsystem
                            .state_indices
                            .iter()
                            .map(|&i| {
                                spec.states[i].range[0]
                                    .abs()
                                    .min(spec.states[i].range[1].abs())
                            })
                            .collect();
                        match pitch_index {
                            Some(pitch_index) => certificates.push(saturation_certificate(
                                "pole_placement.saturation_region",
                                &control_loop,
                                pitch_index,
                                u_max,
                                &state_bounds,
                                &options.solver,
                            )),
                            None => certificates.push(Certificate::failed(
                                "pole_placement.saturation_region",
                                "the pole-placement subsystem has no `theta` state to report a pitch angle for",
                            )),
                        }
                        if controller.subsystem.states == spec.balance_subsystem().states {
                            certificates.push(robust_certificate(
                                spec,
                                "pole_placement.robust",
                                &control_loop.k,
                                &options,
                            ));
                        }
                        controllers.pole_placement = Some(design);
                    }
                    Err(error) => fail("pole_placement", error.to_string()),
                }
                audit.extend(audit_pole_placement(&subsystem, controller));
            }
            if let Some(lqr) = &spec.controllers.lqr {
                let subsystem = plant.subsystem(&lqr.subsystem);
                match subsystem
                    .discretize(ts)
                    .and_then(|d| design_lqr(&subsystem, &d, &lqr.q, lqr.r))
                {
                    Ok(design) => controllers.lqr = Some(design),
                    Err(error) => fail("lqr", error.to_string()),
                }
            }
            if let Some(pid) = pid_loop(spec, balance_discrete) {
                let mut decay = loop_certificate("pid.decay", &pid, &options).certificate;
                decay.relied_on = true;
                certificates.push(decay);
                match design_pid(&pid, ts) {
                    Ok(design) => controllers.pid = Some(design),
                    Err(error) => fail("pid", error.to_string()),
                }
            }
        }
    }

    if let Some(yaw) = design_yaw(spec, &plant) {
        match yaw {
            Ok(design) => controllers.yaw = Some(design),
            Err(error) => fail("yaw", error.to_string()),
        }
    }
    controllers.synthesized = spec.controllers.synthesized.clone();
    controllers.position_clamp_torque = spec
        .controllers
        .position
        .as_ref()
        .map(|position| position.clamp_torque(&spec.actuators));

    let kalman = match design_kalman(spec) {
        Ok(kalman) => Some(kalman),
        Err(error) => {
            fail("kalman", error.to_string());
            None
        }
    };

    // The loop the firmware runs, for every declared pitch law (it needs the filter's gain).
    if let Some(kalman) = &kalman {
        certificates.extend(implemented_certificates(
            spec,
            kalman,
            controllers.pole_placement.as_ref(),
            &options,
        ));
    }

    let nonlinear: Vec<NonlinearCheck> = [
        nonlinear::check_backstepping(spec),
        nonlinear::check_sliding_mode(spec),
    ]
    .into_iter()
    .flatten()
    .collect();
    certificates.extend(nonlinear.iter().map(nonlinear_certificate));

    DesignReport {
        spec: spec.source.path.clone(),
        linearization: LinearizationReport {
            a: rows(&plant.a),
            b: rows(&plant.b),
            state_order: plant.state_names.clone(),
            input_order: plant.input_names.clone(),
        },
        discrete: DiscreteReport {
            ad: rows(&discrete.ad),
            bd: rows(&discrete.bd),
            ts,
        },
        controllability,
        controllers,
        kalman,
        certificates,
        nonlinear,
        audit,
        failures,
    }
}

impl DesignReport {
    /// A report for a spec whose design stopped before any gain.
    fn empty(spec: &Spec, failures: Vec<StepFailure>) -> DesignReport {
        DesignReport {
            spec: spec.source.path.clone(),
            linearization: LinearizationReport {
                a: Vec::new(),
                b: Vec::new(),
                state_order: Vec::new(),
                input_order: Vec::new(),
            },
            discrete: DiscreteReport {
                ad: Vec::new(),
                bd: Vec::new(),
                ts: spec.target.sample_time,
            },
            controllability: Vec::new(),
            controllers: ControllerDesigns::default(),
            kalman: None,
            certificates: Vec::new(),
            nonlinear: Vec::new(),
            audit: Vec::new(),
            failures,
        }
    }
}

/// The gains the implemented loop takes from a design: the filter's and pole placement's.
pub fn loop_gains(
    kalman: &KalmanDesign,
    pole_placement: Option<&PolePlacementDesign>,
) -> implemented::LoopGains {
    implemented::LoopGains {
        kalman: [
            kalman.gain.first().copied().unwrap_or(0.0),
            kalman.gain.get(1).copied().unwrap_or(0.0),
        ],
        pole_placement: pole_placement.map(|design| design.k.clone()),
    }
}

/// `<law>.implemented.decay` and `<law>.implemented.robust` for every declared pitch law:
/// the linearized loop the firmware runs (filter, odometry, law, position and yaw PD, every
/// one-sample memory), nominally and with one common P over the parameter box's vertices.
/// The robust one is reported only (it does not decide the exit code): on the bundled
/// robot's box every vertex loop is stable but no common P exists (a convex combination of
/// two vertex loops is unstable), see `implemented::certify::robust_certificate`.
fn implemented_certificates(
    spec: &Spec,
    kalman: &KalmanDesign,
    pole_placement: Option<&PolePlacementDesign>,
    options: &DecayOptions,
) -> Vec<Certificate> {
    let gains = loop_gains(kalman, pole_placement);
    let mut certificates = Vec::new();
    for law in implemented::PitchLaw::declared(spec) {
        let decay_name = format!("{}.implemented.decay", law.name());
        match implemented::ImplementedLoop::build(spec, &gains, law, implemented::Scope::Full) {
            Ok(built) => certificates
                .push(implemented::certify::decay_certificate(spec, &built, options).certificate),
            Err(error) => certificates.push(Certificate::failed(
                decay_name,
                format!("cannot build the implemented loop: {error}"),
            )),
        }
        let mut robust =
            implemented::certify::robust_certificate(spec, &gains, law, options).certificate;
        robust.reported_only = true;
        certificates.push(robust);
    }
    certificates
}

/// A nonlinear region check as a certificate: its margin turned so that > 0 is good, and
/// its figure of merit (the certified pitch angle in degrees, or the certified box scale).
fn nonlinear_certificate(check: &NonlinearCheck) -> Certificate {
    let value = match check.certified_region {
        CertifiedRegion::SublevelSet { theta0_max, .. } => Some(theta0_max.to_degrees()),
        CertifiedRegion::Box { scale, .. } => Some(scale),
        CertifiedRegion::None => None,
    };
    Certificate {
        name: check.name.clone(),
        holds: check.holds,
        margin: -check.margin,
        detail: check.detail.clone(),
        value,
        theta0_deg: None,
        theta_bound_deg: None,
        theta_measured_deg: None,
        solver_status: format!("interval grid, {} cells", check.cells_checked),
        rigorous: if check.holds {
            rigorous::Rigorous {
                holds: true,
                rho_proven: None,
                value_proven: value,
                margin_proven: Some(-check.margin),
                method: "interval grid (outward-rounded intervals on every cell)".into(),
                detail: "the grid check is itself an interval proof".into(),
            }
        } else {
            rigorous::Rigorous::unproven("the interval grid check did not hold")
        },
        relied_on: false,
        reported_only: false,
        proof: None,
    }
}
