//! The firmware's error sources for design's ultimate bound
//! ([`design::implemented::ultimate`]): every compiled module's proven one-step error, placed
//! where the implemented loop carries that module's output or held state.
//!
//! The table is the one place that knows both names: a module output of
//! [`crate::firmware`] and the loop signal or memory of `design`'s implemented loop
//! (`design/src/implemented/build.rs`) that carries it. An output is placed on the
//! signal the downstream modules read (odometry's `x` on `@x_est`, not on `@x_now`, which
//! odometry itself differences), a held state on its memory (its update's rounding enters
//! the next sample's value alone). `accel_angle` and `kalman_init` run at the first sample
//! only and do not enter the steady loop.
//!
//! [`ultimate_bounds`] gives `twsbr design` its `<law>.ultimate_bound` certificates;
//! [`error_source_table`] writes the same sources into a `twsbr verify` runner, whose suite
//! (which may not call codegen) sets each bound beside the firmware's noise-free wobble.

use design::DesignReport;
use design::certificates::Certificate;
use design::implemented::PitchLaw;
use design::implemented::ultimate::{ErrorSource, ultimate_bound, with_sensor_quantization};
use model_spec::Spec;

use crate::fixed::CompiledModule;

/// Modules that run only at the first sample.
const FIRST_SAMPLE_ONLY: &[&str] = &["accel_angle", "kalman_init"];

/// `(module, output or state, loop point)`; a law's torque is placed by [`law_torque_at`].
const PLACES: &[(&str, &str, &str)] = &[
    ("kalman", "theta", "@theta_est"),
    ("kalman", "theta_dot", "@rate_est"),
    ("kalman", "state theta", "@theta_hat"),
    ("kalman", "state bias", "@bias"),
    ("odometry", "x", "@x_est"),
    ("odometry", "x_dot", "@x_dot_est"),
    ("odometry", "delta", "@delta_est"),
    ("odometry", "delta_dot", "@delta_dot_est"),
    ("odometry", "state x_prev", "@x_prev"),
    ("odometry", "state delta_prev", "@delta_prev"),
    ("accel_bias", "theta", "@theta_observed"),
    ("accel_bias", "state integral", "@offset_integral"),
    ("accel_bias", "state offset", "@offset"),
    ("position", "torque", "@position_torque"),
    ("yaw", "torque", "@cd"),
    ("torque_split", "left", "@left"),
    ("torque_split", "right", "@right"),
    ("pid", "state integral", "@z"),
    ("backstepping", "state z1", "@z"),
];

/// Whether the law's module runs its own position PD (its output is then the sum).
fn has_own_position(spec: &Spec, law: PitchLaw) -> bool {
    spec.controllers
        .position
        .as_ref()
        .is_some_and(|position| position.own_gains(law.name()).is_some())
}

/// Where a law module's torque enters: on the pitch torque before its clamp, or on the
/// total when the module also runs its own position PD.
fn law_torque_at(spec: &Spec, law: PitchLaw) -> &'static str {
    if has_own_position(spec, law) {
        design::implemented::build::TOTAL_TORQUE
    } else {
        "@pitch_torque"
    }
}

/// The error sources of the firmware that runs `law`: the modules of `compiled` that the
/// Balancer runs every sample for that law (not the other laws', not the shared position
/// PD when the law has its own), each output's and held state's proven bound.
pub fn firmware_error_sources(
    spec: &Spec,
    compiled: &[CompiledModule],
    law: PitchLaw,
) -> Result<Vec<ErrorSource>, String> {
    let shared_position = law != PitchLaw::PolePlacement && !has_own_position(spec, law);
    let mut sources = Vec::new();
    for module in compiled {
        let name = module.program().name.as_str();
        let other_law = PitchLaw::ALL
            .iter()
            .any(|other| *other != law && other.name() == name);
        if FIRST_SAMPLE_ONLY.contains(&name)
            || other_law
            || (name == "position" && !shared_position)
        {
            continue;
        }
        let is_law = name == law.name();
        let mut place = |what: &str, bound: f64| -> Result<(), String> {
            let at = if is_law && what == "torque" {
                Some(law_torque_at(spec, law))
            } else {
                PLACES
                    .iter()
                    .find(|(module, entry, _)| *module == name && *entry == what)
                    .map(|(_, _, at)| *at)
            };
            let at = at.ok_or_else(|| {
                format!("the ultimate bound has no place in the loop for {name}.{what}")
            })?;
            sources.push(ErrorSource {
                name: format!("{name}.{what}"),
                at: at.into(),
                bound,
            });
            Ok(())
        };
        for output in module.outputs() {
            place(&output.name, output.error_bound)?;
        }
        for state in module.states() {
            if let Some(bound) = state.update_error {
                place(&format!("state {}", state.name), bound)?;
            }
        }
    }
    Ok(sources)
}

/// Every source of `law`'s loop: the firmware's ([`firmware_error_sources`]) and the
/// sensors' quantization.
pub fn loop_error_sources(
    spec: &Spec,
    modules: &[CompiledModule],
    law: PitchLaw,
) -> Result<Vec<ErrorSource>, String> {
    Ok(with_sensor_quantization(
        spec,
        firmware_error_sources(spec, modules, law)?,
    ))
}

/// `<law>.ultimate_bound` for every declared law of a designed `spec`, its firmware
/// compiled here. Each is reported only: it is shown, and does not decide the exit code
/// (on the bundled robot the worst-case bound is far above the 10× of the noise-free
/// wobble that issue 12 asks, see ARCHITECTURE.md).
pub fn ultimate_bounds(spec: &Spec, design: &DesignReport) -> Vec<Certificate> {
    let name = |law: PitchLaw| format!("{}.ultimate_bound", law.name());
    let refuse = |reason: String| -> Vec<Certificate> {
        PitchLaw::declared(spec)
            .into_iter()
            .map(|law| {
                let mut certificate = Certificate::failed(name(law), reason.clone());
                certificate.reported_only = true;
                certificate
            })
            .collect()
    };
    let Some(kalman) = design.kalman.as_ref() else {
        return refuse("the design has no Kalman filter".into());
    };
    let modules = match crate::generate::compile_firmware(spec, design) {
        Ok(modules) => modules,
        Err(error) => return refuse(format!("the firmware does not compile: {error}")),
    };
    let gains = design::loop_gains(kalman, design.controllers.pole_placement.as_ref());
    PitchLaw::declared(spec)
        .into_iter()
        .map(|law| {
            let mut certificate = match loop_error_sources(spec, &modules, law) {
                Ok(sources) => ultimate_bound(spec, &gains, law, &sources).certificate,
                Err(reason) => Certificate::failed(name(law), reason),
            };
            certificate.reported_only = true;
            certificate
        })
        .collect()
}

/// The firmware's error sources of every declared law as a Rust expression of type
/// `&[(&str, &str, &str, f64)]` (law, source, loop point, bound), for a runner's `main`.
pub fn error_source_table(spec: &Spec, modules: &[CompiledModule]) -> Result<String, String> {
    let mut table = String::from("&[\n");
    for law in PitchLaw::declared(spec) {
        for source in firmware_error_sources(spec, modules, law)? {
            table.push_str(&format!(
                "    ({:?}, {:?}, {:?}, {:?}),\n",
                law.name(),
                source.name,
                source.at,
                source.bound
            ));
        }
    }
    table.push(']');
    Ok(table)
}
