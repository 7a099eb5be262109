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
//! **On the loop's own box.** A module's proven bounds hold over its declared ranges, where
//! a product's error scales with the other factor's range (the Kalman update's error is
//! the accelerometer angle's near a 0.2 g floor, 5× its error upright). The steady loop
//! stays near upright, so [`steady_error_sources`] re-derives each module's errors on the
//! box the bound itself gives: a second table, [`READS`], says which loop point each module
//! input and held state reads, design's [`ErrorResponse`] bounds that point's steady
//! deviation, and [`CompiledModule::local_error_bounds`] re-runs the range analysis and the
//! error propagation of the same integer program there. Rounds repeat while the pitch bound
//! shrinks. Each round's errors are no larger than the last's, so each box lies inside the
//! one the errors were derived on: the bound is self-consistent (a loop inside the box has
//! those errors, and so stays inside the smaller box). On the bundled robot this takes pole
//! placement's bound from 6.83° to 1.37° (README, "Ultimate bounds beside the noise-free wobble").
//!
//! [`ultimate_bounds`] gives `twsbr design` its `<law>.ultimate_bound` certificates;
//! [`error_source_table`] writes the same sources into a `twsbr verify` runner, whose suite
//! (which may not call codegen) sets each bound beside the firmware's noise-free wobble.

use design::DesignReport;
use design::certificates::Certificate;
use design::implemented::ultimate::{ErrorResponse, ErrorSource, with_sensor_quantization};
use design::implemented::{LoopGains, PitchLaw};
use model_spec::Spec;
use model_spec::interval::Interval;

use crate::balancer::{Convert, Operation, Wiring};
use crate::fixed::{CompileError, CompileOptions, CompiledModule, compile};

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

/// How a module input or held state reads a loop point.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Reading {
    /// The point's value itself.
    Value,
    /// A gyro ADC code: `2^(bits−1) + value / LSB`.
    GyroCode,
    /// An accelerometer ADC code, the same with the accelerometer's ADC.
    AccelCode,
    /// A command, zero while the robot balances at rest (the bound's operation).
    RestCommand,
}

/// `(module, input or state, loop points (the first the loop has), reading)`: where each
/// module input and held state sits in the loop, for the boxes the errors are re-derived
/// on. A law's entries are under `"law"`. An entry not listed (the wheel counts, which
/// wander with the position) keeps its declared range.
const READS: &[(&str, &str, &[&str], Reading)] = &[
    ("kalman", "gyro_code", &["@omega"], Reading::GyroCode),
    ("kalman", "accel_x_code", &["@accel_x"], Reading::AccelCode),
    ("kalman", "accel_z_code", &["@accel_z"], Reading::AccelCode),
    ("kalman", "torque_prev", &["@torque_prev"], Reading::Value),
    ("kalman", "state theta", &["@theta_hat"], Reading::Value),
    ("kalman", "state bias", &["@bias"], Reading::Value),
    ("odometry", "theta", &["@theta_est"], Reading::Value),
    ("odometry", "state x_prev", &["@x_prev"], Reading::Value),
    (
        "odometry",
        "state delta_prev",
        &["@delta_prev"],
        Reading::Value,
    ),
    ("accel_bias", "theta", &["@theta_est"], Reading::Value),
    ("accel_bias", "theta_dot", &["@rate_est"], Reading::Value),
    ("accel_bias", "x_dot", &["@x_dot_est"], Reading::Value),
    (
        "accel_bias",
        "state integral",
        &["@offset_integral"],
        Reading::Value,
    ),
    ("accel_bias", "state offset", &["@offset"], Reading::Value),
    (
        "law",
        "theta",
        &["@theta_observed", "@theta_est"],
        Reading::Value,
    ),
    ("law", "theta_dot", &["@rate_est"], Reading::Value),
    ("law", "theta_ref", &[], Reading::RestCommand),
    ("law", "x_error", &["@x_est"], Reading::Value),
    ("law", "x_dot", &["@x_dot_est"], Reading::Value),
    ("law", "state integral", &["@z"], Reading::Value),
    ("law", "state z1", &["@z"], Reading::Value),
    ("position", "x_error", &["@x_est"], Reading::Value),
    ("position", "x_dot", &["@x_dot_est"], Reading::Value),
    ("yaw", "delta_error", &["@delta_error"], Reading::Value),
    ("yaw", "rate_ref", &[], Reading::RestCommand),
    ("yaw", "delta_dot", &["@delta_dot_est"], Reading::Value),
    (
        "torque_split",
        "total",
        &[design::implemented::build::TOTAL_TORQUE],
        Reading::Value,
    ),
    ("torque_split", "difference", &["@cd"], Reading::Value),
];

/// The rounding a move between formats adds: ½ LSB of the destination on a right shift,
/// nothing otherwise (a widening, a left shift or a narrowing is exact inside the
/// formats' ranges, which hold the declared ranges).
fn rounding(convert: Convert) -> f64 {
    match convert.operation() {
        Operation::Shift(helper, _) if helper.starts_with("shr") => convert.to.lsb() / 2.0,
        _ => 0.0,
    }
}

/// Where the Balancer sums the torques into the total: the roundings of the law's torque
/// and of the shared position PD's into the sum's format. The loop's `@total` carries them,
/// so the plant, the torque split and the filter's compensation see the same rounded torque
/// (the compensation then predicts the acceleration the plant is given).
fn torque_sum_source(wiring: &Wiring, law: PitchLaw, shared_position: bool) -> ErrorSource {
    let law_wiring = wiring.laws.iter().find(|w| w.module == law.name());
    let position = wiring
        .position
        .filter(|_| shared_position)
        .map_or(0.0, |p| rounding(p.torque));
    ErrorSource {
        name: "balancer.torque sum".into(),
        at: design::implemented::build::TOTAL_TORQUE.into(),
        bound: law_wiring.map_or(0.0, |w| rounding(w.torque)) + position,
    }
}

/// Per input of `module`, how far the value the Balancer hands it lies from the loop
/// point it reads: the roundings of the moves between formats on the way
/// ([`rounding`]). An input the wiring does not name keeps its quantization bound
/// ([`CompiledModule::input_quantization_errors`]). The torque sum's rounding is not
/// here: `@total` carries it ([`torque_sum_source`]).
fn arriving_errors(wiring: &Wiring, module: &CompiledModule, law: PitchLaw) -> Vec<f64> {
    let name = module.program().name.as_str();
    let law_wiring = wiring.laws.iter().find(|w| w.module == name);
    let moves = |input: &str| -> Option<f64> {
        let one = |convert: Convert| Some(rounding(convert));
        match (name, input) {
            ("kalman", "torque_prev") => one(wiring.torque_prev),
            ("kalman", "gyro_code" | "accel_x_code" | "accel_z_code") => Some(0.0),
            ("odometry", "theta") => one(wiring.theta_for_odometry),
            ("accel_bias", "theta") => wiring.accel_bias.and_then(|a| one(a.theta)),
            ("accel_bias", "theta_dot") => wiring.accel_bias.and_then(|a| one(a.theta_dot)),
            ("accel_bias", "x_dot") => wiring.accel_bias.and_then(|a| one(a.x_dot)),
            ("position", "x_error") => wiring.position.and_then(|p| one(p.x_error)),
            ("position", "x_dot") => wiring.position.and_then(|p| one(p.x_dot)),
            ("yaw", "delta_error") => wiring.yaw.and_then(|y| one(y.delta_error)),
            ("yaw", "rate_ref") => wiring.yaw.and_then(|y| one(y.rate_ref)),
            ("yaw", "delta_dot") => wiring.yaw.and_then(|y| one(y.delta_dot)),
            ("torque_split", "total") => one(wiring.total_in),
            ("torque_split", "difference") => wiring.yaw.and_then(|y| one(y.torque)),
            (_, "theta") if name == law.name() => law_wiring.map(|w| {
                // The observer's pitch is moved into the filter's format first.
                rounding(w.theta) + wiring.accel_bias.map_or(0.0, |a| rounding(a.corrected))
            }),
            (_, "theta_dot") if name == law.name() => law_wiring.map(|w| rounding(w.theta_dot)),
            (_, "theta_ref") if name == law.name() => law_wiring.map(|w| rounding(w.theta_ref)),
            (_, "x_error") if name == law.name() => law_wiring
                .and_then(|w| w.position)
                .map(|(x, _)| rounding(x)),
            (_, "x_dot") if name == law.name() => law_wiring
                .and_then(|w| w.position)
                .map(|(_, v)| rounding(v)),
            _ => None,
        }
    };
    module
        .inputs()
        .iter()
        .map(|input| moves(&input.name).unwrap_or(input.quantization_error))
        .collect()
}

/// The most rounds of re-deriving the errors on the box the last bound gives.
const LOCAL_ROUNDS: usize = 6;

/// A round that shrinks the pitch bound by less than this fraction is the last.
const LOCAL_PROGRESS: f64 = 0.01;

/// Whether the law's module runs its own position PD (its output is then the sum).
fn has_own_position(spec: &Spec, law: PitchLaw) -> bool {
    spec.controllers
        .position
        .as_ref()
        .is_some_and(|position| position.own_gains(law.name()).is_some())
}

/// Whether the law's torque is summed with the shared position PD's.
fn uses_shared_position(spec: &Spec, law: PitchLaw) -> bool {
    law != PitchLaw::PolePlacement && !has_own_position(spec, law)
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

/// The modules of `compiled` the Balancer runs every sample for `law` (not the other
/// laws', not the first-sample ones, not the shared position PD when the law has its own).
pub fn steady_modules<'a>(
    spec: &Spec,
    compiled: &'a [CompiledModule],
    law: PitchLaw,
) -> impl Iterator<Item = &'a CompiledModule> {
    let shared_position = uses_shared_position(spec, law);
    compiled.iter().filter(move |module| {
        let name = module.program().name.as_str();
        let other_law = PitchLaw::ALL
            .iter()
            .any(|other| *other != law && other.name() == name);
        !(FIRST_SAMPLE_ONLY.contains(&name)
            || other_law
            || (name == "position" && !shared_position))
    })
}

/// One module's error bounds: per output, then per state (`None` without an update).
type ModuleBounds = (Vec<f64>, Vec<Option<f64>>);

/// The sources of `law`'s firmware with each module's bounds from `bounds`.
fn placed_sources(
    spec: &Spec,
    compiled: &[CompiledModule],
    law: PitchLaw,
    bounds: &mut dyn FnMut(&CompiledModule) -> ModuleBounds,
) -> Result<Vec<ErrorSource>, String> {
    let wiring = Wiring::of(spec, compiled).map_err(|e| e.to_string())?;
    let shared_position = uses_shared_position(spec, law);
    // Only when it rounds (pole placement's torque arrives in the sum's format).
    let sum = torque_sum_source(&wiring, law, shared_position);
    let mut sources: Vec<ErrorSource> = (sum.bound > 0.0).then_some(sum).into_iter().collect();
    for module in steady_modules(spec, compiled, law) {
        let name = module.program().name.as_str();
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
        let (outputs, states) = bounds(module);
        for (output, bound) in module.outputs().iter().zip(outputs) {
            place(&output.name, bound)?;
        }
        for (state, bound) in module.states().iter().zip(states) {
            if let Some(bound) = bound {
                place(&format!("state {}", state.name), bound)?;
            }
        }
    }
    Ok(sources)
}

/// The error sources of the firmware that runs `law`: each steady module's outputs and
/// held states with their proven bounds over the declared ranges.
pub fn firmware_error_sources(
    spec: &Spec,
    compiled: &[CompiledModule],
    law: PitchLaw,
) -> Result<Vec<ErrorSource>, String> {
    placed_sources(spec, compiled, law, &mut |module| {
        (
            module.outputs().iter().map(|o| o.error_bound).collect(),
            module.states().iter().map(|s| s.update_error).collect(),
        )
    })
}

/// The box of `module`'s inputs and held states that the loop stays in when every
/// source is within `sources`: each entry of [`READS`] at its point's upright value ±
/// its steady deviation (widened by one LSB of its format, codes outward to whole
/// codes); an entry without a bounded point keeps its declared range.
pub fn steady_box(
    spec: &Spec,
    response: &ErrorResponse,
    sources: &[ErrorSource],
    module: &CompiledModule,
    law: PitchLaw,
) -> Vec<Interval> {
    let name = module.program().name.as_str();
    let key = if name == law.name() { "law" } else { name };
    let entries = module
        .inputs()
        .iter()
        .map(|i| (i.name.clone(), i.format.lsb()))
        .chain(
            module
                .states()
                .iter()
                .map(|s| (format!("state {}", s.name), s.format.lsb())),
        );
    let global = module.analysis_box();
    entries
        .zip(global)
        .map(|((entry, lsb), declared)| {
            let Some(&(_, _, points, reading)) = READS
                .iter()
                .find(|(module, what, _, _)| *module == key && *what == entry)
            else {
                return declared;
            };
            if reading == Reading::RestCommand {
                return Interval::point(0.0);
            }
            let deviation = points
                .iter()
                .find_map(|point| response.deviation(point, sources).ok());
            let Some(deviation) = deviation else {
                return declared;
            };
            let Some(radius) = deviation.bound else {
                return declared;
            };
            let sensors = &spec.sensors;
            let code = |full_scale: f64, bits: u32| {
                let lsb = model_spec::spec::adc_lsb(full_scale, bits);
                let mid = f64::from(bits.saturating_sub(1)).exp2();
                Interval {
                    lo: (mid + (deviation.upright - radius) / lsb).floor() - 1.0,
                    hi: (mid + (deviation.upright + radius) / lsb).ceil() + 1.0,
                }
            };
            let local = match reading {
                Reading::GyroCode => code(sensors.gyro.full_scale, sensors.gyro.adc_bits),
                Reading::AccelCode => code(
                    sensors.accelerometer.full_scale,
                    sensors.accelerometer.adc_bits,
                ),
                _ => Interval {
                    lo: deviation.upright - radius - lsb,
                    hi: deviation.upright + radius + lsb,
                },
            };
            local.intersect(declared).unwrap_or(declared)
        })
        .collect()
}

/// The firmware's sources of `law` re-derived on the loop's own steady box: starting from
/// the bounds over the declared ranges, each round bounds every module input's steady
/// deviation under the current sources ([`steady_box`]) and re-derives each module's errors
/// on that box ([`CompiledModule::local_error_bounds`]). The new errors are never larger,
/// so the next box lies inside the one they were derived on: a loop that stays in a box
/// has errors within the bounds derived on it, and then stays in the smaller box. Returns
/// every source of the loop (the sensors' last) and the rounds run.
pub fn steady_error_sources(
    spec: &Spec,
    gains: &LoopGains,
    compiled: &[CompiledModule],
    law: PitchLaw,
) -> Result<(Vec<ErrorSource>, ErrorResponse, usize), String> {
    let wiring = Wiring::of(spec, compiled).map_err(|e| e.to_string())?;
    let mut sources = loop_error_sources(spec, compiled, law)?;
    let response = ErrorResponse::new(spec, gains, law, &sources)?;
    let sensors = sources.len() - firmware_error_sources(spec, compiled, law)?.len();
    let pitch = |sources: &[ErrorSource]| {
        response
            .deviation("theta", sources)
            .ok()
            .and_then(|d| d.bound)
    };
    let mut rounds = 0;
    while rounds < LOCAL_ROUNDS {
        let Some(before) = pitch(&sources) else { break };
        let mut local = placed_sources(spec, compiled, law, &mut |module| {
            let own = || {
                (
                    module.outputs().iter().map(|o| o.error_bound).collect(),
                    module.states().iter().map(|s| s.update_error).collect(),
                )
            };
            let local_box = steady_box(spec, &response, &sources, module, law);
            match module.local_error_bounds(&local_box, &arriving_errors(&wiring, module, law)) {
                Ok(bounds) => (bounds.outputs, bounds.state_updates),
                Err(_) => own(),
            }
        })?;
        // Never above the last round's (each box lies inside the last).
        for (new, old) in local.iter_mut().zip(&sources) {
            new.bound = new.bound.min(old.bound);
        }
        local.extend(sources[sources.len() - sensors..].iter().cloned());
        sources = local;
        rounds += 1;
        match pitch(&sources) {
            Some(after) if after < before * (1.0 - LOCAL_PROGRESS) => {}
            _ => break,
        }
    }
    Ok((sources, response, rounds))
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
            let mut certificate = match steady_bound(spec, &gains, &modules, law) {
                Ok(certificate) => certificate,
                Err(reason) => Certificate::failed(name(law), reason),
            };
            certificate.reported_only = true;
            certificate
        })
        .collect()
}

/// `<law>.ultimate_bound` with the firmware's errors re-derived on the loop's steady box
/// ([`steady_error_sources`]); its detail says from what bound over the declared ranges.
pub fn steady_bound(
    spec: &Spec,
    gains: &LoopGains,
    modules: &[CompiledModule],
    law: PitchLaw,
) -> Result<Certificate, String> {
    let declared = loop_error_sources(spec, modules, law)?;
    let (sources, response, rounds) = steady_error_sources(spec, gains, modules, law)?;
    let mut certificate = response.ultimate_bound(&sources).certificate;
    let before = response
        .deviation("theta", &declared)
        .ok()
        .and_then(|d| d.bound);
    if let Some(before) = before {
        certificate.detail.push_str(&format!(
            "; the firmware's errors re-derived on the box the loop stays in ({rounds} rounds; with the errors over the declared ranges the sums give |θ| ≤ {:.4}°)",
            before.to_degrees()
        ));
    }
    Ok(certificate)
}

/// The firmware's error sources of every declared law, re-derived on each law's steady
/// box ([`steady_error_sources`]), as a Rust expression of type
/// `&[(&str, &str, &str, f64)]` (law, source, loop point, bound), for a runner's `main`.
pub fn error_source_table(
    spec: &Spec,
    design: &DesignReport,
    modules: &[CompiledModule],
) -> Result<String, String> {
    let kalman = design
        .kalman
        .as_ref()
        .ok_or_else(|| "the design has no Kalman filter".to_string())?;
    let gains = design::loop_gains(kalman, design.controllers.pole_placement.as_ref());
    let mut table = String::from("&[\n");
    for law in PitchLaw::declared(spec) {
        let firmware = firmware_error_sources(spec, modules, law)?.len();
        let (sources, _, _) = steady_error_sources(spec, &gains, modules, law)?;
        for source in &sources[..firmware] {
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

/// Formats from the closed-loop budget (`target.wobble_budget`) instead of the 1-LSB
/// rule: every module the rule gave 32-bit constants is compiled again with 16-bit ones,
/// and that cheaper version is kept when every declared law that runs the module keeps an
/// ultimate bound that holds and stays within `budget` (rad) with it, all the other
/// modules as they stand. Modules are tried in the firmware's order, so a module kept cheap
/// counts against the next one's trial. A module that a law without a bound runs (PID's
/// and backstepping's shared estimator) keeps the rule's formats: its cost to the loop
/// cannot be bounded. Each kept module's documentation says so, with the bounds.
pub fn budget_formats(
    spec: &Spec,
    design: &DesignReport,
    modules: &mut [CompiledModule],
    budget: f64,
) -> Result<(), CompileError> {
    let Some(kalman) = design.kalman.as_ref() else {
        return Ok(());
    };
    let gains = design::loop_gains(kalman, design.controllers.pole_placement.as_ref());
    let cheap = CompileOptions {
        lsb_target: None,
        ..CompileOptions::default()
    };
    let bound_deg = |modules: &[CompiledModule], law: PitchLaw| {
        steady_bound(spec, &gains, modules, law)
            .ok()
            .filter(|certificate| certificate.holds)
            .and_then(|certificate| certificate.theta_bound_deg)
    };
    let within = |deg: &Option<f64>| deg.is_some_and(|deg| deg.to_radians() <= budget);
    // Larger errors never shrink a bound: a law outside the budget with the rule's formats
    // stays outside with cheaper ones, and so do the modules it runs.
    let outside: Vec<PitchLaw> = PitchLaw::declared(spec)
        .into_iter()
        .filter(|&law| !within(&bound_deg(modules, law)))
        .collect();
    for index in 0..modules.len() {
        if !modules[index].options().wide_constants {
            continue;
        }
        let name = modules[index].program().name.clone();
        let laws: Vec<PitchLaw> = PitchLaw::declared(spec)
            .into_iter()
            .filter(|&law| steady_modules(spec, modules, law).any(|m| m.program().name == name))
            .collect();
        if laws.is_empty() || laws.iter().any(|law| outside.contains(law)) {
            continue;
        }
        let mut program = modules[index].program().clone();
        let rule = std::mem::replace(&mut modules[index], compile(&program, &cheap)?);
        let bounds: Vec<Option<f64>> = laws.iter().map(|&law| bound_deg(modules, law)).collect();
        if !bounds.iter().all(within) {
            modules[index] = rule;
            continue;
        }
        let kept: Vec<String> = laws
            .iter()
            .zip(&bounds)
            .map(|(law, deg)| format!("{}.ultimate_bound {:.4}°", law.name(), deg.unwrap_or(0.0)))
            .collect();
        program.doc.push_str(&format!(
            " Its constants are 16-bit, chosen by the closed-loop budget (target.wobble_budget = {:.4}°) over the 1-LSB rule's 32-bit ones: with them {}.",
            budget.to_degrees(),
            kept.join(", ")
        ));
        modules[index] = compile(&program, &cheap)?;
    }
    Ok(())
}
