//! The plant's fused flat program agrees with the expression tree it came from: the
//! spec's dynamics at random points, and expressions over every function of the language,
//! values and errors alike.

mod common;

use model_spec::expr::Expr;
use model_spec::flat::{Arithmetic, FlatError, FlatProgram, Registers, Signature};
use rand::rngs::ChaCha8Rng;
use rand::{RngExt, SeedableRng};
use verify::Plant;

/// A fused program (as the plant compiles) over `variables`, with its registers.
fn fused(exprs: &[Expr], variables: &[&str]) -> (FlatProgram, Registers<f64>) {
    let program = FlatProgram::compile(exprs, &Signature::new(variables), Arithmetic::Fused)
        .expect("compiles");
    let registers = program.registers(&[]).expect("no failing constant");
    (program, registers)
}

fn eval(
    (program, registers): &mut (FlatProgram, Registers<f64>),
    variables: &[f64],
    out: &mut [f64],
) -> Result<(), FlatError> {
    program.eval(registers, variables, out)
}

fn close(compiled: f64, tree: f64) -> bool {
    (compiled - tree).abs() <= 1e-12 * (1.0 + tree.abs())
}

#[test]
fn compiled_dynamics_match_expr_eval() {
    let (spec, _) = common::bundled();
    let dynamics = spec.expanded_dynamics();
    let mut plant = Plant::from_spec(spec).expect("the plant compiles");
    // Folded, shared and fused: far fewer instructions than tree nodes.
    let nodes: usize = dynamics.iter().map(Expr::node_count).sum();
    assert!(
        plant.program_size() * 4 < nodes,
        "{} vs {nodes}",
        plant.program_size()
    );
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let n = spec.states.len();
    let mut out = vec![0.0; n];
    let mut worst: f64 = 0.0;
    for _ in 0..5000 {
        // Half again beyond each range, so the check covers more than the operating box.
        let state: Vec<f64> = spec
            .states
            .iter()
            .map(|s| 1.5 * rng.random_range(s.range[0]..=s.range[1]))
            .collect();
        let input: Vec<f64> = spec
            .inputs
            .iter()
            .map(|u| rng.random_range(u.range[0]..=u.range[1]))
            .collect();
        plant
            .derivative(&state, &input, &mut out)
            .expect("finite at every sampled point");
        let env = |name: &str| {
            spec.state_index(name)
                .map(|i| state[i])
                .or_else(|| spec.input_index(name).map(|i| input[i]))
                .or_else(|| spec.parameter(name))
        };
        for (expr, &compiled) in dynamics.iter().zip(&out) {
            let tree = expr.eval(&env).expect("the tree evaluates");
            assert!(
                close(compiled, tree),
                "{compiled} vs {tree} at {state:?} {input:?}"
            );
            worst = worst.max((compiled - tree).abs() / (1.0 + tree.abs()));
        }
    }
    assert!(worst < 1e-13, "worst relative difference {worst}");
}

#[test]
fn every_function_matches_including_errors() {
    let sources = [
        "sin(a) * cos(a) - tan(b / 3) + a^3 - b^-2",
        "atan2(a, b) + atan2(-a * 0, b) + sqrt(abs(a * b))",
        "min(a, b) * max(a, 2) + clamp(a, -1, b) - sat(b, 0.5)",
        "1 / (a - b) + sqrt(a) + (2 * a + 3) / (4 - b)",
        "-(3 * a) / (2 * (b + 1)) + 5 * (a - 1) * (a - 1)",
        "atan2(1 / a, b) + min(1 / a, 2)",
    ];
    let exprs: Vec<Expr> = sources
        .iter()
        .map(|src| src.parse().expect("parses"))
        .collect();
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    for (src, expr) in sources.iter().zip(&exprs) {
        let mut program = fused(std::slice::from_ref(expr), &["a", "b"]);
        let mut out = [0.0];
        let mut errors = 0;
        let mut points: Vec<[f64; 2]> = (0..3000)
            .map(|_| [rng.random_range(-4.0..4.0), rng.random_range(-4.0..4.0)])
            .collect();
        // Exact zeros and equal operands, where divisions and roots fail.
        points.extend([[0.0, 1.0], [1.0, 1.0], [-1.0, 0.0], [0.0, 0.0], [2.0, -1.0]]);
        for [a, b] in points {
            let env = |name: &str| match name {
                "a" => Some(a),
                "b" => Some(b),
                _ => None,
            };
            let tree = expr.eval(&env);
            let compiled = eval(&mut program, &[a, b], &mut out).map(|()| out[0]);
            match (tree, compiled) {
                (Ok(tree), Ok(compiled)) => {
                    assert!(
                        close(compiled, tree),
                        "{src} at ({a}, {b}): {compiled} vs {tree}"
                    )
                }
                (Err(_), Err(_)) => errors += 1,
                (tree, compiled) => {
                    panic!("{src} at ({a}, {b}): tree {tree:?}, compiled {compiled:?}")
                }
            }
        }
        if src.contains("1 / (a - b)") || src.contains("1 / a") {
            assert!(errors > 0, "{src}: the failing points were checked");
        }
    }
}

#[test]
fn shared_subexpressions_and_arity_errors() {
    let parse = |src: &str| -> Expr { src.parse().expect("parses") };
    // sin and cos of the same angle share one instruction; the repeated divisor one
    // reciprocal.
    let mut program = fused(
        &[
            parse("sin(t) / (1 + cos(t)^2)"),
            parse("cos(t) / (1 + cos(t)^2)"),
        ],
        &["t"],
    );
    let listing = program.0.listing();
    assert_eq!(listing.matches("SinCos").count(), 1, "{listing}");
    assert_eq!(listing.matches("Recip").count(), 1, "{listing}");
    assert!(!listing.contains("Div"), "{listing}");
    let mut out = [0.0; 1];
    assert!(
        eval(&mut program, &[0.1], &mut out).is_err(),
        "two outputs, one slot"
    );
    assert!(
        eval(&mut program, &[], &mut [0.0; 2]).is_err(),
        "one variable expected"
    );
}
