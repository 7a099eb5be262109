//! What the property tests of the expression language share: random expressions in three
//! variables, points and boxes to evaluate them on, a scalable test runner, and coverage
//! counting so that a property cannot pass vacuously.
//!
//! Each test binary uses a part of it.
#![allow(dead_code)]

use std::sync::atomic::{AtomicUsize, Ordering};

use model_spec::expr::{Expr, Func};
use model_spec::interval::Interval;
use proptest::prelude::*;
use proptest::test_runner::{Config, TestRunner};

pub const VARS: [&str; 3] = ["x", "y", "z"];

pub fn leaf() -> impl Strategy<Value = Expr> {
    prop_oneof![
        3 => prop::sample::select(&VARS[..]).prop_map(Expr::var),
        1 => (1u8..5).prop_map(|n| Expr::num(f64::from(n))),
        1 => (0.1..3.0f64).prop_map(Expr::num),
    ]
}

/// Expressions over smooth operations only, with `sqrt` kept in its domain.
pub fn smooth_expr() -> impl Strategy<Value = Expr> {
    leaf().prop_recursive(5, 32, 2, |inner| {
        let pair = || (inner.clone(), inner.clone());
        prop_oneof![
            pair().prop_map(|(a, b)| Expr::add(a, b)),
            pair().prop_map(|(a, b)| Expr::sub(a, b)),
            pair().prop_map(|(a, b)| Expr::mul(a, b)),
            pair().prop_map(|(a, b)| Expr::div(a, b)),
            (inner.clone(), -2i32..=3).prop_map(|(a, n)| Expr::pow(a, n)),
            inner.clone().prop_map(Expr::neg),
            inner.clone().prop_map(|a| Expr::call(Func::Sin, vec![a])),
            inner.clone().prop_map(|a| Expr::call(Func::Cos, vec![a])),
            pair().prop_map(|(y, x)| Expr::call(Func::Atan2, vec![y, x])),
            inner.clone().prop_map(|u| Expr::call(
                Func::Sqrt,
                vec![Expr::add(Expr::num(1.0), Expr::pow(u, 2))]
            )),
        ]
    })
}

/// Expressions over every construct, including non-smooth functions, `tan`,
/// unguarded `sqrt` and negative literals.
pub fn any_expr() -> impl Strategy<Value = Expr> {
    let leaf = prop_oneof![
        6 => leaf(),
        1 => (-3.0..-0.01f64).prop_map(Expr::num),
        1 => Just(Expr::num(0.0)),
    ];
    leaf.prop_recursive(5, 32, 3, |inner| {
        let pair = || (inner.clone(), inner.clone());
        let unary = |func: Func| inner.clone().prop_map(move |a| Expr::call(func, vec![a]));
        let binary = |func: Func| pair().prop_map(move |(a, b)| Expr::call(func, vec![a, b]));
        prop_oneof![
            pair().prop_map(|(a, b)| Expr::add(a, b)),
            pair().prop_map(|(a, b)| Expr::sub(a, b)),
            pair().prop_map(|(a, b)| Expr::mul(a, b)),
            pair().prop_map(|(a, b)| Expr::div(a, b)),
            (inner.clone(), -3i32..=4).prop_map(|(a, n)| Expr::pow(a, n)),
            inner.clone().prop_map(Expr::neg),
            unary(Func::Sin),
            unary(Func::Cos),
            unary(Func::Tan),
            unary(Func::Sqrt),
            unary(Func::Abs),
            binary(Func::Atan2),
            binary(Func::Min),
            binary(Func::Max),
            binary(Func::Sat),
            (inner.clone(), inner.clone(), inner.clone())
                .prop_map(|(a, b, c)| Expr::call(Func::Clamp, vec![a, b, c])),
        ]
    })
}

pub fn point() -> impl Strategy<Value = [f64; 3]> {
    [-2.0..2.0f64, -2.0..2.0f64, -2.0..2.0f64]
}

pub fn env_at(values: [f64; 3]) -> impl Fn(&str) -> Option<f64> {
    move |name| {
        VARS.iter()
            .position(|v| *v == name)
            .and_then(|i| values.get(i).copied())
    }
}

pub fn box_at(intervals: [Interval; 3]) -> impl Fn(&str) -> Option<Interval> {
    move |name| {
        VARS.iter()
            .position(|v| *v == name)
            .and_then(|i| intervals.get(i).copied())
    }
}

/// A runner for `cases` cases, scaled by `TWSBR_PROPTEST_SCALE` (default 1)
/// for longer soak runs.
pub fn runner(cases: u32) -> TestRunner {
    let scale: u32 = std::env::var("TWSBR_PROPTEST_SCALE")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(1);
    TestRunner::new(Config {
        cases: cases.saturating_mul(scale.max(1)),
        failure_persistence: None,
        ..Config::default()
    })
}

/// Tracks checked versus generated cases and asserts a minimum ratio.
pub struct Coverage {
    name: &'static str,
    attempted: AtomicUsize,
    checked: AtomicUsize,
}

impl Coverage {
    pub const fn new(name: &'static str) -> Coverage {
        Coverage {
            name,
            attempted: AtomicUsize::new(0),
            checked: AtomicUsize::new(0),
        }
    }

    pub fn attempt(&self) {
        self.attempted.fetch_add(1, Ordering::Relaxed);
    }

    pub fn check(&self) {
        self.checked.fetch_add(1, Ordering::Relaxed);
    }

    pub fn assert_at_least(&self, ratio: f64) {
        let attempted = self.attempted.load(Ordering::Relaxed);
        let checked = self.checked.load(Ordering::Relaxed);
        eprintln!("{}: checked {checked} of {attempted}", self.name);
        assert!(attempted > 0, "{}: nothing attempted", self.name);
        assert!(
            checked as f64 >= ratio * attempted as f64,
            "{}: only {checked} of {attempted} cases were checked",
            self.name
        );
    }
}

pub fn interval_box() -> impl Strategy<Value = [Interval; 3]> {
    let one = prop_oneof![
        3 => (-3.0..3.0f64, 0.0..2.0f64),
        1 => (-3.0..3.0f64, Just(0.0)),
    ]
    .prop_map(|(lo, width)| Interval::new(lo, lo + width).unwrap_or(Interval::point(lo)));
    [one.clone(), one.clone(), one]
}
