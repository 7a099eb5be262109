//! Writes the run's parameters (PIL_IMAGE, PIL_SEED, PIL_VECTORS, PIL_SAMPLES) and the recorded
//! closed-loop sensor stream (the file PIL_REPLAY names, if any) into OUT_DIR/params.rs,
//! and passes the linker script to the linker.
use std::{env, fs, path::PathBuf};

fn main() {
    let out = PathBuf::from(env::var("OUT_DIR").unwrap());
    let manifest = PathBuf::from(env::var("CARGO_MANIFEST_DIR").unwrap());
    for v in [
        "PIL_IMAGE",
        "PIL_SEED",
        "PIL_VECTORS",
        "PIL_SAMPLES",
        "PIL_REPLAY",
    ] {
        println!("cargo:rerun-if-env-changed={v}");
    }
    println!("cargo:rerun-if-changed=link.x");
    let number = |name: &str, default: u64| -> u64 {
        match env::var(name) {
            Ok(s) => parse_u64(&s).unwrap_or_else(|| panic!("{name}={s:?} is not a number")),
            Err(_) => default,
        }
    };
    let seed = number("PIL_SEED", pil_vectors::DEFAULT_SEED.into());
    let count = number("PIL_VECTORS", pil_vectors::DEFAULT_COUNT as u64);
    let samples = number("PIL_SAMPLES", 64);
    let image = number("PIL_IMAGE", 1);
    assert!(seed <= u32::MAX as u64, "PIL_SEED must fit in 32 bits");
    assert!(
        (1..=65535).contains(&count),
        "PIL_VECTORS must be in 1..=65535"
    );
    assert!(
        (1..=count).contains(&samples),
        "PIL_SAMPLES must be in 1..=PIL_VECTORS"
    );
    // The replay file holds one sample per line: five decimal u16 words (the Balancer's
    // sensor readings), written by the runner.
    let replay = match env::var("PIL_REPLAY") {
        Ok(path) if !path.is_empty() => {
            println!("cargo:rerun-if-changed={path}");
            fs::read_to_string(&path).unwrap_or_else(|e| panic!("PIL_REPLAY={path}: {e}"))
        }
        _ => String::new(),
    };
    let rows: Vec<String> = replay
        .lines()
        .filter(|l| !l.trim().is_empty())
        .map(|l| {
            format!(
                "    [{}],",
                l.split_whitespace().collect::<Vec<_>>().join(", ")
            )
        })
        .collect();
    assert!(rows.len() <= 65535, "PIL_REPLAY: at most 65535 samples");
    let src = format!(
        "/// The image (pil_controllers::image) this build runs.\npub const IMAGE: u8 = {image};\n\
         /// Vector seed.\npub const SEED: u32 = {seed:#x};\n\
         /// Vectors per controller.\npub const COUNT: u16 = {count};\n\
         /// Steps per controller whose cycles and stack are measured.\npub const SAMPLES: u16 = {samples};\n\
         /// The recorded closed-loop sensor stream (in .rodata).\n\
         pub static REPLAY: [[u16; 5]; {}] = [\n{}\n];\n",
        rows.len(),
        rows.join("\n")
    );
    fs::write(out.join("params.rs"), src).unwrap();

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
