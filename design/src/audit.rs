//! Audit of published gains: which poles they actually achieve on the model.
//!
//! Erratum 2 of the paper: its Kopt does not place the requested poles V on the model it
//! prints. The audit computes eig(A − B·K_published) and flags any gain whose poles miss
//! the requested ones by more than [`AUDIT_POLE_TOLERANCE`].

use model_spec::spec::PolePlacement;
use nalgebra::{Complex, DMatrix};
use serde::Serialize;

use crate::gains::{PolePair, pole_pairs};
use crate::linalg::{eigenvalues, match_poles};
use crate::plant::LinearPlant;

/// A published gain is flagged when its poles miss the requested ones by more than this
/// (absolute, 1/s). The paper prints gains to 4 decimals, which moves poles by ~1e-3.
pub const AUDIT_POLE_TOLERANCE: f64 = 0.01;

/// One audited gain.
#[derive(Clone, Debug, Serialize)]
pub struct AuditEntry {
    /// Which gain.
    pub name: String,
    /// The published gain, u = −K·x.
    pub published_gain: Vec<f64>,
    /// The poles it was published for.
    pub requested_poles: Vec<PolePair>,
    /// The poles it achieves on the model, eig(A − B·K).
    pub achieved_poles: Vec<PolePair>,
    /// The worst distance between the two sets.
    pub max_pole_error: f64,
    /// Whether the closed loop it gives is stable.
    pub stable: bool,
    /// True when the gain does not place the requested poles.
    pub flagged: bool,
    /// In words.
    pub detail: String,
}

/// Audits the published pole-placement gain, if the spec gives one.
pub fn audit_pole_placement(plant: &LinearPlant, controller: &PolePlacement) -> Option<AuditEntry> {
    let published = controller.published_gain.as_ref()?;
    let requested: Vec<Complex<f64>> = controller
        .poles
        .iter()
        .map(|p| Complex::new(p.re, p.im))
        .collect();
    let k = DMatrix::from_row_slice(1, published.len(), published);
    let achieved = match eigenvalues(&(&plant.a - &plant.b * &k)) {
        Ok(poles) => poles,
        Err(error) => {
            return Some(AuditEntry {
                name: "pole_placement.published_gain".into(),
                published_gain: published.clone(),
                requested_poles: pole_pairs(&requested),
                achieved_poles: Vec::new(),
                max_pole_error: f64::INFINITY,
                stable: false,
                flagged: true,
                detail: format!("cannot compute its closed-loop poles: {error}"),
            });
        }
    };
    let error = match_poles(&achieved, &requested);
    let stable = achieved.iter().all(|p| p.re < 0.0);
    let flagged = error > AUDIT_POLE_TOLERANCE;
    let listed: Vec<String> = achieved
        .iter()
        .map(|p| format!("{:.4}{:+.4}i", p.re, p.im))
        .collect();
    let detail = if flagged {
        format!(
            "the published gain does NOT place the requested poles: it achieves [{}] (worst miss {error:.3}); the closed loop is {}",
            listed.join(", "),
            if stable { "still stable" } else { "UNSTABLE" }
        )
    } else {
        format!("the published gain places the requested poles (worst miss {error:.2e})")
    };
    Some(AuditEntry {
        name: "pole_placement.published_gain".into(),
        published_gain: published.clone(),
        requested_poles: pole_pairs(&requested),
        achieved_poles: pole_pairs(&achieved),
        max_pole_error: error,
        stable,
        flagged,
        detail,
    })
}
