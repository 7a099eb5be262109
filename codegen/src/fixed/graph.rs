//! The program as a hash-consed DAG of real-valued operations.
//!
//! Variables are resolved (a binding shadows earlier names, as in [`Program::eval`]),
//! identical subexpressions become one node, constant subtrees are folded into constants
//! with a sound radius (the exact real value and the f64 value both lie within it),
//! `sat` becomes `clamp`, division by a constant becomes multiplication by its reciprocal,
//! and every state update becomes `clamp(update, lo, hi)`. Each node remembers the first
//! program item and source expression it came from, for error messages.
//!
//! A program's named constants are constant nodes that carry their name ([`NamedRef`]):
//! two constants of equal value but different names stay two nodes, and folding keeps the
//! name through a negation, so that the lowered value holding a gain can be found by the
//! gain's name rather than by its magnitude.

use std::collections::{BTreeMap, BTreeSet};

use model_spec::expr::{Expr, Func};
use model_spec::interval::Interval;

use super::CompileError;
use crate::program::{InputKind, NamedRef, Program};

/// Index of a node in [`Graph::nodes`].
pub(crate) type NodeId = usize;

/// A real-valued operation.
#[derive(Clone, Debug, PartialEq)]
pub(crate) enum Node {
    Input(usize),
    State(usize),
    /// A constant known to lie in `[value - radius, value + radius]`; `name` when it is
    /// (the negation of) one of the program's named constants.
    Const {
        value: f64,
        radius: f64,
        name: Option<NamedRef>,
    },
    Neg(NodeId),
    Add(NodeId, NodeId),
    Sub(NodeId, NodeId),
    Mul(NodeId, NodeId),
    Div(NodeId, NodeId),
    /// `a^n` with `n >= 2` (the graph also holds `a^k` for every `2 <= k < n`).
    Pow(NodeId, u32),
    Abs(NodeId),
    Min(NodeId, NodeId),
    Max(NodeId, NodeId),
    Clamp(NodeId, NodeId, NodeId),
    Sin(NodeId),
    Cos(NodeId),
    Tan(NodeId),
    Sqrt(NodeId),
    Atan2(NodeId, NodeId),
}

impl Node {
    pub(crate) fn children(&self) -> Vec<NodeId> {
        match *self {
            Node::Input(_) | Node::State(_) | Node::Const { .. } => Vec::new(),
            Node::Neg(a)
            | Node::Pow(a, _)
            | Node::Abs(a)
            | Node::Sin(a)
            | Node::Cos(a)
            | Node::Tan(a)
            | Node::Sqrt(a) => vec![a],
            Node::Add(a, b)
            | Node::Sub(a, b)
            | Node::Mul(a, b)
            | Node::Div(a, b)
            | Node::Min(a, b)
            | Node::Max(a, b)
            | Node::Atan2(a, b) => vec![a, b],
            Node::Clamp(a, b, c) => vec![a, b, c],
        }
    }
}

/// Where a node first appeared.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Origin {
    /// The program item: a binding or output name, or `state'` for an update.
    pub item: String,
    /// The source expression (printed with `Expr`'s `Display`).
    pub expr: String,
}

/// The DAG with the roots of every program item.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Graph {
    pub nodes: Vec<Node>,
    pub origins: Vec<Origin>,
    /// The states each node depends on.
    pub state_deps: Vec<BTreeSet<usize>>,
    /// Root of each binding, in program order.
    pub bindings: Vec<NodeId>,
    /// Root of each output.
    pub outputs: Vec<NodeId>,
    /// Per state: the update expression (before clamping) and the clamped next value.
    pub updates: Vec<Option<(NodeId, NodeId)>>,
    keys: BTreeMap<String, NodeId>,
}

/// Whether `name` is usable as a Rust identifier in the emitted module.
pub(crate) fn is_identifier(name: &str) -> bool {
    let mut chars = name.chars();
    let Some(first) = chars.next() else {
        return false;
    };
    (first.is_ascii_alphabetic() || first == '_')
        && chars.all(|c| c.is_ascii_alphanumeric() || c == '_')
        && name != "_"
}

impl Graph {
    /// Builds the graph, validating the program's structure.
    pub(crate) fn build(program: &Program) -> Result<Graph, CompileError> {
        let invalid = |reason: String| CompileError::InvalidProgram {
            program: program.name.clone(),
            reason,
        };
        if !is_identifier(&program.name) {
            return Err(invalid(format!(
                "module name '{}' is not an identifier",
                program.name
            )));
        }
        // Constants, inputs and states share the expression namespace; outputs have their
        // own.
        let mut seen = BTreeSet::new();
        let signals = program.constants.iter().map(|c| ("variable", &c.name));
        let signals = signals.chain(program.inputs.iter().map(|i| ("variable", &i.name)));
        let signals = signals.chain(program.states.iter().map(|s| ("variable", &s.name)));
        let signals = signals.chain(program.outputs.iter().map(|o| ("output", &o.name)));
        for (kind, name) in signals {
            if !is_identifier(name) {
                return Err(invalid(format!("'{name}' is not an identifier")));
            }
            if !seen.insert((kind, name.clone())) {
                return Err(invalid(format!("{kind} '{name}' is declared twice")));
            }
        }
        for binding in &program.bindings {
            if !is_identifier(&binding.name) {
                return Err(invalid(format!("'{}' is not an identifier", binding.name)));
            }
        }
        for input in &program.inputs {
            let range = input.range;
            if !(range.is_finite() && range.lo <= range.hi) {
                return Err(invalid(format!(
                    "input '{}' has no finite range: {range}",
                    input.name
                )));
            }
            if let InputKind::RawCode { bits, .. } = input.kind
                && bits != 16
                && bits != 32
            {
                return Err(invalid(format!(
                    "raw input '{}' is {bits} bits wide (16 or 32 only)",
                    input.name
                )));
            }
        }
        for state in &program.states {
            let range = state.range;
            if state.bits != 16 && state.bits != 32 {
                return Err(invalid(format!(
                    "state '{}' is {} bits wide (16 or 32 only)",
                    state.name, state.bits
                )));
            }
            if !(range.is_finite() && range.lo <= range.hi && state.initial.is_finite()) {
                return Err(invalid(format!(
                    "state '{}' has no finite range or initial value",
                    state.name
                )));
            }
        }

        let mut graph = Graph {
            nodes: Vec::new(),
            origins: Vec::new(),
            state_deps: Vec::new(),
            bindings: Vec::new(),
            outputs: Vec::new(),
            updates: vec![None; program.states.len()],
            keys: BTreeMap::new(),
        };
        for constant in &program.constants {
            if !constant.value.is_finite() {
                return Err(invalid(format!(
                    "constant '{}' is not finite: {}",
                    constant.name, constant.value
                )));
            }
        }
        // Constants are interned where they are first used (see `build_expr`), so that
        // each node's origin is the program item that first needs it.
        let mut env: Vec<(String, NodeId)> = Vec::new();
        for (index, input) in program.inputs.iter().enumerate() {
            let origin = Origin {
                item: input.name.clone(),
                expr: input.name.clone(),
            };
            let id = graph.intern(Node::Input(index), &origin);
            env.push((input.name.clone(), id));
        }
        for (index, state) in program.states.iter().enumerate() {
            let origin = Origin {
                item: state.name.clone(),
                expr: state.name.clone(),
            };
            let id = graph.intern(Node::State(index), &origin);
            env.push((state.name.clone(), id));
        }
        for binding in &program.bindings {
            let id = graph.expr(program, &binding.name, &binding.expr, &env)?;
            graph.bindings.push(id);
            env.push((binding.name.clone(), id));
        }
        for output in &program.outputs {
            let id = graph.expr(program, &output.name, &output.expr, &env)?;
            graph.outputs.push(id);
        }
        for update in &program.updates {
            let Some(index) = program.states.iter().position(|s| s.name == update.state) else {
                return Err(invalid(format!(
                    "update of unknown state '{}'",
                    update.state
                )));
            };
            if graph.updates[index].is_some() {
                return Err(invalid(format!(
                    "state '{}' is updated twice",
                    update.state
                )));
            }
            let item = format!("{}'", update.state);
            let value = graph.expr(program, &item, &update.expr, &env)?;
            let range = program.states[index].range;
            let origin = Origin {
                item: item.clone(),
                expr: format!("clamp({}, {}, {})", update.expr, range.lo, range.hi),
            };
            let lo = graph.constant(range.lo, 0.0, &origin);
            let hi = graph.constant(range.hi, 0.0, &origin);
            let clamped = graph.intern(Node::Clamp(value, lo, hi), &origin);
            graph.updates[index] = Some((value, clamped));
        }
        Ok(graph)
    }

    fn constant(&mut self, value: f64, radius: f64, origin: &Origin) -> NodeId {
        self.named_constant(value, radius, None, origin)
    }

    fn named_constant(
        &mut self,
        value: f64,
        radius: f64,
        name: Option<NamedRef>,
        origin: &Origin,
    ) -> NodeId {
        // Normalize -0 to +0 so that equal constants share a node.
        let value = if value == 0.0 { 0.0 } else { value };
        self.intern(
            Node::Const {
                value,
                radius,
                name,
            },
            origin,
        )
    }

    fn intern(&mut self, node: Node, origin: &Origin) -> NodeId {
        let key = format!("{node:?}");
        if let Some(&id) = self.keys.get(&key) {
            return id;
        }
        let mut deps = BTreeSet::new();
        if let Node::State(index) = node {
            deps.insert(index);
        }
        for child in node.children() {
            deps.extend(self.state_deps[child].iter().copied());
        }
        let id = self.nodes.len();
        self.nodes.push(node);
        self.origins.push(origin.clone());
        self.state_deps.push(deps);
        self.keys.insert(key, id);
        id
    }

    /// The constant a node stands for, if it is one.
    pub(crate) fn as_const(&self, id: NodeId) -> Option<(f64, f64)> {
        match self.nodes[id] {
            Node::Const { value, radius, .. } => Some((value, radius)),
            _ => None,
        }
    }

    /// The named constant a node holds, if it is one (or its negation).
    pub(crate) fn constant_name(&self, id: NodeId) -> Option<&NamedRef> {
        match &self.nodes[id] {
            Node::Const { name, .. } => name.as_ref(),
            _ => None,
        }
    }

    fn exact_const(&self, id: NodeId) -> Option<f64> {
        match self.as_const(id) {
            Some((value, 0.0)) => Some(value),
            _ => None,
        }
    }

    /// Looks up an existing node (used for the powers `a^k` a power node implies).
    pub(crate) fn find(&self, node: &Node) -> Option<NodeId> {
        self.keys.get(&format!("{node:?}")).copied()
    }

    fn expr(
        &mut self,
        program: &Program,
        item: &str,
        expr: &Expr,
        env: &[(String, NodeId)],
    ) -> Result<NodeId, CompileError> {
        if expr.depth() > 2000 {
            return Err(CompileError::InvalidProgram {
                program: program.name.clone(),
                reason: format!("{item}: expression nested too deeply"),
            });
        }
        self.build_expr(program, item, expr, env)
    }

    fn build_expr(
        &mut self,
        program: &Program,
        item: &str,
        expr: &Expr,
        env: &[(String, NodeId)],
    ) -> Result<NodeId, CompileError> {
        let origin = Origin {
            item: item.to_string(),
            expr: expr.to_string(),
        };
        let sub = |graph: &mut Graph, e: &Expr| graph.build_expr(program, item, e, env);
        let node = match expr {
            Expr::Num(value) => {
                if !value.is_finite() {
                    return Err(CompileError::InvalidProgram {
                        program: program.name.clone(),
                        reason: format!("{item}: non-finite literal in `{expr}`"),
                    });
                }
                return Ok(self.constant(*value, 0.0, &origin));
            }
            Expr::Var(name) => {
                if let Some((_, id)) = env.iter().rev().find(|(n, _)| n == name) {
                    return Ok(*id);
                }
                let Some(constant) = program.constants.iter().find(|c| &c.name == name) else {
                    return Err(CompileError::InvalidProgram {
                        program: program.name.clone(),
                        reason: format!("{item}: unknown variable '{name}' in `{expr}`"),
                    });
                };
                let name = NamedRef {
                    name: constant.name.clone(),
                    negated: false,
                };
                return Ok(self.named_constant(constant.value, 0.0, Some(name), &origin));
            }
            Expr::Neg(a) => Node::Neg(sub(self, a)?),
            Expr::Add(a, b) => Node::Add(sub(self, a)?, sub(self, b)?),
            Expr::Sub(a, b) => Node::Sub(sub(self, a)?, sub(self, b)?),
            Expr::Mul(a, b) => Node::Mul(sub(self, a)?, sub(self, b)?),
            Expr::Div(a, b) => Node::Div(sub(self, a)?, sub(self, b)?),
            Expr::Pow(a, n) => {
                let base = sub(self, a)?;
                return self.power(program, item, base, *n, &origin);
            }
            Expr::Call(func, args) => {
                if args.len() != func.arity() {
                    return Err(CompileError::InvalidProgram {
                        program: program.name.clone(),
                        reason: format!(
                            "{item}: {func} takes {} arguments, got {} in `{expr}`",
                            func.arity(),
                            args.len()
                        ),
                    });
                }
                let mut ids = Vec::with_capacity(args.len());
                for arg in args {
                    ids.push(sub(self, arg)?);
                }
                match (func, ids.as_slice()) {
                    (Func::Sin, &[x]) => Node::Sin(x),
                    (Func::Cos, &[x]) => Node::Cos(x),
                    (Func::Tan, &[x]) => Node::Tan(x),
                    (Func::Sqrt, &[x]) => Node::Sqrt(x),
                    (Func::Abs, &[x]) => Node::Abs(x),
                    (Func::Atan2, &[y, x]) => Node::Atan2(y, x),
                    (Func::Min, &[a, b]) => Node::Min(a, b),
                    (Func::Max, &[a, b]) => Node::Max(a, b),
                    (Func::Clamp, &[x, lo, hi]) => Node::Clamp(x, lo, hi),
                    (Func::Sat, &[x, limit]) => {
                        let neg = self.make(program, item, Node::Neg(limit), &origin)?;
                        Node::Clamp(x, neg, limit)
                    }
                    _ => {
                        return Err(CompileError::InvalidProgram {
                            program: program.name.clone(),
                            reason: format!("{item}: malformed call `{expr}`"),
                        });
                    }
                }
            }
        };
        self.make(program, item, node, &origin)
    }

    fn power(
        &mut self,
        program: &Program,
        item: &str,
        base: NodeId,
        n: i32,
        origin: &Origin,
    ) -> Result<NodeId, CompileError> {
        if n == 0 {
            return Ok(self.constant(1.0, 0.0, origin));
        }
        if n == 1 {
            return Ok(base);
        }
        let magnitude = n.unsigned_abs();
        if magnitude > 64 {
            return Err(CompileError::Unsupported {
                program: program.name.clone(),
                item: item.to_string(),
                expr: origin.expr.clone(),
                reason: format!("power {n} is beyond the supported |n| <= 64"),
            });
        }
        let mut last = base;
        for k in 2..=magnitude {
            last = self.make(program, item, Node::Pow(base, k), origin)?;
        }
        if n > 0 {
            Ok(last)
        } else {
            let one = self.constant(1.0, 0.0, origin);
            self.make(program, item, Node::Div(one, last), origin)
        }
    }

    /// Interns a node after folding constants and trivial identities.
    fn make(
        &mut self,
        program: &Program,
        item: &str,
        node: Node,
        origin: &Origin,
    ) -> Result<NodeId, CompileError> {
        let children = node.children();
        if !children.is_empty() && children.iter().all(|&c| self.as_const(c).is_some()) {
            let value = self
                .fold(&node)
                .map_err(|reason| CompileError::Unsupported {
                    program: program.name.clone(),
                    item: item.to_string(),
                    expr: origin.expr.clone(),
                    reason,
                })?;
            if !value.is_finite() {
                return Err(CompileError::RangeTooWide {
                    program: program.name.clone(),
                    item: item.to_string(),
                    expr: origin.expr.clone(),
                    range: value,
                });
            }
            let mid = value.mid();
            let radius = (value.hi - mid).max(mid - value.lo).next_up();
            let radius = if value.lo == value.hi { 0.0 } else { radius };
            // A negated named constant is still that constant, negated (exactly: negation
            // is exact in f64 and in every fixed-point format).
            let name = match &node {
                Node::Neg(a) => self.constant_name(*a).map(NamedRef::negate),
                _ => None,
            };
            return Ok(self.named_constant(mid, radius, name, origin));
        }
        let node = match node {
            Node::Mul(a, b)
                if self.exact_const(a) == Some(0.0) || self.exact_const(b) == Some(0.0) =>
            {
                return Ok(self.constant(0.0, 0.0, origin));
            }
            Node::Mul(a, b) if self.exact_const(a) == Some(1.0) => return Ok(b),
            Node::Mul(a, b) if self.exact_const(b) == Some(1.0) => return Ok(a),
            // Double-angle forms: one table lookup instead of a product of two, which
            // halves to quarters the table error these products carry (the rest-state
            // dynamics are full of sin θ·cos θ and cos² θ).
            Node::Mul(a, b) if self.sin_cos_pair(a, b).is_some() => {
                let angle = self.sin_cos_pair(a, b).unwrap_or(a);
                let sine = self.double_angle(program, item, angle, false, origin)?;
                let half = self.constant(0.5, 0.0, origin);
                return self.make(program, item, Node::Mul(half, sine), origin);
            }
            Node::Pow(a, 2) if matches!(self.nodes[a], Node::Sin(_) | Node::Cos(_)) => {
                let (angle, sign) = match self.nodes[a] {
                    Node::Sin(u) => (u, -1.0),
                    Node::Cos(u) => (u, 1.0),
                    _ => return Ok(self.intern(node, origin)),
                };
                // sin²u = (1 − cos 2u)/2, cos²u = (1 + cos 2u)/2.
                let cosine = self.double_angle(program, item, angle, true, origin)?;
                let k = self.constant(0.5 * sign, 0.0, origin);
                let scaled = self.make(program, item, Node::Mul(k, cosine), origin)?;
                let half = self.constant(0.5, 0.0, origin);
                return self.make(program, item, Node::Add(half, scaled), origin);
            }
            Node::Add(a, b) if self.exact_const(a) == Some(0.0) => return Ok(b),
            Node::Add(a, b) | Node::Sub(a, b) if self.exact_const(b) == Some(0.0) => return Ok(a),
            Node::Neg(a) => match self.nodes[a] {
                Node::Neg(inner) => return Ok(inner),
                _ => Node::Neg(a),
            },
            Node::Atan2(y, x) => {
                // atan2(k·a, k·b) = atan2(a, b) for k > 0: dropping a common positive
                // factor keeps exact (integer) arguments exact.
                let (ky, core_y) = self.scaled(y);
                let (kx, core_x) = self.scaled(x);
                if ky.abs() == kx.abs() && ky != 0.0 && (core_y != y || core_x != x) {
                    let y = self.signed(program, item, ky, core_y, origin)?;
                    let x = self.signed(program, item, kx, core_x, origin)?;
                    Node::Atan2(y, x)
                } else {
                    Node::Atan2(y, x)
                }
            }
            Node::Div(a, b) => match self.as_const(b) {
                Some((value, radius)) => {
                    let divisor = Interval {
                        lo: value - radius,
                        hi: value + radius,
                    };
                    let reciprocal = Interval::point(1.0).div(divisor).map_err(|_| {
                        CompileError::DivisorMayContainZero {
                            program: program.name.clone(),
                            item: item.to_string(),
                            expr: origin.expr.clone(),
                            range: divisor,
                        }
                    })?;
                    let mid = reciprocal.mid();
                    let radius = (reciprocal.hi - mid).max(mid - reciprocal.lo).next_up();
                    let k = self.constant(mid, radius, origin);
                    Node::Mul(a, k)
                }
                None => Node::Div(a, b),
            },
            other => other,
        };
        Ok(self.intern(node, origin))
    }

    /// `u` when `{a, b}` is `{sin u, cos u}`.
    fn sin_cos_pair(&self, a: NodeId, b: NodeId) -> Option<NodeId> {
        match (&self.nodes[a], &self.nodes[b]) {
            (Node::Sin(u), Node::Cos(v)) | (Node::Cos(u), Node::Sin(v)) if u == v => Some(*u),
            _ => None,
        }
    }

    /// `sin(2u)` or `cos(2u)`.
    fn double_angle(
        &mut self,
        program: &Program,
        item: &str,
        u: NodeId,
        cosine: bool,
        origin: &Origin,
    ) -> Result<NodeId, CompileError> {
        let two = self.constant(2.0, 0.0, origin);
        let angle = self.make(program, item, Node::Mul(two, u), origin)?;
        let node = if cosine {
            Node::Cos(angle)
        } else {
            Node::Sin(angle)
        };
        self.make(program, item, node, origin)
    }

    /// Splits a node into an exact constant factor and the rest: `k·a` and `-(k·a)`.
    fn scaled(&self, id: NodeId) -> (f64, NodeId) {
        match self.nodes[id] {
            Node::Neg(a) => {
                let (k, core) = self.scaled(a);
                (-k, core)
            }
            Node::Mul(a, b) => match (self.exact_const(a), self.exact_const(b)) {
                (Some(k), None) => {
                    let (inner, core) = self.scaled(b);
                    (k * inner, core)
                }
                (None, Some(k)) => {
                    let (inner, core) = self.scaled(a);
                    (k * inner, core)
                }
                _ => (1.0, id),
            },
            _ => (1.0, id),
        }
    }

    /// `core` or `-core` by the sign of `k`.
    fn signed(
        &mut self,
        program: &Program,
        item: &str,
        k: f64,
        core: NodeId,
        origin: &Origin,
    ) -> Result<NodeId, CompileError> {
        if k > 0.0 {
            Ok(core)
        } else {
            self.make(program, item, Node::Neg(core), origin)
        }
    }

    /// Interval value of a node whose children are all constants.
    fn fold(&self, node: &Node) -> Result<Interval, String> {
        let c = |id: NodeId| {
            let (value, radius) = self.as_const(id).unwrap_or((0.0, 0.0));
            if radius == 0.0 {
                Interval::point(value)
            } else {
                Interval {
                    lo: (value - radius).next_down(),
                    hi: (value + radius).next_up(),
                }
            }
        };
        let text = |e: model_spec::interval::IntervalError| e.to_string();
        Ok(match *node {
            Node::Input(_) | Node::State(_) | Node::Const { .. } => Interval::point(0.0),
            Node::Neg(a) => -c(a),
            Node::Add(a, b) => c(a) + c(b),
            Node::Sub(a, b) => c(a) - c(b),
            Node::Mul(a, b) => c(a) * c(b),
            Node::Div(a, b) => c(a).div(c(b)).map_err(text)?,
            Node::Pow(a, n) => c(a).powi(n as i32).map_err(text)?,
            Node::Abs(a) => c(a).abs(),
            Node::Min(a, b) => c(a).min(c(b)),
            Node::Max(a, b) => c(a).max(c(b)),
            Node::Clamp(a, b, d) => c(a).clamp(c(b), c(d)),
            Node::Sin(a) => c(a).sin(),
            Node::Cos(a) => c(a).cos(),
            Node::Tan(a) => c(a).tan().map_err(text)?,
            Node::Sqrt(a) => c(a).sqrt().map_err(text)?,
            Node::Atan2(a, b) => c(a).atan2(c(b)).map_err(text)?,
        })
    }
}
