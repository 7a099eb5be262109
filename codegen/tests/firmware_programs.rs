//! The real-valued firmware programs of the bundled spec: they evaluate, and their laws do
//! what the paper's derivations say they do.

use codegen::firmware::firmware;
use codegen::program::Program;
use model_spec::Spec;

fn bundled() -> Spec {
    match Spec::bundled() {
        Ok(spec) => spec,
        Err(diagnostics) => panic!("bundled spec:\n{diagnostics}"),
    }
}

fn programs() -> Vec<Program> {
    let spec = bundled();
    let report = design::design(&spec);
    match firmware(&spec, &report) {
        Ok(firmware) => firmware.programs,
        Err(error) => panic!("firmware: {error}"),
    }
}

fn program<'a>(programs: &'a [Program], name: &str) -> &'a Program {
    match programs.iter().find(|p| p.name == name) {
        Some(program) => program,
        None => panic!("no program {name}"),
    }
}

/// The bundled spec's pitch dynamics θ̈(θ, θ̇, C), evaluated directly from the spec.
fn theta_ddot(spec: &Spec, theta: f64, theta_dot: f64, torque: f64) -> f64 {
    let Some(index) = spec.state_index("theta_dot") else {
        panic!("no theta_dot")
    };
    let expanded = spec.expand(&spec.states[index].derivative);
    let env = |name: &str| match name {
        "theta" => Some(theta),
        "theta_dot" => Some(theta_dot),
        "C" => Some(torque),
        _ => spec.parameter(name).or(Some(0.0)),
    };
    match expanded.eval(&env) {
        Ok(value) => value,
        Err(error) => panic!("dynamics: {error}"),
    }
}

#[test]
fn every_module_of_the_bundled_spec_is_written_and_evaluates_at_its_centre() {
    let programs = programs();
    let names: Vec<&str> = programs.iter().map(|p| p.name.as_str()).collect();
    for expected in [
        "accel_angle",
        "kalman_init",
        "kalman",
        "odometry",
        "pole_placement",
        "position",
        "pid",
        "backstepping",
        "sliding_mode",
        "yaw",
        "torque_split",
    ] {
        assert!(
            names.contains(&expected),
            "missing module {expected}: {names:?}"
        );
    }
    for program in &programs {
        let inputs: Vec<f64> = program.inputs.iter().map(|i| i.range.mid()).collect();
        let states: Vec<f64> = program.states.iter().map(|s| s.initial).collect();
        match program.eval(&inputs, &states) {
            Ok(evaluation) => assert_eq!(evaluation.outputs.len(), program.outputs.len()),
            Err(error) => panic!("{} does not evaluate: {error}", program.name),
        }
    }
}

#[test]
fn backstepping_and_sliding_mode_impose_the_designed_closed_loop_where_unsaturated() {
    let spec = bundled();
    let programs = programs();
    let backstepping = program(&programs, "backstepping");
    let sliding = program(&programs, "sliding_mode");
    let Some(bs) = spec.controllers.backstepping.clone() else {
        panic!("no backstepping")
    };
    let Some(sm) = spec.controllers.sliding_mode.clone() else {
        panic!("no sliding mode")
    };
    let mut checked = 0;
    for i in 0..21 {
        for j in 0..21 {
            let theta = -0.3 + 0.03 * f64::from(i);
            let theta_dot = -1.0 + 0.1 * f64::from(j);
            let z1 = 0.01;
            let Ok(out) = backstepping.eval(&[theta, theta_dot, 0.0], &[z1]) else {
                panic!("eval")
            };
            let torque = out.outputs[0];
            if torque.abs() < 4.99 {
                // θ̈ must equal (1 + c1 − k1²)·e1 + (k1 + k2)·e2 − k1·c1·z1, the law's design.
                let e1 = -theta;
                let e2 = bs.k1 * e1 + bs.c1 * z1 - theta_dot;
                let wanted =
                    (1.0 + bs.c1 - bs.k1 * bs.k1) * e1 + (bs.k1 + bs.k2) * e2 - bs.k1 * bs.c1 * z1;
                let got = theta_ddot(&spec, theta, theta_dot, torque);
                assert!(
                    (got - wanted).abs() < 1e-9 * wanted.abs().max(1.0),
                    "backstepping at ({theta}, {theta_dot}): {got} vs {wanted}"
                );
                checked += 1;
            }
            let Ok(out) = sliding.eval(&[theta, theta_dot, 0.0], &[]) else {
                panic!("eval")
            };
            let torque = out.outputs[0];
            if torque.abs() < 4.99 {
                // dS/dt = τ·ë + ė with ë = −θ̈, ė = −θ̇ must equal −K·sat(S).
                let s = sm.tau * (-theta_dot) - theta;
                let wanted = -sm.k * s.clamp(-sm.sat_limit, sm.sat_limit);
                let got = sm.tau * (-theta_ddot(&spec, theta, theta_dot, torque)) - theta_dot;
                assert!(
                    (got - wanted).abs() < 1e-9 * wanted.abs().max(1.0),
                    "sliding at ({theta}, {theta_dot}): {got} vs {wanted}"
                );
                checked += 1;
            }
        }
    }
    assert!(checked > 100, "only {checked} unsaturated points checked");
}

/// What the accelerometer of the free robot reads at pitch θ, at rest (θ̇ = 0) with no
/// torque: the base then accelerates by the spec's ẍ = f3(θ), and a_x = g·sinθ − ẍ·cosθ,
/// a_z = g·cosθ + ẍ·sinθ. Returned as the ADC codes of the bundled accelerometer.
fn accelerometer_codes(spec: &Spec, theta: f64) -> [f64; 2] {
    let Some(index) = spec.state_index("x_dot") else {
        panic!("no x_dot")
    };
    let expanded = spec.expand(&spec.states[index].derivative);
    let env = |name: &str| match name {
        "theta" => Some(theta),
        "theta_dot" | "C" => Some(0.0),
        _ => spec.parameter(name).or(Some(0.0)),
    };
    let Ok(x_ddot) = expanded.eval(&env) else {
        panic!("x_dot dynamics")
    };
    let g = 9.8;
    let (ax, az) = (
        g * theta.sin() - x_ddot * theta.cos(),
        g * theta.cos() + x_ddot * theta.sin(),
    );
    let code = |a: f64| (a / 19.6 * 512.0 + 512.0).round();
    [code(ax), code(az)]
}

#[test]
fn the_first_sample_estimate_solves_the_compensated_reading_at_rest() {
    let spec = bundled();
    let programs = programs();
    let angle = program(&programs, "accel_angle");
    let init = program(&programs, "kalman_init");
    for degrees in [-20.0f64, -5.0, 0.0, 5.0, 20.0] {
        let theta = degrees.to_radians();
        let [ax, az] = accelerometer_codes(&spec, theta);
        let Ok(raw) = angle.eval(&[ax, az], &[]) else {
            panic!("eval")
        };
        let Ok(out) = init.eval(&raw.outputs, &[]) else {
            panic!("eval")
        };
        // The ADC codes quantize the reading to 0.038 m/s²; allow what that moves the angle.
        assert!(
            (out.outputs[0] - theta).abs() < 0.01,
            "θ_init = {} for θ = {theta}",
            out.outputs[0]
        );
    }
}

#[test]
fn the_kalman_filter_tracks_the_compensated_angle_of_the_free_robot() {
    let spec = bundled();
    let programs = programs();
    let kalman = program(&programs, "kalman");
    let theta = 0.1f64;
    let [ax, az] = accelerometer_codes(&spec, theta);
    // Gyro at rest (code 512), previous torque 0, filter started at the true angle.
    let mut states = vec![theta, 0.0];
    let mut estimate = 0.0;
    for _ in 0..400 {
        let Ok(out) = kalman.eval(&[512.0, ax, az, 0.0], &states) else {
            panic!("eval")
        };
        estimate = out.outputs[0];
        // Hold the robot's true state still (θ̇ = 0): only the estimate evolves.
        states = out.next_states;
    }
    assert!(
        (estimate - theta).abs() < 0.01,
        "θ̂ = {estimate} for θ = {theta}"
    );
}

/// Compiles one module of the bundled firmware.
fn compiled(name: &str) -> codegen::fixed::CompiledModule {
    let programs = programs();
    match codegen::fixed::compile(program(&programs, name), &Default::default()) {
        Ok(module) => module,
        Err(error) => panic!("{name}: {error}"),
    }
}

#[test]
fn each_pole_placement_gain_is_held_by_its_name() {
    let spec = bundled();
    let report = design::design(&spec);
    let Some(gains) = report.controllers.pole_placement.as_ref() else {
        panic!("no pole-placement gain")
    };
    let module = compiled("pole_placement");
    for (name, &k) in ["K_THETA", "K_THETA_DOT", "K_X", "K_X_DOT"]
        .iter()
        .zip(&gains.k)
    {
        let held = module.held(name);
        assert_eq!(held.len(), 1, "{name}: {held:?}");
        let lsb = held[0].format.lsb();
        assert!(
            (held[0].value() - k).abs() <= lsb / 2.0,
            "{name} = {k} held as {} ({:?})",
            held[0].value(),
            held[0]
        );
    }
    assert!(module.held("NOT_A_GAIN").is_empty());
}

#[test]
fn a_negated_constant_keeps_its_name() {
    // The position PD clamps to [-POSITION_CLAMP, POSITION_CLAMP]: both bounds are held,
    // the lower one as the negation of the same constant.
    let module = compiled("position");
    let held = module.held("POSITION_CLAMP");
    let negations: Vec<bool> = held.iter().map(|h| h.negated).collect();
    assert!(
        negations.contains(&true) && negations.contains(&false),
        "{held:?}"
    );
    let value = held[0].value();
    assert!(held.iter().all(|h| h.value() == value), "{held:?}");
}

#[test]
fn a_balancer_that_cannot_be_wired_is_an_error_not_code() {
    use codegen::balancer::{WiringError, balancer_module};
    let spec = bundled();
    assert_eq!(
        balancer_module(&spec, &[]).err(),
        Some(WiringError::NoPitchLaw)
    );
    let law = compiled("pole_placement");
    assert_eq!(
        balancer_module(&spec, std::slice::from_ref(&law)).err(),
        Some(WiringError::MissingModule("kalman".into()))
    );
}
