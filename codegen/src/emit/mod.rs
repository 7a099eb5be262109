//! Emitters: one lowered module ([`CompiledModule`]) rendered as Rust ([`rust`]) or as
//! C99 ([`c`]).
//!
//! Both languages print the same program the same way, so what they share lives here:
//! - the [`Plan`]: which values get a name (inputs, states, bindings, values used more than
//!   once, and temporaries bound once an expression reaches [`MAX_DEPTH`] calls), which
//!   constants exist and what they are called, in what order the locals are computed;
//! - [`Term`]: each value as a call of a runtime helper (`fx::add32` / `fx_add32`), so an
//!   emitter only spells calls, names and literals;
//! - the documentation text ([`doc`]): format, proven range, error bound (rounded up) and
//!   spec entry of every item, written once and referring to items through a [`Dialect`].
//!
//! Every choice here is presentation only: the plan never changes which operation computes
//! a value, so both outputs stay bit-exact with the interpreter.

pub mod c;
pub mod c_pil;
pub mod doc;
pub mod f32;
pub mod rust;

use crate::fixed::{CompiledModule, Format, Op, TableFunction, ValueId, field_name};
use crate::program::InputKind;

/// The deepest a call may nest inside one emitted expression before its value is bound to
/// a temporary (`fx::shr_round16(fx::mul16(a, b), 15)` is depth 2).
pub const MAX_DEPTH: usize = 4;

/// Which struct a field belongs to.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Owner {
    /// The step's inputs.
    Inputs,
    /// The module's persistent state.
    State,
    /// The step's outputs.
    Outputs,
}

/// How the documentation refers to a module's items, per language.
pub trait Dialect {
    /// A module constant (`THETA_MIN` / `POLE_PLACEMENT_THETA_MIN`).
    fn constant(&self, name: &str) -> String;
    /// A struct field (`Inputs::theta` / `pole_placement_inputs.theta`).
    fn field(&self, owner: Owner, field: &str) -> String;
    /// The reset state (`State::INIT` / `pole_placement_init`).
    fn init(&self) -> String;
    /// The step function (`step` / `pole_placement_step`).
    fn step(&self) -> String;
}

/// A value as the emitters print it.
#[derive(Clone, Debug, PartialEq)]
pub enum Term {
    /// A local of the step function.
    Local(String),
    /// A module constant, by its unprefixed name.
    Constant(String),
    /// A field of the inputs or of the state.
    Field(Owner, String),
    /// A call of the runtime helper `fx::<name>` / `fx_<name>`.
    Call(&'static str, Vec<Term>),
    /// An exact widening to `i32` (`i32::from(x)` / `(int32_t)x`).
    Widen(Box<Term>),
    /// A shift count or other small unsigned literal.
    Count(u32),
    /// A lookup table, by its unprefixed name (C passes its length with it).
    Table(String),
}

/// How the step refers to one value.
#[derive(Clone, Debug, PartialEq)]
pub enum Name {
    /// A local computed by a statement of its own.
    Local(String),
    /// A module constant.
    Constant(String),
}

/// A coefficient constant of the step.
#[derive(Clone, Debug, PartialEq)]
pub struct Coefficient {
    /// Its unprefixed name (upper case).
    pub name: String,
    /// Its format.
    pub format: Format,
    /// Its raw value.
    pub raw: i32,
    /// Its documentation.
    pub doc: Vec<String>,
}

/// What both emitters print for one module: names, constants and the order of the locals.
#[derive(Clone, Debug)]
pub struct Plan<'a> {
    /// The module.
    pub module: &'a CompiledModule,
    /// Per value: its name, or `None` when it is written inline into its one consumer.
    pub names: Vec<Option<Name>>,
    /// The values computed by a statement of their own, in order.
    pub locals: Vec<ValueId>,
    /// The coefficient constants, in order of first use.
    pub coefficients: Vec<Coefficient>,
}

/// `name` in upper case with every other character `_`, as a constant name.
pub fn upper(name: &str) -> String {
    let mut text: String = name
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() {
                c.to_ascii_uppercase()
            } else {
                '_'
            }
        })
        .collect();
    if text.ends_with('_') && name.ends_with('\'') {
        text.push_str("NEXT");
    }
    if text.starts_with(|c: char| c.is_ascii_digit()) {
        text.insert(0, 'K');
    }
    text
}

/// The family of a program item: its name without a trailing `_<step>` (`x_ddot` for
/// `x_ddot_2`). The steps of an unrolled iteration share their constants (the lowering
/// hash-conses them), so a constant is named after the family, not after whichever step
/// the lowering saw first.
fn family(item: &str) -> &str {
    match item.rsplit_once('_') {
        Some((root, step))
            if !root.is_empty() && !step.is_empty() && step.bytes().all(|b| b.is_ascii_digit()) =>
        {
            root
        }
        _ => item,
    }
}

/// Names for coefficient constants: a role's name when the lowering gives one (the
/// program's named constant it holds: `K_THETA`, `TORQUE_LIMIT`, or `NEG_TORQUE_LIMIT` for
/// its negation), otherwise the family of the program item the constant first appeared in
/// ([`family`]) with a counter (`X_DDOT_K0`, `X_DDOT_K1`, …, for `x_ddot_0`, `x_ddot_1`, …).
/// Never repeats a name: a role held in a second format takes a counter (`K_THETA_2`).
#[derive(Clone, Debug, Default)]
pub struct ConstantNamer {
    taken: Vec<String>,
    counters: Vec<(String, usize)>,
}

impl ConstantNamer {
    /// A namer that will not reuse any of `taken`.
    pub fn new(taken: Vec<String>) -> ConstantNamer {
        ConstantNamer {
            taken,
            counters: Vec::new(),
        }
    }

    /// A fresh name for a constant of program item `item` with the optional `role`.
    pub fn name(&mut self, item: &str, role: Option<&str>) -> String {
        let mut name = match role {
            Some(role) => {
                let base = upper(role);
                let mut name = base.clone();
                let mut counter = 1;
                while self.taken.contains(&name) {
                    counter += 1;
                    name = format!("{base}_{counter}");
                }
                name
            }
            None => {
                let base = upper(family(item));
                let counter = match self.counters.iter_mut().find(|(b, _)| *b == base) {
                    Some((_, n)) => {
                        *n += 1;
                        *n
                    }
                    None => {
                        self.counters.push((base.clone(), 0));
                        0
                    }
                };
                format!("{base}_K{counter}")
            }
        };
        while self.taken.contains(&name) {
            name.push('_');
        }
        self.taken.push(name.clone());
        name
    }
}

/// The names of a field's `_FRAC`, `_MIN` and `_MAX` constants.
pub fn limit_names(field: &str) -> [String; 3] {
    let prefix = upper(field);
    [
        format!("{prefix}_FRAC"),
        format!("{prefix}_MIN"),
        format!("{prefix}_MAX"),
    ]
}

/// The value a `Rescale` chain stands for: rescaling only changes the documented format,
/// so a rescaled value is printed as its operand (no `let t3 = theta`).
fn through_rescales(module: &CompiledModule, mut id: ValueId) -> ValueId {
    let values = &module.lowered().values;
    while let Op::Rescale { a } = values[id].op {
        id = a;
    }
    id
}

impl<'a> Plan<'a> {
    /// The plan of `module`; `reserved` are local names the language needs for itself
    /// (`state`, `inputs`, its keywords).
    pub fn new(module: &'a CompiledModule, reserved: &[&str]) -> Plan<'a> {
        let lowered = module.lowered();
        let count = lowered.values.len();
        let mut uses = vec![0usize; count];
        for value in &lowered.values {
            if matches!(value.op, Op::Rescale { .. }) {
                continue;
            }
            for operand in value.op.operands() {
                uses[through_rescales(module, operand)] += 1;
            }
        }
        for &v in lowered
            .outputs
            .iter()
            .chain(lowered.next_states.iter().flatten())
        {
            uses[through_rescales(module, v)] += 1;
        }

        let mut constant_names: Vec<String> = Vec::new();
        for info in module.inputs() {
            constant_names.extend(limit_names(&info.field));
        }
        for info in module.states() {
            constant_names.extend(limit_names(&info.field));
        }
        for info in module.outputs() {
            let [frac, _, _] = limit_names(&info.field);
            constant_names.push(frac);
        }
        for table in &lowered.tables {
            constant_names.extend(table_constant_names(&table.name));
        }
        constant_names.extend(["ATAN2_HALF_PI", "ATAN2_PI"].map(String::from));

        let mut names: Vec<Option<Name>> = vec![None; count];
        // Update clamps reuse the states' MIN/MAX constants.
        for (index, next) in lowered.next_states.iter().enumerate() {
            let Some(next) = *next else { continue };
            let info = &module.states()[index];
            let [_, min, max] = limit_names(&info.field);
            if let Op::Clamp { lo, hi, .. } = lowered.values[next].op {
                for (bound, raw, name) in [(lo, info.raw_min, min), (hi, info.raw_max, max)] {
                    if lowered.values[bound].op == (Op::Const { raw }) {
                        names[bound] = Some(Name::Constant(name));
                    }
                }
            }
        }

        let mut namer = ConstantNamer::new(constant_names.clone());
        let mut coefficients = Vec::new();
        for (id, value) in lowered.values.iter().enumerate() {
            let Op::Const { raw } = value.op else {
                continue;
            };
            if names[id].is_some() || uses[id] == 0 {
                continue;
            }
            let origin = &module.graph.origins[value.node];
            let role = value.constant.as_ref().map(|named| {
                if named.negated {
                    format!("NEG_{}", named.name)
                } else {
                    named.name.clone()
                }
            });
            let name = namer.name(&origin.item, role.as_deref());
            let (real, radius) = module.graph.as_const(value.node).unwrap_or((0.0, 0.0));
            // The spec entry of a named constant (a gain, a limit): its program's record.
            let entry = value.constant.as_ref().and_then(|named| {
                let program = module.program();
                let constant = program.constants.iter().find(|c| c.name == named.name)?;
                Some(constant.origin.as_str())
            });
            coefficients.push(Coefficient {
                name: name.clone(),
                format: value.format,
                raw,
                doc: doc::coefficient(
                    real,
                    radius,
                    &origin.expr,
                    &origin.item,
                    entry,
                    value.format,
                    raw,
                ),
            });
            names[id] = Some(Name::Constant(name));
        }

        // Locals: inputs, states and bindings by their own names, then values used more
        // than once, then temporaries where an expression would nest too deep.
        let mut locals_taken: Vec<String> = constant_names
            .iter()
            .chain(coefficients.iter().map(|c| &c.name))
            .map(|n| n.to_ascii_lowercase())
            .collect();
        locals_taken.extend(reserved.iter().map(|s| s.to_string()));
        for (id, value) in lowered.values.iter().enumerate() {
            let field = match value.op {
                Op::Input { index, .. } => &module.inputs()[index].field,
                Op::State { index, .. } => &module.states()[index].field,
                _ => continue,
            };
            names[id] = Some(Name::Local(field_name(field, &mut locals_taken)));
        }
        for (binding, value) in module.program().bindings.iter().zip(&lowered.bindings) {
            if let Some(v) = *value {
                let v = through_rescales(module, v);
                if names[v].is_none() && uses[v] > 0 {
                    names[v] = Some(Name::Local(field_name(&binding.name, &mut locals_taken)));
                }
            }
        }
        // Temporaries: values used more than once, and operands that would take an
        // expression past `MAX_DEPTH` (operands come earlier in the SSA order, so every
        // temporary is computed before its use). Numbered in statement order.
        let mut temporary = vec![false; count];
        let mut depth = vec![0usize; count];
        for (id, value) in lowered.values.iter().enumerate() {
            if let Op::Rescale { a } = value.op {
                depth[id] = depth[a];
                continue;
            }
            if uses[id] == 0 {
                continue;
            }
            for operand in value.op.operands() {
                let operand = through_rescales(module, operand);
                if depth[operand] >= MAX_DEPTH {
                    temporary[operand] = true;
                    depth[operand] = 0;
                }
            }
            if names[id].is_some() {
                continue;
            }
            if uses[id] > 1 {
                temporary[id] = true;
                continue;
            }
            depth[id] = 1 + value
                .op
                .operands()
                .iter()
                .map(|&o| depth[through_rescales(module, o)])
                .max()
                .unwrap_or(0);
        }
        let mut temporaries = 0;
        for id in 0..count {
            if temporary[id] {
                temporaries += 1;
                let name = field_name(&format!("t{temporaries}"), &mut locals_taken);
                names[id] = Some(Name::Local(name));
            }
        }
        let locals = (0..count)
            .filter(|&id| uses[id] > 0 && matches!(names[id], Some(Name::Local(_))))
            .collect();
        Plan {
            module,
            names,
            locals,
            coefficients,
        }
    }

    /// How a consumer refers to `id`: its name, or its inline term.
    pub fn reference(&self, id: ValueId) -> Term {
        let id = through_rescales(self.module, id);
        match &self.names[id] {
            Some(Name::Local(name)) => Term::Local(name.clone()),
            Some(Name::Constant(name)) => Term::Constant(name.clone()),
            None => self.term(id),
        }
    }

    /// The local name of `id` (for its statement).
    pub fn local_name(&self, id: ValueId) -> &str {
        match &self.names[id] {
            Some(Name::Local(name)) => name,
            _ => "",
        }
    }

    /// The expression that computes `id` from its operands' references.
    pub fn term(&self, id: ValueId) -> Term {
        let module = self.module;
        let lowered = module.lowered();
        let value = &lowered.values[id];
        let wide = value.format.bits == 32;
        // The analysis proved the exact result fits: the plain operation does the same.
        let exact = value.saturation_free;
        let r = |v: ValueId| self.reference(v);
        let call = |name: &'static str, args: Vec<Term>| Term::Call(name, args);
        match value.op {
            Op::Input { index, .. } => {
                let info = &module.inputs()[index];
                let [_, min, max] = limit_names(&info.field);
                let args = vec![
                    Term::Field(Owner::Inputs, info.field.clone()),
                    Term::Constant(min),
                    Term::Constant(max),
                ];
                match module.program().inputs[index].kind {
                    InputKind::Quantity
                    | InputKind::RawCode {
                        bits: 16,
                        unsigned: false,
                    } => call("clamp16", args),
                    InputKind::RawCode {
                        bits: 16,
                        unsigned: true,
                    } => Term::Widen(Box::new(call("clamp_u16", args))),
                    InputKind::RawCode {
                        unsigned: false, ..
                    } => call("clamp32", args),
                    InputKind::RawCode { unsigned: true, .. } => {
                        call("i32_of_bits", vec![call("clamp_u32", args)])
                    }
                }
            }
            Op::State { index, .. } => {
                let info = &module.states()[index];
                let [_, min, max] = limit_names(&info.field);
                let args = vec![
                    Term::Field(Owner::State, info.field.clone()),
                    Term::Constant(min),
                    Term::Constant(max),
                ];
                call(if wide { "clamp32" } else { "clamp16" }, args)
            }
            // Constants are always named (see `Plan::new`).
            Op::Const { .. } => Term::Constant(String::new()),
            Op::Widen { a } => Term::Widen(Box::new(r(a))),
            Op::Rescale { a } => r(a),
            Op::ShiftRight { a, bits } => {
                let name = match (wide, bits, exact) {
                    (true, _, _) => "shr_round32",
                    (false, 0, false) => return call("sat16", vec![r(a)]),
                    (false, 0, true) => return call("narrow16", vec![r(a)]),
                    (false, _, false) => "shr_round_sat16",
                    (false, _, true) => "shr_round16",
                };
                call(name, vec![r(a), Term::Count(bits)])
            }
            Op::ShiftLeft { a, bits } => {
                let shifted = |name| call(name, vec![r(a), Term::Count(bits)]);
                match (wide, exact) {
                    (true, false) => shifted("shl_sat32"),
                    (true, true) => shifted("shl32"),
                    (false, false) => shifted("shl_sat16"),
                    (false, true) => call("narrow16", vec![shifted("shl32")]),
                }
            }
            Op::Add { a, b } => call(
                if exact { "add32_exact" } else { "add32" },
                vec![r(a), r(b)],
            ),
            Op::Sub { a, b } => call(
                if exact { "sub32_exact" } else { "sub32" },
                vec![r(a), r(b)],
            ),
            Op::Neg { a } => {
                let name = match (wide, exact) {
                    (true, false) => "neg32",
                    (true, true) => "neg32_exact",
                    (false, _) => "neg16",
                };
                call(name, vec![r(a)])
            }
            Op::Abs { a } => call(if wide { "abs32" } else { "abs16" }, vec![r(a)]),
            Op::Mul { a, b } => call("mul16", vec![r(a), r(b)]),
            Op::MulWide { a, b } => call("mul16x32", vec![r(a), r(b)]),
            Op::Div { n, d } => call("div32_16", vec![r(n), r(d)]),
            Op::Min { a, b } => call(if wide { "min32" } else { "min16" }, vec![r(a), r(b)]),
            Op::Max { a, b } => call(if wide { "max32" } else { "max16" }, vec![r(a), r(b)]),
            Op::Clamp { x, lo, hi } => call(
                if wide { "clamp32" } else { "clamp16" },
                vec![r(x), r(lo), r(hi)],
            ),
            Op::Lookup { table, a } => {
                let name = &lowered.tables[table].name;
                let [x0, shift] = table_constant_names(name);
                call(
                    "lookup",
                    vec![
                        Term::Table(name.clone()),
                        r(a),
                        Term::Constant(x0),
                        Term::Constant(shift),
                    ],
                )
            }
            Op::Atan2 { table, y, x, .. } => {
                let name = &lowered.tables[table].name;
                let [_, shift] = table_constant_names(name);
                call(
                    "atan2",
                    vec![
                        r(y),
                        r(x),
                        Term::Table(name.clone()),
                        Term::Constant(shift),
                        Term::Constant("ATAN2_HALF_PI".to_string()),
                        Term::Constant("ATAN2_PI".to_string()),
                    ],
                )
            }
        }
    }

    /// Whether `step` reads any input.
    pub fn reads_inputs(&self) -> bool {
        self.module
            .lowered()
            .values
            .iter()
            .any(|v| matches!(v.op, Op::Input { .. }))
    }

    /// Whether the module needs the `atan2` angle constants.
    pub fn has_atan2(&self) -> bool {
        self.module
            .lowered()
            .tables
            .iter()
            .any(|t| t.function == TableFunction::Atan)
    }
}

/// The `_X0` and `_SHIFT` constants of a table.
pub fn table_constant_names(table: &str) -> [String; 2] {
    [format!("{table}_X0"), format!("{table}_SHIFT")]
}

/// The deepest nesting of calls in a term (a name or literal is depth 0).
pub fn term_depth(term: &Term) -> usize {
    match term {
        Term::Call(_, args) => 1 + args.iter().map(term_depth).max().unwrap_or(0),
        Term::Widen(inner) => 1 + term_depth(inner),
        _ => 0,
    }
}
