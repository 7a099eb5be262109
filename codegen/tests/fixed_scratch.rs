//! scratch
use codegen::fixed::{compile, CompileOptions};
use codegen::program::*;
use model_spec::interval::Interval;

fn iv(lo: f64, hi: f64) -> Interval { Interval::new(lo, hi).unwrap() }
fn input(name: &str, lo: f64, hi: f64) -> InputSignal {
    InputSignal { name: name.into(), range: iv(lo, hi), kind: InputKind::Quantity, unit: "u".into(), doc: "d".into() }
}

#[test]
fn smoke() {
    let p = Program {
        name: "pole".into(), doc: "Pole placement.".into(), origin: "controllers.pole".into(),
        inputs: vec![input("theta", -0.6, 0.6), input("theta_dot", -6.0, 6.0), input("x", -5.0, 5.0), input("x_dot", -2.0, 2.0)],
        states: vec![],
        bindings: vec![],
        outputs: vec![Output { name: "u".into(), expr: "-(-6.68*theta + -0.747*theta_dot + -0.304*x + -0.426*x_dot)".parse().unwrap(), unit: "N m".into(), doc: "torque".into() }],
        updates: vec![], splits: vec![],
    };
    let m = compile(&p, &CompileOptions::default()).unwrap();
    println!("{:#?}", m.outputs());
    println!("{}", m.source());
    let mut st = vec![];
    let out = m.run(&mut st, &[m.quantize_input(0, 0.3), m.quantize_input(1, 1.0), 0, 0]);
    println!("{} vs {}", m.to_real(0, out[0]), 6.68*0.3 + 0.747);
}
