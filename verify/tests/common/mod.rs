//! Shared setup of the integration tests: the bundled spec and its design, computed once
//! per test binary, and its firmware (the `generated` crate) behind the adapter.

#![allow(dead_code)]

use std::sync::OnceLock;

use design::DesignReport;
use model_spec::Spec;
use model_spec::spec::Scenario;
use verify::report::{ControllerSetup, Entry, run_case};
use verify::{RunOptions, SensorOptions};

verify::firmware_adapter!(
    /// The bundled spec's firmware, generated at build time (the `generated` crate).
    Linked,
    generated,
    spec_sha256 = verify::fixed::sha256_hex(generated::SPEC_TOML)
);

/// The bundled spec and its design.
pub fn bundled() -> &'static (Spec, DesignReport) {
    static SETUP: OnceLock<(Spec, DesignReport)> = OnceLock::new();
    SETUP.get_or_init(|| {
        let spec = Spec::bundled().expect("the bundled spec validates");
        let design = design::design(&spec);
        (spec, design)
    })
}

/// A scenario of the bundled spec by name.
pub fn scenario(name: &str) -> &'static Scenario {
    let (spec, _) = bundled();
    spec.scenarios
        .iter()
        .find(|s| s.name == name)
        .expect("the bundled spec has the scenario")
}

/// Options with noise-free, bias-free sensors.
pub fn ideal() -> RunOptions {
    RunOptions {
        sensors: SensorOptions::ideal(),
        ..RunOptions::default()
    }
}

/// Runs a setup on a bundled scenario.
pub fn run(setup: ControllerSetup, name: &str, seed: u64, options: &RunOptions) -> Entry {
    let (spec, design) = bundled();
    run_case(spec, design, setup, scenario(name), seed, options).expect("the case runs")
}
