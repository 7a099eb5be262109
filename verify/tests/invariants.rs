//! Invariant: the float reference never calls codegen. `verify` links the generated
//! firmware as a crate and does not depend on `codegen` itself, so nothing in the float
//! reference can reach codegen's IR.

#[test]
fn the_float_reference_never_calls_codegen() {
    let manifest = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/Cargo.toml"))
        .expect("verify's manifest");
    let dependencies: Vec<&str> = manifest
        .lines()
        .map(str::trim)
        .filter(|line| {
            line.split(['.', ' ', '='])
                .next()
                .is_some_and(|name| name == "codegen" || name == "codegen-macro")
        })
        .collect();
    assert!(
        dependencies.is_empty(),
        "verify depends on {dependencies:?}"
    );
    assert!(manifest.contains("generated.workspace = true"));
    for file in ["float.rs", "estimation.rs", "fixed.rs", "suite.rs"] {
        let source = std::fs::read_to_string(format!("{}/src/{file}", env!("CARGO_MANIFEST_DIR")))
            .expect("source");
        assert!(!source.contains("codegen::"), "{file} names codegen");
    }
}
