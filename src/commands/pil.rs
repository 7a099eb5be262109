//! `twsbr pil`: processor-in-the-loop on a 16-bit ISA (MSP430, in mspdebug's simulator)
//! for the committed generated firmware, with the HCS12X cost estimate beside it.
//!
//! The firmware under test is the committed copy of the bundled spec's firmware
//! (`generated/asac2011`): a spec whose SHA-256 differs is refused (exit 2) with the command
//! that regenerates the copy. The command installs or checks its tools
//! (`verify/pil/install-tools.sh`), runs the PIL workspace's host tests and its runner
//! (`verify/pil/runner`, a separate cargo workspace), and adds the static HCS12X estimate from codegen's operation counts
//! ([`codegen::cost`]). Exit 0 iff every output is bit-exact, the perturbed build is caught
//! and every target holds; 1 otherwise.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

use codegen::cost;
use codegen::fixed::CompiledModule;
use serde_json::{Value, json};

use super::{Outcome, load_spec, print_json};

/// The HCS12X target: the full `Balancer` step (filter, backstepping, position, yaw,
/// split) under this fraction of the CPU at the spec's sample time.
const MAX_HCS12X_LOAD: f64 = 0.05;
/// The `Balancer` configuration the HCS12X target is about.
const LOAD_TARGET_CONTROLLER: &str = "balancer_backstepping";

/// The repository root (this crate's directory).
fn repo_root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The spec SHA-256 the committed generated copy was made from (its crate description).
fn committed_spec_sha256(root: &Path) -> Result<String, String> {
    let manifest = root.join("generated/asac2011/Cargo.toml");
    let text = std::fs::read_to_string(&manifest)
        .map_err(|e| format!("cannot read {}: {e}", manifest.display()))?;
    manifest_spec_sha256(&text)
        .ok_or_else(|| format!("{} names no spec SHA-256", manifest.display()))
}

/// The 64 hex digits after `spec SHA-256 ` in a generated crate's manifest.
fn manifest_spec_sha256(manifest: &str) -> Option<String> {
    manifest
        .split("spec SHA-256 ")
        .nth(1)
        .map(|rest| rest.chars().take_while(char::is_ascii_hexdigit).collect())
        .filter(|hash: &String| hash.len() == 64)
}

/// A command with the environment of an outer cargo or rustup removed, so that the PIL
/// workspace picks its own toolchains.
fn clean_command(program: &str, dir: &Path) -> Command {
    let mut cmd = Command::new(program);
    cmd.current_dir(dir);
    for v in [
        "RUSTUP_TOOLCHAIN",
        "RUSTC",
        "RUSTFLAGS",
        "CARGO_ENCODED_RUSTFLAGS",
        "CARGO_TARGET_DIR",
        "CARGO_BUILD_TARGET",
    ] {
        cmd.env_remove(v);
    }
    cmd
}

/// The pitch law of a PIL `Balancer` controller (`balancer_<law>`; the replay runs
/// backstepping), or `None` for a module.
fn balancer_law(name: &str) -> Option<&str> {
    match name {
        "balancer_replay" => Some("backstepping"),
        _ => name.strip_prefix("balancer_"),
    }
}

/// The compiled module named `name`.
fn module<'a>(modules: &'a [CompiledModule], name: &str) -> Option<&'a CompiledModule> {
    modules.iter().find(|m| m.program().name == name)
}

/// The HCS12X cycle estimate of a PIL controller (a generated module, or a `Balancer`
/// configuration), or `None` for others.
fn hcs12x_estimate(name: &str, modules: &[CompiledModule]) -> Option<u64> {
    match balancer_law(name) {
        Some(law) => cost::balancer_counts(modules, law).map(|ops| cost::hcs12x_cycles(&ops)),
        None => module(modules, name).map(|m| cost::hcs12x_cycles(&m.op_counts())),
    }
}

/// Read-only data of a PIL controller's modules (tables and constants, codegen's
/// `rom_bytes`): the linked ELF has no per-module rodata symbols.
fn rodata_bytes(name: &str, modules: &[CompiledModule]) -> Option<usize> {
    match balancer_law(name) {
        Some(law) => cost::balancer_modules(law)
            .iter()
            .map(|n| module(modules, n).map(CompiledModule::rom_bytes))
            .sum(),
        None => module(modules, name).map(CompiledModule::rom_bytes),
    }
}

/// A controller's entry of one variant in the runner's JSON.
fn entry<'a>(runner: &'a Value, variant: &str, name: &str) -> Option<&'a Value> {
    runner["variants"]
        .as_array()?
        .iter()
        .find(|v| v["variant"] == variant)?["controllers"]
        .as_array()?
        .iter()
        .find(|c| c["name"] == name)
}

/// Runs `twsbr pil [SPEC] [--json]`.
pub fn run(path: Option<&Path>, as_json: bool) -> Outcome {
    let spec = match load_spec(path) {
        Ok(spec) => spec,
        Err(outcome) => return outcome,
    };
    let root = repo_root();
    let sha = codegen::generate::sha256_hex(&spec.source.text);
    match committed_spec_sha256(&root) {
        Ok(committed) if committed == sha => {}
        Ok(committed) => {
            eprintln!(
                "error: the PIL tests the committed firmware generated/asac2011, generated from the spec with \
                 SHA-256 {committed}; {} has SHA-256 {sha}.\n\
                 Regenerate the committed copy from it with\n    twsbr generate {} --out generated/asac2011\n\
                 (then commit it), or run `twsbr pil` on the spec the copy was made from.",
                spec.source.path, spec.source.path
            );
            return Outcome::InvalidInput;
        }
        Err(error) => {
            eprintln!("error: {error}");
            return Outcome::Failed;
        }
    }

    let pil = root.join("verify/pil");
    eprintln!("twsbr pil: checking the tools (verify/pil/install-tools.sh) ...");
    match clean_command("bash", &pil).arg("install-tools.sh").status() {
        Ok(status) if status.success() => {}
        Ok(_) | Err(_) => {
            eprintln!(
                "error: the PIL tools cannot be had (see the message above): it needs rustup with a nightly \
                 toolchain and its rust-src and llvm-tools components, and mspdebug (apt-get install mspdebug)."
            );
            return Outcome::Failed;
        }
    }

    // The design and the compiled modules, for the operation counts.
    let generated = match codegen::generate::generate(&spec) {
        Ok(generated) => generated,
        Err(error) => {
            eprintln!("error: {error}");
            return Outcome::Failed;
        }
    };

    // The PIL workspace's host tests: vectors, parsers, the plant, the baselines against
    // the generated laws (its workspace is not part of `cargo test --workspace`).
    eprintln!("twsbr pil: testing the PIL harness's host parts (cargo test in verify/pil) ...");
    // Its output goes to stderr: stdout is the report (or the JSON).
    match clean_command("cargo", &pil)
        .args(["test", "-q"])
        .stdout(Stdio::from(std::io::stderr()))
        .status()
    {
        Ok(status) if status.success() => {}
        _ => {
            eprintln!("error: the PIL harness's host tests failed (see above)");
            return Outcome::Failed;
        }
    }

    let report_path = pil.join("target/pil/report.json");
    // A report left by an earlier run must not pass for this one's.
    let _ = std::fs::remove_file(&report_path);
    eprintln!("twsbr pil: running the PIL runner (verify/pil) ...");
    let output = clean_command("cargo", &pil)
        .args(["run", "-q", "-p", "pil-runner", "--", "--json"])
        .arg(&report_path)
        .stderr(Stdio::inherit())
        .output();
    let output = match output {
        Ok(output) => output,
        Err(error) => {
            eprintln!("error: cannot run cargo for the PIL runner: {error}");
            return Outcome::Failed;
        }
    };
    let runner_ok = output.status.success();
    let runner: Value = match std::fs::read_to_string(&report_path)
        .ok()
        .and_then(|text| serde_json::from_str(&text).ok())
    {
        Some(value) if runner_ok || output.status.code() == Some(1) => value,
        _ => {
            eprintln!("error: the PIL runner did not produce a report (see its messages above)");
            return Outcome::Failed;
        }
    };

    let target = &spec.target;
    let mut controllers = Vec::new();
    let mut baselines = Vec::new();
    let soft = runner["variants"][0]["controllers"]
        .as_array()
        .cloned()
        .unwrap_or_default();
    for c in &soft {
        let name = c["name"].as_str().unwrap_or_default();
        let role = c["role"].as_str().unwrap_or_default();
        if role == "harness" {
            continue;
        }
        let hw = entry(&runner, "hwmult", name);
        let exact = c["bit_exact"].as_bool() == Some(true)
            && hw.is_none_or(|h| h["bit_exact"].as_bool() == Some(true));
        let f32_cycles = entry(&runner, "soft", &format!("{name}_f32"))
            .map(|b| b["cycles_per_step"].clone())
            .unwrap_or(Value::Null);
        let estimate = hcs12x_estimate(name, &generated.modules);
        let ram = c["state_bytes"].as_u64().unwrap_or(0) + c["stack_bytes"].as_u64().unwrap_or(0);
        let row = json!({
            "name": name,
            "vectors": c["vectors"],
            "bit_exact": exact,
            "cycles_per_step": c["cycles_per_step"],
            "cycles_per_step_hwmult": hw.map_or(Value::Null, |h| h["cycles_per_step"].clone()),
            "soft_float_cycles_per_step": f32_cycles,
            "text_bytes": c["text_bytes"],
            "rodata_bytes": rodata_bytes(name, &generated.modules),
            "ram_bytes": ram,
            "state_bytes": c["state_bytes"],
            "stack_bytes": c["stack_bytes"],
            "hcs12x_cycles_estimate": estimate,
            "hcs12x_cpu_load": estimate.map(|e| cost::cpu_load(e, target.sample_time, target.bus_clock_hz)),
        });
        if role == "generated" {
            controllers.push(row);
        } else {
            baselines.push(row);
        }
    }
    let load = hcs12x_estimate(LOAD_TARGET_CONTROLLER, &generated.modules)
        .map(|e| cost::cpu_load(e, target.sample_time, target.bus_clock_hz));
    let load_holds = load.is_some_and(|l| l < MAX_HCS12X_LOAD);
    let passed = runner_ok && load_holds;

    if as_json {
        let outcome = print_json(&json!({
            "spec": spec.source.path,
            "spec_sha256": sha,
            "passed": passed,
            "controllers": controllers,
            "baselines": baselines,
            "hcs12x": {
                "controller": LOAD_TARGET_CONTROLLER,
                "sample_time": target.sample_time,
                "bus_clock_hz": target.bus_clock_hz,
                "cpu_load": load,
                "target": MAX_HCS12X_LOAD,
                "holds": load_holds,
            },
            "runner": runner,
        }));
        if outcome != Outcome::Success {
            return outcome;
        }
    } else {
        print!("{}", String::from_utf8_lossy(&output.stdout));
        println!(
            "\n## HCS12X estimate (codegen::cost, CPU12 timings; {:.0} Hz, {:.0} MHz bus)\n",
            1.0 / target.sample_time,
            target.bus_clock_hz / 1e6
        );
        println!(
            "| controller | cycles/step (estimate) | CPU load | MSP430 soft | MSP430 hwmult | rodata B |"
        );
        println!("|---|---:|---:|---:|---:|---:|");
        for c in &controllers {
            let estimate = c["hcs12x_cycles_estimate"].as_u64();
            println!(
                "| {} | {} | {} | {} | {} | {} |",
                c["name"].as_str().unwrap_or_default(),
                estimate.map_or("-".into(), |e| e.to_string()),
                c["hcs12x_cpu_load"]
                    .as_f64()
                    .map_or("-".into(), |l| format!("{:.2} %", 100.0 * l)),
                c["cycles_per_step"],
                c["cycles_per_step_hwmult"],
                c["rodata_bytes"]
            );
        }
        println!(
            "\nHCS12X target: {LOAD_TARGET_CONTROLLER} under {:.0} % CPU: {} ({}).",
            100.0 * MAX_HCS12X_LOAD,
            if load_holds { "holds" } else { "FAILS" },
            load.map_or("no estimate".into(), |l| format!("{:.2} %", 100.0 * l))
        );
        println!(
            "twsbr pil: {}",
            if passed {
                "every output bit-exact, perturbation caught, every target holds"
            } else {
                "FAILED (see above)"
            }
        );
    }
    if passed {
        Outcome::Success
    } else {
        Outcome::Failed
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_spec_hash_is_read_from_the_generated_manifest() {
        let hash = "368dc127a5747eb596284dd7dc88ca4de44abcfb206b09b49fe08919019228ef";
        let manifest = format!(
            "[package]\nname = \"asac2011_firmware\"\ndescription = \"Controller firmware for asac2011, generated by twsbr (spec SHA-256 {hash})\"\n"
        );
        assert_eq!(manifest_spec_sha256(&manifest).as_deref(), Some(hash));
        assert_eq!(
            manifest_spec_sha256("description = \"spec SHA-256 12ab\""),
            None
        );
        assert_eq!(manifest_spec_sha256("[package]"), None);
    }
}
