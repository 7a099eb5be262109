//! `twsbr check`: validate a spec, summarize it, and show its upright linearization.

use std::fmt::Write as _;
use std::path::Path;

use codegen::emit::doc::number;
use model_spec::{Linearization, Spec};
use serde_json::json;

use super::{Outcome, load_spec, print_json};

/// Runs `twsbr check [SPEC] [--json]`.
pub fn run(path: Option<&Path>, as_json: bool) -> Outcome {
    let spec = match load_spec(path) {
        Ok(spec) => spec,
        Err(outcome) => return outcome,
    };
    // Validation has already shown the upright linearization exists; failing here would
    // be a bug in this tool, reported as a failure rather than as bad input.
    let linearization = match spec.linearize_upright() {
        Ok(linearization) => linearization,
        Err(error) => {
            eprintln!("error: linearization failed on a validated spec (a bug in twsbr): {error}");
            return Outcome::Failed;
        }
    };
    if as_json {
        print_json(&summary_json(&spec, &linearization))
    } else {
        print!("{}", summary_text(&spec, &linearization));
        Outcome::Success
    }
}

/// The summary as JSON: the stable, documented keys of `twsbr check --json`.
pub fn summary_json(spec: &Spec, linearization: &Linearization) -> serde_json::Value {
    json!({
        "spec": spec.source.path,
        "robot": spec.robot,
        "parameters": spec.parameters.iter().map(|(name, p)| json!({
            "name": name, "value": p.value, "unit": p.unit, "doc": p.doc, "uncertainty": p.uncertainty,
        })).collect::<Vec<_>>(),
        "definitions": spec.definitions.iter().map(|(name, d)| json!({
            "name": name, "expr": d.text, "dimension": d.dimension.to_string(),
        })).collect::<Vec<_>>(),
        "states": spec.states,
        "inputs": spec.inputs,
        "sensors": spec.sensors,
        "actuators": spec.actuators,
        "controllers": spec.controllers,
        "commands": spec.commands,
        "estimator": spec.estimator,
        "target": spec.target,
        "scenarios": spec.scenarios.iter().map(|s| &s.name).collect::<Vec<_>>(),
        "linearization": {
            "A": linearization.a,
            "B": linearization.b,
            "state_order": spec.states.iter().map(|s| &s.name).collect::<Vec<_>>(),
            "input_order": spec.inputs.iter().map(|u| &u.name).collect::<Vec<_>>(),
        },
    })
}

/// The summary as text, for a person.
pub fn summary_text(spec: &Spec, linearization: &Linearization) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "spec {}: {} — {}",
        spec.source.path, spec.robot.name, spec.robot.doc
    );
    let _ = writeln!(out, "\nparameters ({}):", spec.parameters.len());
    for (name, p) in &spec.parameters {
        let spread = p
            .uncertainty
            .map(|u| format!(" ± {u:.4}"))
            .unwrap_or_default();
        let _ = writeln!(
            out,
            "  {name:<12} = {:<10}{spread:<12} {:<8} {}",
            p.value, p.unit, p.doc
        );
    }
    let _ = writeln!(out, "\nstates ({}):", spec.states.len());
    for s in &spec.states {
        let _ = writeln!(
            out,
            "  {:<12} [{}, {}] {:<6}  d/dt = {}",
            s.name, s.range[0], s.range[1], s.unit, s.derivative_text
        );
    }
    let _ = writeln!(out, "\ninputs ({}):", spec.inputs.len());
    for u in &spec.inputs {
        let _ = writeln!(
            out,
            "  {:<12} [{}, {}] {:<6}  {}",
            u.name, u.range[0], u.range[1], u.unit, u.doc
        );
    }
    let c = &spec.controllers;
    let declared: Vec<&str> = [
        ("pole_placement", c.pole_placement.is_some()),
        ("lqr", c.lqr.is_some()),
        ("pid", c.pid.is_some()),
        ("backstepping", c.backstepping.is_some()),
        ("sliding_mode", c.sliding_mode.is_some()),
        ("position", c.position.is_some()),
        ("yaw", c.yaw.is_some()),
    ]
    .into_iter()
    .filter_map(|(name, present)| present.then_some(name))
    .collect();
    let _ = writeln!(out, "\ncontrollers: {}", declared.join(", "));
    let limits = &spec.commands;
    let _ = writeln!(
        out,
        "command limits: lean {} rad, yaw rate {} rad/s, heading error {} rad",
        // Derived limits print without float noise (0.6/6 as 0.1), as the firmware's docs.
        number(limits.max_lean),
        number(limits.max_yaw_rate),
        number(limits.max_heading_error)
    );
    let _ = writeln!(
        out,
        "target: {} ({}-bit), Ts = {} s, bus {} MHz, CPU load budget {} %",
        spec.target.mcu,
        spec.target.word_bits,
        spec.target.sample_time,
        spec.target.bus_clock_hz / 1e6,
        100.0 * spec.target.cpu_load_budget
    );
    let _ = writeln!(
        out,
        "scenarios: {}",
        spec.scenarios
            .iter()
            .map(|s| s.name.as_str())
            .collect::<Vec<_>>()
            .join(", ")
    );
    let states: Vec<&str> = spec.states.iter().map(|s| s.name.as_str()).collect();
    let inputs: Vec<&str> = spec.inputs.iter().map(|u| u.name.as_str()).collect();
    let _ = writeln!(
        out,
        "\nlinearization at the upright equilibrium, dx/dt = A x + B u"
    );
    let _ = writeln!(
        out,
        "  x = [{}], u = [{}]",
        states.join(", "),
        inputs.join(", ")
    );
    let _ = writeln!(out, "A =");
    write_matrix(&mut out, &linearization.a);
    let _ = writeln!(out, "B =");
    write_matrix(&mut out, &linearization.b);
    out
}

fn write_matrix(out: &mut String, rows: &[Vec<f64>]) {
    for row in rows {
        let cells: Vec<String> = row.iter().map(|v| format!("{v:>12.5}")).collect();
        let _ = writeln!(out, "  [{}]", cells.join(" "));
    }
}
