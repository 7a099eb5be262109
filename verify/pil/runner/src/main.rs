//! Processor-in-the-loop runner for the MSP430 firmware (see verify/pil/README.md).
//!
//! 1. Records the closed-loop scenario ([`plant`]) with the host's generated `Balancer`.
//! 2. Builds the firmware images (`pil_controllers::image`) for each multiplier variant
//!    (software shift-and-add, MPY16 hardware multiplier).
//! 3. Runs them in mspdebug's simulator, one thread per variant: every output of every
//!    step comes back through the `pil_flush` breakpoint, the cycle and instruction
//!    counters of mspdebug's tracer are read around the sampled steps (`pil_mark`).
//! 4. Checks every output bit for bit against the same controllers run natively, and the
//!    acceptance targets (generated ≥ 10× cheaper than f32; pole placement within 2× of the
//!    hand-written routine).
//! 5. Builds the modules image once more with one generated constant changed and checks
//!    that the comparison catches it.
//!
//! Prints a report, optionally writes JSON; exits non-zero on any failure.

mod elf;
mod plant;
mod sim;

use pil_controllers::{Controller, MAX_OUT, Role, Source, VEC_WORDS, image, pil_controllers};
use pil_vectors::{Fletcher32, Vectors};
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

const USAGE: &str = "\
usage: pil-runner [options]
  --variant soft|hwmult|both   multiplier helpers to build and run (default both)
  --vectors N                  vectors per controller (default 10000, at most 65535)
  --samples N                  steps per controller whose cycles and stack are measured (default 64)
  --seed S                     vector seed, decimal or 0x.. (default pil_vectors::DEFAULT_SEED)
  --perturb CONST              the generated constant the perturbation check changes
                               (default: pil_controllers::firmware::PERTURBATION_TARGET, derived
                               from the firmware, see controllers/build.rs); `none` skips the check
  --perturb-vectors N          vectors of the perturbed run (default 1000)
  --no-build                   use the ELFs of a previous run (target/pil/*.elf)
  --spec FILE                  the spec the firmware was generated from, for the host plant,
                               sensors and replay scenario (default $PIL_SPEC, else the bundled spec)
  --json FILE                  also write the results as JSON
  --timeout SECS               per simulator command (default 120)
  --toolchain NAME             rustup toolchain for the firmware (default $PIL_TOOLCHAIN or nightly)
  --opt-level L                firmware opt-level (default: the release profile's, \"s\")
";

/// The firmware's `PIL_INFO` layout and `pil_mark` phases (see firmware/src/main.rs).
const MAGIC: u16 = 0x9119;
const STATUS_DONE: u16 = 2;
const INFO_HEADER: usize = 4;
const INFO_PER_CTRL: usize = 5;
const PHASE_BEGIN: u32 = 0;
/// The firmware's stack window (bytes); a peak that reaches it is not a measurement.
const STACK_WINDOW: u16 = 768;
/// The flash region of firmware/link.x (`ROM`, 0x2200..0xFFDF), in bytes.
const ROM_BYTES: u32 = 0xDDE0;
/// Acceptance targets on the MSP430.
const MIN_F32_RATIO: f64 = 10.0;
const MAX_HANDWRITTEN_RATIO: f64 = 2.0;

struct Args {
    variants: Vec<Variant>,
    count: usize,
    samples: usize,
    seed: u32,
    perturb: Option<String>,
    perturb_count: usize,
    build: bool,
    json: Option<PathBuf>,
    timeout: Duration,
    toolchain: String,
    opt_level: Option<String>,
    /// The spec of the firmware (`--spec`, `$PIL_SPEC`); the bundled one when `None`.
    spec: Option<PathBuf>,
}

#[derive(Clone, Copy, PartialEq, Eq, Debug)]
enum Variant {
    Soft,
    HwMult,
}

impl Variant {
    fn name(self) -> &'static str {
        match self {
            Variant::Soft => "soft",
            Variant::HwMult => "hwmult",
        }
    }
}

fn parse_u64(s: &str) -> Option<u64> {
    let s = s.trim().replace('_', "");
    match s.strip_prefix("0x").or_else(|| s.strip_prefix("0X")) {
        Some(h) => u64::from_str_radix(h, 16).ok(),
        None => s.parse().ok(),
    }
}

fn parse_args() -> Result<Args, String> {
    let mut a = Args {
        variants: vec![Variant::Soft, Variant::HwMult],
        count: pil_vectors::DEFAULT_COUNT,
        samples: 64,
        seed: pil_vectors::DEFAULT_SEED,
        perturb: Some(pil_controllers::firmware::PERTURBATION_TARGET.into()),
        perturb_count: 1000,
        build: true,
        json: None,
        timeout: Duration::from_secs(120),
        toolchain: std::env::var("PIL_TOOLCHAIN").unwrap_or_else(|_| "nightly".into()),
        opt_level: None,
        spec: std::env::var_os("PIL_SPEC")
            .filter(|path| !path.is_empty())
            .map(PathBuf::from),
    };
    let mut it = std::env::args().skip(1);
    let count = |v: String, name: &str| -> Result<usize, String> {
        let n: usize = v.parse().map_err(|e| format!("{name}: {e}"))?;
        if (1..=65535).contains(&n) {
            Ok(n)
        } else {
            Err(format!("{name} must be in 1..=65535"))
        }
    };
    while let Some(arg) = it.next() {
        let mut val = || it.next().ok_or(format!("{arg} needs a value\n{USAGE}"));
        match arg.as_str() {
            "--variant" => {
                a.variants = match val()?.as_str() {
                    "soft" => vec![Variant::Soft],
                    "hwmult" => vec![Variant::HwMult],
                    "both" => vec![Variant::Soft, Variant::HwMult],
                    v => return Err(format!("unknown variant {v:?}\n{USAGE}")),
                }
            }
            "--vectors" => a.count = count(val()?, "--vectors")?,
            "--samples" => a.samples = count(val()?, "--samples")?,
            "--perturb-vectors" => a.perturb_count = count(val()?, "--perturb-vectors")?,
            "--perturb" => {
                let v = val()?;
                a.perturb = (v != "none").then_some(v);
            }
            "--seed" => {
                a.seed = parse_u64(&val()?)
                    .and_then(|s| u32::try_from(s).ok())
                    .ok_or("--seed: not a 32-bit number")?
            }
            "--no-build" => a.build = false,
            "--json" => a.json = Some(PathBuf::from(val()?)),
            "--spec" => a.spec = Some(PathBuf::from(val()?)),
            "--timeout" => {
                a.timeout =
                    Duration::from_secs(val()?.parse().map_err(|e| format!("--timeout: {e}"))?)
            }
            "--toolchain" => a.toolchain = val()?,
            "--opt-level" => {
                let v = val()?;
                if !["0", "1", "2", "3", "s", "z"].contains(&v.as_str()) {
                    return Err(format!("--opt-level {v:?}: expected 0-3, s or z"));
                }
                a.opt_level = Some(v);
            }
            "-h" | "--help" => {
                print!("{USAGE}");
                std::process::exit(0);
            }
            _ => return Err(format!("unknown argument {arg:?}\n{USAGE}")),
        }
    }
    a.samples = a.samples.min(a.count);
    Ok(a)
}

/// What one run of a controller produced: outputs, and the checksum of its inputs.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
struct Run {
    outputs: Vec<i16>,
    inputs: [u16; 2],
    vectors: usize,
}

/// The inputs of a run: the random vectors' seed and count, and the replay stream.
struct Inputs<'a> {
    seed: u32,
    count: usize,
    replay: &'a [[u16; 5]],
}

/// Host-side facts about one listed controller.
struct Ctrl {
    name: &'static str,
    type_name: &'static str,
    role: Role,
    images: u8,
    n_out: usize,
    /// The ranges of its input words.
    inputs: &'static [pil_vectors::Range],
    /// Where its vectors come from.
    source: Source,
    /// Runs the controller natively, exactly as the firmware does.
    host: fn(&Inputs) -> Run,
}

fn host_run<C: Controller>(inputs: &Inputs) -> Run {
    let n = match C::SOURCE {
        Source::Random => inputs.count.min(C::MAX_VECTORS as usize),
        Source::Replay => inputs.replay.len(),
    };
    let mut random = Vectors::new(inputs.seed, C::INPUTS);
    let mut sum = Fletcher32::new();
    let mut c = C::new();
    let mut outputs = Vec::with_capacity(n * C::N_OUT);
    for i in 0..n {
        let x = match C::SOURCE {
            Source::Random => random.next_vector(),
            Source::Replay => {
                let mut x = [0i16; VEC_WORDS];
                for (w, &r) in x.iter_mut().zip(&inputs.replay[i]) {
                    *w = r as i16;
                }
                x
            }
        };
        sum.extend(&x[..C::INPUTS.len()]);
        let mut u = [0i16; MAX_OUT];
        c.step(&x, &mut u);
        outputs.extend_from_slice(&u[..C::N_OUT]);
    }
    Run {
        outputs,
        inputs: sum.words(),
        vectors: n,
    }
}

macro_rules! ctrl_list {
    ($($c:ty),* $(,)?) => {
        vec![$(Ctrl {
            name: <$c as Controller>::NAME,
            type_name: std::any::type_name::<$c>(),
            role: <$c as Controller>::ROLE,
            images: <$c as Controller>::IMAGES,
            n_out: <$c as Controller>::N_OUT,
            inputs: <$c as Controller>::INPUTS,
            source: <$c as Controller>::SOURCE,
            host: host_run::<$c>,
        }),*]
    };
}

/// Steps measured out of `n` with `samples` requested (the firmware's stride rule).
fn sampled_steps(n: usize, samples: usize) -> usize {
    let stride = (n / samples.max(1)).max(1);
    n.div_ceil(stride)
}

#[derive(Default, Clone)]
struct Stats {
    n: usize,
    min: u64,
    max: u64,
    sum: u64,
}

impl Stats {
    fn push(&mut self, v: u64) {
        if self.n == 0 {
            self.min = v;
            self.max = v;
        }
        self.min = self.min.min(v);
        self.max = self.max.max(v);
        self.sum += v;
        self.n += 1;
    }
    fn mean(&self) -> f64 {
        if self.n == 0 {
            0.0
        } else {
            self.sum as f64 / self.n as f64
        }
    }
}

/// One controller's results in one variant.
#[derive(Default, Clone)]
struct CtrlResult {
    /// The image it ran in (0: not run).
    image: u8,
    cycles: Stats,
    instrs: Stats,
    /// Harness overhead of the image (the `null` controller's mean), subtracted.
    overhead_cycles: f64,
    overhead_instrs: f64,
    text_bytes: u32,
    state_bytes: u16,
    stack_bytes: u16,
    vectors: usize,
    outputs_compared: usize,
    mismatches: usize,
    first_mismatch: Option<String>,
    inputs_match: bool,
}

impl CtrlResult {
    fn net_cycles(&self) -> f64 {
        self.cycles.mean() - self.overhead_cycles
    }
    fn net_instrs(&self) -> f64 {
        self.instrs.mean() - self.overhead_instrs
    }
    fn bit_exact(&self) -> bool {
        self.image != 0 && self.mismatches == 0 && self.inputs_match
    }
}

/// One image's facts in one variant.
struct ImageResult {
    image: u8,
    sections: BTreeMap<String, u32>,
    build_secs: f64,
    sim_secs: f64,
}

struct VariantResult {
    variant: Variant,
    images: Vec<ImageResult>,
    ctrls: Vec<CtrlResult>,
    errors: Vec<String>,
}

fn pil_root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .unwrap()
        .to_path_buf()
}

/// What one firmware build is for.
struct Build<'a> {
    variant: Variant,
    image: u8,
    count: usize,
    perturb: Option<&'a str>,
    replay: &'a Path,
    /// The replay's length, for the message when an image overflows the flash.
    replay_samples: usize,
}

impl Build<'_> {
    fn elf(&self) -> PathBuf {
        let tag = if self.perturb.is_some() {
            "-perturbed"
        } else {
            ""
        };
        pil_root().join(format!(
            "target/pil/pil-firmware-{}-{}{tag}.elf",
            self.variant.name(),
            self.image
        ))
    }
}

fn build_firmware(args: &Args, b: &Build) -> Result<PathBuf, String> {
    let root = pil_root();
    let target_dir = root.join("target");
    let mut cmd = Command::new("cargo");
    cmd.current_dir(&root)
        .arg(format!("+{}", args.toolchain))
        .args([
            "build",
            "--release",
            "-Zbuild-std=core",
            "--target",
            "msp430-none-elf",
            "-p",
            "pil-firmware",
        ])
        .arg("--target-dir")
        .arg(&target_dir)
        .env("PIL_IMAGE", b.image.to_string())
        .env("PIL_SEED", format!("{:#x}", args.seed))
        .env("PIL_VECTORS", b.count.to_string())
        .env("PIL_SAMPLES", args.samples.min(b.count).to_string())
        .env("PIL_REPLAY", b.replay)
        .env("PIL_PERTURB", b.perturb.unwrap_or(""));
    // Whatever the outer cargo/rustup set must not leak into the nightly build.
    for v in [
        "RUSTUP_TOOLCHAIN",
        "RUSTC",
        "RUSTDOC",
        "RUSTFLAGS",
        "CARGO_ENCODED_RUSTFLAGS",
        "CARGO_BUILD_RUSTFLAGS",
        "CARGO_BUILD_TARGET",
        "CARGO_TARGET_DIR",
        "CARGO_BUILD_TARGET_DIR",
    ] {
        cmd.env_remove(v);
    }
    if b.variant == Variant::HwMult {
        cmd.args(["--features", "hwmult"]);
    }
    if let Some(o) = &args.opt_level {
        let v = if o == "s" || o == "z" {
            format!("\"{o}\"")
        } else {
            o.clone()
        };
        cmd.arg("--config")
            .arg(format!("profile.release.opt-level={v}"));
    }
    eprintln!(
        "pil-runner: building firmware ({}, image {}{}) ...",
        b.variant.name(),
        b.image,
        b.perturb
            .map(|p| format!(", {p} perturbed"))
            .unwrap_or_default()
    );
    // cargo's messages are passed on as they are, and read for the one failure a spec
    // can cause here: an image larger than the simulated MSP430's flash.
    let output = cmd.output().map_err(|e| format!("cannot run cargo: {e}"))?;
    let messages = String::from_utf8_lossy(&output.stderr);
    eprint!("{messages}");
    if !output.status.success() {
        let overflow = if messages.contains("will not fit in region 'ROM'") {
            format!(
                ": the image does not fit the {ROM_BYTES} bytes of flash of firmware/link.x \
                 (its code and tables, plus the recorded replay's {} samples of 10 bytes when \
                 the image runs it)",
                b.replay_samples
            )
        } else {
            String::new()
        };
        return Err(format!(
            "firmware build ({}, image {}) failed{overflow}; see the cargo output above",
            b.variant.name(),
            b.image
        ));
    }
    let built = target_dir.join("msp430-none-elf/release/pil-firmware");
    let elf = b.elf();
    std::fs::create_dir_all(elf.parent().unwrap()).map_err(|e| e.to_string())?;
    std::fs::copy(&built, &elf).map_err(|e| format!("copying {}: {e}", built.display()))?;
    Ok(elf)
}

fn addr_of(syms: &BTreeMap<String, elf::Symbol>, name: &str) -> Result<u32, String> {
    syms.get(name)
        .map(|s| s.addr)
        .ok_or(format!("symbol {name} not in the ELF"))
}

/// The index of a C build's Rust twin (`<name>` for `<name>_c`).
fn rust_twin(ctrls: &[Ctrl], c: &Ctrl) -> Option<usize> {
    let name = c.name.strip_suffix("_c")?;
    ctrls.iter().position(|d| d.name == name)
}

/// The AVR the C build runs on: the ATmega1284, whose 16 KiB of RAM hold the `const`
/// tables of every module (avr-gcc keeps them in `.data`).
const AVR_MCU: &str = "atmega1284";

/// Builds `avr/pil_avr.c` with the C build (`PIL_C`) and a table of every C twin for the
/// AVR, runs it in simavr; per C twin its vectors and the Fletcher-32 of its outputs.
fn avr_run(
    ctrls: &[Ctrl],
    args: &Args,
    replay: &[[u16; 5]],
) -> Result<BTreeMap<String, (usize, [u16; 2])>, String> {
    let c_dir = std::env::var_os("PIL_C")
        .map(PathBuf::from)
        .ok_or("the C twins are listed but PIL_C is not set")?;
    let dir = pil_root().join("target/pil/avr");
    std::fs::create_dir_all(&dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let mut table = String::from(
        "/* The C twins the AVR runs (written by pil-runner). */\n\
         void pil_c_balancer(uint16_t law, bool commands, bool reset, const int16_t x[], int16_t u[]);\n",
    );
    let mut entries = Vec::new();
    for (k, c) in ctrls.iter().enumerate() {
        if c.role != Role::GeneratedC {
            continue;
        }
        let ranges: Vec<String> = c
            .inputs
            .iter()
            .map(|r| format!("{{ {}L, {}L, {} }}", r.lo, r.hi, r.unsigned))
            .collect();
        let _ = writeln!(
            table,
            "static const pil_range ranges_{k}[] = {{ {} }};",
            if ranges.is_empty() {
                "{ 0L, 0L, false }".to_string()
            } else {
                ranges.join(", ")
            }
        );
        let module = c.name.strip_suffix("_c").unwrap_or(c.name);
        let entry = match module.strip_prefix("balancer_") {
            // The laws' indices are the PIL adapters' (`PitchLaw as u16`).
            Some(law) => {
                let (index, commands) = if law == "replay" {
                    (pil_controllers::generated::REPLAY_LAW as u16, false)
                } else {
                    let index = balancer_law_index(ctrls, law)
                        .ok_or(format!("no pitch law {law} in the firmware"))?;
                    (index, true)
                };
                let _ = writeln!(
                    table,
                    "static void entry_{k}(bool reset, const int16_t x[], int16_t u[]) {{ pil_c_balancer({index}u, {commands}, reset, x, u); }}"
                );
                format!("entry_{k}")
            }
            None => {
                let _ = writeln!(
                    table,
                    "void pil_c_{module}(bool reset, const int16_t x[], int16_t u[]);"
                );
                format!("pil_c_{module}")
            }
        };
        entries.push(format!(
            "    {{ \"{}\", {entry}, {}u, ranges_{k}, {}u, {} }},",
            c.name,
            c.inputs.len(),
            c.n_out,
            c.source == Source::Replay
        ));
    }
    let rows: Vec<String> = replay
        .iter()
        .map(|r| {
            format!(
                "    {{ {}u, {}u, {}u, {}u, {}u }},",
                r[0], r[1], r[2], r[3], r[4]
            )
        })
        .collect();
    let _ = write!(
        table,
        "static const pil_controller pil_controllers[] = {{\n{}\n}};\n\
         #define PIL_CONTROLLER_COUNT {}u\n#define PIL_COUNT {}UL\n#define PIL_SEED {}UL\n\
         #define PIL_REPLAY_SAMPLES {}u\n\
         static const uint16_t pil_replay[][5] PROGMEM = {{\n{}\n}};\n",
        entries.join("\n"),
        entries.len(),
        args.count,
        args.seed,
        replay.len(),
        if rows.is_empty() {
            "    { 0u, 0u, 0u, 0u, 0u },".to_string()
        } else {
            rows.join("\n")
        }
    );
    std::fs::write(dir.join("pil_avr_table.h"), table)
        .map_err(|e| format!("{}: {e}", dir.display()))?;
    let elf = dir.join("pil_avr.elf");
    let output = Command::new("avr-gcc")
        .args([
            &format!("-mmcu={AVR_MCU}"),
            "-O2",
            "-std=gnu99",
            "-ffunction-sections",
            "-fdata-sections",
            "-Wl,--gc-sections",
        ])
        .arg("-I")
        .arg(&dir)
        .arg("-I")
        .arg(&c_dir)
        .arg(pil_root().join("avr/pil_avr.c"))
        .arg(c_dir.join("pil_c.c"))
        .arg("-o")
        .arg(&elf)
        .output()
        .map_err(|e| format!("cannot run avr-gcc (scripts/install-c-tools.sh installs it): {e}"))?;
    if !output.status.success() {
        return Err(format!(
            "avr-gcc failed:\n{}",
            String::from_utf8_lossy(&output.stderr)
        ));
    }
    let output = Command::new("simavr")
        .args(["-m", AVR_MCU, "-f", "16000000"])
        .arg(&elf)
        .output()
        .map_err(|e| format!("cannot run simavr (scripts/install-c-tools.sh installs it): {e}"))?;
    // simavr prints the UART's lines (on stderr) in colour, each ending in '.'.
    let text = String::from_utf8_lossy(&output.stderr).to_string()
        + &String::from_utf8_lossy(&output.stdout);
    let mut sums = BTreeMap::new();
    let mut complete = false;
    for line in text.lines() {
        let line = line.replace("\u{1b}[32m", "").replace("\u{1b}[0m", "");
        let line = line.trim().trim_end_matches('.');
        let fields: Vec<&str> = line.split_whitespace().collect();
        match fields.as_slice() {
            ["P", name, n, a, b] => {
                let parse = |t: &str| {
                    t.parse::<u64>()
                        .map_err(|e| format!("simavr line {line:?}: {e}"))
                };
                sums.insert(
                    (*name).to_string(),
                    (parse(n)? as usize, [parse(a)? as u16, parse(b)? as u16]),
                );
            }
            ["END"] => complete = true,
            _ => {}
        }
    }
    if !complete {
        return Err(format!(
            "simavr {}: incomplete report:\n{text}",
            elf.display()
        ));
    }
    Ok(sums)
}

/// The index of a pitch law (`pole_placement`) in the firmware's `PitchLaw`: the list
/// has the `Balancer` adapters in the enum's order (`controllers/build.rs`).
fn balancer_law_index(ctrls: &[Ctrl], law: &str) -> Option<u16> {
    let index = ctrls
        .iter()
        .filter(|c| c.role == Role::Generated && c.name != "balancer_replay")
        .filter_map(|c| c.name.strip_prefix("balancer_"))
        .position(|l| l == law)?;
    u16::try_from(index).ok()
}

/// Code bytes of a C build: its `step_once` wrapper, its entry point in `pil_c.c`, and the
/// C functions it calls (C symbols are not mangled: no `::`): a module's `<m>_step`; for
/// the `Balancer` every C function of the firmware (`<robot>.c`; its image holds nothing
/// else in C). Code only, as for the Rust: the `const` tables are data.
fn c_text_bytes(c: &Ctrl, syms: &BTreeMap<String, elf::Symbol>) -> u32 {
    let wrapper = format!("pil_firmware::step_once::<{}>", c.type_name);
    let own = syms.get(&wrapper).map_or(0, |s| s.size);
    let module = c.name.strip_suffix("_c").unwrap_or(c.name);
    let called: u32 = if module.starts_with("balancer") {
        syms.iter()
            .filter(|(n, s)| {
                s.kind.eq_ignore_ascii_case(&'t')
                    && !n.contains("::")
                    && !n.starts_with("__")
                    && !n.starts_with("pil_")
                    && n.as_str() != "done"
            })
            .map(|(_, s)| s.size)
            .sum::<u32>()
            + syms.get("pil_c_balancer").map_or(0, |s| s.size)
    } else {
        [
            format!("pil_c_{module}"),
            format!("{module}_step"),
            format!("{module}_init"),
        ]
        .iter()
        .filter_map(|n| syms.get(n))
        .map(|s| s.size)
        .sum()
    };
    own + called
}

/// Code bytes of a controller: its `step_once` wrapper (where its step is inlined) plus
/// the out-of-line functions it calls: the generated module's own (`firmware::<name>::`),
/// for a `Balancer` every generated function (`Balancer::step`, with the modules inlined).
/// A baseline counts its wrapper only: the f32 helpers that stay out of line
/// (`pitch_model`, `atan_unit`) are shared by several baselines.
fn text_bytes(c: &Ctrl, syms: &BTreeMap<String, elf::Symbol>) -> u32 {
    if c.role == Role::GeneratedC {
        return c_text_bytes(c, syms);
    }
    let is_balancer = c.name.starts_with("balancer");
    let callee = match c.role {
        _ if is_balancer => Some("pil_controllers::firmware::".to_string()),
        Role::Generated => Some(format!("pil_controllers::firmware::{}::", c.name)),
        Role::GeneratedC | Role::Baseline | Role::Harness => None,
    };
    let wrapper = format!("pil_firmware::step_once::<{}>", c.type_name);
    // LLVM folds identical wrappers into one symbol (the four random-input Balancer
    // adapters differ only in `new`): then the surviving one stands for all.
    let folded = "pil_firmware::step_once::<pil_controllers::generated::Balancer";
    let own = syms.get(&wrapper).map(|s| s.size).or_else(|| {
        is_balancer
            .then(|| {
                syms.iter()
                    .filter(|(n, _)| n.starts_with(folded))
                    .map(|(_, s)| s.size)
                    .max()
            })
            .flatten()
    });
    let callees: u32 = syms
        .iter()
        .filter(|(n, s)| {
            s.kind.eq_ignore_ascii_case(&'t')
                && !n.contains("step_once")
                && callee
                    .as_ref()
                    .is_some_and(|p| n.trim_start_matches('<').starts_with(p))
        })
        .map(|(_, s)| s.size)
        .sum();
    own.unwrap_or(0) + callees
}

/// Simulates one image; fills the results of its controllers.
#[allow(clippy::too_many_arguments)]
fn run_image(
    args: &Args,
    variant: Variant,
    image: u8,
    elf: &Path,
    tools: &elf::LlvmTools,
    ctrls: &[Ctrl],
    host: &[Run],
    res: &mut [CtrlResult],
    errors: &mut Vec<String>,
) -> Result<BTreeMap<String, u32>, String> {
    let syms = elf::symbols(tools, elf)?;
    let sections = elf::sections(tools, elf)?;
    let mark = addr_of(&syms, "pil_mark")?;
    let flush = addr_of(&syms, "pil_flush")?;
    let done = addr_of(&syms, "done")?;
    let info_addr = addr_of(&syms, "PIL_INFO")?;
    let out_addr = addr_of(&syms, "PIL_OUT")?;
    let n_ctrl = ctrls.len();
    let mut target_out: Vec<Vec<i16>> = vec![Vec::new(); n_ctrl];

    let mut sim = sim::Sim::start(args.timeout)?;
    let result = (|| -> Result<(), String> {
        sim.cmd_ok("simio add tracer tr")?;
        if variant == Variant::HwMult {
            sim.cmd_ok("simio add hwmult hw")?;
        }
        sim.prog(elf)?;
        for b in ["pil_mark", "pil_flush", "done"] {
            sim.cmd_ok(&format!("setbreak {b}"))?;
        }
        loop {
            let out = sim.cmd("run")?;
            let pc = sim::parse_reg(&out, "PC")
                .ok_or_else(|| format!("run did not stop at a breakpoint: {out}"))?;
            let reg = |r: &str| -> Result<usize, String> {
                sim::parse_reg(&out, r)
                    .map(|v| v as usize)
                    .ok_or(format!("no {r} in the stop"))
            };
            if pc == done {
                break;
            }
            let slot = reg("R12")?;
            if slot >= n_ctrl || ctrls[slot].images & image == 0 {
                return Err(format!("stop with slot {slot}, not in image {image}"));
            }
            if pc == mark {
                if reg("R14")? as u32 == PHASE_BEGIN {
                    sim.cmd_ok("simio config tr clear")?;
                } else {
                    let tr = sim::parse_trace(&sim.cmd_ok("simio info tr")?)
                        .ok_or("cannot parse `simio info tr`")?;
                    res[slot].cycles.push(tr.mclk);
                    res[slot].instrs.push(tr.instructions);
                }
            } else if pc == flush {
                let words = reg("R13")?;
                let dump = sim.cmd_ok(&format!("md {out_addr:#x} {}", 2 * words))?;
                let w = sim::words(&sim::parse_md(&dump, out_addr)?);
                target_out[slot].extend(w.iter().map(|&w| w as i16));
            } else {
                return Err(format!("stopped at {pc:#06x}, not a harness breakpoint"));
            }
        }
        let info = sim::words(&sim::parse_md(
            &sim.cmd_ok(&format!(
                "md {info_addr:#x} {}",
                2 * (INFO_HEADER + INFO_PER_CTRL * n_ctrl)
            ))?,
            info_addr,
        )?);
        if info.len() != INFO_HEADER + INFO_PER_CTRL * n_ctrl || info[0] != MAGIC {
            return Err(format!("PIL_INFO header wrong: {info:04x?}"));
        }
        if info[1] != STATUS_DONE {
            errors.push(format!(
                "{} image {image}: firmware status {:#06x} (0xdead = panic, 0xab07 = abort)",
                variant.name(),
                info[1]
            ));
        }
        for (slot, c) in ctrls.iter().enumerate() {
            if c.images & image == 0 {
                continue;
            }
            let r = &mut res[slot];
            let w = &info[INFO_HEADER + INFO_PER_CTRL * slot..][..INFO_PER_CTRL];
            if c.images == image::ALL && r.image != 0 {
                // `null` runs in every image; keep the first image's numbers.
                continue;
            }
            r.image = image;
            r.vectors = w[0] as usize;
            r.stack_bytes = w[1];
            r.state_bytes = w[2];
            r.text_bytes = text_bytes(c, &syms);
            let h = &host[slot];
            let t = &target_out[slot];
            r.inputs_match = [w[3], w[4]] == h.inputs && r.vectors == h.vectors;
            r.outputs_compared = t.len().min(h.outputs.len());
            r.mismatches = t.iter().zip(&h.outputs).filter(|(a, b)| a != b).count()
                + t.len().abs_diff(h.outputs.len());
            if let Some(k) = t.iter().zip(&h.outputs).position(|(a, b)| a != b) {
                r.first_mismatch = Some(format!(
                    "step {} out[{}]: target {}, host {}",
                    k / c.n_out,
                    k % c.n_out,
                    t[k],
                    h.outputs[k]
                ));
            }
            let tag = format!("{}: {}", variant.name(), c.name);
            if !r.inputs_match {
                errors.push(format!(
                    "{tag}: the target ran {} vectors with input checksum {:04x?}, the host {} with {:04x?}",
                    r.vectors,
                    [w[3], w[4]],
                    h.vectors,
                    h.inputs
                ));
            }
            if r.mismatches > 0 {
                errors.push(format!(
                    "{tag}: {} of {} outputs differ from the host (first: {}; {} target words)",
                    r.mismatches,
                    h.outputs.len(),
                    r.first_mismatch.as_deref().unwrap_or("length"),
                    t.len()
                ));
            }
            let want = sampled_steps(h.vectors, args.samples);
            if r.cycles.n != want {
                errors.push(format!(
                    "{tag}: {} steps measured, expected {want}",
                    r.cycles.n
                ));
            }
            if r.stack_bytes >= STACK_WINDOW {
                errors.push(format!(
                    "{tag}: the stack reached the bottom of the {STACK_WINDOW}-byte window"
                ));
            }
        }
        Ok(())
    })();
    let log = elf.with_extension("log");
    let _ = std::fs::write(&log, &sim.transcript);
    drop(sim);
    result.map_err(|e| format!("{e} (transcript: {})", log.display()))?;
    // This image's harness overhead: its own `null` run.
    let null = ctrls.iter().position(|c| c.images == image::ALL).unwrap();
    let (oc, oi) = (res[null].cycles.mean(), res[null].instrs.mean());
    for (r, c) in res.iter_mut().zip(ctrls) {
        if r.image == image && c.images != image::ALL {
            r.overhead_cycles = oc;
            r.overhead_instrs = oi;
        }
    }
    Ok(sections)
}

/// A built firmware image: its number, the ELF, the build time in seconds.
type BuiltImage = (u8, PathBuf, f64);

/// The run's progress on stderr, one line per finished step: `pil-runner: [k/n] what`
/// (`twsbr pil` turns these lines into a progress bar). Steps are the firmware builds,
/// the image simulations and the perturbation check's build and run.
struct Progress {
    done: std::sync::atomic::AtomicUsize,
    total: usize,
}

impl Progress {
    /// The steps of a run with these arguments.
    fn of(args: &Args) -> Progress {
        let images = args.variants.len() * image::LIST.len();
        Progress {
            done: std::sync::atomic::AtomicUsize::new(0),
            total: 2 * images + if args.perturb.is_some() { 2 } else { 0 },
        }
    }

    /// Reports one finished step.
    fn step(&self, what: &str) {
        let k = self.done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
        eprintln!("pil-runner: [{k}/{}] {what}", self.total);
    }
}

/// The process's progress (set once in `main`).
static PROGRESS: std::sync::OnceLock<Progress> = std::sync::OnceLock::new();

/// Reports one finished step of the run (nothing before `main` sets the progress, e.g.
/// in tests).
fn progress(what: &str) {
    if let Some(p) = PROGRESS.get() {
        p.step(what);
    }
}

fn run_variant(
    args: &Args,
    variant: Variant,
    elfs: &[BuiltImage],
    tools: &elf::LlvmTools,
    ctrls: &[Ctrl],
    host: &[Run],
) -> Result<VariantResult, String> {
    let mut res = vec![CtrlResult::default(); ctrls.len()];
    let mut errors = Vec::new();
    let mut images = Vec::new();
    for (image, elf, build_secs) in elfs {
        let t = Instant::now();
        let sections = run_image(
            args,
            variant,
            *image,
            elf,
            tools,
            ctrls,
            host,
            &mut res,
            &mut errors,
        )?;
        images.push(ImageResult {
            image: *image,
            sections,
            build_secs: *build_secs,
            sim_secs: t.elapsed().as_secs_f64(),
        });
        progress(&format!(
            "simulated {} image {image} ({:.0} s)",
            variant.name(),
            t.elapsed().as_secs_f64()
        ));
    }
    for (c, r) in ctrls.iter().zip(&res) {
        if r.image == 0 {
            errors.push(format!("{}: {}: not run", variant.name(), c.name));
        }
    }
    Ok(VariantResult {
        variant,
        images,
        ctrls: res,
        errors,
    })
}

/// A comparison the report makes, and whether it is an acceptance target.
struct Ratio {
    variant: Variant,
    what: String,
    value: f64,
    /// `Some((limit, holds))` for an acceptance target.
    target: Option<(String, bool)>,
}

fn ratios(ctrls: &[Ctrl], results: &[VariantResult]) -> Vec<Ratio> {
    let idx = |n: &str| ctrls.iter().position(|c| c.name == n);
    let mut out = Vec::new();
    for r in results {
        let net = |i: usize| r.ctrls[i].net_cycles();
        for (i, c) in ctrls.iter().enumerate() {
            if c.role != Role::Generated {
                continue;
            }
            if let Some(f) = idx(&format!("{}_f32", c.name)) {
                let v = net(f) / net(i);
                out.push(Ratio {
                    variant: r.variant,
                    what: format!("{}_f32 / {}", c.name, c.name),
                    value: v,
                    target: Some((format!(">= {MIN_F32_RATIO}"), v >= MIN_F32_RATIO)),
                });
            }
            if let Some(f) = idx(&format!("{}_fixed_crate", c.name)) {
                out.push(Ratio {
                    variant: r.variant,
                    what: format!("{}_fixed_crate / {}", c.name, c.name),
                    value: net(f) / net(i),
                    target: None,
                });
            }
        }
        if let (Some(pp), Some(fd), Some(fw)) =
            (idx("pole_placement"), idx("fixed"), idx("fixed_wide"))
        {
            let v = net(pp) / net(fd);
            out.push(Ratio {
                variant: r.variant,
                what: "pole_placement / fixed (hand-written: 4 MACs and a clamp)".into(),
                value: v,
                target: Some((
                    format!("<= {MAX_HANDWRITTEN_RATIO}"),
                    v <= MAX_HANDWRITTEN_RATIO,
                )),
            });
            out.push(Ratio {
                variant: r.variant,
                what: "pole_placement / fixed_wide (same, 16x16 multiply helper)".into(),
                value: net(pp) / net(fw),
                target: None,
            });
        }
    }
    out
}

/// The perturbation check's outcome.
struct Perturbation {
    constant: String,
    vectors: usize,
    /// Per controller of the modules image: outputs that differ from the clean host run.
    differing: Vec<(&'static str, usize)>,
    detected: bool,
}

fn perturbation_check(
    args: &Args,
    constant: &str,
    replay: &Path,
    tools: &elf::LlvmTools,
    ctrls: &[Ctrl],
    host_inputs: &Inputs,
) -> Result<Perturbation, String> {
    let b = Build {
        variant: Variant::Soft,
        image: image::MODULES,
        count: args.perturb_count,
        perturb: Some(constant),
        replay,
        replay_samples: host_inputs.replay.len(),
    };
    let elf = if args.build {
        build_firmware(args, &b)?
    } else {
        b.elf()
    };
    progress(&format!("built the perturbed image ({constant})"));
    let inputs = Inputs {
        count: args.perturb_count,
        ..*host_inputs
    };
    let host: Vec<Run> = ctrls
        .iter()
        .map(|c| {
            if c.images & image::MODULES != 0 {
                (c.host)(&inputs)
            } else {
                Run::default()
            }
        })
        .collect();
    let mut res = vec![CtrlResult::default(); ctrls.len()];
    let mut errors = Vec::new();
    run_image(
        args,
        Variant::Soft,
        image::MODULES,
        &elf,
        tools,
        ctrls,
        &host,
        &mut res,
        &mut errors,
    )?;
    progress("simulated the perturbed image");
    let module = constant.split("::").next().unwrap_or("");
    let differing: Vec<(&'static str, usize)> = ctrls
        .iter()
        .zip(&res)
        .filter(|(_, r)| r.image == image::MODULES)
        .map(|(c, r)| (c.name, r.mismatches))
        .collect();
    // Caught: the perturbed module differs, and nothing else does (the check is specific).
    let detected = differing
        .iter()
        .all(|&(name, n)| (name == module) == (n > 0));
    Ok(Perturbation {
        constant: constant.into(),
        vectors: args.perturb_count,
        differing,
        detected,
    })
}

fn fmt_ratio_table(s: &mut String, ratios: &[Ratio]) {
    let _ = writeln!(s, "## ratios (net mean cycles per step)\n");
    let _ = writeln!(s, "| variant | ratio | value | target |");
    let _ = writeln!(s, "|---|---|---:|---|");
    for r in ratios {
        let target = match &r.target {
            None => "-".to_string(),
            Some((limit, holds)) => {
                format!("{limit}: {}", if *holds { "holds" } else { "FAILS" })
            }
        };
        let _ = writeln!(
            s,
            "| {} | {} | {:.2} | {target} |",
            r.variant.name(),
            r.what,
            r.value
        );
    }
}

struct Report<'a> {
    args: &'a Args,
    ctrls: &'a [Ctrl],
    /// Per controller: for a C build, whether its host outputs equal its Rust twin's.
    c_host_equal: &'a [Option<bool>],
    /// Per controller: for a C build, whether its outputs on the AVR (avr-gcc, simavr)
    /// hash like its Rust twin's host outputs.
    c_avr_equal: &'a [Option<bool>],
    results: &'a [VariantResult],
    ratios: &'a [Ratio],
    recording: &'a plant::Recording,
    perturbation: Option<&'a Perturbation>,
    errors: &'a [String],
    wall: f64,
}

fn report(r: &Report) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "# MSP430 PIL report\n\nmspdebug simulator; {} vectors per controller (f32 baselines: {}), seed {:#x}, \
         firmware opt-level {}. Every output of every step is compared with the host. Cycles and \
         instructions: mspdebug's tracer over {} evenly spaced steps per controller, net of the harness \
         overhead (the `null` controller's mean in the same image). Stack: peak bytes of one step over \
         those steps, return address included. Text: the step function and its out-of-line callees.\n",
        r.args.count,
        r.args
            .count
            .min(pil_controllers::baseline::F32_VECTORS as usize),
        r.args.seed,
        r.args.opt_level.as_deref().unwrap_or("s (release profile)"),
        r.args.samples
    );
    for v in r.results {
        let _ = writeln!(s, "## variant `{}`\n", v.variant.name());
        let _ = writeln!(
            s,
            "| controller | image | vectors | vs host | cycles/step | min | max | instr/step | text B | state B | stack B |"
        );
        let _ = writeln!(s, "|---|---:|---:|---|---:|---:|---:|---:|---:|---:|---:|");
        for (c, cr) in r.ctrls.iter().zip(&v.ctrls) {
            let is_null = c.images == image::ALL;
            let oh = if is_null { 0.0 } else { cr.overhead_cycles };
            let exact = if cr.bit_exact() {
                "bit-exact".to_string()
            } else {
                format!("{} differ", cr.mismatches)
            };
            let _ = writeln!(
                s,
                "| {}{} | {} | {} | {} | {:.1} | {:.0} | {:.0} | {:.1} | {} | {} | {} |",
                c.name,
                if is_null { " (raw overhead)" } else { "" },
                cr.image,
                cr.vectors,
                exact,
                cr.cycles.mean() - oh,
                cr.cycles.min as f64 - oh,
                cr.cycles.max as f64 - oh,
                if is_null {
                    cr.instrs.mean()
                } else {
                    cr.net_instrs()
                },
                cr.text_bytes,
                cr.state_bytes,
                cr.stack_bytes
            );
        }
        let _ = writeln!(s);
        for im in &v.images {
            let sec = |n: &str| im.sections.get(n).copied().unwrap_or(0);
            let _ = writeln!(
                s,
                "Image {}: .text {} B, .rodata {} B, .bss {} B; build {:.1} s, simulation {:.1} s.",
                im.image,
                sec(".text"),
                sec(".rodata"),
                sec(".bss"),
                im.build_secs,
                im.sim_secs
            );
        }
        let _ = writeln!(s);
    }
    fmt_ratio_table(&mut s, r.ratios);
    let rec = r.recording;
    let _ = writeln!(
        s,
        "\nClosed-loop replay: scenario `{}` recorded on the host ({} samples, the generated Balancer with \
         {:?}); final pitch {:.5} rad, largest |pitch| over the last second {:.5} rad. The target's \
         `balancer_replay` torque trajectory is compared sample by sample above.",
        rec.scenario,
        rec.readings.len(),
        pil_controllers::generated::REPLAY_LAW,
        rec.final_theta,
        rec.last_second_max_theta
    );
    if let Some(p) = r.perturbation {
        let list: Vec<String> = p
            .differing
            .iter()
            .map(|(n, k)| format!("{n} {k}"))
            .collect();
        let _ = writeln!(
            s,
            "\nPerturbation check: `{}` changed by 1/64 of its magnitude (at least one unit of its upper 16 bits) in a copy of the generated \
             code, modules image, soft, {} vectors: \
             outputs differing from the clean host run: {}. {}",
            p.constant,
            p.vectors,
            list.join(", "),
            if p.detected {
                "Detected (only the perturbed module differs)."
            } else {
                "NOT DETECTED as expected."
            }
        );
    }
    let _ = writeln!(s, "\nTotal wall time {:.1} s.", r.wall);
    if r.errors.is_empty() {
        let _ = writeln!(s, "PIL: all checks passed.");
    } else {
        let _ = writeln!(s, "PIL: FAILED:");
        for e in r.errors {
            let _ = writeln!(s, "  - {e}");
        }
    }
    s
}

/// A JSON string literal.
fn js(v: &str) -> String {
    format!("{v:?}")
}

/// A finite JSON number (NaN and infinities, e.g. a ratio over nothing, become null).
fn jn(v: f64) -> String {
    if v.is_finite() {
        format!("{v:.3}")
    } else {
        "null".into()
    }
}

fn json(r: &Report) -> String {
    let mut s = String::new();
    let _ = write!(
        s,
        "{{\"spec_sha256\":{},\"vectors\":{},\"f32_vectors\":{},\"samples\":{},\"seed\":{},\"opt_level\":{},\"wall_secs\":{},\"variants\":[",
        js(pil_controllers::firmware::SPEC_SHA256),
        r.args.count,
        r.args
            .count
            .min(pil_controllers::baseline::F32_VECTORS as usize),
        r.args.samples,
        r.args.seed,
        js(r.args.opt_level.as_deref().unwrap_or("s")),
        jn(r.wall)
    );
    for (vi, v) in r.results.iter().enumerate() {
        let images: Vec<String> = v
            .images
            .iter()
            .map(|im| {
                let secs: Vec<String> = im
                    .sections
                    .iter()
                    .map(|(k, n)| format!("{}:{n}", js(k)))
                    .collect();
                format!(
                    "{{\"image\":{},\"build_secs\":{},\"sim_secs\":{},\"sections\":{{{}}}}}",
                    im.image,
                    jn(im.build_secs),
                    jn(im.sim_secs),
                    secs.join(",")
                )
            })
            .collect();
        let ctrls: Vec<String> = r
            .ctrls
            .iter()
            .zip(&v.ctrls)
            .enumerate()
            .map(|(ci, (c, cr))| {
                format!(
                    "{{\"name\":{},\"role\":{},\"image\":{},\"vectors\":{},\"bit_exact\":{},\"mismatches\":{},\
                     \"cycles_per_step\":{},\"cycles_min\":{},\"cycles_max\":{},\"instructions_per_step\":{},\
                     \"raw_cycles_per_step\":{},\"steps_measured\":{},\"text_bytes\":{},\"state_bytes\":{},\"stack_bytes\":{},\
                     \"c_host_equals_rust\":{},\"c_avr_equals_rust\":{}}}",
                    js(c.name),
                    js(match c.role {
                        Role::Harness => "harness",
                        Role::Generated => "generated",
                        Role::GeneratedC => "generated_c",
                        Role::Baseline => "baseline",
                    }),
                    cr.image,
                    cr.vectors,
                    cr.bit_exact(),
                    cr.mismatches,
                    jn(cr.net_cycles()),
                    cr.cycles.min,
                    cr.cycles.max,
                    jn(cr.net_instrs()),
                    jn(cr.cycles.mean()),
                    cr.cycles.n,
                    cr.text_bytes,
                    cr.state_bytes,
                    cr.stack_bytes,
                    r.c_host_equal
                        .get(ci)
                        .copied()
                        .flatten()
                        .map_or("null".to_string(), |e| e.to_string()),
                    r.c_avr_equal
                        .get(ci)
                        .copied()
                        .flatten()
                        .map_or("null".to_string(), |e| e.to_string())
                )
            })
            .collect();
        let _ = write!(
            s,
            "{}{{\"variant\":{},\"images\":[{}],\"controllers\":[{}]}}",
            if vi > 0 { "," } else { "" },
            js(v.variant.name()),
            images.join(","),
            ctrls.join(",")
        );
    }
    let ratios: Vec<String> = r
        .ratios
        .iter()
        .map(|x| {
            let (target, holds) = match &x.target {
                Some((t, h)) => (js(t), h.to_string()),
                None => ("null".into(), "null".into()),
            };
            format!(
                "{{\"variant\":{},\"ratio\":{},\"value\":{},\"target\":{target},\"holds\":{holds}}}",
                js(x.variant.name()),
                js(&x.what),
                jn(x.value)
            )
        })
        .collect();
    let rec = r.recording;
    let _ = write!(
        s,
        "],\"ratios\":[{}],\"replay\":{{\"scenario\":{},\"samples\":{},\"law\":{},\"final_theta\":{:.6},\"last_second_max_theta\":{:.6}}}",
        ratios.join(","),
        js(&r.recording.scenario),
        rec.readings.len(),
        js(&format!("{:?}", pil_controllers::generated::REPLAY_LAW)),
        rec.final_theta,
        rec.last_second_max_theta
    );
    match r.perturbation {
        Some(p) => {
            let diff: Vec<String> = p
                .differing
                .iter()
                .map(|(n, k)| format!("{}:{k}", js(n)))
                .collect();
            let _ = write!(
                s,
                ",\"perturbation\":{{\"constant\":{},\"vectors\":{},\"detected\":{},\"differing_outputs\":{{{}}}}}",
                js(&p.constant),
                p.vectors,
                p.detected,
                diff.join(",")
            );
        }
        None => s.push_str(",\"perturbation\":null"),
    }
    let errs: Vec<String> = r.errors.iter().map(|e| js(e)).collect();
    let _ = writeln!(s, ",\"errors\":[{}]}}", errs.join(","));
    s
}

fn main() {
    let t0 = Instant::now();
    let args = match parse_args() {
        Ok(a) => a,
        Err(e) => {
            eprintln!("{e}");
            std::process::exit(2);
        }
    };
    let fail = |e: String| -> ! {
        eprintln!("pil-runner: error: {e}");
        std::process::exit(1);
    };
    if let Some(p) = pil_controllers::firmware::PERTURBED {
        fail(format!(
            "the runner's own copy of the generated code is perturbed ({p}): unset PIL_PERTURB and rebuild"
        ));
    }
    let _ = PROGRESS.set(Progress::of(&args));
    let ctrls: Vec<Ctrl> = pil_controllers!(ctrl_list);
    let tools = elf::LlvmTools::find(&args.toolchain).unwrap_or_else(|e| fail(e));

    // The closed-loop stream, for the firmware build and the host reference.
    let spec = match &args.spec {
        Some(path) => model_spec::Spec::load(path),
        None => model_spec::Spec::bundled(),
    }
    .unwrap_or_else(|d| {
        eprint!("{d}");
        std::process::exit(2)
    });
    let recording = plant::record(&spec).unwrap_or_else(|e| fail(e));
    let replay_path = pil_root().join("target/pil/replay.txt");
    let replay_text: String = recording
        .readings
        .iter()
        .map(|r| format!("{} {} {} {} {}\n", r[0], r[1], r[2], r[3], r[4]))
        .collect();
    std::fs::create_dir_all(replay_path.parent().unwrap())
        .and_then(|_| std::fs::write(&replay_path, replay_text))
        .unwrap_or_else(|e| fail(format!("writing {}: {e}", replay_path.display())));

    let inputs = Inputs {
        seed: args.seed,
        count: args.count,
        replay: &recording.readings,
    };
    let host: Vec<Run> = ctrls.iter().map(|c| (c.host)(&inputs)).collect();
    let mut errors = Vec::new();
    // The host's own Balancer produced the recorded torques; its replay must reproduce them.
    if let Some(i) = ctrls.iter().position(|c| c.name == "balancer_replay") {
        let recorded: Vec<i16> = recording.torques.iter().flatten().copied().collect();
        if host[i].outputs != recorded {
            errors.push("balancer_replay: the host replay differs from the recording".into());
        }
    }

    // The C build on the host against the Rust build on the host, output for output (the
    // C on the MSP430 is then checked against the C on the host like every controller).
    let c_host_equal: Vec<Option<bool>> = ctrls
        .iter()
        .enumerate()
        .map(|(i, c)| {
            if c.role != Role::GeneratedC {
                return None;
            }
            let twin = rust_twin(&ctrls, c)?;
            Some(host[i].outputs == host[twin].outputs && host[i].inputs == host[twin].inputs)
        })
        .collect();
    for (c, equal) in ctrls.iter().zip(&c_host_equal) {
        if *equal == Some(false) {
            errors.push(format!(
                "{}: the C build on the host differs from its Rust twin",
                c.name
            ));
        }
        if c.role == Role::GeneratedC && equal.is_none() {
            errors.push(format!("{}: a C build without a Rust twin", c.name));
        }
    }

    // The C build on an AVR, on the same vectors: avr-gcc and simavr, each C twin's
    // Fletcher-32 of its outputs against its Rust twin's on the host.
    let c_avr_equal: Vec<Option<bool>> = if ctrls.iter().any(|c| c.role == Role::GeneratedC) {
        progress("running the C build on an AVR (avr-gcc, simavr)");
        let sums = avr_run(&ctrls, &args, &recording.readings).unwrap_or_else(|e| fail(e));
        ctrls
            .iter()
            .map(|c| {
                let twin = rust_twin(&ctrls, c)?;
                let (n, sum) = sums.get(c.name)?;
                let mut expected = Fletcher32::new();
                expected.extend(&host[twin].outputs);
                Some(*n == host[twin].vectors && *sum == expected.words())
            })
            .collect()
    } else {
        vec![None; ctrls.len()]
    };
    for (c, equal) in ctrls.iter().zip(&c_avr_equal) {
        if c.role == Role::GeneratedC && *equal != Some(true) {
            errors.push(format!(
                "{}: the C build on the AVR differs from its Rust twin on the host",
                c.name
            ));
        }
    }

    // Builds first (cargo serializes them anyway), then the simulations in parallel.
    let mut elfs: Vec<(Variant, Vec<BuiltImage>)> = Vec::new();
    for &variant in &args.variants {
        let mut list = Vec::new();
        for &im in image::LIST {
            let b = Build {
                variant,
                image: im,
                count: args.count,
                perturb: None,
                replay: &replay_path,
                replay_samples: recording.readings.len(),
            };
            let t = Instant::now();
            let elf = if args.build {
                build_firmware(&args, &b).unwrap_or_else(|e| fail(e))
            } else {
                b.elf()
            };
            list.push((im, elf, t.elapsed().as_secs_f64()));
            progress(&format!("built {} image {im}", variant.name()));
        }
        elfs.push((variant, list));
    }
    let results: Vec<VariantResult> = std::thread::scope(|scope| {
        let handles: Vec<_> = elfs
            .iter()
            .map(|(variant, list)| {
                let (args, tools, ctrls, host) = (&args, &tools, &ctrls, &host);
                scope.spawn(move || run_variant(args, *variant, list, tools, ctrls, host))
            })
            .collect();
        handles
            .into_iter()
            .map(|h| {
                h.join()
                    .unwrap_or_else(|_| Err("a simulation thread panicked".into()))
                    .unwrap_or_else(|e| fail(e))
            })
            .collect()
    });
    for v in &results {
        errors.extend(v.errors.iter().cloned());
    }
    let ratios = ratios(&ctrls, &results);
    for x in &ratios {
        if let Some((limit, false)) = &x.target {
            errors.push(format!(
                "{}: target {} {limit} does not hold: {:.2}",
                x.variant.name(),
                x.what,
                x.value
            ));
        }
    }
    let perturbation = args.perturb.as_ref().map(|constant| {
        let p = perturbation_check(&args, constant, &replay_path, &tools, &ctrls, &inputs)
            .unwrap_or_else(|e| fail(e));
        if !p.detected {
            errors.push(format!(
                "perturbation check: changing {constant} was not detected as a mismatch of that module alone"
            ));
        }
        p
    });
    let r = Report {
        args: &args,
        ctrls: &ctrls,
        results: &results,
        c_host_equal: &c_host_equal,
        c_avr_equal: &c_avr_equal,
        ratios: &ratios,
        recording: &recording,
        perturbation: perturbation.as_ref(),
        errors: &errors,
        wall: t0.elapsed().as_secs_f64(),
    };
    print!("{}", report(&r));
    if let Some(p) = &args.json
        && let Err(e) = std::fs::write(p, json(&r))
    {
        fail(format!("writing {}: {e}", p.display()));
    }
    if !errors.is_empty() {
        std::process::exit(1);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use pil_controllers::standin;

    /// Independent reference for the hand-written routine
    /// `u = clamp(round(-(K x) / 2^12))` with a saturating i32 accumulator, in i64.
    fn reference_law(x: &[i16; VEC_WORDS]) -> i16 {
        let sat = |v: i64| v.clamp(i32::MIN as i64, i32::MAX as i64);
        let mut acc = 0i64;
        for (&k, &xi) in standin::K_RAW.iter().zip(x) {
            acc = sat(acc + k as i64 * xi as i64);
        }
        let r = sat(sat(-acc) + (1 << (standin::SHIFT - 1))).div_euclid(1 << standin::SHIFT);
        r.clamp(standin::U_MIN as i64, standin::U_MAX as i64) as i16
    }

    fn random_inputs(count: usize) -> Inputs<'static> {
        Inputs {
            seed: 7,
            count,
            replay: &[],
        }
    }

    #[test]
    fn the_hand_written_routines_compute_the_reference_law() {
        let ctrls: Vec<Ctrl> = pil_controllers!(ctrl_list);
        let inputs = random_inputs(5000);
        let mut vs = Vectors::new(inputs.seed, &[pil_vectors::Range::FULL_I16; 4]);
        let vectors: Vec<_> = (0..inputs.count).map(|_| vs.next_vector()).collect();
        for c in ctrls
            .iter()
            .filter(|c| ["fixed", "fixed_wide"].contains(&c.name))
        {
            let run = (c.host)(&inputs);
            for (x, u) in vectors.iter().zip(&run.outputs) {
                assert_eq!(*u, reference_law(x), "{} on {:?}", c.name, &x[..4]);
            }
        }
    }

    /// Largest |baseline − generated| output over the vectors, in output LSBs.
    /// The largest output difference of `base` and `generated` over `count` random
    /// vectors, or `None` when the firmware has no such module (nor its baseline).
    fn deviation(base: &str, generated: &str, count: usize) -> Option<i32> {
        let ctrls: Vec<Ctrl> = pil_controllers!(ctrl_list);
        let inputs = random_inputs(count);
        let run = |n: &str| Some((ctrls.iter().find(|c| c.name == n)?.host)(&inputs));
        let (b, g) = (run(base)?, run(generated)?);
        b.outputs
            .iter()
            .zip(&g.outputs)
            .map(|(&b, &g)| (b as i32 - g as i32).abs())
            .max()
    }

    #[test]
    fn the_baselines_compute_the_generated_laws() {
        // Within a few output LSBs (the generated modules' error bounds are some LSBs;
        // the nonlinear laws divide by g1, which amplifies both sides' rounding).
        for (base, generated, lsb) in [
            ("pole_placement_f32", "pole_placement", 4),
            ("pole_placement_fixed_crate", "pole_placement", 8),
            ("pid_f32", "pid", 8),
            // I16F16's integral (2^-16 per step) drifts from the generated Q2.29 one.
            ("pid_fixed_crate", "pid", 64),
            ("backstepping_f32", "backstepping", 160),
            ("sliding_mode_f32", "sliding_mode", 40),
        ] {
            if let Some(d) = deviation(base, generated, 1000) {
                assert!(d <= lsb, "{base} vs {generated}: {d} LSB > {lsb}");
            }
        }
    }

    #[test]
    fn the_f32_kalman_filter_tracks_the_generated_one_on_the_recorded_stream() {
        // On random sensor codes the innovation saturates the filters differently; on a
        // real sensor stream they must agree closely.
        let rec = plant::record(&plant::tests::spec()).unwrap();
        // The Kalman filter's inputs: gyro, accel_x, accel_z and the previous total torque
        // (in the filter's Q3.12), from the recording.
        let mut prev = 0i32;
        let mut f32_filter = pil_controllers::baseline::KalmanF32::new();
        let mut fixed_filter = pil_controllers::generated::Kalman::new();
        let mut worst = 0i32;
        for (r, t) in rec.readings.iter().zip(&rec.torques) {
            let mut x = [0i16; VEC_WORDS];
            x[..3].copy_from_slice(&[r[0] as i16, r[1] as i16, r[2] as i16]);
            x[3] = prev as i16;
            let (mut a, mut b) = ([0i16; MAX_OUT], [0i16; MAX_OUT]);
            f32_filter.step(&x, &mut a);
            fixed_filter.step(&x, &mut b);
            worst = worst.max((a[0] as i32 - b[0] as i32).abs());
            // The total torque C = left + right, from the wheel-torque format to the
            // filter's `torque_prev` format.
            use pil_controllers::firmware::{balancer, kalman};
            let shift = balancer::TORQUE_FRAC - kalman::TORQUE_PREV_FRAC;
            let total = t[0] as i32 + t[1] as i32;
            prev = if shift >= 0 {
                total >> shift
            } else {
                total << -shift
            };
        }
        // θ in Q0.15: 33 LSB = 1e-3 rad.
        assert!(worst <= 33, "theta differs by {worst} LSB");
    }

    /// For each listed controller that is a module of the firmware's `HARNESS` list:
    /// one step from reset through the adapter equals one step of the module's
    /// `step_words` on the same words, over `count` vectors. Returns the modules checked.
    macro_rules! harness_agreement {
        ($($c:ty),* $(,)?) => {{
            let mut checked: Vec<&'static str> = Vec::new();
            $(
                let name = <$c as Controller>::NAME;
                if let Some((_, step_words)) =
                    pil_controllers::firmware::HARNESS.iter().find(|(n, _)| *n == name)
                {
                    let ranges = <$c as Controller>::INPUTS;
                    let n_out = <$c as Controller>::N_OUT;
                    let mut vectors = Vectors::new(pil_vectors::DEFAULT_SEED, ranges);
                    for k in 0..500 {
                        let x = vectors.next_vector();
                        let mut adapter = <$c as Controller>::new();
                        let mut u = [0i16; MAX_OUT];
                        adapter.step(&x, &mut u);
                        let words: Vec<i32> = ranges
                            .iter()
                            .zip(&x)
                            .map(|(r, &w)| if r.unsigned { w as u16 as i32 } else { w as i32 })
                            .collect();
                        let mut out = vec![0i32; n_out];
                        step_words(&mut [], &words, &mut out);
                        let expected: Vec<i16> = out.iter().map(|&o| o as i16).collect();
                        assert_eq!(&u[..n_out], &expected[..], "{name}, vector {k}: {x:?}");
                    }
                    checked.push(name);
                }
            )*
            checked
        }};
    }

    #[test]
    fn every_module_of_the_firmware_has_an_adapter_that_reads_its_words_in_struct_order() {
        let checked: Vec<&str> = pil_controllers!(harness_agreement);
        let modules: Vec<&str> = pil_controllers::firmware::HARNESS
            .iter()
            .map(|(name, _)| *name)
            .collect();
        assert_eq!(checked, modules);
    }

    #[test]
    fn list_is_consistent() {
        let ctrls: Vec<Ctrl> = pil_controllers!(ctrl_list);
        assert_eq!(ctrls[0].name, "null");
        assert_eq!(ctrls[0].images, image::ALL);
        let mut names: Vec<_> = ctrls.iter().map(|c| c.name).collect();
        names.sort();
        names.dedup();
        assert_eq!(names.len(), ctrls.len(), "controller names must be unique");
        assert!(ctrls.iter().all(|c| c.n_out <= MAX_OUT));
        assert!(
            ctrls
                .iter()
                .all(|c| image::LIST.iter().any(|&i| c.images & i != 0))
        );
    }

    #[test]
    fn sampling_matches_the_firmware_rule() {
        // The firmware's countdown: a sample at step 0, then every `stride` steps.
        let firmware = |n: usize, samples: usize| {
            let stride = (n / samples).max(1);
            let (mut until, mut count) = (0, 0);
            for _ in 0..n {
                if until == 0 {
                    until = stride;
                    count += 1;
                }
                until -= 1;
            }
            count
        };
        for (n, samples) in [(10_000, 64), (1000, 64), (10, 64), (1200, 64), (65535, 7)] {
            assert_eq!(
                sampled_steps(n, samples),
                firmware(n, samples),
                "{n} {samples}"
            );
        }
    }

    #[test]
    fn seeds() {
        assert_eq!(parse_u64("0x10"), Some(16));
        assert_eq!(parse_u64("1_000"), Some(1000));
        assert_eq!(parse_u64("x"), None);
    }
}
