//! Formats from the closed-loop budget (`target.wobble_budget`): on the bundled robot the
//! 1-LSB rule holds three of pole placement's four gains in 32 bits, the budget of 2° keeps
//! all four in 16 (the law's ultimate bound with them still holds and stays within it),
//! the modules PID and backstepping run (no bound) keep the rule's formats, and a budget
//! below the bound keeps the rule's formats everywhere.

use std::path::Path;

use codegen::fixed::{CompileOptions, CompiledModule, compile};
use codegen::generate::compile_firmware;
use codegen::ultimate::steady_bound;
use design::implemented::PitchLaw;
use model_spec::Spec;

fn bundled_text() -> String {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../model-spec/robots/asac2011.toml");
    std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

fn spec_with_budget(budget: &str) -> Spec {
    let text = bundled_text();
    assert!(text.contains("wobble_budget = \"2*deg\""));
    let text = text.replace(
        "wobble_budget = \"2*deg\"",
        &format!("wobble_budget = {budget}"),
    );
    Spec::parse("asac2011.toml", &text).unwrap_or_else(|d| panic!("it validates:\n{d}"))
}

/// The widths the module holds its gains in, by gain.
fn gain_bits(module: &CompiledModule) -> Vec<(&'static str, Vec<u32>)> {
    ["K_THETA", "K_THETA_DOT", "K_X", "K_X_DOT"]
        .into_iter()
        .map(|gain| {
            let bits = module.held(gain).iter().map(|h| h.format.bits).collect();
            (gain, bits)
        })
        .collect()
}

fn module<'a>(modules: &'a [CompiledModule], name: &str) -> &'a CompiledModule {
    modules
        .iter()
        .find(|m| m.program().name == name)
        .unwrap_or_else(|| panic!("no {name}"))
}

#[test]
fn the_budget_keeps_pole_placements_gains_in_16_bits_within_its_bound() {
    let spec = spec_with_budget("\"2*deg\"");
    let design = design::design(&spec);
    let modules = compile_firmware(&spec, &design).expect("it compiles");
    let pole_placement = module(&modules, "pole_placement");
    // The rule's own compile of the same program holds some gains in 32 bits.
    let rule = compile(pole_placement.program(), &CompileOptions::default()).expect("compiles");
    let wide = gain_bits(&rule)
        .iter()
        .filter(|(_, bits)| bits.contains(&32))
        .count();
    assert!(wide >= 1, "{:?}", gain_bits(&rule));
    for (gain, bits) in gain_bits(pole_placement) {
        assert!(
            !bits.is_empty() && bits.iter().all(|&b| b == 16),
            "{gain}: {bits:?}"
        );
    }
    assert!(pole_placement.program().doc.contains("closed-loop budget"));
    // With the cheaper formats the bound still holds, within the budget.
    let kalman = design.kalman.as_ref().expect("a filter");
    let gains = design::loop_gains(kalman, design.controllers.pole_placement.as_ref());
    let certificate =
        steady_bound(&spec, &gains, &modules, PitchLaw::PolePlacement).expect("computed");
    let bound = certificate.theta_bound_deg.expect("it holds");
    assert!(certificate.holds && bound <= 2.0, "{}", certificate.detail);
    // The shared modules that PID runs keep the rule's formats.
    for name in ["kalman", "odometry", "position", "yaw", "torque_split"] {
        let kept = module(&modules, name);
        assert_eq!(kept.options().lsb_target, Some(1.0), "{name}");
        assert!(!kept.program().doc.contains("closed-loop budget"), "{name}");
    }
}

#[test]
fn a_budget_below_the_bound_keeps_the_one_lsb_rule() {
    let spec = spec_with_budget("\"1*deg\"");
    let design = design::design(&spec);
    let modules = compile_firmware(&spec, &design).expect("it compiles");
    let pole_placement = module(&modules, "pole_placement");
    let rule = compile(pole_placement.program(), &CompileOptions::default()).expect("compiles");
    assert_eq!(gain_bits(pole_placement), gain_bits(&rule));
    assert!(modules.iter().all(|m| m.options().lsb_target == Some(1.0)));
}
