//! Table-driven tests of the expression parser, printer and simplifier.
//!
//! Each table is rendered to text and compared with an `expect!` snapshot;
//! run with `UPDATE_EXPECT=1` to accept intentional changes.

use expect_test::{Expect, expect};
use model_spec::expr::{Expr, Func, MAX_DEPTH, parse};

/// Fully parenthesised rendering that makes the tree shape visible.
fn tree(e: &Expr) -> String {
    match e {
        Expr::Num(v) => format!("{v:?}"),
        Expr::Var(name) => name.clone(),
        Expr::Neg(a) => format!("(neg {})", tree(a)),
        Expr::Add(a, b) => format!("(+ {} {})", tree(a), tree(b)),
        Expr::Sub(a, b) => format!("(- {} {})", tree(a), tree(b)),
        Expr::Mul(a, b) => format!("(* {} {})", tree(a), tree(b)),
        Expr::Div(a, b) => format!("(/ {} {})", tree(a), tree(b)),
        Expr::Pow(a, n) => format!("(^ {} {n})", tree(a)),
        Expr::Call(f, args) => {
            let args: Vec<String> = args.iter().map(tree).collect();
            format!("({} {})", f.name(), args.join(" "))
        }
    }
}

/// Renders each input through `render`, one `input => output` line each.
fn table(inputs: &[&str], render: impl Fn(&str) -> String) -> String {
    inputs
        .iter()
        .map(|input| format!("{input:<28} => {}\n", render(input)))
        .collect()
}

fn check_table(inputs: &[&str], render: impl Fn(&str) -> String, expected: Expect) {
    expected.assert_eq(&table(inputs, render));
}

fn parsed_or_error(src: &str, render: impl Fn(&Expr) -> String) -> String {
    match parse(src) {
        Ok(parsed) => render(&parsed.expr),
        Err(error) => format!("error at column {}: {error}", error.column(src)),
    }
}

#[test]
fn precedence_and_associativity() {
    check_table(
        &[
            "1 + 2 * 3",
            "(1 + 2) * 3",
            "a - b - c",
            "a / b / c",
            "a * b / c * d",
            "-x^2",
            "-2^2",
            "(-2)^2",
            "x^-2",
            "x^(-2)",
            "x^2^3",
            "x^-2^2",
            "x^(-2)^2",
            "x^2.0",
            "a * -b",
            "a - -b",
            "--x",
            "-(a + b) * c",
            ".5 + 1e-3 + 1. + 2E+2",
            "sat(x, l) + clamp(x, lo, hi)",
            "atan2(sin(t), cos(t))",
        ],
        |src| parsed_or_error(src, tree),
        expect![[r#"
            1 + 2 * 3                    => (+ 1.0 (* 2.0 3.0))
            (1 + 2) * 3                  => (* (+ 1.0 2.0) 3.0)
            a - b - c                    => (- (- a b) c)
            a / b / c                    => (/ (/ a b) c)
            a * b / c * d                => (* (/ (* a b) c) d)
            -x^2                         => (neg (^ x 2))
            -2^2                         => (neg (^ 2.0 2))
            (-2)^2                       => (^ (neg 2.0) 2)
            x^-2                         => (^ x -2)
            x^(-2)                       => (^ x -2)
            x^2^3                        => (^ x 8)
            x^-2^2                       => (^ x -4)
            x^(-2)^2                     => (^ x 4)
            x^2.0                        => (^ x 2)
            a * -b                       => (* a (neg b))
            a - -b                       => (- a (neg b))
            --x                          => (neg (neg x))
            -(a + b) * c                 => (* (neg (+ a b)) c)
            .5 + 1e-3 + 1. + 2E+2        => (+ (+ (+ 0.5 0.001) 1.0) 200.0)
            sat(x, l) + clamp(x, lo, hi) => (+ (sat x l) (clamp x lo hi))
            atan2(sin(t), cos(t))        => (atan2 (sin t) (cos t))
        "#]],
    );
}

#[test]
fn display_uses_minimal_parentheses() {
    check_table(
        &[
            "(a + b) + c",
            "a + (b + c)",
            "a - (b - c)",
            "a - (b + c)",
            "(a * b) * c",
            "a * (b * c)",
            "a * (b / c)",
            "a / (b * c)",
            "-(a * b)",
            "(-a) * b",
            "(-x)^2",
            "(x^2)^3",
            "-(x^2)",
            "((x))",
            "(a + b)^-1",
            "sin((a + b)) * (c)",
            "0.1 + 1e-7 + 1e300 + 123.0 + 2.5e15",
            "-(-(x))",
        ],
        |src| parsed_or_error(src, |e| e.to_string()),
        expect![[r#"
            (a + b) + c                  => a + b + c
            a + (b + c)                  => a + (b + c)
            a - (b - c)                  => a - (b - c)
            a - (b + c)                  => a - (b + c)
            (a * b) * c                  => a * b * c
            a * (b * c)                  => a * (b * c)
            a * (b / c)                  => a * (b / c)
            a / (b * c)                  => a / (b * c)
            -(a * b)                     => -(a * b)
            (-a) * b                     => -a * b
            (-x)^2                       => (-x)^2
            (x^2)^3                      => (x^2)^3
            -(x^2)                       => -x^2
            ((x))                        => x
            (a + b)^-1                   => (a + b)^-1
            sin((a + b)) * (c)           => sin(a + b) * c
            0.1 + 1e-7 + 1e300 + 123.0 + 2.5e15 => 0.1 + 1e-7 + 1e300 + 123 + 2500000000000000.0
            -(-(x))                      => --x
        "#]],
    );
}

#[test]
fn display_of_negative_literals_reparses_to_the_same_value() {
    let x = || Expr::var("x");
    let cases = [
        (Expr::pow(Expr::num(-2.0), 2), "(-2)^2"),
        (Expr::sub(x(), Expr::num(-2.0)), "x - -2"),
        (Expr::add(Expr::num(-0.5), x()), "-0.5 + x"),
        (Expr::mul(Expr::num(-1.5), x()), "-1.5 * x"),
        (Expr::mul(x(), Expr::num(-1.5)), "x * -1.5"),
        (Expr::neg(Expr::num(-3.0)), "--3"),
        (Expr::num(-0.0), "-0"),
        (Expr::pow(x(), i32::MIN), "x^-2147483648"),
    ];
    let env = |name: &str| (name == "x").then_some(3.0);
    for (expr, text) in cases {
        assert_eq!(expr.to_string(), text);
        let reparsed = parse(text).map(|p| p.expr);
        let reparsed_value = reparsed.as_ref().map(|e| e.eval(&env).ok());
        let original_value = expr.eval(&env).ok();
        // Compare bit patterns so the sign of zero counts too.
        assert_eq!(
            reparsed_value.map(|v| v.map(f64::to_bits)),
            Ok(original_value.map(f64::to_bits)),
            "{text}"
        );
    }
}

#[test]
fn parse_errors_point_at_the_right_column() {
    check_table(
        &[
            "",
            "   ",
            "1 +",
            "(a + b",
            "a + b)",
            "sin(x",
            "max(a,)",
            "()",
            "a b",
            "2x",
            "1e",
            "1.2.3",
            ".",
            "1e999",
            "a $ b",
            "é + 1",
            "x + é",
            "foo(x)",
            "atan2(x)",
            "sin(x, y)",
            "clamp()",
            "sin + 1",
            "x^y",
            "x^2.5",
            "x^(2",
            "x^99999999999",
            "x^2^40",
            "x^3^-1",
            "+x",
            "a,b",
        ],
        |src| match parse(src) {
            Ok(parsed) => format!("ok: {}", parsed.expr),
            Err(error) => format!(
                "col {} bytes {}..{}: {error}",
                error.column(src),
                error.span.start,
                error.span.end
            ),
        },
        expect![[r#"
                                         => col 1 bytes 0..0: empty expression
                                         => col 4 bytes 3..3: empty expression
            1 +                          => col 4 bytes 3..3: unexpected end of input, expected an expression
            (a + b                       => col 1 bytes 0..1: unclosed '('
            a + b)                       => col 6 bytes 5..6: unmatched ')'
            sin(x                        => col 4 bytes 3..4: unclosed '(' of sin(...)
            max(a,)                      => col 7 bytes 6..7: expected an expression, found ')'
            ()                           => col 2 bytes 1..2: expected an expression, found ')'
            a b                          => col 3 bytes 2..3: expected an operator or end of input, found an identifier 'b'
            2x                           => col 1 bytes 0..2: invalid number '2x'
            1e                           => col 1 bytes 0..2: invalid number '1e'
            1.2.3                        => col 1 bytes 0..5: invalid number '1.2.3'
            .                            => col 1 bytes 0..1: invalid number '.'
            1e999                        => col 1 bytes 0..5: number '1e999' is too large for f64
            a $ b                        => col 3 bytes 2..3: unexpected character '$'
            é + 1                        => col 1 bytes 0..2: unexpected character 'é'
            x + é                        => col 5 bytes 4..6: unexpected character 'é'
            foo(x)                       => col 1 bytes 0..3: unknown function 'foo' (known: sin, cos, tan, atan2, sqrt, abs, min, max, clamp, sat)
            atan2(x)                     => col 1 bytes 0..8: atan2 takes 2 arguments, got 1
            sin(x, y)                    => col 1 bytes 0..9: sin takes 1 argument, got 2
            clamp()                      => col 1 bytes 0..7: clamp takes 3 arguments, got 0
            sin + 1                      => col 1 bytes 0..3: 'sin' is a function; call it as sin(...)
            x^y                          => col 3 bytes 2..3: expected an integer exponent, found an identifier 'y'
            x^2.5                        => col 3 bytes 2..5: exponent must be an integer, got 2.5
            x^(2                         => col 5 bytes 4..4: expected ')' after the exponent, found end of input
            x^99999999999                => col 3 bytes 2..13: exponent out of range
            x^2^40                       => col 3 bytes 2..6: exponent out of range
            x^3^-1                       => col 3 bytes 2..6: exponent 3^-1 is not an integer
            +x                           => col 1 bytes 0..1: unary '+' is not supported; remove it
            a,b                          => col 2 bytes 1..2: expected an operator or end of input, found ','
        "#]],
    );
}

#[test]
fn identifiers_are_listed_with_spans() {
    let src = "k_p * (theta - theta_ref) + sin(theta) * m_1";
    let parsed = parse(src).map_err(|e| e.to_string());
    let listed: Result<Vec<(String, &str)>, String> = parsed.map(|p| {
        p.identifiers
            .into_iter()
            .map(|(name, span)| {
                let text = src.get(span.start..span.end).unwrap_or("<bad span>");
                (name, text)
            })
            .collect()
    });
    let expected: Vec<(String, &str)> = ["k_p", "theta", "theta_ref", "theta", "m_1"]
        .iter()
        .map(|name| (name.to_string(), *name))
        .collect();
    assert_eq!(listed, Ok(expected));
}

#[test]
fn column_counts_chars_not_bytes() {
    // Non-ASCII whitespace is skipped, so the error is after two-byte chars.
    let src = "a\u{a0}\u{a0}+ )";
    let error = parse(src).err();
    assert_eq!(error.as_ref().map(|e| e.span.start), Some(7));
    assert_eq!(error.map(|e| e.column(src)), Some(6));
    let spaced = parse("  x\t+\ny ").map(|p| p.expr);
    assert_eq!(spaced, Ok(Expr::add(Expr::var("x"), Expr::var("y"))));
}

#[test]
fn nesting_is_bounded_without_stack_overflow() {
    let within = format!(
        "{}x{}",
        "(".repeat(MAX_DEPTH - 1),
        ")".repeat(MAX_DEPTH - 1)
    );
    assert!(parse(&within).is_ok());
    let hostile = [
        "(".repeat(100_000),
        format!(
            "{}x{}",
            "(".repeat(MAX_DEPTH + 1),
            ")".repeat(MAX_DEPTH + 1)
        ),
        format!("{}x", "-".repeat(100_000)),
        format!("{}x{}", "sin(".repeat(10_000), ")".repeat(10_000)),
        format!("x{}", "^2".repeat(100_000)),
        format!("x{}", "+x".repeat(100_000)),
        format!("x{}", "*x".repeat(100_000)),
    ];
    for src in &hostile {
        let message = parse(src).err().map(|e| e.message);
        assert!(
            message.as_deref().is_some_and(|m| m.contains("deep")),
            "{message:?}"
        );
    }
}

#[test]
fn simplify_rules() {
    check_table(
        &[
            "x + 0",
            "0 + x",
            "x - 0",
            "0 - x",
            "x - x",
            "x + x",
            "0 * x",
            "x * 0",
            "1 * x",
            "x * 1",
            "-1 * x",
            "x / 1",
            "0 / x",
            "x / x",
            "x^1",
            "x^0",
            "(x^2)^3",
            "--x",
            "-(a - b)",
            "a + -b",
            "a - -b",
            "-a + b",
            "2 * 3 + 4",
            "2 * (3 * x)",
            "(2 * x) * (3 * y)",
            "x * 2",
            "x * x",
            "x * x^2",
            "x^-1 * x",
            "(-x)^2",
            "(-x)^3",
            "-a * -b",
            "-(2 * x)",
            "a + -3",
            "sin(0) + cos(0)",
            "sqrt(-1)",
            "1 / 0",
            "abs(-abs(x))",
            "max(x, x) + min(y, y)",
            "clamp(5, 0, 1) * sat(-3, 2)",
            "(x + 0) * 1 - 0 * y",
            "1e300 * 1e300",
            "0^-1",
        ],
        |src| {
            parsed_or_error(src, |e| {
                let once = e.simplify();
                let twice = once.simplify();
                let idempotent = if once == twice {
                    ""
                } else {
                    "  (NOT IDEMPOTENT)"
                };
                format!("{once}{idempotent}")
            })
        },
        expect![[r#"
            x + 0                        => x
            0 + x                        => x
            x - 0                        => x
            0 - x                        => -x
            x - x                        => 0
            x + x                        => 2 * x
            0 * x                        => 0
            x * 0                        => 0
            1 * x                        => x
            x * 1                        => x
            -1 * x                       => -x
            x / 1                        => x
            0 / x                        => 0
            x / x                        => 1
            x^1                          => x
            x^0                          => 1
            (x^2)^3                      => x^6
            --x                          => x
            -(a - b)                     => b - a
            a + -b                       => a - b
            a - -b                       => a + b
            -a + b                       => b - a
            2 * 3 + 4                    => 10
            2 * (3 * x)                  => 6 * x
            (2 * x) * (3 * y)            => 6 * (x * y)
            x * 2                        => 2 * x
            x * x                        => x^2
            x * x^2                      => x^3
            x^-1 * x                     => 1
            (-x)^2                       => x^2
            (-x)^3                       => -x^3
            -a * -b                      => a * b
            -(2 * x)                     => -2 * x
            a + -3                       => a - 3
            sin(0) + cos(0)              => 1
            sqrt(-1)                     => sqrt(-1)
            1 / 0                        => 1 / 0
            abs(-abs(x))                 => abs(x)
            max(x, x) + min(y, y)        => x + y
            clamp(5, 0, 1) * sat(-3, 2)  => -2
            (x + 0) * 1 - 0 * y          => x
            1e300 * 1e300                => 1e300 * 1e300
            0^-1                         => 0^-1
        "#]],
    );
}

#[test]
fn func_names_round_trip_through_the_parser() {
    for func in Func::ALL {
        let args = vec!["x"; func.arity()].join(", ");
        let src = format!("{}({args})", func.name());
        let parsed = parse(&src).map(|p| p.expr);
        assert_eq!(
            parsed,
            Ok(Expr::call(func, vec![Expr::var("x"); func.arity()])),
            "{src}"
        );
    }
}
