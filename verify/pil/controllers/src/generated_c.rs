//! The firmware's C build beside its Rust one (`twsbr pil --lang c`, which passes the C's
//! directory in `PIL_C`): `build.rs` compiles the C (`<robot>.c` and the C adapters
//! `pil_c.c`, both written by codegen) with clang for the MSP430 or with the host's `cc`,
//! and links it in. Each adapter here is the C twin of a Rust adapter of
//! [`crate::generated`]: the same vector words in (its twin's [`Controller::INPUTS`]), the
//! same output words out, so the runner compares the C on the MSP430 with the C on the
//! host, and the C on the host with the Rust on the host, output for output.
//!
//! Each C entry point keeps its controller's state in a block-scope `static`, which
//! `Controller::new` resets: the harness runs one controller at a time, from reset.

use crate::{Controller, MAX_OUT, Range, Role, Source, VEC_WORDS, image};

/// Defines a C twin: `$adapter`, named `$name`, with `$twin`'s words, whose C entry point
/// is called as `$call` with `$reset`, `$x` and `$u` bound.
macro_rules! c_twin {
    ($(#[$doc:meta])* $adapter:ident = $twin:ty, $name:literal, $images:expr, $source:expr,
     |$reset:ident, $x:ident, $u:ident| $call:expr) => {
        $(#[$doc])*
        pub struct $adapter;

        impl $adapter {
            fn call($reset: bool, $x: *const i16, $u: *mut i16) {
                // SAFETY: with `reset` the entry point only resets its own state and reads
                // neither pointer; otherwise it reads the twin's INPUTS.len() <= VEC_WORDS
                // words of `x` and writes its N_OUT <= MAX_OUT words of `u` (the harness
                // asserts both bounds, and passes arrays of those lengths).
                unsafe { $call }
            }
        }

        impl Controller for $adapter {
            const NAME: &'static str = $name;
            const INPUTS: &'static [Range] = <$twin as Controller>::INPUTS;
            const N_OUT: usize = <$twin as Controller>::N_OUT;
            const ROLE: Role = Role::GeneratedC;
            const IMAGES: u8 = $images;
            const SOURCE: Source = $source;
            fn new() -> Self {
                Self::call(true, core::ptr::null(), core::ptr::null_mut());
                $adapter
            }
            fn step(&mut self, x: &[i16; VEC_WORDS], u: &mut [i16; MAX_OUT]) {
                Self::call(false, x.as_ptr(), u.as_mut_ptr())
            }
        }
    };
}

/// Defines the C twin of a module adapter: `$entry` is the module's entry point in
/// `pil_c.c`.
macro_rules! c_module_adapter {
    ($(#[$doc:meta])* $adapter:ident = $twin:ty, $name:literal, $entry:ident) => {
        unsafe extern "C" {
            fn $entry(reset: bool, x: *const i16, u: *mut i16);
        }
        c_twin! {
            $(#[$doc])* $adapter = $twin, $name, image::C_MODULES, Source::Random,
            |reset, x, u| $entry(reset, x, u)
        }
    };
}

unsafe extern "C" {
    /// The `Balancer` of `pil_c.c`: `law` its pitch law's index, with `commands` a command
    /// from words 5 and 6 (the Rust adapter's `command_of`).
    fn pil_c_balancer(law: u16, commands: bool, reset: bool, x: *const i16, u: *mut i16);
}

/// Defines the C twin of a `Balancer` adapter.
macro_rules! c_balancer_adapter {
    ($(#[$doc:meta])* $adapter:ident = $twin:ty, $name:literal, $law:expr, $commands:expr, $source:expr) => {
        c_twin! {
            $(#[$doc])* $adapter = $twin, $name, image::C_BALANCERS, $source,
            |reset, x, u| pil_c_balancer($law as u16, $commands, reset, x, u)
        }
    };
}

// The adapters of every module and law the firmware has, derived by `build.rs`.
include!(concat!(env!("OUT_DIR"), "/adapters_c.rs"));
