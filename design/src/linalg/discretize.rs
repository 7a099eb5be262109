//! Matrix exponential and zero-order-hold discretisation.
//!
//! [`expm`] implements the scaling-and-squaring algorithm of N. J. Higham, *The scaling and
//! squaring method for the matrix exponential revisited*, SIAM J. Matrix Anal. Appl. 26(4),
//! 2005 (Algorithm 2.3): with `‖A‖₁ ≤ θ_m` the diagonal Padé approximant `r_m`,
//! `m ∈ {3, 5, 7, 9}`, is used directly; otherwise `A` is scaled by `2⁻ˢ` so that
//! `‖A/2ˢ‖₁ ≤ θ₁₃`, `r₁₃` is evaluated with the 6-multiplication scheme, and the result is
//! squared `s` times. The `θ_m` guarantee a relative backward error below the unit roundoff
//! `2⁻⁵³` in exact arithmetic. The Padé denominator is handled by an LU solve.
//!
//! [`zoh`] discretises `ẋ = A x + B u` with a zero-order hold on `u` via the exponential of
//! the augmented matrix: `exp([[A, B], [0, 0]]·Ts) = [[A_d, B_d], [0, I]]`, which gives
//! `A_d = e^{A Ts}` and `B_d = ∫₀^Ts e^{A τ} dτ · B` without inverting `A`.

use nalgebra::DMatrix;

use super::checks;
use super::{LinalgError, Result};

/// Largest number of squarings accepted (a larger norm would overflow anyway for
/// all but contrived matrices).
const MAX_SQUARINGS: i32 = 1000;

const THETA: [(usize, f64); 4] = [
    (3, 1.495_585_217_958_292e-2),
    (5, 2.539_398_330_063_23e-1),
    (7, 9.504_178_996_162_932e-1),
    (9, 2.097_847_961_257_068e0),
];
const THETA_13: f64 = 5.371_920_351_148_152e0;

const B3: [f64; 4] = [120.0, 60.0, 12.0, 1.0];
const B5: [f64; 6] = [30240.0, 15120.0, 3360.0, 420.0, 30.0, 1.0];
const B7: [f64; 8] = [
    17_297_280.0,
    8_648_640.0,
    1_995_840.0,
    277_200.0,
    25_200.0,
    1_512.0,
    56.0,
    1.0,
];
const B9: [f64; 10] = [
    17_643_225_600.0,
    8_821_612_800.0,
    2_075_673_600.0,
    302_702_400.0,
    30_270_240.0,
    2_162_160.0,
    110_880.0,
    3_960.0,
    90.0,
    1.0,
];
const B13: [f64; 14] = [
    64_764_752_532_480_000.0,
    32_382_376_266_240_000.0,
    7_771_770_303_897_600.0,
    1_187_353_796_428_800.0,
    129_060_195_264_000.0,
    10_559_470_521_600.0,
    670_442_572_800.0,
    33_522_128_640.0,
    1_323_241_920.0,
    40_840_800.0,
    960_960.0,
    16_380.0,
    182.0,
    1.0,
];

/// The matrix exponential `e^A` of a square matrix (Higham 2005 scaling and squaring).
///
/// # Errors
/// `Empty`/`NotSquare`, `NonFinite` input, `Overflow` when the result leaves the
/// floating-point range (or would need more than 1000 squarings).
pub fn expm(a: &DMatrix<f64>) -> Result<DMatrix<f64>> {
    let n = checks::square(a, "expm: matrix")?;
    checks::finite(a, "expm: matrix")?;
    let norm = checks::one_norm(a);
    if !norm.is_finite() {
        return Err(LinalgError::Overflow { what: "expm" });
    }
    for (m, theta) in THETA {
        if norm <= theta {
            let coeffs: &[f64] = match m {
                3 => &B3,
                5 => &B5,
                7 => &B7,
                _ => &B9,
            };
            let (u, v) = pade_low(a, coeffs, n);
            return pade_solve(&u, &v);
        }
    }
    let s_real = (norm / THETA_13).log2().ceil().max(0.0);
    if !s_real.is_finite() || s_real > f64::from(MAX_SQUARINGS) {
        return Err(LinalgError::Overflow { what: "expm" });
    }
    // `s_real` is a non-negative integer ≤ MAX_SQUARINGS, so the conversion is exact.
    let s = s_real as i32;
    let scaled = a * 2.0_f64.powi(-s);
    let (u, v) = pade13(&scaled, n);
    let mut x = pade_solve(&u, &v)?;
    for _ in 0..s {
        x = &x * &x;
        if !x.iter().all(|v| v.is_finite()) {
            return Err(LinalgError::Overflow { what: "expm" });
        }
    }
    Ok(x)
}

/// Zero-order-hold discretisation of `ẋ = A x + B u` with sample time `ts`.
///
/// Returns `(A_d, B_d)` with `x[k+1] = A_d x[k] + B_d u[k]`, computed as blocks of
/// `expm([[A, B], [0, 0]]·ts)`.
///
/// # Errors
/// `InvalidSampleTime` unless `ts` is finite and `> 0`; shape errors; `NonFinite`;
/// `Overflow` from [`expm`].
pub fn zoh(a: &DMatrix<f64>, b: &DMatrix<f64>, ts: f64) -> Result<(DMatrix<f64>, DMatrix<f64>)> {
    if !(ts.is_finite() && ts > 0.0) {
        return Err(LinalgError::InvalidSampleTime { ts });
    }
    let n = checks::square(a, "zoh: A")?;
    let m = checks::rows(b, n, "zoh: B")?;
    checks::finite(a, "zoh: A")?;
    checks::finite(b, "zoh: B")?;
    let mut aug = DMatrix::zeros(n + m, n + m);
    aug.view_mut((0, 0), (n, n)).copy_from(&(a * ts));
    aug.view_mut((0, n), (n, m)).copy_from(&(b * ts));
    let e = expm(&aug)?;
    let ad = e.view((0, 0), (n, n)).clone_owned();
    let bd = e.view((0, n), (n, m)).clone_owned();
    Ok((ad, bd))
}

/// `U`, `V` of the diagonal Padé approximant of degree `coeffs.len() − 1 ∈ {3, 5, 7, 9}`.
fn pade_low(a: &DMatrix<f64>, coeffs: &[f64], n: usize) -> (DMatrix<f64>, DMatrix<f64>) {
    let ident = DMatrix::<f64>::identity(n, n);
    let a2 = a * a;
    let mut odd = DMatrix::<f64>::zeros(n, n);
    let mut even = DMatrix::<f64>::zeros(n, n);
    let mut power = ident; // A^{2k}
    for pair in coeffs.chunks(2) {
        if let [b_even, b_odd] = pair {
            even += &power * *b_even;
            odd += &power * *b_odd;
        }
        power = &power * &a2;
    }
    (a * odd, even)
}

/// `U`, `V` of the degree-13 Padé approximant (Higham 2005, eq. (2.12)).
fn pade13(a: &DMatrix<f64>, n: usize) -> (DMatrix<f64>, DMatrix<f64>) {
    let b = B13;
    let ident = DMatrix::<f64>::identity(n, n);
    let a2 = a * a;
    let a4 = &a2 * &a2;
    let a6 = &a4 * &a2;
    let u_inner = &a6 * (&a6 * b[13] + &a4 * b[11] + &a2 * b[9])
        + &a6 * b[7]
        + &a4 * b[5]
        + &a2 * b[3]
        + &ident * b[1];
    let u = a * u_inner;
    let v = &a6 * (&a6 * b[12] + &a4 * b[10] + &a2 * b[8])
        + &a6 * b[6]
        + &a4 * b[4]
        + &a2 * b[2]
        + &ident * b[0];
    (u, v)
}

/// `r = (V − U)⁻¹ (V + U)` by an LU solve.
fn pade_solve(u: &DMatrix<f64>, v: &DMatrix<f64>) -> Result<DMatrix<f64>> {
    let p = v + u;
    let q = v - u;
    checks::solve(&q, &p, "expm: Padé denominator")
}
