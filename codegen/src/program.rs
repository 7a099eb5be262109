//! A firmware module before fixed-point lowering: a real-valued step function over named
//! inputs and persistent states, as a list of let-bindings of [`Expr`]s.
//!
//! Every part of the firmware (the Kalman filter, the encoder conversion, each controller,
//! the torque split) is first written as a [`Program`] from the spec and the design. The
//! fixed-point compiler ([`crate::fixed`]) then chooses a format for every value by range
//! analysis over the declared input box and the declared state ranges, bounds the error of
//! every value against this real-valued program, and emits the `no_std` module.
//!
//! The real-valued program is also the *law* the generated module is checked against
//! ([`Program::eval`]): the verify stage has its own independent float reference.

use model_spec::expr::Expr;
use model_spec::interval::Interval;

/// How a module input arrives at the firmware.
#[derive(Clone, Debug, PartialEq)]
pub enum InputKind {
    /// A real quantity the caller passes in a fixed-point format the compiler chooses from
    /// `range`; rounding it to that format is part of the module's error bound.
    Quantity,
    /// A raw integer code (an ADC reading, an encoder count): exact, no quantization error.
    /// The real value of the input is the integer itself.
    RawCode {
        /// The integer type's width in bits (16 or 32).
        bits: u32,
        /// Whether it is unsigned.
        unsigned: bool,
    },
}

/// One input of a module.
#[derive(Clone, Debug, PartialEq)]
pub struct InputSignal {
    /// The name used in the program's expressions and in the emitted `Inputs` struct.
    pub name: String,
    /// The declared range of its real value; range analysis starts from it.
    pub range: Interval,
    /// How it arrives.
    pub kind: InputKind,
    /// Its unit, for documentation (e.g. `rad/s`, `count`).
    pub unit: String,
    /// What it is, and which spec entry it came from.
    pub doc: String,
}

/// One persistent state of a module (an integrator, a filter state, a previous value).
#[derive(Clone, Debug, PartialEq)]
pub struct StateVariable {
    /// The name used in expressions (its value at the start of the step).
    pub name: String,
    /// The range it is kept in: its update is clamped to this range, so range analysis is
    /// sound by induction (this is also the anti-windup of integrators).
    pub range: Interval,
    /// Its value at reset.
    pub initial: f64,
    /// The width the firmware stores it in: 16, or 32 for filter states and integrators
    /// whose rounding would otherwise accumulate over many steps.
    pub bits: u32,
    /// Its unit.
    pub unit: String,
    /// What it is, and which spec entry it came from.
    pub doc: String,
}

/// A named constant of a program: a gain, a limit or a scale written once, referenced
/// from the expressions by its name, and carried by identity through the compiler, so that
/// the compiled module can say how it holds it ([`crate::fixed::CompiledModule::held`]).
#[derive(Clone, Debug, PartialEq)]
pub struct Constant {
    /// The name used in expressions, after the spec's symbol (`K_THETA`, `KP`, `TAU`, ...).
    pub name: String,
    /// Its value.
    pub value: f64,
    /// Its unit.
    pub unit: String,
    /// Where it comes from: the spec entry or design result, and how it is derived.
    pub origin: String,
}

/// A reference to a named constant from a value that holds it: the constant itself, or its
/// negation (constant folding keeps the name through a negation, e.g. the lower bound of
/// `sat(x, LIMIT)`).
#[derive(Clone, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct NamedRef {
    /// The constant's name.
    pub name: String,
    /// Whether the value is the constant's negation.
    pub negated: bool,
}

impl NamedRef {
    /// The negation of this reference.
    pub fn negate(&self) -> NamedRef {
        NamedRef {
            name: self.name.clone(),
            negated: !self.negated,
        }
    }
}

impl std::fmt::Display for NamedRef {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if self.negated {
            write!(f, "-{}", self.name)
        } else {
            f.write_str(&self.name)
        }
    }
}

/// A named intermediate value.
#[derive(Clone, Debug, PartialEq)]
pub struct Binding {
    /// The name, usable by later bindings, outputs and updates.
    pub name: String,
    /// Its real-valued definition over inputs, states and earlier bindings.
    pub expr: Expr,
    /// Its unit.
    pub unit: String,
    /// What it is.
    pub doc: String,
}

/// A module output.
#[derive(Clone, Debug, PartialEq)]
pub struct Output {
    /// The name of the field in the emitted `Outputs` struct.
    pub name: String,
    /// Its definition.
    pub expr: Expr,
    /// Its unit.
    pub unit: String,
    /// What it is.
    pub doc: String,
}

/// A state's new value at the end of the step (clamped to the state's range).
#[derive(Clone, Debug, PartialEq)]
pub struct StateUpdate {
    /// Which state.
    pub state: String,
    /// Its next value.
    pub expr: Expr,
}

/// A real-valued step function: `outputs, states' = step(inputs, states)`.
#[derive(Clone, Debug, PartialEq)]
pub struct Program {
    /// Module name (a Rust identifier), e.g. `pole_placement`.
    pub name: String,
    /// What the module computes, for its doc comment.
    pub doc: String,
    /// The spec entry it came from, e.g. `controllers.pole_placement`.
    pub origin: String,
    /// Named constants, usable in every expression by name (they share the namespace of
    /// inputs and states).
    pub constants: Vec<Constant>,
    /// Inputs, in struct order.
    pub inputs: Vec<InputSignal>,
    /// Persistent states, in struct order.
    pub states: Vec<StateVariable>,
    /// Intermediate values, in evaluation order.
    pub bindings: Vec<Binding>,
    /// Outputs, in struct order.
    pub outputs: Vec<Output>,
    /// State updates (at most one per state; a state without one keeps its value).
    pub updates: Vec<StateUpdate>,
    /// Input or state names to split the analysis box along, with the number of pieces:
    /// error bounds are the worst over the pieces, which keeps nonlinear terms tight.
    pub splits: Vec<(String, usize)>,
}

/// The result of evaluating a program in f64.
#[derive(Clone, Debug, PartialEq)]
pub struct Evaluation {
    /// Output values, in `outputs` order.
    pub outputs: Vec<f64>,
    /// Next state values, in `states` order (clamped to their ranges).
    pub next_states: Vec<f64>,
}

impl Program {
    /// Evaluates the real-valued law in f64: the reference the fixed-point module is
    /// checked against.
    pub fn eval(&self, inputs: &[f64], states: &[f64]) -> Result<Evaluation, String> {
        if inputs.len() != self.inputs.len() || states.len() != self.states.len() {
            return Err(format!(
                "{}: expected {} inputs and {} states, got {} and {}",
                self.name,
                self.inputs.len(),
                self.states.len(),
                inputs.len(),
                states.len()
            ));
        }
        let mut values: Vec<(&str, f64)> = self
            .constants
            .iter()
            .map(|c| (c.name.as_str(), c.value))
            .chain(
                self.inputs
                    .iter()
                    .map(|i| i.name.as_str())
                    .zip(inputs.iter().copied()),
            )
            .chain(
                self.states
                    .iter()
                    .map(|s| s.name.as_str())
                    .zip(states.iter().copied()),
            )
            .collect();
        for binding in &self.bindings {
            let value = binding
                .expr
                .eval(&|name: &str| lookup(&values, name))
                .map_err(|error| format!("{}.{}: {error}", self.name, binding.name))?;
            values.push((binding.name.as_str(), value));
        }
        let env = |name: &str| lookup(&values, name);
        let outputs = self
            .outputs
            .iter()
            .map(|output| {
                output
                    .expr
                    .eval(&env)
                    .map_err(|error| format!("{}.{}: {error}", self.name, output.name))
            })
            .collect::<Result<Vec<_>, _>>()?;
        let mut next_states = states.to_vec();
        for update in &self.updates {
            let Some(index) = self.states.iter().position(|s| s.name == update.state) else {
                return Err(format!(
                    "{}: update of unknown state {}",
                    self.name, update.state
                ));
            };
            let value = update
                .expr
                .eval(&env)
                .map_err(|error| format!("{}.{}': {error}", self.name, update.state))?;
            let range = self.states[index].range;
            next_states[index] = value.clamp(range.lo, range.hi);
        }
        Ok(Evaluation {
            outputs,
            next_states,
        })
    }
}

fn lookup(values: &[(&str, f64)], name: &str) -> Option<f64> {
    values
        .iter()
        .rev()
        .find(|(n, _)| *n == name)
        .map(|(_, v)| *v)
}
