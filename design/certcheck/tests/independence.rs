//! The checker shares no code with the solver path: its manifest depends on neither
//! `design`, `nalgebra`, clarabel nor any other crate of the workspace.

#[test]
fn the_checker_shares_no_code_with_the_solver() {
    let manifest = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/Cargo.toml"))
        .unwrap_or_else(|error| panic!("cannot read the manifest: {error}"));
    let dependencies: Vec<&str> = manifest
        .split("[dependencies]")
        .nth(1)
        .unwrap_or("")
        .split("\n[")
        .next()
        .unwrap_or("")
        .lines()
        .filter_map(|line| line.split(['.', '=', ' ']).next())
        .filter(|name| !name.is_empty() && !name.starts_with('#'))
        .collect();
    let allowed = [
        "num-bigint",
        "num-integer",
        "num-rational",
        "num-traits",
        "serde",
        "serde_json",
        "thiserror",
    ];
    assert!(!dependencies.is_empty());
    for dependency in &dependencies {
        assert!(
            allowed.contains(dependency),
            "the checker depends on {dependency}: it must share no code with the solver path"
        );
    }
}
