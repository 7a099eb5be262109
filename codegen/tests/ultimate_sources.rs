//! The firmware's error sources for the ultimate bound, on every bundled robot: every output
//! and held state of every module the Balancer runs each sample for a law is placed in
//! design's implemented loop (none is left out, none lands on a point the loop lacks), and
//! the runner's table carries the same sources.

mod fixed_common;

use std::path::Path;

use codegen::generate::compile_firmware;
use codegen::ultimate::{
    error_source_table, firmware_error_sources, loop_error_sources, steady_box,
    steady_error_sources, steady_modules, ultimate_bounds,
};
use design::implemented::PitchLaw;
use model_spec::Spec;

fn bundled_robots() -> Vec<Spec> {
    let directory = Path::new(env!("CARGO_MANIFEST_DIR")).join("../model-spec/robots");
    let mut paths: Vec<_> = std::fs::read_dir(&directory)
        .unwrap_or_else(|e| panic!("cannot list {}: {e}", directory.display()))
        .filter_map(|entry| entry.ok().map(|e| e.path()))
        .filter(|path| path.extension().is_some_and(|ext| ext == "toml"))
        .collect();
    paths.sort();
    assert!(paths.len() >= 2, "bundled robots: {paths:?}");
    paths
        .iter()
        .map(|path| Spec::load(path).unwrap_or_else(|d| panic!("{}:\n{d}", path.display())))
        .collect()
}

#[test]
fn every_steady_module_output_and_held_state_is_placed_in_the_implemented_loop() {
    for spec in bundled_robots() {
        let design = design::design(&spec);
        let modules = compile_firmware(&spec, &design).expect("the firmware compiles");
        let table = error_source_table(&spec, &design, &modules).expect("every source is placed");
        for law in PitchLaw::declared(&spec) {
            let sources = firmware_error_sources(&spec, &modules, law).expect("placed");
            // The law's own module and the estimator's are among them.
            for module in [law.name(), "kalman", "odometry", "torque_split"] {
                assert!(
                    sources
                        .iter()
                        .any(|s| s.name.starts_with(&format!("{module}."))),
                    "{}: {law:?} has no source of {module}: {sources:?}",
                    spec.robot.name
                );
            }
            // No other law's module, and none that runs only at the first sample.
            for source in &sources {
                let module = source.name.split('.').next().unwrap_or_default();
                let other_law = PitchLaw::ALL
                    .iter()
                    .any(|other| *other != law && other.name() == module);
                assert!(
                    !other_law && module != "kalman_init" && module != "accel_angle",
                    "{}: {law:?} carries {}",
                    spec.robot.name,
                    source.name
                );
                assert!(source.bound > 0.0 && source.bound.is_finite(), "{source:?}");
                assert!(table.contains(&format!("{:?}, {:?}", source.name, source.at)));
            }
        }
        // Every certificate is computed (none refused for a source the loop lacks).
        for certificate in ultimate_bounds(&spec, &design) {
            assert!(
                !certificate.detail.contains("does not have"),
                "{}: {}",
                certificate.name,
                certificate.detail
            );
            assert!(certificate.reported_only);
        }
    }
}

#[test]
fn the_errors_re_derived_on_the_steady_box_hold_there_and_never_grow() {
    for spec in bundled_robots() {
        let robot = spec.robot.name.clone();
        let design = design::design(&spec);
        let modules = compile_firmware(&spec, &design).expect("the firmware compiles");
        let kalman = design.kalman.as_ref().expect("a Kalman filter");
        let gains = design::loop_gains(kalman, design.controllers.pole_placement.as_ref());
        let law = PitchLaw::PolePlacement;
        let declared = loop_error_sources(&spec, &modules, law).expect("placed");
        let (steady, response, rounds) =
            steady_error_sources(&spec, &gains, &modules, law).expect("re-derived");
        assert!(rounds >= 1, "{robot}: no round");
        // The same sources at the same points, none larger, the pitch bound smaller.
        assert_eq!(steady.len(), declared.len());
        for (new, old) in steady.iter().zip(&declared) {
            assert_eq!((&new.name, &new.at), (&old.name, &old.at));
            assert!(new.bound <= old.bound, "{robot}: {new:?} above {old:?}");
        }
        let pitch = |sources| response.deviation("theta", sources).expect("a pitch").bound;
        let (before, after) = (pitch(&declared), pitch(&steady));
        assert!(
            after.expect("bounded") < before.expect("bounded"),
            "{robot}"
        );
        println!(
            "{robot}: pitch bound {:.4}° with the declared ranges' errors, {:.4}° after {rounds} rounds",
            before.unwrap_or(f64::NAN).to_degrees(),
            after.unwrap_or(f64::NAN).to_degrees()
        );
        for module in steady_modules(&spec, &modules, law) {
            let name = &module.program().name;
            let global = module.analysis_box();
            let wide = steady_box(&spec, &response, &declared, module, law);
            let local = steady_box(&spec, &response, &steady, module, law);
            // Each box lies inside the last one's, and inside the declared box.
            for ((local, wide), global) in local.iter().zip(&wide).zip(&global) {
                assert!(
                    wide.lo <= local.lo && local.hi <= wide.hi,
                    "{robot}: {name}: {local:?} outside {wide:?}"
                );
                assert!(global.lo <= wide.lo && wide.hi <= global.hi);
            }
            // On the declared box the re-derivation gives the module's own bounds.
            let quantized = module.input_quantization_errors();
            let own = module
                .local_error_bounds(&global, &quantized)
                .expect("analysed");
            for (bound, output) in own.outputs.iter().zip(module.outputs()) {
                assert_eq!(
                    *bound, output.error_bound,
                    "{robot}: {name}.{}",
                    output.name
                );
            }
            // On the steady box: no larger, and never exceeded by the module itself.
            let bounds = module
                .local_error_bounds(&local, &quantized)
                .expect("analysed");
            // With every input arriving in its own format: the arithmetic alone.
            let exact = vec![0.0; quantized.len()];
            let arithmetic = module.local_error_bounds(&local, &exact).expect("analysed");
            let observed = fixed_common::sweep_within(module, &local, 4000, 0x10ca1);
            for (k, output) in module.outputs().iter().enumerate() {
                let checks = [
                    ("error", bounds.outputs[k], observed.outputs[k]),
                    ("arithmetic", arithmetic.outputs[k], observed.arithmetic[k]),
                ];
                for (what, bound, seen) in checks {
                    assert!(bound <= output.error_bound);
                    assert!(
                        seen <= bound,
                        "{robot}: {name}.{}: {what} observed {seen:e} > {bound:e}",
                        output.name
                    );
                }
                assert!(arithmetic.outputs[k] <= bounds.outputs[k]);
            }
            for ((bound, seen), state) in bounds
                .state_updates
                .iter()
                .zip(&observed.states)
                .zip(module.states())
            {
                if let Some(bound) = bound {
                    assert!(
                        seen <= bound,
                        "{robot}: {name}.state {}: observed {seen:e} > {bound:e}",
                        state.name
                    );
                }
            }
            if name == "kalman" {
                // The box is around the readings at upright: the accelerometer's z code
                // reads gravity, the gyro's reads zero.
                let sensors = &spec.sensors;
                let code = |full_scale: f64, bits: u32, value: f64| {
                    f64::from(bits - 1).exp2() + value / model_spec::spec::adc_lsb(full_scale, bits)
                };
                let g = spec.parameter("g").expect("gravity");
                let gyro = code(sensors.gyro.full_scale, sensors.gyro.adc_bits, 0.0);
                let z = code(
                    sensors.accelerometer.full_scale,
                    sensors.accelerometer.adc_bits,
                    g,
                );
                let (gyro_box, z_box) = (local[0], local[2]);
                assert!(
                    gyro_box.lo <= gyro && gyro <= gyro_box.hi,
                    "{robot}: {gyro_box:?}"
                );
                assert!(z_box.lo <= z && z <= z_box.hi, "{robot}: {z_box:?} vs {z}");
                assert!(
                    z_box.width() < 0.5 * global[2].width(),
                    "{robot}: {z_box:?}"
                );
            }
        }
    }
}
