//! `sin` and `cos` of one argument with one range reduction, for fused programs (the
//! spec's dynamics take both of the pitch angle).

/// `(sin x, cos x)` sharing one range reduction: fdlibm's kernels (error below one ulp)
/// after a three-part Cody–Waite reduction by π/2, for |x| < 2¹⁹·π/2; the standard library
/// elsewhere (and for non-finite x).
pub fn sin_cos(x: f64) -> (f64, f64) {
    const PIO2_1: f64 = 1.570_796_326_734_125_6;
    const PIO2_2: f64 = 6.077_100_506_303_966e-11;
    const PIO2_2T: f64 = 2.022_266_248_795_950_6e-21;
    const PIO2_3: f64 = 2.022_266_248_711_166_5e-21;
    const PIO2_3T: f64 = 8.478_427_660_368_9e-32;
    // Beyond the reduction's range, and for NaN and infinities.
    if x.abs().partial_cmp(&823_549.6) != Some(std::cmp::Ordering::Less) {
        return (x.sin(), x.cos());
    }
    // Round to nearest by the 1.5·2^52 trick (an instruction, unlike `round`): exact for
    // |x·2/π| < 2^51.
    const SHIFTER: f64 = 6_755_399_441_055_744.0;
    let n = (x * std::f64::consts::FRAC_2_PI + SHIFTER) - SHIFTER;
    // Three rounds of Cody–Waite: r + y1 = x − n·π/2 to about 150 bits.
    let r = x - n * PIO2_1;
    let t = r;
    let w = n * PIO2_2;
    let r = t - w;
    let w = n * PIO2_2T - ((t - r) - w);
    let t = r;
    let w2 = n * PIO2_3;
    let r = t - w2;
    let w = n * PIO2_3T - ((t - r) - w2) + w;
    let y0 = r - w;
    let y1 = (r - y0) - w;
    let s = kernel_sin(y0, y1);
    let c = kernel_cos(y0, y1);
    // n fits an i64 exactly here.
    match (n as i64) & 3 {
        0 => (s, c),
        1 => (c, -s),
        2 => (-s, -c),
        _ => (-c, s),
    }
}

/// fdlibm's `__kernel_sin` on [−π/4, π/4], `x + y` the reduced argument.
fn kernel_sin(x: f64, y: f64) -> f64 {
    const S1: f64 = -1.666_666_666_666_663_2e-1;
    const S2: f64 = 8.333_333_333_322_49e-3;
    const S3: f64 = -1.984_126_982_985_795e-4;
    const S4: f64 = 2.755_731_370_707_006_8e-6;
    const S5: f64 = -2.505_076_025_340_686_3e-8;
    const S6: f64 = 1.589_690_995_211_55e-10;
    let z = x * x;
    let v = z * x;
    let r = S2 + z * (S3 + z * (S4 + z * (S5 + z * S6)));
    x - ((z * (0.5 * y - v * r) - y) - v * S1)
}

/// fdlibm's `__kernel_cos` on [−π/4, π/4], `x + y` the reduced argument.
fn kernel_cos(x: f64, y: f64) -> f64 {
    const C1: f64 = 4.166_666_666_666_66e-2;
    const C2: f64 = -1.388_888_888_887_411e-3;
    const C3: f64 = 2.480_158_728_947_673e-5;
    const C4: f64 = -2.755_731_435_139_066_3e-7;
    const C5: f64 = 2.087_572_321_298_175e-9;
    const C6: f64 = -1.135_964_755_778_819_5e-11;
    let z = x * x;
    let r = z * (C1 + z * (C2 + z * (C3 + z * (C4 + z * (C5 + z * C6)))));
    let hz = 0.5 * z;
    let w = 1.0 - hz;
    w + (((1.0 - w) - hz) + (z * r - x * y))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sin_cos_within_an_ulp_or_two() {
        let mut worst: f64 = 0.0;
        let mut x = -40.0;
        while x < 40.0 {
            let (s, c) = sin_cos(x);
            worst = worst.max((s - x.sin()).abs()).max((c - x.cos()).abs());
            x += 0.000_713;
        }
        assert!(worst <= 4.5e-16, "worst {worst}");
        for x in [
            0.0,
            -0.0,
            1e-300,
            1e6,
            -3e7,
            f64::MAX,
            f64::INFINITY,
            f64::NAN,
        ] {
            let (s, c) = sin_cos(x);
            let close =
                |a: f64, b: f64| a == b || (a - b).abs() <= 4.5e-16 || (a.is_nan() && b.is_nan());
            assert!(close(s, x.sin()) && close(c, x.cos()), "{x}: {s} {c}");
        }
    }
}
