//! Shared support for the C backend's tests: the bundled firmware as C, the harness files
//! written into a scratch directory, the vector generator of `tests/c/vectors.h` mirrored
//! in Rust, the interpreter's expected report, and running compilers and simulators.
#![allow(dead_code)]

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

use codegen::emit::c;
use codegen::fixed::{CompiledModule, Format};
use codegen::generate::GeneratedFirmware;

/// Vectors per module (`TWSBR_C_VECTORS`, default 10 000).
pub fn vectors() -> u32 {
    std::env::var("TWSBR_C_VECTORS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(10_000)
}

/// The host compiler's warning flags the C must pass.
pub const HOST_FLAGS: &[&str] = &[
    "-std=c99",
    "-Wall",
    "-Wextra",
    "-Wconversion",
    "-Wsign-conversion",
    "-pedantic",
    "-Werror",
];

/// What the C of a firmware is made from.
pub struct Firmware {
    /// The robot's name.
    pub robot: String,
    /// The spec's path.
    pub spec_path: String,
    /// The spec's SHA-256.
    pub spec_sha256: String,
    /// The compiled modules.
    pub modules: Vec<CompiledModule>,
    /// How the Balancer wires them.
    pub wiring: codegen::balancer::Wiring,
}

/// The bundled robot's firmware, generated once per test binary.
pub fn firmware() -> &'static Firmware {
    static FIRMWARE: OnceLock<Firmware> = OnceLock::new();
    FIRMWARE.get_or_init(|| {
        let spec = match model_spec::Spec::bundled() {
            Ok(spec) => spec,
            Err(diagnostics) => panic!("bundled spec:\n{diagnostics}"),
        };
        let generated: GeneratedFirmware = match codegen::generate::generate(&spec) {
            Ok(firmware) => firmware,
            Err(error) => panic!("generate: {error}"),
        };
        Firmware {
            robot: generated.robot,
            spec_path: generated.spec_path,
            spec_sha256: generated.spec_sha256,
            modules: generated.modules,
            wiring: generated.wiring,
        }
    })
}

/// The C pair of the firmware: (file stem, header, source).
pub fn c_files(firmware: &Firmware) -> (String, String, String) {
    let provenance = c::Provenance {
        robot: &firmware.robot,
        spec_path: &firmware.spec_path,
        spec_sha256: &firmware.spec_sha256,
    };
    (
        c::file_stem(&firmware.robot),
        c::header(&provenance, &firmware.modules, &firmware.wiring),
        c::source(&provenance, &firmware.modules, &firmware.wiring),
    )
}

/// A fresh scratch directory under the test target directory.
pub fn scratch(name: &str) -> PathBuf {
    let directory = Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&directory);
    if let Err(error) = std::fs::create_dir_all(&directory) {
        panic!("{}: {error}", directory.display());
    }
    directory
}

/// Writes `text` to `directory/name`.
pub fn write(directory: &Path, name: &str, text: &str) {
    if let Err(error) = std::fs::write(directory.join(name), text) {
        panic!("{name}: {error}");
    }
}

/// The committed harness files (`tests/c/`), by name.
pub fn harness_file(name: &str) -> String {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/c")
        .join(name);
    match std::fs::read_to_string(&path) {
        Ok(text) => text,
        Err(error) => panic!("{}: {error}", path.display()),
    }
}

/// Writes the firmware's C (with `source` in place of the generated `.c` when given), the
/// runtime, the harness and its module table; returns the file stem.
pub fn write_module_harness(
    directory: &Path,
    modules: &[CompiledModule],
    source: Option<&str>,
) -> String {
    let firmware = firmware();
    let (stem, header, generated_source) = c_files(firmware);
    write(directory, &format!("{stem}.h"), &header);
    write(
        directory,
        &format!("{stem}.c"),
        source.unwrap_or(&generated_source),
    );
    write(directory, c::RUNTIME_FILE, c::RUNTIME_HEADER);
    for name in [
        "vectors.h",
        "report_text.h",
        "module_harness.h",
        "module_harness.c",
        "host_main.c",
        "avr_main.c",
        "msp430_main.c",
        "msp430.ld",
        "fx_harness.c",
    ] {
        write(directory, name, &harness_file(name));
    }
    write(
        directory,
        "modules.c",
        &module_table(&stem, modules, vectors()),
    );
    stem
}

/// Runs a command in `directory`: (success, stdout, stderr).
pub fn run(directory: &Path, program: &str, args: &[&str]) -> (bool, String, String) {
    match Command::new(program)
        .args(args)
        .current_dir(directory)
        .output()
    {
        Ok(output) => (
            output.status.success(),
            String::from_utf8_lossy(&output.stdout).into_owned(),
            String::from_utf8_lossy(&output.stderr).into_owned(),
        ),
        Err(error) => (
            false,
            String::new(),
            format!("cannot run {program}: {error}"),
        ),
    }
}

/// The range of one word: declared raw range and the type's rails, as 32-bit patterns.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct WordRange {
    /// Smallest declared raw value.
    pub lo: i32,
    /// Largest declared raw value.
    pub hi: i32,
    /// Smallest value of the type.
    pub rail_lo: i32,
    /// Largest value of the type.
    pub rail_hi: i32,
}

impl WordRange {
    /// The declared raw range `lo..=hi` of a word of `format`.
    pub fn new(format: Format, lo: i64, hi: i64) -> WordRange {
        let (rail_lo, rail_hi) = match (format.signed, format.bits) {
            (true, 16) => (i32::from(i16::MIN), i32::from(i16::MAX)),
            (false, 16) => (0, i32::from(u16::MAX)),
            (true, _) => (i32::MIN, i32::MAX),
            (false, _) => (0, -1),
        };
        WordRange {
            lo: lo as i32,
            hi: hi as i32,
            rail_lo,
            rail_hi,
        }
    }

    /// Corner `digit`: declared lo, declared hi, rail lo, rail hi.
    pub fn corner(self, digit: u32) -> i32 {
        match digit {
            0 => self.lo,
            1 => self.hi,
            2 => self.rail_lo,
            _ => self.rail_hi,
        }
    }
}

/// `vector_rng` of `vectors.h`.
pub struct VectorRng(u32);

impl VectorRng {
    /// `vector_rng_new`.
    pub fn new(seed: u32) -> VectorRng {
        VectorRng(if seed == 0 { 0x9E37_79B9 } else { seed })
    }

    /// `vector_next`.
    pub fn next_bits(&mut self) -> u32 {
        let mut x = self.0;
        x ^= x << 13;
        x ^= x >> 17;
        x ^= x << 5;
        self.0 = x;
        x
    }

    /// `vector_word`.
    pub fn word(&mut self, range: WordRange) -> i32 {
        let lo = range.lo as u32;
        let span = (range.hi as u32).wrapping_sub(lo);
        let h = self.next_bits();
        if h & 7 == 0 {
            let k = ((h >> 3) & 0xFF) % 7;
            match k {
                0..=3 => range.corner(k),
                4 if range.lo == range.rail_lo => range.lo,
                4 => lo.wrapping_sub(1) as i32,
                5 if range.hi == range.rail_hi => range.hi,
                5 => (range.hi as u32).wrapping_add(1) as i32,
                _ => lo.wrapping_add(span / 2) as i32,
            }
        } else {
            let r = self.next_bits();
            let offset = if span == u32::MAX { r } else { r % (span + 1) };
            lo.wrapping_add(offset) as i32
        }
    }
}

/// `vector_hash`: FNV-1a over the word's bytes, low byte first.
pub fn hash(mut h: u32, word: i32) -> u32 {
    let mut bits = word as u32;
    for _ in 0..4 {
        h ^= bits & 0xFF;
        h = h.wrapping_mul(16_777_619);
        bits >>= 8;
    }
    h
}

/// The FNV-1a offset basis.
pub const HASH_START: u32 = 0x811C_9DC5;

/// The seed of module `index`.
pub fn seed(index: usize) -> u32 {
    0x2011_B0B0 ^ (index as u32 + 1).wrapping_mul(0x9E37_79B9)
}

fn input_ranges(module: &CompiledModule) -> Vec<WordRange> {
    module
        .inputs()
        .iter()
        .map(|i| WordRange::new(i.format, i.raw_min, i.raw_max))
        .collect()
}

fn state_ranges(module: &CompiledModule) -> Vec<WordRange> {
    module
        .states()
        .iter()
        .map(|s| WordRange::new(s.format, i64::from(s.raw_min), i64::from(s.raw_max)))
        .collect()
}

/// The report one module should give: its per-vector words and its hash.
pub struct ModuleReport {
    /// The module's name.
    pub name: String,
    /// Per vector: the output words then the state words.
    pub words: Vec<Vec<i32>>,
    /// The hash of all of them.
    pub hash: u32,
}

/// What `harness_run` reports for `module` (index `index`), computed by the interpreter.
pub fn expected_report(index: usize, module: &CompiledModule, count: u32) -> ModuleReport {
    let inputs = input_ranges(module);
    let states = state_ranges(module);
    let mut rng = VectorRng::new(seed(index));
    let mut state = module.initial_states();
    let corners: u32 = 1 << (2 * inputs.len().min(5));
    let mut words = Vec::with_capacity(count as usize);
    let mut h = HASH_START;
    for v in 0..count {
        if v % 64 == 63 {
            for (j, range) in states.iter().enumerate() {
                state[j] = rng.word(*range);
            }
        }
        let vector: Vec<i32> = inputs
            .iter()
            .enumerate()
            .map(|(j, range)| {
                if v < corners && j < 5 {
                    range.corner((v >> (2 * j)) & 3)
                } else {
                    rng.word(*range)
                }
            })
            .collect();
        let outputs = module.run(&mut state, &vector);
        let line: Vec<i32> = outputs.iter().chain(&state).copied().collect();
        for &w in &line {
            h = hash(h, w);
        }
        words.push(line);
    }
    ModuleReport {
        name: module.program().name.clone(),
        words,
        hash: h,
    }
}

fn c_int32(value: i32) -> String {
    if value == i32::MIN {
        "(-2147483647 - 1)".to_string()
    } else {
        value.to_string()
    }
}

fn c_ranges(ranges: &[WordRange]) -> String {
    let entries: Vec<String> = ranges
        .iter()
        .map(|r| {
            format!(
                "{{{}, {}, {}, {}}}",
                c_int32(r.lo),
                c_int32(r.hi),
                c_int32(r.rail_lo),
                c_int32(r.rail_hi)
            )
        })
        .collect();
    entries.join(", ")
}

/// `modules.c`: the harness's table of every module.
pub fn module_table(stem: &str, modules: &[CompiledModule], count: u32) -> String {
    let all: Vec<(usize, &CompiledModule)> = modules.iter().enumerate().collect();
    module_subset_table(stem, &all, count)
}

/// The harness's table of some modules, each with its index in the firmware (its seed).
pub fn module_subset_table(stem: &str, modules: &[(usize, &CompiledModule)], count: u32) -> String {
    let mut text = format!(
        "/* The module table of the C harness, written by the Rust test. */\n#include \"{stem}.h\"\n#include \"module_harness.h\"\n\n"
    );
    let mut entries = Vec::new();
    for &(index, module) in modules {
        let name = &module.program().name;
        let states = state_ranges(module);
        let inputs = input_ranges(module);
        let table = |kind: &str, ranges: &[WordRange], text: &mut String| -> String {
            if ranges.is_empty() {
                "(const word_range *)0".to_string()
            } else {
                let _ = writeln!(
                    text,
                    "static const word_range harness_{name}_{kind}[{}] = {{{}}};",
                    ranges.len(),
                    c_ranges(ranges)
                );
                format!("harness_{name}_{kind}")
            }
        };
        let state_table = table("states", &states, &mut text);
        let input_table = table("inputs", &inputs, &mut text);
        let initial = if states.is_empty() {
            "(const int32_t *)0".to_string()
        } else {
            let values: Vec<String> = module.initial_states().into_iter().map(c_int32).collect();
            let _ = writeln!(
                text,
                "static const int32_t harness_{name}_initial[{}] = {{{}}};",
                values.len(),
                values.join(", ")
            );
            format!("harness_{name}_initial")
        };
        entries.push(format!(
            "    {{\"{name}\", {name}_step_words, {}u, {}u, {}u, {state_table}, {input_table}, {initial}, {}u}}",
            states.len(),
            inputs.len(),
            module.outputs().len(),
            seed(index)
        ));
    }
    let _ = writeln!(
        text,
        "\nconst harness_module harness_modules[] = {{\n{}\n}};\nconst uint16_t harness_module_count = {}u;\nconst uint32_t harness_vectors = {count}u;",
        entries.join(",\n"),
        modules.len()
    );
    text
}

/// One module's part of a harness report: `(name, count, hash, per-vector words)`.
pub struct ParsedModule {
    /// The module's name.
    pub name: String,
    /// Vectors run.
    pub count: u32,
    /// The hash of every output and state word.
    pub hash: u32,
    /// Per vector (when printed).
    pub words: Vec<Vec<i32>>,
}

/// Parses a harness report; `None` when it is not complete (no `END`).
pub fn parse_report(text: &str) -> Option<Vec<ParsedModule>> {
    let mut modules = Vec::new();
    let mut words = Vec::new();
    let mut ended = false;
    for line in text.lines() {
        let line = line.trim();
        if let Some(rest) = line.strip_prefix("V") {
            words.push(
                rest.split_whitespace()
                    .map(|w| w.parse().unwrap_or(i32::MIN))
                    .collect(),
            );
        } else if let Some(rest) = line.strip_prefix("M ") {
            let fields: Vec<&str> = rest.split_whitespace().collect();
            if fields.len() != 3 {
                return None;
            }
            modules.push(ParsedModule {
                name: fields[0].to_string(),
                count: fields[1].parse().ok()?,
                hash: fields[2].parse::<i64>().ok()? as u32,
                words: std::mem::take(&mut words),
            });
        } else if line == "END" {
            ended = true;
        }
    }
    ended.then_some(modules)
}

/// Compares a report with the interpreter's; the messages of every difference (empty when
/// bit-exact). With `per_vector`, the per-vector words must be there and equal too.
pub fn compare(expected: &[ModuleReport], got: &[ParsedModule], per_vector: bool) -> Vec<String> {
    let mut problems = Vec::new();
    if expected.len() != got.len() {
        problems.push(format!(
            "{} modules reported, {} expected",
            got.len(),
            expected.len()
        ));
    }
    for (want, have) in expected.iter().zip(got) {
        if want.name != have.name {
            problems.push(format!("module {} reported as {}", want.name, have.name));
            continue;
        }
        if have.count as usize != want.words.len() {
            problems.push(format!("{}: {} vectors run", want.name, have.count));
        }
        if have.hash != want.hash {
            problems.push(format!(
                "{}: hash {:08x}, interpreter {:08x}",
                want.name, have.hash, want.hash
            ));
        }
        if per_vector {
            match want.words.iter().zip(&have.words).position(|(a, b)| a != b) {
                Some(v) => problems.push(format!(
                    "{}: vector {v} differs: C {:?}, interpreter {:?}",
                    want.name, have.words[v], want.words[v]
                )),
                None if have.words.len() != want.words.len() => problems.push(format!(
                    "{}: {} vectors printed",
                    want.name,
                    have.words.len()
                )),
                None => {}
            }
        }
    }
    problems
}

/// The interpreter's reports of every module.
pub fn expected_reports(modules: &[CompiledModule], count: u32) -> Vec<ModuleReport> {
    modules
        .iter()
        .enumerate()
        .map(|(index, module)| expected_report(index, module, count))
        .collect()
}

/// The seed of the Balancer harness's law `law` (`balancer_seed` of `balancer_harness.h`).
pub fn balancer_seed(law: usize) -> u32 {
    0xBA1A_2011 ^ (law as u32 + 1).wrapping_mul(0x9E37_79B9)
}

/// The declared ranges of the gyro and accelerometer codes (the Kalman filter's inputs).
fn reading_ranges(firmware: &Firmware) -> [WordRange; 3] {
    let kalman = firmware
        .modules
        .iter()
        .find(|m| m.program().name == "kalman")
        .unwrap_or_else(|| panic!("the firmware has no kalman module"));
    ["gyro_code", "accel_x_code", "accel_z_code"].map(|name| {
        kalman
            .inputs()
            .iter()
            .find(|i| i.name == name)
            .map(|i| WordRange::new(i.format, i.raw_min, i.raw_max))
            .unwrap_or_else(|| panic!("kalman has no input {name}"))
    })
}

/// The full range of an `i16` word.
const FULL_WORD: WordRange = WordRange {
    lo: i16::MIN as i32,
    hi: i16::MAX as i32,
    rail_lo: i16::MIN as i32,
    rail_hi: i16::MAX as i32,
};

/// Writes the module harness (see [`write_module_harness`]), the Balancer harness and its
/// `balancer_api.h` for the bundled firmware; returns the file stem.
pub fn write_balancer_harness(directory: &Path, source: Option<&str>, count: u32) -> String {
    let firmware = firmware();
    let stem = write_module_harness(directory, &firmware.modules, source);
    for name in ["balancer_harness.h", "balancer_harness.c"] {
        write(directory, name, &harness_file(name));
    }
    let names = codegen::balancer::c::CNames::new(&stem, &firmware.wiring);
    let counter = if firmware.wiring.counters.register_bits() == 16 {
        "((uint16_t)((uint32_t)(w) & 0xFFFFu))"
    } else {
        "((uint32_t)(w))"
    };
    let ranges: Vec<String> = reading_ranges(firmware)
        .iter()
        .map(|r| format!("{{ {}, {}, {}, {} }}", r.lo, r.hi, r.rail_lo, r.rail_hi))
        .collect();
    let mut api = format!(
        "/* The Balancer of `{stem}` under the harness's names (written by the Rust test). */\n\
         #ifndef TWSBR_BALANCER_API_H\n#define TWSBR_BALANCER_API_H\n#include \"{stem}.h\"\n\
         #include \"vectors.h\"\n"
    );
    for (alias, item) in [
        ("ROBOT_BALANCER", names.item("balancer")),
        ("ROBOT_READINGS", names.item("readings")),
        ("ROBOT_TORQUES", names.item("torques")),
        ("ROBOT_COMMAND", names.item("command")),
        ("ROBOT_LAW", names.item("pitch_law")),
        ("ROBOT_INIT_LAW", names.item("init_law")),
        ("ROBOT_SET_COMMAND", names.item("set_command")),
        ("ROBOT_STEP", names.item("step")),
        ("ROBOT_LAW_COUNT", names.constant("LAW_COUNT")),
    ] {
        let _ = writeln!(api, "#define {alias} {item}");
    }
    let _ = writeln!(api, "#define ROBOT_OPERATION(name) {}_##name", names.upper);
    let _ = writeln!(api, "#define ROBOT_COUNTER(w) {counter}");
    let _ = writeln!(
        api,
        "#define ROBOT_POSITION(w) (({})(w))",
        c::c_type(firmware.wiring.x)
    );
    let _ = writeln!(api, "#define BALANCER_VECTORS {count}u");
    let _ = writeln!(
        api,
        "static const word_range balancer_reading_ranges[3] = {{ {} }};\n#endif",
        ranges.join(", ")
    );
    write(directory, "balancer_api.h", &api);
    stem
}

/// What the Balancer harness reports for one law.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct BalancerReport {
    /// The law's index (its enumerator's value).
    pub law: usize,
    /// Per vector: the left and right torques.
    pub torques: Vec<[i32; 2]>,
    /// The hash of all of them.
    pub hash: u32,
}

/// The Rust `Balancer` of the bundled firmware (the `generated` crate) on the harness's
/// stream: what the C must report.
pub fn expected_balancer_reports(count: u32) -> Vec<BalancerReport> {
    use generated::balancer::{Balancer, Command, PitchLaw, SensorReadings};
    let firmware = firmware();
    let ranges = reading_ranges(firmware);
    firmware
        .wiring
        .laws
        .iter()
        .enumerate()
        .map(|(law, wiring)| {
            let pitch_law = match wiring.variant {
                "PolePlacement" => PitchLaw::PolePlacement,
                "Pid" => PitchLaw::Pid,
                "Backstepping" => PitchLaw::Backstepping,
                "SlidingMode" => PitchLaw::SlidingMode,
                other => panic!("the bundled firmware has no law {other}"),
            };
            let mut balancer = Balancer::new(pitch_law);
            let mut rng = VectorRng::new(balancer_seed(law));
            let mut hash = HASH_START;
            let mut torques = Vec::with_capacity(count as usize);
            for _ in 0..count {
                let readings = SensorReadings {
                    gyro: rng.word(ranges[0]) as u16,
                    accel_x: rng.word(ranges[1]) as u16,
                    accel_z: rng.word(ranges[2]) as u16,
                    // A `u16` register takes the low bits, a `u32` the sign-extended word.
                    encoder_left: rng.word(FULL_WORD) as _,
                    encoder_right: rng.word(FULL_WORD) as _,
                };
                let word = rng.word(FULL_WORD) as u32 & 0xFFFF;
                let argument = rng.word(FULL_WORD) as i16;
                if word & 0x3F == 0 {
                    balancer.command(match (word >> 6) % 6 {
                        0 => Command::Balance,
                        1 => Command::Forward { lean: argument },
                        2 => Command::Backward { lean: argument },
                        3 => Command::TurnLeft { rate: argument },
                        4 => Command::TurnRight { rate: argument },
                        _ => Command::GoTo { x: argument as _ },
                    });
                }
                let out = balancer.step(&readings);
                let pair = [i32::from(out.left), i32::from(out.right)];
                hash = hash_words(hash, &pair);
                torques.push(pair);
            }
            BalancerReport { law, torques, hash }
        })
        .collect()
}

fn hash_words(mut h: u32, words: &[i32]) -> u32 {
    for &word in words {
        h = hash(h, word);
    }
    h
}

/// The Balancer harness's report, parsed: per law, the torques (with
/// HARNESS_PRINT_WORDS) and the hash; `None` if it is incomplete.
pub fn parse_balancer_report(text: &str) -> Option<Vec<BalancerReport>> {
    let mut reports = Vec::new();
    let mut torques = Vec::new();
    for line in text.lines() {
        let fields: Vec<&str> = line.split_whitespace().collect();
        match fields.as_slice() {
            ["V", left, right] => torques.push([left.parse().ok()?, right.parse().ok()?]),
            ["B", law, _count, hash] => {
                reports.push(BalancerReport {
                    law: law.parse().ok()?,
                    torques: std::mem::take(&mut torques),
                    hash: hash.parse::<i32>().ok()? as u32,
                });
            }
            ["END"] => return Some(reports),
            _ => {}
        }
    }
    None
}

/// The differences between the expected and the reported Balancer runs (every torque
/// when `per_vector`, else the hashes and counts).
pub fn compare_balancer(
    expected: &[BalancerReport],
    got: &[BalancerReport],
    per_vector: bool,
) -> Vec<String> {
    let mut problems = Vec::new();
    if expected.len() != got.len() {
        problems.push(format!(
            "{} laws reported, {} expected",
            got.len(),
            expected.len()
        ));
    }
    for (e, g) in expected.iter().zip(got) {
        if per_vector
            && let Some(v) = (0..e.torques.len()).find(|&v| e.torques.get(v) != g.torques.get(v))
        {
            problems.push(format!(
                "law {}: vector {v}: torques {:?}, expected {:?}",
                e.law,
                g.torques.get(v),
                e.torques[v]
            ));
        }
        if e.hash != g.hash {
            problems.push(format!(
                "law {}: hash {:08x}, expected {:08x}",
                e.law, g.hash, e.hash
            ));
        }
    }
    problems
}

/// The constant the perturbed builds change: pole placement's pitch gain (16 or 32 bits,
/// as the formats chose).
pub const PERTURBED_MARKER: &str = " POLE_PLACEMENT_K_THETA = ";

/// The generated C `source` with pole placement's pitch gain 1 % off.
pub fn perturbed_c_source(source: &str) -> String {
    let Some(start) = source
        .find(PERTURBED_MARKER)
        .map(|i| i + PERTURBED_MARKER.len())
    else {
        panic!("{PERTURBED_MARKER} not in the generated C")
    };
    let end = start + source[start..].find(';').unwrap_or(0);
    let value: i64 = source[start..end].parse().unwrap_or(0);
    let perturbed = format!(
        "{}{}{}",
        &source[..start],
        value + value / 100,
        &source[end..]
    );
    assert_ne!(perturbed, source);
    perturbed
}

/// Builds `sources` with the host compiler's warning flags (and `defines`) into `program`,
/// runs it; its standard output.
pub fn host_run(directory: &Path, defines: &[&str], sources: &[&str], program: &str) -> String {
    let mut args: Vec<&str> = HOST_FLAGS.to_vec();
    args.push("-O2");
    args.extend(defines);
    args.extend(sources);
    args.extend(["-o", program]);
    let (ok, _, errors) = run(directory, "cc", &args);
    assert!(
        ok,
        "{sources:?} do not build with the host flags:\n{errors}"
    );
    let (ok, report, errors) = run(directory, &format!("./{program}"), &[]);
    assert!(ok, "{program} failed:\n{errors}");
    report
}
