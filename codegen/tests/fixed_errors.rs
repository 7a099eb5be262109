//! Programs the compiler must reject, each with a `CompileError` naming the program, the
//! item, the expression and the range; and random programs, which must compile or be
//! rejected without a panic, and when they compile must stay within their bounds.

mod fixed_common;

use codegen::fixed::{CompileError, CompileOptions, compile};
use codegen::program::Program;
use fixed_common::{Rng, binding, output, program, quantity, state, sweep, update};

fn rejected(program: &Program) -> CompileError {
    match compile(program, &CompileOptions::default()) {
        Ok(_) => panic!("{} compiled", program.name),
        Err(error) => error,
    }
}

#[test]
fn a_range_no_format_holds_is_reported_with_its_binding() {
    let mut p = program(
        "huge",
        vec![quantity("x", -1.0, 1.0)],
        vec![output("y", "big")],
    );
    p.bindings = vec![binding("big", "x * 1e30")];
    let error = rejected(&p);
    let CompileError::RangeTooWide {
        program: name,
        item,
        range,
        ..
    } = &error
    else {
        panic!("unexpected {error}");
    };
    assert_eq!((name.as_str(), item.as_str()), ("huge", "big"));
    assert!(range.mag() >= 1e29, "{range}");
    let text = error.to_string();
    assert!(text.starts_with("huge.big: `1e30` has range"), "{text}");

    let wide_input = program(
        "wide",
        vec![quantity("x", -1e30, 1e30)],
        vec![output("y", "x")],
    );
    let error = rejected(&wide_input);
    assert!(
        matches!(&error, CompileError::RangeTooWide { item, .. } if item == "x"),
        "{error}"
    );
}

#[test]
fn a_divisor_range_containing_zero_is_reported_with_its_expression() {
    let p = program(
        "quotient",
        vec![quantity("x", 0.0, 1.0)],
        vec![output("y", "1 / (x - 0.5)")],
    );
    let error = rejected(&p);
    let CompileError::DivisorMayContainZero {
        program: name,
        item,
        expr,
        range,
    } = &error
    else {
        panic!("unexpected {error}");
    };
    assert_eq!(
        (name.as_str(), item.as_str(), expr.as_str()),
        ("quotient", "y", "x - 0.5")
    );
    assert!(range.contains(0.0), "{range}");
    assert!(
        error.to_string().contains("divisor `x - 0.5` has range"),
        "{error}"
    );

    // A divisor that excludes zero only before its rounding error is rejected too.
    let tight = program(
        "tight",
        vec![quantity("x", 1e-6, 1.0)],
        vec![output("y", "1 / x")],
    );
    assert!(matches!(
        rejected(&tight),
        CompileError::DivisorMayContainZero { .. }
    ));
}

#[test]
fn malformed_programs_are_rejected() {
    let cases: Vec<(Program, &str)> = vec![
        (
            program(
                "bad",
                vec![quantity("x", -1.0, 1.0)],
                vec![output("y", "z + 1")],
            ),
            "unknown variable 'z'",
        ),
        (
            program(
                "bad",
                vec![quantity("x", -1.0, 1.0), quantity("x", 0.0, 1.0)],
                vec![output("y", "x")],
            ),
            "declared twice",
        ),
        (
            program(
                "not an identifier",
                vec![quantity("x", -1.0, 1.0)],
                vec![output("y", "x")],
            ),
            "not an identifier",
        ),
        (
            {
                let mut p = program(
                    "bad",
                    vec![quantity("x", -1.0, 1.0)],
                    vec![output("y", "x")],
                );
                p.updates = vec![update("s", "x")];
                p
            },
            "unknown state 's'",
        ),
        (
            {
                let mut p = program(
                    "bad",
                    vec![quantity("x", -1.0, 1.0)],
                    vec![output("y", "x")],
                );
                p.states = vec![state("s", -1.0, 1.0, 0.0, 8)];
                p
            },
            "8 bits wide",
        ),
        (
            {
                let mut p = program(
                    "bad",
                    vec![quantity("x", -1.0, 1.0)],
                    vec![output("y", "x")],
                );
                p.splits = vec![("nowhere".into(), 4)];
                p
            },
            "split along unknown",
        ),
    ];
    for (program, expected) in cases {
        let error = rejected(&program);
        assert!(
            matches!(error, CompileError::InvalidProgram { .. }),
            "{error}"
        );
        assert!(
            error.to_string().contains(expected),
            "{error} lacks {expected}"
        );
    }
    let pole = program(
        "pole",
        vec![quantity("x", 1.0, 2.0)],
        vec![output("y", "tan(x)")],
    );
    let error = rejected(&pole);
    assert!(
        matches!(&error, CompileError::Unsupported { item, .. } if item == "y"),
        "{error}"
    );
    let negative = program(
        "root",
        vec![quantity("x", -2.0, -1.0)],
        vec![output("y", "sqrt(x)")],
    );
    assert!(matches!(
        rejected(&negative),
        CompileError::Unsupported { .. }
    ));
    let mut many = program(
        "many",
        vec![quantity("x", -1.0, 1.0)],
        vec![output("y", "x")],
    );
    many.splits = vec![("x".into(), 1 << 20)];
    assert!(matches!(
        rejected(&many),
        CompileError::TooManyPieces { .. }
    ));
}

/// A random expression over `x`, `y` and the state `s`.
fn random_expr(rng: &mut Rng, depth: u32) -> String {
    let leaf = |rng: &mut Rng| match rng.integer(0, 4) {
        0 => "x".to_string(),
        1 => "y".to_string(),
        2 => "s".to_string(),
        _ => format!("{:.3}", rng.uniform(-4.0, 4.0)),
    };
    if depth == 0 {
        return leaf(rng);
    }
    let a = random_expr(rng, depth - 1);
    let b = random_expr(rng, depth - 1);
    match rng.integer(0, 15) {
        0 => format!("({a} + {b})"),
        1 => format!("({a} - {b})"),
        2 | 3 => format!("({a} * {b})"),
        4 => format!("({a} / (2.5 + sin({b})))"),
        5 => format!("sin({a})"),
        6 => format!("cos({a})"),
        7 => format!("atan2({a}, {b})"),
        8 => format!("abs({a})"),
        9 => format!("min({a}, {b})"),
        10 => format!("max({a}, {b})"),
        11 => format!("clamp({a}, -1, 1)"),
        12 => format!("sat({a}, 2)"),
        13 => format!("({a})^2"),
        14 => format!("sqrt(abs({a}) + 0.5)"),
        _ => format!("-{a}"),
    }
}

#[test]
fn random_programs_never_panic_and_stay_within_their_bounds() {
    let mut rng = Rng::new(77);
    let (mut compiled, mut rejected_count) = (0, 0);
    for index in 0..400 {
        let depth = rng.integer(1, 4) as u32;
        let mut p = program(
            &format!("random_{index}"),
            vec![
                quantity("x", -1.0, rng.uniform(-0.5, 3.0)),
                quantity("y", rng.uniform(-6.0, 0.0), 2.0),
            ],
            vec![output("out", &random_expr(&mut rng, depth))],
        );
        p.states = vec![state(
            "s",
            -1.0,
            1.0,
            0.0,
            if index % 2 == 0 { 16 } else { 32 },
        )];
        p.updates = vec![update(
            "s",
            &format!("0.5 * s + 0.25 * {}", random_expr(&mut rng, 1)),
        )];
        if index % 3 == 0 {
            p.splits = vec![("x".into(), 3)];
        }
        match compile(&p, &CompileOptions::default()) {
            Ok(module) => {
                compiled += 1;
                let observed = sweep(&module, 2000, index);
                for (k, info) in module.outputs().iter().enumerate() {
                    assert!(
                        observed.outputs[k] <= info.error_bound,
                        "{}: `{}` observed {:e} > bound {:e}",
                        p.name,
                        p.outputs[0].expr,
                        observed.outputs[k],
                        info.error_bound
                    );
                    assert!(observed.arithmetic[k] <= info.arithmetic_error_bound);
                }
                for (j, info) in module.states().iter().enumerate() {
                    if let Some(bound) = info.update_error {
                        assert!(
                            observed.states[j] <= bound,
                            "{}: state observed {:e} > {bound:e}",
                            p.name,
                            observed.states[j]
                        );
                    }
                }
            }
            Err(error) => {
                rejected_count += 1;
                assert!(!error.to_string().is_empty());
            }
        }
    }
    println!("{compiled} random programs compiled, {rejected_count} rejected");
    assert!(
        compiled >= 250,
        "only {compiled} of 400 random programs compiled"
    );
}
