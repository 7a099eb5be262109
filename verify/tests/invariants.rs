//! Invariants of `verify`'s dependencies.
//!
//! - The float reference never calls codegen: `verify` does not depend on `codegen` (nor
//!   its proc-macro), so nothing in the float reference can reach codegen's IR.
//! - `verify` does not depend on `generated`: the firmware under test comes in at run time
//!   through the `Firmware` trait (a runner per spec links both), so a spec edit never
//!   recompiles `verify`. Only its tests and benches use the `generated` crate.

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
