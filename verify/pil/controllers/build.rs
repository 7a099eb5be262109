//! Brings the firmware under test into this crate as the module `firmware`: the crate
//! `twsbr pil` generated from the spec it was given (its cached firmware crate under
//! `target/twsbr/<key>/firmware`, whose directory it passes in `PIL_FIRMWARE`), and the f32
//! rendering of the same programs beside it (`baseline_f32.rs`, the f32 baselines).
//!
//! The crate's `src/lib.rs` is a crate root; `include!` takes items only, so its inner
//! attributes and inner docs (`#![no_std]`, `//!`) are dropped on the way into
//! `OUT_DIR/firmware.rs`. The spec SHA-256 of its manifest's description is exported as
//! `SPEC_SHA256`, so that the runner's report says which spec the code was generated from.
//!
//! From the same text it derives what the harness runs (`OUT_DIR/adapters.rs`): an
//! adapter per module (every top-level `pub mod` but `fx` and `balancer`), its input words
//! the fields of the module's `Inputs` with the ranges its `*_MIN`/`*_MAX` constants
//! declare, its output words the fields of `Outputs`; a `Balancer` adapter per variant of
//! `PitchLaw`; the replay's law (backstepping when the firmware has it, else the first
//! law); the default perturbation target ([`perturbation_target`]); and the
//! `pil_controllers!` list. Each module `m` present sets `cfg(firmware_has_m)`, which the
//! baselines of `m` require.
//!
//! With `PIL_C` (the directory `twsbr pil --lang c` writes the firmware's C and the C
//! adapters `pil_c.c` into), it compiles both (clang `--target=msp430 -Os` for the
//! firmware, the host's `cc -O2` for the runner), links them in as `libpil_c.a`, sets
//! `cfg(pil_c)` and writes the C twins of the adapters (`OUT_DIR/adapters_c.rs`, see
//! `src/generated_c.rs`) and adds them to the list.
//!
//! For the perturbation check, `PIL_PERTURB=module::CONSTANT` changes that integer
//! constant in the copy under `OUT_DIR` (never in the committed file) by 1/64 of its
//! magnitude, toward zero, and by at least one unit of its upper 16 bits (1 for a 16-bit
//! constant, 2^16 for a 32-bit one). A fixed step is not enough: a gain held with 31
//! fractional bits moves by 2^-15 under a 2^16 step, below one output LSB (a 7.5 kg copy
//! of the bundled robot showed 0 of 1000 outputs changed). The crate exports the name in
//! `PERTURBED` so that a perturbed build cannot pass as a clean one.
use std::{env, fs, path::PathBuf};

fn main() {
    let manifest = PathBuf::from(env::var("CARGO_MANIFEST_DIR").unwrap());
    let out = PathBuf::from(env::var("OUT_DIR").unwrap());
    let _ = &manifest;
    let crate_dir = match env::var_os("PIL_FIRMWARE") {
        Some(dir) if !dir.is_empty() => PathBuf::from(dir),
        _ => panic!(
            "PIL_FIRMWARE is not set: it names the firmware crate under test, a directory of twsbr's cache \
             (target/twsbr/<key>/firmware, with baseline_f32.rs). `twsbr pil [SPEC]` sets it; \
             verify/pil/pil.sh runs that."
        ),
    };
    let baselines = crate_dir.join("baseline_f32.rs");
    println!("cargo:rerun-if-changed={}", baselines.display());
    let baseline_text = fs::read_to_string(&baselines).unwrap_or_else(|e| {
        panic!(
            "cannot read the f32 baselines {} (twsbr's cache writes them beside the firmware): {e}",
            baselines.display()
        )
    });
    fs::write(out.join("baseline_f32.rs"), baseline_text).unwrap();
    let source = crate_dir.join("src/lib.rs");
    let crate_manifest = crate_dir.join("Cargo.toml");
    println!("cargo:rerun-if-env-changed=PIL_FIRMWARE");
    println!("cargo:rerun-if-changed={}", source.display());
    println!("cargo:rerun-if-changed={}", crate_manifest.display());
    println!("cargo:rerun-if-env-changed=PIL_PERTURB");
    let sha256 = fs::read_to_string(&crate_manifest)
        .ok()
        .and_then(|text| spec_sha256(&text))
        .unwrap_or_else(|| {
            panic!(
                "the firmware crate's manifest {} names no spec SHA-256",
                crate_manifest.display()
            )
        });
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
    items.push_str(&format!(
        "\n/// The SHA-256 of the spec this firmware was generated from (its manifest's description).\npub const SPEC_SHA256: &str = {sha256:?};\n"
    ));
    let derived = derive(&text);
    items.push_str(&format!(
        "\n/// The constant the perturbation check changes by default: {}.\npub const PERTURBATION_TARGET: &str = {:?};\n",
        PERTURBATION_RULE, derived.perturbation_target
    ));
    fs::write(out.join("firmware.rs"), items).unwrap();
    for module in BASELINE_MODULES {
        println!("cargo::rustc-check-cfg=cfg(firmware_has_{module})");
    }
    for module in &derived.modules {
        if BASELINE_MODULES.contains(&module.name.as_str()) {
            println!("cargo::rustc-cfg=firmware_has_{}", module.name);
        }
    }
    // A PID with position gains of its own (issue 12) runs its position PD inside; the
    // `fixed`-crate baseline then does too.
    println!("cargo::rustc-check-cfg=cfg(firmware_pid_owns_position)");
    if derived
        .modules
        .iter()
        .any(|m| m.name == "pid" && m.inputs.iter().any(|(name, _)| name == "x_error"))
    {
        println!("cargo::rustc-cfg=firmware_pid_owns_position");
    }
    println!("cargo::rustc-check-cfg=cfg(pil_c)");
    println!("cargo:rerun-if-env-changed=PIL_C");
    let with_c = match env::var_os("PIL_C") {
        Some(dir) if !dir.is_empty() => {
            build_c(&PathBuf::from(dir), &out);
            println!("cargo::rustc-cfg=pil_c");
            fs::write(out.join("adapters_c.rs"), c_adapters(&derived)).unwrap();
            true
        }
        _ => false,
    };
    fs::write(out.join("adapters.rs"), adapters(&derived, with_c)).unwrap();
}

/// Compiles the C in `dir` (`pil_c.c`, which includes the firmware's `.c`) for the target
/// being built and archives it as `OUT_DIR/libpil_c.a`, linked into this crate.
fn build_c(dir: &std::path::Path, out: &std::path::Path) {
    let msp430 = env::var("CARGO_CFG_TARGET_ARCH").as_deref() == Ok("msp430");
    // `pil_c.c` includes the firmware's `.c`: one translation unit (see codegen's c_pil.rs).
    let harness = dir.join("pil_c.c");
    assert!(
        harness.exists(),
        "PIL_C={}: no pil_c.c (twsbr pil --lang c writes it)",
        dir.display()
    );
    let listing = fs::read_dir(dir).unwrap_or_else(|e| panic!("PIL_C={}: {e}", dir.display()));
    for entry in listing.flatten() {
        println!("cargo:rerun-if-changed={}", entry.path().display());
    }
    let sources = [harness];
    // `-Os`, as the Rust firmware's `opt-level = "s"`: like for like, and at `-O2` the C
    // Balancer with a 4 ms spec's 1500-sample replay overflowed the 55 KiB image.
    let (compiler, flags): (&str, &[&str]) = if msp430 {
        (
            "clang",
            &[
                "--target=msp430",
                "-Os",
                "-ffreestanding",
                "-ffunction-sections",
                "-fdata-sections",
            ],
        )
    } else {
        ("cc", &["-O2", "-fPIC"])
    };
    let mut objects = Vec::new();
    for source in &sources {
        println!("cargo:rerun-if-changed={}", source.display());
        let object = out.join(format!(
            "pil_c_{}.o",
            source.file_stem().unwrap_or_default().to_string_lossy()
        ));
        let status = std::process::Command::new(compiler)
            .args(flags)
            .args(["-std=c99", "-I"])
            .arg(dir)
            .arg("-c")
            .arg(source)
            .arg("-o")
            .arg(&object)
            .status()
            .unwrap_or_else(|e| {
                panic!("cannot run {compiler} (scripts/install-c-tools.sh installs it): {e}")
            });
        assert!(status.success(), "{compiler} {} failed", source.display());
        objects.push(object);
    }
    // The archiver: the host's `ar`, or for the MSP430 the llvm-ar of the toolchain that
    // builds this crate (rustup's llvm-tools, which verify/pil/install-tools.sh installs).
    let archiver = if msp430 {
        let rustc = env::var("RUSTC").unwrap_or_else(|_| "rustc".into());
        let sysroot = std::process::Command::new(&rustc)
            .args(["--print", "sysroot"])
            .output()
            .ok()
            .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
            .unwrap_or_default();
        format!("{sysroot}/lib/rustlib/x86_64-unknown-linux-gnu/bin/llvm-ar")
    } else {
        "ar".to_string()
    };
    let library = out.join("libpil_c.a");
    let _ = fs::remove_file(&library);
    let status = std::process::Command::new(&archiver)
        .arg("crs")
        .arg(&library)
        .args(&objects)
        .status()
        .unwrap_or_else(|e| panic!("cannot run {archiver}: {e}"));
    assert!(status.success(), "{archiver} failed");
    println!("cargo:rustc-link-search=native={}", out.display());
    println!("cargo:rustc-link-lib=static=pil_c");
}

/// The C twins of the adapters (`src/generated_c.rs`'s macros), as Rust source.
fn c_adapters(d: &Derived) -> String {
    let mut s = String::new();
    for m in &d.modules {
        s.push_str(&format!(
            "c_module_adapter! {{\n    /// The firmware's module `{name}`, its C build.\n    {camel}C = crate::generated::{camel}, \"{name}_c\", pil_c_{name}\n}}\n\n",
            name = m.name,
            camel = camel(&m.name),
        ));
    }
    for law in &d.laws {
        s.push_str(&format!(
            "c_balancer_adapter! {{\n    /// The whole `Balancer` step with `PitchLaw::{law}`, its C build.\n    Balancer{law}C = crate::generated::Balancer{law}, \"balancer_{snake}_c\", crate::firmware::balancer::PitchLaw::{law}, true, Source::Random\n}}\n\n",
            snake = snake(law)
        ));
    }
    s.push_str("c_balancer_adapter! {\n    /// The `Balancer` on the recorded closed-loop stream, its C build.\n    BalancerReplayC = crate::generated::BalancerReplay, \"balancer_replay_c\", crate::generated::REPLAY_LAW, false, Source::Replay\n}\n");
    s
}

/// The modules some baseline stands beside (each baseline requires its module).
const BASELINE_MODULES: [&str; 5] = [
    "pole_placement",
    "pid",
    "backstepping",
    "sliding_mode",
    "kalman",
];

/// How the default perturbation target is chosen.
const PERTURBATION_RULE: &str = "the 32-bit constant of `pole_placement` that holds `K_THETA_DOT` (else its first 32-bit constant, else the first 32-bit constant of any module)";

/// A module of the firmware as the harness sees it.
struct Module {
    name: String,
    /// `Inputs` fields and their types, in struct order.
    inputs: Vec<(String, String)>,
    /// `Outputs` fields, in struct order.
    outputs: Vec<String>,
}

/// What the harness takes from the firmware's text.
struct Derived {
    modules: Vec<Module>,
    /// The variants of `balancer::PitchLaw`, in order.
    laws: Vec<String>,
    perturbation_target: String,
}

/// The body of each top-level `pub mod NAME {` (up to the next `}` in column 0).
fn top_level_modules(text: &str) -> Vec<(String, &str)> {
    let mut modules = Vec::new();
    let mut rest = text;
    while let Some(at) = rest.find("\npub mod ") {
        let after = &rest[at + "\npub mod ".len()..];
        let Some(brace) = after.find(" {\n") else {
            break;
        };
        let name = after[..brace].to_string();
        let body_start = brace + 3;
        let end = after[body_start..]
            .find("\n}")
            .map_or(after.len(), |e| body_start + e);
        modules.push((name, &after[body_start..end]));
        rest = &after[end..];
    }
    modules
}

/// The `pub NAME: TYPE,` fields of `pub struct NAME {` in a module body.
fn struct_fields(body: &str, name: &str) -> Vec<(String, String)> {
    let Some(at) = body.find(&format!("pub struct {name} {{")) else {
        return Vec::new();
    };
    let rest = &body[at..];
    let end = rest.find("\n    }").unwrap_or(rest.len());
    rest[..end]
        .lines()
        .filter_map(|line| {
            let field = line.trim().strip_prefix("pub ")?.strip_suffix(',')?;
            let (name, ty) = field.split_once(": ")?;
            Some((name.to_string(), ty.to_string()))
        })
        .collect()
}

/// The variants of `pub enum NAME {` in a module body.
fn enum_variants(body: &str, name: &str) -> Vec<String> {
    let Some(at) = body.find(&format!("pub enum {name} {{")) else {
        return Vec::new();
    };
    let rest = &body[at..];
    let end = rest.find("\n    }").unwrap_or(rest.len());
    rest[..end]
        .lines()
        .skip(1)
        .map(str::trim)
        .filter(|line| !line.starts_with("//") && !line.starts_with('#'))
        .filter_map(|line| line.strip_suffix(','))
        .map(str::to_string)
        .collect()
}

/// The `pub const NAME: i32` / `u32` constants of a module body, each with the doc line
/// just before it.
fn wide_constants(body: &str) -> Vec<(String, String)> {
    let lines: Vec<&str> = body.lines().collect();
    let mut found = Vec::new();
    for (k, line) in lines.iter().enumerate() {
        let Some(rest) = line.trim().strip_prefix("pub const ") else {
            continue;
        };
        let Some((name, rest)) = rest.split_once(": ") else {
            continue;
        };
        if !(rest.starts_with("i32 =") || rest.starts_with("u32 =")) || name.ends_with("_FRAC") {
            continue;
        }
        // The first line of the constant's doc (docs are three lines: text, blank, format).
        let doc = (0..k)
            .rev()
            .map(|j| lines[j].trim())
            .take_while(|l| l.starts_with("///"))
            .last()
            .unwrap_or("")
            .to_string();
        found.push((name.to_string(), doc));
    }
    found
}

/// Parses what the harness needs from the firmware's text.
fn derive(text: &str) -> Derived {
    let all = top_level_modules(text);
    let mut modules = Vec::new();
    let mut laws = Vec::new();
    for (name, body) in &all {
        match name.as_str() {
            "fx" => {}
            "balancer" => laws = enum_variants(body, "PitchLaw"),
            _ => modules.push(Module {
                name: name.clone(),
                inputs: struct_fields(body, "Inputs"),
                outputs: struct_fields(body, "Outputs")
                    .into_iter()
                    .map(|(n, _)| n)
                    .collect(),
            }),
        }
    }
    let in_module = |module: &str| {
        all.iter()
            .find(|(name, _)| name == module)
            .map(|(_, body)| wide_constants(body))
            .unwrap_or_default()
    };
    let pole_placement = in_module("pole_placement");
    let perturbation_target = pole_placement
        .iter()
        .find(|(_, doc)| doc.contains("from `K_THETA_DOT`"))
        .or(pole_placement.first())
        .map(|(name, _)| format!("pole_placement::{name}"))
        .or_else(|| {
            modules.iter().find_map(|m| {
                in_module(&m.name)
                    .first()
                    .map(|(name, _)| format!("{}::{name}", m.name))
            })
        })
        .unwrap_or_default();
    Derived {
        modules,
        laws,
        perturbation_target,
    }
}

/// `snake_case` to `CamelCase`.
fn camel(name: &str) -> String {
    name.split('_')
        .map(|part| {
            let mut chars = part.chars();
            chars
                .next()
                .map(|c| c.to_ascii_uppercase().to_string() + chars.as_str())
                .unwrap_or_default()
        })
        .collect()
}

/// `CamelCase` to `snake_case`.
fn snake(name: &str) -> String {
    let mut out = String::new();
    for (k, c) in name.chars().enumerate() {
        if c.is_ascii_uppercase() {
            if k > 0 {
                out.push('_');
            }
            out.push(c.to_ascii_lowercase());
        } else {
            out.push(c);
        }
    }
    out
}

/// The adapters, the replay law and the list (with the C twins when `with_c`), as Rust
/// source.
fn adapters(d: &Derived, with_c: bool) -> String {
    let mut s = String::new();
    let mut list = vec![
        "$crate::standin::Null".to_string(),
        "$crate::selftest::AbiSelfTest".into(),
    ];
    if d.modules.iter().any(|m| m.name == "pole_placement") {
        // The hand-written routine pole placement is compared with, with its gains.
        list.push("$crate::standin::FixedDot".into());
        list.push("$crate::standin::FixedDotWide".into());
    }
    for m in &d.modules {
        let inputs: Vec<String> = m
            .inputs
            .iter()
            .map(|(field, ty)| {
                let upper = field.to_ascii_uppercase();
                format!("{field}: {ty} = {upper}_MIN..={upper}_MAX")
            })
            .collect();
        s.push_str(&format!(
            "module_adapter! {{\n    /// The firmware's module `{name}`.\n    {camel} = {name},\n    inputs {{ {inputs} }},\n    outputs {{ {outputs} }}\n}}\n\n",
            name = m.name,
            camel = camel(&m.name),
            inputs = inputs.join(", "),
            outputs = m.outputs.join(", "),
        ));
        list.push(format!("$crate::generated::{}", camel(&m.name)));
    }
    for law in &d.laws {
        s.push_str(&format!(
            "balancer_adapter! {{\n    /// The whole `Balancer` step with `PitchLaw::{law}`.\n    Balancer{law}, \"balancer_{snake}\", {law}\n}}\n\n",
            snake = snake(law)
        ));
        list.push(format!("$crate::generated::Balancer{law}"));
    }
    let replay = d
        .laws
        .iter()
        .find(|law| *law == "Backstepping")
        .or(d.laws.first())
        .cloned()
        .unwrap_or_default();
    s.push_str(&format!(
        "/// The pitch law of the closed-loop replay (the runner records the stream with it): backstepping when the firmware has it, else its first law.\npub const REPLAY_LAW: PitchLaw = PitchLaw::{replay};\n\n"
    ));
    list.push("$crate::generated::BalancerReplay".into());
    if with_c {
        for m in &d.modules {
            list.push(format!("$crate::generated_c::{}C", camel(&m.name)));
        }
        for law in &d.laws {
            list.push(format!("$crate::generated_c::Balancer{law}C"));
        }
        list.push("$crate::generated_c::BalancerReplayC".into());
    }
    let baselines = [
        ("pole_placement", "PolePlacementF32"),
        ("pid", "PidF32"),
        ("backstepping", "BacksteppingF32"),
        ("sliding_mode", "SlidingModeF32"),
        ("kalman", "KalmanF32"),
        ("pole_placement", "PolePlacementFixedCrate"),
        ("pid", "PidFixedCrate"),
    ];
    for (module, baseline) in baselines {
        if d.modules.iter().any(|m| m.name == module) {
            list.push(format!("$crate::baseline::{baseline}"));
        }
    }
    s.push_str(&format!(
        "/// The controllers the harness runs, in order. Calls `$callback! {{ T1, T2, ... }}`;\n\
         /// the firmware and the runner both expand this, so they agree on order and slots.\n\
         /// Derived from the firmware by `build.rs`: the stand-ins, every module, the `Balancer`\n\
         /// per pitch law and on the recorded stream, the baselines of the modules present.\n\
         ///\n\
         /// The first entry, [`crate::standin::Null`], does no work: it measures the harness's own\n\
         /// per-step overhead (call, marks), which the runner subtracts. The second,\n\
         /// [`crate::selftest::AbiSelfTest`], exercises every integer EABI helper the firmware\n\
         /// defines, so the bit-exact check covers the helpers themselves.\n\
         #[macro_export]\nmacro_rules! pil_controllers {{\n    ($callback:ident) => {{\n        $callback! {{\n{}\n        }}\n    }};\n}}\n",
        list.iter()
            .map(|t| format!("            {t},"))
            .collect::<Vec<_>>()
            .join("\n")
    ));
    s
}

/// The 64 hex digits after `spec SHA-256 ` in a generated crate's manifest.
fn spec_sha256(manifest: &str) -> Option<String> {
    manifest
        .split("spec SHA-256 ")
        .nth(1)
        .map(|rest| rest.chars().take_while(char::is_ascii_hexdigit).collect())
        .filter(|hash: &String| hash.len() == 64)
}

/// Changes the integer constant `module::NAME` (the first `pub const NAME: T = V;` after
/// `pub mod module {`) by 1/64 of its magnitude toward zero, at least one unit of its
/// upper 16 bits (moving toward zero cannot overflow the constant's type).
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
    let unit: i64 = match ty {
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
    let step = unit.max(value.abs() >> 6);
    let perturbed = if value > 0 {
        value - step.min(value)
    } else if value < 0 {
        value + step.min(-value)
    } else {
        unit
    };
    format!("{}{}{}", &items[..eq], perturbed, &items[end..])
}
