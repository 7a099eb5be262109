//! Processor-in-the-loop runner for the MSP430 firmware (see verify/pil/README.md).
//!
//! For each multiplier variant (software shift-and-add, MPY16 hardware multiplier):
//! builds the firmware, runs it in mspdebug's simulator with a breakpoint on every
//! step, reads the tracer's instruction and cycle counters at each stop, dumps the
//! outputs, and checks them bit for bit against the same controllers run natively
//! (and the stand-in law against an independent reference). Prints a report; exits
//! non-zero on any mismatch or failure.

mod elf;
mod sim;

use pil_controllers::{Controller, MAX_OUT, VEC_WORDS, pil_controllers, standin};
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::PathBuf;
use std::process::Command;
use std::time::{Duration, Instant};

const USAGE: &str = "\
usage: pil-runner [options]
  --variant soft|hwmult|both   multiplier helpers to build and run (default both)
  --vectors N                  test vectors (default 64, at most 256)
  --seed S                     vector seed, decimal or 0x.. (default pil_vectors::DEFAULT_SEED)
  --no-build                   use the ELFs of a previous run (target/pil/*.elf)
  --json FILE                  also write the results as JSON
  --timeout SECS               per simulator command (default 60)
  --toolchain NAME             rustup toolchain for the firmware (default $PIL_TOOLCHAIN or nightly)
  --opt-level L                firmware opt-level (default: the release profile's, \"s\")
";

/// The firmware's `PIL_INFO` header and per-controller layout (see firmware/src/main.rs).
const MAGIC: u16 = 0x9119;
const STATUS_DONE: u16 = 2;
const INFO_PER_CTRL: usize = 2;
/// The outputs of all controllers must fit in the 8 KiB of RAM (13 words per vector now).
const MAX_VECTORS: usize = 256;

struct Args {
    variants: Vec<Variant>,
    count: usize,
    seed: u64,
    build: bool,
    json: Option<PathBuf>,
    timeout: Duration,
    toolchain: String,
    opt_level: Option<String>,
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
        seed: pil_vectors::DEFAULT_SEED,
        build: true,
        json: None,
        timeout: Duration::from_secs(60),
        toolchain: std::env::var("PIL_TOOLCHAIN").unwrap_or_else(|_| "nightly".into()),
        opt_level: None,
    };
    let mut it = std::env::args().skip(1);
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
            "--vectors" => {
                a.count = val()?.parse().map_err(|e| format!("--vectors: {e}"))?;
                if !(1..=MAX_VECTORS).contains(&a.count) {
                    return Err(format!(
                        "--vectors must be in 1..={MAX_VECTORS} (RAM for the outputs); use several --seed runs for more"
                    ));
                }
            }
            "--seed" => a.seed = parse_u64(&val()?).ok_or("--seed: not a number")?,
            "--no-build" => a.build = false,
            "--json" => a.json = Some(PathBuf::from(val()?)),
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
    Ok(a)
}

/// Host-side facts about one listed controller.
struct Ctrl {
    name: &'static str,
    type_name: &'static str,
    n_out: usize,
    bit_exact: bool,
    /// Runs the controller natively over the vectors: `count * n_out` words.
    host: fn(&[[i16; VEC_WORDS]]) -> Vec<i16>,
}

fn host_run<C: Controller>(vectors: &[[i16; VEC_WORDS]]) -> Vec<i16> {
    let mut c = C::new();
    let mut out = Vec::with_capacity(vectors.len() * C::N_OUT);
    for x in vectors {
        let mut u = [0i16; MAX_OUT];
        c.step(x, &mut u);
        out.extend_from_slice(&u[..C::N_OUT]);
    }
    out
}

macro_rules! ctrl_list {
    ($($c:ty),* $(,)?) => {
        vec![$(Ctrl {
            name: <$c as Controller>::NAME,
            type_name: std::any::type_name::<$c>(),
            n_out: <$c as Controller>::N_OUT,
            bit_exact: <$c as Controller>::BIT_EXACT,
            host: host_run::<$c>,
        }),*]
    };
}

/// Independent reference for the stand-in law `u = clamp(round(-(K x) / 2^12))`, with
/// a saturating i32 accumulator, written in i64 arithmetic.
fn reference_law(x: &[i16; VEC_WORDS]) -> i16 {
    let sat = |v: i64| v.clamp(i32::MIN as i64, i32::MAX as i64);
    let mut acc = 0i64;
    for (&k, &xi) in standin::K_Q12.iter().zip(x) {
        acc = sat(acc + k as i64 * xi as i64);
    }
    let r = sat(sat(-acc) + (1 << (standin::SHIFT - 1))).div_euclid(1 << standin::SHIFT);
    r.clamp(standin::U_MIN as i64, standin::U_MAX as i64) as i16
}

/// Controllers whose outputs must equal [`reference_law`] exactly, and the one that
/// approximates it (f32 rounding).
const LAW_EXACT: &[&str] = &["fixed", "fixed_wide", "fixed_crate"];
const LAW_APPROX: &[&str] = &["f32"];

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

#[derive(Default, Clone)]
struct CtrlResult {
    cycles: Stats,
    instrs: Stats,
    code_bytes: u32,
    state_bytes: u16,
    stack_bytes: u16,
    mismatches: usize,
    first_mismatch: Option<String>,
    law_mismatches: Option<usize>,
}

struct VariantResult {
    variant: Variant,
    elf: PathBuf,
    sections: BTreeMap<String, u32>,
    classes: BTreeMap<&'static str, u32>,
    startup: sim::Trace,
    ctrls: Vec<CtrlResult>,
    sim_secs: f64,
    build_secs: f64,
    errors: Vec<String>,
}

fn pil_root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .unwrap()
        .to_path_buf()
}

fn build_firmware(args: &Args, variant: Variant) -> Result<PathBuf, String> {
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
        .env("PIL_SEED", format!("{:#x}", args.seed))
        .env("PIL_VECTORS", args.count.to_string());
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
    if variant == Variant::HwMult {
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
    eprintln!("pil-runner: building firmware ({}) ...", variant.name());
    let status = cmd.status().map_err(|e| format!("cannot run cargo: {e}"))?;
    if !status.success() {
        return Err(format!(
            "firmware build ({}) failed; see the cargo output above",
            variant.name()
        ));
    }
    let built = target_dir.join("msp430-none-elf/release/pil-firmware");
    let dir = target_dir.join("pil");
    std::fs::create_dir_all(&dir).map_err(|e| e.to_string())?;
    let elf = dir.join(format!("pil-firmware-{}.elf", variant.name()));
    std::fs::copy(&built, &elf).map_err(|e| format!("copying {}: {e}", built.display()))?;
    Ok(elf)
}

fn addr_of(syms: &BTreeMap<String, elf::Symbol>, name: &str) -> Result<u32, String> {
    syms.get(name)
        .map(|s| s.addr)
        .ok_or(format!("symbol {name} not in the ELF"))
}

fn run_variant(
    args: &Args,
    variant: Variant,
    tools: &elf::LlvmTools,
    ctrls: &[Ctrl],
    vectors: &[[i16; VEC_WORDS]],
) -> Result<VariantResult, String> {
    let t0 = Instant::now();
    let elf = if args.build {
        build_firmware(args, variant)?
    } else {
        pil_root().join(format!("target/pil/pil-firmware-{}.elf", variant.name()))
    };
    let build_secs = t0.elapsed().as_secs_f64();
    let syms = elf::symbols(tools, &elf)?;
    let sections = elf::sections(tools, &elf)?;
    let mut classes = BTreeMap::new();
    for (name, s) in &syms {
        if s.kind.eq_ignore_ascii_case(&'t') {
            *classes.entry(elf::class(name)).or_insert(0) += s.size;
        }
    }
    let mark = addr_of(&syms, "pil_mark")?;
    let done = addr_of(&syms, "done")?;
    let info_addr = addr_of(&syms, "PIL_INFO")?;
    let out_addr = addr_of(&syms, "PIL_OUT")?;
    let vec_addr = addr_of(&syms, "PIL_VECTORS")?;
    let count = vectors.len();
    let n_ctrl = ctrls.len();

    let t1 = Instant::now();
    let mut sim = sim::Sim::start(args.timeout)?;
    let result = (|| -> Result<VariantResult, String> {
        sim.cmd_ok("simio add tracer tr")?;
        if variant == Variant::HwMult {
            sim.cmd_ok("simio add hwmult hw")?;
        }
        sim.prog(&elf)?;
        sim.cmd_ok("setbreak pil_mark")?;
        sim.cmd_ok("setbreak done")?;
        sim.cmd_ok("simio config tr clear")?;

        let mut res = vec![CtrlResult::default(); n_ctrl];
        let mut errors = Vec::new();
        let mut startup = None;
        let mut prev: Option<(usize, usize)> = None; // (slot, step) of the previous stop
        let max_stops = n_ctrl * (count + 1) + 2;
        for stop in 0.. {
            if stop > max_stops {
                return Err(format!(
                    "more than {max_stops} breakpoint stops: marks out of order"
                ));
            }
            let out = sim.cmd("run")?;
            let pc = sim::parse_reg(&out, "PC")
                .ok_or_else(|| format!("run did not stop at a breakpoint: {out}"))?;
            let tr = sim::parse_trace(&sim.cmd_ok("simio info tr")?)
                .ok_or("cannot parse `simio info tr`")?;
            sim.cmd_ok("simio config tr clear")?;
            if startup.is_none() {
                startup = Some(tr);
            }
            if let Some((slot, step)) = prev.take()
                && step < count
            {
                res[slot].cycles.push(tr.mclk);
                res[slot].instrs.push(tr.instructions);
            }
            if pc == done {
                break;
            }
            if pc != mark {
                return Err(format!("stopped at {pc:#06x}, neither pil_mark nor done"));
            }
            let id = sim::parse_reg(&out, "R12").ok_or("no R12 in the stop")? as usize;
            let (slot, step) = (id >> 12, id & 0xfff);
            if slot >= n_ctrl || (step >= count && step != 0xfff) {
                return Err(format!(
                    "unexpected mark id {id:#06x} (an ELF built for other --vectors? drop --no-build)"
                ));
            }
            prev = Some((slot, step));
        }

        // Results.
        let info = sim::words(&sim::parse_md(
            &sim.cmd_ok(&format!(
                "md {info_addr:#x} {}",
                2 * (4 + INFO_PER_CTRL * n_ctrl)
            ))?,
            info_addr,
        )?);
        if info.len() != 4 + INFO_PER_CTRL * n_ctrl || info[0] != MAGIC {
            return Err(format!("PIL_INFO header wrong: {info:04x?}"));
        }
        if info[1] != STATUS_DONE {
            errors.push(format!(
                "firmware status {:#06x} (0xdead = panic, 0xab07 = abort)",
                info[1]
            ));
        }
        if info[2] as usize != n_ctrl || info[3] as usize != count {
            errors.push(format!(
                "firmware has {} controllers x {} vectors, runner expects {n_ctrl} x {count}",
                info[2], info[3]
            ));
        }
        let total_out: usize = ctrls.iter().map(|c| c.n_out * count).sum();
        let outw = sim::words(&sim::parse_md(
            &sim.cmd_ok(&format!("md {out_addr:#x} {}", 2 * total_out))?,
            out_addr,
        )?);
        let vecw = sim::words(&sim::parse_md(
            &sim.cmd_ok(&format!("md {vec_addr:#x} {}", 2 * VEC_WORDS * count))?,
            vec_addr,
        )?);
        let host_vec: Vec<u16> = vectors.iter().flatten().map(|&w| w as u16).collect();
        if vecw != host_vec {
            errors.push(
                "PIL_VECTORS in the target differ from the host's vectors (seed/count mismatch?)"
                    .into(),
            );
        }

        let mut off = 0;
        for (slot, c) in ctrls.iter().enumerate() {
            let r = &mut res[slot];
            r.stack_bytes = info[4 + INFO_PER_CTRL * slot];
            r.state_bytes = info[4 + INFO_PER_CTRL * slot + 1];
            r.code_bytes = syms
                .iter()
                .find(|(n, _)| n.contains("step_once::<") && n.contains(c.type_name))
                .map(|(_, s)| s.size)
                .unwrap_or(0);
            if r.cycles.n != count {
                errors.push(format!(
                    "{}: {} steps measured, expected {count}",
                    c.name, r.cycles.n
                ));
            }
            let n = c.n_out * count;
            let target: Vec<i16> = outw[off..off + n].iter().map(|&w| w as i16).collect();
            off += n;
            let host = match std::panic::catch_unwind(|| (c.host)(vectors)) {
                Ok(h) => h,
                Err(_) => {
                    errors.push(format!("{}: the host run panicked (see above)", c.name));
                    continue;
                }
            };
            for (k, (t, h)) in target.iter().zip(&host).enumerate() {
                if t != h {
                    r.mismatches += 1;
                    if r.first_mismatch.is_none() {
                        let (i, j) = (k / c.n_out, k % c.n_out);
                        r.first_mismatch = Some(format!(
                            "vector {i} {:?} out[{j}]: target {t}, host {h}",
                            &vectors[i][..4]
                        ));
                    }
                }
            }
            if c.bit_exact && r.mismatches > 0 {
                errors.push(format!(
                    "{}: {} of {n} outputs differ from the host ({})",
                    c.name,
                    r.mismatches,
                    r.first_mismatch.as_deref().unwrap_or("")
                ));
            }
            if LAW_EXACT.contains(&c.name) || LAW_APPROX.contains(&c.name) {
                let bad = vectors
                    .iter()
                    .zip(&target)
                    .filter(|(x, t)| reference_law(x) != **t)
                    .count();
                r.law_mismatches = Some(bad);
                if LAW_EXACT.contains(&c.name) && bad > 0 {
                    errors.push(format!(
                        "{}: {bad} outputs differ from the independent reference law",
                        c.name
                    ));
                }
            }
        }
        Ok(VariantResult {
            variant,
            elf: elf.clone(),
            sections,
            classes,
            startup: startup.unwrap_or_default(),
            ctrls: res,
            sim_secs: 0.0,
            build_secs,
            errors,
        })
    })();
    let log = elf.with_extension("log");
    let _ = std::fs::write(&log, &sim.transcript);
    drop(sim);
    let mut r = result.map_err(|e| format!("{} (transcript: {})", e, log.display()))?;
    r.sim_secs = t1.elapsed().as_secs_f64();
    Ok(r)
}

fn report(args: &Args, ctrls: &[Ctrl], results: &[VariantResult], wall: f64) -> String {
    let mut s = String::new();
    let null = 0; // slot of standin::Null
    let _ = writeln!(
        s,
        "# MSP430 PIL report\n\nmspdebug simulator, {} vectors, seed {:#x}, firmware opt-level {}. Cycles are mspdebug's MCLK\n\
         cycles per controller step, net of the harness overhead (the `null` controller's mean, shown as its raw\n\
         count); instructions likewise. Stack: peak bytes of one step, return address included.\n",
        args.count,
        args.seed,
        args.opt_level.as_deref().unwrap_or("s (release profile)")
    );
    for r in results {
        let oh = r.ctrls[null].cycles.mean();
        let oh_i = r.ctrls[null].instrs.mean();
        let _ = writeln!(
            s,
            "## variant `{}` ({})\n",
            r.variant.name(),
            r.elf.display()
        );
        let _ = writeln!(
            s,
            "| controller | cycles/step mean | min | max | instr/step | cycles/instr | step code B | state B | stack B | vs host | vs ref law |"
        );
        let _ = writeln!(s, "|---|---:|---:|---:|---:|---:|---:|---:|---:|---|---|");
        for (c, cr) in ctrls.iter().zip(&r.ctrls) {
            let is_null = c.name == ctrls[null].name;
            let (mean, min, max, ins) = if is_null {
                (
                    cr.cycles.mean(),
                    cr.cycles.min as f64,
                    cr.cycles.max as f64,
                    cr.instrs.mean(),
                )
            } else {
                (
                    cr.cycles.mean() - oh,
                    cr.cycles.min as f64 - oh,
                    cr.cycles.max as f64 - oh,
                    cr.instrs.mean() - oh_i,
                )
            };
            let exact = if cr.mismatches == 0 {
                "bit-exact".to_string()
            } else {
                format!("{} differ", cr.mismatches)
            };
            let law = match cr.law_mismatches {
                None => "-".to_string(),
                Some(0) => "exact".to_string(),
                Some(n) => format!("{n}/{} differ", args.count),
            };
            let _ = writeln!(
                s,
                "| {}{} | {:.1} | {:.0} | {:.0} | {:.1} | {:.2} | {} | {} | {} | {} | {} |",
                c.name,
                if is_null { " (raw overhead)" } else { "" },
                mean,
                min,
                max,
                ins,
                if ins > 0.0 { mean / ins } else { 0.0 },
                cr.code_bytes,
                cr.state_bytes,
                cr.stack_bytes,
                exact,
                law
            );
        }
        let sec = |n: &str| r.sections.get(n).copied().unwrap_or(0);
        let _ = writeln!(
            s,
            "\nImage: .text {} B, .rodata {} B ({} B of it test vectors), .data {} B, .bss {} B (RAM {} B, {} B of it the output buffer).",
            sec(".text"),
            sec(".rodata"),
            args.count * VEC_WORDS * 2,
            sec(".data"),
            sec(".bss"),
            sec(".data") + sec(".bss"),
            ctrls
                .iter()
                .map(|c| c.n_out * args.count * 2)
                .sum::<usize>()
        );
        let classes: Vec<String> = r
            .classes
            .iter()
            .map(|(k, v)| format!("{k} {v} B"))
            .collect();
        let _ = writeln!(s, ".text by kind: {}.", classes.join(", "));
        let _ = writeln!(
            s,
            "Start-up to the first step (data/bss init, stack paint): {} cycles. Build {:.1} s, simulation {:.1} s.\n",
            r.startup.mclk, r.build_secs, r.sim_secs
        );
    }
    // Ratios.
    let idx = |n: &str| ctrls.iter().position(|c| c.name == n);
    let net = |r: &VariantResult, i: usize| r.ctrls[i].cycles.mean() - r.ctrls[0].cycles.mean();
    if let (Some(fx), Some(fw), Some(f32i), Some(fc)) = (
        idx("fixed"),
        idx("fixed_wide"),
        idx("f32"),
        idx("fixed_crate"),
    ) {
        let _ = writeln!(s, "## ratios (mean cycles per step)\n");
        let _ = writeln!(
            s,
            "| variant | f32 / fixed | fixed_crate / fixed | fixed_wide / fixed | f32 / fixed_wide |"
        );
        let _ = writeln!(s, "|---|---:|---:|---:|---:|");
        for r in results {
            let f = net(r, fx);
            let _ = writeln!(
                s,
                "| {} | {:.2} | {:.2} | {:.2} | {:.2} |",
                r.variant.name(),
                net(r, f32i) / f,
                net(r, fc) / f,
                net(r, fw) / f,
                net(r, f32i) / net(r, fw)
            );
        }
        if let (Some(soft), Some(hw)) = (
            results.iter().find(|r| r.variant == Variant::Soft),
            results.iter().find(|r| r.variant == Variant::HwMult),
        ) {
            let _ = writeln!(s, "\nsoft / hwmult cycles:");
            for (i, c) in ctrls.iter().enumerate().skip(1) {
                let _ = write!(s, " {} {:.2};", c.name, net(soft, i) / net(hw, i));
            }
            let _ = writeln!(s);
        }
    }
    let errors: Vec<&String> = results.iter().flat_map(|r| &r.errors).collect();
    let _ = writeln!(s, "\nTotal wall time {wall:.1} s.");
    // One check per variant (the run: status, vectors) and one per controller and
    // variant (steps measured, bit-exact with the host, reference law).
    let (mut passed, mut failed) = (0, 0);
    for r in results {
        let of = |name: &str| r.errors.iter().any(|e| e.starts_with(&format!("{name}: ")));
        let run_ok = r.errors.iter().all(|e| {
            !ctrls
                .iter()
                .any(|c| e.starts_with(&format!("{}: ", c.name)))
        });
        for ok in std::iter::once(run_ok).chain(ctrls.iter().map(|c| !of(c.name))) {
            if ok { passed += 1 } else { failed += 1 }
        }
    }
    let _ = writeln!(s, "pil: {passed} passed, {failed} failed");
    if errors.is_empty() {
        let _ = writeln!(s, "PIL: all checks passed.");
    } else {
        let _ = writeln!(s, "PIL: FAILED:");
        for e in errors {
            let _ = writeln!(s, "  - {e}");
        }
    }
    s
}

fn json(args: &Args, ctrls: &[Ctrl], results: &[VariantResult], wall: f64) -> String {
    let mut s = String::new();
    let _ = write!(
        s,
        "{{\"vectors\":{},\"seed\":{},\"opt_level\":\"{}\",\"wall_secs\":{wall:.2},\"variants\":[",
        args.count,
        args.seed,
        args.opt_level.as_deref().unwrap_or("s")
    );
    for (vi, r) in results.iter().enumerate() {
        let oh = r.ctrls[0].cycles.mean();
        let oh_i = r.ctrls[0].instrs.mean();
        let _ = write!(
            s,
            "{}{{\"variant\":\"{}\",\"build_secs\":{:.2},\"sim_secs\":{:.2},\"startup_cycles\":{},\"sections\":{{",
            if vi > 0 { "," } else { "" },
            r.variant.name(),
            r.build_secs,
            r.sim_secs,
            r.startup.mclk
        );
        let secs: Vec<String> = r
            .sections
            .iter()
            .map(|(k, v)| format!("\"{k}\":{v}"))
            .collect();
        let _ = write!(s, "{}}},\"text_by_kind\":{{", secs.join(","));
        let cls: Vec<String> = r
            .classes
            .iter()
            .map(|(k, v)| format!("\"{k}\":{v}"))
            .collect();
        let _ = write!(s, "{}}},\"controllers\":[", cls.join(","));
        for (i, (c, cr)) in ctrls.iter().zip(&r.ctrls).enumerate() {
            let _ = write!(
                s,
                "{}{{\"name\":\"{}\",\"raw_cycles_mean\":{:.2},\"cycles_mean\":{:.2},\"cycles_min\":{},\"cycles_max\":{},\"instructions_mean\":{:.2},\"code_bytes\":{},\"state_bytes\":{},\"stack_bytes\":{},\"host_mismatches\":{},\"law_mismatches\":{}}}",
                if i > 0 { "," } else { "" },
                c.name,
                cr.cycles.mean(),
                cr.cycles.mean() - if i == 0 { 0.0 } else { oh },
                cr.cycles.min,
                cr.cycles.max,
                cr.instrs.mean() - if i == 0 { 0.0 } else { oh_i },
                cr.code_bytes,
                cr.state_bytes,
                cr.stack_bytes,
                cr.mismatches,
                cr.law_mismatches
                    .map(|n| n.to_string())
                    .unwrap_or("null".into())
            );
        }
        let errs: Vec<String> = r.errors.iter().map(|e| format!("{e:?}")).collect();
        let _ = write!(s, "],\"errors\":[{}]}}", errs.join(","));
    }
    s.push_str("]}\n");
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
    let ctrls: Vec<Ctrl> = pil_controllers!(ctrl_list);
    let vectors: Vec<[i16; VEC_WORDS]> = (0..args.count)
        .map(|i| pil_vectors::vector(args.seed, i))
        .collect();
    let fail = |e: String| -> ! {
        eprintln!("pil-runner: error: {e}");
        std::process::exit(1);
    };
    let tools = elf::LlvmTools::find(&args.toolchain).unwrap_or_else(|e| fail(e));
    let mut results = Vec::new();
    for &v in &args.variants {
        results.push(run_variant(&args, v, &tools, &ctrls, &vectors).unwrap_or_else(|e| fail(e)));
    }
    let wall = t0.elapsed().as_secs_f64();
    print!("{}", report(&args, &ctrls, &results, wall));
    if let Some(p) = &args.json
        && let Err(e) = std::fs::write(p, json(&args, &ctrls, &results, wall))
    {
        fail(format!("writing {}: {e}", p.display()));
    }
    if results.iter().any(|r| !r.errors.is_empty()) {
        std::process::exit(1);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reference_law_matches_the_integer_standins_on_host() {
        // The host runs of the integer stand-ins must agree with the independent
        // reference (and so with each other) on many vectors, corner cases included.
        let vectors: Vec<[i16; VEC_WORDS]> = (0..2000).map(|i| pil_vectors::vector(7, i)).collect();
        let ctrls: Vec<Ctrl> = pil_controllers!(ctrl_list);
        for c in ctrls.iter().filter(|c| LAW_EXACT.contains(&c.name)) {
            let out = (c.host)(&vectors);
            for (x, u) in vectors.iter().zip(&out) {
                assert_eq!(*u, reference_law(x), "{} on {:?}", c.name, &x[..4]);
            }
        }
    }

    #[test]
    fn reference_law_corners() {
        let mut x = [0i16; VEC_WORDS];
        assert_eq!(reference_law(&x), 0);
        x[..4].copy_from_slice(&[i16::MAX, i16::MIN, i16::MAX, i16::MAX]);
        assert_eq!(reference_law(&x), standin::U_MIN);
        // -(K x) exactly -0.5 LSB rounds up to 0; +0.5 rounds up to 1.
        x[..4].copy_from_slice(&[0, 0, 0, 0]);
        assert_eq!(reference_law(&x), 0);
    }

    #[test]
    fn list_is_consistent() {
        let ctrls: Vec<Ctrl> = pil_controllers!(ctrl_list);
        assert_eq!(ctrls[0].name, "null");
        let mut names: Vec<_> = ctrls.iter().map(|c| c.name).collect();
        names.sort();
        names.dedup();
        assert_eq!(names.len(), ctrls.len(), "controller names must be unique");
        assert!(ctrls.iter().all(|c| c.n_out <= MAX_OUT));
    }

    #[test]
    fn seeds() {
        assert_eq!(parse_u64("0x10"), Some(16));
        assert_eq!(parse_u64("1_000"), Some(1000));
        assert_eq!(parse_u64("x"), None);
    }
}
