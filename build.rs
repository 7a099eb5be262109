//! Build script of the CLI: the fingerprint of every source that determines what a cached
//! `twsbr verify` runner contains (`TWSBR_SOURCE_FINGERPRINT`, see `src/cache.rs`).
//!
//! A runner is the firmware codegen emits for a spec, linked with `verify`'s suite, built
//! with the workspace's dependency versions and release profile. So the fingerprint hashes
//! the sources of `model-spec`, `design` (and `lapack-abi`), `codegen` (with its runtime)
//! and `verify`, the CLI's own sources (which write the runner), the workspace manifest
//! (profiles) and `Cargo.lock`. Any change to them changes every cache key, so a stale
//! runner is never reused; the spec itself is hashed separately at run time.

use std::path::{Path, PathBuf};

use sha2::{Digest, Sha256};

/// The inputs, relative to the workspace root: files, or directories hashed whole.
const INPUTS: &[&str] = &[
    "Cargo.toml",
    "Cargo.lock",
    "build.rs",
    "src",
    "model-spec/Cargo.toml",
    "model-spec/src",
    "design/Cargo.toml",
    "design/src",
    "design/lapack-abi/Cargo.toml",
    "design/lapack-abi/src",
    "codegen/Cargo.toml",
    "codegen/src",
    "codegen/runtime",
    "verify/Cargo.toml",
    "verify/src",
];

/// Every file below `path` (or `path` itself), sorted.
fn files(path: &Path) -> Vec<PathBuf> {
    if path.is_file() {
        return vec![path.to_path_buf()];
    }
    let mut out = Vec::new();
    if let Ok(entries) = std::fs::read_dir(path) {
        for entry in entries.flatten() {
            out.extend(files(&entry.path()));
        }
    }
    out.sort();
    out
}

fn main() {
    let root = PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").unwrap_or_default());
    let mut hasher = Sha256::new();
    for input in INPUTS {
        println!("cargo:rerun-if-changed={input}");
        for file in files(&root.join(input)) {
            let relative = file.strip_prefix(&root).unwrap_or(&file);
            let contents = std::fs::read(&file).unwrap_or_default();
            hasher.update(relative.to_string_lossy().as_bytes());
            hasher.update([0]);
            hasher.update((contents.len() as u64).to_le_bytes());
            hasher.update(&contents);
        }
    }
    let fingerprint: String = hasher
        .finalize()
        .iter()
        .map(|byte| format!("{byte:02x}"))
        .collect();
    println!("cargo:rustc-env=TWSBR_SOURCE_FINGERPRINT={fingerprint}");
}
