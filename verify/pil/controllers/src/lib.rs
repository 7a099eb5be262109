//! Controllers that the processor-in-the-loop harness runs, compiled twice: into the
//! MSP430 firmware (`verify/pil/firmware`) and natively into the host runner
//! (`verify/pil/runner`), which compares the two bit for bit.
//!
//! - [`firmware`]: the firmware generated from the spec under test (the crate `twsbr pil`
//!   passes in `PIL_FIRMWARE`, a crate of its per-spec cache),
//!   brought in as source by `build.rs`;
//!   [`generated`]: the adapters that plug each of its modules, and the `Balancer`, in.
//! - [`baseline`]: the same laws written straightforwardly in f32 (soft-float on the
//!   MSP430) and, for the linear ones, with the `fixed` crate, for the cost ratios.
//! - [`standin`]: the minimal hand-written routine (four multiply-accumulates and a
//!   clamp) and the harness's own overhead; [`selftest`]: the EABI helpers' self-test.
//!
//! # Plugging in a controller
//! 1. Implement [`Controller`] for it (an adapter type is fine): [`Controller::INPUTS`]
//!    gives the range of each input word, from which the vectors are generated (corners
//!    first), `N_OUT` output words are written per step. Internal state (observers,
//!    integrators) lives in `self`, is reset by [`Controller::new`] and carried from one
//!    vector to the next: every controller runs its vectors as one sequence.
//! 2. Add the type to the list `build.rs` writes (`pil_controllers!`; a generated module
//!    needs nothing: every module of the firmware is listed). The firmware runs every
//!    listed controller and the runner checks every output against its host execution.
#![no_std]

pub mod baseline;
pub mod generated;
#[cfg(pil_c)]
pub mod generated_c;
pub mod selftest;
pub mod standin;

pub use pil_vectors::{Range, VEC_WORDS};

/// The firmware under test, included as source; see `build.rs`.
#[allow(clippy::all, missing_docs)]
pub mod firmware {
    include!(concat!(env!("OUT_DIR"), "/firmware.rs"));
}

/// Largest number of output words a controller may produce per step.
pub const MAX_OUT: usize = 8;

/// Where a controller's input vectors come from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Source {
    /// [`pil_vectors::vector`] over [`Controller::INPUTS`], generated on both sides.
    Random,
    /// The closed-loop sensor stream the runner recorded on the host and linked into the
    /// firmware (`PIL_REPLAY`), in order.
    Replay,
}

/// What a controller is in the report.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Role {
    /// The harness itself (overhead, helper self-test).
    Harness,
    /// A module of the generated firmware, or the whole `Balancer`.
    Generated,
    /// The C build of a module or of the `Balancer` (`<name>_c`, beside its Rust twin).
    GeneratedC,
    /// A comparison: hand-written, f32 or `fixed`-crate version of a generated law.
    Baseline,
}

/// Firmware images (bit masks for [`Controller::IMAGES`]). All controllers together do not
/// fit in the MSP430's 64 KiB, so the runner builds and runs one image per group.
pub mod image {
    /// The stand-ins, the helper self-test and the generated modules one by one.
    pub const MODULES: u8 = 1;
    /// The whole `Balancer`, once per pitch law and on the recorded stream.
    pub const BALANCERS: u8 = 2;
    /// The f32 and `fixed`-crate baselines.
    pub const BASELINES: u8 = 4;
    /// The C build's modules (`twsbr pil --lang c`).
    pub const C_MODULES: u8 = 8;
    /// The C build's `Balancer`, once per pitch law and on the recorded stream.
    pub const C_BALANCERS: u8 = 16;
    /// Every image (the overhead-measuring `Null`, which each image needs).
    pub const ALL: u8 = MODULES | BALANCERS | BASELINES | C_MODULES | C_BALANCERS;
    /// The images in the order the runner builds them.
    #[cfg(not(pil_c))]
    pub const LIST: &[u8] = &[MODULES, BALANCERS, BASELINES];
    /// The images in the order the runner builds them, the C build's last.
    #[cfg(pil_c)]
    pub const LIST: &[u8] = &[MODULES, BALANCERS, BASELINES, C_MODULES, C_BALANCERS];
}

/// One controller as the harness sees it: `i16` words in, `i16` words out, one step
/// per test vector.
pub trait Controller {
    /// Short name used in reports (no spaces). A baseline of generated module `m` is named
    /// `m_f32` or `m_fixed_crate`.
    const NAME: &'static str;
    /// The range of each input word read from a vector (`len() <= VEC_WORDS`).
    const INPUTS: &'static [Range];
    /// Number of output words per step (`<= MAX_OUT`).
    const N_OUT: usize;
    /// What the controller is.
    const ROLE: Role;
    /// The firmware images it runs in (see [`image`]).
    const IMAGES: u8 = image::MODULES;
    /// Where its vectors come from.
    const SOURCE: Source = Source::Random;
    /// At most this many vectors are run (the run's count otherwise). The f32 baselines
    /// take some 10^5 cycles per step, and only their cost is needed.
    const MAX_VECTORS: u16 = u16::MAX;
    /// Whether the target output must equal the host output bit for bit. True for
    /// integer code (Rust integer semantics do not depend on the target); also true for
    /// IEEE f32 code without fused operations, which is checked the same way.
    const BIT_EXACT: bool = true;
    /// A controller in its initial state.
    fn new() -> Self;
    /// One control step: read `x[..INPUTS.len()]`, write `u[..N_OUT]`.
    fn step(&mut self, x: &[i16; VEC_WORDS], u: &mut [i16; MAX_OUT]);
}
