//! The invariants of the generated code, checked on its syntax tree (the committed copy,
//! which `committed_copy` holds equal to what the pipeline generates):
//! `#![no_std]` and `#![forbid(unsafe_code)]`, zero dependencies, no f32/f64 and no
//! i64/u64/i128/u128 anywhere, no heap types, no `unsafe`, no loops, no panicking macros or
//! `unwrap`/`expect`, no slice indexing, and a doc comment on every item.

use std::path::Path;

use syn::visit::Visit;

fn committed() -> (String, syn::File) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("asac2011/src/lib.rs");
    let source = std::fs::read_to_string(&path).unwrap_or_default();
    match syn::parse_file(&source) {
        Ok(file) => (source, file),
        Err(error) => panic!("{} does not parse: {error}", path.display()),
    }
}

#[derive(Default)]
struct Violations {
    found: Vec<String>,
}

const FORBIDDEN_TYPES: &[&str] = &[
    "f32", "f64", "i64", "u64", "i128", "u128", "Box", "Vec", "String", "Rc", "Arc",
];
const FORBIDDEN_CALLS: &[&str] = &["unwrap", "expect", "unwrap_unchecked"];
const FORBIDDEN_MACROS: &[&str] = &[
    "panic",
    "unreachable",
    "todo",
    "unimplemented",
    "assert",
    "assert_eq",
    "vec",
    "format",
];

impl<'ast> Visit<'ast> for Violations {
    fn visit_ident(&mut self, ident: &'ast proc_macro2::Ident) {
        let name = ident.to_string();
        if FORBIDDEN_TYPES.contains(&name.as_str()) {
            self.found.push(format!("forbidden type or name `{name}`"));
        }
    }
    fn visit_lit_float(&mut self, literal: &'ast syn::LitFloat) {
        self.found
            .push(format!("float literal {}", literal.base10_digits()));
    }
    fn visit_lit_int(&mut self, literal: &'ast syn::LitInt) {
        let suffix = literal.suffix();
        if ["i64", "u64", "i128", "u128", "f32", "f64"].contains(&suffix) {
            self.found.push(format!("literal with suffix {suffix}"));
        }
    }
    fn visit_expr_unsafe(&mut self, _: &'ast syn::ExprUnsafe) {
        self.found.push("unsafe block".into());
    }
    fn visit_item_fn(&mut self, item: &'ast syn::ItemFn) {
        if matches!(item.sig.safety, syn::Safety::Unsafe(_)) {
            self.found.push(format!("unsafe fn {}", item.sig.ident));
        }
        syn::visit::visit_item_fn(self, item);
    }
    fn visit_expr_loop(&mut self, _: &'ast syn::ExprLoop) {
        self.found.push("`loop`".into());
    }
    fn visit_expr_while(&mut self, _: &'ast syn::ExprWhile) {
        self.found.push("`while`".into());
    }
    fn visit_expr_for_loop(&mut self, _: &'ast syn::ExprForLoop) {
        self.found.push("`for` loop".into());
    }
    fn visit_expr_index(&mut self, index: &'ast syn::ExprIndex) {
        self.found
            .push(format!("indexing `{}`", quote::quote!(#index)));
    }
    fn visit_expr_method_call(&mut self, call: &'ast syn::ExprMethodCall) {
        if FORBIDDEN_CALLS.contains(&call.method.to_string().as_str()) {
            self.found.push(format!("call of `{}`", call.method));
        }
        syn::visit::visit_expr_method_call(self, call);
    }
    fn visit_macro(&mut self, mac: &'ast syn::Macro) {
        let name = mac
            .path
            .segments
            .last()
            .map(|s| s.ident.to_string())
            .unwrap_or_default();
        if FORBIDDEN_MACROS.contains(&name.as_str()) {
            self.found.push(format!("macro `{name}!`"));
        }
    }
    fn visit_item_extern_crate(&mut self, item: &'ast syn::ItemExternCrate) {
        self.found.push(format!("extern crate {}", item.ident));
    }
}

#[test]
fn the_generated_code_has_no_floats_no_64_bit_integers_no_heap_no_unsafe_no_loops_no_panics() {
    let (_, file) = committed();
    let mut violations = Violations::default();
    violations.visit_file(&file);
    assert!(
        violations.found.is_empty(),
        "violations:\n{}",
        violations.found.join("\n")
    );
}

#[test]
fn the_generated_crate_is_no_std_forbids_unsafe_and_has_no_dependencies() {
    let (source, _) = committed();
    assert!(source.contains("\n#![no_std]\n"));
    assert!(source.contains("\n#![forbid(unsafe_code)]\n"));
    let manifest =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("asac2011/Cargo.toml"))
            .unwrap_or_default();
    let dependencies = manifest
        .split("[dependencies]")
        .nth(1)
        .map(|rest| rest.split('[').next().unwrap_or("").trim().to_string())
        .unwrap_or_else(|| "missing".into());
    assert!(
        dependencies.is_empty(),
        "the generated crate must have no dependencies, has: {dependencies}"
    );
}

/// Every item, struct field and enum variant carries a `///` doc comment.
#[derive(Default)]
struct Undocumented {
    found: Vec<String>,
}

fn documented(attributes: &[syn::Attribute]) -> bool {
    attributes.iter().any(|a| a.path().is_ident("doc"))
}

impl<'ast> Visit<'ast> for Undocumented {
    fn visit_item(&mut self, item: &'ast syn::Item) {
        let (attributes, name): (&[syn::Attribute], String) = match item {
            syn::Item::Const(i) => (&i.attrs, i.ident.to_string()),
            syn::Item::Static(i) => (&i.attrs, i.ident.to_string()),
            syn::Item::Fn(i) => (&i.attrs, i.sig.ident.to_string()),
            syn::Item::Struct(i) => (&i.attrs, i.ident.to_string()),
            syn::Item::Enum(i) => (&i.attrs, i.ident.to_string()),
            syn::Item::Mod(i) => (&i.attrs, i.ident.to_string()),
            syn::Item::Type(i) => (&i.attrs, i.ident.to_string()),
            _ => (&[], String::new()),
        };
        if !name.is_empty() && !documented(attributes) {
            self.found.push(name);
        }
        syn::visit::visit_item(self, item);
    }
    fn visit_field(&mut self, field: &'ast syn::Field) {
        if !documented(&field.attrs) {
            self.found.push(format!(
                "field {:?}",
                field.ident.as_ref().map(ToString::to_string)
            ));
        }
    }
    fn visit_variant(&mut self, variant: &'ast syn::Variant) {
        if !documented(&variant.attrs) {
            self.found.push(format!("variant {}", variant.ident));
        }
        syn::visit::visit_variant(self, variant);
    }
    fn visit_impl_item_fn(&mut self, item: &'ast syn::ImplItemFn) {
        if !documented(&item.attrs) && !matches!(item.sig.ident.to_string().as_str(), "default") {
            self.found.push(format!("method {}", item.sig.ident));
        }
    }
}

#[test]
fn every_generated_item_has_a_doc_comment() {
    let (_, file) = committed();
    let mut undocumented = Undocumented::default();
    undocumented.visit_file(&file);
    assert!(
        undocumented.found.is_empty(),
        "undocumented: {:?}",
        undocumented.found
    );
}

#[test]
fn module_docs_state_format_range_and_error_bound() {
    let (source, _) = committed();
    for needle in ["Q", "range", "error"] {
        assert!(
            source.matches(needle).count() > 50,
            "the docs rarely mention `{needle}`"
        );
    }
}

#[test]
fn the_checks_catch_each_kind_of_violation() {
    let bad = r#"
        /// doc
        pub fn step(x: f32, y: &[i16]) -> i64 {
            let z = 1.5;
            loop {}
            while true {}
            for i in 0..3 {}
            let v: Vec<u8> = vec![1];
            let w = y[0];
            let q = Some(1).unwrap();
            unsafe { panic!("x") }
        }
        pub struct Undocumented;
    "#;
    let Ok(file) = syn::parse_file(bad) else {
        panic!("snippet must parse")
    };
    let mut violations = Violations::default();
    violations.visit_file(&file);
    for expected in [
        "f32",
        "i64",
        "float literal",
        "`loop`",
        "`while`",
        "`for` loop",
        "Vec",
        "macro `vec!`",
        "indexing",
        "`unwrap`",
        "unsafe block",
    ] {
        assert!(
            violations.found.iter().any(|v| v.contains(expected)),
            "missed {expected}: {:?}",
            violations.found
        );
    }
    let mut undocumented = Undocumented::default();
    undocumented.visit_file(&file);
    assert_eq!(undocumented.found, ["Undocumented"]);
}
