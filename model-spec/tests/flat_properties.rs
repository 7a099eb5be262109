//! Property tests of the flat-program compiler over random expressions (the generator of
//! `expr_properties.rs`, shared in `common/`):
//!
//! - exact programs over `f64` agree with [`Expr::eval`] **bit for bit**, values and
//!   failures alike, whether a name is a variable, a bound parameter or a folded constant,
//!   and with several outputs sharing subexpressions. Bit for bit, not to an ulp, because
//!   an exact program performs the same IEEE operations and libm calls on the same
//!   operands as the tree, and folds constants with the tree evaluator itself;
//! - exact programs over intervals agree with [`Expr::eval_interval`] bit for bit, and so
//!   enclose every point value;
//! - fused programs agree with [`Expr::eval`] within rounding.
//!
//! Each property counts how many cases were checked (rather than skipped because the
//! expression fails there) and asserts that a clear majority were. Set
//! `TWSBR_PROPTEST_SCALE=N` to run N times as many cases.

mod common;

use common::{Coverage, VARS, any_expr, interval_box, point, runner, smooth_expr};
use model_spec::expr::Expr;
use model_spec::flat::{Arithmetic, FlatError, FlatProgram, Registers, Signature, Value};
use model_spec::interval::Interval;
use proptest::prelude::*;

/// How `z` enters a program: per evaluation, bound once, or folded at compile time.
#[derive(Clone, Copy, Debug)]
enum Role {
    Variable,
    Parameter,
    Constant,
}

fn role() -> impl Strategy<Value = Role> {
    prop_oneof![
        Just(Role::Variable),
        Just(Role::Parameter),
        Just(Role::Constant)
    ]
}

/// Points that also hit exact zeros and equal coordinates, where divisions and roots fail.
fn edge_point() -> impl Strategy<Value = [f64; 3]> {
    let coordinate = prop_oneof![
        3 => -2.0..2.0f64,
        1 => prop::sample::select(&[-1.0, -0.0, 0.0, 0.5, 1.0, 2.0][..]),
    ];
    [coordinate.clone(), coordinate.clone(), coordinate]
}

/// A compiled program with `z` in `role` and its registers, `z` bound to `z_value`.
struct Compiled<V> {
    program: FlatProgram,
    registers: Result<Registers<V>, FlatError>,
    role: Role,
}

impl<V: Value> Compiled<V> {
    fn new(exprs: &[Expr], role: Role, z_value: V, z_constant: f64, fused: bool) -> Compiled<V> {
        let constants = move |name: &str| (name == "z").then_some(z_constant);
        let (variables, parameters): (&[&str], &[&str]) = match role {
            Role::Variable => (&VARS, &[]),
            Role::Parameter => (&VARS[..2], &VARS[2..]),
            Role::Constant => (&VARS[..2], &[]),
        };
        let signature = Signature::new(variables)
            .with_parameters(parameters)
            .with_constants(&constants);
        let arithmetic = if fused {
            Arithmetic::Fused
        } else {
            Arithmetic::Exact
        };
        let program = match FlatProgram::compile(exprs, &signature, arithmetic) {
            Ok(program) => program,
            Err(error) => panic!("{exprs:?} does not compile: {error}"),
        };
        let bound: &[V] = match role {
            Role::Parameter => &[z_value],
            Role::Variable | Role::Constant => &[],
        };
        let registers = program.registers(bound);
        Compiled {
            program,
            registers,
            role,
        }
    }

    /// Every output at `at` (`z` taken from the binding unless it is a variable).
    fn eval(&mut self, at: [V; 3]) -> Result<Vec<V>, FlatError> {
        let variables: &[V] = match self.role {
            Role::Variable => &at,
            Role::Parameter | Role::Constant => &at[..2],
        };
        let mut outputs = vec![V::zero(); self.program.n_outputs()];
        let registers = self.registers.as_mut().map_err(|error| error.clone())?;
        self.program.eval(registers, variables, &mut outputs)?;
        Ok(outputs)
    }
}

/// The expression and its direct subexpressions: several outputs sharing subtrees.
fn with_children(expr: &Expr) -> Vec<Expr> {
    std::iter::once(expr.clone())
        .chain(expr.children().into_iter().cloned())
        .collect()
}

#[test]
fn exact_programs_match_the_tree_evaluator_bit_for_bit() {
    let coverage = Coverage::new("exact f64 = Expr::eval");
    let result = runner(4000).run(&(any_expr(), edge_point(), role()), |(expr, at, role)| {
        let exprs = with_children(&expr);
        let mut compiled = Compiled::new(&exprs, role, at[2], at[2], false);
        let env = |name: &str| VARS.iter().position(|v| *v == name).map(|i| at[i]);
        let tree: Result<Vec<f64>, _> = exprs.iter().map(|e| e.eval(&env)).collect();
        let flat = compiled.eval(at);
        coverage.attempt();
        match (tree, flat) {
            (Ok(tree), Ok(flat)) => {
                coverage.check();
                let tree_bits: Vec<u64> = tree.iter().map(|v| v.to_bits()).collect();
                let flat_bits: Vec<u64> = flat.iter().map(|v| v.to_bits()).collect();
                prop_assert_eq!(
                    tree_bits,
                    flat_bits,
                    "{} at {:?} ({:?}): tree {:?}, flat {:?}",
                    expr,
                    at,
                    role,
                    tree,
                    flat
                );
            }
            (Err(_), Err(_)) => {}
            (tree, flat) => prop_assert!(
                false,
                "{expr} at {at:?} ({role:?}): tree {tree:?}, flat {flat:?}"
            ),
        }
        Ok(())
    });
    assert!(result.is_ok(), "{result:?}");
    coverage.assert_at_least(0.5);
}

fn same_interval(a: Interval, b: Interval) -> bool {
    a.lo.to_bits() == b.lo.to_bits() && a.hi.to_bits() == b.hi.to_bits()
}

#[test]
fn exact_interval_programs_match_the_tree_and_enclose_point_values() {
    let coverage = Coverage::new("exact intervals = Expr::eval_interval, enclosing points");
    let strategy = (
        any_expr(),
        interval_box(),
        prop::collection::vec(point(), 8),
        role(),
    );
    let result = runner(3000).run(&strategy, |(expr, mut bounds, fractions, role)| {
        // A folded constant is a point.
        if let Role::Constant = role {
            bounds[2] = Interval::point(bounds[2].lo);
        }
        let exprs = with_children(&expr);
        let mut boxes = Compiled::new(&exprs, role, bounds[2], bounds[2].lo, false);
        let env = |name: &str| VARS.iter().position(|v| *v == name).map(|i| bounds[i]);
        let tree: Result<Vec<Interval>, _> = exprs.iter().map(|e| e.eval_interval(&env)).collect();
        let flat = boxes.eval(bounds);
        coverage.attempt();
        let enclosure = match (tree, flat) {
            (Ok(tree), Ok(flat)) => {
                let same = tree.iter().zip(&flat).all(|(a, b)| same_interval(*a, *b));
                prop_assert!(same, "{expr} on {bounds:?}: tree {tree:?}, flat {flat:?}");
                flat[0]
            }
            (Err(_), Err(_)) => return Ok(()),
            (tree, flat) => {
                prop_assert!(false, "{expr} on {bounds:?}: tree {tree:?}, flat {flat:?}");
                return Ok(());
            }
        };
        // Corners, then interior points (fractions mapped from [-2, 2] to [0, 1]).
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
            let mut compiled = Compiled::new(&exprs[..1], role, at[2], at[2], false);
            if let Ok(value) = compiled.eval(at) {
                any_evaluated = true;
                prop_assert!(
                    enclosure.contains(value[0]),
                    "{expr} at {at:?} = {} not in {enclosure}",
                    value[0]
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

/// Fused programs reassociate, so they are held to the rounding the exact evaluation can
/// see: the width of the tree's enclosure on the point (its accumulated rounding, with
/// every cancellation and amplification) plus a relative margin. A wrong fold is off by
/// far more.
fn check_fused(expr: &Expr, at: [f64; 3], role: Role, coverage: &Coverage) -> Result<(), String> {
    let env = |name: &str| VARS.iter().position(|v| *v == name).map(|i| at[i]);
    let point_box = |name: &str| {
        VARS.iter()
            .position(|v| *v == name)
            .map(|i| Interval::point(at[i]))
    };
    let mut fused = Compiled::new(std::slice::from_ref(expr), role, at[2], at[2], true);
    coverage.attempt();
    let (Ok(tree), Ok(enclosure)) = (expr.eval(&env), expr.eval_interval(&point_box)) else {
        return Ok(());
    };
    if !enclosure.is_finite() {
        return Ok(());
    }
    let value = fused.eval(at).map_err(|error| {
        format!("{expr} at {at:?} ({role:?}): the tree gives {tree}, fused fails: {error}")
    })?[0];
    coverage.check();
    let tolerance = 16.0 * enclosure.width() + 1e-12 * (1.0 + enclosure.mag());
    if (value - tree).abs() <= tolerance {
        Ok(())
    } else {
        Err(format!(
            "{expr} at {at:?} ({role:?}): fused {value}, tree {tree}, enclosure {enclosure}"
        ))
    }
}

#[test]
fn fused_programs_agree_with_the_tree_within_rounding() {
    for (name, strategy) in [
        ("smooth", smooth_expr().boxed()),
        ("any", any_expr().boxed()),
    ] {
        let coverage = Coverage::new(name);
        let result = runner(3000).run(&(strategy, point(), role()), |(expr, at, role)| {
            check_fused(&expr, at, role, &coverage).map_err(TestCaseError::fail)
        });
        assert!(result.is_ok(), "{name}: {result:?}");
        coverage.assert_at_least(0.5);
    }
}
