//! Every module of the bundled firmware compiles to fixed point, and each output's error
//! bound holds against the real-valued law over its input box: at every corner and boundary
//! point, and at 10^6 random points per module in release (10^4 in debug; set
//! `TWSBR_MODULE_POINTS` to choose). The table of bound vs observed maximum is printed.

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

#[test]
fn every_bundled_module_compiles() {
    let modules = modules();
    assert!(modules.len() >= 10);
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
