//! A compiled module as Rust tokens (`pub mod <name> { ... }`), and the runtime module.
//!
//! The module reads like hand-written firmware: `Inputs`, `Outputs` and `State` structs,
//! format constants, named coefficient constants and tables, and one `step` function whose
//! locals are named after the program's inputs, states and bindings (the [`Plan`]). Each
//! entity is rendered by a function of its own; every item carries the doc comment
//! [`super::doc`] writes. The output is deterministic: the same program gives the same
//! tokens.

use proc_macro2::{Ident, Literal, Span, TokenStream};
use quote::quote;

use super::{Dialect, Owner, Plan, Term, doc, limit_names, table_constant_names, upper};
use crate::fixed::{CompiledModule, Format, Table, TableFunction, atan_constants};

/// Whether emitted Rust carries the `step_words` entry points test benches drive every
/// module by (and the crate-level `HARNESS` list of them).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Harness<'a> {
    /// No harness items: what a user's firmware crate gets from `firmware!("spec.toml")`,
    /// which declares no feature for them.
    Omitted,
    /// The harness items behind `#[cfg(feature = "<name>")]`; the crate declares the
    /// feature (the standalone crate and the bundled `generated` crate call it `harness`).
    Feature(&'a str),
}

/// The feature the standalone crate of `twsbr generate` declares for its harness items.
pub const STANDALONE_HARNESS: Harness<'static> = Harness::Feature("harness");

/// Local names the Rust step reserves for itself.
const RESERVED: &[&str] = &["fx", "state", "inputs", "outputs"];

/// How the Rust docs name the module's items.
struct RustDialect;

impl Dialect for RustDialect {
    fn constant(&self, name: &str) -> String {
        name.to_string()
    }
    fn field(&self, owner: Owner, field: &str) -> String {
        let owner = match owner {
            Owner::Inputs => "Inputs",
            Owner::State => "State",
            Owner::Outputs => "Outputs",
        };
        format!("{owner}::{field}")
    }
    fn init(&self) -> String {
        "State::INIT".to_string()
    }
    fn step(&self) -> String {
        "step".to_string()
    }
}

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
pub fn source(tokens: TokenStream) -> String {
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

/// A term as a Rust expression.
fn expression(term: &Term) -> TokenStream {
    match term {
        Term::Local(name) => {
            let name = ident(name);
            quote! { #name }
        }
        Term::Constant(name) => {
            let name = ident(name);
            quote! { #name }
        }
        Term::Field(owner, field) => {
            let owner = ident(match owner {
                Owner::Inputs => "inputs",
                Owner::State => "state",
                Owner::Outputs => "outputs",
            });
            let field = ident(field);
            quote! { #owner.#field }
        }
        Term::Call(helper, args) => {
            let helper = ident(helper);
            let args = args.iter().map(expression);
            quote! { fx::#helper(#(#args),*) }
        }
        Term::Widen(inner) => {
            let inner = expression(inner);
            quote! { i32::from(#inner) }
        }
        Term::Count(count) => {
            let literal = Literal::u32_unsuffixed(*count);
            quote! { #literal }
        }
        Term::Table(name) => {
            let name = ident(name);
            quote! { &#name }
        }
    }
}

/// The `_FRAC`, `_MIN` and `_MAX` constants of an input or state field.
fn limit_constants(
    owner: Owner,
    field: &str,
    format: Format,
    raw: (i64, i64),
    declared: (f64, f64),
) -> TokenStream {
    let [frac, min, max] = limit_names(field).map(|n| ident(&n));
    let frac_doc = docs(&doc::frac(&RustDialect, owner, field, format));
    let min_doc = docs(&doc::limit(
        &RustDialect,
        owner,
        field,
        format,
        "Smallest",
        raw.0,
        declared.0,
    ));
    let max_doc = docs(&doc::limit(
        &RustDialect,
        owner,
        field,
        format,
        "Largest",
        raw.1,
        declared.1,
    ));
    let t = ty(format);
    let (frac_value, lo, hi) = (int(i64::from(format.frac)), int(raw.0), int(raw.1));
    quote! {
        #frac_doc pub const #frac: i32 = #frac_value;
        #min_doc pub const #min: #t = #lo;
        #max_doc pub const #max: #t = #hi;
    }
}

/// Every format constant: inputs and states (`_FRAC`, `_MIN`, `_MAX`), outputs (`_FRAC`).
fn format_constants(module: &CompiledModule) -> TokenStream {
    let inputs = module.inputs().iter().map(|info| {
        limit_constants(
            Owner::Inputs,
            &info.field,
            info.format,
            (info.raw_min, info.raw_max),
            (info.range.lo, info.range.hi),
        )
    });
    let states = module.states().iter().map(|info| {
        limit_constants(
            Owner::State,
            &info.field,
            info.format,
            (i64::from(info.raw_min), i64::from(info.raw_max)),
            (info.range.lo, info.range.hi),
        )
    });
    let mut seen: Vec<String> = module
        .inputs()
        .iter()
        .map(|i| &i.field)
        .chain(module.states().iter().map(|s| &s.field))
        .map(|f| upper(f))
        .collect();
    let outputs = module.outputs().iter().filter_map(|info| {
        let prefix = upper(&info.field);
        if seen.contains(&prefix) {
            return None;
        }
        seen.push(prefix);
        let [frac, _, _] = limit_names(&info.field);
        let frac = ident(&frac);
        let frac_doc = docs(&doc::frac(
            &RustDialect,
            Owner::Outputs,
            &info.field,
            info.format,
        ));
        let value = int(i64::from(info.format.frac));
        Some(quote! { #frac_doc pub const #frac: i32 = #value; })
    });
    quote! { #(#inputs)* #(#states)* #(#outputs)* }
}

/// The coefficient constants of the plan.
fn coefficient_constants(plan: &Plan) -> TokenStream {
    let items = plan.coefficients.iter().map(|constant| {
        let doc = docs(&constant.doc);
        let name = ident(&constant.name);
        let t = ty(constant.format);
        let value = int(i64::from(constant.raw));
        quote! { #doc pub const #name: #t = #value; }
    });
    quote! { #(#items)* }
}

/// A lookup table with its `_X0` (not for `atan`, whose argument starts at 0) and `_SHIFT`.
fn table_constants(table: &Table) -> TokenStream {
    let name = ident(&table.name);
    let [x0, shift] = table_constant_names(&table.name).map(|n| ident(&n));
    let len = Literal::usize_unsuffixed(table.entries.len());
    let entries = table.entries.iter().map(|&v| int(i64::from(v)));
    let doc = docs(&doc::table(table));
    let x0_doc = docs(&doc::table_x0(table));
    let shift_doc = docs(&doc::table_shift(table));
    let shift_value = Literal::u32_unsuffixed(table.shift);
    let x0_item = if table.function == TableFunction::Atan {
        quote! {}
    } else {
        let x0_value = int(i64::from(table.x0));
        quote! { #x0_doc pub const #x0: i16 = #x0_value; }
    };
    quote! {
        #doc pub const #name: [i16; #len] = [#(#entries),*];
        #x0_item
        #shift_doc pub const #shift: u32 = #shift_value;
    }
}

/// `ATAN2_HALF_PI` and `ATAN2_PI`, when the module takes an `atan2`.
fn atan2_constants(plan: &Plan) -> TokenStream {
    if !plan.has_atan2() {
        return quote! {};
    }
    let (half_pi, pi, error) = atan_constants();
    let [half_doc, pi_doc] = doc::atan2_constants(&RustDialect, error).map(|d| docs(&d));
    let (h, p) = (int(i64::from(half_pi)), int(i64::from(pi)));
    quote! {
        #half_doc pub const ATAN2_HALF_PI: i32 = #h;
        #pi_doc pub const ATAN2_PI: i32 = #p;
    }
}

/// The `Inputs`, `Outputs` and `State` structs and `State::INIT`.
fn structs(module: &CompiledModule) -> TokenStream {
    let program = module.program();
    let input_fields = module
        .inputs()
        .iter()
        .zip(&program.inputs)
        .map(|(info, input)| {
            let doc = docs(&doc::input_field(&RustDialect, info, input));
            let (field, t) = (ident(&info.field), ty(info.format));
            quote! { #doc pub #field: #t }
        });
    let output_fields = module
        .outputs()
        .iter()
        .zip(&program.outputs)
        .map(|(info, output)| {
            let doc = docs(&doc::output_field(info, output));
            let (field, t) = (ident(&info.field), ty(info.format));
            quote! { #doc pub #field: #t }
        });
    let state_fields = module
        .states()
        .iter()
        .zip(&program.states)
        .map(|(info, state)| {
            let doc = docs(&doc::state_field(&RustDialect, info, state));
            let (field, t) = (ident(&info.field), ty(info.format));
            quote! { #doc pub #field: #t }
        });
    let init_fields = module.states().iter().map(|info| {
        let field = ident(&info.field);
        let v = int(i64::from(info.initial_raw));
        quote! { #field: #v }
    });
    let name = &program.name;
    let inputs_doc = docs(&[format!(
        "Inputs of `{name}::step`, raw fixed-point values (formats below)."
    )]);
    let outputs_doc = docs(&[format!(
        "Outputs of `{name}::step`, raw fixed-point values (formats below)."
    )]);
    let state_doc = docs(&[format!(
        "Persistent state of `{name}` ({} bytes of RAM).",
        module.ram_bytes()
    )]);
    let init_doc = docs(&["The state at reset: every field at its initial value.".to_string()]);
    quote! {
        #inputs_doc
        #[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
        pub struct Inputs {
            #(#input_fields),*
        }

        #outputs_doc
        #[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
        pub struct Outputs {
            #(#output_fields),*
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
    }
}

/// `step`: one `let` per local of the plan, the state updates, the outputs.
fn step_function(plan: &Plan) -> TokenStream {
    let module = plan.module;
    let lowered = module.lowered();
    let lets = plan.locals.iter().map(|&id| {
        let name = ident(plan.local_name(id));
        let t = ty(lowered.values[id].format);
        let value = expression(&plan.term(id));
        quote! { let #name: #t = #value; }
    });
    let updates = lowered
        .next_states
        .iter()
        .enumerate()
        .filter_map(|(index, next)| {
            let next = (*next)?;
            let field = ident(&module.states()[index].field);
            let value = expression(&plan.reference(next));
            Some(quote! { state.#field = #value; })
        });
    let outputs = module
        .outputs()
        .iter()
        .zip(&lowered.outputs)
        .map(|(info, &v)| {
            let field = ident(&info.field);
            let value = expression(&plan.reference(v));
            quote! { #field: #value }
        });
    let state_param = if module.states().is_empty() {
        quote! { _state }
    } else {
        quote! { state }
    };
    let inputs_param = if plan.reads_inputs() {
        quote! { inputs }
    } else {
        quote! { _inputs }
    };
    let step_doc = docs(&doc::step(module));
    quote! {
        #step_doc
        pub fn step(#state_param: &mut State, #inputs_param: &Inputs) -> Outputs {
            #(#lets)*
            #(#updates)*
            Outputs { #(#outputs),* }
        }
    }
}

/// The whole `pub mod <name> { ... }`, with the harness entry point when asked for.
pub(crate) fn module(module: &CompiledModule, harness: Harness) -> TokenStream {
    let plan = Plan::new(module, RESERVED);
    let module_doc = docs(&doc::module(&RustDialect, module));
    let name = ident(&module.program().name);
    let runtime = if module.lowered().values.is_empty() {
        quote! {}
    } else {
        runtime_use(&module.options().runtime_path)
    };
    let formats = format_constants(module);
    let coefficients = coefficient_constants(&plan);
    let tables = module.lowered().tables.iter().map(table_constants);
    let atan2 = atan2_constants(&plan);
    let structs = structs(module);
    let step = step_function(&plan);
    let harness = harness_function(module, harness);
    quote! {
        #module_doc
        pub mod #name {
            #runtime
            #formats
            #coefficients
            #(#tables)*
            #atan2
            #structs
            #step
            #harness
        }
    }
}

/// `step_words`, behind the harness's feature: [`step`] on raw words, for test benches
/// that drive every module the same way (the host's bit-exactness check against the
/// compiler's interpreter). Words are the raw fields as `i32`, in struct order; a missing
/// input word reads 0 and a missing state word keeps the state's initial value. Nothing
/// with [`Harness::Omitted`].
fn harness_function(module: &CompiledModule, harness: Harness) -> TokenStream {
    let Harness::Feature(feature) = harness else {
        return TokenStream::new();
    };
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
    let doc = docs(&[format!(
        "`step` on raw words (feature `{feature}`): inputs, states and outputs as `i32` in struct order. A missing input word reads 0, a missing state word keeps its initial value; the state words are updated in place."
    )]);
    quote! {
        #doc
        #[cfg(feature = #feature)]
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
