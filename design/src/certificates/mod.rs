//! Lyapunov certificates from LMIs, each re-verified without the solver.
//!
//! A certificate is a result, never a crash: infeasible LMIs, solver failures and failed
//! re-checks all come back as a [`Certificate`] with `holds = false` and the reason.
//!
//! Re-verification is independent of clarabel and of the LMI layer's own check: the
//! matrices that make the claim (P and the Lyapunov differences) are rebuilt from the
//! solution and the plant, and their eigenvalues computed with nalgebra. A certificate holds
//! only when every such eigenvalue clears its margin.
//!
//! - [`decay`]: P ≻ 0 and AᵀPA ⪯ ρ²P with the best ρ, for one loop or a set of loops
//!   (robust stability over the parameter box uses the same code with one A per vertex).
//! - [`saturation`]: the largest ellipsoid certified invariant and attractive under the
//!   torque limit, as the largest initial pitch angle it contains.
//! - [`robust`]: the vertices of the parameter box.
//! - [`quantized`]: the decay certificate re-checked with fixed-point gains.
//!
//! Each certificate is then proven in interval and exact rational arithmetic
//! ([`crate::rigorous`]); its `rigorous` field says whether that proof passed, and its
//! `proof` is the certificate file for the independent checker.

pub mod decay;
pub mod quantized;
pub mod robust;
pub mod saturation;

use nalgebra::{DMatrix, SymmetricEigen};
use serde::Serialize;

use crate::rigorous::proof::CertificateFile;
use crate::rigorous::{Proven, Rigorous};

/// One certificate's outcome.
#[derive(Clone, Debug, Serialize)]
pub struct Certificate {
    /// What is certified, e.g. `pole_placement.decay`.
    pub name: String,
    /// True when the certificate was found and survived re-verification.
    pub holds: bool,
    /// The smallest re-verified eigenvalue margin, relative to the size of P (> 0 when it
    /// holds; the worst violation when it does not).
    pub margin: f64,
    /// What was certified, or why not, in words.
    pub detail: String,
    /// The figure of merit: the decay rate ρ, the certified pitch angle in degrees, ...
    pub value: Option<f64>,
    /// For a region of attraction: the largest certified initial pitch, degrees.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub theta0_deg: Option<f64>,
    /// For an ultimate bound: the proven bound on the steady pitch wobble, degrees.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub theta_bound_deg: Option<f64>,
    /// For an ultimate bound: the wobble a noise-free run of the firmware shows, degrees.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub theta_measured_deg: Option<f64>,
    /// The solver's last status.
    pub solver_status: String,
    /// The proof in interval and exact rational arithmetic.
    pub rigorous: Rigorous,
    /// True when the user relies on this certificate (the decay certificate of a declared
    /// law): `twsbr design` fails unless it is proven.
    pub relied_on: bool,
    /// True for a certificate that is reported but does not decide the exit code: its
    /// verdict is shown (a failing one as FAILS, with its reason) and `twsbr design` still
    /// exits 0 when it fails. `<law>.implemented.robust` is one (issue 12): on the bundled
    /// robot's box no common P exists, see `implemented::certify::robust_certificate`.
    pub reported_only: bool,
    /// The certificate file of the proof, for `twsbr design --certificates`.
    #[serde(skip)]
    pub proof: Option<Box<CertificateFile>>,
}

impl Certificate {
    /// A certificate that could not even be set up.
    pub fn failed(name: impl Into<String>, detail: impl Into<String>) -> Certificate {
        Certificate {
            name: name.into(),
            holds: false,
            margin: f64::NEG_INFINITY,
            detail: detail.into(),
            value: None,
            theta0_deg: None,
            theta_bound_deg: None,
            theta_measured_deg: None,
            solver_status: "not run".into(),
            rigorous: Rigorous::unproven("the certificate could not be set up"),
            relied_on: false,
            reported_only: false,
            proof: None,
        }
    }

    /// Records a rigorous proof's verdict and file.
    pub fn set_proof(&mut self, proven: Proven) {
        self.rigorous = proven.rigorous;
        self.proof = proven.file.map(Box::new);
    }

    /// "proven" when the rigorous proof passed, else "f64-checked".
    pub fn evidence(&self) -> &'static str {
        if self.rigorous.holds {
            "proven"
        } else {
            "f64-checked"
        }
    }
}

/// The smallest eigenvalue of the symmetric part of `m`.
pub(crate) fn min_eigenvalue(m: &DMatrix<f64>) -> f64 {
    let symmetric = (m + m.transpose()) * 0.5;
    SymmetricEigen::new(symmetric)
        .eigenvalues
        .iter()
        .copied()
        .fold(f64::INFINITY, f64::min)
}

/// The largest eigenvalue of the symmetric part of `m`.
pub(crate) fn max_eigenvalue(m: &DMatrix<f64>) -> f64 {
    let symmetric = (m + m.transpose()) * 0.5;
    SymmetricEigen::new(symmetric)
        .eigenvalues
        .iter()
        .copied()
        .fold(f64::NEG_INFINITY, f64::max)
}
