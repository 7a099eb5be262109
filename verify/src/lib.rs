//! The verify stage: the fixed-point firmware against the float reference, in closed loop
//! on the nonlinear plant (`twsbr verify`).
//!
//! The firmware plugs in as another [`Controller`]: it gets the same raw readings and
//! answers the same wheel torques, and [`compare`] measures it against the float
//! reference.
//!
//! - [`plant`]: the spec's dynamics by RK4 under a zero-order hold, actuator limits.
//! - [`sensors`]: gyro, accelerometer and encoders as raw codes and counts.
//! - [`controller`]: the [`Controller`] trait.
//! - [`estimation`]: the float Kalman filter and encoder odometry.
//! - [`float`]: the float reference controllers ([`FloatController`], [`ControllerKind`]).
//! - [`fixed`]: any firmware with the Balancer API, given at run time as a `&dyn`
//!   [`Firmware`] ([`firmware_adapter!`] implements it), as a [`Controller`]
//!   ([`FixedController`]).
//! - [`runner`]: one scenario with one controller and one seed ([`run_scenario`]).
//! - [`metrics`](mod@metrics): settling, overshoot, torque, saturation, pass/fail, run comparison.
//! - [`report`]: controller × scenario matrices and the paper's claims.
//! - [`suite`]: the whole suite, back to back, judged into one pass/fail.
//! - [`monte_carlo`]: robustness draws, each reproducible from its seed.
//! - [`figures`] and [`output`]: the report directory (Markdown, JSON, SVG and PNG);
//!   [`directory`]: output directories written whole, never at a user file's expense.
//! - [`command`]: the command a per-spec runner runs ([`command::main`]).
//!
//! Nothing here panics: every failure is a [`VerifyError`] or a [`runner::Termination`] of
//! the run.
//!
//! One deviation from the paper's filter, by necessity: the float reference compensates the
//! accelerometer for the base's acceleration predicted from the previous torque
//! ([`estimation::Compensation`]). The plain `atan2(a_x, a_z)` of an accelerometer that
//! sees ẍ makes the sampled closed loop unstable on the bundled spec; the firmware does
//! the same.

pub mod command;
pub mod controller;
pub mod directory;
pub mod estimation;
pub mod figures;
pub mod fixed;
pub mod float;
pub mod html;
pub mod metrics;
pub mod monte_carlo;
pub mod output;
pub mod plant;
pub mod report;
pub mod runner;
pub mod sensors;
pub mod suite;
pub mod wobble;

pub use controller::{Controller, StateEstimate, StepInfo};
pub use estimation::Compensation;
pub use fixed::{Firmware, FixedController};
pub use float::{ControllerKind, FloatController};
pub use metrics::{Comparison, Metrics, Verdict, compare, judge, metrics};
pub use plant::{Plant, WheelTorques};
pub use runner::{Run, RunOptions, Termination, TimeSeries, run_scenario};
pub use sensors::{SensorModel, SensorOptions, SensorReadings};

/// Why a verification step could not be made.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum VerifyError {
    /// The spec lacks a state or input the robot's roles need.
    #[error("the spec has no '{0}'")]
    MissingRole(String),
    /// The spec lacks a parameter the sensors or controllers need.
    #[error("the spec has no parameter '{0}'")]
    MissingParameter(String),
    /// Spec expressions (the dynamics, the models of the estimator and the laws) could
    /// not be compiled or evaluated.
    #[error("the compiled spec expressions: {0}")]
    Flat(#[from] model_spec::flat::FlatError),
    /// Vectors of the wrong length.
    #[error("expected {expected_states} states and {expected_inputs} inputs")]
    Dimension {
        /// The plant's state count.
        expected_states: usize,
        /// The plant's input count.
        expected_inputs: usize,
    },
    /// A sensor's configuration is unusable.
    #[error("sensor: {0}")]
    Sensor(String),
    /// The design lacks a gain, or a gain is unusable.
    #[error("design: {0}")]
    Design(String),
    /// A scenario is unusable.
    #[error("scenario: {0}")]
    Scenario(String),
}
