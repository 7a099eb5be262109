//! The flat-program compiler on chosen expressions and on the bundled spec's dynamics:
//! what it shares and folds, how parameters re-bind without recompiling, and every error
//! as a value.

use model_spec::Spec;
use model_spec::expr::{EvalError, Expr, Func};
use model_spec::flat::{Arithmetic, FlatError, FlatProgram, Signature};
use model_spec::interval::{Interval, IntervalError};

fn parse(src: &str) -> Expr {
    match src.parse() {
        Ok(expr) => expr,
        Err(error) => panic!("{src}: {error}"),
    }
}

fn compile(sources: &[&str], variables: &[&str], arithmetic: Arithmetic) -> FlatProgram {
    let exprs: Vec<Expr> = sources.iter().map(|src| parse(src)).collect();
    match FlatProgram::compile(&exprs, &Signature::new(variables), arithmetic) {
        Ok(program) => program,
        Err(error) => panic!("{sources:?}: {error}"),
    }
}

fn bundled() -> Spec {
    match Spec::bundled() {
        Ok(spec) => spec,
        Err(diagnostics) => panic!("{diagnostics}"),
    }
}

/// A small deterministic generator (xorshift64*), for points.
struct Points(u64);

impl Points {
    fn next_unit(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        (self.0.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 11) as f64 / (1u64 << 53) as f64
    }

    fn within(&mut self, [lo, hi]: [f64; 2]) -> f64 {
        lo + (hi - lo) * self.next_unit()
    }
}

#[test]
fn shared_subexpressions_are_computed_once() {
    // (sources, arithmetic, operation named in the listing, how often it may appear)
    let cases: &[(&[&str], Arithmetic, &str, usize)] = &[
        (
            &["cos(x)^2 * y / (cos(x) - 3)", "sin(x) + cos(x) * y^2"],
            Arithmetic::Exact,
            "Cos",
            1,
        ),
        (
            &["sin(t) / (1 + cos(t)^2)", "cos(t) / (1 + cos(t)^2)"],
            Arithmetic::Fused,
            "SinCos",
            1,
        ),
        (
            &["sin(t) / (1 + cos(t)^2)", "cos(t) / (1 + cos(t)^2)"],
            Arithmetic::Fused,
            "Recip",
            1,
        ),
        (
            &["sin(t) / (1 + cos(t)^2)", "cos(t) / (1 + cos(t)^2)"],
            Arithmetic::Fused,
            "Div",
            0,
        ),
        // One divisor written two ways: its folded factors are the same `f64`, whatever
        // their enclosures.
        (
            &[
                "y / (0.75 * (0.5 * 0.07 + 7 * 0.3) * x^2 / 2.4 - 1)",
                "t / (0.75 * ((0.5 * 0.07 + 7 * 0.3) * x^2) / 2.4 - 1)",
            ],
            Arithmetic::Fused,
            "Recip",
            1,
        ),
        // A reciprocal that appears after the first division by the same register.
        (&["y / x + 1 / x"], Arithmetic::Fused, "Div", 0),
        (
            &["sin(x) * k + cos(x)^2 + 2 * k", "sin(x) - k"],
            Arithmetic::Fused,
            "Lin2",
            1,
        ),
    ];
    for (sources, arithmetic, op, count) in cases {
        let variables = ["x", "y", "t", "k"];
        let program = compile(sources, &variables, *arithmetic);
        let listing = program.listing();
        assert_eq!(
            listing.matches(&format!("{op}(")).count(),
            *count,
            "{sources:?} {arithmetic:?}:\n{listing}"
        );
    }
    // A repeated output costs nothing.
    let once = compile(&["x * sin(y) - y / x"], &["x", "y"], Arithmetic::Exact);
    let twice = compile(
        &["x * sin(y) - y / x", "x * sin(y) - y / x"],
        &["x", "y"],
        Arithmetic::Exact,
    );
    assert_eq!(once.n_instructions(), twice.n_instructions());
}

#[test]
fn constants_fold_and_parameter_only_work_runs_at_binding() {
    let exprs = [parse("0.75 * g * sin(t) / L + (2 * 3 - L * L)")];
    let constants = |name: &str| (name == "g").then_some(9.8);
    let signature = Signature::new(&["t"])
        .with_parameters(&["L"])
        .with_constants(&constants);
    let compiled = FlatProgram::compile(&exprs, &signature, Arithmetic::Exact);
    let Ok(program) = compiled else {
        panic!("{compiled:?}");
    };
    // 0.75·g and 2·3 fold; L·L and 6 − L·L run at binding; sin, ·, / and + per evaluation.
    assert_eq!(program.n_bind_instructions(), 2, "{}", program.listing());
    assert_eq!(program.n_instructions(), 4, "{}", program.listing());
}

/// Evaluates the bundled dynamics at `state ‖ input` with `parameter` for each parameter.
fn tree_dynamics(
    spec: &Spec,
    dynamics: &[Expr],
    point: &[f64],
    parameter: &dyn Fn(&str) -> Option<f64>,
) -> Vec<f64> {
    let env = |name: &str| {
        spec.state_index(name)
            .map(|i| point[i])
            .or_else(|| spec.input_index(name).map(|i| point[spec.states.len() + i]))
            .or_else(|| parameter(name))
    };
    dynamics
        .iter()
        .map(|expr| match expr.eval(&env) {
            Ok(value) => value,
            Err(error) => panic!("{expr}: {error}"),
        })
        .collect()
}

#[test]
fn the_bundled_dynamics_rebind_parameters_without_recompiling() {
    let spec = bundled();
    let dynamics = spec.expanded_dynamics();
    let names: Vec<&str> = spec
        .states
        .iter()
        .map(|s| s.name.as_str())
        .chain(spec.inputs.iter().map(|u| u.name.as_str()))
        .collect();
    let uncertain: Vec<&str> = spec
        .parameters
        .iter()
        .filter(|(_, p)| p.uncertainty.is_some())
        .map(|(name, _)| name.as_str())
        .collect();
    assert!(uncertain.len() >= 3, "{uncertain:?}");
    let nominal = |name: &str| spec.parameter(name);
    let signature = Signature::new(&names)
        .with_parameters(&uncertain)
        .with_constants(&nominal);
    let mut points = Points(0x9e37_79b9_7f4a_7c15);
    for arithmetic in [Arithmetic::Exact, Arithmetic::Fused] {
        let compiled = FlatProgram::compile(&dynamics, &signature, arithmetic);
        let Ok(program) = compiled else {
            panic!("{arithmetic:?}: {compiled:?}");
        };
        let values: Vec<f64> = uncertain.iter().filter_map(|name| nominal(name)).collect();
        let mut registers = match program.registers(&values) {
            Ok(registers) => registers,
            Err(error) => panic!("{error}"),
        };
        let mut out = vec![0.0; dynamics.len()];
        for draw in 0..50 {
            // A parameter draw inside the uncertainty box, bound in place.
            let values: Vec<f64> = uncertain
                .iter()
                .map(|name| {
                    let (lo, hi) = spec.parameters[*name].range();
                    points.within([lo, hi])
                })
                .collect();
            if let Err(error) = program.bind(&mut registers, &values) {
                panic!("draw {draw}: {error}");
            }
            let drawn = |name: &str| {
                uncertain
                    .iter()
                    .position(|u| *u == name)
                    .map(|i| values[i])
                    .or_else(|| spec.parameter(name))
            };
            for _ in 0..20 {
                let point: Vec<f64> = spec
                    .states
                    .iter()
                    .map(|s| s.range)
                    .chain(spec.inputs.iter().map(|u| u.range))
                    .map(|range| points.within(range))
                    .collect();
                if let Err(error) = program.eval(&mut registers, &point, &mut out) {
                    panic!("{point:?}: {error}");
                }
                let tree = tree_dynamics(&spec, &dynamics, &point, &drawn);
                for (flat, tree) in out.iter().zip(&tree) {
                    match arithmetic {
                        Arithmetic::Exact => assert_eq!(flat.to_bits(), tree.to_bits()),
                        Arithmetic::Fused => assert!(
                            (flat - tree).abs() <= 1e-12 * (1.0 + tree.abs()),
                            "{flat} vs {tree} at {point:?}"
                        ),
                    }
                }
                // Binding computes what compiling with the drawn values as constants does.
                let signature = Signature::new(&names).with_constants(&drawn);
                let recompiled =
                    FlatProgram::compile(&dynamics, &signature, arithmetic).and_then(|p| {
                        let mut registers = p.registers(&[])?;
                        let mut out = vec![0.0; dynamics.len()];
                        p.eval(&mut registers, &point, &mut out)?;
                        Ok(out)
                    });
                let Ok(recompiled) = recompiled else {
                    panic!("{recompiled:?}");
                };
                let bits = |values: &[f64]| values.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
                assert_eq!(bits(&out), bits(&recompiled), "{arithmetic:?} at {point:?}");
            }
        }
    }
}

#[test]
fn the_bundled_dynamics_compile_small() {
    let spec = bundled();
    let dynamics = spec.expanded_dynamics();
    let names: Vec<&str> = spec
        .states
        .iter()
        .map(|s| s.name.as_str())
        .chain(spec.inputs.iter().map(|u| u.name.as_str()))
        .collect();
    let nominal = |name: &str| spec.parameter(name);
    let signature = Signature::new(&names).with_constants(&nominal);
    let nodes: usize = dynamics.iter().map(Expr::node_count).sum();
    for (arithmetic, at_most) in [(Arithmetic::Exact, nodes / 4), (Arithmetic::Fused, 26)] {
        let compiled = FlatProgram::compile(&dynamics, &signature, arithmetic);
        let Ok(program) = compiled else {
            panic!("{compiled:?}");
        };
        assert_eq!(program.n_bind_instructions(), 0);
        assert!(
            program.n_instructions() <= at_most,
            "{arithmetic:?}: {} instructions from {nodes} nodes:\n{}",
            program.n_instructions(),
            program.listing()
        );
    }
}

#[test]
fn errors_are_values() {
    let variables = ["x"];
    let exprs = |src: &str| vec![parse(src)];
    let signature = Signature::new(&variables);
    let compile_error = |exprs: &[Expr], signature: &Signature| {
        FlatProgram::compile(exprs, signature, Arithmetic::Exact).err()
    };
    assert_eq!(
        compile_error(&exprs("x + q"), &signature),
        Some(FlatError::UnknownName("q".into()))
    );
    assert_eq!(
        compile_error(&exprs("x"), &Signature::new(&["x"]).with_parameters(&["x"])),
        Some(FlatError::DuplicateName("x".into()))
    );
    let bad_arity = Expr::call(Func::Atan2, vec![Expr::var("x")]);
    assert_eq!(
        compile_error(&[bad_arity], &signature),
        Some(FlatError::WrongArity {
            func: Func::Atan2,
            got: 1
        })
    );

    // Constants that fail, in the arithmetic where they fail; (source, f64 error, interval
    // error).
    let cases: &[(&str, Option<EvalError>, Option<EvalError>)] = &[
        (
            "x + 1 / 0",
            Some(EvalError::DivisionByZero),
            Some(EvalError::Interval(IntervalError::DivisionByZero {
                divisor: Interval::point(0.0),
            })),
        ),
        (
            "x * (1e300 * 1e300)",
            Some(EvalError::NonFinite { operation: "*" }),
            None,
        ),
        ("x + tan(1.5707963267948966)", None, {
            let arg = Interval::point(std::f64::consts::FRAC_PI_2);
            Some(EvalError::Interval(IntervalError::TanPole { arg }))
        }),
    ];
    for (src, f64_error, interval_error) in cases {
        let compiled = FlatProgram::compile(&exprs(src), &signature, Arithmetic::Exact);
        let Ok(program) = compiled else {
            panic!("{src}: {compiled:?}");
        };
        let source = |result: Result<(), FlatError>| match result {
            Ok(()) => None,
            Err(FlatError::Constant { source, .. }) => Some(source),
            Err(other) => panic!("{src}: {other}"),
        };
        assert_eq!(
            &source(program.registers::<f64>(&[]).map(|_| ())),
            f64_error,
            "{src}"
        );
        assert_eq!(
            &source(program.registers::<Interval>(&[]).map(|_| ())),
            interval_error,
            "{src}"
        );
    }

    // Evaluation errors.
    let program = compile(&["1 / x", "sqrt(x)"], &["x"], Arithmetic::Exact);
    let other = compile(&["1 / x", "sqrt(x)"], &["x"], Arithmetic::Exact);
    let Ok(mut registers) = program.registers::<f64>(&[]) else {
        panic!("no constants to fail");
    };
    let mut out = [0.0; 2];
    assert_eq!(
        program.eval(&mut registers, &[0.0], &mut out),
        Err(FlatError::NonFinite)
    );
    assert_eq!(
        program.eval(&mut registers, &[-1.0], &mut out),
        Err(FlatError::NonFinite)
    );
    assert!(matches!(
        program.eval(&mut registers, &[1.0, 2.0], &mut out),
        Err(FlatError::Arity {
            what: "variables",
            ..
        })
    ));
    assert!(matches!(
        program.eval(&mut registers, &[1.0], &mut out[..1]),
        Err(FlatError::Arity {
            what: "outputs",
            ..
        })
    ));
    assert_eq!(
        other.eval(&mut registers, &[4.0], &mut out),
        Err(FlatError::ForeignRegisters)
    );
    assert_eq!(program.eval(&mut registers, &[4.0], &mut out), Ok(()));
    assert_eq!(out, [0.25, 2.0]);
    let Ok(mut boxes) = program.registers::<Interval>(&[]) else {
        panic!("no constants to fail");
    };
    let mut ranges = [Interval::ENTIRE; 2];
    let straddling = Interval::new(-1.0, 1.0).unwrap_or(Interval::ENTIRE);
    assert!(matches!(
        program.eval(&mut boxes, &[straddling], &mut ranges),
        Err(FlatError::Eval(EvalError::Interval(
            IntervalError::DivisionByZero { .. }
        )))
    ));

    // Parameters: a failed binding leaves the registers unbound.
    let exprs = exprs("x * p");
    let signature = Signature::new(&variables).with_parameters(&["p"]);
    let compiled = FlatProgram::compile(&exprs, &signature, Arithmetic::Exact);
    let Ok(program) = compiled else {
        panic!("{compiled:?}");
    };
    let Ok(mut registers) = program.registers(&[2.0]) else {
        panic!("a finite parameter binds");
    };
    let mut out = [0.0];
    assert_eq!(program.eval(&mut registers, &[3.0], &mut out), Ok(()));
    assert_eq!(out, [6.0]);
    assert_eq!(
        program.bind(&mut registers, &[f64::NAN]),
        Err(FlatError::NonFinite)
    );
    assert_eq!(
        program.eval(&mut registers, &[3.0], &mut out),
        Err(FlatError::Unbound)
    );
    assert!(matches!(
        program.bind(&mut registers, &[]),
        Err(FlatError::Arity {
            what: "parameters",
            ..
        })
    ));

    // Fused programs compute in `f64` only.
    let fused = compile(&["x * 2"], &["x"], Arithmetic::Fused);
    assert_eq!(
        fused.registers::<Interval>(&[]).err(),
        Some(FlatError::NotSound)
    );
}
