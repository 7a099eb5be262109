//! Emission of a compiled module as Rust tokens, and of the runtime support module.
//!
//! The module reads like hand-written firmware: `Inputs`, `Outputs` and `State` structs,
//! format constants, named coefficient constants and tables, and one `step` function whose
//! locals are named after the program's inputs, states and bindings. Every item carries a
//! doc comment with its format, proven range, error bound and origin. Values used once are
//! written inline into their consumer; values used more than once get a `let`. The output
//! is deterministic: the same program gives the same tokens.

use proc_macro2::{Ident, Literal, Span, TokenStream};
use quote::quote;

use super::format::{Format, short};
use super::lower::{Op, ValueId};
use super::tables::{ATAN_FRAC, atan_constants};
use super::{CompiledModule, StateErrorBound, field_name};
use crate::program::InputKind;

/// The runtime support module `pub mod fx { ... }`, spliced from `codegen/runtime/fx.rs`
/// (the same file the compiler's interpreter is built from), with its `//!` docs as the
/// module's docs.
pub fn runtime_module() -> TokenStream {
    const SOURCE: &str = include_str!("../../runtime/fx.rs");
    match syn::parse_file(SOURCE) {
        Ok(file) => {
            let docs: Vec<syn::Attribute> = file
                .attrs
                .into_iter()
                .map(|mut attr| {
                    attr.style = syn::AttrStyle::Outer;
                    attr
                })
                .collect();
            let items = file.items;
            quote! {
                #(#docs)*
                pub mod fx {
                    #(#items)*
                }
            }
        }
        Err(error) => error.to_compile_error(),
    }
}

/// Formats tokens as a source file (falls back to the raw token text if they do not parse).
pub(crate) fn source(tokens: TokenStream) -> String {
    match syn::parse2::<syn::File>(tokens.clone()) {
        Ok(file) => prettyplease::unparse(&file),
        Err(_) => tokens.to_string(),
    }
}

fn ident(name: &str) -> Ident {
    Ident::new(name, Span::call_site())
}

fn int(value: i64) -> TokenStream {
    let literal = Literal::u64_unsuffixed(value.unsigned_abs());
    if value < 0 {
        quote! { -#literal }
    } else {
        quote! { #literal }
    }
}

fn uint(value: u32) -> TokenStream {
    let literal = Literal::u32_unsuffixed(value);
    quote! { #literal }
}

fn ty(format: Format) -> TokenStream {
    let name = ident(format.rust_type());
    quote! { #name }
}

fn docs(lines: &[String]) -> TokenStream {
    let lines = lines.iter().map(|line| {
        let text = if line.is_empty() {
            String::new()
        } else {
            format!(" {line}")
        };
        quote! { #[doc = #text] }
    });
    quote! { #(#lines)* }
}

fn bound(x: f64) -> String {
    if x.is_finite() {
        format!("{x:.3e}")
    } else {
        "unbounded".to_string()
    }
}

fn range_text(lo: f64, hi: f64) -> String {
    format!("`[{}, {}]`", short(lo), short(hi))
}

fn upper(name: &str) -> String {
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

struct Emitter<'a> {
    module: &'a CompiledModule,
    /// Names of values bound by `let` or by a `const` item.
    names: Vec<Option<Ident>>,
    uses: Vec<usize>,
}

impl Emitter<'_> {
    fn expr(&self, id: ValueId) -> TokenStream {
        if let Some(name) = &self.names[id] {
            return quote! { #name };
        }
        self.op(id)
    }

    fn op(&self, id: ValueId) -> TokenStream {
        let lowered = self.module.lowered();
        let value = &lowered.values[id];
        let wide = value.format.bits == 32;
        // The analysis proved the exact result fits: the plain operation does the same.
        let exact = value.saturation_free;
        let e = |v: ValueId| self.expr(v);
        match value.op {
            Op::Input { index, .. } => {
                let info = &self.module.inputs()[index];
                let field = ident(&info.field);
                let prefix = upper(&info.field);
                let (lo, hi) = (
                    ident(&format!("{prefix}_MIN")),
                    ident(&format!("{prefix}_MAX")),
                );
                match self.module.program().inputs[index].kind {
                    InputKind::Quantity
                    | InputKind::RawCode {
                        bits: 16,
                        unsigned: false,
                    } => {
                        quote! { fx::clamp16(inputs.#field, #lo, #hi) }
                    }
                    InputKind::RawCode {
                        bits: 16,
                        unsigned: true,
                    } => {
                        quote! { i32::from(fx::clamp_u16(inputs.#field, #lo, #hi)) }
                    }
                    InputKind::RawCode {
                        unsigned: false, ..
                    } => {
                        quote! { fx::clamp32(inputs.#field, #lo, #hi) }
                    }
                    InputKind::RawCode { unsigned: true, .. } => {
                        quote! { fx::clamp_u32(inputs.#field, #lo, #hi) as i32 }
                    }
                }
            }
            Op::State { index, .. } => {
                let info = &self.module.states()[index];
                let field = ident(&info.field);
                let prefix = upper(&info.field);
                let (lo, hi) = (
                    ident(&format!("{prefix}_MIN")),
                    ident(&format!("{prefix}_MAX")),
                );
                if wide {
                    quote! { fx::clamp32(state.#field, #lo, #hi) }
                } else {
                    quote! { fx::clamp16(state.#field, #lo, #hi) }
                }
            }
            Op::Const { raw } => int(i64::from(raw)),
            Op::Widen { a } => {
                let a = e(a);
                quote! { i32::from(#a) }
            }
            // The raw value is the same; only its documented format changes.
            Op::Rescale { a } => e(a),
            Op::ShiftRight { a, bits } => {
                let a = e(a);
                let k = uint(bits);
                match (wide, bits, exact) {
                    (true, _, _) => quote! { fx::shr_round32(#a, #k) },
                    (false, 0, false) => quote! { fx::sat16(#a) },
                    (false, 0, true) => quote! { fx::narrow16(#a) },
                    (false, _, false) => quote! { fx::shr_round_sat16(#a, #k) },
                    (false, _, true) => quote! { fx::shr_round16(#a, #k) },
                }
            }
            Op::ShiftLeft { a, bits } => {
                let a = e(a);
                let k = uint(bits);
                match (wide, exact) {
                    (true, false) => quote! { fx::shl_sat32(#a, #k) },
                    (true, true) => quote! { fx::shl32(#a, #k) },
                    (false, false) => quote! { fx::shl_sat16(#a, #k) },
                    (false, true) => quote! { fx::narrow16(fx::shl32(#a, #k)) },
                }
            }
            Op::Add { a, b } => {
                let (a, b) = (e(a), e(b));
                if exact {
                    quote! { fx::add32_exact(#a, #b) }
                } else {
                    quote! { fx::add32(#a, #b) }
                }
            }
            Op::Sub { a, b } => {
                let (a, b) = (e(a), e(b));
                if exact {
                    quote! { fx::sub32_exact(#a, #b) }
                } else {
                    quote! { fx::sub32(#a, #b) }
                }
            }
            Op::Neg { a } => {
                let a = e(a);
                match (wide, exact) {
                    (true, false) => quote! { fx::neg32(#a) },
                    (true, true) => quote! { fx::neg32_exact(#a) },
                    (false, _) => quote! { fx::neg16(#a) },
                }
            }
            Op::Abs { a } => {
                let a = e(a);
                if wide {
                    quote! { fx::abs32(#a) }
                } else {
                    quote! { fx::abs16(#a) }
                }
            }
            Op::Mul { a, b } => {
                let (a, b) = (e(a), e(b));
                quote! { fx::mul16(#a, #b) }
            }
            Op::MulWide { a, b } => {
                let (a, b) = (e(a), e(b));
                quote! { fx::mul16x32(#a, #b) }
            }
            Op::Div { n, d } => {
                let (n, d) = (e(n), e(d));
                quote! { fx::div32_16(#n, #d) }
            }
            Op::Min { a, b } => {
                let (a, b) = (e(a), e(b));
                if wide {
                    quote! { fx::min32(#a, #b) }
                } else {
                    quote! { fx::min16(#a, #b) }
                }
            }
            Op::Max { a, b } => {
                let (a, b) = (e(a), e(b));
                if wide {
                    quote! { fx::max32(#a, #b) }
                } else {
                    quote! { fx::max16(#a, #b) }
                }
            }
            Op::Clamp { x, lo, hi } => {
                let (x, lo, hi) = (e(x), e(lo), e(hi));
                if wide {
                    quote! { fx::clamp32(#x, #lo, #hi) }
                } else {
                    quote! { fx::clamp16(#x, #lo, #hi) }
                }
            }
            Op::Lookup { table, a } => {
                let name = &lowered.tables[table].name;
                let (t, x0, shift) = (
                    ident(name),
                    ident(&format!("{name}_X0")),
                    ident(&format!("{name}_SHIFT")),
                );
                let a = e(a);
                quote! { fx::lookup(&#t, #a, #x0, #shift) }
            }
            Op::Atan2 { table, y, x, .. } => {
                let name = &lowered.tables[table].name;
                let (t, shift) = (ident(name), ident(&format!("{name}_SHIFT")));
                let (y, x) = (e(y), e(x));
                quote! { fx::atan2(#y, #x, &#t, #shift, ATAN2_HALF_PI, ATAN2_PI) }
            }
        }
    }
}

/// The whole `pub mod <name> { ... }`.
pub(crate) fn module(module: &CompiledModule) -> TokenStream {
    let program = module.program();
    let lowered = module.lowered();
    let count = lowered.values.len();
    let mut uses = vec![0usize; count];
    for value in &lowered.values {
        for operand in value.op.operands() {
            uses[operand] += 1;
        }
    }
    for &v in lowered
        .outputs
        .iter()
        .chain(lowered.next_states.iter().flatten())
    {
        uses[v] += 1;
    }

    // Names: constants, then locals (inputs, states, bindings, shared temporaries).
    let mut names: Vec<Option<Ident>> = vec![None; count];
    let mut items: Vec<TokenStream> = Vec::new();
    let mut const_names: Vec<String> = Vec::new();
    let mut item_counters: Vec<(String, usize)> = Vec::new();

    // Format and clamp constants of the inputs, states and outputs.
    for info in module.inputs() {
        let (lo, hi) = (info.raw_min, info.raw_max);
        let clamp = ClampedField {
            owner: "Inputs",
            field: &info.field,
            format: info.format,
            raw: (lo, hi),
            declared: info.range,
        };
        clamp.push_constants("that `step` keeps", &mut items, &mut const_names);
    }
    for info in module.states() {
        let raw = (i64::from(info.raw_min), i64::from(info.raw_max));
        let clamp = ClampedField {
            owner: "State",
            field: &info.field,
            format: info.format,
            raw,
            declared: info.range,
        };
        clamp.push_constants(
            "held (read and written clamped)",
            &mut items,
            &mut const_names,
        );
    }
    for info in module.outputs() {
        let prefix = upper(&info.field);
        let name = format!("{prefix}_FRAC");
        let frac = ident(&name);
        let frac_value = int(i64::from(info.format.frac));
        let frac_doc = docs(&[format!(
            "Fraction bits of `Outputs::{}`, {}: real = raw · 2^-{}.",
            info.field,
            info.format.describe(),
            info.format.frac
        )]);
        if !const_names.contains(&name) {
            items.push(quote! { #frac_doc pub const #frac: i32 = #frac_value; });
            const_names.push(name);
        }
    }

    // Update clamps reuse the states' MIN/MAX constants.
    for (index, next) in lowered.next_states.iter().enumerate() {
        let Some(next) = *next else { continue };
        let info = &module.states()[index];
        if let Op::Clamp { lo, hi, .. } = lowered.values[next].op {
            let prefix = upper(&info.field);
            for (bound, raw, suffix) in [(lo, info.raw_min, "MIN"), (hi, info.raw_max, "MAX")] {
                if lowered.values[bound].op == (Op::Const { raw }) {
                    names[bound] = Some(ident(&format!("{prefix}_{suffix}")));
                }
            }
        }
    }

    // Coefficient constants.
    for (id, value) in lowered.values.iter().enumerate() {
        let Op::Const { raw } = value.op else {
            continue;
        };
        if names[id].is_some() {
            continue;
        }
        let origin = &module.graph.origins[value.node];
        let base = upper(&origin.item);
        let counter = match item_counters.iter_mut().find(|(b, _)| *b == base) {
            Some((_, n)) => {
                *n += 1;
                *n
            }
            None => {
                item_counters.push((base.clone(), 0));
                0
            }
        };
        let mut name = format!("{base}_K{counter}");
        while const_names.contains(&name) {
            name.push('_');
        }
        const_names.push(name.clone());
        let (real, radius) = module.graph.as_const(value.node).unwrap_or((0.0, 0.0));
        let held = value.format.to_real(i64::from(raw));
        let error = (real - held).abs() + radius;
        let doc = docs(&[
            format!(
                "The constant {} (from `{}` in `{}`) as {}: raw {raw} = {}, error {}.",
                short(real),
                origin.expr,
                origin.item,
                value.format,
                short(held),
                bound(error)
            ),
            String::new(),
            format!("{}.", value.format.describe()),
        ]);
        let n = ident(&name);
        let t = ty(value.format);
        let v = int(i64::from(raw));
        items.push(quote! { #doc pub const #n: #t = #v; });
        names[id] = Some(n);
    }

    // Tables.
    let mut has_atan2 = false;
    for table in &lowered.tables {
        let name = ident(&table.name);
        let x0 = ident(&format!("{}_X0", table.name));
        let shift = ident(&format!("{}_SHIFT", table.name));
        let len = Literal::usize_unsuffixed(table.entries.len());
        let entries = table.entries.iter().map(|&v| int(i64::from(v)));
        let domain = table.domain();
        let step = table.arg_format.lsb() * f64::from(1u32 << table.shift);
        let doc = docs(&[
            format!(
                "`{}` over {} by linear interpolation: {} entries spaced 2^{} raw argument steps ({}), argument {}, entries {}.",
                table.function.name(),
                range_text(domain.lo, domain.hi),
                table.entries.len(),
                table.shift,
                short(step),
                table.arg_format,
                table.out_format
            ),
            String::new(),
            format!(
                "Worst lookup error at an exact argument: {} (interpolation {}, entry rounding {}, interpolation rounding ½ LSB = {}).",
                bound(table.max_error),
                bound(table.interpolation_error),
                bound(table.entry_error),
                bound(table.out_format.lsb() / 2.0)
            ),
        ]);
        let x0_doc = docs(&[format!(
            "Raw argument ({}) of the first entry of `{}`.",
            table.arg_format, table.name
        )]);
        let shift_doc = docs(&[format!(
            "Log2 of the spacing of `{}` in raw argument steps.",
            table.name
        )]);
        let shift_value = uint(table.shift);
        let is_atan = table.function == super::TableFunction::Atan;
        has_atan2 |= is_atan;
        let x0_item = if is_atan {
            quote! {}
        } else {
            let x0_value = int(i64::from(table.x0));
            quote! { #x0_doc pub const #x0: i16 = #x0_value; }
        };
        items.push(quote! {
            #doc pub const #name: [i16; #len] = [#(#entries),*];
            #x0_item
            #shift_doc pub const #shift: u32 = #shift_value;
        });
    }
    if has_atan2 {
        let (half_pi, pi, error) = atan_constants();
        let doc_half = docs(&[format!(
            "pi/2 with {ATAN_FRAC} fraction bits (the `atan2` angle format, Q16.15 (i32))."
        )]);
        let doc_pi = docs(&[format!(
            "pi with {ATAN_FRAC} fraction bits; together with `ATAN2_HALF_PI` off by at most {}.",
            bound(error)
        )]);
        let (h, p) = (int(i64::from(half_pi)), int(i64::from(pi)));
        items.push(quote! {
            #doc_half pub const ATAN2_HALF_PI: i32 = #h;
            #doc_pi pub const ATAN2_PI: i32 = #p;
        });
    }

    // Locals.
    let mut locals: Vec<String> = const_names.iter().map(|n| n.to_ascii_lowercase()).collect();
    locals.extend(["fx", "state", "inputs", "outputs"].map(String::from));
    let mut let_names: Vec<Option<String>> = vec![None; count];
    for (id, value) in lowered.values.iter().enumerate() {
        match value.op {
            Op::Input { index, .. } => {
                let_names[id] = Some(field_name(&module.inputs()[index].field, &mut locals));
            }
            Op::State { index, .. } => {
                let_names[id] = Some(field_name(&module.states()[index].field, &mut locals));
            }
            _ => {}
        }
    }
    for (binding, value) in program.bindings.iter().zip(&lowered.bindings) {
        if let Some(v) = *value
            && let_names[v].is_none()
            && names[v].is_none()
        {
            let_names[v] = Some(field_name(&binding.name, &mut locals));
        }
    }
    let mut temporaries = 0;
    for id in 0..count {
        if let_names[id].is_none() && names[id].is_none() && uses[id] > 1 {
            temporaries += 1;
            let_names[id] = Some(field_name(&format!("t{temporaries}"), &mut locals));
        }
    }

    let mut emitter = Emitter {
        module,
        names,
        uses,
    };
    let mut statements = Vec::new();
    for (id, name) in let_names.iter().enumerate() {
        let Some(name) = name else { continue };
        if emitter.uses[id] == 0 {
            continue;
        }
        let expr = emitter.op(id);
        let n = ident(name);
        let t = ty(lowered.values[id].format);
        statements.push(quote! { let #n: #t = #expr; });
        emitter.names[id] = Some(n);
    }
    for (index, next) in lowered.next_states.iter().enumerate() {
        let Some(next) = *next else { continue };
        let field = ident(&module.states()[index].field);
        let expr = emitter.expr(next);
        statements.push(quote! { state.#field = #expr; });
    }
    let output_fields = module
        .outputs()
        .iter()
        .zip(&lowered.outputs)
        .map(|(info, &v)| {
            let field = ident(&info.field);
            let expr = emitter.expr(v);
            quote! { #field: #expr }
        });
    statements.push(quote! { Outputs { #(#output_fields),* } });

    // Structs.
    let input_fields = module.inputs().iter().zip(&program.inputs).map(|(info, input)| {
        let field = ident(&info.field);
        let t = ty(info.format);
        let kind = match input.kind {
            InputKind::Quantity => format!(
                "quantize the real value by rounding to nearest (error ≤ {})",
                bound(info.quantization_error)
            ),
            InputKind::RawCode { .. } => "a raw integer code, exact".to_string(),
        };
        let doc = docs(&[
            format!("`{}` [{}]: {}", input.name, input.unit, input.doc),
            String::new(),
            format!(
                "{}. Declared range {}; `step` clamps the raw value to `{}_MIN..={}_MAX`; {kind}.",
                info.format.describe(),
                range_text(info.range.lo, info.range.hi),
                upper(&info.field),
                upper(&info.field)
            ),
        ]);
        quote! { #doc pub #field: #t }
    });
    let state_fields = module.states().iter().zip(&program.states).map(|(info, state)| {
        let field = ident(&info.field);
        let t = ty(info.format);
        let trajectory = match info.trajectory {
            StateErrorBound::Invariant(e) => format!(
                "along any trajectory from `INIT` it stays within {} of the real state (verified invariant)",
                bound(e)
            ),
            StateErrorBound::OneStepOnly => {
                "its update accumulates rounding, so only the one-step bound holds".to_string()
            }
        };
        let update = match info.update_error {
            Some(e) => format!("one-step update error ≤ {} (held state taken as exact)", bound(e)),
            None => "no update: it keeps its value".to_string(),
        };
        let doc = docs(&[
            format!("`{}` [{}]: {}", state.name, state.unit, state.doc),
            String::new(),
            format!(
                "{}. Range {}, held clamped to `{}_MIN..={}_MAX`; initial {} (raw {}). {update}; {trajectory}.",
                info.format.describe(),
                range_text(info.range.lo, info.range.hi),
                upper(&info.field),
                upper(&info.field),
                short(state.initial),
                info.initial_raw
            ),
        ]);
        quote! { #doc pub #field: #t }
    });
    let output_struct_fields = module.outputs().iter().zip(&program.outputs).map(|(info, output)| {
        let field = ident(&info.field);
        let t = ty(info.format);
        let steady = match info.steady_error_bound {
            Some(e) => format!("; along any trajectory ≤ {}", bound(e)),
            None => "; no trajectory bound (it depends on an accumulating state)".to_string(),
        };
        let doc = docs(&[
            format!("`{}` [{}]: {}", output.name, output.unit, output.doc),
            String::new(),
            format!(
                "{}. Proven range {}. Error ≤ {} against the law at the real inputs, ≤ {} at the quantized inputs{steady}.",
                info.format.describe(),
                range_text(info.range.lo, info.range.hi),
                bound(info.error_bound),
                bound(info.arithmetic_error_bound)
            ),
            String::new(),
            format!("`{} = {}`", output.name, output.expr),
        ]);
        quote! { #doc pub #field: #t }
    });
    let init_fields = module.states().iter().map(|info| {
        let field = ident(&info.field);
        let v = int(i64::from(info.initial_raw));
        quote! { #field: #v }
    });

    let module_doc = docs(&module_doc_lines(module));
    let inputs_doc = docs(&[format!(
        "Inputs of `{}::step`, raw fixed-point values (formats below).",
        program.name
    )]);
    let outputs_doc = docs(&[format!(
        "Outputs of `{}::step`, raw fixed-point values (formats below).",
        program.name
    )]);
    let state_doc = docs(&[format!(
        "Persistent state of `{}` ({} bytes of RAM).",
        program.name,
        module.ram_bytes()
    )]);
    let init_doc = docs(&["The state at reset: every field at its initial value.".to_string()]);
    let step_doc = docs(&step_doc_lines(module));
    let name = ident(&program.name);
    let runtime = runtime_use(&module.options().runtime_path);
    let state_param = if module.states().is_empty() {
        quote! { _state }
    } else {
        quote! { state }
    };
    let inputs_used = lowered
        .values
        .iter()
        .any(|v| matches!(v.op, Op::Input { .. }));
    let inputs_param = if inputs_used {
        quote! { inputs }
    } else {
        quote! { _inputs }
    };
    let harness = harness_function(module);
    let uses_fx = !lowered.values.is_empty();
    let runtime = if uses_fx {
        runtime
    } else {
        quote! {}
    };
    quote! {
        #module_doc
        pub mod #name {
            #runtime

            #(#items)*

            #inputs_doc
            #[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
            pub struct Inputs {
                #(#input_fields),*
            }

            #outputs_doc
            #[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
            pub struct Outputs {
                #(#output_struct_fields),*
            }

            #state_doc
            #[derive(Clone, Copy, Debug, PartialEq, Eq)]
            pub struct State {
                #(#state_fields),*
            }

            impl State {
                #init_doc
                pub const INIT: State = State { #(#init_fields),* };
            }

            #step_doc
            pub fn step(#state_param: &mut State, #inputs_param: &Inputs) -> Outputs {
                #(#statements)*
            }

            #harness
        }
    }
}

/// `step_words`, behind the `harness` feature: [`step`] on raw words, for test benches
/// that drive every module the same way (the host's bit-exactness check against the
/// compiler's interpreter). Words are the raw fields as `i32`, in struct order; a missing
/// input word reads 0 and a missing state word keeps the state's initial value.
fn harness_function(module: &CompiledModule) -> TokenStream {
    let word = |format: Format, value: TokenStream| -> TokenStream {
        let t = ident(format.rust_type());
        quote! { #value as #t }
    };
    let to_word = |format: Format, value: TokenStream| -> TokenStream {
        if format.bits == 32 && !format.signed {
            quote! { #value as i32 }
        } else {
            quote! { i32::from(#value) }
        }
    };
    // Unsuffixed indices: the emitted code names no integer type beyond 16/32 bits.
    let index = proc_macro2::Literal::usize_unsuffixed;
    let input_fields = module.inputs().iter().enumerate().map(|(k, info)| {
        let k = index(k);
        let field = ident(&info.field);
        let value = word(info.format, quote! { inputs.get(#k).copied().unwrap_or(0) });
        quote! { #field: #value }
    });
    let state_fields = module.states().iter().enumerate().map(|(k, info)| {
        let k = index(k);
        let field = ident(&info.field);
        let value = word(info.format, quote! { w });
        quote! { #field: match state.get(#k) { Some(&w) => #value, None => State::INIT.#field } }
    });
    let state_back = module.states().iter().enumerate().map(|(k, info)| {
        let k = index(k);
        let field = ident(&info.field);
        let value = to_word(info.format, quote! { held.#field });
        quote! { if let Some(slot) = state.get_mut(#k) { *slot = #value; } }
    });
    let outputs_back = module.outputs().iter().enumerate().map(|(k, info)| {
        let k = index(k);
        let field = ident(&info.field);
        let value = to_word(info.format, quote! { out.#field });
        quote! { if let Some(slot) = outputs.get_mut(#k) { *slot = #value; } }
    });
    let state_binding = if module.states().is_empty() {
        quote! { let _ = &state; let mut held = State::INIT; }
    } else {
        quote! { let mut held = State { #(#state_fields),* }; }
    };
    let doc = docs(&[
        "`step` on raw words (feature `harness`): inputs, states and outputs as `i32` in struct order. A missing input word reads 0, a missing state word keeps its initial value; the state words are updated in place.".to_string(),
    ]);
    quote! {
        #doc
        #[cfg(feature = "harness")]
        pub fn step_words(state: &mut [i32], inputs: &[i32], outputs: &mut [i32]) {
            #state_binding
            let out = step(&mut held, &Inputs { #(#input_fields),* });
            #(#state_back)*
            #(#outputs_back)*
        }
    }
}

fn runtime_use(path: &str) -> TokenStream {
    match syn::parse_str::<syn::Path>(path) {
        Ok(path) if path.segments.last().is_some_and(|s| s.ident == "fx") => quote! { use #path; },
        Ok(path) => quote! { use #path as fx; },
        Err(_) => quote! { use super::fx; },
    }
}

fn module_doc_lines(module: &CompiledModule) -> Vec<String> {
    let program = module.program();
    let mut lines = Vec::new();
    lines.push(if program.doc.is_empty() {
        format!("The `{}` firmware module.", program.name)
    } else {
        program.doc.clone()
    });
    lines.push(String::new());
    lines.push(format!(
        "Spec entry: `{}`. Generated by the twsbr fixed-point compiler; do not edit.",
        program.origin
    ));
    lines.push(String::new());
    lines.push("# Law".to_string());
    lines.push(String::new());
    lines.push(
        "Each step clamps the inputs and states to their declared ranges, then computes, in order:"
            .to_string(),
    );
    lines.push(String::new());
    for binding in &program.bindings {
        lines.push(format!(
            "- `{} = {}` [{}]",
            binding.name, binding.expr, binding.unit
        ));
    }
    for output in &program.outputs {
        lines.push(format!(
            "- output `{} = {}` [{}]",
            output.name, output.expr, output.unit
        ));
    }
    for update in &program.updates {
        let range = program
            .states
            .iter()
            .find(|s| s.name == update.state)
            .map(|s| s.range);
        let (lo, hi) = range.map_or((0.0, 0.0), |r| (r.lo, r.hi));
        lines.push(format!(
            "- next `{}' = clamp({}, {}, {})`",
            update.state,
            update.expr,
            short(lo),
            short(hi)
        ));
    }
    lines.push(String::new());
    lines.push("# Error bounds".to_string());
    lines.push(String::new());
    lines.push(format!(
        "Sound bounds on |fixed − real|, worst over {} analysis pieces: against the law at the real inputs with the held states exact (one step), at the quantized inputs (arithmetic only), and along any trajectory from `State::INIT`.",
        module.pieces()
    ));
    lines.push(String::new());
    lines.push(
        "| output | format | proven range | one step | arithmetic | trajectory |".to_string(),
    );
    lines.push("|---|---|---|---|---|---|".to_string());
    for info in module.outputs() {
        lines.push(format!(
            "| `{}` | {} | {} | {} | {} | {} |",
            info.name,
            info.format,
            range_text(info.range.lo, info.range.hi),
            bound(info.error_bound),
            bound(info.arithmetic_error_bound),
            info.steady_error_bound.map_or("—".to_string(), bound)
        ));
    }
    if !module.states().is_empty() {
        lines.push(String::new());
        lines.push("| state | format | one-step update | trajectory |".to_string());
        lines.push("|---|---|---|---|".to_string());
        for info in module.states() {
            lines.push(format!(
                "| `{}` | {} | {} | {} |",
                info.name,
                info.format,
                info.update_error.map_or("—".to_string(), bound),
                match info.trajectory {
                    StateErrorBound::Invariant(e) => bound(e),
                    StateErrorBound::OneStepOnly => "one step only".to_string(),
                }
            ));
        }
    }
    let counts = module.op_counts();
    lines.push(String::new());
    lines.push(format!(
        "Cost per step: {} multiplies, {} divisions, {} lookups, {} adds, {} shifts ({} bits), {} compares; {} bytes of state, {} bytes of tables and constants.",
        counts.muls,
        counts.divs,
        counts.lookups,
        counts.adds,
        counts.shifts,
        counts.shift_bits,
        counts.compares,
        module.ram_bytes(),
        module.rom_bytes()
    ));
    lines
}

fn step_doc_lines(module: &CompiledModule) -> Vec<String> {
    let mut lines = vec![
        "One period: clamps inputs and states to their declared ranges, evaluates the law, stores the next states (clamped) and returns the outputs. No loops, no division by zero, no overflow: every value's range is proven.".to_string(),
    ];
    let live: Vec<_> = module.bindings().iter().filter(|b| b.live).collect();
    if !live.is_empty() {
        lines.push(String::new());
        lines.push("Locals (one-step error against the law at the real inputs):".to_string());
        lines.push(String::new());
        for info in live {
            lines.push(format!(
                "- `{}`: {}, range {}, error ≤ {}",
                info.name,
                info.format,
                range_text(info.range.lo, info.range.hi),
                bound(info.error_bound)
            ));
        }
    }
    lines
}

/// A field of `Inputs` or `State` that `step` clamps: its `_FRAC`, `_MIN` and `_MAX`
/// constants, documented.
struct ClampedField<'a> {
    owner: &'static str,
    field: &'a str,
    format: Format,
    raw: (i64, i64),
    declared: model_spec::interval::Interval,
}

impl ClampedField<'_> {
    /// Emits the three constants into `items` and records their names; `kept` says how the
    /// range is kept ("that `step` keeps", "held (read and written clamped)").
    fn push_constants(
        &self,
        kept: &str,
        items: &mut Vec<TokenStream>,
        const_names: &mut Vec<String>,
    ) {
        let prefix = upper(self.field);
        let frac = ident(&format!("{prefix}_FRAC"));
        let (lo, hi) = (
            ident(&format!("{prefix}_MIN")),
            ident(&format!("{prefix}_MAX")),
        );
        let t = ty(self.format);
        let frac_value = int(i64::from(self.format.frac));
        let (owner, field) = (self.owner, self.field);
        let frac_doc = docs(&[format!(
            "Fraction bits of `{owner}::{field}`, {}: real = raw · 2^-{}.",
            self.format.describe(),
            self.format.frac
        )]);
        let bound_doc = |which: &str, raw: i64, declared: f64| {
            docs(&[format!(
                "{which} raw `{owner}::{field}` {kept}: {raw} = {} (declared {}).",
                short(self.format.to_real(raw)),
                short(declared)
            )])
        };
        let lo_doc = bound_doc("Smallest", self.raw.0, self.declared.lo);
        let hi_doc = bound_doc("Largest", self.raw.1, self.declared.hi);
        let (lo_value, hi_value) = (int(self.raw.0), int(self.raw.1));
        items.push(quote! {
            #frac_doc pub const #frac: i32 = #frac_value;
            #lo_doc pub const #lo: #t = #lo_value;
            #hi_doc pub const #hi: #t = #hi_value;
        });
        const_names.extend([
            format!("{prefix}_FRAC"),
            format!("{prefix}_MIN"),
            format!("{prefix}_MAX"),
        ]);
    }
}
