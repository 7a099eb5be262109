//! Baselines: the generated laws written the way one would by hand, to measure what the
//! generated fixed-point code saves on a 16-bit MCU without an FPU.
//!
//! - **f32** (`*_f32`): the firmware's own real-valued programs (the ones codegen lowers to
//!   fixed point) rendered in f32 by `codegen::emit::f32` into the cached firmware crate
//!   (`baseline_f32.rs`, included here as [`f32_programs`]): the spec's model and the
//!   design's gains, whatever the robot. On the MSP430 every operation is a
//!   compiler_builtins soft-float call; `sin`, `cos`, `atan2`, `sqrt` come from the `libm`
//!   crate (no_std, the same code on the host, so the target's outputs are checked bit for
//!   bit). Each reads the same input words, in the same raw formats, as the generated
//!   module it stands beside (so it runs on the same vectors), and writes its outputs in
//!   the generated output formats.
//! - **`fixed` crate** (`*_fixed_crate`): the linear laws (pole placement, PID) with every
//!   value in `I16F16` and the crate's saturating operations, as one would write them
//!   without a range analysis, with the gains and limits of the same programs. Its
//!   `I16F16 × I16F16` widens to 64 bits.
//!
//! The runner checks on the host that each agrees with the generated module within a
//! tolerance, so that the cost comparison is between the same laws.

use crate::generated;
use crate::{Controller, MAX_OUT, Range, Role, VEC_WORDS, image};
#[allow(unused_imports)]
use fixed::types::I16F16;

/// The firmware's real-valued programs in f32 (see the module doc).
#[allow(missing_docs, clippy::all)]
pub mod f32_programs {
    include!(concat!(env!("OUT_DIR"), "/baseline_f32.rs"));
}

/// How many vectors the f32 baselines run: their cost is the point, and at some 10^4
/// cycles per step a full run would dominate the simulation time.
pub const F32_VECTORS: u16 = 1000;

/// Defines the f32 baseline `$ty` (named `$name`) of generated module `$m` (adapter
/// `$generated`): its program in f32 on the module's input words.
macro_rules! f32_baseline {
    ($(#[$doc:meta])* $ty:ident, $name:literal, $m:ident, $generated:ident) => {
        $(#[$doc])*
        pub struct $ty(f32_programs::$m::State);

        impl Controller for $ty {
            const NAME: &'static str = $name;
            const INPUTS: &'static [Range] = generated::$generated::INPUTS;
            const N_OUT: usize = f32_programs::$m::N_OUT;
            const ROLE: Role = Role::Baseline;
            const IMAGES: u8 = image::BASELINES;
            const MAX_VECTORS: u16 = F32_VECTORS;
            fn new() -> Self {
                $ty(f32_programs::$m::State::INIT)
            }
            fn step(&mut self, x: &[i16; VEC_WORDS], u: &mut [i16; MAX_OUT]) {
                f32_programs::$m::step_words(&mut self.0, &x[..], &mut u[..]);
            }
        }
    };
}

#[cfg(firmware_has_pole_placement)]
f32_baseline! {
    /// Pole placement in f32.
    PolePlacementF32, "pole_placement_f32", pole_placement, PolePlacement
}
#[cfg(firmware_has_pid)]
f32_baseline! {
    /// The pitch PID in f32.
    PidF32, "pid_f32", pid, Pid
}
#[cfg(firmware_has_backstepping)]
f32_baseline! {
    /// PD-backstepping in f32 (the spec's pitch model f1 + f2, g1 in f32).
    BacksteppingF32, "backstepping_f32", backstepping, Backstepping
}
#[cfg(firmware_has_sliding_mode)]
f32_baseline! {
    /// PD-sliding mode in f32.
    SlidingModeF32, "sliding_mode_f32", sliding_mode, SlidingMode
}
#[cfg(firmware_has_kalman)]
f32_baseline! {
    /// The Kalman filter with accelerometer compensation in f32.
    KalmanF32, "kalman_f32", kalman, Kalman
}

/// A raw word in `frac` fraction bits as `I16F16` (clamped to its declared raw range).
#[allow(dead_code)]
fn fx(raw: i16, lo: i16, hi: i16, frac: i32) -> I16F16 {
    let v = raw.clamp(lo, hi) as i32;
    I16F16::from_bits(if frac <= 16 {
        v << (16 - frac)
    } else {
        v >> (frac - 16)
    })
}

/// A real constant as `I16F16` (rounded to nearest).
#[allow(dead_code)]
const fn fx_const(v: f64) -> I16F16 {
    let s = v * 65536.0;
    I16F16::from_bits((if s >= 0.0 { s + 0.5 } else { s - 0.5 }) as i32)
}

/// An `I16F16` in an output format with `frac <= 16` fraction bits (round half up).
#[allow(dead_code)]
fn fx_out(v: I16F16, frac: i32) -> i16 {
    let k = 16 - frac;
    (v.to_bits().saturating_add(1 << (k - 1)) >> k) as i16
}

/// Pole placement with the `fixed` crate: `I16F16` throughout, saturating, the position part
/// clamped like the generated law's.
#[cfg(firmware_has_pole_placement)]
pub struct PolePlacementFixedCrate;

#[cfg(firmware_has_pole_placement)]
impl Controller for PolePlacementFixedCrate {
    const NAME: &'static str = "pole_placement_fixed_crate";
    const INPUTS: &'static [Range] = generated::PolePlacement::INPUTS;
    const N_OUT: usize = 1;
    const ROLE: Role = Role::Baseline;
    const IMAGES: u8 = image::BASELINES;
    fn new() -> Self {
        PolePlacementFixedCrate
    }
    fn step(&mut self, x: &[i16; VEC_WORDS], u: &mut [i16; MAX_OUT]) {
        use crate::firmware::pole_placement as m;
        use f32_programs::pole_placement as p;
        const K: [I16F16; 4] = [
            fx_const(p::K_THETA as f64),
            fx_const(p::K_THETA_DOT as f64),
            fx_const(p::K_X as f64),
            fx_const(p::K_X_DOT as f64),
        ];
        const C_LIMIT: I16F16 = fx_const(p::TORQUE_LIMIT as f64);
        let state = [
            fx(x[0], m::THETA_MIN, m::THETA_MAX, m::THETA_FRAC)
                - fx(x[2], m::THETA_REF_MIN, m::THETA_REF_MAX, m::THETA_REF_FRAC),
            fx(x[1], m::THETA_DOT_MIN, m::THETA_DOT_MAX, m::THETA_DOT_FRAC),
            fx(x[3], m::X_ERROR_MIN, m::X_ERROR_MAX, m::X_ERROR_FRAC),
            fx(x[4], m::X_DOT_MIN, m::X_DOT_MAX, m::X_DOT_FRAC),
        ];
        const POSITION_LIMIT: I16F16 = fx_const(p::POSITION_CLAMP as f64);
        let pitch = K[0]
            .saturating_mul(state[0])
            .saturating_add(K[1].saturating_mul(state[1]));
        let position = K[2]
            .saturating_mul(state[2])
            .saturating_add(K[3].saturating_mul(state[3]))
            .saturating_neg()
            .clamp(-POSITION_LIMIT, POSITION_LIMIT);
        let c = pitch
            .saturating_neg()
            .saturating_add(position)
            .clamp(-C_LIMIT, C_LIMIT);
        u[0] = fx_out(c, m::TORQUE_FRAC);
    }
}

/// The pitch PID with the `fixed` crate: `I16F16` throughout, saturating; with its own
/// position PD when the firmware's PID has one.
#[cfg(firmware_has_pid)]
pub struct PidFixedCrate {
    integral: I16F16,
}

#[cfg(firmware_has_pid)]
impl Controller for PidFixedCrate {
    const NAME: &'static str = "pid_fixed_crate";
    const INPUTS: &'static [Range] = generated::Pid::INPUTS;
    const N_OUT: usize = 1;
    const ROLE: Role = Role::Baseline;
    const IMAGES: u8 = image::BASELINES;
    fn new() -> Self {
        PidFixedCrate {
            integral: I16F16::ZERO,
        }
    }
    fn step(&mut self, x: &[i16; VEC_WORDS], u: &mut [i16; MAX_OUT]) {
        use crate::firmware::pid as m;
        use f32_programs::pid as p;
        const KP: I16F16 = fx_const(p::KP as f64);
        const KI: I16F16 = fx_const(p::KI as f64);
        const KD: I16F16 = fx_const(p::KD as f64);
        const TS: I16F16 = fx_const(p::TS as f64);
        const C_LIMIT: I16F16 = fx_const(p::TORQUE_LIMIT as f64);
        // The integral's range (the program's only state).
        const Z_LIMIT: I16F16 = fx_const(p::STATE_RANGES[0].1 as f64);
        let theta = fx(x[0], m::THETA_MIN, m::THETA_MAX, m::THETA_FRAC);
        let theta_dot = fx(x[1], m::THETA_DOT_MIN, m::THETA_DOT_MAX, m::THETA_DOT_FRAC);
        let theta_ref = fx(x[2], m::THETA_REF_MIN, m::THETA_REF_MAX, m::THETA_REF_FRAC);
        let e = theta_ref - theta;
        let c = KP
            .saturating_mul(e)
            .saturating_add(KI.saturating_mul(self.integral))
            .saturating_sub(KD.saturating_mul(theta_dot))
            .saturating_neg()
            .clamp(-C_LIMIT, C_LIMIT);
        // The PID's own position PD, when its gains were designed with it.
        #[cfg(firmware_pid_owns_position)]
        let c = {
            const POSITION_KP: I16F16 = fx_const(p::POSITION_KP as f64);
            const POSITION_KD: I16F16 = fx_const(p::POSITION_KD as f64);
            const POSITION_LIMIT: I16F16 = fx_const(p::POSITION_CLAMP as f64);
            let x_error = fx(x[3], m::X_ERROR_MIN, m::X_ERROR_MAX, m::X_ERROR_FRAC);
            let x_dot = fx(x[4], m::X_DOT_MIN, m::X_DOT_MAX, m::X_DOT_FRAC);
            let position = POSITION_KP
                .saturating_mul(x_error)
                .saturating_add(POSITION_KD.saturating_mul(x_dot))
                .clamp(-POSITION_LIMIT, POSITION_LIMIT);
            c.saturating_add(position)
        };
        self.integral = self
            .integral
            .saturating_add(TS.saturating_mul(e))
            .clamp(-Z_LIMIT, Z_LIMIT);
        u[0] = fx_out(c, m::TORQUE_FRAC);
    }
}
