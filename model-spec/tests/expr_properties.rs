//! Property tests of the expression language over random expressions in
//! three variables: derivatives agree with finite differences, `simplify`
//! preserves value and is idempotent, `Display` round-trips through `parse`,
//! and interval evaluation encloses point evaluation.
//!
//! Each property counts how many generated cases were actually checked (as
//! opposed to skipped because evaluation failed or was ill-conditioned) and
//! asserts that a clear majority were, so the properties cannot pass
//! vacuously. Set `TWSBR_PROPTEST_SCALE=N` to run N times as many cases.

mod common;

use common::{Coverage, VARS, any_expr, box_at, env_at, interval_box, point, runner, smooth_expr};
use model_spec::expr::{DiffError, Expr, parse};
use model_spec::interval::Interval;
use proptest::prelude::*;

/// Central difference of `expr` in coordinate `index` with step `h`.
fn central_difference(expr: &Expr, at: [f64; 3], index: usize, h: f64) -> Option<f64> {
    let mut plus = at;
    let mut minus = at;
    plus[index] += h;
    minus[index] -= h;
    let step = plus[index] - minus[index];
    let (f_plus, f_minus) = (
        expr.eval(&env_at(plus)).ok()?,
        expr.eval(&env_at(minus)).ok()?,
    );
    Some((f_plus - f_minus) / step)
}

#[test]
fn derivative_matches_central_differences() {
    let coverage = Coverage::new("derivative vs finite differences");
    let result = runner(3000).run(&(smooth_expr(), point()), |(expr, at)| {
        for (index, var) in VARS.iter().enumerate() {
            let derivative = expr.derivative(var);
            prop_assert!(derivative.is_ok(), "d/d{var} {expr}: {derivative:?}");
            let Ok(derivative) = derivative else {
                continue;
            };
            if !expr.depends_on(var) {
                prop_assert_eq!(&derivative, &Expr::num(0.0));
                continue;
            }
            coverage.attempt();
            let env = env_at(at);
            let (Ok(value), Ok(slope)) = (expr.eval(&env), derivative.eval(&env)) else {
                continue;
            };
            if value.abs() > 1e6 || slope.abs() > 1e6 {
                continue; // Near a singularity: finite differences are meaningless.
            }
            let h = 1e-4 * at[index].abs().max(1.0);
            let (Some(coarse), Some(fine)) = (
                central_difference(&expr, at, index, h),
                central_difference(&expr, at, index, h / 4.0),
            ) else {
                continue;
            };
            // If halving the step changes the estimate much, the function is
            // ill-conditioned here (a nearby pole or kink in rounding); skip.
            let disagreement = (coarse - fine).abs();
            if disagreement > 1e-4 * (1.0 + fine.abs()) {
                continue;
            }
            coverage.check();
            let tolerance = 2.0 * disagreement + 1e-6 * (1.0 + slope.abs() + value.abs());
            prop_assert!(
                (slope - fine).abs() <= tolerance,
                "d/d{var} {expr} = {derivative} at {at:?}: symbolic {slope}, numeric {fine}"
            );
        }
        Ok(())
    });
    assert!(result.is_ok(), "{result:?}");
    coverage.assert_at_least(0.5);
}

/// Whether some non-smooth call has an argument depending on `var`.
fn has_dependent_kink(expr: &Expr, var: &str) -> bool {
    match expr {
        Expr::Call(func, args) => {
            (!func.is_smooth() && args.iter().any(|a| a.depends_on(var)))
                || args.iter().any(|a| has_dependent_kink(a, var))
        }
        other => other
            .children()
            .into_iter()
            .any(|c| has_dependent_kink(c, var)),
    }
}

#[test]
fn derivative_fails_exactly_on_dependent_kinks() {
    let result = runner(2000).run(&any_expr(), |expr| {
        for var in VARS {
            let kinked = has_dependent_kink(&expr, var);
            match expr.derivative(var) {
                Err(DiffError::NotSmooth { func }) => {
                    prop_assert!(kinked && !func.is_smooth(), "{expr}: {func}")
                }
                Err(other) => prop_assert!(false, "{expr}: unexpected {other}"),
                Ok(d) => {
                    prop_assert!(!kinked, "{expr}: got {d}");
                    prop_assert!(d.free_variables().is_subset(&expr.free_variables()));
                }
            }
        }
        Ok(())
    });
    assert!(result.is_ok(), "{result:?}");
}

#[test]
fn simplify_preserves_value_and_is_idempotent() {
    let coverage = Coverage::new("simplify preserves value");
    let result = runner(4000).run(&(any_expr(), point()), |(expr, at)| {
        let simplified = expr.simplify();
        prop_assert_eq!(
            &simplified.simplify(),
            &simplified,
            "not idempotent on {}",
            expr
        );
        prop_assert!(
            simplified.node_count() <= expr.node_count() + 2,
            "{expr} grew to {simplified}"
        );
        prop_assert!(
            simplified
                .free_variables()
                .is_subset(&expr.free_variables())
        );
        coverage.attempt();
        let env = env_at(at);
        let Ok(original) = expr.eval(&env) else {
            return Ok(());
        };
        let value = simplified.eval(&env);
        prop_assert!(
            value.is_ok(),
            "{expr} = {original} but {simplified}: {value:?}"
        );
        // Both point-box enclosures contain the exact real value, which
        // simplification preserves, so they must overlap.
        let point_box = box_at(at.map(Interval::point));
        let (Ok(enclosure), Ok(simplified_enclosure)) = (
            expr.eval_interval(&point_box),
            simplified.eval_interval(&point_box),
        ) else {
            return Ok(());
        };
        coverage.check();
        prop_assert!(
            enclosure.intersect(simplified_enclosure).is_some(),
            "{expr} -> {simplified} at {at:?}: {enclosure} vs {simplified_enclosure}"
        );
        Ok(())
    });
    assert!(result.is_ok(), "{result:?}");
    coverage.assert_at_least(0.5);
}

/// The tree the parser builds for `expr`'s printed form: negative literals
/// come back as negations of positive ones.
fn with_negated_literals(expr: &Expr) -> Expr {
    match expr {
        Expr::Num(v) if v.is_sign_negative() => Expr::neg(Expr::num(-v)),
        Expr::Num(v) => Expr::num(*v),
        Expr::Var(name) => Expr::var(name.clone()),
        Expr::Neg(a) => Expr::neg(with_negated_literals(a)),
        Expr::Add(a, b) => Expr::add(with_negated_literals(a), with_negated_literals(b)),
        Expr::Sub(a, b) => Expr::sub(with_negated_literals(a), with_negated_literals(b)),
        Expr::Mul(a, b) => Expr::mul(with_negated_literals(a), with_negated_literals(b)),
        Expr::Div(a, b) => Expr::div(with_negated_literals(a), with_negated_literals(b)),
        Expr::Pow(a, n) => Expr::pow(with_negated_literals(a), *n),
        Expr::Call(f, args) => Expr::call(*f, args.iter().map(with_negated_literals).collect()),
    }
}

#[test]
fn display_round_trips_through_parse() {
    let result = runner(4000).run(&any_expr(), |expr| {
        for candidate in [
            expr.clone(),
            expr.simplify(),
            expr.derivative("x").unwrap_or(expr.clone()),
        ] {
            let text = candidate.to_string();
            let reparsed = parse(&text).map(|p| p.expr);
            prop_assert_eq!(reparsed, Ok(with_negated_literals(&candidate)), "{}", text);
        }
        Ok(())
    });
    assert!(result.is_ok(), "{result:?}");
}

#[test]
fn interval_evaluation_encloses_point_evaluation() {
    let coverage = Coverage::new("interval encloses point values");
    let strategy = (
        any_expr(),
        interval_box(),
        prop::collection::vec(point(), 8),
    );
    let result = runner(3000).run(&strategy, |(expr, bounds, fractions)| {
        coverage.attempt();
        let Ok(enclosure) = expr.eval_interval(&box_at(bounds)) else {
            return Ok(());
        };
        // Box corners plus random interior points (fractions mapped from
        // [-2, 2] to [0, 1] per coordinate).
        let mut points: Vec<[f64; 3]> = (0..8)
            .map(|corner| {
                let pick = |i: usize, b: Interval| if corner >> i & 1 == 1 { b.hi } else { b.lo };
                [pick(0, bounds[0]), pick(1, bounds[1]), pick(2, bounds[2])]
            })
            .collect();
        points.extend(fractions.iter().map(|f| {
            let place =
                |t: f64, b: Interval| (b.lo + (t + 2.0) / 4.0 * b.width()).clamp(b.lo, b.hi);
            [
                place(f[0], bounds[0]),
                place(f[1], bounds[1]),
                place(f[2], bounds[2]),
            ]
        }));
        let mut any_evaluated = false;
        for at in points {
            if let Ok(value) = expr.eval(&env_at(at)) {
                any_evaluated = true;
                prop_assert!(
                    enclosure.contains(value),
                    "{expr} at {at:?} = {value} not in {enclosure}"
                );
            }
        }
        if any_evaluated {
            coverage.check();
        }
        Ok(())
    });
    assert!(result.is_ok(), "{result:?}");
    coverage.assert_at_least(0.5);
}

#[test]
fn substitute_then_eval_equals_eval_with_extended_env() {
    let result = runner(1000).run(
        &(any_expr(), smooth_expr(), point()),
        |(expr, definition, at)| {
            // Inline `z := definition` and compare with evaluating z first.
            let inlined = expr.substitute(&|name| (name == "z").then(|| definition.clone()));
            prop_assert!(!inlined.free_variables().contains("z") || definition.depends_on("z"));
            let env = env_at(at);
            let Ok(z_value) = definition.eval(&env) else {
                return Ok(());
            };
            let extended = env_at([at[0], at[1], z_value]);
            if let (Ok(direct), Ok(via_inline)) = (expr.eval(&extended), inlined.eval(&env)) {
                prop_assert_eq!(
                    direct.to_bits(),
                    via_inline.to_bits(),
                    "{} with z = {}",
                    expr,
                    definition
                );
            }
            Ok(())
        },
    );
    assert!(result.is_ok(), "{result:?}");
}
