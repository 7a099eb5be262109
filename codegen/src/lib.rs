//! The codegen stage: fixed-point formats by range analysis, and `#![no_std]` firmware.
//!
//! - [`program`]: a firmware module as a real-valued step function (let-bindings of
//!   expressions over inputs and persistent states).
//! - [`firmware`]: every part of the firmware written as a program from the spec and design.
//! - [`balancer`]: the top-level `Balancer` that wires the modules.
//! - [`cost`]: a static HCS12X cycle estimate from the IR's operation counts.
//! - [`generate`]: the whole pipeline, and the standalone crate `twsbr generate` writes.
//! - [`fixed`]: the fixed-point compiler: formats, range and error analysis, lowering to
//!   16/32-bit integer operations.
//! - [`emit`]: the lowered modules as Rust tokens or as C99 source.
pub mod balancer;
pub mod cost;
pub mod emit;
pub mod firmware;
pub mod fixed;
pub mod generate;
pub mod program;
pub mod ultimate;
