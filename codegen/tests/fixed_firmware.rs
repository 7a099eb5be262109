//! Every firmware program of the bundled spec compiles, and on random points of its box
//! (plus every corner) the interpreter stays within the reported bounds.

mod fixed_common;

use codegen::fixed::{CompileOptions, StateErrorBound, compile};
use fixed_common::sweep;

#[test]
fn the_bundled_firmware_compiles_within_its_bounds() {
    let spec = match model_spec::Spec::bundled() {
        Ok(spec) => spec,
        Err(diagnostics) => panic!("bundled spec:\n{diagnostics}"),
    };
    let report = design::design(&spec);
    let firmware = match codegen::firmware::firmware(&spec, &report) {
        Ok(firmware) => firmware,
        Err(error) => panic!("firmware: {error}"),
    };
    assert!(!firmware.programs.is_empty());
    for (seed, program) in firmware.programs.iter().enumerate() {
        let module = match compile(program, &CompileOptions::default()) {
            Ok(module) => module,
            Err(error) => panic!("{error}"),
        };
        let observed = sweep(&module, 20_000, seed as u64 + 100);
        for (k, info) in module.outputs().iter().enumerate() {
            println!(
                "{:<14} {:<10} {:<13} bound {:>9.3e} observed {:>9.3e} | arithmetic {:>9.3e} observed {:>9.3e} | trajectory {}",
                program.name,
                info.name,
                info.format.to_string(),
                info.error_bound,
                observed.outputs[k],
                info.arithmetic_error_bound,
                observed.arithmetic[k],
                info.steady_error_bound
                    .map_or("one step only".to_string(), |e| format!("{e:.3e}"))
            );
            assert!(
                observed.outputs[k] <= info.error_bound,
                "{}.{}",
                program.name,
                info.name
            );
            assert!(
                observed.arithmetic[k] <= info.arithmetic_error_bound,
                "{}.{}",
                program.name,
                info.name
            );
        }
        for (j, info) in module.states().iter().enumerate() {
            let trajectory = match info.trajectory {
                StateErrorBound::Invariant(e) => format!("{e:.3e}"),
                StateErrorBound::OneStepOnly => "one step only".to_string(),
            };
            println!(
                "{:<14} {:<10} {:<13} update {:>9.3e} observed {:>9.3e} | trajectory {trajectory}",
                program.name,
                format!("{}'", info.name),
                info.format.to_string(),
                info.update_error.unwrap_or(0.0),
                observed.states[j]
            );
            if let Some(bound) = info.update_error {
                assert!(
                    observed.states[j] <= bound,
                    "{}.{}'",
                    program.name,
                    info.name
                );
            }
        }
    }
}
