//! Mutation fuzzing of the spec front end: `Spec::parse` must never panic.
//!
//! Each case applies a few random mutations to the bundled spec's text: byte replacement,
//! insertion and deletion, line deletion and duplication, swaps of TOML and expression
//! tokens, and edits of numbers (to 0, -1, nan, inf, 1e308, ...). Whether the mutant
//! validates does not matter; what does: no panic, and every diagnostic points into the
//! text (line and column >= 1 and within it) with a non-empty field and message. A mutant
//! that validates must also linearize, as `twsbr check` relies on.
//!
//! The case count comes from `TWSBR_FUZZ_CASES` (default 2000); CI runs 10^6 in release.

use model_spec::Spec;
use proptest::prelude::*;
use proptest::test_runner::{Config, TestRunner};

/// Each case parses, validates and linearizes a whole spec: a storm of small allocations,
/// about a fifth faster under mimalloc than under the system allocator (measured on 2·10⁴
/// cases), over a minute of CI at 10⁶ cases.
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

/// The bundled spec's text (read at run time), once per test binary.
fn bundled_text() -> &'static str {
    static TEXT: std::sync::OnceLock<String> = std::sync::OnceLock::new();
    TEXT.get_or_init(|| {
        model_spec::spec::bundled_spec_text().expect("the bundled spec is readable")
    })
}

/// The path diagnostics are reported under.
const PATH: &str = "fuzz.toml";

/// Cases when `TWSBR_FUZZ_CASES` is not set.
const DEFAULT_CASES: u32 = 2_000;

/// Tokens a swap inserts or replaces: TOML structure, expression syntax, names, numbers.
const TOKENS: &[&str] = &[
    "=",
    "[",
    "]",
    "[[",
    "]]",
    "{",
    "}",
    ",",
    ".",
    "\"",
    "'",
    "\"\"\"",
    "#",
    "\n",
    " ",
    "\\",
    "+",
    "-",
    "*",
    "/",
    "^",
    "(",
    ")",
    "^-1",
    "^0",
    "2*/",
    "theta",
    "theta_dot",
    "x",
    "x_dot",
    "delta",
    "delta_dot",
    "C",
    "Cd",
    "Mb",
    "M",
    "D1",
    "Jy",
    "pi",
    "deg",
    "sin",
    "cos",
    "atan2",
    "sqrt",
    "sat",
    "clamp",
    "exp",
    "true",
    "false",
    "nan",
    "inf",
    "-inf",
    "1e308",
    "0",
    "-1",
    "[states]",
    "[dynamics]",
    "[[scenarios]]",
    "[parameters]",
    "unit",
    "value",
    "range",
    "op",
    "balance",
    "goto",
    "rad",
    "deg",
    "m/s",
    "kg",
    "N*m",
    "1",
    "é",
    "\u{0}",
];

/// What a numeric edit writes in place of a number.
const NUMBERS: &[&str] = &[
    "0",
    "-1",
    "nan",
    "-nan",
    "inf",
    "-inf",
    "1e308",
    "-1e308",
    "1e-320",
    "0.0",
    "-0.0",
    "2",
    "1e400",
    "9223372036854775807",
    "9223372036854775808",
    "4294967296",
    "0x10",
    "1_000",
    "1.",
    ".5",
    "1e",
    "00",
    "+1",
];

/// One edit of the text; positions and choices are taken modulo what exists.
#[derive(Clone, Debug)]
enum Mutation {
    ReplaceByte {
        at: usize,
        byte: u8,
    },
    InsertByte {
        at: usize,
        byte: u8,
    },
    DeleteBytes {
        at: usize,
        len: usize,
    },
    DeleteLine {
        line: usize,
    },
    DuplicateLine {
        line: usize,
    },
    SwapToken {
        find: usize,
        occurrence: usize,
        token: usize,
    },
    InsertToken {
        at: usize,
        token: usize,
    },
    EditNumber {
        occurrence: usize,
        number: usize,
    },
}

fn mutation() -> impl Strategy<Value = Mutation> {
    // Bytes biased toward TOML and expression punctuation, with any byte possible.
    let byte = prop_oneof![
        3 => prop::sample::select(b"=[]{},.\"'#\n +-*/^()0123456789_abcxyz".to_vec()),
        1 => any::<u8>(),
    ];
    prop_oneof![
        2 => (any::<usize>(), byte.clone()).prop_map(|(at, byte)| Mutation::ReplaceByte { at, byte }),
        2 => (any::<usize>(), byte).prop_map(|(at, byte)| Mutation::InsertByte { at, byte }),
        2 => (any::<usize>(), 1..8usize).prop_map(|(at, len)| Mutation::DeleteBytes { at, len }),
        2 => any::<usize>().prop_map(|line| Mutation::DeleteLine { line }),
        2 => any::<usize>().prop_map(|line| Mutation::DuplicateLine { line }),
        3 => (any::<usize>(), any::<usize>(), any::<usize>())
            .prop_map(|(find, occurrence, token)| Mutation::SwapToken { find, occurrence, token }),
        2 => (any::<usize>(), any::<usize>()).prop_map(|(at, token)| Mutation::InsertToken { at, token }),
        4 => (any::<usize>(), any::<usize>())
            .prop_map(|(occurrence, number)| Mutation::EditNumber { occurrence, number }),
    ]
}

/// The byte range of the `occurrence`-th (modulo their count) occurrence of `token`.
fn nth_occurrence(text: &str, token: &str, occurrence: usize) -> Option<(usize, usize)> {
    let count = text.matches(token).count();
    let (at, found) = text
        .match_indices(token)
        .nth(occurrence.checked_rem(count)?)?;
    Some((at, at + found.len()))
}

/// Byte ranges of the number literals in `text` (digits with sign, point and exponent).
fn number_spans(text: &str) -> Vec<(usize, usize)> {
    let bytes = text.as_bytes();
    let mut spans = Vec::new();
    let mut i = 0;
    while i < bytes.len() {
        let starts = bytes[i].is_ascii_digit()
            && (i == 0 || !bytes[i - 1].is_ascii_alphanumeric() && bytes[i - 1] != b'_');
        if !starts {
            i += 1;
            continue;
        }
        let start = if i > 0 && bytes[i - 1] == b'-' {
            i - 1
        } else {
            i
        };
        let mut end = i;
        while end < bytes.len() && (bytes[end].is_ascii_digit() || bytes[end] == b'.') {
            end += 1;
        }
        if end < bytes.len() && (bytes[end] == b'e' || bytes[end] == b'E') {
            end += 1;
            if end < bytes.len() && (bytes[end] == b'-' || bytes[end] == b'+') {
                end += 1;
            }
            while end < bytes.len() && bytes[end].is_ascii_digit() {
                end += 1;
            }
        }
        spans.push((start, end));
        i = end;
    }
    spans
}

/// Splices `with` into `bytes` in place of `range`.
fn splice(bytes: &mut Vec<u8>, range: (usize, usize), with: &[u8]) {
    bytes.splice(range.0..range.1, with.iter().copied());
}

/// Applies one mutation; invalid UTF-8 that byte edits make is replaced afterwards.
fn apply(bytes: &mut Vec<u8>, mutation: &Mutation) {
    let text = String::from_utf8_lossy(bytes).into_owned();
    let len = bytes.len();
    let line_spans = || -> Vec<(usize, usize)> {
        let mut start = 0;
        let mut spans = Vec::new();
        for line in text.split_inclusive('\n') {
            spans.push((start, start + line.len()));
            start += line.len();
        }
        spans
    };
    match *mutation {
        Mutation::ReplaceByte { at, byte } if len > 0 => bytes[at % len] = byte,
        Mutation::ReplaceByte { .. } => {}
        Mutation::InsertByte { at, byte } => bytes.insert(at % (len + 1), byte),
        Mutation::DeleteBytes { at, len: n } if len > 0 => {
            let start = at % len;
            bytes.drain(start..(start + n).min(len));
        }
        Mutation::DeleteBytes { .. } => {}
        Mutation::DeleteLine { line } => {
            let lines = line_spans();
            if !lines.is_empty() {
                let span = lines[line % lines.len()];
                *bytes = [&text.as_bytes()[..span.0], &text.as_bytes()[span.1..]].concat();
            }
        }
        Mutation::DuplicateLine { line } => {
            let lines = line_spans();
            if !lines.is_empty() {
                let span = lines[line % lines.len()];
                let copy = text.as_bytes()[span.0..span.1].to_vec();
                *bytes = text.into_bytes();
                splice(bytes, (span.1, span.1), &copy);
            }
        }
        Mutation::SwapToken {
            find,
            occurrence,
            token,
        } => {
            if let Some(span) = nth_occurrence(&text, TOKENS[find % TOKENS.len()], occurrence) {
                *bytes = text.into_bytes();
                splice(bytes, span, TOKENS[token % TOKENS.len()].as_bytes());
            }
        }
        Mutation::InsertToken { at, token } => {
            let at = at % (len + 1);
            splice(bytes, (at, at), TOKENS[token % TOKENS.len()].as_bytes());
        }
        Mutation::EditNumber { occurrence, number } => {
            let spans = number_spans(&text);
            if !spans.is_empty() {
                let span = spans[occurrence % spans.len()];
                *bytes = text.into_bytes();
                splice(bytes, span, NUMBERS[number % NUMBERS.len()].as_bytes());
            }
        }
    }
}

/// Parses a mutant; a panic escapes to proptest, which reports and shrinks it.
fn check(text: &str) -> Result<(), TestCaseError> {
    match Spec::parse(PATH, text) {
        Ok(spec) => {
            prop_assert!(
                spec.linearize_upright().is_ok(),
                "a validated spec does not linearize: {:?}",
                spec.linearize_upright().err()
            );
        }
        Err(diagnostics) => {
            prop_assert!(!diagnostics.is_empty(), "Err without a diagnostic");
            let lines: Vec<&str> = text.split('\n').collect();
            for d in diagnostics.iter() {
                prop_assert_eq!(d.file.as_str(), PATH);
                prop_assert!(d.line >= 1 && d.column >= 1, "position below 1: {}", d);
                prop_assert!(
                    d.line <= lines.len(),
                    "line past the end ({} lines): {}",
                    lines.len(),
                    d
                );
                let width = lines[d.line - 1].chars().count();
                prop_assert!(
                    d.column <= width + 1,
                    "column past the line ({width} chars): {}",
                    d
                );
                prop_assert!(!d.field.trim().is_empty(), "empty field: {}", d);
                prop_assert!(!d.message.trim().is_empty(), "empty message: {}", d);
            }
        }
    }
    Ok(())
}

/// The case count, from `TWSBR_FUZZ_CASES`.
fn cases() -> u32 {
    match std::env::var("TWSBR_FUZZ_CASES") {
        Ok(value) => value
            .trim()
            .replace('_', "")
            .parse()
            .unwrap_or_else(|_| panic!("TWSBR_FUZZ_CASES must be a case count, got `{value}`")),
        Err(_) => DEFAULT_CASES,
    }
}

/// Runs `cases` random mutants through [`check`]; the error describes the shrunk failure.
fn fuzz(cases: u32) -> Result<(), String> {
    let config = Config {
        cases,
        failure_persistence: None,
        ..Config::default()
    };
    let mut runner = TestRunner::new(config);
    let mutants = prop::collection::vec(mutation(), 1..=4);
    runner
        .run(&mutants, |mutations| {
            let mut bytes = bundled_text().as_bytes().to_vec();
            for mutation in &mutations {
                apply(&mut bytes, mutation);
            }
            check(&String::from_utf8_lossy(&bytes))
        })
        .map_err(|error| error.to_string())
}

/// The cases are shared among one runner per core (each with its own random seed): the
/// 10^6 of CI take about 0.6 ms each, mostly spent in mutants that validate.
#[test]
fn mutated_specs_never_panic() {
    let total = cases();
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let runners = u32::try_from(cores).unwrap_or(1).clamp(1, total.max(1));
    let failures: Vec<String> = std::thread::scope(|scope| {
        let handles: Vec<_> = (0..runners)
            .map(|index| {
                let share = total / runners + u32::from(index < total % runners);
                scope.spawn(move || fuzz(share))
            })
            .collect();
        handles
            .into_iter()
            .filter_map(|handle| match handle.join() {
                Ok(outcome) => outcome.err(),
                Err(_) => Some("a fuzz runner thread panicked outside proptest".to_string()),
            })
            .collect()
    });
    assert!(failures.is_empty(), "{}", failures.join("\n\n"));
    eprintln!("spec fuzz: {total} mutated specs validated over {runners} runner(s), none panicked");
}

#[test]
fn mutations_change_the_text_as_described() {
    let mut bytes = b"a = 1\nb = -2.5e3\n".to_vec();
    apply(
        &mut bytes,
        &Mutation::EditNumber {
            occurrence: 1,
            number: 2,
        },
    );
    assert_eq!(bytes, b"a = 1\nb = nan\n");
    apply(&mut bytes, &Mutation::DuplicateLine { line: 0 });
    assert_eq!(bytes, b"a = 1\na = 1\nb = nan\n");
    apply(&mut bytes, &Mutation::DeleteLine { line: 2 });
    assert_eq!(bytes, b"a = 1\na = 1\n");
    assert_eq!(number_spans("x1 = 2*y_3 - 4.5e-1"), [(5, 6), (13, 19)]);
    assert_eq!(nth_occurrence("a+b+c", "+", 3), Some((3, 4)));
    assert_eq!(nth_occurrence("abc", "+", 0), None);
    assert!(
        check(bundled_text()).is_ok(),
        "the unmutated spec must pass the property"
    );
}
