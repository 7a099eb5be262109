//! The nonlinear plant: the spec's dynamics compiled once into a fused
//! [`FlatProgram`], integrated by RK4.
//!
//! The state and input vectors are the spec's, in its order (`theta, theta_dot, x, x_dot,
//! delta, delta_dot` and `C, Cd` on the bundled spec). The wheels act through the actuator
//! model: each wheel torque is limited to `±torque_limit`, then `C = CL + CR` and
//! `Cd = CR − CL` (the spec's definitions), each clipped to its input range.

use model_spec::Spec;
use model_spec::flat::{Arithmetic, FlatProgram, Registers, Signature};

use crate::VerifyError;

/// The torques of the two wheel motors, N·m. Positive torque drives a wheel toward +x.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct WheelTorques {
    /// Left wheel, `CL`.
    pub left: f64,
    /// Right wheel, `CR`.
    pub right: f64,
}

impl WheelTorques {
    /// Splits a total and a difference: `CL = (C − Cd)/2`, `CR = (C + Cd)/2`.
    pub fn from_total_and_difference(total: f64, difference: f64) -> WheelTorques {
        WheelTorques {
            left: (total - difference) / 2.0,
            right: (total + difference) / 2.0,
        }
    }

    /// The total `C = CL + CR`.
    pub fn total(&self) -> f64 {
        self.left + self.right
    }

    /// The difference `Cd = CR − CL`.
    pub fn difference(&self) -> f64 {
        self.right - self.left
    }

    /// Each wheel clipped to `±|limit|` (a non-finite torque becomes zero).
    pub fn limited(&self, limit: f64) -> WheelTorques {
        let limit = limit.abs();
        let clip = |torque: f64| {
            if torque.is_finite() {
                torque.max(-limit).min(limit)
            } else {
                0.0
            }
        };
        WheelTorques {
            left: clip(self.left),
            right: clip(self.right),
        }
    }
}

/// Where the robot's roles sit in the spec's state and input vectors.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Layout {
    /// Number of states.
    pub n_states: usize,
    /// Number of inputs.
    pub n_inputs: usize,
    /// `theta`.
    pub theta: usize,
    /// `theta_dot`.
    pub theta_dot: usize,
    /// `x`.
    pub x: usize,
    /// `x_dot`.
    pub x_dot: usize,
    /// `delta`, when the spec models yaw.
    pub delta: Option<usize>,
    /// `delta_dot`, when the spec models yaw.
    pub delta_dot: Option<usize>,
    /// `C`.
    pub total: usize,
    /// `Cd`, when the spec models yaw.
    pub difference: Option<usize>,
}

impl Layout {
    /// The layout of a spec (validation guarantees the balance names).
    pub fn of(spec: &Spec) -> Result<Layout, VerifyError> {
        let state = |name: &str| {
            spec.state_index(name)
                .ok_or_else(|| VerifyError::MissingRole(name.into()))
        };
        Ok(Layout {
            n_states: spec.states.len(),
            n_inputs: spec.inputs.len(),
            theta: state("theta")?,
            theta_dot: state("theta_dot")?,
            x: state("x")?,
            x_dot: state("x_dot")?,
            delta: spec.state_index("delta"),
            delta_dot: spec.state_index("delta_dot"),
            total: spec
                .input_index("C")
                .ok_or_else(|| VerifyError::MissingRole("C".into()))?,
            difference: spec.input_index("Cd"),
        })
    }
}

/// The nonlinear plant of a spec.
#[derive(Clone, Debug)]
pub struct Plant {
    layout: Layout,
    dynamics: FlatProgram,
    registers: Registers<f64>,
    /// The parameters bound per robot ([`Plant::bind_parameters`]), in binding order.
    parameter_names: Vec<String>,
    torque_limit: f64,
    input_range: Vec<[f64; 2]>,
    k: [Vec<f64>; 4],
}

impl Plant {
    /// The plant with the spec's nominal parameters.
    pub fn from_spec(spec: &Spec) -> Result<Plant, VerifyError> {
        Plant::with_parameters(spec, &|name| spec.parameter(name))
    }

    /// The plant with parameter values from `parameter` (e.g. a vertex of the uncertainty
    /// box); every parameter the dynamics use must resolve.
    pub fn with_parameters(
        spec: &Spec,
        parameter: &dyn Fn(&str) -> Option<f64>,
    ) -> Result<Plant, VerifyError> {
        Plant::compile(spec, &[], parameter)
    }

    /// The plant with `bound` as parameters that [`Plant::bind_parameters`] changes without
    /// recompiling (a Monte Carlo draw), bound to their nominal values; the others nominal.
    pub fn with_parameter_slots(spec: &Spec, bound: &[&str]) -> Result<Plant, VerifyError> {
        Plant::compile(spec, bound, &|name| spec.parameter(name))
    }

    fn compile(
        spec: &Spec,
        bound: &[&str],
        parameter: &dyn Fn(&str) -> Option<f64>,
    ) -> Result<Plant, VerifyError> {
        let layout = Layout::of(spec)?;
        let names: Vec<&str> = spec
            .states
            .iter()
            .map(|s| s.name.as_str())
            .chain(spec.inputs.iter().map(|u| u.name.as_str()))
            .collect();
        let signature = Signature::new(&names)
            .with_parameters(bound)
            .with_constants(parameter);
        let dynamics =
            FlatProgram::compile(&spec.expanded_dynamics(), &signature, Arithmetic::Fused)?;
        let nominal = bound
            .iter()
            .map(|name| {
                parameter(name).ok_or_else(|| VerifyError::MissingParameter(name.to_string()))
            })
            .collect::<Result<Vec<f64>, VerifyError>>()?;
        let registers = dynamics.registers(&nominal)?;
        let n = layout.n_states;
        Ok(Plant {
            layout,
            dynamics,
            registers,
            parameter_names: bound.iter().map(|name| name.to_string()).collect(),
            torque_limit: spec.actuators.wheel.torque_limit,
            input_range: spec.inputs.iter().map(|u| u.range).collect(),
            k: [vec![0.0; n], vec![0.0; n], vec![0.0; n], vec![0.0; n]],
        })
    }

    /// Binds the parameters of [`Plant::with_parameter_slots`] to the values `parameter`
    /// gives, without recompiling.
    pub fn bind_parameters(
        &mut self,
        parameter: &dyn Fn(&str) -> Option<f64>,
    ) -> Result<(), VerifyError> {
        let values = self
            .parameter_names
            .iter()
            .map(|name| parameter(name).ok_or_else(|| VerifyError::MissingParameter(name.clone())))
            .collect::<Result<Vec<f64>, VerifyError>>()?;
        self.dynamics.bind(&mut self.registers, &values)?;
        Ok(())
    }

    /// Where the roles sit in the state and input vectors.
    pub fn layout(&self) -> &Layout {
        &self.layout
    }

    /// The per-wheel torque limit, N·m.
    pub fn torque_limit(&self) -> f64 {
        self.torque_limit
    }

    /// The compiled dynamics, listed.
    pub fn listing(&self) -> String {
        self.dynamics.listing()
    }

    /// The number of instructions of the compiled dynamics.
    pub fn program_size(&self) -> usize {
        self.dynamics.n_instructions()
    }

    /// The input vector the actuators produce from requested wheel torques: each wheel
    /// limited, then `C`, `Cd` clipped to their input ranges; other inputs are zero.
    pub fn input_vector(&self, torques: WheelTorques) -> Vec<f64> {
        let mut input = vec![0.0; self.layout.n_inputs];
        self.fill_input(torques, &mut input);
        input
    }

    /// [`Plant::input_vector`] into a buffer of the input length (other entries zeroed).
    pub fn fill_input(&self, torques: WheelTorques, input: &mut [f64]) {
        let applied = torques.limited(self.torque_limit);
        input.iter_mut().for_each(|u| *u = 0.0);
        let clip = |index: usize, value: f64| match self.input_range.get(index) {
            Some(&[lo, hi]) => value.max(lo).min(hi),
            None => value,
        };
        if let Some(u) = input.get_mut(self.layout.total) {
            *u = clip(self.layout.total, applied.total());
        }
        if let Some(index) = self.layout.difference
            && let Some(u) = input.get_mut(index)
        {
            *u = clip(index, applied.difference());
        }
    }

    fn check(&self, state: &[f64], input: &[f64]) -> Result<(), VerifyError> {
        if state.len() != self.layout.n_states || input.len() != self.layout.n_inputs {
            return Err(VerifyError::Dimension {
                expected_states: self.layout.n_states,
                expected_inputs: self.layout.n_inputs,
            });
        }
        Ok(())
    }

    /// The state derivative `f(x, u)` into `out`.
    pub fn derivative(
        &mut self,
        state: &[f64],
        input: &[f64],
        out: &mut [f64],
    ) -> Result<(), VerifyError> {
        self.check(state, input)?;
        let n = self.layout.n_states;
        let variables = self.registers.variables_mut();
        variables[..n].copy_from_slice(state);
        variables[n..].copy_from_slice(input);
        self.dynamics.run(&mut self.registers, out)?;
        Ok(())
    }

    /// One classical Runge–Kutta step of length `h` with the input held.
    pub fn rk4_step(
        &mut self,
        state: &mut [f64],
        input: &[f64],
        h: f64,
    ) -> Result<(), VerifyError> {
        self.check(state, input)?;
        let n = self.layout.n_states;
        let program = &self.dynamics;
        let registers = &mut self.registers;
        let [k1, k2, k3, k4] = &mut self.k;
        let variables = registers.variables_mut();
        variables[n..].copy_from_slice(input);
        variables[..n].copy_from_slice(state);
        program.run(registers, k1)?;
        for ((v, x), d) in registers
            .variables_mut()
            .iter_mut()
            .zip(state.iter())
            .zip(k1.iter())
        {
            *v = x + 0.5 * h * d;
        }
        program.run(registers, k2)?;
        for ((v, x), d) in registers
            .variables_mut()
            .iter_mut()
            .zip(state.iter())
            .zip(k2.iter())
        {
            *v = x + 0.5 * h * d;
        }
        program.run(registers, k3)?;
        for ((v, x), d) in registers
            .variables_mut()
            .iter_mut()
            .zip(state.iter())
            .zip(k3.iter())
        {
            *v = x + h * d;
        }
        program.run(registers, k4)?;
        for (((x, a), (b, c)), d) in state
            .iter_mut()
            .zip(k1.iter())
            .zip(k2.iter().zip(k3.iter()))
            .zip(k4.iter())
        {
            *x += h / 6.0 * (a + 2.0 * b + 2.0 * c + d);
        }
        Ok(())
    }

    /// Integrates over `duration` in `steps` RK4 steps with the input held (a ZOH interval).
    pub fn integrate(
        &mut self,
        state: &mut [f64],
        input: &[f64],
        duration: f64,
        steps: usize,
    ) -> Result<(), VerifyError> {
        let steps = steps.max(1);
        let h = duration / steps as f64;
        for _ in 0..steps {
            self.rk4_step(state, input, h)?;
        }
        Ok(())
    }
}
