//! Signal expressions compiled once into an exact [`FlatProgram`], with the register files
//! the loop's hot paths reuse.
//!
//! [`Arithmetic::Exact`] is the one that may be used here: its `f64` values are bit for bit
//! those of [`Expr::eval`] (the one-sample map must agree with the tree it was derived
//! from), and its interval enclosures are those of [`Expr::eval_interval`], so they are
//! sound (the region certificate's remainder bounds rely on that).

use model_spec::expr::Expr;
use model_spec::flat::{Arithmetic, FlatError, FlatProgram, Registers, Signature, Value};
use model_spec::interval::Interval;

/// Several expressions over the same variables, compiled with shared subexpressions.
#[derive(Clone, Debug)]
pub(crate) struct Compiled {
    program: FlatProgram,
    /// Registers with the constants loaded, cloned for each use.
    points: Registers<f64>,
    boxes: Registers<Interval>,
}

/// The evaluation state of one [`Compiled`] in one arithmetic, reused between calls.
#[derive(Clone, Debug)]
pub(crate) struct Scratch<V> {
    registers: Registers<V>,
    outputs: Vec<V>,
}

impl Compiled {
    /// Compiles `outputs` over `variables` (in this order); fails on any other name.
    pub(crate) fn compile(outputs: &[&Expr], variables: &[&str]) -> Result<Compiled, String> {
        let compiled = FlatProgram::compile(outputs, &Signature::new(variables), Arithmetic::Exact)
            .and_then(|program| {
                let points = program.registers(&[])?;
                let boxes = program.registers(&[])?;
                Ok(Compiled {
                    program,
                    points,
                    boxes,
                })
            });
        compiled.map_err(|error| format!("cannot compile the loop's expressions: {error}"))
    }

    /// Fresh `f64` scratch.
    pub(crate) fn point_scratch(&self) -> Scratch<f64> {
        Scratch {
            registers: self.points.clone(),
            outputs: vec![0.0; self.program.n_outputs()],
        }
    }

    /// Fresh interval scratch.
    pub(crate) fn interval_scratch(&self) -> Scratch<Interval> {
        Scratch {
            registers: self.boxes.clone(),
            outputs: vec![Interval::ENTIRE; self.program.n_outputs()],
        }
    }

    /// Evaluates every output at `variables` into `scratch` (read with [`Compiled::output`]).
    pub(crate) fn eval<V: Value>(
        &self,
        variables: &[V],
        scratch: &mut Scratch<V>,
    ) -> Result<(), FlatError> {
        self.program
            .eval(&mut scratch.registers, variables, &mut scratch.outputs)
    }

    /// Sound enclosures of every output over the box `variables`.
    pub(crate) fn eval_interval(
        &self,
        variables: &[Interval],
        scratch: &mut Scratch<Interval>,
    ) -> Result<(), FlatError> {
        self.eval(variables, scratch)
    }

    /// Every output at the point `variables`, as [`Expr::eval`] computes them; `None` on a
    /// non-finite value or a domain error.
    pub(crate) fn eval_f64(&self, variables: &[f64]) -> Option<Vec<f64>> {
        let mut scratch = self.point_scratch();
        self.eval(variables, &mut scratch).ok()?;
        Some(scratch.outputs)
    }

    /// Output `index` of the last evaluation ([`Interval::ENTIRE`] if out of range).
    pub(crate) fn output(&self, index: usize, scratch: &Scratch<Interval>) -> Interval {
        scratch
            .outputs
            .get(index)
            .copied()
            .unwrap_or(Interval::ENTIRE)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn points_match_the_tree_evaluator_and_boxes_enclose_them() {
        let parse = |src: &str| src.parse::<Expr>().unwrap_or(Expr::Num(f64::NAN));
        let a = parse("cos(x)^2 * y / (cos(x) - 3)");
        let b = parse("sin(x) + cos(x) * y^2 - clamp(y, -1, 1)");
        let compiled = Compiled::compile(&[&a, &b], &["x", "y"]);
        let Ok(compiled) = compiled else {
            panic!("compile failed: {compiled:?}");
        };
        let point = [0.2, -0.7];
        let env = |name: &str| match name {
            "x" => Some(point[0]),
            "y" => Some(point[1]),
            _ => None,
        };
        let values = compiled.eval_f64(&point).unwrap_or_default();
        let x = Interval::new(0.1, 0.3).unwrap_or(Interval::ENTIRE);
        let y = Interval::new(-2.0, 0.5).unwrap_or(Interval::ENTIRE);
        let mut scratch = compiled.interval_scratch();
        assert!(compiled.eval_interval(&[x, y], &mut scratch).is_ok());
        for (index, expr) in [&a, &b].into_iter().enumerate() {
            let exact = expr.eval(&env).unwrap_or(f64::NAN);
            assert_eq!(
                values.get(index).map(|v| v.to_bits()),
                Some(exact.to_bits())
            );
            assert!(compiled.output(index, &scratch).contains(exact));
        }
        assert!(Compiled::compile(&[&a], &["x"]).is_err());
    }
}
