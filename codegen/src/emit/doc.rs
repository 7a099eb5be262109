//! The documentation both emitters print: every item's format, proven range, error bound
//! and spec entry, as lines of text that each language wraps in its own comment syntax.
//!
//! Two rules for numbers:
//! - an **error bound** is printed with four significant digits rounded **up**
//!   ([`bound_up`]), so a printed bound is never below the proven one;
//! - a **real value from the spec or the design** (a gain, a law's coefficient) is printed
//!   as the shortest decimal within 10⁻¹² (relative) of it ([`number`]), so that float
//!   noise such as `-0.42600000000000027` reads `-0.426`; 10⁻¹² is far below the 2⁻³¹
//!   relative resolution of the finest stored gain. A raw value's real meaning is printed
//!   with `=` when the printed digits are exact and with `≈` when they are rounded.

use model_spec::expr::Expr;

use super::Dialect;
use super::Owner;
use crate::fixed::{
    CompiledModule, Format, InputInfo, OutputInfo, StateErrorBound, StateInfo, Table,
};
use crate::program::{InputKind, InputSignal, Output, StateVariable};

/// The relative distance within which [`number`] may move a value to shorten it.
pub const NUMBER_TOLERANCE: f64 = 1e-12;

/// An upper bound printed with four significant digits, rounded up (`2.39435e-4` prints
/// `2.395e-4`); `0` for zero and `unbounded` for a bound that is not finite.
pub fn bound_up(x: f64) -> String {
    if !x.is_finite() {
        return "unbounded".to_string();
    }
    if x <= 0.0 {
        return "0".to_string();
    }
    let nearest = format!("{x:.3e}");
    if nearest.parse::<f64>().is_ok_and(|printed| printed > x) {
        return nearest;
    }
    // Bump the last digit: the printed decimal is then strictly above `x`.
    let Some((mantissa, exponent)) = nearest.split_once('e') else {
        return nearest;
    };
    let (Ok(mantissa), Ok(mut exponent)) = (mantissa.parse::<f64>(), exponent.parse::<i32>())
    else {
        return nearest;
    };
    let mut digits = (mantissa * 1000.0).round() as u32 + 1;
    if digits >= 10_000 {
        digits /= 10;
        exponent += 1;
    }
    format!("{}.{:03}e{exponent}", digits / 1000, digits % 1000)
}

/// The shortest decimal within [`NUMBER_TOLERANCE`] (relative) of `x`, as the f64 nearest
/// to it.
pub fn shortest_value(x: f64) -> f64 {
    if x == 0.0 || !x.is_finite() || (x.fract() == 0.0 && x.abs() < 1e15) {
        return x;
    }
    for digits in 1..=17 {
        let text = format!("{:.*e}", digits - 1, x);
        if let Ok(value) = text.parse::<f64>()
            && (value - x).abs() <= x.abs() * NUMBER_TOLERANCE
        {
            return value;
        }
    }
    x
}

/// A real value from the spec or the design, printed as [`shortest_value`].
pub fn number(x: f64) -> String {
    let value = shortest_value(x);
    if value == 0.0 {
        "0".to_string()
    } else if (1e-4..1e9).contains(&value.abs()) {
        format!("{value}")
    } else {
        format!("{value:e}")
    }
}

/// A compact rendering of a raw value's real meaning: `= v` when `v` is exact, `≈ v` when
/// it is rounded to six significant places.
pub fn approx(x: f64) -> String {
    let text = crate::fixed::short_number(x);
    if text.parse::<f64>().is_ok_and(|v| v == x) {
        format!("= {text}")
    } else {
        format!("≈ {text}")
    }
}

fn map_numbers(expr: &Expr) -> Expr {
    let boxed = |e: &Expr| Box::new(map_numbers(e));
    match expr {
        Expr::Num(x) => Expr::Num(shortest_value(*x)),
        Expr::Var(name) => Expr::Var(name.clone()),
        Expr::Neg(a) => Expr::Neg(boxed(a)),
        Expr::Add(a, b) => Expr::Add(boxed(a), boxed(b)),
        Expr::Sub(a, b) => Expr::Sub(boxed(a), boxed(b)),
        Expr::Mul(a, b) => Expr::Mul(boxed(a), boxed(b)),
        Expr::Div(a, b) => Expr::Div(boxed(a), boxed(b)),
        Expr::Pow(a, n) => Expr::Pow(boxed(a), *n),
        Expr::Call(func, args) => Expr::Call(*func, args.iter().map(map_numbers).collect()),
    }
}

/// An expression with its numbers printed as [`number`] does.
pub fn expression(expr: &Expr) -> String {
    map_numbers(expr).to_string()
}

/// Expression text (as the compiler recorded it) with its numbers printed as [`number`]
/// does; text that does not parse is kept.
pub fn expression_text(text: &str) -> String {
    match text.parse::<Expr>() {
        Ok(expr) => expression(&expr),
        Err(_) => text.to_string(),
    }
}

/// `x` with at most seven significant digits, rounded towards `+inf` (`up`) or `-inf`, so
/// that a printed range never claims less than the proven one.
pub fn directed(x: f64, up: bool) -> String {
    if x == 0.0 || !x.is_finite() || (x.fract() == 0.0 && x.abs() < 1e9) {
        return number(x);
    }
    let nearest = format!("{x:.6e}");
    let Some((mantissa, exponent)) = nearest.split_once('e') else {
        return nearest;
    };
    let (Ok(value), Ok(mantissa), Ok(exponent)) = (
        nearest.parse::<f64>(),
        mantissa.parse::<f64>(),
        exponent.parse::<i32>(),
    ) else {
        return nearest;
    };
    let wrong_side = if up { value < x } else { value > x };
    if !wrong_side {
        return number(value);
    }
    // One unit in the seventh digit, in the direction asked.
    let step = if up { 1e-6 } else { -1e-6 };
    let moved: f64 = format!("{:.6}e{exponent}", mantissa + step)
        .parse()
        .unwrap_or(value);
    number(moved)
}

/// `` `[lo, hi]` `` for a declared or proven range, rounded outwards.
pub fn range(lo: f64, hi: f64) -> String {
    format!("`[{}, {}]`", directed(lo, false), directed(hi, true))
}

/// The documentation of a coefficient constant; `entry` is the spec entry of a named one.
pub fn coefficient(
    real: f64,
    radius: f64,
    origin: &str,
    item: &str,
    entry: Option<&str>,
    format: Format,
    raw: i32,
) -> Vec<String> {
    let held = format.to_real(i64::from(raw));
    let error = (real - held).abs() + radius;
    let error = if error == 0.0 {
        "exact".to_string()
    } else {
        format!("error ≤ {}", bound_up(error))
    };
    let entry = entry.map(|entry| format!("; {entry}")).unwrap_or_default();
    vec![
        format!(
            "The constant {} (from `{}` in `{item}`{entry}) as {format}: raw {raw} {}, {error}.",
            number(real),
            expression_text(origin),
            approx(held)
        ),
        String::new(),
        format!("{}.", format.describe()),
    ]
}

/// The documentation of a field's fraction-bits constant.
pub fn frac(dialect: &dyn Dialect, owner: Owner, field: &str, format: Format) -> Vec<String> {
    vec![format!(
        "Fraction bits of `{}`, {}: real = raw · 2^-{}.",
        dialect.field(owner, field),
        format.describe(),
        format.frac
    )]
}

/// The documentation of a field's smallest (`which = "Smallest"`) or largest raw value;
/// `kept` says how the range is kept.
pub fn limit(
    dialect: &dyn Dialect,
    owner: Owner,
    field: &str,
    format: Format,
    which: &str,
    raw: i64,
    declared: f64,
) -> Vec<String> {
    let kept = match owner {
        Owner::State => format!("held (read and written clamped by `{}`)", dialect.step()),
        _ => format!("that `{}` keeps", dialect.step()),
    };
    vec![format!(
        "{which} raw `{}` {kept}: {raw} {} (declared {}).",
        dialect.field(owner, field),
        approx(format.to_real(raw)),
        number(declared)
    )]
}

/// The documentation of an input field.
pub fn input_field(dialect: &dyn Dialect, info: &InputInfo, input: &InputSignal) -> Vec<String> {
    let kind = match input.kind {
        InputKind::Quantity => format!(
            "quantize the real value by rounding to nearest (error ≤ {})",
            bound_up(info.quantization_error)
        ),
        InputKind::RawCode { .. } => "a raw integer code, exact".to_string(),
    };
    let [_, min, max] = super::limit_names(&info.field);
    vec![
        format!("`{}` [{}]: {}", input.name, input.unit, input.doc),
        String::new(),
        format!(
            "{}. Declared range {}; `{}` clamps the raw value to `{}..={}`; {kind}.",
            info.format.describe(),
            range(info.range.lo, info.range.hi),
            dialect.step(),
            dialect.constant(&min),
            dialect.constant(&max)
        ),
    ]
}

/// The documentation of a state field.
pub fn state_field(dialect: &dyn Dialect, info: &StateInfo, state: &StateVariable) -> Vec<String> {
    let trajectory = match info.trajectory {
        StateErrorBound::Invariant(e) => format!(
            "along any trajectory from `{}` it stays within {} of the real state (verified invariant)",
            dialect.init(),
            bound_up(e)
        ),
        StateErrorBound::OneStepOnly => {
            "its update accumulates rounding, so only the one-step bound holds".to_string()
        }
    };
    let update = match info.update_error {
        Some(e) => format!(
            "one-step update error ≤ {} (held state taken as exact)",
            bound_up(e)
        ),
        None => "no update: it keeps its value".to_string(),
    };
    let [_, min, max] = super::limit_names(&info.field);
    vec![
        format!("`{}` [{}]: {}", state.name, state.unit, state.doc),
        String::new(),
        format!(
            "{}. Range {}, held clamped to `{}..={}`; initial {} (raw {}). {update}; {trajectory}.",
            info.format.describe(),
            range(info.range.lo, info.range.hi),
            dialect.constant(&min),
            dialect.constant(&max),
            number(state.initial),
            info.initial_raw
        ),
    ]
}

/// The documentation of an output field.
pub fn output_field(info: &OutputInfo, output: &Output) -> Vec<String> {
    let steady = match info.steady_error_bound {
        Some(e) => format!("; along any trajectory ≤ {}", bound_up(e)),
        None => "; no trajectory bound (it depends on an accumulating state)".to_string(),
    };
    vec![
        format!("`{}` [{}]: {}", output.name, output.unit, output.doc),
        String::new(),
        format!(
            "{}. Proven range {}. Error ≤ {} against the law at the real inputs, ≤ {} at the quantized inputs{steady}.",
            info.format.describe(),
            range(info.range.lo, info.range.hi),
            bound_up(info.error_bound),
            bound_up(info.arithmetic_error_bound)
        ),
        String::new(),
        format!("`{} = {}`", output.name, expression(&output.expr)),
    ]
}

/// The documentation of a lookup table.
pub fn table(table: &Table) -> Vec<String> {
    let domain = table.domain();
    let step = table.arg_format.lsb() * f64::from(1u32 << table.shift);
    vec![
        format!(
            "`{}` over {} by linear interpolation: {} entries spaced 2^{} raw argument steps ({}), argument {}, entries {}.",
            table.function.name(),
            range(domain.lo, domain.hi),
            table.entries.len(),
            table.shift,
            number(step),
            table.arg_format,
            table.out_format
        ),
        String::new(),
        format!(
            "Worst lookup error at an exact argument: {} (interpolation {}, entry rounding {}, interpolation rounding ½ LSB = {}).",
            bound_up(table.max_error),
            bound_up(table.interpolation_error),
            bound_up(table.entry_error),
            bound_up(table.out_format.lsb() / 2.0)
        ),
    ]
}

/// The documentation of a table's first-entry argument constant.
pub fn table_x0(table: &Table) -> Vec<String> {
    vec![format!(
        "Raw argument ({}) of the first entry of `{}`.",
        table.arg_format, table.name
    )]
}

/// The documentation of a table's spacing constant.
pub fn table_shift(table: &Table) -> Vec<String> {
    vec![format!(
        "Log2 of the spacing of `{}` in raw argument steps.",
        table.name
    )]
}

/// The documentation of the `atan2` constants `ATAN2_HALF_PI` and `ATAN2_PI`.
pub fn atan2_constants(dialect: &dyn Dialect, error: f64) -> [Vec<String>; 2] {
    let frac = crate::fixed::ATAN_FRAC;
    [
        vec![format!(
            "pi/2 with {frac} fraction bits (the `atan2` angle format, Q16.15 (i32))."
        )],
        vec![format!(
            "pi with {frac} fraction bits; together with `{}` off by at most {}.",
            dialect.constant("ATAN2_HALF_PI"),
            bound_up(error)
        )],
    ]
}

/// The module's documentation: origin, law, error bounds and cost.
pub fn module(dialect: &dyn Dialect, module: &CompiledModule) -> Vec<String> {
    let program = module.program();
    let mut lines = Vec::new();
    lines.push(if program.doc.is_empty() {
        format!("The `{}` firmware module.", program.name)
    } else {
        program.doc.clone()
    });
    lines.push(String::new());
    lines.push(format!(
        "Spec entry: `{}`. Generated by the twsbr fixed-point compiler; do not edit.",
        program.origin
    ));
    lines.push(String::new());
    lines.push("# Law".to_string());
    lines.push(String::new());
    lines.push(
        "Each step clamps the inputs and states to their declared ranges, then computes, in order:"
            .to_string(),
    );
    lines.push(String::new());
    for binding in &program.bindings {
        lines.push(format!(
            "- `{} = {}` [{}]",
            binding.name,
            expression(&binding.expr),
            binding.unit
        ));
    }
    for output in &program.outputs {
        lines.push(format!(
            "- output `{} = {}` [{}]",
            output.name,
            expression(&output.expr),
            output.unit
        ));
    }
    for update in &program.updates {
        let range = program
            .states
            .iter()
            .find(|s| s.name == update.state)
            .map(|s| s.range);
        let (lo, hi) = range.map_or((0.0, 0.0), |r| (r.lo, r.hi));
        lines.push(format!(
            "- next `{}' = clamp({}, {}, {})`",
            update.state,
            expression(&update.expr),
            number(lo),
            number(hi)
        ));
    }
    lines.push(String::new());
    lines.push("# Error bounds".to_string());
    lines.push(String::new());
    lines.push(format!(
        "Sound bounds on |fixed − real| (printed rounded up), worst over {} analysis pieces: against the law at the real inputs with the held states exact (one step), at the quantized inputs (arithmetic only), and along any trajectory from `{}`.",
        module.pieces(),
        dialect.init()
    ));
    lines.push(String::new());
    lines.push(
        "| output | format | proven range | one step | arithmetic | trajectory |".to_string(),
    );
    lines.push("|---|---|---|---|---|---|".to_string());
    for info in module.outputs() {
        lines.push(format!(
            "| `{}` | {} | {} | {} | {} | {} |",
            info.name,
            info.format,
            range(info.range.lo, info.range.hi),
            bound_up(info.error_bound),
            bound_up(info.arithmetic_error_bound),
            info.steady_error_bound.map_or("—".to_string(), bound_up)
        ));
    }
    if !module.states().is_empty() {
        lines.push(String::new());
        lines.push("| state | format | one-step update | trajectory |".to_string());
        lines.push("|---|---|---|---|".to_string());
        for info in module.states() {
            lines.push(format!(
                "| `{}` | {} | {} | {} |",
                info.name,
                info.format,
                info.update_error.map_or("—".to_string(), bound_up),
                match info.trajectory {
                    StateErrorBound::Invariant(e) => bound_up(e),
                    StateErrorBound::OneStepOnly => "one step only".to_string(),
                }
            ));
        }
    }
    let counts = module.op_counts();
    lines.push(String::new());
    lines.push(format!(
        "Cost per step: {} multiplies, {} divisions, {} lookups, {} adds, {} shifts ({} bits), {} compares; {} bytes of state, {} bytes of tables and constants.",
        counts.muls,
        counts.divs,
        counts.lookups,
        counts.adds,
        counts.shifts,
        counts.shift_bits,
        counts.compares,
        module.ram_bytes(),
        module.rom_bytes()
    ));
    lines
}

/// The step function's documentation, with the one-step bound of every live local.
pub fn step(module: &CompiledModule) -> Vec<String> {
    let mut lines = vec![
        "One period: clamps inputs and states to their declared ranges, evaluates the law, stores the next states (clamped) and returns the outputs. No loops, no division by zero, no overflow: every value's range is proven.".to_string(),
    ];
    let live: Vec<_> = module.bindings().iter().filter(|b| b.live).collect();
    if !live.is_empty() {
        lines.push(String::new());
        lines.push("Locals (one-step error against the law at the real inputs):".to_string());
        lines.push(String::new());
        for info in live {
            lines.push(format!(
                "- `{}`: {}, range {}, error ≤ {}",
                info.name,
                info.format,
                range(info.range.lo, info.range.hi),
                bound_up(info.error_bound)
            ));
        }
    }
    lines
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bounds_are_rounded_up() {
        let cases: &[(f64, &str)] = &[
            (2.39435e-4, "2.395e-4"),
            (2.394e-4, "2.395e-4"),
            (1.0, "1.001e0"),
            (9.9999e-3, "1.000e-2"),
            (9.9995e-3, "1.000e-2"),
            (0.0, "0"),
            (f64::INFINITY, "unbounded"),
        ];
        for &(x, expected) in cases {
            assert_eq!(bound_up(x), expected, "{x}");
        }
        let mut x = 1.234_567e-9;
        for _ in 0..2000 {
            let printed: f64 = bound_up(x).parse().unwrap_or(f64::NAN);
            assert!(
                printed > x && printed <= x * 1.0021,
                "{x} printed {printed}"
            );
            x *= 1.013_7;
        }
    }

    #[test]
    fn ranges_are_rounded_outwards() {
        let cases: &[(f64, f64, &str)] = &[
            (-1.471127674304, 1.470933920915, "`[-1.471128, 1.470934]`"),
            (-0.6, 0.6, "`[-0.6, 0.6]`"),
            (-19.6, 19.56171875, "`[-19.6, 19.56172]`"),
            (0.0, 5.0, "`[0, 5]`"),
        ];
        for &(lo, hi, expected) in cases {
            assert_eq!(range(lo, hi), expected);
        }
        let mut x = 1.234_567_891e-7;
        for _ in 0..2000 {
            let up: f64 = directed(x, true).parse().unwrap_or(f64::NAN);
            let down: f64 = directed(-x, false).parse().unwrap_or(f64::NAN);
            assert!(up >= x && down <= -x, "{x}: {up} {down}");
            x *= 1.0173;
        }
    }

    #[test]
    fn numbers_lose_float_noise_only() {
        let cases: &[(f64, &str)] = &[
            (-0.42600000000000027, "-0.426"),
            (-6.682317857142859, "-6.68231785714"),
            (0.75, "0.75"),
            (-5.0, "-5"),
            (1.5e-7, "1.5e-7"),
            (0.0, "0"),
        ];
        for &(x, expected) in cases {
            assert_eq!(number(x), expected, "{x}");
        }
    }
}
