//! The controller interface the closed loop runs, shared by the float reference and the
//! fixed-point firmware.
//!
//! A [`Controller`] sees exactly what the firmware sees: the raw [`SensorReadings`] of one
//! sample (ADC codes and encoder counters) and the operation in force, and answers the two
//! wheel torques to hold until the next sample. It is called once per sample time, starting
//! right after [`Controller::reset`].

use model_spec::spec::Operation;

use crate::plant::WheelTorques;
use crate::sensors::SensorReadings;

/// The controller's own view of the state, for recording (optional).
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct StateEstimate {
    /// Estimated pitch, rad.
    pub theta: f64,
    /// Estimated pitch rate (gyro minus bias), rad/s.
    pub theta_dot: f64,
    /// Estimated position, m.
    pub x: f64,
    /// Estimated velocity, m/s.
    pub x_dot: f64,
    /// Estimated yaw, rad.
    pub delta: f64,
    /// Estimated yaw rate, rad/s.
    pub delta_dot: f64,
    /// Estimated gyro bias, rad/s.
    pub gyro_bias: f64,
}

/// What the loop records of one controller step besides the torques.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct StepInfo {
    /// The pitch reference in force, rad.
    pub theta_ref: f64,
    /// The position reference, when the position loop is on, m.
    pub x_ref: Option<f64>,
    /// The position torque C_X after its clamp, N·m.
    pub position_torque: f64,
    /// Whether the position torque hit its clamp.
    pub position_clamped: bool,
    /// Whether the step could not be computed (a non-finite value) and fell back to zero
    /// torque.
    pub fault: bool,
}

/// A balancing controller: float reference or firmware.
pub trait Controller {
    /// A short name for reports.
    fn name(&self) -> &str;

    /// Back to the power-up state (filters, integrators, references, first-sample flags).
    fn reset(&mut self);

    /// One sample: the raw readings and the operation in force in, the wheel torques to
    /// hold for one sample time out.
    fn step(&mut self, sensors: &SensorReadings, command: &Operation) -> WheelTorques;

    /// The controller's state estimate after the last step, when it exposes one.
    fn estimate(&self) -> Option<StateEstimate> {
        None
    }

    /// Details of the last step, when the controller exposes them.
    fn info(&self) -> Option<StepInfo> {
        None
    }
}
