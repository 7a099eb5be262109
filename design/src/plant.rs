//! The linear plant a design works on: the spec's upright linearization, the subsystem a
//! controller acts on, and their zero-order-hold discretization.

use model_spec::Spec;
use model_spec::spec::Subsystem;
use nalgebra::DMatrix;

use crate::DesignError;
use crate::linalg::zoh;

/// A continuous linear model dx/dt = A·x + B·u with named states and inputs.
#[derive(Clone, Debug)]
pub struct LinearPlant {
    /// State matrix.
    pub a: DMatrix<f64>,
    /// Input matrix.
    pub b: DMatrix<f64>,
    /// State names, in row order.
    pub state_names: Vec<String>,
    /// Input names, in column order.
    pub input_names: Vec<String>,
}

/// A discrete linear model x⁺ = Ad·x + Bd·u, sampled with a zero-order hold.
#[derive(Clone, Debug)]
pub struct DiscretePlant {
    /// State matrix.
    pub ad: DMatrix<f64>,
    /// Input matrix.
    pub bd: DMatrix<f64>,
    /// The sample time, s.
    pub ts: f64,
}

/// Row-major rows of a matrix, the JSON layout of every report.
pub fn rows(matrix: &DMatrix<f64>) -> Vec<Vec<f64>> {
    matrix
        .row_iter()
        .map(|row| row.iter().copied().collect())
        .collect()
}

/// A matrix from row-major rows (all rows must have `cols` entries).
pub fn from_rows(rows: &[Vec<f64>], cols: usize) -> DMatrix<f64> {
    DMatrix::from_fn(rows.len(), cols, |i, j| {
        rows.get(i)
            .and_then(|row| row.get(j))
            .copied()
            .unwrap_or(0.0)
    })
}

impl LinearPlant {
    /// The whole spec linearized at the upright equilibrium, nominal parameters.
    pub fn upright(spec: &Spec) -> Result<LinearPlant, DesignError> {
        Self::upright_with(spec, &|name| spec.parameter(name))
    }

    /// The whole spec linearized at upright with the given parameter values.
    pub fn upright_with(
        spec: &Spec,
        parameter: &dyn Fn(&str) -> Option<f64>,
    ) -> Result<LinearPlant, DesignError> {
        let zero_state = vec![0.0; spec.states.len()];
        let zero_input = vec![0.0; spec.inputs.len()];
        let linearization = spec
            .linearize_with(&zero_state, &zero_input, parameter)
            .map_err(DesignError::Linearization)?;
        Ok(LinearPlant {
            a: from_rows(&linearization.a, spec.states.len()),
            b: from_rows(&linearization.b, spec.inputs.len()),
            state_names: spec.states.iter().map(|s| s.name.clone()).collect(),
            input_names: spec.inputs.iter().map(|u| u.name.clone()).collect(),
        })
    }

    /// The block of states and the one input a controller acts on, in its order.
    pub fn subsystem(&self, subsystem: &Subsystem) -> LinearPlant {
        let n = subsystem.state_indices.len();
        let a = DMatrix::from_fn(n, n, |i, j| {
            self.a[(subsystem.state_indices[i], subsystem.state_indices[j])]
        });
        let b = DMatrix::from_fn(n, 1, |i, _| {
            self.b[(subsystem.state_indices[i], subsystem.input_index)]
        });
        LinearPlant {
            a,
            b,
            state_names: subsystem.states.clone(),
            input_names: vec![subsystem.input.clone()],
        }
    }

    /// The zero-order-hold discretization at sample time `ts`.
    pub fn discretize(&self, ts: f64) -> Result<DiscretePlant, DesignError> {
        let (ad, bd) = zoh(&self.a, &self.b, ts).map_err(DesignError::Linalg)?;
        Ok(DiscretePlant { ad, bd, ts })
    }
}
