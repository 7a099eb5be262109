//! The bundled spec's symbolic linearization at upright, against the project's model notes.
//!
//! The balance block (states theta, theta_dot, x, x_dot; input C) must match the values in
//! shared/notes/model.md to 5 significant digits, the yaw block (delta, delta_dot; input
//! Cd) must be exactly decoupled from it, and the yaw input gain must be D/(2R)/Jy.

use model_spec::{Linearization, Spec};

/// The balance states, in the notes' order.
const BALANCE: [&str; 4] = ["theta", "theta_dot", "x", "x_dot"];
/// The yaw states.
const YAW: [&str; 2] = ["delta", "delta_dot"];

/// A from the model notes, rows and columns in [`BALANCE`] order.
const A_NOTES: [[f64; 4]; 4] = [
    [0.0, 1.0, 0.0, 0.0],
    [73.61502, 0.0, 0.0, 0.0],
    [0.0, 0.0, 0.0, 1.0],
    [-19.64601, 0.0, 0.0, 0.0],
];
/// B (column of C) from the model notes, rows in [`BALANCE`] order.
const B_NOTES: [f64; 4] = [0.0, -16.99083, 0.0, 6.32014];

fn bundled() -> (Spec, Linearization) {
    let spec = Spec::bundled()
        .unwrap_or_else(|diagnostics| panic!("the bundled spec is invalid:\n{diagnostics}"));
    let linearization = spec
        .linearize_upright()
        .unwrap_or_else(|error| panic!("linearization failed: {error}"));
    (spec, linearization)
}

fn state(spec: &Spec, name: &str) -> usize {
    spec.state_index(name)
        .unwrap_or_else(|| panic!("no state `{name}`"))
}

fn input(spec: &Spec, name: &str) -> usize {
    spec.input_index(name)
        .unwrap_or_else(|| panic!("no input `{name}`"))
}

/// Whether `actual` rounds like `expected` at 5 significant digits: within half a unit in
/// the 5th significant digit of `expected`. A zero is expected to be exactly zero.
fn agrees_to_5_digits(actual: f64, expected: f64) -> bool {
    if expected == 0.0 {
        return actual == 0.0;
    }
    let half_unit = 0.5 * 10f64.powi(expected.abs().log10().floor() as i32 - 4);
    (actual - expected).abs() <= half_unit
}

#[test]
fn five_digit_check_is_neither_too_loose_nor_too_strict() {
    assert!(agrees_to_5_digits(73.6152, 73.61502));
    assert!(!agrees_to_5_digits(73.6160, 73.61502));
    assert!(agrees_to_5_digits(-16.99079, -16.99083));
    assert!(!agrees_to_5_digits(-16.9899, -16.99083));
    assert!(agrees_to_5_digits(0.0, 0.0));
    assert!(!agrees_to_5_digits(1e-9, 0.0));
}

#[test]
fn bundled_spec_validates_with_the_expected_shape() {
    let (spec, linearization) = bundled();
    let states: Vec<&str> = spec.states.iter().map(|s| s.name.as_str()).collect();
    let inputs: Vec<&str> = spec.inputs.iter().map(|u| u.name.as_str()).collect();
    assert_eq!(
        states,
        ["theta", "theta_dot", "x", "x_dot", "delta", "delta_dot"]
    );
    assert_eq!(inputs, ["C", "Cd"]);
    assert_eq!(linearization.a.len(), states.len());
    assert!(linearization.a.iter().all(|row| row.len() == states.len()));
    assert_eq!(linearization.b.len(), states.len());
    assert!(linearization.b.iter().all(|row| row.len() == inputs.len()));
}

#[test]
fn balance_block_matches_the_model_notes() {
    let (spec, linearization) = bundled();
    let c = input(&spec, "C");
    let mut mismatches = Vec::new();
    for (row, row_name) in BALANCE.iter().enumerate() {
        let i = state(&spec, row_name);
        for (column, column_name) in BALANCE.iter().enumerate() {
            let actual = linearization.a[i][state(&spec, column_name)];
            let expected = A_NOTES[row][column];
            if !agrees_to_5_digits(actual, expected) {
                mismatches.push(format!(
                    "A[{row_name}][{column_name}] = {actual}, notes {expected}"
                ));
            }
        }
        let actual = linearization.b[i][c];
        if !agrees_to_5_digits(actual, B_NOTES[row]) {
            mismatches.push(format!(
                "B[{row_name}][C] = {actual}, notes {}",
                B_NOTES[row]
            ));
        }
    }
    assert!(mismatches.is_empty(), "{}", mismatches.join("\n"));
}

#[test]
fn yaw_block_is_decoupled_from_the_balance_block() {
    let (spec, linearization) = bundled();
    let (c, cd) = (input(&spec, "C"), input(&spec, "Cd"));
    let mut couplings = Vec::new();
    for balance in BALANCE {
        let b = state(&spec, balance);
        for yaw in YAW {
            let y = state(&spec, yaw);
            for (what, value) in [
                (format!("A[{balance}][{yaw}]"), linearization.a[b][y]),
                (format!("A[{yaw}][{balance}]"), linearization.a[y][b]),
            ] {
                if value != 0.0 {
                    couplings.push(format!("{what} = {value}"));
                }
            }
        }
        if linearization.b[b][cd] != 0.0 {
            couplings.push(format!("B[{balance}][Cd] = {}", linearization.b[b][cd]));
        }
    }
    for yaw in YAW {
        let y = state(&spec, yaw);
        if linearization.b[y][c] != 0.0 {
            couplings.push(format!("B[{yaw}][C] = {}", linearization.b[y][c]));
        }
    }
    assert!(
        couplings.is_empty(),
        "yaw and balance are coupled:\n{}",
        couplings.join("\n")
    );
    let (delta, delta_dot) = (state(&spec, "delta"), state(&spec, "delta_dot"));
    assert_eq!(
        linearization.a[delta][delta_dot], 1.0,
        "d(delta)/dt = delta_dot"
    );
    assert_eq!(linearization.a[delta_dot][delta], 0.0);
    assert_eq!(linearization.a[delta_dot][delta_dot], 0.0);
    assert_eq!(linearization.b[delta][cd], 0.0);
}

#[test]
fn yaw_input_gain_is_half_track_over_wheel_radius_over_yaw_inertia() {
    let (spec, linearization) = bundled();
    let p = |name: &str| {
        spec.parameter(name)
            .unwrap_or_else(|| panic!("no parameter `{name}`"))
    };
    let (mw, mb, r, d, depth) = (p("Mw"), p("Mb"), p("R"), p("D"), p("body_depth"));
    // Jy as the spec's comment derives it: the body as a D x body_depth box, plus the two
    // wheels as point masses at +-D/2.
    let jy = mb * (d * d + depth * depth) / 12.0 + 2.0 * mw * (d / 2.0) * (d / 2.0);
    let expected = d / (2.0 * r) / jy;
    let actual = linearization.b[state(&spec, "delta_dot")][input(&spec, "Cd")];
    assert!(
        (actual - expected).abs() <= 1e-12 * expected.abs(),
        "d(delta_dot)/dCd = {actual}, D/(2R)/Jy = {expected}"
    );
    assert!(expected > 0.0, "a positive Cd must turn left (delta > 0)");
}
