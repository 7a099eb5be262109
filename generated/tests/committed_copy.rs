//! The readable copies of the firmware committed in `generated/asac2011/` (Rust) and
//! `generated/asac2011-c/` (C) are what the pipeline generates from the bundled spec today,
//! byte for byte; and generating twice gives the same bytes (determinism).

use std::path::Path;

fn firmware() -> codegen::generate::GeneratedFirmware {
    let spec = match model_spec::Spec::bundled() {
        Ok(spec) => spec,
        Err(diagnostics) => panic!("bundled spec:\n{diagnostics}"),
    };
    let generated = match codegen::generate::generate(&spec) {
        Ok(generated) => generated,
        Err(error) => panic!("generate: {error}"),
    };
    // Codegen re-checks the pole-placement certificate with the gains in its own formats.
    match &generated.quantized_certificate {
        Some(certificate) => assert!(
            certificate.holds,
            "{}: {}",
            certificate.name, certificate.detail
        ),
        None => panic!("no certificate for the firmware's quantized gains"),
    }
    generated
}

fn regenerate() -> (String, String) {
    let generated = firmware();
    let library = match generated.library_source() {
        Ok(source) => source,
        Err(error) => panic!("emit: {error}"),
    };
    (library, generated.cargo_manifest())
}

#[test]
fn the_committed_copy_is_up_to_date() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("asac2011");
    let (library, manifest) = regenerate();
    for (relative, fresh) in [("src/lib.rs", &library), ("Cargo.toml", &manifest)] {
        let path = root.join(relative);
        let committed = std::fs::read_to_string(&path).unwrap_or_default();
        assert!(
            committed == *fresh,
            "generated/asac2011/{relative} is stale: refresh it with\n    cargo run --release -- generate --out generated/asac2011"
        );
    }
}

#[test]
fn the_committed_c_copy_is_up_to_date() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("asac2011-c");
    let sources = firmware().c_sources();
    assert!(sources.len() >= 2, "{sources:?}");
    for (relative, fresh) in &sources {
        let path = root.join(relative);
        let committed = std::fs::read_to_string(&path).unwrap_or_default();
        assert!(
            committed == *fresh,
            "generated/asac2011-c/{relative} is stale: refresh it with\n    cargo run --release -- generate --lang c --out generated/asac2011-c"
        );
    }
}

#[test]
fn the_same_spec_gives_byte_identical_code() {
    let first = regenerate();
    let second = regenerate();
    assert_eq!(first.0, second.0);
    assert_eq!(first.1, second.1);
}
