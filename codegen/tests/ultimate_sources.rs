//! The firmware's error sources for the ultimate bound, on every bundled robot: every output
//! and held state of every module the Balancer runs each sample for a law is placed in
//! design's implemented loop (none is left out, none lands on a point the loop lacks), and
//! the runner's table carries the same sources.

use std::path::Path;

use codegen::generate::compile_firmware;
use codegen::ultimate::{error_source_table, firmware_error_sources, ultimate_bounds};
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
        let table = error_source_table(&spec, &modules).expect("every source is placed");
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
