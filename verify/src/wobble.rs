//! Each law's ultimate bound beside the firmware's noise-free wobble (issue 12 point 5).
//!
//! The bound is design's ([`design::implemented::ultimate`]) with the firmware's proven
//! error bounds, which codegen computes and `twsbr verify` writes into the runner (this
//! crate may not call codegen), and the sensors' quantization. The measurement is the
//! firmware in closed loop on the nonlinear plant with ideal sensors (no noise, no bias:
//! only the physics, the ADCs' and encoders' quantization and clipping remain), released
//! at rest from [`WOBBLE_TILT_DEG`], run for [`WOBBLE_DURATION`]; the wobble is the largest
//! |θ| over the last [`WOBBLE_WINDOW`], when every transient has died (the slowest mode of
//! the bundled loops decays in about a second).
//!
//! A measured wobble above a bound that holds is a soundness failure of the bound, and
//! fails verify. A bound far above the wobble is reported with the ratio (the issue asks
//! for 10×); it does not fail verify.

use model_spec::Spec;
use model_spec::spec::{PassCriteria, Scenario};
use serde::Serialize;

use design::DesignReport;
use design::implemented::PitchLaw;
use design::implemented::ultimate::{ErrorSource, ultimate_bound, with_sensor_quantization};

use crate::fixed::{Firmware, FixedController};
use crate::float::ControllerKind;
use crate::runner::{RunOptions, Termination, run_scenario};
use crate::sensors::SensorOptions;
use crate::{Plant, VerifyError};

/// The initial pitch of the noise-free run, degrees.
pub const WOBBLE_TILT_DEG: f64 = 1.0;

/// Its length, s.
pub const WOBBLE_DURATION: f64 = 30.0;

/// The window at its end the wobble is measured over, s.
pub const WOBBLE_WINDOW: f64 = 10.0;

/// The ratio of bound to wobble the issue asks for.
pub const TARGET_RATIO: f64 = 10.0;

/// What the reports say of the comparison, once for every format.
pub fn method() -> String {
    format!(
        "The bound: design's ℓ₁ sums on the implemented loop with every firmware error at its proven bound and the sensors quantized. The wobble: the firmware with ideal sensors, at rest from {WOBBLE_TILT_DEG}°, the largest |θ| over the last {WOBBLE_WINDOW} s of {WOBBLE_DURATION} s. Target: bound within {TARGET_RATIO}× of the wobble."
    )
}

/// One error source of the firmware as a runner carries it: (law, source, the loop
/// signal or memory it enters at, bound).
pub type FirmwareErrorSource = (&'static str, &'static str, &'static str, f64);

/// One law's bound and wobble.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct UltimateBoundCheck {
    /// The law.
    pub law: String,
    /// The bound on the steady |θ|, degrees (none when design finds no bound).
    pub theta_bound_deg: Option<f64>,
    /// The firmware's noise-free wobble, degrees (none when the run fell).
    pub theta_measured_deg: Option<f64>,
    /// Bound over wobble.
    pub ratio: Option<f64>,
    /// The wobble is within a bound that holds (true when there is no bound to hold).
    pub holds: bool,
    /// The bound is within [`TARGET_RATIO`] of the wobble.
    pub within_target: bool,
    /// Design's words on the bound.
    pub detail: String,
}

/// The checks of every declared paper law the firmware has, from `sources` (every law's
/// firmware errors; the sensors' quantization is added here).
pub fn check_ultimate_bounds(
    firmware: &dyn Firmware,
    spec: &Spec,
    design: &DesignReport,
    sources: &[FirmwareErrorSource],
) -> Result<Vec<UltimateBoundCheck>, VerifyError> {
    let Some(kalman) = design.kalman.as_ref() else {
        return Ok(Vec::new());
    };
    let gains = design::loop_gains(kalman, design.controllers.pole_placement.as_ref());
    let mut checks = Vec::new();
    for law in PitchLaw::declared(spec) {
        let Some(kind) = ControllerKind::PAPER
            .into_iter()
            .find(|kind| kind.name() == law.name())
        else {
            continue;
        };
        let firmware_sources: Vec<ErrorSource> = sources
            .iter()
            .filter(|(of, ..)| *of == law.name())
            .map(|(_, name, at, bound)| ErrorSource {
                name: (*name).into(),
                at: (*at).into(),
                bound: *bound,
            })
            .collect();
        let law_sources = with_sensor_quantization(spec, firmware_sources);
        let bound = ultimate_bound(spec, &gains, law, &law_sources);
        let theta_bound_deg = bound
            .certificate
            .holds
            .then_some(bound.theta)
            .flatten()
            .map(f64::to_degrees);
        let measured = noise_free_wobble(firmware, spec, kind)?;
        let theta_measured_deg = measured.map(f64::to_degrees);
        let ratio = theta_bound_deg
            .zip(theta_measured_deg)
            .map(|(bound, measured)| bound / measured);
        let holds = match (theta_bound_deg, theta_measured_deg) {
            (Some(bound), Some(measured)) => measured <= bound,
            (Some(_), None) => false,
            (None, _) => true,
        };
        checks.push(UltimateBoundCheck {
            law: law.name().into(),
            theta_bound_deg,
            theta_measured_deg,
            ratio,
            holds,
            within_target: ratio.is_some_and(|r| r <= TARGET_RATIO),
            detail: bound.certificate.detail,
        });
    }
    Ok(checks)
}

/// The largest |θ| over the last [`WOBBLE_WINDOW`] of the noise-free run of `kind`'s
/// firmware, rad (`None` when it fell).
pub fn noise_free_wobble(
    firmware: &dyn Firmware,
    spec: &Spec,
    kind: ControllerKind,
) -> Result<Option<f64>, VerifyError> {
    Ok(
        standing_pitch(firmware, spec, kind, SensorOptions::ideal(), 1)?
            .map(|window| window.iter().map(|theta| theta.abs()).fold(0.0, f64::max)),
    )
}

/// The pitch of `kind`'s firmware standing: at rest from [`WOBBLE_TILT_DEG`] for
/// [`WOBBLE_DURATION`] with `sensors` (their noise drawn from `seed`), every sample over
/// the last [`WOBBLE_WINDOW`], rad (`None` when it fell).
pub fn standing_pitch(
    firmware: &dyn Firmware,
    spec: &Spec,
    kind: ControllerKind,
    sensors: SensorOptions,
    seed: u64,
) -> Result<Option<Vec<f64>>, VerifyError> {
    let mut controller = FixedController::named(firmware, kind)
        .ok_or_else(|| VerifyError::Design(format!("the firmware has no {kind} law")))?;
    let mut plant = Plant::from_spec(spec)?;
    let theta = spec
        .state_index("theta")
        .ok_or_else(|| VerifyError::Scenario("the spec has no state `theta`".into()))?;
    let mut initial_state = vec![0.0; spec.states.len()];
    initial_state[theta] = WOBBLE_TILT_DEG.to_radians();
    let scenario = Scenario {
        name: "stand".into(),
        doc: "at rest from a small tilt: the standing pitch".into(),
        duration: WOBBLE_DURATION,
        initial_state,
        commands: Vec::new(),
        disturbances: Vec::new(),
        pass: PassCriteria {
            max_theta: std::f64::consts::FRAC_PI_4,
            settle_time: WOBBLE_DURATION - WOBBLE_WINDOW,
            settle_band: 1f64.to_radians(),
            final_position_error: None,
            max_theta_deviation: 0.1f64.to_radians(),
        },
    };
    let options = RunOptions {
        sensors,
        ..RunOptions::default()
    };
    let run = run_scenario(spec, &mut plant, &mut controller, &scenario, seed, &options)?;
    if run.termination != Termination::Completed {
        return Ok(None);
    }
    let from = WOBBLE_DURATION - WOBBLE_WINDOW;
    Ok(Some(
        run.series
            .t
            .iter()
            .zip(&run.series.theta)
            .filter(|(t, _)| **t >= from - 1e-9)
            .map(|(_, theta)| *theta)
            .collect(),
    ))
}
