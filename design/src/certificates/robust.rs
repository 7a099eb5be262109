//! Robust stability over the parameter box: one common Lyapunov matrix for the sampled
//! closed loop at every vertex of the uncertainty ranges the spec declares.
//!
//! The linearization depends nonlinearly on the parameters, so the vertices do not bound
//! the family by convexity. The certificate claims what it checks: a common P at every
//! vertex. As a cross-check it also evaluates the same P at the centre and the mid-points of
//! a 3-level grid over the box, and reports the worst of those margins in its detail.

use model_spec::Spec;
use model_spec::interval::Interval;
use nalgebra::DMatrix;

use super::Certificate;
use super::decay::{DecayOptions, common_decay, decay_margin, prove_decay_certificate};
use crate::gains::OpenLoopEnclosure;
use crate::plant::LinearPlant;
use crate::rigorous::interval_matrix::IntervalMatrix;
use crate::rigorous::{LoopEnclosure, PreparedLoop};

/// How many uncertain parameters the vertex enumeration accepts (2^12 = 4096 vertices).
pub const MAX_UNCERTAIN_PARAMETERS: usize = 12;

/// One parameter's value at a grid point: its f64 value and an enclosure of the exact real
/// value + level·uncertainty.
type ParameterPoint = (String, f64, Interval);

/// Parameter assignments: each uncertain parameter at `levels` points of its range.
fn grid(spec: &Spec, levels: &[f64]) -> Vec<Vec<ParameterPoint>> {
    let uncertain: Vec<(&String, f64, f64)> = spec
        .parameters
        .iter()
        .filter_map(|(name, p)| p.uncertainty.map(|u| (name, p.value, u)))
        .collect();
    let mut points = vec![Vec::new()];
    for (name, value, spread) in uncertain {
        points = points
            .into_iter()
            .flat_map(|point: Vec<ParameterPoint>| {
                levels.iter().map(move |level| {
                    let mut next = point.clone();
                    let enclosure =
                        Interval::point(value) + Interval::point(*level) * Interval::point(spread);
                    next.push((name.clone(), value + level * spread, enclosure));
                    next
                })
            })
            .collect();
    }
    points
}

/// The value of a parameter at a point of the box (the nominal value for the others).
pub fn parameter_at(spec: &Spec, point: &[(String, f64)], name: &str) -> Option<f64> {
    point
        .iter()
        .find(|(n, _)| n == name)
        .map(|(_, v)| *v)
        .or_else(|| spec.parameter(name))
}

/// The vertices of the spec's parameter box (each uncertain parameter at its f64 extremes),
/// or why there is nothing to enumerate: no uncertain parameter, or more than
/// [`MAX_UNCERTAIN_PARAMETERS`].
pub fn box_vertices(spec: &Spec) -> Result<Vec<Vec<(String, f64)>>, String> {
    let uncertain = spec
        .parameters
        .values()
        .filter(|p| p.uncertainty.is_some())
        .count();
    if uncertain == 0 {
        return Err("the spec declares no parameter uncertainty: nothing to certify".into());
    }
    if uncertain > MAX_UNCERTAIN_PARAMETERS {
        return Err(format!(
            "{uncertain} uncertain parameters exceed the {MAX_UNCERTAIN_PARAMETERS} the vertex enumeration accepts"
        ));
    }
    Ok(grid(spec, &[-1.0, 1.0])
        .into_iter()
        .map(|point| {
            point
                .into_iter()
                .map(|(name, value, _)| (name, value))
                .collect()
        })
        .collect())
}

/// The sampled closed loop A_d − B_d·K of the balance subsystem at one parameter point, and
/// (when `enclosed`) the loop's rigorous enclosure there.
fn closed_loop_at(
    spec: &Spec,
    point: &[ParameterPoint],
    k: &DMatrix<f64>,
    enclosed: bool,
) -> Result<(DMatrix<f64>, Result<OpenLoopEnclosure, String>), String> {
    let parameter = |name: &str| {
        point
            .iter()
            .find(|(n, _, _)| n == name)
            .map(|(_, v, _)| *v)
            .or_else(|| spec.parameter(name))
    };
    let plant = if enclosed {
        let enclosure = |name: &str| {
            point
                .iter()
                .find(|(n, _, _)| n == name)
                .map(|(_, _, i)| *i)
                .or_else(|| spec.parameter(name).map(Interval::point))
        };
        LinearPlant::upright_enclosed(spec, &parameter, &enclosure)
    } else {
        LinearPlant::upright_with(spec, &parameter)
    }
    .map_err(|e| e.to_string())?;
    let balance = plant.subsystem(&spec.balance_subsystem());
    let discrete = balance
        .discretize(spec.target.sample_time)
        .map_err(|e| e.to_string())?;
    let enclosure = discrete.enclosure.map(|d| OpenLoopEnclosure {
        a: d.ad.clone(),
        b: d.bd.clone(),
        discretization: Some(d),
    });
    Ok((&discrete.ad - &discrete.bd * k, enclosure))
}

/// A common decay certificate for the gain `k` over every vertex of the parameter box.
pub fn robust_certificate(
    spec: &Spec,
    name: &str,
    k: &DMatrix<f64>,
    options: &DecayOptions,
) -> Certificate {
    if let Err(reason) = box_vertices(spec) {
        return Certificate::failed(name, reason);
    }
    let vertices = grid(spec, &[-1.0, 1.0]);
    let uncertain = vertices.first().map_or(0, Vec::len);
    let loops: Result<Vec<_>, String> = vertices
        .iter()
        .map(|v| closed_loop_at(spec, v, k, true))
        .collect();
    let loops = match loops {
        Ok(loops) => loops,
        Err(error) => {
            return Certificate::failed(name, format!("cannot linearize at a vertex: {error}"));
        }
    };
    let matrices: Vec<DMatrix<f64>> = loops.iter().map(|(m, _)| m.clone()).collect();
    let mut decay = common_decay(name, &matrices, options);
    let prepared: Result<Vec<PreparedLoop>, String> = loops
        .into_iter()
        .enumerate()
        .map(|(index, (_, open))| {
            let open = open?;
            PreparedLoop::new(
                LoopEnclosure {
                    label: format!("vertex {index}"),
                    a: open.a,
                    b: open.b,
                    gain: IntervalMatrix::from_points(k),
                    discretization: open.discretization,
                },
                None,
            )
        })
        .collect();
    let p = decay.p.clone();
    let states = spec.balance_subsystem().states;
    prove_decay_certificate(
        &mut decay,
        "one common V(x) = x'Px with P > 0 decreases by at least the factor rho^2 at every step of the sampled closed loop x+ = (Ad - Bd K) x at every vertex of the parameter box (the exact ZOH of the spec's linearization at each exact corner lies in its enclosure)",
        states,
        p.as_ref(),
        prepared,
    );
    let mut certificate = decay.certificate;
    if let Some(p) = decay.p {
        // Cross-check inside the box with the certified P.
        let inner = grid(spec, &[-1.0, 0.0, 1.0]);
        let worst = inner
            .iter()
            .filter_map(|point| closed_loop_at(spec, point, k, false).ok())
            .map(|(acl, _)| decay_margin(&acl, &p, 1.0))
            .fold(f64::INFINITY, f64::min);
        certificate.detail.push_str(&format!(
            "; {} vertices over {uncertain} uncertain parameters; the same P checked on the {}-point 3-level grid inside the box gives a worst relative margin of {worst:.3e} at rho = 1",
            vertices.len(),
            inner.len()
        ));
    }
    certificate
}
