//! What the emitted Rust and C say and how they read, on the bundled firmware: every
//! printed error bound is at least the proven one (bounds are rounded up) and close to it;
//! no expression nests deeper than `emit::MAX_DEPTH` calls and no local is a pure alias;
//! the C uses exact-width integer types only (no floats, no 64-bit types, no heap, no
//! loops, no mutable globals), and documents every item; and no number in either robot's
//! Rust or C carries float noise.

mod c_common;

use c_common::{c_files, firmware};
use codegen::emit::MAX_DEPTH;
use codegen::fixed::{CompiledModule, StateErrorBound};

/// The cells of the doc table row that starts with `` | `name` | `` in `text`, from the
/// first such row after `after` (the module's own docs).
fn row<'a>(text: &'a str, after: &str, name: &str) -> Vec<&'a str> {
    let start = text.find(after).unwrap_or(0);
    let needle = format!("| `{name}` |");
    let Some(line) = text[start..].lines().find(|l| l.contains(&needle)) else {
        panic!("no row for `{name}` after `{after}`")
    };
    let row = &line[line.find('|').unwrap_or(0)..];
    row.trim_matches('|').split('|').map(str::trim).collect()
}

fn printed(cell: &str) -> f64 {
    match cell.parse::<f64>() {
        Ok(value) => value,
        Err(_) if cell == "unbounded" => f64::INFINITY,
        Err(_) => panic!("`{cell}` is not a printed bound"),
    }
}

/// Every proven bound of `module` against the cell its docs print for it.
fn check_bounds(text: &str, module: &CompiledModule, anchor: &str) -> usize {
    let mut checked = 0;
    let mut check = |what: String, cell: &str, proven: f64| {
        let shown = printed(cell);
        assert!(
            shown >= proven,
            "{what}: printed {cell} is below the proven {proven:e}"
        );
        assert!(
            shown <= proven * 1.002 || proven == 0.0 && shown == 0.0 || shown.is_infinite(),
            "{what}: printed {cell} is far above the proven {proven:e}"
        );
        checked += 1;
    };
    for info in module.outputs() {
        let cells = row(text, anchor, &info.name);
        let name = format!("{anchor}: output {}", info.name);
        check(format!("{name} one step"), cells[3], info.error_bound);
        check(
            format!("{name} arithmetic"),
            cells[4],
            info.arithmetic_error_bound,
        );
        if let Some(steady) = info.steady_error_bound {
            check(format!("{name} trajectory"), cells[5], steady);
        }
    }
    let states_table = &text[text.find(anchor).unwrap_or(0)..];
    for info in module.states() {
        let cells = row(states_table, "| state | format |", &info.name);
        let name = format!("{anchor}: state {}", info.name);
        if let Some(update) = info.update_error {
            check(format!("{name} update"), cells[2], update);
        }
        if let StateErrorBound::Invariant(e) = info.trajectory {
            check(format!("{name} trajectory"), cells[3], e);
        }
    }
    checked
}

#[test]
fn every_printed_bound_is_at_least_the_proven_one_in_both_languages() {
    let firmware = firmware();
    let (_, header, _) = c_files(firmware);
    let mut checked = 0;
    for module in &firmware.modules {
        let rust = module.source();
        checked += check_bounds(&rust, module, "# Error bounds");
        let anchor = format!("Spec entry: `{}`", module.program().origin);
        let start = header.find(&anchor).unwrap_or(0);
        checked += check_bounds(&header[start..], module, "# Error bounds");
    }
    println!("{checked} printed bounds checked");
    assert!(checked > 40);
}

/// The depth of nested calls in a Rust expression.
fn depth(expr: &syn::Expr) -> usize {
    match expr {
        syn::Expr::Call(call) => 1 + call.args.iter().map(depth).max().unwrap_or(0),
        syn::Expr::Paren(inner) => depth(&inner.expr),
        syn::Expr::Reference(inner) => depth(&inner.expr),
        _ => 0,
    }
}

#[test]
fn the_emitted_rust_nests_shallowly_and_binds_no_aliases() {
    let firmware = firmware();
    let mut deepest = 0;
    for module in &firmware.modules {
        let source = module.source();
        let file: syn::File = match syn::parse_str(&source) {
            Ok(file) => file,
            Err(error) => panic!("{}: {error}", module.program().name),
        };
        let Some(syn::Item::Mod(item)) = file.items.first() else {
            panic!("no module")
        };
        let Some((_, items)) = &item.content else {
            panic!("empty module")
        };
        for item in items {
            let syn::Item::Fn(function) = item else {
                continue;
            };
            if function.sig.ident != "step" {
                continue;
            }
            for statement in &function.block.stmts {
                let exprs: Vec<&syn::Expr> = match statement {
                    syn::Stmt::Local(local) => {
                        let Some(init) = &local.init else { continue };
                        assert!(
                            !matches!(&*init.expr, syn::Expr::Path(_)),
                            "{}: a pure alias: {}",
                            module.program().name,
                            quote::quote!(#local)
                        );
                        vec![&init.expr]
                    }
                    syn::Stmt::Expr(syn::Expr::Struct(outputs), _) => {
                        outputs.fields.iter().map(|f| &f.expr).collect()
                    }
                    syn::Stmt::Expr(syn::Expr::Assign(assign), _) => vec![&assign.right],
                    _ => continue,
                };
                for expr in exprs {
                    let d = depth(expr);
                    deepest = deepest.max(d);
                    assert!(
                        d <= MAX_DEPTH,
                        "{}: nested {d} deep: {}",
                        module.program().name,
                        quote::quote!(#expr)
                    );
                }
            }
        }
    }
    println!("deepest expression: {deepest} calls (limit {MAX_DEPTH})");
}

#[test]
fn the_c_uses_exact_width_integers_only_and_documents_every_item() {
    let firmware = firmware();
    let (_, header, source) = c_files(firmware);
    let runtime = codegen::emit::c::RUNTIME_HEADER;
    for (name, text) in [
        ("header", &header),
        ("source", &source),
        ("fx.h", &runtime.to_string()),
    ] {
        // Code only: comments removed.
        let mut code = String::new();
        let mut rest = text.as_str();
        while let Some(start) = rest.find("/*") {
            code.push_str(&rest[..start]);
            let end = rest[start..]
                .find("*/")
                .map_or(rest.len(), |e| start + e + 2);
            rest = &rest[end..];
        }
        code.push_str(rest);
        let words: Vec<&str> = code
            .split(|c: char| !(c.is_ascii_alphanumeric() || c == '_'))
            .filter(|w| !w.is_empty())
            .collect();
        for banned in [
            "float", "double", "long", "int64_t", "uint64_t", "malloc", "calloc", "realloc",
            "free", "for", "while", "do", "goto", "int", "short", "char", "unsigned", "signed",
        ] {
            assert!(!words.contains(&banned), "{name} uses `{banned}`");
        }
        // No literal needs more than 32 bits.
        for word in &words {
            if let Ok(value) = word.trim_end_matches('u').parse::<u64>() {
                assert!(value <= u64::from(u32::MAX), "{name}: literal {word}");
            }
        }
        // Every definition and declaration at file scope is documented, and none is a
        // mutable object.
        let lines: Vec<&str> = text.lines().collect();
        for (k, line) in lines.iter().enumerate() {
            let item = line.starts_with("#define ")
                || line.starts_with("static ")
                || line.starts_with("    static const ")
                || line.starts_with("typedef ")
                || line.starts_with("void ")
                // A struct member or an enumerator of the API.
                || name == "header"
                    && line.starts_with("    ")
                    && !line.starts_with("     ")
                    && !line.trim_start().starts_with("/*")
                    && !line.trim_start().starts_with('*')
                    && (line.ends_with(';') || line.ends_with(','));
            if !item || line.starts_with("#define TWSBR_FX_H") || line.contains("_H\n") {
                continue;
            }
            if line.starts_with("#define ") && line.trim_end().ends_with("_H") {
                continue;
            }
            let previous = lines[..k]
                .iter()
                .rev()
                .find(|l| !l.trim().is_empty())
                .copied()
                .unwrap_or("");
            assert!(
                previous.trim_end().ends_with("*/")
                    || previous.starts_with("#if defined(TWSBR_HARNESS)"),
                "{name}: `{line}` has no doc comment"
            );
            // A `static` function is internal linkage, not an object.
            if line.starts_with("static ") && !line.contains('(') {
                assert!(
                    line.starts_with("static const "),
                    "{name}: a mutable global: `{line}`"
                );
            }
        }
    }
}

#[test]
fn no_c_function_calls_itself() {
    let firmware = firmware();
    let (_, _, source) = c_files(firmware);
    for text in [codegen::emit::c::RUNTIME_HEADER, source.as_str()] {
        let definitions: Vec<(usize, String)> = text
            .match_indices("\n{")
            .filter_map(|(end, _)| {
                let signature = text[..end].lines().last()?;
                let name = signature.split('(').next()?.split_whitespace().last()?;
                Some((end, name.to_string()))
            })
            .collect();
        for (k, (start, name)) in definitions.iter().enumerate() {
            let end = definitions.get(k + 1).map_or(text.len(), |d| d.0);
            let body = &text[*start..end];
            let body = &body[..body.find("\n}").unwrap_or(body.len())];
            assert!(!body.contains(&format!("{name}(")), "`{name}` calls itself");
        }
        assert!(definitions.len() > 10);
    }
}

/// Constants are named by role: every coefficient that holds one of the program's named
/// constants carries that constant's name (`NEG_` before it for its negation, a counter
/// after it in a second format), in both languages; only folded coefficients fall back to
/// their item and a counter. Pole placement reads `K_THETA`…`K_X_DOT` and `TORQUE_LIMIT`.
#[test]
fn coefficients_holding_a_named_constant_are_named_after_it() {
    use codegen::emit::{Name, Plan, upper};
    use codegen::fixed::Op;
    let firmware = firmware();
    let mut by_role = 0;
    for module in &firmware.modules {
        let plan = Plan::new(module, &[]);
        for (id, value) in module.lowered().values.iter().enumerate() {
            let (Op::Const { .. }, Some(held)) = (&value.op, &value.constant) else {
                continue;
            };
            let Some(Name::Constant(name)) = &plan.names[id] else {
                continue;
            };
            let role = if held.negated {
                format!("NEG_{}", upper(&held.name))
            } else {
                upper(&held.name)
            };
            let counted = name
                .strip_prefix(&format!("{role}_"))
                .is_some_and(|n| n.parse::<u32>().is_ok());
            // A state's clamp bound reuses the state's own limit constant.
            let limit = name.ends_with("_MIN") || name.ends_with("_MAX");
            assert!(
                *name == role || counted || limit,
                "{}: the coefficient holding `{}` is named `{name}`",
                module.program().name,
                held.name
            );
            by_role += 1;
        }
    }
    assert!(by_role > 0, "no coefficient holds a named constant");
    let pole_placement = firmware
        .modules
        .iter()
        .find(|m| m.program().name == "pole_placement")
        .unwrap_or_else(|| panic!("the bundled firmware has no pole_placement"));
    let names: Vec<String> = Plan::new(pole_placement, &[])
        .coefficients
        .iter()
        .map(|c| c.name.clone())
        .collect();
    for expected in ["K_THETA", "K_THETA_DOT", "K_X", "K_X_DOT", "TORQUE_LIMIT"] {
        assert!(
            names.iter().any(|n| n == expected),
            "{expected} not in {names:?}"
        );
    }
    let (_, _, source) = c_files(firmware);
    assert!(
        source.contains("POLE_PLACEMENT_K_THETA_DOT"),
        "the C names it too"
    );
}

/// A coefficient that holds no named constant is named after the family of the item it
/// came from, never after one step of an unrolled iteration (`X_DDOT_K4`, not the
/// `X_DDOT_0_K2` that `x_ddot_1` and `x_ddot_2` would read); a clamp to a state's declared
/// range holds that range's named bound (`THETA_LIMIT` in `kalman_init`'s chord steps).
#[test]
fn fallback_names_follow_the_item_family_and_clamp_bounds_their_state() {
    use codegen::emit::Plan;
    let firmware = firmware();
    let mut fallbacks = 0;
    for module in &firmware.modules {
        for coefficient in &Plan::new(module, &[]).coefficients {
            let Some((base, counter)) = coefficient.name.rsplit_once("_K") else {
                continue;
            };
            if counter.parse::<u32>().is_err() {
                continue;
            }
            fallbacks += 1;
            let step = base.rsplit_once('_').map(|(_, s)| s).unwrap_or("");
            assert!(
                step.is_empty() || !step.bytes().all(|b| b.is_ascii_digit()),
                "{}: `{}` is named after one step of an iteration",
                module.program().name,
                coefficient.name
            );
        }
    }
    assert!(fallbacks > 0, "no fallback name to check");
    let kalman_init = firmware
        .modules
        .iter()
        .find(|m| m.program().name == "kalman_init")
        .unwrap_or_else(|| panic!("the bundled firmware has no kalman_init"));
    let names: Vec<String> = Plan::new(kalman_init, &[])
        .coefficients
        .iter()
        .map(|c| c.name.clone())
        .collect();
    for expected in ["THETA_LIMIT", "NEG_THETA_LIMIT", "X_DDOT_K0"] {
        assert!(
            names.iter().any(|n| n == expected),
            "{expected} not in {names:?}"
        );
    }
}

/// The decimal numbers of `text` (a `.` between digits) with more significant digits than
/// `doc::number` prints (13: the shortest form within 1e-12): float noise such as
/// `0.09999999999999999` from a value printed with `{}`.
fn noisy_numbers(text: &str) -> Vec<String> {
    text.split(|c: char| !(c.is_ascii_digit() || c == '.'))
        .filter(|token| {
            let parts: Vec<&str> = token.split('.').collect();
            parts.len() == 2 && !parts[0].is_empty() && !parts[1].is_empty()
        })
        .filter(|token| {
            let digits: String = token.chars().filter(char::is_ascii_digit).collect();
            digits.trim_start_matches('0').trim_end_matches('0').len() > 13
        })
        .map(str::to_string)
        .collect()
}

#[test]
fn no_printed_number_carries_float_noise_for_either_robot() {
    assert_eq!(
        noisy_numbers("x 0.09999999999999999 rad"),
        ["0.09999999999999999"]
    );
    assert!(noisy_numbers("1.190476190476 and 2066091627 and v1.2").is_empty());
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    for robot in ["asac2011", "pocket"] {
        let path = root.join(format!("model-spec/robots/{robot}.toml"));
        let spec = match model_spec::Spec::load(&path) {
            Ok(spec) => spec,
            Err(diagnostics) => panic!("{robot}:\n{diagnostics}"),
        };
        let generated = match codegen::generate::generate(&spec) {
            Ok(generated) => generated,
            Err(error) => panic!("{robot}: {error}"),
        };
        let rust = match generated.library_source() {
            Ok(source) => source,
            Err(error) => panic!("{robot}: {error}"),
        };
        let mut texts = vec![("lib.rs".to_string(), rust)];
        texts.extend(generated.c_sources());
        for (file, text) in &texts {
            let noisy = noisy_numbers(text);
            assert!(noisy.is_empty(), "{robot} {file}: {noisy:?}");
        }
    }
}
