//! `<law>.ultimate_bound`: how far the fixed-point loop can wobble once its transients
//! have died, from the firmware's proven error bounds and the sensors' quantization.
//!
//! **The model.** The implemented loop ([`super::Scope::Full`]: filter, odometry, the
//! observer, the law, position and yaw PD, the torque split, every memory) linearized at
//! upright, with an additive error `e_s` at each source `s` ([`ErrorSource`]): a module
//! output (its rounding against the law at the values it received), a module's held state
//! (its update's rounding), an ADC reading (½ LSB) or an encoder count (one count). Every
//! `|e_s(k)| ≤ ε_s`, independently at every sample, in any sequence, so a limit cycle of
//! the firmware is one of the behaviours bounded:
//!
//! ```text
//! ξ⁺ = A·ξ + E·e,    y = c·ξ + d·e,    limsup |y| ≤ Σ_s ε_s·(|d_s| + Σ_j |c·A^j·E_s|)
//! ```
//!
//! the ℓ₁ norm of each source's impulse response (the peak-to-peak gain, which is exact
//! for the worst sequence; an invariant ellipsoid bounds the same quantity more loosely).
//!
//! **Lines of equilibria.** PID and backstepping rest anywhere on a line (see
//! [`super::certify`]): `A` has the eigenvalue 1 with right and left null vectors `V`,
//! `W`. With `Π = V·(WᵀV)⁻¹·Wᵀ`, `A^j = (A − Π)^j + Π` for j ≥ 1 and `A − Π` is stable. An
//! output that does not see the line (`c·Π = 0`: the pitch and the torque) keeps a finite
//! bound; one that does (the position on PID's line) can drift as far as the errors push
//! it, and is reported unbounded with the source that pushes it.
//!
//! **The sum.** The impulse response is summed over `N = 2^p` samples, p the first with
//! `q = ‖(A − Π)^N‖∞ ≤ 10⁻³`; the rest is at most
//! `(Σ_{j<N} ‖c·(A−Π)^j‖₁)·‖(A−Π)^N·E_s‖∞/(1 − q)` (write j = i + m·N, m ≥ 1, and bound
//! `‖(A−Π)^{m·N}·E_s‖∞ ≤ q^{m−1}·‖(A−Π)^N·E_s‖∞`).
//!
//! **What it rests on.** Every clamp of the loop (torque limits, the position clamp, the
//! declared ranges the firmware clamps to, the learning rate, the boundary layer) is
//! checked idle on the bound's box by the same sums. The linearization's remainder inside
//! that box is not enclosed (the box is a few LSBs wide), and the sums run in `f64`: the
//! certificate is "f64-checked", not interval-proven.

use model_spec::Spec;
use nalgebra::{DMatrix, DVector};

use super::build::{self, TOTAL_TORQUE};
use super::program::{LinearStep, LoopProgram, unit_row};
use super::{LoopGains, PitchLaw, Scope};
use crate::certificates::Certificate;

/// An additive error of the firmware at one point of the implemented loop.
#[derive(Clone, Debug, PartialEq)]
pub struct ErrorSource {
    /// What errs, for people: `kalman.theta_dot`, `gyro ADC (½ LSB)`.
    pub name: String,
    /// Where it enters the loop: a signal of [`super::LoopProgram`] (its every use sees
    /// the error) or a memory (its next value alone).
    pub at: String,
    /// `|e| ≤` this, in the signal's units.
    pub bound: f64,
}

/// What the certificate's evidence is.
const F64_SUMS: &str = "the ℓ1 sums run in f64 on the f64 linearization; no interval proof yet";

/// The most samples the impulse response is summed over: 2^this.
const MAX_HORIZON_EXPONENT: u32 = 17;

/// The tail factor asked of `(A − Π)^N` before the sum stops.
const TAIL_NORM: f64 = 1e-3;

/// Singular values of `A − I` below this (relative to `max(1, ‖A‖∞)`) are lines of
/// equilibria.
const LINE_TOLERANCE: f64 = 1e-9;

/// A gain through the line below this (relative to the sizes of its factors) is zero.
const LINE_GAIN_TOLERANCE: f64 = 1e-9;

/// The ultimate bound of one law, with the sums behind it.
#[derive(Clone, Debug)]
pub struct UltimateBound {
    /// `<law>.ultimate_bound`.
    pub certificate: Certificate,
    /// The sums' bound on |θ|, rad: the certificate's when it holds, else valid only while
    /// every clamp is idle.
    pub theta: Option<f64>,
    /// The bound on |x| about the rest point, m (`None`: it drifts along a line).
    pub x: Option<f64>,
    /// The bound on the total torque, N·m.
    pub torque: Option<f64>,
    /// Each source's share of the pitch bound, rad, in the order given.
    pub theta_contributions: Vec<(String, f64)>,
}

impl UltimateBound {
    /// A bound that could not be computed, and why.
    fn failed(name: &str, detail: impl Into<String>) -> UltimateBound {
        let mut certificate = Certificate::failed(name, detail);
        certificate.solver_status = "no solver (impulse-response sums)".into();
        certificate.rigorous = crate::rigorous::Rigorous::unproven(F64_SUMS);
        UltimateBound {
            certificate,
            theta: None,
            x: None,
            torque: None,
            theta_contributions: Vec::new(),
        }
    }
}

/// The sensor quantization of `spec` as error sources: each ADC reading rounds to ½ LSB,
/// each encoder count is floored (one count, averaged over the wheels for the position,
/// differenced for the heading).
pub fn sensor_quantization(spec: &Spec) -> Vec<ErrorSource> {
    let sensors = &spec.sensors;
    let half_lsb = |full_scale: f64, bits: u32| 0.5 * model_spec::spec::adc_lsb(full_scale, bits);
    let mut sources = vec![
        ErrorSource {
            name: "gyro ADC (½ LSB)".into(),
            at: "@omega".into(),
            bound: half_lsb(sensors.gyro.full_scale, sensors.gyro.adc_bits),
        },
        ErrorSource {
            name: "accelerometer x ADC (½ LSB)".into(),
            at: "@accel_x".into(),
            bound: half_lsb(
                sensors.accelerometer.full_scale,
                sensors.accelerometer.adc_bits,
            ),
        },
        ErrorSource {
            name: "accelerometer z ADC (½ LSB)".into(),
            at: "@accel_z".into(),
            bound: half_lsb(
                sensors.accelerometer.full_scale,
                sensors.accelerometer.adc_bits,
            ),
        },
    ];
    let radius = spec.parameter("R");
    let counts = f64::from(sensors.encoders.counts_per_rev.max(1));
    if let Some(radius) = radius {
        let count = std::f64::consts::TAU / counts;
        sources.push(ErrorSource {
            name: "encoders (one count)".into(),
            at: "@x_now".into(),
            bound: radius * count,
        });
        if let (Some(distance), Some(_)) = (spec.parameter("D"), spec.state_index("delta")) {
            sources.push(ErrorSource {
                name: "encoders, heading (one count)".into(),
                at: "@delta_now".into(),
                bound: radius * count / distance,
            });
        }
    }
    sources
}

/// Every source of a law's loop: the firmware's (codegen gives them) and then the
/// sensors' quantization.
pub fn with_sensor_quantization(spec: &Spec, firmware: Vec<ErrorSource>) -> Vec<ErrorSource> {
    let mut sources = firmware;
    sources.extend(sensor_quantization(spec));
    sources
}

/// `<law>.ultimate_bound` for `law` with the errors `sources`.
pub fn ultimate_bound(
    spec: &Spec,
    gains: &LoopGains,
    law: PitchLaw,
    sources: &[ErrorSource],
) -> UltimateBound {
    match ErrorResponse::new(spec, gains, law, sources) {
        Ok(response) => response.ultimate_bound(sources),
        Err(reason) => UltimateBound::failed(&format!("{}.ultimate_bound", law.name()), reason),
    }
}

/// How far one point of the loop can sit from its value at upright once transients decay.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Deviation {
    /// Its value at upright.
    pub upright: f64,
    /// `limsup |value − upright| ≤` this; `None` when a source drives it along a line of
    /// equilibria (it can drift as far as the clamps let it).
    pub bound: Option<f64>,
}

/// The implemented loop of one law with error sources at fixed points, ready to bound
/// the steady deviation of any of its signals or memories for any sizes of those errors
/// (the ultimate bound, and the boxes codegen re-derives its errors on).
pub struct ErrorResponse {
    sums: Sums,
    /// Every signal's value at upright.
    upright: Vec<(String, f64)>,
}

impl ErrorResponse {
    /// The loop of `law` with an error column at each source's point (their sizes are
    /// given to each query).
    pub fn new(
        spec: &Spec,
        gains: &LoopGains,
        law: PitchLaw,
        sources: &[ErrorSource],
    ) -> Result<ErrorResponse, String> {
        // The loop's program alone: the sums need neither its enclosures nor its matrices
        // without the error columns, which `ImplementedLoop::build` also computes.
        let program = build::program(spec, gains, law, Scope::Full, &|name| spec.parameter(name))
            .map_err(|error| format!("cannot build the implemented loop: {error}"))?;
        let values = program
            .signal_values(&vec![0.0; program.n()])
            .map_err(|error| format!("cannot evaluate the loop at upright: {error}"))?;
        let upright = program
            .signals
            .iter()
            .map(|signal| signal.name.clone())
            .zip(values)
            .collect();
        Ok(ErrorResponse {
            sums: Sums::new(law, program, sources)?,
            upright,
        })
    }

    /// The sources must sit where the response was built for.
    fn check(&self, sources: &[ErrorSource]) -> Result<(), String> {
        let built = &self.sums.linear.errors;
        let same = built.len() == sources.len()
            && built
                .iter()
                .zip(sources)
                .all(|(at, source)| *at == source.at);
        if same {
            Ok(())
        } else {
            Err("the error sources are not the ones the loop was linearized with".into())
        }
    }

    /// The steady deviation of the signal or memory `point` under `sources`.
    pub fn deviation(&self, point: &str, sources: &[ErrorSource]) -> Result<Deviation, String> {
        self.check(sources)?;
        let (n, m) = (self.sums.n, sources.len());
        let linear = &self.sums.linear;
        let (row, upright) = match self.sums.program.state_index(point) {
            Some(index) => (unit_row(n + m, index), 0.0),
            None => {
                let row = linear
                    .signal_row(point)
                    .ok_or_else(|| format!("the implemented loop has no point `{point}`"))?;
                let upright = self
                    .upright
                    .iter()
                    .find(|(name, _)| name == point)
                    .map_or(0.0, |(_, value)| *value);
                (linear.without_saturation(row), upright)
            }
        };
        Ok(Deviation {
            upright,
            bound: self.sums.output(&row, sources).total.ok(),
        })
    }

    /// `<law>.ultimate_bound` under `sources`.
    pub fn ultimate_bound(&self, sources: &[ErrorSource]) -> UltimateBound {
        let name = format!("{}.ultimate_bound", self.sums.law.name());
        match self.check(sources) {
            Ok(()) => self.sums.bound(&name, sources),
            Err(reason) => UltimateBound::failed(&name, reason),
        }
    }
}

/// The loop with its error columns, its line projector and its stable part.
struct Sums {
    n: usize,
    /// `[A E]`, every saturation passing its input.
    next: DMatrix<f64>,
    /// `A − Π`.
    stable: DMatrix<f64>,
    /// `Π` (zero without a line).
    line: DMatrix<f64>,
    /// The horizon N, `q = ‖(A − Π)^N‖∞` and `(A − Π)^N`.
    horizon: usize,
    tail: f64,
    stable_horizon: DMatrix<f64>,
    law: PitchLaw,
    program: LoopProgram,
    /// The loop linearized with the sources' error columns.
    linear: LinearStep,
    /// Every clamp's row over `[ξ; e]` and its room at upright.
    clamps: Vec<(String, DMatrix<f64>, f64)>,
}

/// One output's bound.
struct OutputBound {
    /// `None` when a source drives it along the line (that source's name).
    total: Result<f64, String>,
    per_source: Vec<f64>,
}

impl Sums {
    fn new(law: PitchLaw, program: LoopProgram, sources: &[ErrorSource]) -> Result<Sums, String> {
        for source in sources {
            let known = program.state_index(&source.at).is_some()
                || program.signals.iter().any(|s| s.name == source.at);
            if !known {
                return Err(format!(
                    "the error source {} enters at `{}`, which the implemented loop does not have",
                    source.name, source.at
                ));
            }
        }
        let names: Vec<&str> = sources.iter().map(|s| s.at.as_str()).collect();
        let linear = program
            .linearize_with_errors(&names, false)
            .map_err(|e| format!("cannot linearize the loop: {e}"))?;
        let n = linear.n;
        let next = linear.next_without_saturation();
        let a = next.columns(0, n).into_owned();
        let line = line_projector(&a)?;
        let stable = &a - &line;
        let (horizon, tail, stable_horizon) = horizon(&stable)?;
        let mut clamps = Vec::new();
        for limit in &linear.idle {
            clamps.push((
                format!("{} ({})", limit.signal, limit.reason),
                linear.without_saturation(&limit.row),
                limit.room(),
            ));
        }
        for channel in &linear.channels {
            clamps.push((
                format!("{} ({})", channel.signal, channel.name),
                linear.without_saturation(&channel.input),
                channel.room(),
            ));
        }
        Ok(Sums {
            n,
            next,
            stable,
            line,
            horizon,
            tail,
            stable_horizon,
            law,
            program,
            linear,
            clamps,
        })
    }

    /// The bound of the output `row` over `[ξ; e]` for each source.
    fn output(&self, row: &DMatrix<f64>, sources: &[ErrorSource]) -> OutputBound {
        let n = self.n;
        let m = sources.len();
        let c = row.columns(0, n).into_owned();
        let d = row.columns(n, m).into_owned();
        let e = self.next.columns(n, m).into_owned();
        let mut gains: Vec<f64> = (0..m).map(|s| d[(0, s)].abs()).collect();
        // Through the line: c·Π·E_s must vanish for a finite sum.
        let through_line = &c * &self.line * &e;
        for (s, source) in sources.iter().enumerate() {
            let scale = c.abs().sum() * self.line.abs().max() * e.column(s).abs().max();
            if source.bound > 0.0 && through_line[(0, s)].abs() > LINE_GAIN_TOLERANCE * scale {
                return OutputBound {
                    total: Err(source.name.clone()),
                    per_source: Vec::new(),
                };
            }
        }
        // c·(A − Π)^j, which is c·A^j on the outputs the line misses (checked above).
        let mut power = c;
        let mut row_norms = 0.0;
        for _ in 0..self.horizon {
            let response = &power * &e;
            for (s, gain) in gains.iter_mut().enumerate() {
                *gain += response[(0, s)].abs();
            }
            row_norms += power.abs().sum();
            power = &power * &self.stable;
        }
        let pushed = &self.stable_horizon * &e;
        for (s, gain) in gains.iter_mut().enumerate() {
            let column = pushed.column(s).abs().max();
            *gain += row_norms * column / (1.0 - self.tail);
        }
        // The sums in f64 carry a relative rounding far below this margin.
        let per_source: Vec<f64> = gains
            .iter()
            .zip(sources)
            .map(|(gain, source)| gain * source.bound * (1.0 + 1e-9))
            .collect();
        OutputBound {
            total: Ok(per_source.iter().sum()),
            per_source,
        }
    }

    fn bound(&self, name: &str, sources: &[ErrorSource]) -> UltimateBound {
        let n = self.n;
        let m = sources.len();
        let state_row = |state: &str| self.program.state_index(state).map(|i| unit_row(n + m, i));
        let linear = &self.linear;
        let torque_row = linear
            .signal_row(TOTAL_TORQUE)
            .map(|row| linear.without_saturation(row));
        let (Some(theta_row), Some(torque_row)) = (state_row("theta"), torque_row) else {
            return UltimateBound::failed(name, "the loop has no pitch or no torque");
        };
        let theta = self.output(&theta_row, sources);
        let torque = self.output(&torque_row, sources);
        let x = state_row("x").map(|row| self.output(&row, sources));

        let mut reasons = Vec::new();
        let mut busy = Vec::new();
        for (clamp, row, room) in &self.clamps {
            match self.output(row, sources).total {
                Ok(reach) if reach < *room => {}
                Ok(reach) => busy.push(format!("{clamp}: reaches {reach:.3e} of its {room:.3e}")),
                Err(source) => busy.push(format!(
                    "{clamp}: {source} drives it along the line of equilibria"
                )),
            }
        }
        if !busy.is_empty() {
            reasons.push(format!(
                "a clamp may act on the bound's box ({})",
                busy.join("; ")
            ));
        }
        let theta_value = match &theta.total {
            Ok(value) => Some(*value),
            Err(source) => {
                reasons.push(format!(
                    "the pitch drifts along the line of equilibria under {source}"
                ));
                None
            }
        };
        let torque_value = torque.total.as_ref().ok().copied();
        let x_text = match x.as_ref().map(|x| &x.total) {
            Some(Ok(value)) => format!("|x − x_rest| ≤ {value:.3e} m"),
            Some(Err(source)) => {
                format!("x unbounded along the line of equilibria ({source} moves it)")
            }
            None => "no x".into(),
        };
        let x_value = x.as_ref().and_then(|x| x.total.as_ref().ok().copied());
        let mut contributions: Vec<(String, f64)> = sources
            .iter()
            .map(|s| s.name.clone())
            .zip(theta.per_source.iter().copied())
            .collect();
        let mut largest = contributions.clone();
        largest.sort_by(|a, b| b.1.total_cmp(&a.1));
        let shares = theta_value.map_or(String::new(), |total| {
            largest
                .iter()
                .take(3)
                .map(|(source, part)| format!("{source} {:.0} %", 100.0 * part / total))
                .collect::<Vec<_>>()
                .join(", ")
        });
        let head = format!(
            "The implemented {} loop linearized at upright with every firmware error within its proven bound and every sensor quantized ({} sources), in any sequence: once transients decay",
            self.law.name(),
            sources.len()
        );
        let sums = format!(
            "impulse responses summed over {} samples, tail ≤ ‖(A − Π)^N‖∞ = {:.2e}; f64 sums, the linearization's remainder on the box not enclosed",
            self.horizon, self.tail
        );
        let mut certificate = match (theta_value, reasons.is_empty()) {
            (Some(bound), true) => Certificate {
                name: name.into(),
                holds: true,
                margin: 0.0,
                detail: format!(
                    "{head}, |θ| ≤ {:.4}°, |C| ≤ {:.3e} N·m, {x_text}; largest shares of the pitch bound: {shares}; every clamp idle on that box; {sums}",
                    bound.to_degrees(),
                    torque_value.unwrap_or(f64::NAN),
                ),
                value: Some(bound.to_degrees()),
                theta0_deg: None,
                theta_bound_deg: None,
                theta_measured_deg: None,
                solver_status: "no solver (impulse-response sums)".into(),
                rigorous: crate::rigorous::Rigorous::unproven(F64_SUMS),
                relied_on: false,
                reported_only: false,
                proof: None,
            },
            _ => {
                let linear = theta_value.map_or(String::new(), |bound| {
                    format!(
                        " (the sums alone give |θ| ≤ {:.4}°, which holds only while every clamp is idle)",
                        bound.to_degrees()
                    )
                });
                let mut failed = Certificate::failed(
                    name,
                    format!("{head}: no bound{linear}: {}; {sums}", reasons.join("; ")),
                );
                failed.solver_status = "no solver (impulse-response sums)".into();
                failed.rigorous = crate::rigorous::Rigorous::unproven(F64_SUMS);
                failed
            }
        };
        certificate.theta_bound_deg = certificate
            .holds
            .then_some(theta_value)
            .flatten()
            .map(f64::to_degrees);
        if theta_value.is_none() {
            contributions.clear();
        }
        UltimateBound {
            certificate,
            theta: theta_value,
            x: x_value,
            torque: torque_value,
            theta_contributions: contributions,
        }
    }
}

/// `Π = V·(WᵀV)⁻¹·Wᵀ` for the eigenvalue 1 of `a` (zero when `a − I` is regular).
fn line_projector(a: &DMatrix<f64>) -> Result<DMatrix<f64>, String> {
    let n = a.nrows();
    let shifted = a - DMatrix::<f64>::identity(n, n);
    let scale = a.abs().row_sum().max().max(1.0);
    let null_space = |m: &DMatrix<f64>| -> DMatrix<f64> {
        let svd = m.clone().svd(false, true);
        let v_t = svd.v_t.expect("asked for V");
        let columns: Vec<DVector<f64>> = svd
            .singular_values
            .iter()
            .enumerate()
            .filter(|(_, sigma)| **sigma <= LINE_TOLERANCE * scale)
            .map(|(i, _)| v_t.row(i).transpose())
            .collect();
        if columns.is_empty() {
            DMatrix::zeros(n, 0)
        } else {
            DMatrix::from_columns(&columns)
        }
    };
    let right = null_space(&shifted);
    let left = null_space(&shifted.transpose());
    if right.ncols() != left.ncols() {
        return Err("the eigenvalue 1 of the loop is defective (a Jordan block): a persistent error would grow without bound".into());
    }
    if right.ncols() == 0 {
        return Ok(DMatrix::zeros(n, n));
    }
    let gram = left.transpose() * &right;
    let inverse = gram
        .try_inverse()
        .ok_or("the eigenvalue 1 of the loop is defective (a Jordan block)")?;
    Ok(&right * inverse * left.transpose())
}

/// The first `N = 2^p` with `‖stable^N‖∞ ≤ TAIL_NORM`, that norm and that power.
fn horizon(stable: &DMatrix<f64>) -> Result<(usize, f64, DMatrix<f64>), String> {
    let mut power = stable.clone();
    for exponent in 0..=MAX_HORIZON_EXPONENT {
        let norm = power
            .row_iter()
            .map(|row| row.abs().sum())
            .fold(0.0, f64::max);
        if norm <= TAIL_NORM {
            return Ok((1 << exponent, norm, power));
        }
        if !norm.is_finite() {
            break;
        }
        power = &power * &power;
    }
    Err(format!(
        "the loop off its line of equilibria does not contract within 2^{MAX_HORIZON_EXPONENT} samples"
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_line_projector_splits_off_the_eigenvalue_one_and_refuses_a_jordan_block() {
        // A line (eigenvalue 1) beside a decaying mode, in skewed coordinates.
        let a = DMatrix::from_row_slice(2, 2, &[1.0, 0.3, 0.0, 0.5]);
        let line = line_projector(&a).expect("a simple eigenvalue 1");
        assert!((&line * &line - &line).abs().max() < 1e-12, "a projector");
        assert!((&a * &line - &line).abs().max() < 1e-12, "onto the line");
        let (horizon, tail, _) = horizon(&(&a - &line)).expect("the rest contracts");
        assert!(tail <= TAIL_NORM && horizon <= 16, "{horizon} {tail}");
        let regular = DMatrix::from_row_slice(2, 2, &[0.9, 0.1, 0.0, 0.5]);
        assert_eq!(
            line_projector(&regular).expect("no line"),
            DMatrix::zeros(2, 2)
        );
        let jordan = DMatrix::from_row_slice(2, 2, &[1.0, 1.0, 0.0, 1.0]);
        assert!(line_projector(&jordan).is_err());
    }

    #[test]
    fn a_loop_that_does_not_contract_has_no_horizon() {
        let growing = DMatrix::from_row_slice(1, 1, &[1.01]);
        assert!(horizon(&growing).is_err());
    }
}
