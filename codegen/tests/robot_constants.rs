//! No number that depends on the robot is written into the firmware writer: every numeric
//! literal in `src/firmware.rs` and `src/balancer/` (the wiring and its two emitters) is a mathematical constant or an
//! analysis setting listed here by name with its reason. A robot-dependent number (a gain,
//! a limit, a scale) must come from the spec or the design.
//!
//! The files are tokenized with `proc_macro2` and every literal classified with `syn`, so
//! literals inside macros (`quote!`, `vec!`, `format!` arguments) are seen too; string
//! literals (docs, messages) are not numbers and are skipped.

use proc_macro2::{TokenStream, TokenTree};

/// Values that are mathematics, not properties of a robot.
const MATHEMATICAL: &[(f64, &str)] = &[
    (
        0.0,
        "zero: initial values, empty offsets, the upright point",
    ),
    (1.0, "one: unit steps, `1 << n`, the smallest raw limit"),
    (
        2.0,
        "two: the width of a symmetric range, the two wheels, halving",
    ),
    (0.5, "one half: the torque split's (C ± Cd)/2"),
    (16.0, "the 16-bit word of the target and its registers"),
    (
        32.0,
        "the 32-bit double word of the target and its registers",
    ),
];

/// Named constants whose values are analysis settings: each literal inside the named
/// `const` item is exempt.
const ANALYSIS_SETTINGS: &[(&str, &str)] = &[
    (
        "INIT_CHORD_STEPS",
        "chord steps of the first-sample solve: converged well below the filter's error",
    ),
    (
        "INIT_SPLITS",
        "analysis pieces of kalman_init: tightness of the error bound, not the firmware",
    ),
    (
        "PITCH_SPLITS",
        "analysis pieces along the pitch: tightness of the error bound",
    ),
    (
        "RATE_SPLITS",
        "analysis pieces along the pitch rate: tightness of the error bound",
    ),
    (
        "ACCEL_ANGLE_TABLE_MARGIN",
        "margin for the atan table's error on an analysis range",
    ),
];

/// A literal that is neither mathematical nor inside an exempt constant.
#[derive(Debug, PartialEq)]
struct Finding {
    /// The literal as written.
    text: String,
    /// The `const` item it is in, if any.
    item: Option<String>,
}

/// The numeric value of a literal token, if it is a number.
fn numeric_value(literal: &proc_macro2::Literal) -> Option<(String, f64)> {
    match syn::Lit::new(literal.clone()) {
        syn::Lit::Int(int) => Some((int.to_string(), int.base10_digits().parse().ok()?)),
        syn::Lit::Float(float) => Some((float.to_string(), float.base10_digits().parse().ok()?)),
        _ => None,
    }
}

/// Every numeric literal of `source` that is not exempt, and the names of the `const`
/// items seen (to check that every exemption is used).
fn robot_literals(source: &str) -> (Vec<Finding>, Vec<String>) {
    let file = syn::parse_file(source).unwrap_or_else(|error| panic!("does not parse: {error}"));
    let tokens: TokenStream = quote::quote!(#file);
    let mut findings = Vec::new();
    let mut items = Vec::new();
    walk(tokens, &mut None, &mut findings, &mut items);
    (findings, items)
}

/// Walks the tokens; `item` is the `const` item being read, from `const NAME` to its `;`.
fn walk(
    tokens: TokenStream,
    item: &mut Option<String>,
    findings: &mut Vec<Finding>,
    items: &mut Vec<String>,
) {
    let mut after_const = false;
    for token in tokens {
        match token {
            TokenTree::Ident(ident) => {
                if after_const {
                    *item = Some(ident.to_string());
                    items.push(ident.to_string());
                }
                after_const = ident == "const";
            }
            TokenTree::Punct(punct) => {
                after_const = false;
                if punct.as_char() == ';' {
                    *item = None;
                }
            }
            TokenTree::Group(group) => {
                after_const = false;
                walk(group.stream(), item, findings, items);
            }
            TokenTree::Literal(literal) => {
                after_const = false;
                let Some((text, value)) = numeric_value(&literal) else {
                    continue;
                };
                let mathematical = MATHEMATICAL.iter().any(|(v, _)| *v == value);
                let exempt = item
                    .as_ref()
                    .is_some_and(|name| ANALYSIS_SETTINGS.iter().any(|(n, _)| n == name));
                if !(mathematical || exempt) {
                    findings.push(Finding {
                        text,
                        item: item.clone(),
                    });
                }
            }
        }
    }
}

fn source(relative: &str) -> String {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(relative);
    std::fs::read_to_string(&path).unwrap_or_else(|error| panic!("{}: {error}", path.display()))
}

const FILES: [&str; 4] = [
    "src/firmware.rs",
    "src/balancer/mod.rs",
    "src/balancer/rust.rs",
    "src/balancer/c.rs",
];

#[test]
fn the_firmware_writer_has_no_robot_dependent_literal() {
    let mut seen_items = Vec::new();
    for file in FILES {
        let (findings, items) = robot_literals(&source(file));
        assert!(
            findings.is_empty(),
            "{file}: numeric literals without a spec entry (make them spec entries, or list them here as mathematical or analysis settings with a reason): {findings:?}"
        );
        seen_items.extend(items);
    }
    for (name, _) in ANALYSIS_SETTINGS {
        assert!(
            seen_items.iter().any(|item| item == name),
            "the exemption {name} names no const item of {FILES:?}: remove it"
        );
    }
}

#[test]
fn an_injected_robot_constant_is_caught() {
    let firmware = source("src/firmware.rs");
    // A gain written into a program, as the writer once did with `{:?}` formatting.
    let injected = firmware.replacen(
        "fn var(name: &str) -> Expr {",
        "fn var(name: &str) -> Expr {\n    let _tuned = Expr::num(0.75);",
        1,
    );
    assert_ne!(injected, firmware, "the injection point moved");
    let (findings, _) = robot_literals(&injected);
    assert_eq!(
        findings,
        [Finding {
            text: "0.75".into(),
            item: None
        }]
    );

    // Inside a `quote!` of the Balancer, and as a constant without an exemption.
    let balancer = source("src/balancer/rust.rs");
    let injected = balancer.replacen(
        "let free_motion = ",
        "let lean_limit = 0.1_f64; let free_motion = ",
        1,
    ) + "\nconst YAW_RATE_LIMIT: f64 = 2.5;\n";
    let (findings, _) = robot_literals(&injected);
    let texts: Vec<&str> = findings.iter().map(|f| f.text.as_str()).collect();
    assert_eq!(texts, ["0.1_f64", "2.5"], "{findings:?}");
    assert_eq!(findings[1].item.as_deref(), Some("YAW_RATE_LIMIT"));

    // An exempt analysis setting stays exempt.
    let (findings, _) = robot_literals("const INIT_SPLITS: usize = 4096;");
    assert!(findings.is_empty(), "{findings:?}");
}
