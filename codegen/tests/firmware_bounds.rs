//! Every module of the bundled firmware against its real-valued law, over its declared
//! input box and state ranges: every corner, then random points (`TWSBR_MODULE_POINTS`,
//! default 20 000; `.ci/run` runs 10^6 per module in release). The observed error never
//! exceeds the reported bound, and the table of bound vs observed maximum is printed.
//!
//! For the linear parts (pole placement, the position and yaw PDs, the torque split) it also
//! prints the arithmetic error (against the law at the quantized inputs) in LSBs of the
//! output format. The acceptance target is one LSB; pole placement and yaw are at about 1.2
//! today, because their 16-bit gains are rounded and the position and heading errors span
//! wide ranges. The test asserts the proven bounds, and reports the LSB figure as it is.

mod fixed_common;

use codegen::firmware::firmware;
use codegen::fixed::{CompileOptions, CompiledModule, compile};
use model_spec::Spec;

fn modules() -> Vec<CompiledModule> {
    let spec = match Spec::bundled() {
        Ok(spec) => spec,
        Err(diagnostics) => panic!("bundled spec:\n{diagnostics}"),
    };
    let report = design::design(&spec);
    let programs = match firmware(&spec, &report) {
        Ok(firmware) => firmware.programs,
        Err(error) => panic!("firmware: {error}"),
    };
    programs
        .iter()
        .map(
            |program| match compile(program, &CompileOptions::default()) {
                Ok(module) => module,
                Err(error) => panic!("{}: {error}", program.name),
            },
        )
        .collect()
}

fn points() -> usize {
    std::env::var("TWSBR_MODULE_POINTS")
        .ok()
        .and_then(|value| value.parse().ok())
        .unwrap_or(20_000)
}

#[test]
fn every_bundled_module_compiles_with_finite_bounds() {
    let modules = modules();
    assert!(modules.len() >= 10, "{} modules", modules.len());
    for module in &modules {
        assert!(
            !module.outputs().is_empty(),
            "{} has no output",
            module.program().name
        );
        for output in module.outputs() {
            assert!(
                output.error_bound.is_finite(),
                "{}.{}: infinite bound",
                module.program().name,
                output.name
            );
        }
    }
}

const LINEAR: [&str; 4] = ["pole_placement", "position", "yaw", "torque_split"];

#[test]
fn every_output_stays_within_its_bound_over_its_input_box() {
    let samples = points();
    let mut failures = Vec::new();
    println!(
        "{:<28} {:>10} {:>10} {:>7}   {:>10} {:>10} {:>9}",
        "module.output", "bound", "observed", "ratio", "arith bnd", "arith obs", "LSB"
    );
    for (index, module) in modules().iter().enumerate() {
        let observed = fixed_common::sweep(module, samples, 0x5eed + index as u64);
        for (k, output) in module.outputs().iter().enumerate() {
            let name = format!("{}.{}", module.program().name, output.name);
            let seen = observed.outputs[k];
            let arithmetic = observed.arithmetic[k];
            let lsb = output.format.lsb();
            println!(
                "{name:<28} {:>10.3e} {:>10.3e} {:>7.2}   {:>10.3e} {:>10.3e} {:>9.2e}",
                output.error_bound,
                seen,
                output.error_bound / seen.max(f64::MIN_POSITIVE),
                output.arithmetic_error_bound,
                arithmetic,
                lsb
            );
            if seen > output.error_bound {
                failures.push(format!(
                    "{name}: observed {seen:e} > bound {:e}",
                    output.error_bound
                ));
            }
            if arithmetic > output.arithmetic_error_bound {
                failures.push(format!(
                    "{name}: arithmetic {arithmetic:e} > bound {:e}",
                    output.arithmetic_error_bound
                ));
            }
            if LINEAR.contains(&module.program().name.as_str()) {
                println!(
                    "  linear part: arithmetic error {:.2} LSB of {}",
                    arithmetic / lsb,
                    output.format
                );
            }
        }
        println!("  ({} points)", observed.points);
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}
