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
    let Some(index) = spec.state_index("theta_dot") else { panic!("no theta_dot") };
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
        assert!(names.contains(&expected), "missing module {expected}: {names:?}");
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
    let Some(bs) = spec.controllers.backstepping.clone() else { panic!("no backstepping") };
    let Some(sm) = spec.controllers.sliding_mode.clone() else { panic!("no sliding mode") };
    let mut checked = 0;
    for i in 0..21 {
        for j in 0..21 {
            let theta = -0.3 + 0.03 * f64::from(i);
            let theta_dot = -1.0 + 0.1 * f64::from(j);
            let z1 = 0.01;
            let Ok(out) = backstepping.eval(&[theta, theta_dot, 0.0], &[z1]) else { panic!("eval") };
            let torque = out.outputs[0];
            if torque.abs() < 4.99 {
                // θ̈ must equal (1 + c1 − k1²)·e1 + (k1 + k2)·e2 − k1·c1·z1, the law's design.
                let e1 = -theta;
                let e2 = bs.k1 * e1 + bs.c1 * z1 - theta_dot;
                let wanted = (1.0 + bs.c1 - bs.k1 * bs.k1) * e1 + (bs.k1 + bs.k2) * e2 - bs.k1 * bs.c1 * z1;
                let got = theta_ddot(&spec, theta, theta_dot, torque);
                assert!(
                    (got - wanted).abs() < 1e-9 * wanted.abs().max(1.0),
                    "backstepping at ({theta}, {theta_dot}): {got} vs {wanted}"
                );
                checked += 1;
            }
            let Ok(out) = sliding.eval(&[theta, theta_dot, 0.0], &[]) else { panic!("eval") };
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

#[test]
fn the_kalman_filter_at_rest_converges_to_the_true_angle() {
    let programs = programs();
    let kalman = program(&programs, "kalman");
    // At rest tilted by 0.1 rad: a_x = −g·sin θ, a_z = g·cos θ, and the gyro reads 0.
    let full_scale = 19.6;
    let code = |a: f64| (a / full_scale * 512.0 + 512.0).round();
    let inputs = [512.0, code(-9.8 * 0.1f64.sin()), code(9.8 * 0.1f64.cos())];
    let mut states = vec![0.0, 0.0];
    let mut theta = 0.0;
    for _ in 0..2000 {
        let Ok(out) = kalman.eval(&inputs, &states) else { panic!("eval") };
        theta = out.outputs[0];
        states = out.next_states;
    }
    // The codes quantize the accelerations to 0.038 m/s², about 0.004 rad of angle.
    assert!((theta - 0.1).abs() < 0.01, "θ̂ = {theta} after 10 s at rest");
}
