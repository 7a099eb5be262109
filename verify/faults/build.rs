//! Writes the committed firmware (`generated/asac2011/src/lib.rs`) and mutants of it into
//! OUT_DIR, one file each, for `src/lib.rs` to include as modules, and the SHA-256 of the
//! spec it was generated from (from its header). Every mutation names the
//! text it changes and must find it exactly once, so a change of the generated code breaks
//! this build loudly instead of making a test vacuous.

use std::path::PathBuf;

fn main() {
    let manifest = PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").expect("cargo sets it"));
    let source_path = manifest.join("../../generated/asac2011/src/lib.rs");
    println!("cargo:rerun-if-changed={}", source_path.display());
    let source = std::fs::read_to_string(&source_path)
        .unwrap_or_else(|e| panic!("{}: {e}", source_path.display()));
    // The header names the spec the firmware was generated from; the mutants claim the same.
    let spec_sha256 = source
        .lines()
        .find_map(|line| line.strip_prefix("//! - spec SHA-256: `"))
        .and_then(|rest| rest.strip_suffix('`'))
        .filter(|hash| hash.len() == 64 && hash.chars().all(|c| c.is_ascii_hexdigit()))
        .unwrap_or_else(|| panic!("{} names no spec SHA-256", source_path.display()));
    // A crate root becomes a module: drop its inner doc and attributes.
    let body: String = source
        .lines()
        .filter(|line| !line.starts_with("//!") && !line.starts_with("#!["))
        .map(|line| format!("{line}\n"))
        .collect();
    let out = PathBuf::from(std::env::var("OUT_DIR").expect("cargo sets it"));
    let write = |name: &str, text: &str| {
        std::fs::write(out.join(format!("{name}.rs")), text).expect("OUT_DIR is writable");
    };
    std::fs::write(out.join("spec_sha256.txt"), spec_sha256).expect("OUT_DIR is writable");
    write("original", &body);
    write(
        "init_shift",
        &shift(
            &body,
            "self.kalman.theta = fx::shl_sat32(i32::from(initial.theta), ",
            -1,
        ),
    );
    write(
        "position_shift",
        &shift(&body, "fx::shr_round32(i32::from(out.torque), ", 1),
    );
    write(
        "rate_gain_sign",
        &negate_rate_gain(&body, "pub mod pole_placement {"),
    );
}

/// The one occurrence of `needle` in `text`, or a build failure.
fn find_once(text: &str, needle: &str) -> usize {
    let count = text.matches(needle).count();
    assert_eq!(
        count, 1,
        "mutation pattern {needle:?} found {count} times, expected once"
    );
    text.find(needle).expect("counted once")
}

/// Changes the shift amount `<needle><N>u32` by `delta`.
fn shift(text: &str, needle: &str, delta: i32) -> String {
    let start = find_once(text, needle) + needle.len();
    let digits: String = text[start..]
        .chars()
        .take_while(char::is_ascii_digit)
        .collect();
    assert!(
        text[start + digits.len()..].starts_with("u32"),
        "no `<N>u32` after {needle:?}"
    );
    let amount: i32 = digits.parse().expect("digits");
    let mutated = amount + delta;
    assert!(mutated >= 0, "the shift would become negative");
    format!(
        "{}{mutated}{}",
        &text[..start],
        &text[start + digits.len()..]
    )
}

/// Negates the constant the module starting at `module` multiplies `theta_dot` by.
fn negate_rate_gain(text: &str, module: &str) -> String {
    let begin = find_once(text, module);
    let end = text[begin + 1..]
        .find("\npub mod ")
        .map_or(text.len(), |i| begin + 1 + i);
    let scope = &text[begin..end];
    let identifier = |from: &str| -> String {
        from.chars()
            .take_while(|c| c.is_ascii_alphanumeric() || *c == '_')
            .collect()
    };
    // The gain after the rate (`mul16x32(theta_dot, K)`, `mul16(theta_dot, K)`) or before
    // it (`mul16(K, theta_dot)`, as a 16-bit gain is emitted).
    let after = ["fx::mul16x32(theta_dot, ", "fx::mul16(theta_dot, "]
        .iter()
        .find_map(|n| scope.find(n).map(|i| identifier(&scope[i + n.len()..])));
    let before = || {
        let end = scope.find(", theta_dot)")?;
        let start = scope[..end].rfind("fx::mul16(")? + "fx::mul16(".len();
        let name = identifier(&scope[start..end]);
        (name.len() == end - start).then_some(name)
    };
    let name = after
        .or_else(before)
        .expect("the module multiplies theta_dot by a gain");
    let declaration = ["i32", "i16"]
        .iter()
        .map(|ty| format!("pub const {name}: {ty} = "))
        .find(|d| scope.matches(d.as_str()).count() == 1)
        .unwrap_or_else(|| panic!("one declaration of {name}"));
    let value_start = begin + scope.find(&declaration).expect("found") + declaration.len();
    let value_end = value_start + text[value_start..].find(';').expect("a `;`");
    let value: i64 = text[value_start..value_end]
        .trim()
        .parse()
        .expect("an integer");
    assert!(value != 0, "negating a zero gain changes nothing");
    format!("{}{}{}", &text[..value_start], -value, &text[value_end..])
}
