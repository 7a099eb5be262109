//! Mutated copies of the committed firmware, for the fault-injection tests of `verify`.
//!
//! `build.rs` writes each copy to OUT_DIR; each is included here as its own module with
//! the full Balancer API, for `verify::firmware_adapter!`:
//!
//! - [`original`]: the committed firmware, unchanged (the control);
//! - [`init_shift`]: the first-sample pitch estimate shifted one bit too little into the
//!   Kalman state (half the initial angle);
//! - [`position_shift`]: the position torque shifted one bit too far (half the position
//!   loop);
//! - [`rate_gain_sign`]: pole placement's pitch-rate gain with the wrong sign.
#![allow(missing_docs, clippy::all)]

/// The SHA-256 of the spec the committed firmware was generated from (its header); the
/// mutants claim the same spec.
pub const SPEC_SHA256: &str = include_str!(concat!(env!("OUT_DIR"), "/spec_sha256.txt"));

/// The committed firmware, unchanged.
pub mod original {
    include!(concat!(env!("OUT_DIR"), "/original.rs"));
}

/// The initial pitch shifted by one bit too little.
pub mod init_shift {
    include!(concat!(env!("OUT_DIR"), "/init_shift.rs"));
}

/// The position torque shifted by one bit too far.
pub mod position_shift {
    include!(concat!(env!("OUT_DIR"), "/position_shift.rs"));
}

/// Pole placement's pitch-rate gain negated.
pub mod rate_gain_sign {
    include!(concat!(env!("OUT_DIR"), "/rate_gain_sign.rs"));
}
