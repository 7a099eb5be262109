//! The compiled modules as C99: a header `<robot>.h` (the API: format macros, the
//! `<module>_inputs` / `_outputs` / `_state` structs, `<module>_init` and `<module>_step`)
//! and a source `<robot>.c` (the constants, tables and step functions), with the runtime
//! `fx.h` (the real file `codegen/runtime/fx.h`) beside them.
//!
//! The C is the same program as the Rust output, printed from the same [`Plan`]: every
//! operation is a call of the `fx_` helper that mirrors the Rust runtime's, every operand
//! has its exact width, and every item carries the same documentation. It uses
//! `<stdint.h>` exact-width types only: no floats, no 64-bit types, no heap, no recursion,
//! no loops, no VLAs, `const` tables, and no mutable globals (a module's state is a struct
//! the caller owns and passes by pointer). With `TWSBR_HARNESS` defined, each module also
//! has `<module>_step_words`, the Rust `step_words` on raw words, for test benches.

use std::fmt::Write as _;

use super::{Dialect, Owner, Plan, Term, doc, limit_names, table_constant_names, upper};
use crate::balancer::Wiring;
use crate::balancer::c::CNames;
use crate::fixed::{CompiledModule, Format, Table, TableFunction, atan_constants};

/// The runtime header every generated C source includes, spliced from the real,
/// separately compiled and tested file.
pub const RUNTIME_HEADER: &str = include_str!("../../runtime/fx.h");

/// The runtime header's file name.
pub const RUNTIME_FILE: &str = "fx.h";

/// C99 keywords and the names the step function uses for itself: a field or local with one
/// of these names gets a trailing `_`.
const RESERVED: &[&str] = &[
    "auto", "break", "case", "char", "const", "continue", "default", "do", "double", "else",
    "enum", "extern", "float", "for", "goto", "if", "inline", "int", "long", "register",
    "restrict", "return", "short", "signed", "sizeof", "static", "struct", "switch", "typedef",
    "union", "unsigned", "void", "volatile", "while", "bool", "true", "false", "state", "inputs",
    "outputs", "held", "words",
];

/// A struct field's C name: the Rust field name, with a `_` after a C keyword.
pub fn field(name: &str) -> String {
    if RESERVED.contains(&name) {
        format!("{name}_")
    } else {
        name.to_string()
    }
}

/// The C type of a format.
pub fn c_type(format: Format) -> &'static str {
    match (format.signed, format.bits) {
        (true, 16) => "int16_t",
        (true, _) => "int32_t",
        (false, 16) => "uint16_t",
        (false, _) => "uint32_t",
    }
}

/// An integer literal of `format`'s type, valid under a 16- and a 32-bit `int` (the
/// smallest `int32_t` has no literal of that type, so it is `FX_INT32_MIN`).
fn literal(value: i64, format: Format) -> String {
    if !format.signed {
        format!("{value}u")
    } else if format.bits == 32 && value == i64::from(i32::MIN) {
        "FX_INT32_MIN".to_string()
    } else {
        format!("{value}")
    }
}

/// `lines` as a `/** ... */` comment at `indent`.
pub(crate) fn comment(lines: &[String], indent: &str) -> String {
    let mut text = format!("{indent}/**\n");
    for line in lines {
        let line = line.replace("*/", "* /");
        if line.is_empty() {
            let _ = writeln!(text, "{indent} *");
        } else {
            let _ = writeln!(text, "{indent} * {line}");
        }
    }
    let _ = writeln!(text, "{indent} */");
    text
}

/// How the C docs name one module's items.
struct CDialect<'a> {
    module: &'a str,
}

impl CDialect<'_> {
    fn prefix(&self) -> String {
        upper(self.module)
    }
    fn type_name(&self, owner: Owner) -> String {
        let suffix = match owner {
            Owner::Inputs => "inputs",
            Owner::State => "state",
            Owner::Outputs => "outputs",
        };
        format!("{}_{suffix}", self.module)
    }
}

impl Dialect for CDialect<'_> {
    fn constant(&self, name: &str) -> String {
        format!("{}_{name}", self.prefix())
    }
    fn field(&self, owner: Owner, name: &str) -> String {
        format!("{}.{}", self.type_name(owner), field(name))
    }
    fn init(&self) -> String {
        format!("{}_init", self.module)
    }
    fn step(&self) -> String {
        format!("{}_step", self.module)
    }
}

/// A term as a C expression.
fn expression(dialect: &CDialect, term: &Term) -> String {
    match term {
        Term::Local(name) => name.clone(),
        Term::Constant(name) => dialect.constant(name),
        Term::Field(owner, name) => {
            let pointer = match owner {
                Owner::Inputs => "inputs",
                Owner::State => "state",
                Owner::Outputs => "outputs",
            };
            format!("{pointer}->{}", field(name))
        }
        Term::Call(helper, args) => {
            let args: Vec<String> = args.iter().map(|a| expression(dialect, a)).collect();
            format!("fx_{helper}({})", args.join(", "))
        }
        Term::Widen(inner) => format!("(int32_t){}", expression(dialect, inner)),
        Term::Count(count) => format!("{count}u"),
        Term::Table(name) => {
            let table = dialect.constant(name);
            format!("{table}, {table}_LENGTH")
        }
    }
}

/// The header's macros of one input or state field: `_FRAC`, `_MIN`, `_MAX`.
fn limit_macros(
    dialect: &CDialect,
    owner: Owner,
    name: &str,
    format: Format,
    raw: (i64, i64),
    declared: (f64, f64),
) -> String {
    let [frac, min, max] = limit_names(name).map(|n| dialect.constant(&n));
    let ty = c_type(format);
    let mut text = comment(&doc::frac(dialect, owner, name, format), "");
    let _ = writeln!(text, "#define {frac} ({})", format.frac);
    text += &comment(
        &doc::limit(dialect, owner, name, format, "Smallest", raw.0, declared.0),
        "",
    );
    let _ = writeln!(text, "#define {min} (({ty}){})", literal(raw.0, format));
    text += &comment(
        &doc::limit(dialect, owner, name, format, "Largest", raw.1, declared.1),
        "",
    );
    let _ = writeln!(text, "#define {max} (({ty}){})", literal(raw.1, format));
    text
}

/// Every format macro of a module.
fn format_macros(dialect: &CDialect, module: &CompiledModule) -> String {
    let mut text = String::new();
    for info in module.inputs() {
        text += &limit_macros(
            dialect,
            Owner::Inputs,
            &info.field,
            info.format,
            (info.raw_min, info.raw_max),
            (info.range.lo, info.range.hi),
        );
    }
    for info in module.states() {
        text += &limit_macros(
            dialect,
            Owner::State,
            &info.field,
            info.format,
            (i64::from(info.raw_min), i64::from(info.raw_max)),
            (info.range.lo, info.range.hi),
        );
    }
    let mut seen: Vec<String> = module
        .inputs()
        .iter()
        .map(|i| upper(&i.field))
        .chain(module.states().iter().map(|s| upper(&s.field)))
        .collect();
    for info in module.outputs() {
        if seen.contains(&upper(&info.field)) {
            continue;
        }
        seen.push(upper(&info.field));
        let [frac, _, _] = limit_names(&info.field).map(|n| dialect.constant(&n));
        text += &comment(
            &doc::frac(dialect, Owner::Outputs, &info.field, info.format),
            "",
        );
        let _ = writeln!(text, "#define {frac} ({})", info.format.frac);
    }
    text
}

/// One struct typedef with documented fields.
pub(crate) fn struct_typedef(
    name: &str,
    doc_line: String,
    fields: Vec<(Vec<String>, &str, String)>,
) -> String {
    let mut text = comment(&[doc_line], "");
    text += "typedef struct {\n";
    if fields.is_empty() {
        text += &comment(
            &["C has no empty structs: a placeholder, always 0.".to_string()],
            "    ",
        );
        text += "    uint8_t reserved;\n";
    }
    for (lines, ty, field) in fields {
        text += &comment(&lines, "    ");
        let _ = writeln!(text, "    {ty} {field};");
    }
    let _ = writeln!(text, "}} {name};\n");
    text
}

/// The header part of one module: its documentation, macros, structs and prototypes.
fn module_header(module: &CompiledModule) -> String {
    let program = module.program();
    let name = &program.name;
    let dialect = CDialect { module: name };
    let mut text = comment(&doc::module(&dialect, module), "");
    text += "\n";
    text += &format_macros(&dialect, module);
    text += "\n";
    let inputs = module
        .inputs()
        .iter()
        .zip(&program.inputs)
        .map(|(info, input)| {
            (
                doc::input_field(&dialect, info, input),
                c_type(info.format),
                field(&info.field),
            )
        })
        .collect();
    text += &struct_typedef(
        &dialect.type_name(Owner::Inputs),
        format!("Inputs of `{name}_step`, raw fixed-point values (formats below)."),
        inputs,
    );
    let outputs = module
        .outputs()
        .iter()
        .zip(&program.outputs)
        .map(|(info, output)| {
            (
                doc::output_field(info, output),
                c_type(info.format),
                field(&info.field),
            )
        })
        .collect();
    text += &struct_typedef(
        &dialect.type_name(Owner::Outputs),
        format!("Outputs of `{name}_step`, raw fixed-point values (formats below)."),
        outputs,
    );
    let states = module
        .states()
        .iter()
        .zip(&program.states)
        .map(|(info, state)| {
            (
                doc::state_field(&dialect, info, state),
                c_type(info.format),
                field(&info.field),
            )
        })
        .collect();
    text += &struct_typedef(
        &dialect.type_name(Owner::State),
        format!(
            "Persistent state of `{name}` ({} bytes of RAM): owned by the caller, set by `{name}_init`, passed to every `{name}_step`.",
            module.ram_bytes()
        ),
        states,
    );
    text += &comment(
        &["The state at reset: every field at its initial value.".to_string()],
        "",
    );
    let _ = writeln!(text, "void {name}_init({name}_state *state);\n");
    text += &comment(&doc::step(module), "");
    let _ = writeln!(
        text,
        "void {name}_step({name}_state *state, const {name}_inputs *inputs, {name}_outputs *outputs);\n"
    );
    let _ = writeln!(text, "#if defined(TWSBR_HARNESS)");
    text += &comment(
        &[format!(
            "`{name}_step` on raw words (with `TWSBR_HARNESS`), for test benches: `state` holds {} words, `inputs` {} and `outputs` {}, each field as an `int32_t` in struct order; the state words are updated in place.",
            module.states().len(),
            module.inputs().len(),
            module.outputs().len()
        )],
        "",
    );
    let _ = writeln!(
        text,
        "void {name}_step_words(int32_t state[], const int32_t inputs[], int32_t outputs[]);"
    );
    let _ = writeln!(text, "#endif\n");
    text
}

/// The indentation of the step function's body.
const INDENT: &str = "    ";

/// A `static const` definition inside the step function (each constant and table is used
/// by that function only, so it is defined at block scope, as MISRA C:2012 rule 8.9 asks).
fn constant(dialect: &CDialect, lines: &[String], name: &str, format: Format, raw: i64) -> String {
    let mut text = comment(lines, INDENT);
    let _ = writeln!(
        text,
        "{INDENT}static const {} {} = {};",
        c_type(format),
        dialect.constant(name),
        literal(raw, format)
    );
    text
}

/// A lookup table, its length, and its `_X0` (not for `atan`) and `_SHIFT`.
fn table_definition(dialect: &CDialect, table: &Table) -> String {
    let name = dialect.constant(&table.name);
    let length = table.entries.len();
    let mut text = comment(&doc::table(table), INDENT);
    let _ = writeln!(text, "{INDENT}static const int16_t {name}[{length}] = {{");
    for row in table.entries.chunks(10) {
        let row: Vec<String> = row.iter().map(|v| v.to_string()).collect();
        let _ = writeln!(text, "{INDENT}    {},", row.join(", "));
    }
    let _ = writeln!(text, "{INDENT}}};");
    text += &comment(&[format!("The number of entries of `{name}`.")], INDENT);
    let _ = writeln!(
        text,
        "{INDENT}static const uint16_t {name}_LENGTH = {length}u;"
    );
    let [x0, shift] = table_constant_names(&table.name);
    if table.function != TableFunction::Atan {
        text += &constant(
            dialect,
            &doc::table_x0(table),
            &x0,
            Format::i16(0),
            i64::from(table.x0),
        );
    }
    text += &comment(&doc::table_shift(table), INDENT);
    let _ = writeln!(
        text,
        "{INDENT}static const uint32_t {} = {}u;",
        dialect.constant(&shift),
        table.shift
    );
    text
}

/// The step's coefficients, tables and `atan2` constants, at block scope.
fn constants(dialect: &CDialect, plan: &Plan) -> String {
    let mut text = String::new();
    for coefficient in &plan.coefficients {
        text += &constant(
            dialect,
            &coefficient.doc,
            &coefficient.name,
            coefficient.format,
            i64::from(coefficient.raw),
        );
    }
    for table in &plan.module.lowered().tables {
        text += &table_definition(dialect, table);
    }
    if plan.has_atan2() {
        let (half_pi, pi, error) = atan_constants();
        let [half_doc, pi_doc] = doc::atan2_constants(dialect, error);
        text += &constant(
            dialect,
            &half_doc,
            "ATAN2_HALF_PI",
            Format::i32(15),
            i64::from(half_pi),
        );
        text += &constant(dialect, &pi_doc, "ATAN2_PI", Format::i32(15), i64::from(pi));
    }
    text
}

/// `<module>_step`: its constants, one `const` local per local of the plan, the state
/// updates, the outputs.
fn step_function(dialect: &CDialect, plan: &Plan, constants: &str) -> String {
    let module = plan.module;
    let lowered = module.lowered();
    let name = dialect.module;
    let mut text = comment(&doc::step(module), "");
    let _ = writeln!(
        text,
        "void {name}_step({name}_state *state, const {name}_inputs *inputs, {name}_outputs *outputs)\n{{"
    );
    text += constants;
    if module.states().is_empty() {
        text += "    (void)state;\n";
    }
    if !plan.reads_inputs() {
        text += "    (void)inputs;\n";
    }
    for &id in &plan.locals {
        let _ = writeln!(
            text,
            "    const {} {} = {};",
            c_type(lowered.values[id].format),
            plan.local_name(id),
            expression(dialect, &plan.term(id))
        );
    }
    for (index, next) in lowered.next_states.iter().enumerate() {
        let Some(next) = *next else { continue };
        let _ = writeln!(
            text,
            "    state->{} = {};",
            field(&module.states()[index].field),
            expression(dialect, &plan.reference(next))
        );
    }
    for (info, &v) in module.outputs().iter().zip(&lowered.outputs) {
        let _ = writeln!(
            text,
            "    outputs->{} = {};",
            field(&info.field),
            expression(dialect, &plan.reference(v))
        );
    }
    text += "}\n\n";
    text
}

/// `<module>_init`.
fn init_function(module: &CompiledModule) -> String {
    let name = &module.program().name;
    let mut text = comment(
        &["The state at reset: every field at its initial value.".to_string()],
        "",
    );
    let _ = writeln!(text, "void {name}_init({name}_state *state)\n{{");
    if module.states().is_empty() {
        text += "    state->reserved = 0u;\n";
    }
    for info in module.states() {
        let _ = writeln!(
            text,
            "    state->{} = {};",
            field(&info.field),
            literal(i64::from(info.initial_raw), info.format)
        );
    }
    text += "}\n\n";
    text
}

/// A raw word as a field of `format`'s type (the low bits, as Rust's `as` takes them).
fn from_word(format: Format, word: &str) -> String {
    match (format.signed, format.bits) {
        (true, 16) => format!("fx_narrow16({word})"),
        (true, _) => word.to_string(),
        (false, 16) => format!("(uint16_t)((uint32_t){word} & 0xFFFFu)"),
        (false, _) => format!("(uint32_t){word}"),
    }
}

/// A field of `format`'s type as a raw word.
fn to_word(format: Format, value: &str) -> String {
    match (format.signed, format.bits) {
        (true, 32) => value.to_string(),
        (false, 32) => format!("fx_i32_of_bits({value})"),
        _ => format!("(int32_t){value}"),
    }
}

/// `<module>_step_words`, with `TWSBR_HARNESS`.
fn harness_function(module: &CompiledModule) -> String {
    let name = &module.program().name;
    let mut text = String::from("#if defined(TWSBR_HARNESS)\n");
    text += &comment(
        &[format!("`{name}_step` on raw words (see the header).")],
        "",
    );
    let _ = writeln!(
        text,
        "void {name}_step_words(int32_t state[], const int32_t inputs[], int32_t outputs[])\n{{"
    );
    let _ = writeln!(text, "    {name}_state held;");
    let _ = writeln!(text, "    {name}_inputs in;");
    let _ = writeln!(text, "    {name}_outputs out;");
    let _ = writeln!(text, "    {name}_init(&held);");
    for (k, info) in module.states().iter().enumerate() {
        let _ = writeln!(
            text,
            "    held.{} = {};",
            field(&info.field),
            from_word(info.format, &format!("state[{k}]"))
        );
    }
    if module.inputs().is_empty() {
        text += "    (void)inputs;\n    in.reserved = 0u;\n";
    }
    for (k, info) in module.inputs().iter().enumerate() {
        let _ = writeln!(
            text,
            "    in.{} = {};",
            field(&info.field),
            from_word(info.format, &format!("inputs[{k}]"))
        );
    }
    let _ = writeln!(text, "    {name}_step(&held, &in, &out);");
    if module.states().is_empty() {
        text += "    (void)state;\n";
    }
    for (k, info) in module.states().iter().enumerate() {
        let _ = writeln!(
            text,
            "    state[{k}] = {};",
            to_word(info.format, &format!("held.{}", field(&info.field)))
        );
    }
    if module.outputs().is_empty() {
        text += "    (void)outputs;\n";
    }
    for (k, info) in module.outputs().iter().enumerate() {
        let _ = writeln!(
            text,
            "    outputs[{k}] = {};",
            to_word(info.format, &format!("out.{}", field(&info.field)))
        );
    }
    text += "}\n#endif\n\n";
    text
}

/// The source part of one module: constants, tables, init, step and the harness entry.
fn module_source(module: &CompiledModule) -> String {
    let name = &module.program().name;
    let dialect = CDialect { module: name };
    let plan = Plan::new(module, RESERVED);
    let mut text = format!("/* ---- {name} ---- */\n\n");
    text += &init_function(module);
    text += &step_function(&dialect, &plan, &constants(&dialect, &plan));
    text += &harness_function(module);
    text
}

/// What the header says about where the C came from.
#[derive(Clone, Debug)]
pub struct Provenance<'a> {
    /// The robot's name.
    pub robot: &'a str,
    /// The spec's path as given.
    pub spec_path: &'a str,
    /// SHA-256 of the spec's text, hex.
    pub spec_sha256: &'a str,
}

/// The file stem of the C pair for a robot (`<stem>.h`, `<stem>.c`).
pub fn file_stem(robot: &str) -> String {
    let stem = crate::fixed::snake_case(robot);
    if stem.starts_with(|c: char| c.is_ascii_alphabetic()) {
        stem
    } else {
        format!("robot_{stem}")
    }
}

/// `<robot>.h`: the API of the modules and of the Balancer that wires them.
pub fn header(provenance: &Provenance, modules: &[CompiledModule], wiring: &Wiring) -> String {
    let stem = file_stem(provenance.robot);
    let guard = format!("{}_H", upper(&stem));
    let names: Vec<String> = modules
        .iter()
        .map(|m| format!("`{}`", m.program().name))
        .collect();
    let names_c = CNames::new(&stem, wiring);
    let mut text = comment(
        &[
            format!("@file {stem}.h"),
            format!(
                "@brief Controller firmware modules for `{}`, generated by twsbr. Do not edit.",
                provenance.robot
            ),
            String::new(),
            format!("- spec: `{}`", provenance.spec_path),
            format!("- spec SHA-256: `{}`", provenance.spec_sha256),
            format!(
                "- regenerate: `twsbr generate {} --lang c --out <DIR>`",
                provenance.spec_path
            ),
            String::new(),
            format!("Modules: {}.", names.join(", ")),
            String::new(),
            format!(
                "The Balancer wires them (estimate, odometry, pitch law, position and yaw loops, torque split) and takes the operations as commands: `{0}_init(balancer)` once, `{0}_set_command(balancer, command)` for an operation, and `{0}_step(balancer, readings, torques)` once per sample period, from the timer ISR. Each module also has its own `<module>_init(state)` and `<module>_step(state, inputs, outputs)`. The caller owns every struct; nothing is global. The formats of the fields are the `_FRAC` macros (real = raw · 2^-FRAC).",
                names_c.prefix
            ),
            String::new(),
            "What the code assumes of the compiler: C99 with <stdint.h> (int16_t, int32_t, uint16_t, uint32_t) and <stdbool.h>; nothing of the width of `int`, of `>>` on negative values or of narrowing to a signed type (see fx.h). No floats, no 64-bit types, no heap, no recursion, no loops, no VLAs.".to_string(),
        ],
        "",
    );
    let _ = writeln!(
        text,
        "#ifndef {guard}\n#define {guard}\n\n#include <stdbool.h>\n#include <stdint.h>\n"
    );
    for module in modules {
        text += &module_header(module);
    }
    text += &wiring.c_header(&names_c);
    let _ = writeln!(text, "#endif /* {guard} */");
    text
}

/// `<robot>.c`: the modules' constants, tables and functions, and the Balancer's.
pub fn source(provenance: &Provenance, modules: &[CompiledModule], wiring: &Wiring) -> String {
    let stem = file_stem(provenance.robot);
    let mut text = comment(
        &[
            format!("@file {stem}.c"),
            format!(
                "@brief Controller firmware modules for `{}`, generated by twsbr from spec SHA-256 `{}`. Do not edit.",
                provenance.robot, provenance.spec_sha256
            ),
            String::new(),
            format!(
                "The API and every item's format, range and error bound: `{stem}.h`. The arithmetic: `{RUNTIME_FILE}`."
            ),
        ],
        "",
    );
    let _ = writeln!(text, "#include \"{stem}.h\"\n#include \"{RUNTIME_FILE}\"\n");
    for module in modules {
        text += &module_source(module);
    }
    text += &wiring.c_source(&CNames::new(&stem, wiring));
    text
}
