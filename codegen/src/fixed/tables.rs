//! Lookup tables with linear interpolation for `sin`, `cos`, `tan`, `sqrt` and `atan`.
//!
//! A table covers exactly the proven range of its (16-bit) argument, with entries spaced
//! `2^shift` raw argument steps apart, so the index is a shift and the interpolation weight
//! a mask. **Table-size rule:** the spacing is the coarsest power of two whose worst
//! interpolation error is at most `table_budget_lsb` (default ¼) LSB of the entry format,
//! unless that would take more than `max_table_entries` entries, in which case the finest
//! spacing within that count is used and its larger error is reported. The error of a
//! lookup at an exact argument is then at most
//! `interpolation_error + entry_error + ½ LSB` (the rounding of the interpolation product).
//!
//! The interpolation error of each interval `[a, b]` is `min((b-a)²/8 · max|f''|, osc f)`
//! with `max|f''|` and the oscillation from sound interval arithmetic; the entry error is
//! measured on the quantized entries (plus a few ulps for the libm evaluation).

use std::f64::consts::FRAC_PI_4;

use model_spec::interval::Interval;

use super::format::{Format, pow2};

/// The function a table tabulates.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum TableFunction {
    /// `sin(x)`.
    Sin,
    /// `cos(x)`.
    Cos,
    /// `tan(x)` (the domain holds no pole).
    Tan,
    /// `sqrt(x)` for `x >= 0`.
    Sqrt,
    /// `atan(r)` for the ratio `r` in `[0, 1]`, used by the `atan2` octant reduction.
    Atan,
}

impl TableFunction {
    /// The function's name in the spec language (`atan` for the `atan2` table).
    pub fn name(self) -> &'static str {
        match self {
            TableFunction::Sin => "sin",
            TableFunction::Cos => "cos",
            TableFunction::Tan => "tan",
            TableFunction::Sqrt => "sqrt",
            TableFunction::Atan => "atan",
        }
    }

    fn eval(self, x: f64) -> f64 {
        match self {
            TableFunction::Sin => x.sin(),
            TableFunction::Cos => x.cos(),
            TableFunction::Tan => x.tan(),
            TableFunction::Sqrt => x.max(0.0).sqrt(),
            TableFunction::Atan => x.atan(),
        }
    }

    /// A sound enclosure of the function over `x`.
    pub(crate) fn enclose(self, x: Interval) -> Option<Interval> {
        match self {
            TableFunction::Sin => Some(x.sin()),
            TableFunction::Cos => Some(x.cos()),
            TableFunction::Tan => x.tan().ok(),
            TableFunction::Sqrt => Interval {
                lo: x.lo.max(0.0),
                hi: x.hi.max(0.0),
            }
            .sqrt()
            .ok(),
            TableFunction::Atan => x.atan2(Interval::point(1.0)).ok(),
        }
    }

    /// A sound upper bound of `|f''|` over `x` (infinite where unbounded).
    fn second_derivative_bound(self, x: Interval) -> f64 {
        let margin = |v: f64| v * (1.0 + 1e-12) + 1e-300;
        match self {
            TableFunction::Sin => margin(x.sin().mag()),
            TableFunction::Cos => margin(x.cos().mag()),
            TableFunction::Tan => match x.tan() {
                Ok(t) => margin(2.0 * t.mag() * (1.0 + t.mag() * t.mag())),
                Err(_) => f64::INFINITY,
            },
            TableFunction::Sqrt => {
                if x.lo > 0.0 {
                    margin(0.25 / (x.lo * x.lo.sqrt()))
                } else {
                    f64::INFINITY
                }
            }
            TableFunction::Atan => {
                // |atan''(r)| = 2|r| / (1 + r^2)^2.
                let m = x.mag();
                let mig = if x.contains(0.0) {
                    0.0
                } else {
                    x.lo.abs().min(x.hi.abs())
                };
                margin(2.0 * m / ((1.0 + mig * mig) * (1.0 + mig * mig)))
            }
        }
    }

    /// A sound bound of `|f(x̂) - f(x)|` for `x̂, x` in `j` with `|x̂ - x| <= e`.
    pub(crate) fn propagate(self, j: Interval, e: f64) -> f64 {
        if e == 0.0 {
            return 0.0;
        }
        let margin = |v: f64| v * (1.0 + 1e-12);
        match self {
            TableFunction::Sin => margin(e * j.cos().mag().min(1.0)),
            TableFunction::Cos => margin(e * j.sin().mag().min(1.0)),
            TableFunction::Tan => match j.tan() {
                Ok(t) => margin(e * (1.0 + t.mag() * t.mag())),
                Err(_) => f64::INFINITY,
            },
            TableFunction::Sqrt => {
                let root = margin(e.sqrt());
                if j.lo > 0.0 {
                    root.min(margin(e / (2.0 * j.lo.sqrt())))
                } else {
                    root
                }
            }
            TableFunction::Atan => margin(e),
        }
    }
}

/// One lookup table of `i16` entries.
#[derive(Clone, Debug, PartialEq)]
pub struct Table {
    /// The name of the emitted `const` array (upper case).
    pub name: String,
    /// What it tabulates.
    pub function: TableFunction,
    /// The format of the argument's raw value.
    pub arg_format: Format,
    /// The raw argument of the first entry.
    pub x0: i32,
    /// The largest raw argument the table must serve (the domain is `x0..=x_max`).
    pub x_max: i32,
    /// Log2 of the spacing of entries in raw argument steps.
    pub shift: u32,
    /// The entries: `f(x0 + k·2^shift)` rounded to `out_format`.
    pub entries: Vec<i16>,
    /// The entries' format, which is the lookup result's format.
    pub out_format: Format,
    /// Worst linear-interpolation error over the domain (real units).
    pub interpolation_error: f64,
    /// Worst rounding error of an entry (real units).
    pub entry_error: f64,
    /// Worst error of a lookup at an exact argument: interpolation + entries + ½ LSB.
    pub max_error: f64,
}

impl Table {
    /// The real interval of arguments the table serves.
    pub fn domain(&self) -> Interval {
        Interval {
            lo: self.arg_format.to_real(i64::from(self.x0)),
            hi: self.arg_format.to_real(i64::from(self.x_max)),
        }
    }

    /// Evaluates the lookup exactly as the firmware does (for the interpreter).
    pub fn lookup_raw(&self, x: i16) -> i16 {
        let x0 = i16::try_from(self.x0).unwrap_or(i16::MIN);
        super::runtime::lookup(&self.entries, x, x0, self.shift)
    }
}

/// Builds the table of `function` over raw arguments `x0..=x_max` of `arg_format`.
pub(crate) fn build(
    function: TableFunction,
    arg_format: Format,
    x0: i32,
    x_max: i32,
    budget_lsb: f64,
    max_entries: usize,
    out_frac: Option<i32>,
) -> Result<Table, String> {
    let x_max = x_max.max(x0);
    let span = i64::from(x_max) - i64::from(x0);
    let mut best: Option<Table> = None;
    for shift in (0..=15u32).rev() {
        let step = 1i64 << shift;
        let intervals = ((span + step - 1) / step).max(1);
        let count = (intervals + 1) as usize;
        if count > max_entries.max(2) {
            break;
        }
        let Some(table) = candidate(function, arg_format, x0, x_max, shift, intervals, out_frac)
        else {
            continue;
        };
        let within = table.interpolation_error <= budget_lsb * table.out_format.lsb();
        best = Some(table);
        if within {
            break;
        }
    }
    best.ok_or_else(|| {
        format!(
            "no table of at most {max_entries} entries tabulates {} over {}",
            function.name(),
            Interval {
                lo: arg_format.to_real(i64::from(x0)),
                hi: arg_format.to_real(i64::from(x_max)),
            }
        )
    })
}

fn candidate(
    function: TableFunction,
    arg_format: Format,
    x0: i32,
    x_max: i32,
    shift: u32,
    intervals: i64,
    out_frac: Option<i32>,
) -> Option<Table> {
    let step = 1i64 << shift;
    let point = |k: i64| arg_format.to_real(i64::from(x0) + k * step);
    let span = Interval {
        lo: point(0),
        hi: point(intervals),
    };
    let values = function.enclose(span)?;
    let out_format = match out_frac {
        Some(frac) => Format::i16(frac),
        None => Format::finest_for(values, 16, true).ok()?,
    };
    if !out_format.holds(values) {
        return None;
    }
    let mut entries = Vec::with_capacity(intervals as usize + 1);
    let mut entry_error: f64 = 0.0;
    for k in 0..=intervals {
        let x = point(k);
        let exact = function.eval(x);
        let raw = out_format.quantize(exact);
        let raw16 = i16::try_from(raw).ok()?;
        entries.push(raw16);
        let error = (out_format.to_real(raw) - exact).abs() + 4.0 * f64::EPSILON * exact.abs();
        entry_error = entry_error.max(error);
    }
    let mut interpolation_error: f64 = 0.0;
    let h = arg_format.lsb() * step as f64;
    for k in 0..intervals {
        let full = Interval {
            lo: point(k),
            hi: point(k + 1),
        };
        let error = if function == TableFunction::Sqrt {
            // The exact worst error of the chord of sqrt on [a, b]:
            // (sqrt b - sqrt a)^2 / (4 (sqrt a + sqrt b)).
            let (ra, rb) = (full.lo.max(0.0).sqrt(), full.hi.max(0.0).sqrt());
            if rb > 0.0 {
                (rb - ra) * (rb - ra) / (4.0 * (ra + rb)) * (1.0 + 1e-12) + 1e-300
            } else {
                0.0
            }
        } else {
            let by_curvature = h * h / 8.0 * function.second_derivative_bound(full);
            let oscillation = function.enclose(full).map_or(f64::INFINITY, |r| r.width());
            by_curvature.min(oscillation) * (1.0 + 1e-12)
        };
        interpolation_error = interpolation_error.max(error);
    }
    let entry_error = entry_error * (1.0 + 1e-12);
    let max_error = (interpolation_error + entry_error + out_format.lsb() / 2.0) * (1.0 + 1e-12);
    Some(Table {
        name: String::new(),
        function,
        arg_format,
        x0,
        x_max,
        shift,
        entries,
        out_format,
        interpolation_error,
        entry_error,
        max_error,
    })
}

/// The fraction bits of the `atan` table and of the angles `atan2` computes.
pub(crate) const ATAN_FRAC: i32 = 15;

/// The `atan` table over ratios `0..=1` in Q0.15 steps (`0..=32768`).
pub(crate) fn atan_table(budget_lsb: f64, max_entries: usize) -> Result<Table, String> {
    let ratio = Format {
        signed: false,
        bits: 16,
        frac: 15,
    };
    build(
        TableFunction::Atan,
        ratio,
        0,
        1 << 15,
        budget_lsb,
        max_entries,
        Some(ATAN_FRAC),
    )
}

/// `pi/2` and `pi` rounded to [`ATAN_FRAC`] fraction bits, with their rounding errors.
pub(crate) fn atan_constants() -> (i32, i32, f64) {
    let scale = pow2(ATAN_FRAC);
    let half_pi = (2.0 * FRAC_PI_4 * scale).round();
    let pi = (4.0 * FRAC_PI_4 * scale).round();
    // The f64 value of pi is within 1.3e-16 of the real pi; 1e-15 covers it.
    let error =
        (half_pi / scale - 2.0 * FRAC_PI_4).abs() + (pi / scale - 4.0 * FRAC_PI_4).abs() + 1e-15;
    (half_pi as i32, pi as i32, error)
}
