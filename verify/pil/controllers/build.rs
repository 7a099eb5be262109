//! Brings the committed generated firmware (`generated/asac2011/src/lib.rs`) into this
//! crate as a module, so that every PIL build tests the current committed copy.
//!
//! The file is a crate root; `include!` takes items only, so its inner attributes and
//! inner docs (`#![no_std]`, `//!`) are dropped on the way into `OUT_DIR/asac2011.rs`.
//!
//! For the perturbation check, `PIL_PERTURB=module::CONSTANT` changes that integer
//! constant in the copy under `OUT_DIR` (never in the committed file) by one unit of its
//! upper 16 bits: +1 for a 16-bit constant, +2^16 for a 32-bit one (whose low bits are
//! often below the outputs' resolution). The crate exports the name in `PERTURBED` so
//! that a perturbed build cannot pass as a clean one.
use std::{env, fs, path::PathBuf};

fn main() {
    let manifest = PathBuf::from(env::var("CARGO_MANIFEST_DIR").unwrap());
    let out = PathBuf::from(env::var("OUT_DIR").unwrap());
    let source = manifest.join("../../../generated/asac2011/src/lib.rs");
    println!("cargo:rerun-if-changed={}", source.display());
    println!("cargo:rerun-if-env-changed=PIL_PERTURB");
    let text = fs::read_to_string(&source).unwrap_or_else(|e| {
        panic!(
            "cannot read the generated firmware {}: {e}",
            source.display()
        )
    });
    let mut items: String = text
        .lines()
        .filter(|l| !(l.starts_with("//!") || l.starts_with("#![")))
        .flat_map(|l| [l, "\n"])
        .collect();
    let perturbed = match env::var("PIL_PERTURB") {
        Ok(target) if !target.is_empty() => {
            items = perturb(&items, &target);
            format!("Some({target:?})")
        }
        _ => "None".to_string(),
    };
    items.push_str(&format!(
        "\n/// The constant this build changed (`PIL_PERTURB`), or `None` for the committed code.\npub const PERTURBED: Option<&str> = {perturbed};\n"
    ));
    fs::write(out.join("asac2011.rs"), items).unwrap();
}

/// Changes the integer constant `module::NAME` (the first `pub const NAME: T = V;` after
/// `pub mod module {`) by one unit of its upper 16 bits.
fn perturb(items: &str, target: &str) -> String {
    let (module, name) = target
        .split_once("::")
        .unwrap_or_else(|| panic!("PIL_PERTURB={target:?}: expected module::CONSTANT"));
    let start = items
        .find(&format!("pub mod {module} {{"))
        .unwrap_or_else(|| panic!("PIL_PERTURB: no module {module}"));
    let key = format!("pub const {name}: ");
    let at = start
        + items[start..]
            .find(&key)
            .unwrap_or_else(|| panic!("PIL_PERTURB: no constant {name} in {module}"));
    let eq = at + items[at..].find(" = ").unwrap() + 3;
    let ty = items[at + key.len()..eq - 3].trim();
    let step: i64 = match ty {
        "i16" | "u16" => 1,
        "i32" | "u32" => 1 << 16,
        _ => panic!("PIL_PERTURB: {target} has type {ty}, not a 16- or 32-bit integer"),
    };
    let end = eq + items[eq..].find(';').unwrap();
    let value: i64 = items[eq..end].trim().parse().unwrap_or_else(|_| {
        panic!(
            "PIL_PERTURB: {target} = {} is not an integer",
            &items[eq..end]
        )
    });
    format!("{}{}{}", &items[..eq], value + step, &items[end..])
}
