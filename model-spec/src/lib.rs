//! The twsbr robot spec: its TOML format, its expression language, and its validation.
//!
//! This crate is the API boundary every later stage builds on. A [`Spec`] can only be had
//! through validation ([`Spec::load`], [`Spec::parse`], [`Spec::bundled`]), which reports
//! every problem at once as [`Diagnostics`], each naming file, line, column and field.
//!
//! - [`expr`]: the expression language (parse, evaluate, intervals, derivatives, units).
//! - [`interval`]: sound interval arithmetic, shared with range analysis in codegen.
//! - [`flat`]: expressions compiled to flat register programs, run over `f64` or intervals.
//! - [`units`]: SI dimensions of units and expressions.
//! - [`spec`]: the spec format and its checked form.
//! - [`diagnostic`]: diagnostics with source positions.
pub mod diagnostic;
pub mod expr;
pub mod flat;
pub mod interval;
pub mod spec;
pub mod units;

pub use diagnostic::{Diagnostic, Diagnostics};
pub use spec::{Linearization, Spec};
