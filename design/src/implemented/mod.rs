//! The implemented closed loop: the sampled loop the firmware runs, as one object that
//! every `<law>.implemented.*` certificate asks.
//!
//! [`ImplementedLoop::build`] writes the firmware's sample step for one pitch law as a
//! [`LoopProgram`] ([`build`] says line by line what it mirrors) and linearizes it at
//! upright ([`LinearStep`]). The loop state ξ is the plant's states, the inputs held over
//! the last sample that the accelerometer sees, and the controller's memories: the total
//! torque of the last sample (the compensation's `C_prev`), the filter's θ̂ and b̂,
//! odometry's previous position (and heading), and the law's integrator.
//!
//! The certificates ([`certify`]), the region of attraction ([`region`]) and the ultimate
//! bound ([`ultimate`], with the firmware's error sources as data) read the
//! loop's matrices through this object, so that a later re-check (issue 14's rigorous
//! arithmetic) can take the same data: [`ImplementedLoop::closed_loop`],
//! [`ImplementedLoop::linear`], [`ImplementedLoop::program`].

pub mod build;
pub mod certify;
mod compiled;
pub mod program;
// Unfinished (not in the report): the region of attraction; its lints are relaxed until
// it is finished.
#[allow(
    dead_code,
    clippy::too_many_arguments,
    clippy::neg_cmp_op_on_partial_ord,
    clippy::needless_range_loop
)]
pub mod region;
pub mod ultimate;

use model_spec::Spec;
use nalgebra::DMatrix;
use serde::Serialize;

use crate::rigorous::interval_matrix::IntervalMatrix;

pub use build::{FirmwareLimits, LoopGains};
pub use program::{LinearStep, LoopProgram, ProgramError};

/// A pitch law of the firmware.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum PitchLaw {
    /// Full-state feedback by pole placement, with its clamped position part.
    PolePlacement,
    /// The pitch PID of the multi-loop controller, plus the position PD.
    Pid,
    /// PD-backstepping, plus the position PD (added after the model inversion).
    Backstepping,
    /// PD-sliding mode, plus the position PD (added after the model inversion).
    SlidingMode,
}

impl PitchLaw {
    /// Every law, in the firmware's order.
    pub const ALL: [PitchLaw; 4] = [
        PitchLaw::PolePlacement,
        PitchLaw::Pid,
        PitchLaw::Backstepping,
        PitchLaw::SlidingMode,
    ];

    /// Its name in certificate names, e.g. `backstepping`.
    pub fn name(self) -> &'static str {
        match self {
            PitchLaw::PolePlacement => "pole_placement",
            PitchLaw::Pid => "pid",
            PitchLaw::Backstepping => "backstepping",
            PitchLaw::SlidingMode => "sliding_mode",
        }
    }

    /// The laws the spec declares, in the firmware's order.
    pub fn declared(spec: &Spec) -> Vec<PitchLaw> {
        PitchLaw::ALL
            .into_iter()
            .filter(|law| spec.controllers.declares(law.name()))
            .collect()
    }
}

/// Which part of the loop is written out.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Scope {
    /// Everything, the yaw loop included.
    Full,
    /// The balance loop with the yaw states and the yaw torque held at zero: valid when
    /// that set is invariant, which the builder checks from the dynamics.
    Balance,
}

/// Why the implemented loop could not be written.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum ImplementedError {
    /// The spec lacks a name the firmware's roles need.
    #[error("the spec has no {0}")]
    MissingRole(String),
    /// A gain the law needs is missing or unusable.
    #[error("{0}")]
    MissingGain(String),
    /// The dynamics do not have the form the firmware needs.
    #[error("{0}")]
    Dynamics(String),
    /// Yaw is coupled to the balance where the balance scope needs it decoupled.
    #[error("{0}")]
    Coupled(String),
    /// The step could not be linearized.
    #[error("{0}")]
    Program(#[from] ProgramError),
}

/// The implemented loop of one pitch law, with its linearization at upright.
#[derive(Clone, Debug)]
pub struct ImplementedLoop {
    /// The pitch law.
    pub law: PitchLaw,
    /// The sample step, nonlinear.
    pub program: LoopProgram,
    /// Its linearization at upright, saturations explicit.
    pub linear: LinearStep,
    /// The linear closed loop with every clamp idle, ξ⁺ = A_cl·ξ.
    pub closed_loop: DMatrix<f64>,
    /// A sound enclosure of the exact `closed_loop` (for the rigorous proofs), or why
    /// there is none.
    pub closed_loop_enclosure: Result<IntervalMatrix, String>,
    /// The same loop opened at the total torque ([`build::TOTAL_TORQUE`]), whose structural
    /// zeros prove a line of equilibria (for the rigorous reduction), or why there is none.
    pub open_loop_enclosure: Result<program::OpenLoopEnclosure, String>,
}

impl ImplementedLoop {
    /// The loop of `law` for `spec`, the plant with the nominal parameters.
    pub fn build(
        spec: &Spec,
        gains: &LoopGains,
        law: PitchLaw,
        scope: Scope,
    ) -> Result<ImplementedLoop, ImplementedError> {
        Self::build_with(spec, gains, law, scope, &|name| spec.parameter(name))
    }

    /// The loop of `law` with the plant's parameters from `plant_parameter` (the
    /// controller keeps the nominal ones, as the firmware does).
    pub fn build_with(
        spec: &Spec,
        gains: &LoopGains,
        law: PitchLaw,
        scope: Scope,
        plant_parameter: &dyn Fn(&str) -> Option<f64>,
    ) -> Result<ImplementedLoop, ImplementedError> {
        let program = build::program(spec, gains, law, scope, plant_parameter)?;
        let linear = program.linearize()?;
        let closed_loop = linear.closed_loop();
        let closed_loop_enclosure = program.closed_loop_enclosure();
        let open_loop_enclosure = program.open_loop_enclosure(build::TOTAL_TORQUE);
        Ok(ImplementedLoop {
            law,
            program,
            linear,
            closed_loop,
            closed_loop_enclosure,
            open_loop_enclosure,
        })
    }

    /// The loop state names, in order.
    pub fn state_names(&self) -> Vec<String> {
        self.program.state_names()
    }

    /// The spectral radius of the linear closed loop.
    pub fn spectral_radius(&self) -> Result<f64, crate::linalg::LinalgError> {
        crate::linalg::spectral_radius(&self.closed_loop)
    }
}
