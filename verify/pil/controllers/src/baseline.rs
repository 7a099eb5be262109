//! Baselines: the generated laws written the way one would by hand, to measure what the
//! generated fixed-point code saves on a 16-bit MCU without an FPU.
//!
//! - **f32** (`*_f32`): the pole-placement, PID, backstepping and sliding-mode laws and the
//!   Kalman filter, straight from the spec's equations (`model-spec/robots/asac2011.toml`:
//!   parameters, `[definitions]`, `[controllers.*]`) and the design's gains as the generated
//!   modules document them. On the MSP430 every operation is a compiler_builtins soft-float
//!   call. `core` has no `sin`/`cos`/`atan2` without `std` (its intrinsics lower to libm
//!   calls, and there is no libm here), so they are short polynomials ([`sin`], [`cos`],
//!   [`atan2`]), accurate to about 1e-6 on the ranges used.
//! - **`fixed` crate** (`*_fixed_crate`): the linear laws (pole placement, PID) with every
//!   value in `I16F16` and the crate's saturating operations, as one would write them
//!   without a range analysis. Its `I16F16 × I16F16` widens to 64 bits.
//!
//! Each reads the same input words, in the same raw formats, as the generated module it
//! stands beside (so it runs on the same vectors), and writes its outputs in the generated
//! output formats. The runner checks on the host that each agrees with the generated
//! module within a tolerance, so that the cost comparison is between the same laws.

use crate::asac2011::{backstepping, kalman, pid, pole_placement, sliding_mode};
use crate::generated;
use crate::{Controller, MAX_OUT, Range, Role, VEC_WORDS, image};
use fixed::types::I16F16;

/// How many vectors the f32 baselines run: their cost is the point, and at some 10^4
/// cycles per step a full run would dominate the simulation time.
pub const F32_VECTORS: u16 = 1000;

/// The spec's parameters (`[parameters]`) and definitions used by the nonlinear laws.
mod plant {
    /// Mass of one wheel, kg.
    pub const MW: f32 = 0.5;
    /// Mass of the body, kg.
    pub const MB: f32 = 7.0;
    /// Wheel radius, m.
    pub const R: f32 = 0.07;
    /// Axle to the body's centre of gravity, m.
    pub const L: f32 = 0.3;
    /// Gravity, m/s².
    pub const G: f32 = 9.8;
    /// `M = 2·Mw + Mb`.
    pub const M: f32 = 2.0 * MW + MB;
    /// `Q = Mw·R + Mb·L`.
    pub const Q: f32 = MW * R + MB * L;
    /// Sample time, s (`[target] sample_time`).
    pub const TS: f32 = 0.005;
}

/// `sin x`, Taylor to x^7 (|error| < 2e-7 for |x| <= 0.7).
pub fn sin(x: f32) -> f32 {
    let x2 = x * x;
    x * (1.0 + x2 * (-1.0 / 6.0 + x2 * (1.0 / 120.0 + x2 * (-1.0 / 5040.0))))
}

/// `cos x`, Taylor to x^8 (|error| < 3e-8 for |x| <= 0.7).
pub fn cos(x: f32) -> f32 {
    let x2 = x * x;
    1.0 + x2 * (-0.5 + x2 * (1.0 / 24.0 + x2 * (-1.0 / 720.0 + x2 * (1.0 / 40320.0))))
}

/// `atan z` for |z| <= 1, a degree-11 odd minimax polynomial (|error| < 2e-6).
fn atan_unit(z: f32) -> f32 {
    let z2 = z * z;
    z * (0.999_977_26
        + z2 * (-0.332_623_47
            + z2 * (0.193_543_46 + z2 * (-0.116_432_87 + z2 * (0.052_653_32 - z2 * 0.011_721_2)))))
}

/// `atan2(y, x)` over all four quadrants.
pub fn atan2(y: f32, x: f32) -> f32 {
    use core::f32::consts::{FRAC_PI_2, PI};
    if x == 0.0 && y == 0.0 {
        return 0.0;
    }
    if y.abs() <= x.abs() {
        let a = atan_unit(y / x);
        if x > 0.0 {
            a
        } else if y >= 0.0 {
            a + PI
        } else {
            a - PI
        }
    } else {
        let a = atan_unit(x / y);
        if y > 0.0 {
            FRAC_PI_2 - a
        } else {
            -FRAC_PI_2 - a
        }
    }
}

/// `2^-frac`.
const fn lsb(frac: i32) -> f32 {
    1.0 / (1u32 << frac) as f32
}

/// The real value of a raw input word, clamped to its declared raw range first.
fn real(raw: i16, lo: i16, hi: i16, frac: i32) -> f32 {
    raw.clamp(lo, hi) as f32 * lsb(frac)
}

/// A real value in a raw output format: rounded half away from zero, saturated to `i16`.
fn to_raw(v: f32, frac: i32) -> i16 {
    let s = v * (1u32 << frac) as f32;
    (if s >= 0.0 { s + 0.5 } else { s - 0.5 }) as i16
}

/// The spec's pitch dynamics `θ̈ = f1 + f2 + g1·C` at `(θ, θ̇)`: returns `(f1 + f2, g1)`.
fn pitch_model(theta: f32, theta_dot: f32) -> (f32, f32) {
    use plant::*;
    let (s, c) = (sin(theta), cos(theta));
    let d1 = 0.75 * Q * c * c / (M * L) - 1.0;
    let f1 = -(0.75 * G * s / L) / d1;
    let f2 = (0.75 * MB * L * s * c * theta_dot * theta_dot / (M * L)) / d1;
    let g1 = (0.75 / (MB * L * L) + 0.75 * c / (M * R * L)) / d1;
    (f1 + f2, g1)
}

/// The pitch inputs `(θ, θ̇, θ_ref)` of the nonlinear laws and the PID, in the formats of
/// module `$m`.
macro_rules! pitch_inputs {
    ($m:ident, $x:expr) => {
        (
            real($x[0], $m::THETA_MIN, $m::THETA_MAX, $m::THETA_FRAC),
            real(
                $x[1],
                $m::THETA_DOT_MIN,
                $m::THETA_DOT_MAX,
                $m::THETA_DOT_FRAC,
            ),
            real(
                $x[2],
                $m::THETA_REF_MIN,
                $m::THETA_REF_MAX,
                $m::THETA_REF_FRAC,
            ),
        )
    };
}

/// The design's pole-placement gain `K` for `(θ − θ_ref, θ̇, x_error, ẋ)`, as documented
/// by the generated `pole_placement` module (its law `C = −K·x`), to f32 precision.
pub const POLE_PLACEMENT_K: [f32; 4] = [-6.682_318, -0.747_013_45, -0.304_285_7, -0.426];

/// The position loop's clamp, N·m: `clamp_pct` = 25 % of the rated torque of both wheels
/// (`[controllers.position]`, `[actuators.wheel] rated_torque` = 1.5 N·m). Pole placement's
/// position part takes it too.
pub const POSITION_CLAMP: f32 = 0.75;

/// Pole placement in f32: `C = clamp(−K1·(θ − θ_ref) − K2·θ̇ + clamp(−K3·x_error − K4·ẋ,
/// ±0.75 N·m), ±5 N·m)`.
pub struct PolePlacementF32;

impl Controller for PolePlacementF32 {
    const NAME: &'static str = "pole_placement_f32";
    const INPUTS: &'static [Range] = generated::PolePlacement::INPUTS;
    const N_OUT: usize = 1;
    const ROLE: Role = Role::Baseline;
    const IMAGES: u8 = image::BASELINES;
    const MAX_VECTORS: u16 = F32_VECTORS;
    fn new() -> Self {
        PolePlacementF32
    }
    fn step(&mut self, x: &[i16; VEC_WORDS], u: &mut [i16; MAX_OUT]) {
        use pole_placement as m;
        let (theta, theta_dot, theta_ref) = pitch_inputs!(m, x);
        let x_error = real(x[3], m::X_ERROR_MIN, m::X_ERROR_MAX, m::X_ERROR_FRAC);
        let x_dot = real(x[4], m::X_DOT_MIN, m::X_DOT_MAX, m::X_DOT_FRAC);
        let k = POLE_PLACEMENT_K;
        let position = (-(k[2] * x_error + k[3] * x_dot)).clamp(-POSITION_CLAMP, POSITION_CLAMP);
        let c = -(k[0] * (theta - theta_ref) + k[1] * theta_dot) + position;
        u[0] = to_raw(c.clamp(-5.0, 5.0), m::TORQUE_FRAC);
    }
}

/// The PID gains (`[controllers.pid]`).
const PID_KP: f32 = 9.1;
const PID_KI: f32 = 0.8;
const PID_KD: f32 = 1.4;

/// The pitch PID in f32: `e = θ_ref − θ`, `C = clamp(−(kp·e + ki·z − kd·θ̇), ±5)`,
/// `z ← clamp(z + Ts·e, ±2)` after use.
pub struct PidF32 {
    integral: f32,
}

impl Controller for PidF32 {
    const NAME: &'static str = "pid_f32";
    const INPUTS: &'static [Range] = generated::Pid::INPUTS;
    const N_OUT: usize = 1;
    const ROLE: Role = Role::Baseline;
    const IMAGES: u8 = image::BASELINES;
    const MAX_VECTORS: u16 = F32_VECTORS;
    fn new() -> Self {
        PidF32 { integral: 0.0 }
    }
    fn step(&mut self, x: &[i16; VEC_WORDS], u: &mut [i16; MAX_OUT]) {
        let (theta, theta_dot, theta_ref) = pitch_inputs!(pid, x);
        let e = theta_ref - theta;
        let c = -(PID_KP * e + PID_KI * self.integral - PID_KD * theta_dot);
        self.integral = (self.integral + plant::TS * e).clamp(-2.0, 2.0);
        u[0] = to_raw(c.clamp(-5.0, 5.0), pid::TORQUE_FRAC);
    }
}

/// The backstepping gains (`[controllers.backstepping]`).
const BS_K1: f32 = 17.0;
const BS_K2: f32 = 3.8;
const BS_C1: f32 = 10.1;

/// PD-backstepping in f32: `e1 = θ_ref − θ`, `e2 = k1·e1 + c1·z1 − θ̇`,
/// `C = clamp([(1 + c1 − k1²)·e1 + (k1 + k2)·e2 − k1·c1·z1 − f]/g1, ±5)`,
/// `z1 ← clamp(z1 + Ts·e1, ±0.5)` after use.
pub struct BacksteppingF32 {
    z1: f32,
}

impl Controller for BacksteppingF32 {
    const NAME: &'static str = "backstepping_f32";
    const INPUTS: &'static [Range] = generated::Backstepping::INPUTS;
    const N_OUT: usize = 1;
    const ROLE: Role = Role::Baseline;
    const IMAGES: u8 = image::BASELINES;
    const MAX_VECTORS: u16 = F32_VECTORS;
    fn new() -> Self {
        BacksteppingF32 { z1: 0.0 }
    }
    fn step(&mut self, x: &[i16; VEC_WORDS], u: &mut [i16; MAX_OUT]) {
        let (theta, theta_dot, theta_ref) = pitch_inputs!(backstepping, x);
        let e1 = theta_ref - theta;
        let e2 = BS_K1 * e1 + BS_C1 * self.z1 - theta_dot;
        let (f, g1) = pitch_model(theta, theta_dot);
        let c = ((1.0 + BS_C1 - BS_K1 * BS_K1) * e1 + (BS_K1 + BS_K2) * e2
            - BS_K1 * BS_C1 * self.z1
            - f)
            / g1;
        self.z1 = (self.z1 + plant::TS * e1).clamp(-0.5, 0.5);
        u[0] = to_raw(c.clamp(-5.0, 5.0), backstepping::TORQUE_FRAC);
    }
}

/// The sliding-mode parameters (`[controllers.sliding_mode]`).
const SM_TAU: f32 = 0.21;
const SM_K: f32 = 9.7;
const SM_SAT: f32 = 0.4;

/// PD-sliding mode in f32: `e = θ_ref − θ`, `ė = −θ̇`, `S = τ·ė + e`,
/// `C = clamp([−f + (K·sat(S, limit) + ė)/τ]/g1, ±5)`.
pub struct SlidingModeF32;

impl Controller for SlidingModeF32 {
    const NAME: &'static str = "sliding_mode_f32";
    const INPUTS: &'static [Range] = generated::SlidingMode::INPUTS;
    const N_OUT: usize = 1;
    const ROLE: Role = Role::Baseline;
    const IMAGES: u8 = image::BASELINES;
    const MAX_VECTORS: u16 = F32_VECTORS;
    fn new() -> Self {
        SlidingModeF32
    }
    fn step(&mut self, x: &[i16; VEC_WORDS], u: &mut [i16; MAX_OUT]) {
        let (theta, theta_dot, theta_ref) = pitch_inputs!(sliding_mode, x);
        let e = theta_ref - theta;
        let e_dot = -theta_dot;
        let s = SM_TAU * e_dot + e;
        let (f, g1) = pitch_model(theta, theta_dot);
        let c = (-f + (SM_K * s.clamp(-SM_SAT, SM_SAT) + e_dot) / SM_TAU) / g1;
        u[0] = to_raw(c.clamp(-5.0, 5.0), sliding_mode::TORQUE_FRAC);
    }
}

/// The design's steady-state Kalman gain `(angle, bias)`, as documented by the generated
/// `kalman` module.
pub const KALMAN_GAIN: [f32; 2] = [0.019_561_438, -0.022_140_896];
/// Fraction bits of the generated filter's `Outputs::theta` (Q0.15).
const KALMAN_THETA_OUT_FRAC: i32 = 15;
/// ADC mid-scale code and full scales (`[sensors.gyro]`, `[sensors.accelerometer]`).
const ADC_MID: f32 = 512.0;
const GYRO_FULL_SCALE: f32 = 5.236;
const ACCEL_FULL_SCALE: f32 = 19.6;

/// The Kalman filter in f32: predict with the gyro, compensate the accelerometer for the
/// base's acceleration the spec's `x_dot` equation predicts (`f3 + f4 + g2·C_prev`), take
/// `θ_acc = atan2(a_x + ẍ·cos θ⁻, max(a_z − ẍ·sin θ⁻, 0.2 g))`, correct with the gain.
pub struct KalmanF32 {
    theta: f32,
    bias: f32,
}

impl Controller for KalmanF32 {
    const NAME: &'static str = "kalman_f32";
    const INPUTS: &'static [Range] = generated::Kalman::INPUTS;
    const N_OUT: usize = 2;
    const ROLE: Role = Role::Baseline;
    const IMAGES: u8 = image::BASELINES;
    const MAX_VECTORS: u16 = F32_VECTORS;
    fn new() -> Self {
        KalmanF32 {
            theta: 0.0,
            bias: 0.0,
        }
    }
    fn step(&mut self, x: &[i16; VEC_WORDS], u: &mut [i16; MAX_OUT]) {
        use kalman as m;
        use plant::*;
        let code = |w: i16, lo: u16, hi: u16| (w as u16).clamp(lo, hi) as f32 - ADC_MID;
        let omega = code(x[0], m::GYRO_CODE_MIN, m::GYRO_CODE_MAX) * (GYRO_FULL_SCALE / ADC_MID);
        let a_x =
            code(x[1], m::ACCEL_X_CODE_MIN, m::ACCEL_X_CODE_MAX) * (ACCEL_FULL_SCALE / ADC_MID);
        let a_z =
            code(x[2], m::ACCEL_Z_CODE_MIN, m::ACCEL_Z_CODE_MAX) * (ACCEL_FULL_SCALE / ADC_MID);
        let torque_prev = real(
            x[3],
            m::TORQUE_PREV_MIN,
            m::TORQUE_PREV_MAX,
            m::TORQUE_PREV_FRAC,
        );
        let rate = omega - self.bias;
        let theta_pred = self.theta + TS * rate;
        let (s, c) = (sin(theta_pred), cos(theta_pred));
        let d2 = M - 0.75 * Q * c * c / L;
        let f3 = -(0.75 * G * Q * s * c / L) / d2;
        let f4 = (MB * L * s * rate * rate) / d2;
        let g2 = (1.0 / R + 0.75 * Q * c / (MB * L * L)) / d2;
        let x_ddot = f3 + f4 + g2 * torque_prev;
        let theta_acc = atan2(a_x + x_ddot * c, (a_z - x_ddot * s).max(0.2 * G));
        let innovation = theta_acc - theta_pred;
        let theta_new = theta_pred + KALMAN_GAIN[0] * innovation;
        let bias_new = self.bias + KALMAN_GAIN[1] * innovation;
        self.theta = theta_new.clamp(-0.6, 0.6);
        self.bias = bias_new.clamp(-0.1, 0.1);
        // `Outputs::theta` is Q0.15 (its doc); `m::THETA_FRAC` is the state's format.
        u[0] = to_raw(theta_new.clamp(-0.6, 0.6), KALMAN_THETA_OUT_FRAC);
        u[1] = to_raw((omega - bias_new).clamp(-6.0, 6.0), m::THETA_DOT_FRAC);
    }
}

/// A raw word in `frac` fraction bits as `I16F16` (clamped to its declared raw range).
fn fx(raw: i16, lo: i16, hi: i16, frac: i32) -> I16F16 {
    let v = raw.clamp(lo, hi) as i32;
    I16F16::from_bits(if frac <= 16 {
        v << (16 - frac)
    } else {
        v >> (frac - 16)
    })
}

/// A real constant as `I16F16` (rounded to nearest).
const fn fx_const(v: f64) -> I16F16 {
    let s = v * 65536.0;
    I16F16::from_bits((if s >= 0.0 { s + 0.5 } else { s - 0.5 }) as i32)
}

/// An `I16F16` in an output format with `frac <= 16` fraction bits (round half up).
fn fx_out(v: I16F16, frac: i32) -> i16 {
    let k = 16 - frac;
    (v.to_bits().saturating_add(1 << (k - 1)) >> k) as i16
}

/// The torque limit ±5 N·m.
const C_LIMIT: I16F16 = fx_const(5.0);

/// Pole placement with the `fixed` crate: `I16F16` throughout, saturating, the position part
/// clamped like the generated law's.
pub struct PolePlacementFixedCrate;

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
        use pole_placement as m;
        const K: [I16F16; 4] = [
            fx_const(POLE_PLACEMENT_K[0] as f64),
            fx_const(POLE_PLACEMENT_K[1] as f64),
            fx_const(POLE_PLACEMENT_K[2] as f64),
            fx_const(POLE_PLACEMENT_K[3] as f64),
        ];
        let state = [
            fx(x[0], m::THETA_MIN, m::THETA_MAX, m::THETA_FRAC)
                - fx(x[2], m::THETA_REF_MIN, m::THETA_REF_MAX, m::THETA_REF_FRAC),
            fx(x[1], m::THETA_DOT_MIN, m::THETA_DOT_MAX, m::THETA_DOT_FRAC),
            fx(x[3], m::X_ERROR_MIN, m::X_ERROR_MAX, m::X_ERROR_FRAC),
            fx(x[4], m::X_DOT_MIN, m::X_DOT_MAX, m::X_DOT_FRAC),
        ];
        const POSITION_LIMIT: I16F16 = fx_const(POSITION_CLAMP as f64);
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

/// The pitch PID with the `fixed` crate: `I16F16` throughout, saturating.
pub struct PidFixedCrate {
    integral: I16F16,
}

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
        use pid as m;
        const KP: I16F16 = fx_const(PID_KP as f64);
        const KI: I16F16 = fx_const(PID_KI as f64);
        const KD: I16F16 = fx_const(PID_KD as f64);
        const TS: I16F16 = fx_const(plant::TS as f64);
        const Z_LIMIT: I16F16 = fx_const(2.0);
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
        self.integral = self
            .integral
            .saturating_add(TS.saturating_mul(e))
            .clamp(-Z_LIMIT, Z_LIMIT);
        u[0] = fx_out(c, m::TORQUE_FRAC);
    }
}
