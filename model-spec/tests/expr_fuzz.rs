//! Fuzz-style robustness test: `parse` and every pass over its output must
//! never panic, whatever the input.
//!
//! Inputs are random bytes (made into strings lossily), random Unicode, and
//! "token soup" drawn from the grammar's own alphabet so that many inputs get
//! deep into the parser and many parse successfully. Successful parses are
//! then printed and re-parsed (which must reproduce the tree exactly), and
//! evaluated, interval-evaluated, simplified, differentiated and
//! dimension-checked.
//!
//! The case count comes from `TWSBR_FUZZ_CASES` (default 20 000); CI runs
//! `TWSBR_FUZZ_CASES=1000000 cargo test --release -p model-spec --test expr_fuzz`.
//! The generator is a fixed-seed PRNG, so a failure is reproducible from the
//! printed case index; `TWSBR_FUZZ_SEED` picks another stream.

use model_spec::expr::{Expr, parse};
use model_spec::interval::Interval;
use model_spec::units::Dimension;

/// SplitMix64: tiny, fast, and good enough to drive a fuzzer.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in `0..n` (n > 0; slight modulo bias is irrelevant here).
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }

    fn pick<'a>(&mut self, items: &[&'a str]) -> &'a str {
        items.get(self.below(items.len())).copied().unwrap_or("")
    }
}

const TOKENS: &[&str] = &[
    "x",
    "y",
    "theta",
    "_k1",
    "sin",
    "cos",
    "tan",
    "atan2",
    "sqrt",
    "abs",
    "min",
    "max",
    "clamp",
    "sat",
    "exp",
    "(",
    "(",
    ")",
    ")",
    ",",
    "+",
    "-",
    "-",
    "*",
    "/",
    "^",
    "^",
    "0",
    "1",
    "2",
    "-1",
    "3.5",
    ".5",
    "1.",
    "1e-3",
    "2E+2",
    "1e999",
    "1e",
    "1.2.3",
    "9999999999",
    "2147483648",
    " ",
    "  ",
    "\t",
    "\n",
    "é",
    "\u{a0}",
    "$",
    "#",
    ".",
    "e",
    "E",
    "x^2",
    "((",
    "))",
    "sin(",
    "x^-",
];

const UNICODE_POOL: &[char] = &[
    'a',
    'Z',
    '0',
    '9',
    '.',
    '(',
    ')',
    '^',
    '-',
    '+',
    '*',
    '/',
    ',',
    ' ',
    'é',
    'π',
    '°',
    '∞',
    '中',
    '\u{0}',
    '\u{7f}',
    '\u{200b}',
    '\u{feff}',
    '\u{10ffff}',
    '😀',
    '\u{a0}',
    '\u{2028}',
];

/// A syntactically valid expression of bounded depth, as text.
fn grammatical(rng: &mut Rng, depth: usize, out: &mut String) {
    const ATOMS: &[&str] = &["x", "y", "theta", "0", "1", "2.5", ".5", "1e-3", "1e300"];
    if depth == 0 || rng.below(4) == 0 {
        out.push_str(rng.pick(ATOMS));
        return;
    }
    match rng.below(8) {
        0..=2 => {
            grammatical(rng, depth - 1, out);
            out.push_str(rng.pick(&[" + ", " - ", " * ", " / ", "+", "*"]));
            grammatical(rng, depth - 1, out);
        }
        3 => {
            out.push('-');
            grammatical(rng, depth - 1, out);
        }
        4 => {
            out.push('(');
            grammatical(rng, depth - 1, out);
            out.push_str(")^");
            out.push_str(rng.pick(&["2", "-1", "(-3)", "0", "2^2", "31", "-2147483648"]));
        }
        5 => {
            out.push('(');
            grammatical(rng, depth - 1, out);
            out.push(')');
        }
        _ => {
            let (name, arity) = match rng.below(10) {
                0 => ("sin", 1),
                1 => ("cos", 1),
                2 => ("tan", 1),
                3 => ("sqrt", 1),
                4 => ("abs", 1),
                5 => ("atan2", 2),
                6 => ("min", 2),
                7 => ("max", 2),
                8 => ("sat", 2),
                _ => ("clamp", 3),
            };
            out.push_str(name);
            out.push('(');
            for i in 0..arity {
                if i > 0 {
                    out.push_str(", ");
                }
                grammatical(rng, depth - 1, out);
            }
            out.push(')');
        }
    }
}

/// Deletes, duplicates or replaces one random byte-range (on char
/// boundaries) of `text`.
fn mutate(rng: &mut Rng, text: &str) -> String {
    let boundaries: Vec<usize> = text
        .char_indices()
        .map(|(i, _)| i)
        .chain(std::iter::once(text.len()))
        .collect();
    let a = boundaries
        .get(rng.below(boundaries.len()))
        .copied()
        .unwrap_or(0);
    let b = boundaries
        .get(rng.below(boundaries.len()))
        .copied()
        .unwrap_or(0);
    let (start, end) = (a.min(b), a.max(b));
    let (head, middle, tail) = (
        text.get(..start).unwrap_or(""),
        text.get(start..end).unwrap_or(""),
        text.get(end..).unwrap_or(""),
    );
    match rng.below(3) {
        0 => format!("{head}{tail}"),
        1 => format!("{head}{middle}{middle}{tail}"),
        _ => format!("{head}{}{tail}", rng.pick(TOKENS)),
    }
}

fn random_input(rng: &mut Rng) -> String {
    match rng.below(8) {
        6 | 7 => {
            let mut text = String::new();
            let depth = rng.below(6);
            grammatical(rng, depth, &mut text);
            if rng.below(2) == 0 {
                text = mutate(rng, &text);
            }
            text
        }
        0 => {
            let bytes: Vec<u8> = (0..rng.below(48)).map(|_| rng.next() as u8).collect();
            String::from_utf8_lossy(&bytes).into_owned()
        }
        1 => (0..rng.below(32))
            .map(|_| {
                UNICODE_POOL
                    .get(rng.below(UNICODE_POOL.len()))
                    .copied()
                    .unwrap_or('?')
            })
            .collect(),
        _ => {
            let count = rng.below(40);
            let mut text = String::new();
            for _ in 0..count {
                text.push_str(rng.pick(TOKENS));
                if rng.below(3) == 0 {
                    text.push(' ');
                }
            }
            text
        }
    }
}

fn env_value(_: &str) -> Option<f64> {
    Some(0.7)
}

fn env_interval(_: &str) -> Option<Interval> {
    Interval::new(-1.0, 1.5)
}

fn env_dimension(_: &str) -> Option<Dimension> {
    Some(Dimension::DIMENSIONLESS)
}

/// Runs every pass over a successfully parsed tree, checking invariants that
/// must hold for all inputs.
fn exercise(src: &str, expr: &Expr, first_identifier: Option<&str>) -> Result<(), String> {
    let printed = expr.to_string();
    match parse(&printed) {
        Ok(reparsed) if reparsed.expr == *expr => {}
        other => {
            return Err(format!(
                "{src:?} printed as {printed:?} re-parsed as {other:?}"
            ));
        }
    }
    let value = expr.eval(&env_value);
    let enclosure = expr.eval_interval(&env_interval);
    if let (Ok(value), Ok(_)) = (&value, &enclosure) {
        // 0.7 lies in [-1, 1.5]: soundness on fuzzed trees too.
        let at_point = expr.eval_interval(&|_| Some(Interval::point(0.7)));
        if let Ok(at_point) = at_point
            && !at_point.contains(*value)
        {
            return Err(format!("{src:?}: {value} not in {at_point}"));
        }
    }
    let simplified = expr.simplify();
    let _ = simplified.to_string();
    let _ = simplified.eval(&env_value);
    if let Some(var) = first_identifier
        && let Ok(derivative) = expr.derivative(var)
    {
        let _ = derivative.eval(&env_value);
        let _ = derivative.to_string();
    }
    let _ = expr.dimension(&env_dimension);
    let _ = expr.free_variables();
    Ok(())
}

fn check_one(src: &str) -> Result<bool, String> {
    match parse(src) {
        Ok(parsed) => {
            for (name, span) in &parsed.identifiers {
                if src.get(span.start..span.end) != Some(name.as_str()) {
                    return Err(format!("{src:?}: identifier span {span:?} is not {name:?}"));
                }
            }
            let first = parsed.identifiers.first().map(|(name, _)| name.as_str());
            exercise(src, &parsed.expr, first)?;
            Ok(true)
        }
        Err(error) => {
            let span = error.span;
            if span.start > span.end
                || span.end > src.len()
                || !src.is_char_boundary(span.start)
                || !src.is_char_boundary(span.end)
            {
                return Err(format!("{src:?}: bad error span {span:?}"));
            }
            let column = error.column(src);
            if column < 1 || column > src.chars().count() + 1 || error.message.is_empty() {
                return Err(format!("{src:?}: bad column {column} or message"));
            }
            Ok(false)
        }
    }
}

#[test]
fn parse_never_panics_on_arbitrary_input() {
    let cases: u64 = std::env::var("TWSBR_FUZZ_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(20_000);
    let seed: u64 = std::env::var("TWSBR_FUZZ_SEED")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(0x7757_5342_5200_0001);
    let mut rng = Rng(seed);
    let started = std::time::Instant::now();
    let mut parsed_ok = 0u64;
    for index in 0..cases {
        let src = random_input(&mut rng);
        match check_one(&src) {
            Ok(true) => parsed_ok += 1,
            Ok(false) => {}
            Err(message) => panic!("case {index} (seed {seed}): {message}"),
        }
    }
    eprintln!(
        "fuzzed {cases} inputs ({parsed_ok} parsed) in {:.2?}",
        started.elapsed()
    );
    // The token soup must reach the successful path often enough to matter.
    assert!(
        parsed_ok * 10 >= cases,
        "only {parsed_ok} of {cases} inputs parsed"
    );
}

#[test]
fn adversarial_inputs_do_not_panic() {
    let long_sum = format!("x{}", "+x".repeat(300));
    let deep_calls = format!("{}x{}", "sqrt(abs(".repeat(60), "))".repeat(60));
    let inputs = [
        "",
        "(",
        ")",
        "^",
        "x^",
        "x^-",
        "x^(",
        "x^(-",
        "x^(-2",
        "sin(",
        "sin(,)",
        "atan2(x,,y)",
        "1e-400",
        "0x10",
        "x^2147483647",
        "x^-2147483648",
        "x^-2147483649",
        "x^2^31",
        "x^(-1)^(-1)",
        "x^0^0",
        "\u{0}",
        "\u{10ffff}",
        long_sum.as_str(),
        deep_calls.as_str(),
    ];
    for src in inputs {
        assert!(check_one(src).is_ok(), "{src:?}: {:?}", check_one(src));
    }
}
