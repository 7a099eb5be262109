//! The compiler's interpreter ([`CompiledModule::run`]) is bit-exact with the emitted code
//! as rustc compiles it: every module of the bundled firmware (the `generated` crate, built
//! by the proc-macro, through its `harness` entry points) against the interpreter of the
//! same compiled module, on the same raw words. This is what lets the error-bound sweeps of
//! `firmware_bounds.rs`, which run the interpreter, speak for the firmware.
//!
//! Inputs and states are drawn over their whole integer types (so the clamps to the
//! declared ranges are exercised), with the type's extremes, zero and the declared raw
//! bounds mixed in; stateful modules run as sequences, the state carried from step to step.
//! `TWSBR_AGREEMENT_STEPS` sets the steps per module (default 20 000).

mod fixed_common;

use codegen::fixed::{CompiledModule, Format};
use fixed_common::Rng;

fn steps() -> usize {
    std::env::var("TWSBR_AGREEMENT_STEPS")
        .ok()
        .and_then(|value| value.parse().ok())
        .unwrap_or(20_000)
}

/// A raw word of `format`'s type: one in four draws is a special value.
fn word(rng: &mut Rng, format: Format, declared: (i64, i64)) -> i32 {
    let (lo, hi) = match (format.signed, format.bits) {
        (true, 16) => (i64::from(i16::MIN), i64::from(i16::MAX)),
        (false, 16) => (0, i64::from(u16::MAX)),
        _ => (i64::from(i32::MIN), i64::from(i32::MAX)),
    };
    let value = match rng.integer(0, 7) {
        0 => [lo, hi, 0, declared.0, declared.1][rng.integer(0, 4) as usize],
        1 => declared.0 + rng.integer(-2, 2),
        2 => declared.1 + rng.integer(-2, 2),
        _ => rng.integer(lo, hi),
    };
    value.clamp(lo, hi) as i32
}

fn compiled_modules() -> Vec<CompiledModule> {
    let spec = match model_spec::Spec::bundled() {
        Ok(spec) => spec,
        Err(diagnostics) => panic!("bundled spec:\n{diagnostics}"),
    };
    match codegen::generate::generate(&spec) {
        Ok(firmware) => firmware.modules,
        Err(error) => panic!("generate: {error}"),
    }
}

#[test]
fn the_interpreter_is_bit_exact_with_the_emitted_modules() {
    let modules = compiled_modules();
    assert_eq!(
        modules.len(),
        generated::HARNESS.len(),
        "every module has a harness entry"
    );
    let steps = steps();
    for (index, module) in modules.iter().enumerate() {
        let name = &module.program().name;
        let Some((_, emitted)) = generated::HARNESS.iter().find(|(n, _)| n == name) else {
            panic!("{name} has no harness entry")
        };
        let mut rng = Rng::new(0xb17e + index as u64);
        let mut interpreted_state = module.initial_states();
        let mut emitted_state = interpreted_state.clone();
        let mut emitted_out = vec![0; module.outputs().len()];
        for step in 0..steps {
            // Every 64 steps, jump the state anywhere (a sequence alone stays near its orbit).
            if step % 64 == 63 {
                for (j, info) in module.states().iter().enumerate() {
                    let value = word(
                        &mut rng,
                        info.format,
                        (i64::from(info.raw_min), i64::from(info.raw_max)),
                    );
                    interpreted_state[j] = value;
                    emitted_state[j] = value;
                }
            }
            let inputs: Vec<i32> = module
                .inputs()
                .iter()
                .map(|info| word(&mut rng, info.format, (info.raw_min, info.raw_max)))
                .collect();
            let interpreted = module.run(&mut interpreted_state, &inputs);
            emitted(&mut emitted_state, &inputs, &mut emitted_out);
            assert_eq!(
                interpreted, emitted_out,
                "{name}, step {step}: outputs differ for inputs {inputs:?}"
            );
            assert_eq!(
                interpreted_state, emitted_state,
                "{name}, step {step}: next states differ for inputs {inputs:?}"
            );
        }
        println!("{name}: {steps} steps bit-exact");
    }
}
