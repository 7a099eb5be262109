//! The fixed-point modules against their real-valued laws: for every test program, every
//! corner of the input × state box plus 10⁵ random points, the interpreter's outputs and
//! next states stay within the compiler's error bounds; for the linear laws the bounds are
//! within 4× of what is observed. Also: trajectory bounds over long runs, the 1-LSB
//! arithmetic of the linear feedback, and extreme raw inputs.

mod fixed_common;

use codegen::fixed::{CompiledModule, StateErrorBound};
use fixed_common::{Rng, cases, compiled, deviation, kalman2, linear_feedback, sweep};

const SAMPLES: usize = 100_000;

fn ratio(bound: f64, observed: f64) -> f64 {
    if observed > 0.0 {
        bound / observed
    } else {
        f64::INFINITY
    }
}

#[test]
fn every_program_stays_within_its_bounds() {
    println!(
        "{:<16} {:<12} {:<14} {:>10} {:>10} {:>6} {:>10} {:>10} {:>6}",
        "program",
        "value",
        "format",
        "bound",
        "observed",
        "ratio",
        "arith bnd",
        "arith obs",
        "ratio"
    );
    for (seed, case) in cases().into_iter().enumerate() {
        let module = compiled(&case.program);
        let observed = sweep(&module, SAMPLES, seed as u64 + 1);
        assert!(observed.points >= SAMPLES);
        for (k, info) in module.outputs().iter().enumerate() {
            let (bound, seen) = (info.error_bound, observed.outputs[k]);
            let (arith_bound, arith_seen) = (info.arithmetic_error_bound, observed.arithmetic[k]);
            println!(
                "{:<16} {:<12} {:<14} {:>10.3e} {:>10.3e} {:>6.2} {:>10.3e} {:>10.3e} {:>6.2}",
                module.program().name,
                info.name,
                info.format.to_string(),
                bound,
                seen,
                ratio(bound, seen),
                arith_bound,
                arith_seen,
                ratio(arith_bound, arith_seen)
            );
            assert!(
                seen <= bound,
                "{}.{}: observed {seen:e} > bound {bound:e}",
                module.program().name,
                info.name
            );
            assert!(
                arith_seen <= arith_bound,
                "{}.{}: arithmetic {arith_seen:e} > bound {arith_bound:e}",
                module.program().name,
                info.name
            );
            if case.linear {
                assert!(
                    bound <= 4.0 * seen,
                    "{}.{}: bound {bound:e} is more than 4x the observed {seen:e}",
                    module.program().name,
                    info.name
                );
            }
        }
        for (j, info) in module.states().iter().enumerate() {
            let Some(bound) = info.update_error else {
                continue;
            };
            let seen = observed.states[j];
            println!(
                "{:<16} {:<12} {:<14} {:>10.3e} {:>10.3e} {:>6.2}",
                module.program().name,
                format!("{}'", info.name),
                info.format.to_string(),
                bound,
                seen,
                ratio(bound, seen)
            );
            assert!(
                seen <= bound,
                "{}.{}': observed {seen:e} > bound {bound:e}",
                module.program().name,
                info.name
            );
            if case.linear {
                assert!(
                    bound <= 4.0 * seen,
                    "{}.{}': bound {bound:e} vs observed {seen:e}",
                    module.program().name,
                    info.name
                );
            }
        }
    }
}

#[test]
fn linear_feedback_arithmetic_is_within_one_lsb() {
    let module = compiled(&linear_feedback());
    let output = &module.outputs()[0];
    let lsb = output.format.lsb();
    assert!(
        output.arithmetic_error_bound <= lsb,
        "arithmetic bound {:e} exceeds one LSB {lsb:e}",
        output.arithmetic_error_bound
    );
    let observed = sweep(&module, SAMPLES, 99);
    println!(
        "u {}: arithmetic bound {:.3e}, observed {:.3e}, 1 LSB {:.3e}",
        output.format, output.arithmetic_error_bound, observed.arithmetic[0], lsb
    );
    assert!(observed.arithmetic[0] <= lsb);
}

/// Runs the module and the real law side by side from their initial states.
fn trajectory(module: &CompiledModule, steps: usize, seed: u64) -> (Vec<f64>, Vec<f64>) {
    let program = module.program();
    let mut rng = Rng::new(seed);
    let mut held = module.initial_states();
    let mut real: Vec<f64> = program.states.iter().map(|s| s.initial).collect();
    let mut worst_outputs = vec![0.0f64; program.outputs.len()];
    let mut worst_states = vec![0.0f64; program.states.len()];
    for _ in 0..steps {
        let inputs: Vec<f64> = program
            .inputs
            .iter()
            .map(|i| rng.uniform(i.range.lo, i.range.hi))
            .collect();
        let raw: Vec<i32> = inputs
            .iter()
            .enumerate()
            .map(|(i, &x)| module.quantize_input(i, x))
            .collect();
        let outputs = module.run(&mut held, &raw);
        let law = match program.eval(&inputs, &real) {
            Ok(law) => law,
            Err(error) => panic!("{error}"),
        };
        for (k, &o) in outputs.iter().enumerate() {
            worst_outputs[k] =
                worst_outputs[k].max(deviation(module.to_real(k, o), law.outputs[k]));
        }
        real = law.next_states;
        for (j, &h) in held.iter().enumerate() {
            worst_states[j] = worst_states[j].max(deviation(module.state_to_real(j, h), real[j]));
        }
    }
    (worst_outputs, worst_states)
}

#[test]
fn kalman_trajectories_stay_within_the_invariant_bounds() {
    let module = compiled(&kalman2());
    let (outputs, states) = trajectory(&module, 20_000, 7);
    for (j, info) in module.states().iter().enumerate() {
        let StateErrorBound::Invariant(bound) = info.trajectory else {
            panic!("{}: no invariant bound", info.name);
        };
        println!(
            "state {}: invariant {bound:.3e}, observed {:.3e}, ratio {:.2}",
            info.name,
            states[j],
            ratio(bound, states[j])
        );
        assert!(states[j] <= bound);
    }
    for (k, info) in module.outputs().iter().enumerate() {
        let Some(bound) = info.steady_error_bound else {
            panic!("{}: no trajectory bound", info.name);
        };
        println!(
            "output {}: trajectory bound {bound:.3e}, observed {:.3e}, ratio {:.2}",
            info.name,
            outputs[k],
            ratio(bound, outputs[k])
        );
        assert!(outputs[k] <= bound);
    }
}

#[test]
fn integrators_report_one_step_bounds_only() {
    let module = compiled(&fixed_common::integrator());
    let info = &module.states()[0];
    assert_eq!(info.trajectory, StateErrorBound::OneStepOnly);
    assert_eq!(info.format.bits, 32);
    assert_eq!(module.outputs()[0].steady_error_bound, None);
    // Stateless programs: the trajectory bound is the one-step bound.
    let stateless = compiled(&linear_feedback());
    let output = &stateless.outputs()[0];
    assert_eq!(output.steady_error_bound, Some(output.error_bound));
}

/// Raw values at and around the extremes of a field's type.
fn extremes(bits: u32, unsigned: bool) -> Vec<i32> {
    match (bits, unsigned) {
        (16, false) => vec![i32::from(i16::MIN), -1, 0, 1, i32::from(i16::MAX)],
        (16, true) => vec![0, 1, 32768, 65534, 65535],
        (_, false) => vec![i32::MIN, -1, 0, 1, i32::MAX],
        (_, true) => vec![0, 1, i32::MAX, -2, -1],
    }
}

#[test]
fn extreme_raw_inputs_and_states_never_overflow() {
    for case in cases() {
        let module = compiled(&case.program);
        let mut axes: Vec<Vec<i32>> = module
            .inputs()
            .iter()
            .map(|i| extremes(i.format.bits, !i.format.signed))
            .collect();
        axes.extend(
            module
                .states()
                .iter()
                .map(|s| extremes(s.format.bits, false)),
        );
        let total: usize = axes.iter().map(Vec::len).product();
        let inputs = module.inputs().len();
        for mut index in 0..total {
            let mut point = Vec::new();
            for axis in &axes {
                point.push(axis[index % axis.len()]);
                index /= axis.len();
            }
            let mut states = point[inputs..].to_vec();
            let outputs = module.run(&mut states, &point[..inputs]);
            for (k, (&raw, info)) in outputs.iter().zip(module.outputs()).enumerate() {
                let format = info.format;
                assert!(i64::from(raw) >= format.raw_min() && i64::from(raw) <= format.raw_max());
                // Clamping maps every raw input to a point of the box, so the output is in
                // its proven range up to its error bound.
                let value = module.to_real(k, raw);
                let slack = info.arithmetic_error_bound * (1.0 + 1e-9);
                assert!(
                    value >= info.range.lo - slack && value <= info.range.hi + slack,
                    "{}.{}: {value} outside {} ± {slack:e} at raw {point:?}",
                    module.program().name,
                    info.name,
                    info.range
                );
            }
            for (j, (&raw, info)) in states.iter().zip(module.states()).enumerate() {
                assert!(
                    raw >= info.raw_min && raw <= info.raw_max,
                    "state {j} left its range"
                );
            }
        }
    }
}
