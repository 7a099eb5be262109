//! The certificate files: each rigorous proof written as a small JSON document that the
//! independent checker (`design/certcheck`, `twsbr-certcheck`) re-checks.
//!
//! Every exact number is a string `"p"` or `"p/q"` (an integer or a fraction; here q is
//! always a power of two). Matrices are row-major rows. Enclosures are `{lo, hi}` pairs of
//! such matrices. The schema (format `twsbr-certificate/2`):
//!
//! - `certificate`, `claim`: the certificate's name and what the file proves, in words;
//! - `states`: the coordinates of `P`; `P`: the Lyapunov matrix (exact, symmetric);
//! - `rho`: the proven decay rate (or null); `level`: the sublevel set {xᵀPx ≤ level} of a
//!   region certificate (or null);
//! - `discretizations`: continuous enclosures `A`, `B`, the sample time `Ts`, and the
//!   enclosures `Ad`, `Bd` of e^{A·Ts} and ∫₀^Ts e^{A·s}ds·B;
//! - `loops`: each an open loop (`A`, `B` enclosures, the top-left block of which is the
//!   `discretization` it names, when it names one), the `gain` enclosure (u = −gain·x; a point
//!   for a designed gain), the
//!   `closed_loop` enclosure of A − B·gain, and, for a loop restricted to the complement of
//!   its conserved quantities, the `reduction` (kept states, pivot states, the conserved rows
//!   W with W·[A − I, B] = 0, and the `reduced` loop on {W·x = 0} in the coordinates x_kept);
//! - `conditions`: each `positive` (P ⪰ margin·I), `decay` (rho_squared·P − AᵀPA ⪰ margin·I
//!   for every A of the loop's enclosure, or of its reduced loop), `quadratic_bound`
//!   (bound²·P − level·gᵀg ⪰ margin·I, i.e. |g·x| ≤ bound on the sublevel set) or
//!   `point_inside` (pointᵀ·P·point ≤ level), with the radius bound δ used and the LDLᵀ
//!   pivots of centre − (δ + margin)·I (nearest f64, for reading).

use serde::Serialize;

use super::conditions::ConditionKind;
use super::exact::Dyadic;
use super::interval_matrix::IntervalMatrix;

/// The format tag of every certificate file.
pub const FORMAT: &str = "twsbr-certificate/2";

/// An exact number as text, from an f64 (which is a dyadic rational).
pub fn exact(value: f64) -> String {
    Dyadic::from_f64(value).map_or_else(|| "NaN".into(), |d| d.to_rational_string())
}

/// Exact rows of an f64 matrix.
pub fn exact_rows(
    rows: usize,
    cols: usize,
    value: impl Fn(usize, usize) -> f64,
) -> Vec<Vec<String>> {
    (0..rows)
        .map(|i| (0..cols).map(|j| exact(value(i, j))).collect())
        .collect()
}

/// An interval enclosure as exact lower and upper bounds.
#[derive(Clone, Debug, Serialize)]
pub struct EnclosureRecord {
    /// Lower bounds.
    pub lo: Vec<Vec<String>>,
    /// Upper bounds.
    pub hi: Vec<Vec<String>>,
}

impl EnclosureRecord {
    /// The exact bounds of an interval matrix.
    pub fn of(matrix: &IntervalMatrix) -> EnclosureRecord {
        EnclosureRecord {
            lo: exact_rows(matrix.nrows(), matrix.ncols(), |i, j| matrix.get(i, j).lo),
            hi: exact_rows(matrix.nrows(), matrix.ncols(), |i, j| matrix.get(i, j).hi),
        }
    }
}

/// A discretization: the continuous enclosures and those of its ZOH matrices.
#[derive(Clone, Debug, Serialize)]
pub struct DiscretizationRecord {
    /// Which plant (nominal, a vertex).
    pub label: String,
    /// The sample time, exact.
    #[serde(rename = "Ts")]
    pub ts: String,
    /// Continuous A.
    #[serde(rename = "A")]
    pub a: EnclosureRecord,
    /// Continuous B.
    #[serde(rename = "B")]
    pub b: EnclosureRecord,
    /// e^{A·Ts}.
    #[serde(rename = "Ad")]
    pub ad: EnclosureRecord,
    /// ∫₀^Ts e^{A·s} ds · B.
    #[serde(rename = "Bd")]
    pub bd: EnclosureRecord,
}

/// A conserved-quantity reduction of a loop.
#[derive(Clone, Debug, Serialize)]
pub struct ReductionRecord {
    /// The states kept as coordinates (0-based indices of the loop's states).
    pub kept: Vec<usize>,
    /// The pivot states, on which W is the identity.
    pub pivots: Vec<usize>,
    /// The conserved rows W.
    pub conserved: EnclosureRecord,
    /// The loop on {W·x = 0} in the kept coordinates.
    pub reduced: EnclosureRecord,
}

/// One closed loop.
#[derive(Clone, Debug, Serialize)]
pub struct LoopRecord {
    /// Which loop (nominal, vertex 3, saturated, ...).
    pub label: String,
    /// The discretization whose Ad, Bd are the open loop's top-left block and top rows.
    pub discretization: Option<usize>,
    /// Open-loop A.
    #[serde(rename = "A")]
    pub a: EnclosureRecord,
    /// Open-loop B.
    #[serde(rename = "B")]
    pub b: EnclosureRecord,
    /// The feedback gain, u = −gain·x (a point enclosure for a designed gain).
    pub gain: EnclosureRecord,
    /// A − B·gain.
    pub closed_loop: EnclosureRecord,
    /// The restriction to the complement of the conserved quantities, if any.
    pub reduction: Option<ReductionRecord>,
}

/// The kind of a condition in a file (the proven kinds and the point test).
#[derive(Clone, Copy, Debug, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum RecordKind {
    /// P ⪰ margin·I.
    Positive,
    /// rho_squared·P − AᵀPA ⪰ margin·I over a loop.
    Decay,
    /// bound²·P − level·gᵀg ⪰ margin·I.
    QuadraticBound,
    /// pointᵀ·P·point ≤ level.
    PointInside,
}

impl From<ConditionKind> for RecordKind {
    fn from(kind: ConditionKind) -> RecordKind {
        match kind {
            ConditionKind::Positive => RecordKind::Positive,
            ConditionKind::Decay => RecordKind::Decay,
            ConditionKind::QuadraticBound => RecordKind::QuadraticBound,
        }
    }
}

/// One condition and the trace of its proof.
#[derive(Clone, Debug, Serialize)]
pub struct ConditionRecord {
    /// What it is.
    pub label: String,
    /// Its kind.
    pub kind: RecordKind,
    /// The loop a decay condition is about (index into `loops`).
    #[serde(rename = "loop")]
    pub loop_index: Option<usize>,
    /// ρ² of a decay condition, exact.
    pub rho_squared: Option<String>,
    /// g of a quadratic bound, exact.
    pub row: Option<Vec<String>>,
    /// The bound of a quadratic bound, exact.
    pub bound: Option<String>,
    /// The point of a point test, exact.
    pub point: Option<Vec<String>>,
    /// The margin claimed, exact.
    pub margin: String,
    /// The radius bound δ used, exact.
    pub radius_bound: String,
    /// The LDLᵀ pivots of centre − (δ + margin)·I, nearest f64.
    pub pivots: Vec<f64>,
}

/// A whole certificate file.
#[derive(Clone, Debug, Serialize)]
pub struct CertificateFile {
    /// Always [`FORMAT`].
    pub format: String,
    /// The certificate's name.
    pub certificate: String,
    /// What it proves, in words.
    pub claim: String,
    /// The coordinates of P.
    pub states: Vec<String>,
    /// The Lyapunov matrix, exact.
    #[serde(rename = "P")]
    pub p: Vec<Vec<String>>,
    /// The proven decay rate, exact.
    pub rho: Option<String>,
    /// The proven sublevel, exact.
    pub level: Option<String>,
    /// The discretizations the loops are built on.
    pub discretizations: Vec<DiscretizationRecord>,
    /// The closed loops.
    pub loops: Vec<LoopRecord>,
    /// The conditions.
    pub conditions: Vec<ConditionRecord>,
}
