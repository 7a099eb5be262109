//! The emitted modules: they parse, contain no floats, 64-bit integers, `unsafe`, loops or
//! panicking calls, document every item, are deterministic, and — compiled by `rustc` as a
//! `#![no_std]` crate with `missing_docs` and warnings denied and overflow checks on — run
//! bit-exactly like the host interpreter on random and extreme raw inputs.

mod fixed_common;

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

use codegen::fixed::{CompiledModule, runtime_module};
use fixed_common::{Rng, cases, compiled};
use proc_macro2::{TokenStream, TokenTree};
use quote::quote;

fn walk(tokens: TokenStream, visit: &mut impl FnMut(&TokenTree, Option<&TokenTree>)) {
    let mut previous: Option<TokenTree> = None;
    for token in tokens {
        if let TokenTree::Group(group) = &token {
            walk(group.stream(), visit);
        }
        visit(&token, previous.as_ref());
        previous = Some(token);
    }
}

/// Everything the firmware must not contain, as offending token texts.
fn forbidden(tokens: TokenStream, allow_usize_casts: bool) -> Vec<String> {
    let banned = [
        "f32",
        "f64",
        "i64",
        "u64",
        "i128",
        "u128",
        "isize",
        "unsafe",
        "loop",
        "while",
        "for",
        "panic",
        "unwrap",
        "expect",
        "unreachable",
        "todo",
        "unimplemented",
        "Box",
        "Vec",
    ];
    let mut found = Vec::new();
    walk(tokens, &mut |token, previous| match token {
        TokenTree::Ident(ident) => {
            let text = ident.to_string();
            let cast = matches!(previous, Some(TokenTree::Ident(p)) if p == "as");
            if banned.contains(&text.as_str()) || (text == "usize" && !(allow_usize_casts && cast))
            {
                found.push(text);
            }
        }
        TokenTree::Literal(literal) => {
            let text = literal.to_string();
            let numeric = text.starts_with(|c: char| c.is_ascii_digit() || c == '-');
            let hex = text.starts_with("0x");
            let float = text.contains('.')
                || (!hex && (text.contains('e') || text.contains('E')))
                || text.ends_with("f32")
                || text.ends_with("f64");
            if numeric && float {
                found.push(text);
            }
        }
        _ => {}
    });
    found
}

fn has_doc(attrs: &[syn::Attribute]) -> bool {
    attrs.iter().any(|a| a.path().is_ident("doc"))
}

/// Names of items (and fields) without a doc comment.
fn undocumented(items: &[syn::Item]) -> Vec<String> {
    let mut missing = Vec::new();
    for item in items {
        match item {
            syn::Item::Const(c) if !has_doc(&c.attrs) => missing.push(c.ident.to_string()),
            syn::Item::Fn(f) if !has_doc(&f.attrs) => missing.push(f.sig.ident.to_string()),
            syn::Item::Struct(s) => {
                if !has_doc(&s.attrs) {
                    missing.push(s.ident.to_string());
                }
                for field in &s.fields {
                    if !has_doc(&field.attrs) {
                        missing.push(format!(
                            "{}.{:?}",
                            s.ident,
                            field.ident.as_ref().map(|i| i.to_string())
                        ));
                    }
                }
            }
            syn::Item::Impl(i) => {
                for item in &i.items {
                    if let syn::ImplItem::Const(c) = item
                        && !has_doc(&c.attrs)
                    {
                        missing.push(c.ident.to_string());
                    }
                }
            }
            syn::Item::Mod(m) => {
                if !has_doc(&m.attrs) {
                    missing.push(m.ident.to_string());
                }
                if let Some((_, items)) = &m.content {
                    missing.extend(undocumented(items));
                }
            }
            _ => {}
        }
    }
    missing
}

#[test]
fn emitted_modules_parse_and_use_only_16_and_32_bit_integers() {
    for case in cases() {
        let module = compiled(&case.program);
        let tokens = module.tokens();
        let file: syn::File = match syn::parse2(tokens.clone()) {
            Ok(file) => file,
            Err(error) => panic!("{}: {error}", case.program.name),
        };
        assert_eq!(file.items.len(), 1, "one `pub mod`");
        assert_eq!(
            forbidden(tokens, false),
            Vec::<String>::new(),
            "{}",
            case.program.name
        );
        assert_eq!(
            undocumented(&file.items),
            Vec::<String>::new(),
            "{}",
            case.program.name
        );
        let source = module.source();
        assert!(source.contains(&format!("pub mod {}", case.program.name)));
        assert!(source.contains("pub fn step(") && source.contains("pub const INIT: State"));
    }
}

#[test]
fn the_runtime_module_is_spliced_documented_and_float_free() {
    let tokens = runtime_module();
    let file: syn::File = match syn::parse2(tokens.clone()) {
        Ok(file) => file,
        Err(error) => panic!("runtime: {error}"),
    };
    assert_eq!(forbidden(tokens, true), Vec::<String>::new());
    assert_eq!(undocumented(&file.items), Vec::<String>::new());
    let text = file
        .items
        .iter()
        .map(|i| quote!(#i).to_string())
        .collect::<String>();
    for function in [
        "fn mul16",
        "fn div32_16",
        "fn shr_round32",
        "fn lookup",
        "fn atan2",
    ] {
        assert!(text.contains(function), "{function} missing");
    }
}

#[test]
fn emission_is_deterministic() {
    for case in cases() {
        let first = compiled(&case.program).tokens().to_string();
        let second = compiled(&case.program.clone()).tokens().to_string();
        assert_eq!(first, second, "{}", case.program.name);
        assert_eq!(
            compiled(&case.program).source(),
            compiled(&case.program).source()
        );
    }
}

fn rustc(arguments: &[&str], directory: &Path) -> (bool, String) {
    let output = Command::new(std::env::var("RUSTC").unwrap_or_else(|_| "rustc".into()))
        .args(arguments)
        .current_dir(directory)
        .output();
    match output {
        Ok(output) => (
            output.status.success(),
            String::from_utf8_lossy(&output.stderr).into_owned(),
        ),
        Err(error) => (false, format!("cannot run rustc: {error}")),
    }
}

fn scratch_directory() -> PathBuf {
    let directory = Path::new(env!("CARGO_TARGET_TMPDIR")).join("fixed_emit");
    if let Err(error) = std::fs::create_dir_all(&directory) {
        panic!("{}: {error}", directory.display());
    }
    directory
}

/// A `main` that reads `program states... inputs...` lines and prints outputs and states.
fn harness(modules: &[CompiledModule]) -> String {
    let mut main = String::from(
        "#![deny(warnings)]\n#[allow(missing_docs, dead_code)]\nmod generated {\n    include!(\"generated.rs\");\n}\n\nfn main() {\n    use std::io::BufRead;\n    for line in std::io::stdin().lock().lines() {\n        let line = line.unwrap_or_default();\n        let mut words = line.split_whitespace();\n        let name = words.next().unwrap_or_default().to_string();\n        let v: Vec<i64> = words.map(|w| w.parse().unwrap_or(0)).collect();\n        match name.as_str() {\n",
    );
    for module in modules {
        let name = &module.program().name;
        let states = module.states();
        let state_fields: Vec<String> = states
            .iter()
            .enumerate()
            .map(|(j, s)| format!("{}: v[{j}] as {}", s.field, s.format.rust_type()))
            .collect();
        let input_fields: Vec<String> = module
            .inputs()
            .iter()
            .enumerate()
            .map(|(i, f)| {
                format!(
                    "{}: v[{}] as {}",
                    f.field,
                    states.len() + i,
                    f.format.rust_type()
                )
            })
            .collect();
        let _ = writeln!(main, "            \"{name}\" => {{");
        let _ = writeln!(
            main,
            "                let mut state = generated::{name}::State {{ {} }};",
            state_fields.join(", ")
        );
        let _ = writeln!(
            main,
            "                let inputs = generated::{name}::Inputs {{ {} }};",
            input_fields.join(", ")
        );
        let _ = writeln!(
            main,
            "                let outputs = generated::{name}::step(&mut state, &inputs);"
        );
        let mut printed = Vec::new();
        for output in module.outputs() {
            printed.push(format!("i64::from(outputs.{})", output.field));
        }
        for state in states {
            printed.push(format!("i64::from(state.{})", state.field));
        }
        let _ = writeln!(
            main,
            "                let values: Vec<i64> = vec![{}];",
            printed.join(", ")
        );
        let _ = writeln!(main, "                println!(\"{{values:?}}\");");
        let _ = writeln!(main, "            }}");
    }
    main.push_str("            _ => println!(\"unknown\"),\n        }\n    }\n}\n");
    main
}

fn random_raw(rng: &mut Rng, bits: u32, signed: bool) -> i64 {
    let (lo, hi) = match (bits, signed) {
        (16, true) => (i64::from(i16::MIN), i64::from(i16::MAX)),
        (16, false) => (0, i64::from(u16::MAX)),
        (_, true) => (i64::from(i32::MIN), i64::from(i32::MAX)),
        (_, false) => (0, i64::from(i32::MAX)),
    };
    match rng.integer(0, 9) {
        0 => lo,
        1 => hi,
        2 => 0,
        _ => rng.integer(lo, hi),
    }
}

#[test]
fn the_generated_crate_builds_no_std_and_matches_the_interpreter_bit_for_bit() {
    let modules: Vec<CompiledModule> = cases().iter().map(|c| compiled(&c.program)).collect();
    let module_tokens: Vec<TokenStream> = modules.iter().map(CompiledModule::tokens).collect();
    let runtime = runtime_module();
    let items = quote! { #runtime #(#module_tokens)* };
    let file: syn::File = match syn::parse2(items) {
        Ok(file) => file,
        Err(error) => panic!("{error}"),
    };
    let directory = scratch_directory();
    let write = |name: &str, text: &str| {
        if let Err(error) = std::fs::write(directory.join(name), text) {
            panic!("{name}: {error}");
        }
    };
    write("generated.rs", &prettyplease::unparse(&file));
    write(
        "lib.rs",
        "//! The test programs' firmware.\n#![no_std]\n#![forbid(unsafe_code)]\n#![deny(missing_docs, warnings)]\ninclude!(\"generated.rs\");\n",
    );
    let (ok, errors) = rustc(
        &[
            "--edition",
            "2024",
            "--crate-type",
            "lib",
            "-C",
            "overflow-checks=on",
            "--crate-name",
            "firmware",
            "lib.rs",
        ],
        &directory,
    );
    assert!(ok, "the generated crate does not build:\n{errors}");

    write("main.rs", &harness(&modules));
    let (ok, errors) = rustc(
        &[
            "--edition",
            "2024",
            "-C",
            "overflow-checks=on",
            "-C",
            "debug-assertions=on",
            "-o",
            "harness",
            "main.rs",
        ],
        &directory,
    );
    assert!(ok, "the harness does not build:\n{errors}");

    let mut rng = Rng::new(2024);
    let mut script = String::new();
    let mut expected = Vec::new();
    for module in &modules {
        for _ in 0..2000 {
            let states: Vec<i64> = module
                .states()
                .iter()
                .map(|s| random_raw(&mut rng, s.format.bits, true))
                .collect();
            let inputs: Vec<i64> = module
                .inputs()
                .iter()
                .map(|i| random_raw(&mut rng, i.format.bits, i.format.signed))
                .collect();
            let words: Vec<String> = states.iter().chain(&inputs).map(i64::to_string).collect();
            let _ = writeln!(script, "{} {}", module.program().name, words.join(" "));
            let mut held: Vec<i32> = states.iter().map(|&s| s as i32).collect();
            let raw: Vec<i32> = inputs.iter().map(|&i| i as i32).collect();
            let outputs = module.run(&mut held, &raw);
            let values: Vec<i64> = outputs.iter().chain(&held).map(|&v| i64::from(v)).collect();
            expected.push(format!("{values:?}"));
        }
    }
    write("vectors.txt", &script);
    let vectors = match std::fs::File::open(directory.join("vectors.txt")) {
        Ok(file) => file,
        Err(error) => panic!("vectors: {error}"),
    };
    let output = Command::new(directory.join("harness"))
        .stdin(Stdio::from(vectors))
        .output();
    let output = match output {
        Ok(output) => output,
        Err(error) => panic!("harness: {error}"),
    };
    assert!(output.status.success(), "the harness panicked");
    let lines: Vec<String> = String::from_utf8_lossy(&output.stdout)
        .lines()
        .map(String::from)
        .collect();
    assert_eq!(lines.len(), expected.len());
    for (index, (got, want)) in lines.iter().zip(&expected).enumerate() {
        assert_eq!(got, want, "vector {index}: firmware vs interpreter");
    }

    // Clippy on the generated crate, when the driver is installed.
    let clippy = Command::new("clippy-driver")
        .args([
            "--edition",
            "2024",
            "--crate-type",
            "lib",
            "--crate-name",
            "firmware_clippy",
            "-D",
            "warnings",
            "lib.rs",
        ])
        .current_dir(&directory)
        .output();
    match clippy {
        Ok(output) => assert!(
            output.status.success(),
            "clippy on the generated crate:\n{}",
            String::from_utf8_lossy(&output.stderr)
        ),
        Err(error) => println!("clippy-driver not run: {error}"),
    }
}
