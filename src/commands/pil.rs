//! `twsbr pil`: processor-in-the-loop on a 16-bit ISA (MSP430, in mspdebug's simulator)
//! for the firmware generated from any valid spec, with the HCS12X cost estimate beside it.
//!
//! The firmware under test is the spec's crate in the per-spec cache
//! ([`crate::cache::cached_firmware`], the one `twsbr verify` builds its runner on), passed
//! to the PIL workspace in `PIL_FIRMWARE`; the runner loads the spec itself (`--spec`) for
//! its host plant and sensors, and its report names the spec SHA-256 the firmware was
//! generated from, which must be this spec's. The command installs or checks its tools
//! (`verify/pil/install-tools.sh`), runs the PIL workspace's host tests and its runner
//! (`verify/pil/runner`, a separate cargo workspace), and adds the static HCS12X estimate from codegen's operation counts
//! ([`codegen::cost`]). Exit 0 iff every output is bit-exact, the perturbed build is caught
//! and every target holds; 1 otherwise.

use std::io::{BufRead, BufReader, IsTerminal, Read};
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

use indicatif::ProgressStyle;

use codegen::cost;
use codegen::fixed::CompiledModule;
use model_spec::spec::CostModel;
use serde_json::{Value, json};

use super::{Outcome, load_spec, print_json};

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

/// The load target: the costliest full `Balancer` step (filter, pitch law, position,
/// yaw, split) over the declared pitch laws, as a fraction of the declared part's CPU at
/// the spec's sample time, against `target.cpu_load_budget`.
enum CpuLoad {
    /// twsbr has no cost model for the declared part: nothing to check, and said so.
    NotEstimated,
    /// The part has a model but the report has no `balancer_<law>` row: the target
    /// cannot be checked, and fails.
    NoBalancerRow,
    /// The costliest law's step.
    Costed {
        model: CostModel,
        /// Its `balancer_<law>` row.
        controller: String,
        /// Its fraction of the CPU.
        load: f64,
    },
}

impl CpuLoad {
    /// The one verdict: an unestimated part passes, a costed one iff its costliest law
    /// fits `budget`.
    fn holds(&self, budget: f64) -> bool {
        match self {
            CpuLoad::NotEstimated => true,
            CpuLoad::NoBalancerRow => false,
            CpuLoad::Costed { load, .. } => *load <= budget,
        }
    }

    /// The costed row's name, for the JSON report.
    fn controller(&self) -> Option<&str> {
        match self {
            CpuLoad::Costed { controller, .. } => Some(controller),
            _ => None,
        }
    }

    /// The costed load, for the JSON report.
    fn load(&self) -> Option<f64> {
        match self {
            CpuLoad::Costed { load, .. } => Some(*load),
            _ => None,
        }
    }

    /// The report's sentence on the target.
    fn sentence(&self, target: &model_spec::spec::Target) -> String {
        let verdict = if self.holds(target.cpu_load_budget) {
            "holds"
        } else {
            "FAILS"
        };
        match self {
            CpuLoad::NotEstimated => format!(
                "CPU load: not estimated, twsbr has no cost model for the part `{}` (MC9S12… and MSP430… have one).",
                target.mcu
            ),
            CpuLoad::NoBalancerRow => format!(
                "CPU load target ({}): {verdict}, the report has no balancer_<law> row to cost.",
                target.mcu
            ),
            CpuLoad::Costed {
                model,
                controller,
                load,
            } => format!(
                "CPU load target ({}, {}): {controller} under {:.1} % at {:.0} Hz on a {:.0} MHz bus (target.cpu_load_budget): {verdict} ({:.2} %).",
                target.mcu,
                match model {
                    CostModel::Hcs12x => "codegen::cost's CPU12 estimate",
                    CostModel::Msp430 => "the simulator's cycles, no hardware multiplier",
                },
                100.0 * target.cpu_load_budget,
                1.0 / target.sample_time,
                target.bus_clock_hz / 1e6,
                100.0 * load
            ),
        }
    }
}

/// The load target over the report's rows: for an HCS12X the static estimate, for an
/// MSP430 the measured cycles without the hardware multiplier (the slower variant).
fn cpu_load(target: &model_spec::spec::Target, controllers: &[Value]) -> CpuLoad {
    let Some(model) = target.cost_model() else {
        return CpuLoad::NotEstimated;
    };
    let cycles = |c: &Value| match model {
        CostModel::Hcs12x => c["hcs12x_cycles_estimate"].as_u64(),
        CostModel::Msp430 => c["cycles_per_step"].as_f64().map(|x| x.ceil() as u64),
    };
    let worst = controllers
        .iter()
        .filter(|c| {
            let name = c["name"].as_str().unwrap_or_default();
            name.starts_with("balancer_") && name != "balancer_replay"
        })
        .filter_map(|c| Some((c["name"].as_str()?.to_string(), cycles(c)?)))
        .max_by_key(|(_, cycles)| *cycles);
    match worst {
        Some((controller, cycles)) => CpuLoad::Costed {
            model,
            controller,
            load: cost::cpu_load(cycles, target.sample_time, target.bus_clock_hz),
        },
        None => CpuLoad::NoBalancerRow,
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

/// The spec's file as an absolute path, for the PIL runner (which runs in `verify/pil`):
/// the one given, or the bundled spec's.
fn spec_file(path: Option<&Path>) -> Result<PathBuf, String> {
    let path = path.unwrap_or(Path::new(model_spec::spec::BUNDLED_SPEC_PATH));
    std::path::absolute(path).map_err(|e| format!("{}: {e}", path.display()))
}

/// [`clean_command`] with the firmware crate under test (`PIL_FIRMWARE`) and its spec
/// (`PIL_SPEC`, for the host tests) in the environment.
fn pil_command(
    program: &str,
    dir: &Path,
    firmware: &Path,
    spec: &Path,
    c: Option<&Path>,
) -> Command {
    let mut cmd = clean_command(program, dir);
    cmd.env("PIL_FIRMWARE", firmware).env("PIL_SPEC", spec);
    match c {
        Some(c) => cmd.env("PIL_C", c),
        None => cmd.env_remove("PIL_C"),
    };
    cmd
}

/// The largest ratio of the C build's MSP430 cycles per step to the Rust build's, for
/// every module and `Balancer` law (issue 13's target).
const MAX_C_RATIO: f64 = 1.3;

/// Writes the firmware's C, and the C side of the PIL's adapters (`pil_c.c`), into `dir`
/// (the PIL's own target directory; rewritten on every run).
fn write_c_harness(
    generated: &codegen::generate::GeneratedFirmware,
    dir: &Path,
) -> Result<(), String> {
    let mut files: Vec<(PathBuf, String)> = generated
        .c_sources()
        .into_iter()
        .map(|(name, text)| (dir.join(name), text))
        .collect();
    files.push((
        dir.join("pil_c.c"),
        codegen::emit::c_pil::pil_harness(&generated.robot, &generated.modules, &generated.wiring),
    ));
    std::fs::create_dir_all(dir).map_err(|e| format!("cannot create {}: {e}", dir.display()))?;
    for (path, text) in files {
        std::fs::write(&path, text).map_err(|e| format!("cannot write {}: {e}", path.display()))?;
    }
    Ok(())
}

/// The C build's results beside a Rust controller's row: bit-exactness on the host (the C
/// compiled for the host and linked into the runner, against the Rust on the host) and on
/// the MSP430 (clang, in the simulator, against the host), its cycles and code bytes.
fn c_columns(runner: &Value, name: &str, rust: &Value) -> Value {
    let c_name = format!("{name}_c");
    let Some(soft) = entry(runner, "soft", &c_name) else {
        return Value::Null;
    };
    let hw = entry(runner, "hwmult", &c_name);
    let on_msp430 = soft["bit_exact"].as_bool() == Some(true)
        && hw.is_none_or(|h| h["bit_exact"].as_bool() == Some(true));
    let ratio = match (
        soft["cycles_per_step"].as_f64(),
        rust["cycles_per_step"].as_f64(),
    ) {
        (Some(c), Some(r)) if r > 0.0 => Some(c / r),
        _ => None,
    };
    json!({
        "c_bit_exact": {
            "host": soft["c_host_equals_rust"].as_bool(),
            "msp430_clang": on_msp430,
            "avr_gcc": soft["c_avr_equals_rust"].as_bool(),
        },
        "c_cycles_per_step": soft["cycles_per_step"],
        "c_cycles_per_step_hwmult": hw.map_or(Value::Null, |h| h["cycles_per_step"].clone()),
        "c_cycles_ratio": ratio,
        "c_text_bytes": soft["text_bytes"],
    })
}

/// Runs `command` with its stdout captured (returned) and its stderr read line by line:
/// the runner's progress lines (`pil-runner: [k/n] what`) move a progress bar when
/// `show` (stderr is a terminal and the output is not JSON), other lines go to stderr
/// above it; without `show` every line goes to stderr as it comes.
fn with_progress(command: &mut Command, first: &str, show: bool) -> std::io::Result<Output> {
    let mut child = command
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()?;
    let stdout = child.stdout.take();
    let reader = std::thread::spawn(move || {
        let mut bytes = Vec::new();
        if let Some(mut stdout) = stdout {
            let _ = stdout.read_to_end(&mut bytes);
        }
        bytes
    });
    let bar = crate::cache::spinner(show);
    bar.set_message(first.to_string());
    if let Some(stderr) = child.stderr.take() {
        for line in BufReader::new(stderr).lines().map_while(Result::ok) {
            match progress_line(&line) {
                Some((done, total, what)) if show => {
                    if bar.length().is_none()
                        && let Ok(style) =
                            ProgressStyle::with_template("{bar:30} {pos}/{len} {msg} ({elapsed})")
                    {
                        bar.set_style(style);
                    }
                    bar.set_length(total);
                    bar.set_position(done);
                    bar.set_message(what.to_string());
                }
                _ if show => bar.suspend(|| eprintln!("{line}")),
                _ => eprintln!("{line}"),
            }
        }
    }
    let status = child.wait()?;
    bar.finish_and_clear();
    let stdout = reader.join().unwrap_or_default();
    Ok(Output {
        status,
        stdout,
        stderr: Vec::new(),
    })
}

/// `(k, n, what)` of a runner's progress line `pil-runner: [k/n] what`.
fn progress_line(line: &str) -> Option<(u64, u64, &str)> {
    let rest = line.strip_prefix("pil-runner: [")?;
    let (counts, what) = rest.split_once("] ")?;
    let (done, total) = counts.split_once('/')?;
    Some((done.parse().ok()?, total.parse().ok()?, what))
}

/// Runs `twsbr pil [SPEC] [--json] [--vectors N] [--lang c]`.
pub fn run(
    path: Option<&Path>,
    as_json: bool,
    vectors: Option<u16>,
    language: super::generate::Language,
) -> Outcome {
    let spec = match load_spec(path) {
        Ok(spec) => spec,
        Err(outcome) => return outcome,
    };
    let root = crate::cache::workspace_root();
    let sha = codegen::generate::sha256_hex(&spec.source.text);
    let spec_path = match spec_file(path) {
        Ok(spec_path) => spec_path,
        Err(error) => {
            eprintln!("error: {error}");
            return Outcome::Failed;
        }
    };
    eprintln!(
        "twsbr pil: the firmware of {} (generated into the cache, or taken from it) ...",
        spec.source.path
    );
    let firmware = match crate::cache::cached_firmware(&spec) {
        Ok(firmware) => firmware,
        Err(error) => {
            eprintln!("error: {error}");
            return Outcome::Failed;
        }
    };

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

    // With `--lang c`, the C build runs beside the Rust one: its tools, and its sources in
    // the PIL's target directory.
    let c_dir = (language == super::generate::Language::C).then(|| pil.join("target/pil/c"));
    if let Some(c_dir) = &c_dir {
        eprintln!("twsbr pil: checking the C tools (scripts/install-c-tools.sh) ...");
        match clean_command("bash", &root)
            .arg("scripts/install-c-tools.sh")
            .status()
        {
            Ok(status) if status.success() => {}
            Ok(_) | Err(_) => {
                eprintln!(
                    "error: the C tools cannot be had (see the message above): `--lang c` needs clang (apt-get install clang)"
                );
                return Outcome::Failed;
            }
        }
        if let Err(error) = write_c_harness(&generated, c_dir) {
            eprintln!("error: {error}");
            return Outcome::Failed;
        }
    }

    // The PIL workspace's host tests: vectors, parsers, the plant, the baselines against
    // the generated laws (its workspace is not part of `cargo test --workspace`).
    eprintln!("twsbr pil: testing the PIL harness's host parts (cargo test in verify/pil) ...");
    let show_progress = !as_json && std::io::stderr().is_terminal();
    // Its output goes to stderr: stdout is the report (or the JSON).
    let mut tests = pil_command("cargo", &pil, &firmware, &spec_path, c_dir.as_deref());
    tests.args(["test", "-q"]);
    match with_progress(
        &mut tests,
        "building and testing the PIL's host parts",
        show_progress,
    ) {
        Ok(output) if output.status.success() => {}
        _ => {
            eprintln!("error: the PIL harness's host tests failed (see above)");
            return Outcome::Failed;
        }
    }

    let report_path = pil.join("target/pil/report.json");
    // A report left by an earlier run must not pass for this one's.
    let _ = std::fs::remove_file(&report_path);
    eprintln!("twsbr pil: running the PIL runner (verify/pil) ...");
    let mut runner_command = pil_command("cargo", &pil, &firmware, &spec_path, c_dir.as_deref());
    runner_command
        .args(["run", "-q", "-p", "pil-runner", "--", "--json"])
        .arg(&report_path)
        .arg("--spec")
        .arg(&spec_path);
    if let Some(vectors) = vectors {
        runner_command.args(["--vectors", &vectors.to_string()]);
    }
    let output = with_progress(
        &mut runner_command,
        "building the PIL runner and recording the closed loop",
        show_progress,
    );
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
    if runner["spec_sha256"].as_str() != Some(sha.as_str()) {
        eprintln!(
            "error: the PIL ran firmware generated from the spec with SHA-256 {}, not from {} (SHA-256 {sha})",
            runner["spec_sha256"], spec.source.path
        );
        return Outcome::Failed;
    }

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
        // The C builds appear in their Rust twin's row.
        if role == "harness" || role == "generated_c" {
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
        let mut row = row;
        if c_dir.is_some()
            && role == "generated"
            && let (Some(fields), Value::Object(c_fields)) =
                (row.as_object_mut(), c_columns(&runner, name, c))
        {
            fields.extend(c_fields);
        }
        if role == "generated" {
            controllers.push(row);
        } else {
            baselines.push(row);
        }
    }
    let load = cpu_load(target, &controllers);
    let load_holds = load.holds(target.cpu_load_budget);
    // With `--lang c`: every Rust controller has its C twin, bit-exact on the host and on
    // the MSP430, within MAX_C_RATIO of its cycles.
    let c_failures: Vec<String> = if c_dir.is_some() {
        controllers
            .iter()
            .filter_map(|c| {
                let name = c["name"].as_str().unwrap_or_default();
                let exact = &c["c_bit_exact"];
                let ratio = c["c_cycles_ratio"].as_f64();
                if exact.is_null() {
                    Some(format!("{name}: no C build ran"))
                } else if exact["host"].as_bool() != Some(true) {
                    Some(format!("{name}: the C on the host differs from the Rust"))
                } else if exact["msp430_clang"].as_bool() != Some(true) {
                    Some(format!("{name}: the C on the MSP430 differs from the host"))
                } else if exact["avr_gcc"].as_bool() != Some(true) {
                    Some(format!("{name}: the C on the AVR differs from the Rust"))
                } else if ratio.is_none_or(|r| r > MAX_C_RATIO) {
                    Some(format!(
                        "{name}: the C takes {} times the Rust's MSP430 cycles (at most {MAX_C_RATIO})",
                        ratio.map_or("?".into(), |r| format!("{r:.3}"))
                    ))
                } else {
                    None
                }
            })
            .collect()
    } else {
        Vec::new()
    };
    let passed = runner_ok && load_holds && c_failures.is_empty();

    if as_json {
        let outcome = print_json(&json!({
            "spec": spec.source.path,
            "spec_sha256": sha,
            "passed": passed,
            "controllers": controllers,
            "baselines": baselines,
            "c_failures": c_failures,
            "cpu_load": {
                "mcu": target.mcu,
                "cost_model": target.cost_model(),
                "controller": load.controller(),
                "sample_time": target.sample_time,
                "bus_clock_hz": target.bus_clock_hz,
                "cpu_load": load.load(),
                "budget": target.cpu_load_budget,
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
        println!("\n{}", load.sentence(target));
        if c_dir.is_some() {
            println!(
                "\n## The C build (clang --target=msp430 -Os, the same vectors in the same simulator)\n"
            );
            println!(
                "| controller | C bit-exact: host / MSP430 / AVR | C cycles/step | Rust cycles/step | C / Rust | C text B | Rust text B |"
            );
            println!("|---|---|---:|---:|---:|---:|---:|");
            for c in &controllers {
                let exact = &c["c_bit_exact"];
                println!(
                    "| {} | {} / {} / {} | {} | {} | {} | {} | {} |",
                    c["name"].as_str().unwrap_or_default(),
                    exact["host"],
                    exact["msp430_clang"],
                    exact["avr_gcc"],
                    c["c_cycles_per_step"],
                    c["cycles_per_step"],
                    c["c_cycles_ratio"]
                        .as_f64()
                        .map_or("-".into(), |r| format!("{r:.3}")),
                    c["c_text_bytes"],
                    c["text_bytes"]
                );
            }
            for failure in &c_failures {
                println!("C build: {failure}");
            }
            if c_failures.is_empty() {
                println!(
                    "C build: every module and law bit-exact with the Rust on the host, on the MSP430 and on the AVR, within {MAX_C_RATIO}x of its cycles"
                );
            }
        }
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
    use super::{cpu_load, progress_line};
    use model_spec::spec::Target;
    use serde_json::json;

    /// A part at 16 MHz and 250 Hz (64 000 cycles per sample) with a 10 % budget.
    fn part(mcu: &str) -> Target {
        Target {
            mcu: mcu.into(),
            word_bits: 16,
            bus_clock_hz: 16e6,
            sample_time: 0.004,
            cpu_load_budget: 0.1,
            wobble_budget: None,
        }
    }

    /// Two laws' `Balancer` rows, a module and the replay (which is not a law of its own).
    fn rows() -> Vec<serde_json::Value> {
        vec![
            json!({"name": "kalman", "cycles_per_step": 60_000.0, "hcs12x_cycles_estimate": 60_000}),
            json!({"name": "balancer_pid", "cycles_per_step": 5_000.0, "hcs12x_cycles_estimate": 7_000}),
            json!({"name": "balancer_backstepping", "cycles_per_step": 6_400.0, "hcs12x_cycles_estimate": 3_200}),
            json!({"name": "balancer_replay", "cycles_per_step": 9_000.0, "hcs12x_cycles_estimate": 9_000}),
        ]
    }

    #[test]
    fn the_load_target_is_the_costliest_law_of_the_declared_parts_family_within_its_budget() {
        // An MSP430 is costed by the measured cycles: backstepping's 6400 is exactly 10 %.
        let budget = part("").cpu_load_budget;
        let msp = cpu_load(&part("MSP430FR5994"), &rows());
        assert_eq!(msp.controller(), Some("balancer_backstepping"));
        assert!((msp.load().expect("costed") - 0.1).abs() < 1e-12);
        assert!(msp.holds(budget));
        // An HCS12X by the static estimate: PID's 7000 is 10.9 %, over the budget.
        let hcs = cpu_load(&part("mc9s12xdp512"), &rows());
        assert_eq!(hcs.controller(), Some("balancer_pid"));
        assert!(!hcs.holds(budget));
        // A part with no cost model is not estimated, and does not fail.
        let other = cpu_load(&part("STM32F103"), &rows());
        assert_eq!(other.load(), None);
        assert!(other.holds(budget));
        // A part with a model and no Balancer row cannot meet the target.
        let rowless = cpu_load(&part("MSP430G2553"), &rows()[..1]);
        assert!(!rowless.holds(budget));
        assert!(rowless.sentence(&part("MSP430G2553")).contains("FAILS"));
    }

    #[test]
    fn progress_lines_are_read_and_other_lines_are_not() {
        assert_eq!(
            progress_line("pil-runner: [3/14] built soft image 4"),
            Some((3, 14, "built soft image 4"))
        );
        assert_eq!(
            progress_line("pil-runner: building firmware (soft, image 1) ..."),
            None
        );
        assert_eq!(progress_line("pil-runner: [x/14] what"), None);
    }
}
