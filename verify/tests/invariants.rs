//! Invariants of `verify`'s dependencies.
//!
//! - The float reference never calls codegen: `verify` does not depend on `codegen` (nor
//!   its proc-macro), so nothing in the float reference can reach codegen's IR.
//! - `verify` does not depend on `generated`: the firmware under test comes in at run time
//!   through the `Firmware` trait (a runner per spec links both), so a spec edit never
//!   recompiles `verify`. Only its tests and benches use the `generated` crate.
//! - There is one flat-program compiler, in `model-spec`: neither `design` nor `verify`
//!   walks expression trees itself.

/// The names of the dependencies in the `[section]` table of verify's manifest.
fn dependencies(section: &str) -> Vec<String> {
    let manifest = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/Cargo.toml"))
        .expect("verify's manifest");
    let header = format!("[{section}]");
    manifest
        .lines()
        .map(str::trim)
        .skip_while(|line| *line != header)
        .skip(1)
        .take_while(|line| !line.starts_with('['))
        .filter(|line| !line.is_empty() && !line.starts_with('#'))
        .filter_map(|line| line.split(['.', ' ', '=']).next())
        .map(str::to_string)
        .collect()
}

#[test]
fn the_float_reference_never_calls_codegen() {
    for section in ["dependencies", "dev-dependencies", "build-dependencies"] {
        let names = dependencies(section);
        assert!(
            !names.iter().any(|n| n == "codegen" || n == "codegen-macro"),
            "verify's [{section}] has {names:?}"
        );
    }
    for file in ["float.rs", "estimation.rs", "fixed.rs", "suite.rs"] {
        let source = std::fs::read_to_string(format!("{}/src/{file}", env!("CARGO_MANIFEST_DIR")))
            .expect("source");
        assert!(!source.contains("codegen::"), "{file} names codegen");
    }
}

/// The operation nodes of `Expr`: code that names them walks expression trees.
const EXPR_OPERATIONS: [&str; 9] = [
    "Expr::Neg",
    "Expr::Add",
    "Expr::Sub",
    "Expr::Mul",
    "Expr::Div",
    "Expr::Pow",
    "Expr::Call",
    "Expr::*",
    "Expr::{",
];

/// The lines of `source` that name an operation node of `Expr`.
fn tree_walking_lines(source: &str) -> Vec<String> {
    source
        .lines()
        .enumerate()
        .filter(|(_, line)| EXPR_OPERATIONS.iter().any(|op| line.contains(op)))
        .map(|(index, line)| format!("{}: {}", index + 1, line.trim()))
        .collect()
}

/// Every `.rs` file below `dir`, build output left out.
fn rust_files(dir: &std::path::Path, files: &mut Vec<std::path::PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for entry in entries.flatten() {
        let path = entry.path();
        let name = entry.file_name();
        if path.is_dir() {
            if name != "target" && !name.to_string_lossy().starts_with('.') {
                rust_files(&path, files);
            }
        } else if path.extension().is_some_and(|ext| ext == "rs") {
            files.push(path);
        }
    }
}

/// Invariant: one flat-program compiler. Spec expressions become evaluation programs only
/// in `model-spec/src/flat/`; design's interval grids and verify's plant, estimator and
/// laws call it. A compiler or evaluator of `Expr` must match on its operation nodes, so
/// no source file under `design/` or `verify/` may name one (building trees with the
/// lower-case constructors, or matching `Expr::Var` and `Expr::Num`, is fine).
#[test]
fn one_flat_program_compiler() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    // The check recognizes a real compiler: the flat one.
    let flat = std::fs::read_to_string(root.join("model-spec/src/flat/compile.rs"))
        .expect("the flat compiler's source");
    assert!(tree_walking_lines(&flat).len() >= 7);
    assert!(tree_walking_lines("Expr::add(a, b); Expr::Var(name); Expr::Num(1.0)").is_empty());
    let mut files = Vec::new();
    for crate_dir in ["design", "verify"] {
        rust_files(&root.join(crate_dir), &mut files);
    }
    assert!(files.len() > 40, "{} files found", files.len());
    let offenders: Vec<String> = files
        .iter()
        .filter(|path| !path.ends_with("tests/invariants.rs"))
        .flat_map(|path| {
            let source = std::fs::read_to_string(path).unwrap_or_default();
            tree_walking_lines(&source)
                .into_iter()
                .map(move |line| format!("{}:{line}", path.display()))
        })
        .collect();
    assert!(
        offenders.is_empty(),
        "walk expressions with model_spec::flat instead:\n{}",
        offenders.join("\n")
    );
}

#[test]
fn verify_does_not_depend_on_generated() {
    let normal = dependencies("dependencies");
    assert!(normal.iter().any(|n| n == "model-spec"), "{normal:?}");
    assert!(!normal.iter().any(|n| n == "generated"), "{normal:?}");
    assert!(
        dependencies("dev-dependencies")
            .iter()
            .any(|n| n == "generated"),
        "the tests use the bundled firmware"
    );
    for entry in std::fs::read_dir(concat!(env!("CARGO_MANIFEST_DIR"), "/src")).expect("src") {
        let path = entry.expect("entry").path();
        let source = std::fs::read_to_string(&path).expect("source");
        assert!(
            !source.contains("generated::"),
            "{} names the generated crate",
            path.display()
        );
    }
}
