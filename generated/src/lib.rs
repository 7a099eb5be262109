//! The controller firmware of the bundled robot, generated at build time.
//!
//! `cargo build` runs the whole twsbr pipeline on `model-spec/robots/asac2011.toml` through
//! the `firmware!` proc-macro: validation, design and certificates, fixed-point compilation.
//! Editing the spec rebuilds this crate (the macro includes the spec with `include_bytes!`).
//! A readable copy of the same code is committed in `generated/asac2011/`, and its C in
//! `generated/asac2011-c/`; the test `committed_copy` fails when either is stale and names
//! the command that refreshes it.
//! `harness = "harness"` adds the test benches' `step_words` entry points behind this
//! crate's feature `harness` (a user's crate leaves the option out and gets none).
#![no_std]
#![forbid(unsafe_code)]

codegen_macro::firmware!("../model-spec/robots/asac2011.toml", harness = "harness");
