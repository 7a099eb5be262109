//! A small modelling layer for linear matrix inequalities (LMIs), solved by clarabel's
//! semidefinite cone.
//!
//! An [`LmiProblem`] owns scalar unknowns, grouped into variables: scalars
//! ([`ScalarVar`]), symmetric matrices ([`SymmetricVar`], `n(n+1)/2` unknowns) and
//! general matrices ([`MatrixVar`], e.g. `Y = H·Q` in saturation LMIs). Expressions are
//! affine in the unknowns: [`AffineMatrix`] (constant matrix plus one coefficient matrix
//! per unknown, rectangular allowed) and [`AffineScalar`] (objectives and scalar
//! constraints). Constraints are `F(x) ⪰ 0` ([`LmiProblem::require_psd`]), `f(x) ≥ 0`
//! and `f(x) = 0`; the objective is linear.
//!
//! [`LmiProblem::solve`] translates to clarabel's standard form
//! `min qᵀx  s.t.  s = b − A·x ∈ K` (with `P = 0`): a PSD constraint of order `n`
//! becomes a `PSDTriangleConeT(n)` whose slack is the upper triangle of `F(x)` in
//! column-major order with off-diagonal entries scaled by √2, scalar constraints become
//! `NonnegativeConeT(1)` / `ZeroConeT(1)`. A solve that does not succeed is reported as an
//! [`LmiStatus`], never a panic; problem-building mistakes (dimension mismatches,
//! asymmetric PSD constraints, variables of another problem) are [`LmiError`]s.
//!
//! [`LmiSolution::check`] re-verifies a solution independently of the solver: it
//! evaluates every constraint at the returned unknowns and reports the minimum
//! eigenvalue (nalgebra's `SymmetricEigen`) of each PSD constraint, so certificates can
//! state the margin they actually have.
//!
//! The dense BLAS/LAPACK routines clarabel's PSD cone needs come from the workspace crate
//! `lapack-abi`, linked into every binary that uses this module by the `use` below.

use std::collections::BTreeMap;
use std::fmt;
use std::panic::{AssertUnwindSafe, catch_unwind};

use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettings, DefaultSolver, IPSolver, SolverStatus, SupportedConeT};
use nalgebra::DMatrix;

// The Fortran BLAS/LAPACK symbols clarabel's SDP path links against.
use lapack_abi as _;

/// Relative tolerance for the symmetry check of PSD constraints.
const SYMMETRY_TOL: f64 = 1e-12;

/// Errors while building an LMI problem or handing it to clarabel.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LmiError {
    /// Two operands of an operation have incompatible shapes.
    #[error("{operation}: incompatible shapes {left:?} and {right:?}")]
    DimensionMismatch {
        /// The operation (and block position, for block matrices).
        operation: String,
        /// Shape of the left operand.
        left: (usize, usize),
        /// Shape of the right operand.
        right: (usize, usize),
    },
    /// A block matrix has no rows or a row without blocks, or rows of different
    /// lengths.
    #[error("block matrix: {0}")]
    BadBlockLayout(String),
    /// A PSD constraint is not square.
    #[error("constraint `{name}`: a PSD constraint must be square, got {rows}×{cols}")]
    NotSquare {
        /// Constraint name.
        name: String,
        /// Rows of the expression.
        rows: usize,
        /// Columns of the expression.
        cols: usize,
    },
    /// A PSD constraint has an asymmetric constant or coefficient matrix.
    #[error(
        "constraint `{name}`: the {part} is not symmetric (max |M − Mᵀ| = {asymmetry:e}, \
         tolerance 1e-12 relative)"
    )]
    NotSymmetric {
        /// Constraint name.
        name: String,
        /// Which part is asymmetric: `constant term` or `coefficient of <unknown>`.
        part: String,
        /// Largest entry of `|M − Mᵀ|`.
        asymmetry: f64,
    },
    /// A 0×0 PSD constraint (almost certainly a modelling mistake).
    #[error("constraint `{0}` is empty (0×0)")]
    EmptyConstraint(String),
    /// An expression refers to an unknown the problem does not have (a variable created
    /// by another `LmiProblem`).
    #[error("`{name}` refers to unknown #{index}, but the problem has {count} unknowns")]
    UnknownVariable {
        /// Constraint name, or `objective`.
        name: String,
        /// Offending unknown index.
        index: usize,
        /// Number of unknowns of the problem.
        count: usize,
    },
    /// A constant or coefficient is NaN or infinite.
    #[error("`{0}` has a non-finite constant or coefficient")]
    NonFinite(String),
    /// A [`SolveOptions`] field is out of range (clarabel itself does not check numbers).
    #[error("invalid solve options: {0}")]
    InvalidOptions(String),
    /// The problem has no unknowns at all.
    #[error("the problem has no unknowns")]
    NoUnknowns,
    /// clarabel refused the problem data or the settings.
    #[error("clarabel rejected the problem: {0}")]
    Solver(String),
}

/// A scalar unknown of an [`LmiProblem`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ScalarVar {
    index: usize,
}

/// A symmetric `n × n` matrix variable: `n(n+1)/2` unknowns (its upper triangle).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SymmetricVar {
    offset: usize,
    n: usize,
}

/// A general `rows × cols` matrix variable: `rows·cols` unknowns.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct MatrixVar {
    offset: usize,
    rows: usize,
    cols: usize,
}

impl ScalarVar {
    /// The unknown as an affine scalar `1·t`.
    pub fn expr(&self) -> AffineScalar {
        AffineScalar {
            constant: 0.0,
            terms: BTreeMap::from([(self.index, 1.0)]),
        }
    }

    /// The matrix expression `t·M`.
    pub fn times(&self, m: &DMatrix<f64>) -> AffineMatrix {
        let mut e = AffineMatrix::zeros(m.nrows(), m.ncols());
        e.terms.insert(self.index, m.clone());
        e.prune();
        e
    }

    /// The matrix expression `t·I` of order `n`.
    pub fn times_identity(&self, n: usize) -> AffineMatrix {
        self.times(&DMatrix::identity(n, n))
    }
}

impl SymmetricVar {
    /// The order `n`.
    pub fn dim(&self) -> usize {
        self.n
    }

    /// Unknown index of entry `(i, j)` (either triangle).
    fn index(&self, i: usize, j: usize) -> usize {
        let (i, j) = if i <= j { (i, j) } else { (j, i) };
        self.offset + j * (j + 1) / 2 + i
    }

    /// The variable as a matrix expression `X = Σ x_ij·(e_i e_jᵀ + e_j e_iᵀ)`.
    pub fn expr(&self) -> AffineMatrix {
        let n = self.n;
        let mut e = AffineMatrix::zeros(n, n);
        for j in 0..n {
            for i in 0..=j {
                let mut c = DMatrix::zeros(n, n);
                c[(i, j)] = 1.0;
                c[(j, i)] = 1.0;
                e.terms.insert(self.index(i, j), c);
            }
        }
        e
    }
}

impl MatrixVar {
    /// The shape `(rows, cols)`.
    pub fn shape(&self) -> (usize, usize) {
        (self.rows, self.cols)
    }

    /// Unknown index of entry `(i, j)` (column-major).
    fn index(&self, i: usize, j: usize) -> usize {
        self.offset + i + j * self.rows
    }

    /// The variable as a matrix expression `Y = Σ y_ij·e_i e_jᵀ`.
    pub fn expr(&self) -> AffineMatrix {
        let mut e = AffineMatrix::zeros(self.rows, self.cols);
        for j in 0..self.cols {
            for i in 0..self.rows {
                let mut c = DMatrix::zeros(self.rows, self.cols);
                c[(i, j)] = 1.0;
                e.terms.insert(self.index(i, j), c);
            }
        }
        e
    }
}

/// An affine matrix expression `C + Σ_k x_k·M_k` in the unknowns `x_k` of one problem.
#[derive(Debug, Clone, PartialEq)]
pub struct AffineMatrix {
    constant: DMatrix<f64>,
    terms: BTreeMap<usize, DMatrix<f64>>,
}

impl AffineMatrix {
    /// The constant expression `C`.
    pub fn constant(c: DMatrix<f64>) -> Self {
        Self {
            constant: c,
            terms: BTreeMap::new(),
        }
    }

    /// The `rows × cols` zero expression.
    pub fn zeros(rows: usize, cols: usize) -> Self {
        Self::constant(DMatrix::zeros(rows, cols))
    }

    /// The constant identity of order `n`.
    pub fn identity(n: usize) -> Self {
        Self::constant(DMatrix::identity(n, n))
    }

    /// `(rows, cols)`.
    pub fn shape(&self) -> (usize, usize) {
        self.constant.shape()
    }

    /// The constant term `C`.
    pub fn constant_term(&self) -> &DMatrix<f64> {
        &self.constant
    }

    /// Drops coefficient matrices that are exactly zero.
    fn prune(&mut self) {
        self.terms.retain(|_, m| m.iter().any(|&v| v != 0.0));
    }

    /// Applies `f` to the constant and every coefficient.
    fn map(&self, f: impl Fn(&DMatrix<f64>) -> DMatrix<f64>) -> Self {
        let mut e = Self {
            constant: f(&self.constant),
            terms: self.terms.iter().map(|(&k, m)| (k, f(m))).collect(),
        };
        e.prune();
        e
    }

    /// Checks that `other` has the same shape.
    fn same_shape(&self, other: &Self, operation: &str) -> Result<(), LmiError> {
        if self.shape() == other.shape() {
            Ok(())
        } else {
            Err(LmiError::DimensionMismatch {
                operation: operation.to_owned(),
                left: self.shape(),
                right: other.shape(),
            })
        }
    }

    /// `self + other` (same shape required).
    pub fn add(&self, other: &Self) -> Result<Self, LmiError> {
        self.same_shape(other, "add")?;
        Ok(self.add_scaled(other, 1.0))
    }

    /// `self − other` (same shape required).
    pub fn sub(&self, other: &Self) -> Result<Self, LmiError> {
        self.same_shape(other, "sub")?;
        Ok(self.add_scaled(other, -1.0))
    }

    /// `self + w·other` for operands of equal shape.
    fn add_scaled(&self, other: &Self, w: f64) -> Self {
        let mut e = self.clone();
        e.constant += &other.constant * w;
        for (&k, m) in &other.terms {
            let entry = e
                .terms
                .entry(k)
                .or_insert_with(|| DMatrix::zeros(m.nrows(), m.ncols()));
            *entry += m * w;
        }
        e.prune();
        e
    }

    /// `w·self`.
    pub fn scale(&self, w: f64) -> Self {
        self.map(|m| m * w)
    }

    /// `L·self` (`L` must have `self.rows()` columns).
    pub fn left_mul(&self, l: &DMatrix<f64>) -> Result<Self, LmiError> {
        if l.ncols() != self.shape().0 {
            return Err(LmiError::DimensionMismatch {
                operation: "left_mul".to_owned(),
                left: l.shape(),
                right: self.shape(),
            });
        }
        Ok(self.map(|m| l * m))
    }

    /// `self·R` (`R` must have `self.cols()` rows).
    pub fn right_mul(&self, r: &DMatrix<f64>) -> Result<Self, LmiError> {
        if r.nrows() != self.shape().1 {
            return Err(LmiError::DimensionMismatch {
                operation: "right_mul".to_owned(),
                left: self.shape(),
                right: r.shape(),
            });
        }
        Ok(self.map(|m| m * r))
    }

    /// `selfᵀ`.
    pub fn transpose(&self) -> Self {
        self.map(|m| m.transpose())
    }

    /// `self + selfᵀ` ("He(·)", e.g. `He(P·A) = AᵀP + P·A`); `self` must be square.
    pub fn he(&self) -> Result<Self, LmiError> {
        self.add(&self.transpose())
            .map_err(|_| LmiError::DimensionMismatch {
                operation: "he".to_owned(),
                left: self.shape(),
                right: (self.shape().1, self.shape().0),
            })
    }

    /// The block matrix `[[B₀₀, B₀₁, …], [B₁₀, …], …]`: every row must have the same
    /// number of blocks, blocks in one block-row the same height and blocks in one
    /// block-column the same width.
    pub fn block(rows: Vec<Vec<AffineMatrix>>) -> Result<Self, LmiError> {
        let Some(first) = rows.first() else {
            return Err(LmiError::BadBlockLayout("no block rows".to_owned()));
        };
        let ncols = first.len();
        if ncols == 0 {
            return Err(LmiError::BadBlockLayout("block row 0 is empty".to_owned()));
        }
        if let Some((r, row)) = rows.iter().enumerate().find(|(_, row)| row.len() != ncols) {
            return Err(LmiError::BadBlockLayout(format!(
                "block row {r} has {} blocks, block row 0 has {ncols}",
                row.len()
            )));
        }
        let heights: Vec<usize> = rows.iter().map(|row| row[0].shape().0).collect();
        let widths: Vec<usize> = first.iter().map(|b| b.shape().1).collect();
        for (r, row) in rows.iter().enumerate() {
            for (c, b) in row.iter().enumerate() {
                if b.shape() != (heights[r], widths[c]) {
                    return Err(LmiError::DimensionMismatch {
                        operation: format!("block ({r}, {c})"),
                        left: (heights[r], widths[c]),
                        right: b.shape(),
                    });
                }
            }
        }
        let (total_rows, total_cols) = (heights.iter().sum(), widths.iter().sum());
        let mut out = Self::zeros(total_rows, total_cols);
        let mut r0 = 0;
        for (r, row) in rows.iter().enumerate() {
            let mut c0 = 0;
            for (c, b) in row.iter().enumerate() {
                let (h, w) = (heights[r], widths[c]);
                out.constant
                    .view_mut((r0, c0), (h, w))
                    .copy_from(&b.constant);
                for (&k, m) in &b.terms {
                    out.terms
                        .entry(k)
                        .or_insert_with(|| DMatrix::zeros(total_rows, total_cols))
                        .view_mut((r0, c0), (h, w))
                        .copy_from(m);
                }
                c0 += w;
            }
            r0 += heights[r];
        }
        Ok(out)
    }

    /// Entry `(i, j)` as an affine scalar.
    pub fn entry(&self, i: usize, j: usize) -> Result<AffineScalar, LmiError> {
        let (rows, cols) = self.shape();
        if i >= rows || j >= cols {
            return Err(LmiError::DimensionMismatch {
                operation: format!("entry ({i}, {j})"),
                left: (rows, cols),
                right: (i + 1, j + 1),
            });
        }
        Ok(self.functional(|m| m[(i, j)]))
    }

    /// The trace (square expressions only).
    pub fn trace(&self) -> Result<AffineScalar, LmiError> {
        let (rows, cols) = self.shape();
        if rows != cols {
            return Err(LmiError::DimensionMismatch {
                operation: "trace".to_owned(),
                left: (rows, cols),
                right: (cols, rows),
            });
        }
        Ok(self.functional(|m| m.trace()))
    }

    /// The Frobenius inner product `⟨G, self⟩ = Σ G_ij·self_ij = trace(Gᵀ·self)`.
    pub fn dot(&self, g: &DMatrix<f64>) -> Result<AffineScalar, LmiError> {
        if g.shape() != self.shape() {
            return Err(LmiError::DimensionMismatch {
                operation: "dot".to_owned(),
                left: g.shape(),
                right: self.shape(),
            });
        }
        Ok(self.functional(|m| g.dot(m)))
    }

    /// Applies a linear functional to the constant and every coefficient.
    fn functional(&self, f: impl Fn(&DMatrix<f64>) -> f64) -> AffineScalar {
        let mut s = AffineScalar {
            constant: f(&self.constant),
            terms: self.terms.iter().map(|(&k, m)| (k, f(m))).collect(),
        };
        s.prune();
        s
    }

    /// Largest unknown index referred to, if any.
    fn max_index(&self) -> Option<usize> {
        self.terms.keys().next_back().copied()
    }

    /// Whether the constant and all coefficients are finite.
    fn is_finite(&self) -> bool {
        std::iter::once(&self.constant)
            .chain(self.terms.values())
            .all(|m| m.iter().all(|v| v.is_finite()))
    }
}

/// An affine scalar expression `c + Σ_k w_k·x_k`, for objectives and scalar constraints.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct AffineScalar {
    constant: f64,
    terms: BTreeMap<usize, f64>,
}

impl AffineScalar {
    /// The constant `c`.
    pub fn constant(c: f64) -> Self {
        Self {
            constant: c,
            terms: BTreeMap::new(),
        }
    }

    /// `trace(X)` of a symmetric variable.
    pub fn trace(x: &SymmetricVar) -> Self {
        Self {
            constant: 0.0,
            terms: (0..x.n).map(|i| (x.index(i, i), 1.0)).collect(),
        }
    }

    /// The constant term.
    pub fn constant_term(&self) -> f64 {
        self.constant
    }

    /// `self + other`.
    pub fn add(&self, other: &Self) -> Self {
        let mut s = self.clone();
        s.constant += other.constant;
        for (&k, &w) in &other.terms {
            *s.terms.entry(k).or_insert(0.0) += w;
        }
        s.prune();
        s
    }

    /// `self − other`.
    pub fn sub(&self, other: &Self) -> Self {
        self.add(&other.scale(-1.0))
    }

    /// `w·self`.
    pub fn scale(&self, w: f64) -> Self {
        let mut s = Self {
            constant: self.constant * w,
            terms: self.terms.iter().map(|(&k, &v)| (k, v * w)).collect(),
        };
        s.prune();
        s
    }

    /// Drops exactly-zero weights.
    fn prune(&mut self) {
        self.terms.retain(|_, w| *w != 0.0);
    }

    /// Largest unknown index referred to, if any.
    fn max_index(&self) -> Option<usize> {
        self.terms.keys().next_back().copied()
    }

    /// Whether the constant and all weights are finite.
    fn is_finite(&self) -> bool {
        self.constant.is_finite() && self.terms.values().all(|w| w.is_finite())
    }
}

impl From<ScalarVar> for AffineScalar {
    fn from(v: ScalarVar) -> Self {
        v.expr()
    }
}

/// What kind of constraint a [`ConstraintCheck`] describes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ConstraintKind {
    /// `F(x) ⪰ 0` with `F` of order `dim`.
    Psd {
        /// Order of the matrix.
        dim: usize,
    },
    /// `f(x) ≥ 0`.
    Nonnegative,
    /// `f(x) = 0`.
    Zero,
}

/// A stored constraint.
#[derive(Debug, Clone)]
enum Body {
    /// Symmetrised `F(x) ⪰ 0`.
    Psd(AffineMatrix),
    /// `f(x) ≥ 0`.
    Nonnegative(AffineScalar),
    /// `f(x) = 0`.
    Zero(AffineScalar),
}

/// A named constraint.
#[derive(Debug, Clone)]
struct Constraint {
    name: String,
    body: Body,
}

/// Objective direction.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
enum Sense {
    #[default]
    Minimize,
    Maximize,
}

/// An LMI problem: unknowns, constraints and a linear objective (zero by default, i.e.
/// a feasibility problem).
#[derive(Debug, Clone, Default)]
pub struct LmiProblem {
    /// One human-readable label per unknown, e.g. `P[0,1]`.
    labels: Vec<String>,
    constraints: Vec<Constraint>,
    objective: AffineScalar,
    sense: Sense,
}

impl LmiProblem {
    /// An empty problem.
    pub fn new() -> Self {
        Self::default()
    }

    /// Number of scalar unknowns so far.
    pub fn num_unknowns(&self) -> usize {
        self.labels.len()
    }

    /// Adds a scalar unknown.
    pub fn add_scalar(&mut self, name: &str) -> ScalarVar {
        let index = self.labels.len();
        self.labels.push(name.to_owned());
        ScalarVar { index }
    }

    /// Adds a symmetric `n × n` matrix variable (`n(n+1)/2` unknowns).
    pub fn add_symmetric(&mut self, name: &str, n: usize) -> SymmetricVar {
        let offset = self.labels.len();
        for j in 0..n {
            for i in 0..=j {
                self.labels.push(format!("{name}[{i},{j}]"));
            }
        }
        SymmetricVar { offset, n }
    }

    /// Adds a general `rows × cols` matrix variable (`rows·cols` unknowns).
    pub fn add_matrix(&mut self, name: &str, rows: usize, cols: usize) -> MatrixVar {
        let offset = self.labels.len();
        for j in 0..cols {
            for i in 0..rows {
                self.labels.push(format!("{name}[{i},{j}]"));
            }
        }
        MatrixVar { offset, rows, cols }
    }

    /// Checks that `max_index` refers to one of this problem's unknowns.
    fn check_indices(&self, name: &str, max_index: Option<usize>) -> Result<(), LmiError> {
        match max_index {
            Some(index) if index >= self.labels.len() => Err(LmiError::UnknownVariable {
                name: name.to_owned(),
                index,
                count: self.labels.len(),
            }),
            _ => Ok(()),
        }
    }

    /// Requires `expr ⪰ 0`. The expression must be square, finite and symmetric in its
    /// constant and in every coefficient (to 1e-12 relative to that matrix's largest
    /// entry); it is stored symmetrised.
    pub fn require_psd(&mut self, name: &str, expr: AffineMatrix) -> Result<(), LmiError> {
        let (rows, cols) = expr.shape();
        if rows != cols {
            return Err(LmiError::NotSquare {
                name: name.to_owned(),
                rows,
                cols,
            });
        }
        if rows == 0 {
            return Err(LmiError::EmptyConstraint(name.to_owned()));
        }
        self.check_indices(name, expr.max_index())?;
        if !expr.is_finite() {
            return Err(LmiError::NonFinite(name.to_owned()));
        }
        let parts = std::iter::once(("constant term".to_owned(), &expr.constant)).chain(
            expr.terms
                .iter()
                .map(|(&k, m)| (format!("coefficient of {}", self.labels[k]), m)),
        );
        for (part, m) in parts {
            let asymmetry = (m - m.transpose()).amax();
            if asymmetry > SYMMETRY_TOL * m.amax() {
                return Err(LmiError::NotSymmetric {
                    name: name.to_owned(),
                    part,
                    asymmetry,
                });
            }
        }
        let symmetric = expr.map(|m| (m + m.transpose()) * 0.5);
        self.constraints.push(Constraint {
            name: name.to_owned(),
            body: Body::Psd(symmetric),
        });
        Ok(())
    }

    /// Checks a scalar expression before storing it.
    fn check_scalar(&self, name: &str, expr: &AffineScalar) -> Result<(), LmiError> {
        self.check_indices(name, expr.max_index())?;
        if expr.is_finite() {
            Ok(())
        } else {
            Err(LmiError::NonFinite(name.to_owned()))
        }
    }

    /// Requires `expr ≥ 0`.
    pub fn require_nonneg(&mut self, name: &str, expr: AffineScalar) -> Result<(), LmiError> {
        self.check_scalar(name, &expr)?;
        self.constraints.push(Constraint {
            name: name.to_owned(),
            body: Body::Nonnegative(expr),
        });
        Ok(())
    }

    /// Requires `expr = 0`.
    pub fn require_zero(&mut self, name: &str, expr: AffineScalar) -> Result<(), LmiError> {
        self.check_scalar(name, &expr)?;
        self.constraints.push(Constraint {
            name: name.to_owned(),
            body: Body::Zero(expr),
        });
        Ok(())
    }

    /// Sets the objective to minimise (replacing any previous one).
    pub fn minimize(&mut self, objective: AffineScalar) -> Result<(), LmiError> {
        self.check_scalar("objective", &objective)?;
        self.objective = objective;
        self.sense = Sense::Minimize;
        Ok(())
    }

    /// Sets the objective to maximise (solved as minimising its negative; the reported
    /// [`LmiSolution::objective`] is the maximised value).
    pub fn maximize(&mut self, objective: AffineScalar) -> Result<(), LmiError> {
        self.minimize(objective)?;
        self.sense = Sense::Maximize;
        Ok(())
    }

    /// Assembles clarabel's `(q, A, b, cones)`.
    fn assemble(&self) -> (Vec<f64>, CscMatrix<f64>, Vec<f64>, Vec<SupportedConeT<f64>>) {
        let n = self.labels.len();
        let sign = match self.sense {
            Sense::Minimize => 1.0,
            Sense::Maximize => -1.0,
        };
        let mut q = vec![0.0; n];
        for (&k, &w) in &self.objective.terms {
            q[k] = sign * w;
        }
        let (mut rows, mut cols, mut vals) = (Vec::new(), Vec::new(), Vec::new());
        let mut b = Vec::new();
        let mut cones = Vec::with_capacity(self.constraints.len());
        // s = b − A·x: a row of the slack `c + Σ w_k x_k` gets b = c and A = −w.
        let mut push_row =
            |b: &mut Vec<f64>, c: f64, terms: &mut dyn Iterator<Item = (usize, f64)>| {
                let row = b.len();
                b.push(c);
                for (k, w) in terms {
                    if w != 0.0 {
                        rows.push(row);
                        cols.push(k);
                        vals.push(-w);
                    }
                }
            };
        for constraint in &self.constraints {
            match &constraint.body {
                Body::Nonnegative(s) | Body::Zero(s) => {
                    push_row(
                        &mut b,
                        s.constant,
                        &mut s.terms.iter().map(|(&k, &w)| (k, w)),
                    );
                    cones.push(if matches!(constraint.body, Body::Zero(_)) {
                        SupportedConeT::ZeroConeT(1)
                    } else {
                        SupportedConeT::NonnegativeConeT(1)
                    });
                }
                Body::Psd(m) => {
                    let d = m.shape().0;
                    // Upper triangle, column-major, off-diagonals scaled by √2.
                    for j in 0..d {
                        for i in 0..=j {
                            let w = if i == j {
                                1.0
                            } else {
                                std::f64::consts::SQRT_2
                            };
                            push_row(
                                &mut b,
                                w * m.constant[(i, j)],
                                &mut m.terms.iter().map(|(&k, c)| (k, w * c[(i, j)])),
                            );
                        }
                    }
                    cones.push(SupportedConeT::PSDTriangleConeT(d));
                }
            }
        }
        let a = CscMatrix::new_from_triplets(b.len(), n, rows, cols, vals);
        (q, a, b, cones)
    }

    /// Solves the problem with clarabel.
    ///
    /// Every solver outcome, including infeasibility, numerical trouble and an internal
    /// panic of the solver, is an [`LmiStatus`] in the returned solution; `Err` means
    /// the problem could not be handed to clarabel at all (no unknowns, invalid options,
    /// or clarabel rejected the data).
    pub fn solve(&self, options: &SolveOptions) -> Result<LmiSolution, LmiError> {
        let n = self.labels.len();
        if n == 0 {
            return Err(LmiError::NoUnknowns);
        }
        options.validate()?;
        let (q, a, b, cones) = self.assemble();
        let p = CscMatrix::zeros((n, n));
        let settings = DefaultSettings {
            verbose: options.verbose,
            max_iter: options.max_iter,
            time_limit: options.time_limit.unwrap_or(f64::INFINITY),
            tol_gap_abs: options.tol_gap_abs,
            tol_gap_rel: options.tol_gap_rel,
            tol_feas: options.tol_feas,
            ..DefaultSettings::default()
        };
        let run = quiet_panics(|| {
            catch_unwind(AssertUnwindSafe(|| {
                DefaultSolver::new(&p, &q, &a, &b, &cones, settings).map(|mut solver| {
                    solver.solve();
                    solver.solution
                })
            }))
        });
        let solution = match run {
            Ok(Ok(solution)) => solution,
            Ok(Err(e)) => return Err(LmiError::Solver(e.to_string())),
            Err(payload) => {
                let message = payload
                    .downcast_ref::<&str>()
                    .map(|s| (*s).to_owned())
                    .or_else(|| payload.downcast_ref::<String>().cloned())
                    .unwrap_or_else(|| "unknown panic".to_owned());
                return Ok(LmiSolution {
                    status: LmiStatus::SolverPanicked,
                    message: format!("clarabel panicked: {message}"),
                    objective: f64::NAN,
                    iterations: 0,
                    solve_time: 0.0,
                    values: vec![f64::NAN; n],
                    primal_residual: f64::NAN,
                    dual_residual: f64::NAN,
                });
            }
        };
        let status = LmiStatus::from(solution.status);
        let mut out = LmiSolution {
            status,
            message: format!("{status} (clarabel: {:?})", solution.status),
            objective: f64::NAN,
            iterations: solution.iterations,
            solve_time: solution.solve_time,
            values: solution.x,
            primal_residual: solution.r_prim,
            dual_residual: solution.r_dual,
        };
        out.objective = out.evaluate_scalar(&self.objective);
        Ok(out)
    }
}

/// Solver options (a subset of clarabel's settings; the defaults are clarabel's).
#[derive(Debug, Clone, PartialEq)]
pub struct SolveOptions {
    /// Print clarabel's iteration log.
    pub verbose: bool,
    /// Iteration limit.
    pub max_iter: u32,
    /// Wall-clock limit in seconds (`None`: unlimited).
    pub time_limit: Option<f64>,
    /// Absolute duality-gap tolerance.
    pub tol_gap_abs: f64,
    /// Relative duality-gap tolerance.
    pub tol_gap_rel: f64,
    /// Primal/dual feasibility tolerance.
    pub tol_feas: f64,
}

impl SolveOptions {
    /// Checks that tolerances are positive and finite and the time limit positive.
    pub fn validate(&self) -> Result<(), LmiError> {
        let tolerances = [
            ("tol_gap_abs", self.tol_gap_abs),
            ("tol_gap_rel", self.tol_gap_rel),
            ("tol_feas", self.tol_feas),
        ];
        for (field, v) in tolerances {
            if !(v.is_finite() && v > 0.0) {
                return Err(LmiError::InvalidOptions(format!(
                    "{field} must be positive and finite, got {v}"
                )));
            }
        }
        match self.time_limit {
            Some(t) if t.is_nan() || t <= 0.0 => Err(LmiError::InvalidOptions(format!(
                "time_limit must be positive, got {t}"
            ))),
            _ => Ok(()),
        }
    }
}

impl Default for SolveOptions {
    fn default() -> Self {
        Self {
            verbose: false,
            max_iter: 200,
            time_limit: None,
            tol_gap_abs: 1e-8,
            tol_gap_rel: 1e-8,
            tol_feas: 1e-8,
        }
    }
}

/// Outcome of a solve (clarabel's `SolverStatus`, named for LMI users).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LmiStatus {
    /// Solved to the requested tolerances.
    Solved,
    /// Solved to clarabel's reduced tolerances.
    AlmostSolved,
    /// The constraints cannot all hold (clarabel: primal infeasible).
    Infeasible,
    /// Infeasible to reduced tolerances.
    AlmostInfeasible,
    /// The objective is unbounded over the constraints (clarabel: dual infeasible).
    Unbounded,
    /// Unbounded to reduced tolerances.
    AlmostUnbounded,
    /// The iteration limit was reached.
    MaxIterations,
    /// The time limit was reached.
    MaxTime,
    /// The solver hit a numerical error.
    NumericalError,
    /// The solver stopped making progress.
    InsufficientProgress,
    /// The solver did not run or was interrupted.
    Unsolved,
    /// clarabel panicked (caught); see [`LmiSolution::message`].
    SolverPanicked,
}

impl LmiStatus {
    /// `Solved` or `AlmostSolved`.
    pub fn is_solved(self) -> bool {
        matches!(self, Self::Solved | Self::AlmostSolved)
    }

    /// `Infeasible` or `AlmostInfeasible`.
    pub fn is_infeasible(self) -> bool {
        matches!(self, Self::Infeasible | Self::AlmostInfeasible)
    }

    /// A one-line description.
    pub fn description(self) -> &'static str {
        match self {
            Self::Solved => "solved",
            Self::AlmostSolved => "solved to reduced accuracy",
            Self::Infeasible => "infeasible: the constraints cannot all hold",
            Self::AlmostInfeasible => "infeasible (reduced accuracy)",
            Self::Unbounded => "unbounded: the objective has no finite optimum",
            Self::AlmostUnbounded => "unbounded (reduced accuracy)",
            Self::MaxIterations => "iteration limit reached",
            Self::MaxTime => "time limit reached",
            Self::NumericalError => "numerical error in the solver",
            Self::InsufficientProgress => "solver made insufficient progress",
            Self::Unsolved => "not solved",
            Self::SolverPanicked => "the solver panicked",
        }
    }
}

impl fmt::Display for LmiStatus {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.description())
    }
}

impl From<SolverStatus> for LmiStatus {
    fn from(s: SolverStatus) -> Self {
        match s {
            SolverStatus::Solved => Self::Solved,
            SolverStatus::AlmostSolved => Self::AlmostSolved,
            SolverStatus::PrimalInfeasible => Self::Infeasible,
            SolverStatus::AlmostPrimalInfeasible => Self::AlmostInfeasible,
            SolverStatus::DualInfeasible => Self::Unbounded,
            SolverStatus::AlmostDualInfeasible => Self::AlmostUnbounded,
            SolverStatus::MaxIterations => Self::MaxIterations,
            SolverStatus::MaxTime => Self::MaxTime,
            SolverStatus::NumericalError => Self::NumericalError,
            SolverStatus::InsufficientProgress => Self::InsufficientProgress,
            SolverStatus::Unsolved | SolverStatus::CallbackTerminated => Self::Unsolved,
        }
    }
}

/// The result of [`LmiProblem::solve`].
#[derive(Debug, Clone, PartialEq)]
pub struct LmiSolution {
    /// Outcome.
    pub status: LmiStatus,
    /// Readable outcome, including clarabel's own status name.
    pub message: String,
    /// The objective (in the problem's own sense) evaluated at [`Self::values`].
    pub objective: f64,
    /// Interior-point iterations.
    pub iterations: u32,
    /// Solve time in seconds, as measured by clarabel.
    pub solve_time: f64,
    /// The unknowns (for an infeasible problem: clarabel's certificate data, not a
    /// solution).
    pub values: Vec<f64>,
    /// clarabel's final primal residual.
    pub primal_residual: f64,
    /// clarabel's final dual residual.
    pub dual_residual: f64,
}

/// Independent re-verification of one constraint at a solution.
#[derive(Debug, Clone, PartialEq)]
pub struct ConstraintCheck {
    /// The constraint's name.
    pub name: String,
    /// Its kind.
    pub kind: ConstraintKind,
    /// How well it holds: the minimum eigenvalue of `F(x)` for `F(x) ⪰ 0`, `f(x)` for
    /// `f(x) ≥ 0`, `−|f(x)|` for `f(x) = 0`. Non-negative means satisfied; NaN if the
    /// evaluation is not finite.
    pub margin: f64,
}

impl ConstraintCheck {
    /// Whether the constraint holds up to `tol` (`margin ≥ −tol`; false for NaN).
    pub fn satisfied(&self, tol: f64) -> bool {
        self.margin >= -tol
    }
}

impl LmiSolution {
    /// Value of unknown `k` (NaN for an index this solution does not have).
    fn value(&self, k: usize) -> f64 {
        self.values.get(k).copied().unwrap_or(f64::NAN)
    }

    /// Value of a scalar variable.
    pub fn value_of_scalar(&self, v: &ScalarVar) -> f64 {
        self.value(v.index)
    }

    /// Value of a symmetric matrix variable.
    pub fn value_of_symmetric(&self, v: &SymmetricVar) -> DMatrix<f64> {
        DMatrix::from_fn(v.n, v.n, |i, j| self.value(v.index(i, j)))
    }

    /// Value of a general matrix variable.
    pub fn value_of_matrix(&self, v: &MatrixVar) -> DMatrix<f64> {
        DMatrix::from_fn(v.rows, v.cols, |i, j| self.value(v.index(i, j)))
    }

    /// Value of an affine matrix expression (NaN entries if it refers to unknowns this
    /// solution does not have).
    pub fn evaluate(&self, e: &AffineMatrix) -> DMatrix<f64> {
        let mut out = e.constant.clone();
        for (&k, m) in &e.terms {
            out += m * self.value(k);
        }
        out
    }

    /// Value of an affine scalar expression.
    pub fn evaluate_scalar(&self, e: &AffineScalar) -> f64 {
        e.terms
            .iter()
            .fold(e.constant, |acc, (&k, &w)| acc + w * self.value(k))
    }

    /// Re-verifies every constraint of `problem` at these values, independently of the
    /// solver: each constraint is evaluated from its own data and, for PSD constraints,
    /// its minimum eigenvalue computed with nalgebra's `SymmetricEigen`.
    pub fn check(&self, problem: &LmiProblem) -> Vec<ConstraintCheck> {
        problem
            .constraints
            .iter()
            .map(|c| {
                let (kind, margin) = match &c.body {
                    Body::Psd(m) => {
                        let value = self.evaluate(m);
                        (
                            ConstraintKind::Psd { dim: value.nrows() },
                            min_eigenvalue(value),
                        )
                    }
                    Body::Nonnegative(s) => (ConstraintKind::Nonnegative, self.evaluate_scalar(s)),
                    Body::Zero(s) => (ConstraintKind::Zero, -self.evaluate_scalar(s).abs()),
                };
                ConstraintCheck {
                    name: c.name.clone(),
                    kind,
                    margin,
                }
            })
            .collect()
    }
}

/// Smallest eigenvalue of the symmetric part of `m` (NaN if `m` is not finite or the
/// eigensolver does not converge).
fn min_eigenvalue(m: DMatrix<f64>) -> f64 {
    if !m.iter().all(|v| v.is_finite()) {
        return f64::NAN;
    }
    let n = m.nrows();
    let sym = (&m + m.transpose()) * 0.5;
    nalgebra::SymmetricEigen::try_new(sym, f64::EPSILON, 1000 + 100 * n * n)
        .map_or(f64::NAN, |e| e.eigenvalues.min())
}

thread_local! {
    /// Set while this thread runs clarabel, whose panics become [`LmiStatus::SolverPanicked`].
    static IN_SOLVER: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
}

/// Runs `f` with the default panic message suppressed on this thread: a panic inside the
/// solver is caught and reported as a status, so printing a backtrace for it would only
/// alarm the user. The hook is installed once and defers to the previous hook elsewhere,
/// so it is safe with solves on several threads.
fn quiet_panics<T>(f: impl FnOnce() -> T) -> T {
    static INSTALL: std::sync::Once = std::sync::Once::new();
    INSTALL.call_once(|| {
        let previous = std::panic::take_hook();
        std::panic::set_hook(Box::new(move |info| {
            if !IN_SOLVER.with(std::cell::Cell::get) {
                previous(info);
            }
        }));
    });
    IN_SOLVER.with(|flag| flag.set(true));
    let result = f();
    IN_SOLVER.with(|flag| flag.set(false));
    result
}
