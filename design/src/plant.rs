//! The linear plant a design works on: the spec's upright linearization, the subsystem a
//! controller acts on, and their zero-order-hold discretization, each in f64 and as a
//! rigorous interval enclosure (the symbolic Jacobian evaluated in outward-rounded interval
//! arithmetic, the zero-order hold by [`zoh_enclosure`]).

use model_spec::Spec;
use model_spec::interval::Interval;
use model_spec::spec::Subsystem;
use nalgebra::DMatrix;

use crate::DesignError;
use crate::linalg::zoh;
use crate::rigorous::DiscretizationEnclosure;
use crate::rigorous::expm::zoh_enclosure;
use crate::rigorous::interval_matrix::IntervalMatrix;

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
    /// Interval enclosures of A and B, or why there are none.
    pub enclosure: Result<(IntervalMatrix, IntervalMatrix), String>,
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
    /// Interval enclosures of the continuous and the discrete matrices, or why there are none.
    pub enclosure: Result<DiscretizationEnclosure, String>,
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

/// The spec's Jacobian at upright evaluated in interval arithmetic, with each parameter's
/// enclosure from `parameter` (states and inputs are the point 0).
fn jacobian_enclosure(
    spec: &Spec,
    parameter: &dyn Fn(&str) -> Option<Interval>,
) -> Result<(IntervalMatrix, IntervalMatrix), String> {
    let jacobian = spec.jacobian().map_err(|error| error.to_string())?;
    let env = |name: &str| -> Option<Interval> {
        if spec.state_index(name).is_some() || spec.input_index(name).is_some() {
            return Some(Interval::point(0.0));
        }
        parameter(name)
    };
    let evaluate = |rows: &Vec<Vec<model_spec::expr::Expr>>, cols: usize| {
        let mut matrix = IntervalMatrix::zeros(rows.len(), cols);
        for (i, row) in rows.iter().enumerate() {
            for (j, entry) in row.iter().enumerate() {
                let value = entry.eval_interval(&env).map_err(|e| e.to_string())?;
                if !value.is_finite() {
                    return Err(format!("the Jacobian entry ({i}, {j}) is unbounded"));
                }
                matrix.set(i, j, value);
            }
        }
        Ok::<_, String>(matrix)
    };
    Ok((
        evaluate(&jacobian.a, spec.states.len())?,
        evaluate(&jacobian.b, spec.inputs.len())?,
    ))
}

impl LinearPlant {
    /// The whole spec linearized at the upright equilibrium, nominal parameters, with its
    /// enclosure.
    pub fn upright(spec: &Spec) -> Result<LinearPlant, DesignError> {
        Self::upright_enclosed(spec, &|name| spec.parameter(name), &|name| {
            spec.parameter(name).map(Interval::point)
        })
    }

    /// The whole spec linearized at upright with the given parameter values (f64 only).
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
            enclosure: Err("no enclosure was computed for this plant".into()),
        })
    }

    /// The linearization at upright with f64 parameter values, and its enclosure for the
    /// parameter enclosures given (each must contain the f64 value).
    pub fn upright_enclosed(
        spec: &Spec,
        parameter: &dyn Fn(&str) -> Option<f64>,
        parameter_enclosure: &dyn Fn(&str) -> Option<Interval>,
    ) -> Result<LinearPlant, DesignError> {
        let mut plant = Self::upright_with(spec, parameter)?;
        plant.enclosure = jacobian_enclosure(spec, parameter_enclosure);
        Ok(plant)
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
        let enclosure = self.enclosure.as_ref().map_err(Clone::clone).map(|(a, b)| {
            (
                a.select(&subsystem.state_indices, &subsystem.state_indices),
                b.select(&subsystem.state_indices, &[subsystem.input_index]),
            )
        });
        LinearPlant {
            a,
            b,
            state_names: subsystem.states.clone(),
            input_names: vec![subsystem.input.clone()],
            enclosure,
        }
    }

    /// The zero-order-hold discretization at sample time `ts`, with its enclosure.
    pub fn discretize(&self, ts: f64) -> Result<DiscretePlant, DesignError> {
        let (ad, bd) = zoh(&self.a, &self.b, ts).map_err(DesignError::Linalg)?;
        let enclosure = self
            .enclosure
            .as_ref()
            .map_err(Clone::clone)
            .and_then(|(a, b)| {
                let (ad, bd) = zoh_enclosure(a, b, ts).map_err(|e| e.to_string())?;
                Ok(DiscretizationEnclosure {
                    ts,
                    a: a.clone(),
                    b: b.clone(),
                    ad,
                    bd,
                })
            });
        Ok(DiscretePlant {
            ad,
            bd,
            ts,
            enclosure,
        })
    }
}
