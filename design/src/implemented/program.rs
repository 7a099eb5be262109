//! The firmware's sample step as data: a list of named signals, each a smooth expression
//! of the loop state and earlier signals with an optional clamp, then the plant under a
//! zero-order hold.
//!
//! One description serves every use:
//! - [`LoopProgram::step`] runs it in `f64` (the nonlinear one-sample map: the plant by
//!   RK4, every clamp applied), which the cross-check against verify's float reference
//!   iterates;
//! - [`LoopProgram::linearize`] differentiates it at upright symbolically (each signal's
//!   partial derivatives with [`Expr::derivative`], chained), with the plant by the exact
//!   ZOH of its Jacobian, into a [`LinearStep`]: the saturation clamps as explicit channels
//!   and every other clamp as a linear signal that must stay inside its limits;
//! - the region certificate bounds the nonlinear signals over boxes with the same
//!   expressions.
//!
//! Clamps are kept out of the expressions (they are not differentiable): a [`Clamp`]
//! either is one of the saturations the region certificate models ([`ClampKind::Saturation`],
//! the torque limits and the position clamp), or must be idle where the loop is
//! certified ([`ClampKind::Idle`]: ADC ranges, declared state ranges, anti-windup, the
//! a_z floor, the boundary layer of sliding mode).

use std::collections::HashMap;

use model_spec::expr::Expr;
use nalgebra::DMatrix;

use super::compiled::Compiled;
use crate::rigorous::interval_matrix::{
    IntervalMatrix, add_exact_aware, is_exact_zero, mul_exact_aware,
};
use model_spec::interval::Interval;

/// A loop opened at one signal: A_cl = A_ol + B_ol·K, each enclosed.
#[derive(Clone, Debug)]
pub struct OpenLoopEnclosure {
    /// A_ol (n × n): the step with the opened signal held at 0.
    pub a: IntervalMatrix,
    /// B_ol (n × 1): the step's response to the opened signal.
    pub b: IntervalMatrix,
    /// K (1 × n): the opened signal's partial derivatives in the loop states.
    pub gain: IntervalMatrix,
}

/// What a clamp does in the certified region.
#[derive(Clone, Debug, PartialEq)]
pub enum ClampKind {
    /// A saturation the region certificate models (Hu–Lin): the torque limits and the
    /// position clamp. The name is the channel's, e.g. `pitch torque limit`.
    Saturation(String),
    /// A clamp that must be idle where the loop is certified (its reason, e.g.
    /// `gyro ADC range`).
    Idle(String),
}

/// `clamp(value, lo, hi)` on a signal (`lo` may be −∞, `hi` +∞ for one-sided limits).
#[derive(Clone, Debug, PartialEq)]
pub struct Clamp {
    /// Lower limit.
    pub lo: f64,
    /// Upper limit.
    pub hi: f64,
    /// Its role.
    pub kind: ClampKind,
}

/// One signal of the sample step.
#[derive(Clone, Debug)]
pub struct Signal {
    /// Its name (`@`-prefixed, so it cannot clash with a spec name).
    pub name: String,
    /// Its value before the clamp: a smooth expression of loop states and earlier signals,
    /// parameters already substituted.
    pub expr: Expr,
    /// The clamp applied to it, if any.
    pub clamp: Option<Clamp>,
    /// What it is, for reports.
    pub doc: String,
}

/// How a loop state gets its next value.
#[derive(Clone, Debug, PartialEq)]
pub enum Update {
    /// A plant state: integrated over the sample under the held inputs.
    Plant,
    /// A controller memory: the value of this signal.
    Signal(String),
}

/// One component of the loop state.
#[derive(Clone, Debug)]
pub struct LoopState {
    /// Its name: the spec's state name for plant states, `@`-prefixed for the
    /// controller's memory.
    pub name: String,
    /// Its update.
    pub update: Update,
    /// The loop state this memory is a near-copy of (θ̂ of θ, the previous position of x,
    /// the held torque of the commanded one), if any: the certificates work in the
    /// difference coordinates `copy − original`, which keep their LMIs well conditioned.
    pub tracks: Option<String>,
    /// What it is.
    pub doc: String,
}

/// The plant under the zero-order hold: the spec's dynamics with the plant's parameters.
#[derive(Clone, Debug)]
pub struct SampledPlant {
    /// Each state's time derivative, definitions inlined and parameters substituted.
    pub dynamics: Vec<Expr>,
    /// State names, in order (they are the first loop states).
    pub state_names: Vec<String>,
    /// Input names, in order.
    pub input_names: Vec<String>,
    /// The ZOH discretization at upright: x⁺ = Ad·x + Bd·u.
    pub ad: DMatrix<f64>,
    /// Its input matrix.
    pub bd: DMatrix<f64>,
    /// Interval enclosures of the exact ZOH `(Ad, Bd)` (the spec's Jacobian in interval
    /// arithmetic, the exponential with a rigorous remainder), or why there are none.
    pub enclosure: Result<(IntervalMatrix, IntervalMatrix), String>,
    /// The sample time, s.
    pub ts: f64,
    /// The dynamics compiled, over the states then the inputs.
    tape: Compiled,
}

impl SampledPlant {
    /// The sampled plant; fails when the dynamics cannot be compiled.
    pub fn new(
        dynamics: Vec<Expr>,
        state_names: Vec<String>,
        input_names: Vec<String>,
        (ad, bd): (DMatrix<f64>, DMatrix<f64>),
        enclosure: Result<(IntervalMatrix, IntervalMatrix), String>,
        ts: f64,
    ) -> Result<SampledPlant, String> {
        let variables: Vec<&str> = state_names
            .iter()
            .chain(&input_names)
            .map(String::as_str)
            .collect();
        let outputs: Vec<&Expr> = dynamics.iter().collect();
        let tape = Compiled::compile(&outputs, &variables)?;
        Ok(SampledPlant {
            dynamics,
            state_names,
            input_names,
            ad,
            bd,
            enclosure,
            ts,
            tape,
        })
    }

    /// dx/dt at a state and input (`None` where the dynamics cannot be evaluated).
    pub fn derivative(&self, state: &[f64], input: &[f64]) -> Option<Vec<f64>> {
        let variables: Vec<f64> = state.iter().chain(input).copied().collect();
        self.tape.eval_f64(&variables)
    }

    /// The state one sample later under the held input, by `substeps` RK4 steps.
    pub fn flow(&self, state: &[f64], input: &[f64], substeps: usize) -> Option<Vec<f64>> {
        let substeps = substeps.max(1);
        let h = self.ts / substeps as f64;
        let mut x = state.to_vec();
        let shifted = |x: &[f64], k: &[f64], a: f64| -> Vec<f64> {
            x.iter().zip(k).map(|(x, k)| x + a * k).collect()
        };
        for _ in 0..substeps {
            let k1 = self.derivative(&x, input)?;
            let k2 = self.derivative(&shifted(&x, &k1, h / 2.0), input)?;
            let k3 = self.derivative(&shifted(&x, &k2, h / 2.0), input)?;
            let k4 = self.derivative(&shifted(&x, &k3, h), input)?;
            for (i, value) in x.iter_mut().enumerate() {
                *value += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
            }
        }
        x.iter().all(|v| v.is_finite()).then_some(x)
    }
}

/// The whole sample step.
#[derive(Clone, Debug)]
pub struct LoopProgram {
    /// The loop state ξ: the plant's states first (in the spec's order), then the
    /// controller's memory.
    pub states: Vec<LoopState>,
    /// The signals, in the order they are computed.
    pub signals: Vec<Signal>,
    /// The plant.
    pub plant: SampledPlant,
    /// For each plant input, the signal applied over the next sample (`None`: 0).
    pub plant_inputs: Vec<Option<String>>,
}

/// A saturation channel of the linearized step: `w = clamp(v, lo, hi)` with `v` linear in
/// the loop state and the earlier channels' outputs.
#[derive(Clone, Debug)]
pub struct Channel {
    /// The signal it clamps.
    pub signal: String,
    /// Its role, e.g. `pitch torque limit`.
    pub name: String,
    /// The clamp's limits.
    pub lo: f64,
    /// The clamp's upper limit.
    pub hi: f64,
    /// `v` as a row over `[ξ; w]` (only earlier channels' entries are nonzero).
    pub input: DMatrix<f64>,
}

impl Channel {
    /// How far its input may move from upright (zero there) before the clamp acts.
    pub fn room(&self) -> f64 {
        self.hi.min(-self.lo)
    }
}

/// A clamp that must stay idle, linearized: `lo ≤ row·[ξ; w] + value_at_upright ≤ hi`.
#[derive(Clone, Debug)]
pub struct IdleLimit {
    /// The clamped signal.
    pub signal: String,
    /// Why it is clamped.
    pub reason: String,
    /// The signal's linearization, a row over `[ξ; w]`.
    pub row: DMatrix<f64>,
    /// Its value at upright.
    pub value_at_upright: f64,
    /// The limits.
    pub lo: f64,
    /// The upper limit.
    pub hi: f64,
}

impl IdleLimit {
    /// How far the signal may move from its value at upright before the clamp acts.
    pub fn room(&self) -> f64 {
        (self.hi - self.value_at_upright).min(self.value_at_upright - self.lo)
    }
}

/// A row of `width` zeros with a one at `index`: a state's coordinate as a row.
pub fn unit_row(width: usize, index: usize) -> DMatrix<f64> {
    let mut row = DMatrix::zeros(1, width);
    row[(0, index)] = 1.0;
    row
}

/// The sample step linearized at upright, with its saturations explicit:
/// `ξ⁺ = next·[ξ; w; e]`, `w_i = clamp(channels[i].input·[ξ; w; e], lo_i, hi_i)`.
///
/// `e` are optional additive errors ([`LoopProgram::linearize_with_errors`]): one per
/// named signal (its value minus its linearization; a memory's name puts the error on
/// that memory's next value alone) and, when asked, one per plant state (the ZOH flow
/// minus `Ad·x + Bd·u`). With them the linear rows describe the nonlinear
/// step exactly; without them (`e` empty) they are its linearization.
#[derive(Clone, Debug)]
pub struct LinearStep {
    /// The loop state's dimension.
    pub n: usize,
    /// The saturation channels, in evaluation order.
    pub channels: Vec<Channel>,
    /// The error variables, in order: the signals', then the plant states'.
    pub errors: Vec<String>,
    /// The next loop state as rows over `[ξ; w; e]`.
    pub next: DMatrix<f64>,
    /// Every other clamp, as a linear signal that must stay within its limits.
    pub idle: Vec<IdleLimit>,
    /// Every signal's linearization over `[ξ; w; e]` (clamps as identity, saturation
    /// channels as their `w`), in the program's order.
    pub signal_rows: Vec<(String, DMatrix<f64>)>,
    /// Each plant input's row over `[ξ; w; e]` (the torques applied over the sample).
    pub input_rows: Vec<DMatrix<f64>>,
}

impl LinearStep {
    /// The closed loop with no clamp active: every channel passes its input, so
    /// `ξ⁺ = A_cl·ξ`.
    pub fn closed_loop(&self) -> DMatrix<f64> {
        let n = self.n;
        // Each channel's output as a row over ξ alone, substituting the earlier ones.
        let mut outputs: Vec<DMatrix<f64>> = Vec::with_capacity(self.channels.len());
        for channel in &self.channels {
            outputs.push(self.eliminate(&channel.input, &outputs));
        }
        let mut closed = DMatrix::zeros(n, n);
        for i in 0..n {
            let row = self.eliminate(&self.next.rows(i, 1).into_owned(), &outputs);
            closed.row_mut(i).copy_from(&row);
        }
        closed
    }

    /// A row over `[ξ; w; e]` as a row over `[ξ; e]` with every channel passing its input.
    pub fn without_saturation(&self, row: &DMatrix<f64>) -> DMatrix<f64> {
        let (n, k, m) = (self.n, self.channels.len(), self.errors.len());
        let mut outputs: Vec<DMatrix<f64>> = Vec::with_capacity(k);
        let split = |row: &DMatrix<f64>, outputs: &[DMatrix<f64>]| {
            let mut reduced = DMatrix::zeros(1, n + m);
            reduced.columns_mut(0, n).copy_from(&row.columns(0, n));
            reduced.columns_mut(n, m).copy_from(&row.columns(n + k, m));
            for (index, output) in outputs.iter().enumerate() {
                let weight = row[(0, n + index)];
                if weight != 0.0 {
                    reduced += output * weight;
                }
            }
            reduced
        };
        for channel in &self.channels {
            let output = split(&channel.input, &outputs);
            outputs.push(output);
        }
        split(row, &outputs)
    }

    /// The next state over `[ξ; e]` with every channel passing its input, `[A E]`.
    pub fn next_without_saturation(&self) -> DMatrix<f64> {
        let mut next = DMatrix::zeros(self.n, self.n + self.errors.len());
        for i in 0..self.n {
            next.row_mut(i)
                .copy_from(&self.without_saturation(&self.next.rows(i, 1).into_owned()));
        }
        next
    }

    /// A row over `[ξ; w; e]` as a row over ξ, with the channel outputs given over ξ.
    fn eliminate(&self, row: &DMatrix<f64>, outputs: &[DMatrix<f64>]) -> DMatrix<f64> {
        let mut reduced = row.columns(0, self.n).into_owned();
        for (index, output) in outputs.iter().enumerate() {
            let weight = row[(0, self.n + index)];
            if weight != 0.0 {
                reduced += output * weight;
            }
        }
        reduced
    }

    /// A signal's row over `[ξ; w]`, by name.
    pub fn signal_row(&self, name: &str) -> Option<&DMatrix<f64>> {
        self.signal_rows
            .iter()
            .find(|(signal, _)| signal == name)
            .map(|(_, row)| row)
    }
}

/// Why a sample step could not be run or linearized.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum ProgramError {
    /// A signal or update names something that is neither a loop state nor an earlier
    /// signal.
    #[error("signal `{signal}` uses `{name}`, which is neither a loop state nor an earlier signal")]
    UnknownName {
        /// The signal.
        signal: String,
        /// The name.
        name: String,
    },
    /// A signal could not be evaluated.
    #[error("signal `{signal}` cannot be evaluated: {reason}")]
    Evaluation {
        /// The signal.
        signal: String,
        /// Why.
        reason: String,
    },
    /// A signal's derivative could not be formed.
    #[error("signal `{signal}` cannot be differentiated in `{name}`: {reason}")]
    Derivative {
        /// The signal.
        signal: String,
        /// The variable.
        name: String,
        /// Why.
        reason: String,
    },
    /// A clamp is active at upright, so the step cannot be linearized there.
    #[error("the clamp on `{signal}` ({reason}) is active at upright (value {value})")]
    ActiveAtUpright {
        /// The signal.
        signal: String,
        /// The clamp's role.
        reason: String,
        /// The signal's value at upright.
        value: f64,
    },
    /// The plant could not be integrated.
    #[error("the plant cannot be integrated from this state")]
    Plant,
}

impl LoopProgram {
    /// The loop state's dimension.
    pub fn n(&self) -> usize {
        self.states.len()
    }

    /// The loop state names, in order.
    pub fn state_names(&self) -> Vec<String> {
        self.states.iter().map(|s| s.name.clone()).collect()
    }

    /// The index of a loop state by name.
    pub fn state_index(&self, name: &str) -> Option<usize> {
        self.states.iter().position(|s| s.name == name)
    }

    /// The names of the difference coordinates: `(copy - original)` for a tracking memory.
    pub fn coordinate_names(&self) -> Vec<String> {
        self.states
            .iter()
            .map(|state| match &state.tracks {
                Some(original) => format!("({} - {original})", state.name),
                None => state.name.clone(),
            })
            .collect()
    }

    /// The difference coordinates `S`: `(S·ξ)_i = ξ_i − ξ_j` for a memory i that tracks
    /// state j, `ξ_i` otherwise (unit lower or upper triangular, so invertible).
    pub fn difference_coordinates(&self) -> DMatrix<f64> {
        let n = self.n();
        let mut s = DMatrix::identity(n, n);
        for (i, state) in self.states.iter().enumerate() {
            if let Some(j) = state.tracks.as_deref().and_then(|t| self.state_index(t)) {
                s[(i, j)] -= 1.0;
            }
        }
        s
    }

    /// Every signal's value (after its clamp) at the loop state `xi`.
    pub fn signal_values(&self, xi: &[f64]) -> Result<Vec<f64>, ProgramError> {
        let mut values: HashMap<&str, f64> = self
            .states
            .iter()
            .zip(xi)
            .map(|(state, value)| (state.name.as_str(), *value))
            .collect();
        let mut out = Vec::with_capacity(self.signals.len());
        for signal in &self.signals {
            let value = signal
                .expr
                .eval(&|name: &str| values.get(name).copied())
                .map_err(|error| ProgramError::Evaluation {
                    signal: signal.name.clone(),
                    reason: error.to_string(),
                })?;
            let value = match &signal.clamp {
                Some(clamp) => value.max(clamp.lo).min(clamp.hi),
                None => value,
            };
            values.insert(signal.name.as_str(), value);
            out.push(value);
        }
        Ok(out)
    }

    /// One sample of the nonlinear loop: the firmware's step in real arithmetic (every
    /// clamp applied), then the plant over `Ts` by `substeps` RK4 steps.
    pub fn step(&self, xi: &[f64], substeps: usize) -> Result<Vec<f64>, ProgramError> {
        let values = self.signal_values(xi)?;
        let signal = |name: &str| -> Option<f64> {
            self.signals
                .iter()
                .position(|s| s.name == name)
                .map(|i| values[i])
        };
        let n_plant = self.plant.state_names.len();
        let input: Vec<f64> = self
            .plant_inputs
            .iter()
            .map(|source| source.as_deref().and_then(signal).unwrap_or(0.0))
            .collect();
        let plant_next = self
            .plant
            .flow(&xi[..n_plant], &input, substeps)
            .ok_or(ProgramError::Plant)?;
        self.states
            .iter()
            .enumerate()
            .map(|(index, state)| match &state.update {
                Update::Plant => Ok(plant_next[index]),
                Update::Signal(name) => signal(name).ok_or_else(|| ProgramError::UnknownName {
                    signal: state.name.clone(),
                    name: name.clone(),
                }),
            })
            .collect()
    }

    /// A sound enclosure of the linear closed loop with every clamp idle, in the difference
    /// coordinates (of `S·A_cl·S⁻¹`, with A_cl the exact [`LinearStep::closed_loop`] and S
    /// [`Self::difference_coordinates`]): each signal's partial derivatives at upright in
    /// outward-rounded interval arithmetic, chained with exact-aware interval products (so
    /// that an entry that is structurally zero stays exactly zero), and the plant by the
    /// enclosure of its exact ZOH. Fails when the plant has no enclosure, a derivative cannot
    /// be enclosed, or a clamp is not provably idle at upright.
    pub fn closed_loop_enclosure(&self) -> Result<IntervalMatrix, String> {
        self.loop_enclosure(None).map(|(closed, _)| closed)
    }

    /// The loop opened at the signal `cut`, in the difference coordinates: sound enclosures
    /// of A_ol, B_ol (one column) and K with S·A_cl·S⁻¹ = A_ol + B_ol·K exactly, where K is `cut`'s row (its partial derivatives
    /// in the loop states) and B_ol how the rest of the step reads `cut`. A structure the
    /// closed loop's entries hide stays visible here: a state that only `cut` reads has an
    /// exactly-zero column in A_ol − I (for a conserved-quantity reduction).
    pub fn open_loop_enclosure(&self, cut: &str) -> Result<OpenLoopEnclosure, String> {
        let n = self.n();
        let (opened, gain) = self.loop_enclosure(Some(cut))?;
        let gain = gain.ok_or_else(|| format!("the step has no signal `{cut}` to open"))?;
        let all: Vec<usize> = (0..n).collect();
        Ok(OpenLoopEnclosure {
            a: opened.select(&all, &all),
            b: opened.select(&all, &[n]),
            gain: IntervalMatrix::from_fn(1, n, |_, j| gain[j]),
        })
    }

    /// The enclosure of the loop, n × n, or opened at `cut`: n × (n + 1), the last column
    /// the input that replaces `cut`, and `cut`'s own row.
    fn loop_enclosure(
        &self,
        cut: Option<&str>,
    ) -> Result<(IntervalMatrix, Option<Vec<Interval>>), String> {
        let (ad, bd) = self.plant.enclosure.as_ref().map_err(Clone::clone)?;
        let n = self.n();
        let width = n + usize::from(cut.is_some());
        let mut cut_row = None;
        let zero = Interval::point(0.0);
        // Every row is written in the difference coordinates y = S·ξ from the start: each
        // state is seeded with its row of S⁻¹ (ξ_i = y_i + y_j for a memory i tracking j),
        // so that a copy and its original cancel exactly in `x_now − x_prev` before any
        // outward-rounded slope multiplies them.
        let s = self.difference_coordinates();
        let s_inverse = s
            .clone()
            .try_inverse()
            .ok_or("the difference coordinates are singular")?;
        if &s * &s_inverse != DMatrix::<f64>::identity(n, n)
            || s_inverse.iter().any(|v| v.fract() != 0.0)
        {
            return Err("the difference coordinates are not exact in f64".into());
        }
        let mut rows: HashMap<&str, Vec<Interval>> = HashMap::new();
        let mut values: HashMap<&str, Interval> = HashMap::new();
        for (index, state) in self.states.iter().enumerate() {
            let mut row = vec![zero; width];
            for (j, entry) in row.iter_mut().enumerate().take(n) {
                *entry = Interval::point(s_inverse[(index, j)]);
            }
            rows.insert(state.name.as_str(), row);
            values.insert(state.name.as_str(), zero);
        }
        let accumulate = |row: &mut [Interval], source: &[Interval], weight: Interval| {
            for (entry, s) in row.iter_mut().zip(source) {
                *entry = add_exact_aware(*entry, mul_exact_aware(*s, weight));
            }
        };
        for signal in &self.signals {
            let env = |name: &str| values.get(name).copied();
            let value = signal
                .expr
                .eval_interval(&env)
                .map_err(|e| format!("signal `{}` at upright: {e}", signal.name))?;
            if let Some(clamp) = &signal.clamp
                && !(clamp.lo < value.lo && value.hi < clamp.hi)
            {
                return Err(format!(
                    "the clamp on `{}` is not provably idle at upright",
                    signal.name
                ));
            }
            let mut row = vec![zero; width];
            for name in signal.expr.free_variables() {
                let source = rows
                    .get(name.as_str())
                    .ok_or_else(|| format!("signal `{}` uses the unknown `{name}`", signal.name))?;
                let slope = signal
                    .expr
                    .derivative(&name)
                    .map_err(|e| format!("signal `{}`: d/d{name}: {e}", signal.name))?
                    .eval_interval(&env)
                    .map_err(|e| format!("signal `{}`: d/d{name} at upright: {e}", signal.name))?;
                if !slope.is_finite() {
                    return Err(format!("signal `{}`: d/d{name} is unbounded", signal.name));
                }
                if !is_exact_zero(slope) {
                    accumulate(&mut row, source, slope);
                }
            }
            if cut == Some(signal.name.as_str()) {
                // The rest of the step reads the input in its place.
                let mut input = vec![zero; width];
                input[n] = Interval::point(1.0);
                cut_row = Some(std::mem::replace(&mut row, input)[..n].to_vec());
            }
            rows.insert(signal.name.as_str(), row);
            values.insert(signal.name.as_str(), value);
        }
        let mut input_rows = Vec::with_capacity(self.plant_inputs.len());
        for source in &self.plant_inputs {
            input_rows.push(match source {
                Some(name) => rows
                    .get(name.as_str())
                    .cloned()
                    .ok_or_else(|| format!("the plant input `{name}` is no signal"))?,
                None => vec![zero; width],
            });
        }
        let n_plant = self.plant.state_names.len();
        let mut next_rows: Vec<Vec<Interval>> = Vec::with_capacity(n);
        for (index, state) in self.states.iter().enumerate() {
            let row = match &state.update {
                Update::Plant => {
                    let mut row = vec![zero; width];
                    for (j, entry) in row.iter_mut().enumerate().take(n_plant) {
                        *entry = ad.get(index, j);
                    }
                    for (j, input_row) in input_rows.iter().enumerate() {
                        accumulate(&mut row, input_row, bd.get(index, j));
                    }
                    row
                }
                Update::Signal(name) => rows
                    .get(name.as_str())
                    .cloned()
                    .ok_or_else(|| format!("the update of `{}` is no signal", state.name))?,
            };
            next_rows.push(row);
        }
        // y⁺ = S·ξ⁺: S's entries are 0 and ±1.
        let mut closed = IntervalMatrix::zeros(n, width);
        for i in 0..n {
            let mut row = vec![zero; width];
            for (k, next) in next_rows.iter().enumerate() {
                if s[(i, k)] != 0.0 {
                    accumulate(&mut row, next, Interval::point(s[(i, k)]));
                }
            }
            for (j, entry) in row.into_iter().enumerate() {
                closed.set(i, j, entry);
            }
        }
        Ok((closed, cut_row))
    }

    /// The step linearized at upright (ξ = 0), symbolically.
    pub fn linearize(&self) -> Result<LinearStep, ProgramError> {
        self.linearize_with_errors(&[], false)
    }

    /// The step linearized at upright with an additive error variable on each of
    /// `error_signals` (a signal's before its clamp, a memory's on its next value) and,
    /// with `flow_errors`, on each plant state's next value.
    pub fn linearize_with_errors(
        &self,
        error_signals: &[&str],
        flow_errors: bool,
    ) -> Result<LinearStep, ProgramError> {
        let n = self.n();
        let upright = self.signal_values(&vec![0.0; n])?;
        let channel_count = self
            .signals
            .iter()
            .filter(|s| {
                matches!(
                    s.clamp,
                    Some(Clamp {
                        kind: ClampKind::Saturation(_),
                        ..
                    })
                )
            })
            .count();
        let n_plant = self.plant.state_names.len();
        let mut errors: Vec<String> = error_signals.iter().map(|s| s.to_string()).collect();
        if flow_errors {
            errors.extend(self.plant.state_names.iter().map(|s| format!("flow.{s}")));
        }
        let width = n + channel_count + errors.len();
        let error_column = |name: &str| {
            errors
                .iter()
                .position(|e| e == name)
                .map(|i| n + channel_count + i)
        };
        let mut rows: HashMap<String, DMatrix<f64>> = HashMap::new();
        let mut values: HashMap<String, f64> = HashMap::new();
        for (index, state) in self.states.iter().enumerate() {
            let mut row = DMatrix::zeros(1, width);
            row[(0, index)] = 1.0;
            rows.insert(state.name.clone(), row);
            values.insert(state.name.clone(), 0.0);
        }
        let mut channels = Vec::new();
        let mut idle = Vec::new();
        let mut signal_rows = Vec::new();
        for (signal, value) in self.signals.iter().zip(&upright) {
            let mut row = DMatrix::zeros(1, width);
            for name in signal.expr.free_variables() {
                let Some(source) = rows.get(&name) else {
                    return Err(ProgramError::UnknownName {
                        signal: signal.name.clone(),
                        name,
                    });
                };
                let derivative =
                    signal
                        .expr
                        .derivative(&name)
                        .map_err(|error| ProgramError::Derivative {
                            signal: signal.name.clone(),
                            name: name.clone(),
                            reason: error.to_string(),
                        })?;
                let slope =
                    derivative
                        .eval(&|v: &str| values.get(v).copied())
                        .map_err(|error| ProgramError::Evaluation {
                            signal: signal.name.clone(),
                            reason: error.to_string(),
                        })?;
                if slope != 0.0 {
                    row += source * slope;
                }
            }
            if let Some(column) = error_column(&signal.name) {
                row[(0, column)] += 1.0;
            }
            if let Some(clamp) = &signal.clamp {
                let reason = match &clamp.kind {
                    ClampKind::Saturation(name) | ClampKind::Idle(name) => name.clone(),
                };
                if !(clamp.lo < *value && *value < clamp.hi) {
                    return Err(ProgramError::ActiveAtUpright {
                        signal: signal.name.clone(),
                        reason,
                        value: *value,
                    });
                }
                match &clamp.kind {
                    ClampKind::Saturation(name) => {
                        let output = n + channels.len();
                        channels.push(Channel {
                            signal: signal.name.clone(),
                            name: name.clone(),
                            lo: clamp.lo,
                            hi: clamp.hi,
                            input: row,
                        });
                        row = DMatrix::zeros(1, width);
                        row[(0, output)] = 1.0;
                    }
                    ClampKind::Idle(reason) => idle.push(IdleLimit {
                        signal: signal.name.clone(),
                        reason: reason.clone(),
                        row: row.clone(),
                        value_at_upright: *value,
                        lo: clamp.lo,
                        hi: clamp.hi,
                    }),
                }
            }
            signal_rows.push((signal.name.clone(), row.clone()));
            rows.insert(signal.name.clone(), row);
            values.insert(signal.name.clone(), *value);
        }
        let mut input_rows = Vec::with_capacity(self.plant_inputs.len());
        for source in &self.plant_inputs {
            input_rows.push(match source {
                Some(name) => rows
                    .get(name)
                    .cloned()
                    .ok_or_else(|| ProgramError::UnknownName {
                        signal: "plant input".into(),
                        name: name.clone(),
                    })?,
                None => DMatrix::zeros(1, width),
            });
        }
        let mut next = DMatrix::zeros(n, width);
        for (index, state) in self.states.iter().enumerate() {
            let row = match &state.update {
                Update::Plant => {
                    let mut row = DMatrix::zeros(1, width);
                    for j in 0..n_plant {
                        row[(0, j)] += self.plant.ad[(index, j)];
                    }
                    for (j, input_row) in input_rows.iter().enumerate() {
                        row += input_row * self.plant.bd[(index, j)];
                    }
                    if let Some(column) = error_column(&format!("flow.{}", state.name)) {
                        row[(0, column)] += 1.0;
                    }
                    row
                }
                Update::Signal(name) => {
                    let mut row =
                        rows.get(name)
                            .cloned()
                            .ok_or_else(|| ProgramError::UnknownName {
                                signal: state.name.clone(),
                                name: name.clone(),
                            })?;
                    // An error named after a memory enters its next value only (the
                    // firmware's rounding of a held state, not of the signal it holds).
                    if let Some(column) = error_column(&state.name) {
                        row[(0, column)] += 1.0;
                    }
                    row
                }
            };
            next.row_mut(index).copy_from(&row);
        }
        Ok(LinearStep {
            n,
            channels,
            errors,
            next,
            idle,
            signal_rows,
            input_rows,
        })
    }
}
