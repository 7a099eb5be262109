//! Robust stability over the parameter box: one common Lyapunov matrix for the sampled
//! closed loop at every vertex of the uncertainty ranges the spec declares.
//!
//! The linearization depends nonlinearly on the parameters, so the vertices do not bound
//! the family by convexity. The certificate claims what it checks: a common P at every
//! vertex. As a cross-check it also evaluates the same P at the centre and the mid-points of
//! a 3-level grid over the box, and reports the worst of those margins in its detail.

use model_spec::Spec;
use nalgebra::DMatrix;

use super::Certificate;
use super::decay::{DecayOptions, common_decay, decay_margin};
use crate::plant::LinearPlant;

/// How many uncertain parameters the vertex enumeration accepts (2^12 = 4096 vertices).
pub const MAX_UNCERTAIN_PARAMETERS: usize = 12;

/// Parameter assignments: each uncertain parameter at `levels` points of its range
/// (`[-1.0, 1.0]`: the vertices of the box).
pub fn grid(spec: &Spec, levels: &[f64]) -> Vec<Vec<(String, f64)>> {
    let uncertain: Vec<(&String, f64, f64)> = spec
        .parameters
        .iter()
        .filter_map(|(name, p)| p.uncertainty.map(|u| (name, p.value, u)))
        .collect();
    let mut points = vec![Vec::new()];
    for (name, value, spread) in uncertain {
        points = points
            .into_iter()
            .flat_map(|point: Vec<(String, f64)>| {
                levels.iter().map(move |level| {
                    let mut next = point.clone();
                    next.push((name.clone(), value + level * spread));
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

/// The vertices of the spec's parameter box, or why there is nothing to enumerate: no
/// uncertain parameter, or more than [`MAX_UNCERTAIN_PARAMETERS`].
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
    Ok(grid(spec, &[-1.0, 1.0]))
}

/// The sampled closed loop A_d − B_d·K of the balance subsystem at one parameter point.
fn closed_loop_at(
    spec: &Spec,
    point: &[(String, f64)],
    k: &DMatrix<f64>,
) -> Result<DMatrix<f64>, String> {
    let parameter = |name: &str| parameter_at(spec, point, name);
    let plant = LinearPlant::upright_with(spec, &parameter).map_err(|e| e.to_string())?;
    let balance = plant.subsystem(&spec.balance_subsystem());
    let discrete = balance
        .discretize(spec.target.sample_time)
        .map_err(|e| e.to_string())?;
    Ok(&discrete.ad - &discrete.bd * k)
}

/// A common decay certificate for the gain `k` over every vertex of the parameter box.
pub fn robust_certificate(
    spec: &Spec,
    name: &str,
    k: &DMatrix<f64>,
    options: &DecayOptions,
) -> Certificate {
    let vertices = match box_vertices(spec) {
        Ok(vertices) => vertices,
        Err(reason) => return Certificate::failed(name, reason),
    };
    let uncertain = vertices.first().map_or(0, Vec::len);
    let matrices: Result<Vec<DMatrix<f64>>, String> = vertices
        .iter()
        .map(|v| closed_loop_at(spec, v, k))
        .collect();
    let matrices = match matrices {
        Ok(matrices) => matrices,
        Err(error) => {
            return Certificate::failed(name, format!("cannot linearize at a vertex: {error}"));
        }
    };
    let decay = common_decay(name, &matrices, options);
    let mut certificate = decay.certificate;
    if let Some(p) = decay.p {
        // Cross-check inside the box with the certified P.
        let inner = grid(spec, &[-1.0, 0.0, 1.0]);
        let worst = inner
            .iter()
            .filter_map(|point| closed_loop_at(spec, point, k).ok())
            .map(|acl| decay_margin(&acl, &p, 1.0))
            .fold(f64::INFINITY, f64::min);
        certificate.detail.push_str(&format!(
            "; {} vertices over {uncertain} uncertain parameters; the same P checked on the {}-point 3-level grid inside the box gives a worst relative margin of {worst:.3e} at rho = 1",
            vertices.len(),
            inner.len()
        ));
    }
    certificate
}
