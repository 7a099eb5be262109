//! Controllers that the processor-in-the-loop harness runs, compiled twice: into the
//! MSP430 firmware (`verify/pil/firmware`) and natively into the host runner
//! (`verify/pil/runner`), which compares the two bit for bit.
//!
//! # Plugging in a controller (e.g. a generated module)
//! 1. Implement [`Controller`] for it (an adapter type is fine): `N_IN` input words are
//!    read from each test vector, `N_OUT` output words are written per step. Internal
//!    state (observers, integrators) lives in `self` and is reset by [`Controller::new`].
//!    Generated code that is `#![no_std]` can be a path dependency of this crate.
//! 2. Add the type to the list in [`pil_controllers!`]. Nothing else changes: the
//!    firmware runs every listed controller over every vector and the runner checks
//!    every one against its host execution.
#![no_std]

pub mod selftest;
pub mod standin;

pub use pil_vectors::VEC_WORDS;

/// Largest number of output words a controller may produce per step.
pub const MAX_OUT: usize = 8;

/// One controller as the harness sees it: `i16` words in, `i16` words out, one step
/// per test vector.
pub trait Controller {
    /// Short name used in reports (no spaces).
    const NAME: &'static str;
    /// Number of words of each test vector the controller reads (`<= VEC_WORDS`).
    const N_IN: usize;
    /// Number of output words per step (`<= MAX_OUT`).
    const N_OUT: usize;
    /// Whether the target output must equal the host output bit for bit. True for
    /// integer code (Rust integer semantics do not depend on the target); also true for
    /// IEEE f32 code without fused operations, which is checked the same way.
    const BIT_EXACT: bool = true;
    /// A controller in its initial state.
    fn new() -> Self;
    /// One control step: read `x[..N_IN]`, write `u[..N_OUT]`.
    fn step(&mut self, x: &[i16; VEC_WORDS], u: &mut [i16; MAX_OUT]);
}

/// The controllers the harness runs, in order. Calls `$callback! { T1, T2, ... }`;
/// the firmware and the runner both expand this, so they agree on order and slots.
///
/// The first entry, [`standin::Null`], does no work: it measures the harness's own
/// per-step overhead (call, marks, stores), which the runner subtracts. The second,
/// [`selftest::AbiSelfTest`], exercises every integer EABI helper the firmware
/// defines, so the bit-exact check covers the helpers themselves.
#[macro_export]
macro_rules! pil_controllers {
    ($callback:ident) => {
        $callback! {
            $crate::standin::Null,
            $crate::selftest::AbiSelfTest,
            $crate::standin::FixedDot,
            $crate::standin::FixedDotWide,
            $crate::standin::F32Dot,
            $crate::standin::FixedCrateDot,
        }
    };
}
