//! The certificate file format as the checker reads it (`twsbr-certificate/2`), written
//! down again here so that the checker shares no code with the tool that writes the files.
//!
//! Every exact number is a string `"p"` or `"p/q"`. Matrices are row-major rows; an
//! enclosure is `{lo, hi}`. See `design/src/rigorous/proof.rs` for the meaning of each field.

use serde::Deserialize;

/// The only format this checker reads.
pub const FORMAT: &str = "twsbr-certificate/2";

/// An exact matrix, as text.
pub type TextMatrix = Vec<Vec<String>>;

/// An interval enclosure, as text.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TextEnclosure {
    /// Lower bounds.
    pub lo: TextMatrix,
    /// Upper bounds.
    pub hi: TextMatrix,
}

/// A discretization record.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TextDiscretization {
    /// Which plant.
    pub label: String,
    /// Sample time.
    #[serde(rename = "Ts")]
    pub ts: String,
    /// Continuous A.
    #[serde(rename = "A")]
    pub a: TextEnclosure,
    /// Continuous B.
    #[serde(rename = "B")]
    pub b: TextEnclosure,
    /// Discrete A.
    #[serde(rename = "Ad")]
    pub ad: TextEnclosure,
    /// Discrete B.
    #[serde(rename = "Bd")]
    pub bd: TextEnclosure,
}

/// A reduction record.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TextReduction {
    /// The kept states.
    pub kept: Vec<usize>,
    /// The pivot states.
    pub pivots: Vec<usize>,
    /// The conserved rows W.
    pub conserved: TextEnclosure,
    /// The reduced loop.
    pub reduced: TextEnclosure,
}

/// A loop record.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TextLoop {
    /// Which loop.
    pub label: String,
    /// The discretization it is built on.
    pub discretization: Option<usize>,
    /// Open-loop A.
    #[serde(rename = "A")]
    pub a: TextEnclosure,
    /// Open-loop B.
    #[serde(rename = "B")]
    pub b: TextEnclosure,
    /// The gain, u = −gain·x (a point enclosure for a designed gain).
    pub gain: TextEnclosure,
    /// The closed loop.
    pub closed_loop: TextEnclosure,
    /// The reduction.
    pub reduction: Option<TextReduction>,
}

/// The kinds of condition.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Kind {
    /// P ⪰ margin·I.
    Positive,
    /// rho_squared·P − AᵀPA ⪰ margin·I over a loop.
    Decay,
    /// bound²·P − level·gᵀg ⪰ margin·I.
    QuadraticBound,
    /// pointᵀ·P·point ≤ level.
    PointInside,
}

/// A condition record.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TextCondition {
    /// What it is.
    pub label: String,
    /// Its kind.
    pub kind: Kind,
    /// The loop of a decay condition.
    #[serde(rename = "loop")]
    pub loop_index: Option<usize>,
    /// ρ² of a decay condition.
    pub rho_squared: Option<String>,
    /// g of a quadratic bound.
    pub row: Option<Vec<String>>,
    /// The bound of a quadratic bound.
    pub bound: Option<String>,
    /// The point of a point test.
    pub point: Option<Vec<String>>,
    /// The claimed margin.
    pub margin: String,
    /// The claimed radius bound.
    pub radius_bound: String,
    /// The claimed pivots (nearest f64).
    pub pivots: Vec<f64>,
}

/// A certificate file.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TextCertificate {
    /// The format tag.
    pub format: String,
    /// The certificate's name.
    pub certificate: String,
    /// The claim in words.
    pub claim: String,
    /// The coordinates of P.
    pub states: Vec<String>,
    /// P.
    #[serde(rename = "P")]
    pub p: TextMatrix,
    /// ρ.
    pub rho: Option<String>,
    /// The sublevel.
    pub level: Option<String>,
    /// The discretizations.
    pub discretizations: Vec<TextDiscretization>,
    /// The loops.
    pub loops: Vec<TextLoop>,
    /// The conditions.
    pub conditions: Vec<TextCondition>,
}
