//! Generates the test vectors (from PIL_SEED / PIL_VECTORS) into OUT_DIR/vectors.rs and
//! passes the linker script to the linker.
use std::{env, fs, path::PathBuf};

fn main() {
    let out = PathBuf::from(env::var("OUT_DIR").unwrap());
    let manifest = PathBuf::from(env::var("CARGO_MANIFEST_DIR").unwrap());
    println!("cargo:rerun-if-env-changed=PIL_SEED");
    println!("cargo:rerun-if-env-changed=PIL_VECTORS");
    println!("cargo:rerun-if-changed=link.x");
    let seed = match env::var("PIL_SEED") {
        Ok(s) => parse_u64(&s).unwrap_or_else(|| panic!("PIL_SEED={s:?} is not a number")),
        Err(_) => pil_vectors::DEFAULT_SEED,
    };
    let count = match env::var("PIL_VECTORS") {
        Ok(s) => s
            .parse()
            .unwrap_or_else(|_| panic!("PIL_VECTORS={s:?} is not a number")),
        Err(_) => pil_vectors::DEFAULT_COUNT,
    };
    assert!(
        (1..=4095).contains(&count),
        "PIL_VECTORS must be in 1..=4095"
    );
    fs::write(
        out.join("vectors.rs"),
        pil_vectors::rust_source(seed, count),
    )
    .unwrap();

    if env::var("CARGO_CFG_TARGET_ARCH").as_deref() == Ok("msp430") {
        println!("cargo:rustc-link-search={}", manifest.display());
        println!("cargo:rustc-link-arg-bins=-Tlink.x");
        // rustc does not pass --gc-sections for this target. Without it every function
        // of compiler_builtins' objects stays in (>100 KiB), and lld reports undefined
        // helpers referenced only by dead code (it checks references of live sections).
        println!("cargo:rustc-link-arg-bins=--gc-sections");
        // Keep a linker map next to the ELF's build output, for size investigations.
        println!(
            "cargo:rustc-link-arg-bins=-Map={}",
            out.join("pil-firmware.map").display()
        );
    }
}

fn parse_u64(s: &str) -> Option<u64> {
    let s = s.trim();
    match s.strip_prefix("0x").or_else(|| s.strip_prefix("0X")) {
        Some(h) => u64::from_str_radix(&h.replace('_', ""), 16).ok(),
        None => s.replace('_', "").parse().ok(),
    }
}
