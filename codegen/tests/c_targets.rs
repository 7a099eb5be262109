//! The C backend on the 16-bit-`int` targets and under MISRA C:2012, with the tools
//! `scripts/install-c-tools.sh` installs. These tests are ignored by `cargo test`; run
//! them with `scripts/c-checks.sh` (which installs the tools, sets `TWSBR_C_TOOLS=1` and
//! passes `--ignored`). Each fails, never passes, when its tool is missing.
//!
//! - clang `--target=msp430` (16-bit `int`): the firmware's C and the module harness build
//!   with the host's warning flags and link (with rust-lld, and EABI helpers written in
//!   C) into an MSP430 image.
//! - avr-gcc for the ATmega2560 (16-bit `int`, an 8-bit CPU), run in simavr: every module,
//!   one image each (the tables of all of them exceed its 8 KiB of RAM), over
//!   [`AVR_MODULE_VECTORS`] test vectors, gives the interpreter's hash of every output and
//!   state word; a build with one constant changed is caught there too.
//! - The same for the `Balancer`: clang builds and links its harness for MSP430; avr-gcc
//!   runs it in simavr on an ATmega1284 (the ATmega2560's RAM cannot hold the tables of
//!   every module at once), under every pitch law, bit-exact with the Rust `Balancer`,
//!   and a build with one constant changed is caught.
//! - cppcheck's MISRA C:2012 addon: every finding is accepted with its reason
//!   ([`accepted_misra_finding`]: API macros and functions that only a caller's
//!   translation unit uses, and one member named like a function); any other fails.
//! - Code size of the modules (no harness) with the host `size`, `llvm-size` and `avr-size`.

mod c_common;

use std::path::Path;

use c_common::*;

/// Vectors per module on the AVR. The interpreter is the reference here; `twsbr pil --lang
/// c` runs the same C on the same AVR over 10^4 of the PIL's vectors per module against the
/// Rust firmware, so this check stays short (11 images per run, two runs).
const AVR_MODULE_VECTORS: u32 = 1000;

fn require_tools() {
    assert!(
        std::env::var("TWSBR_C_TOOLS").is_ok_and(|v| v == "1"),
        "these checks need the C tools: run scripts/c-checks.sh (it installs them and sets TWSBR_C_TOOLS=1)"
    );
}

fn require(directory: &Path, tool: &str) {
    let (ok, _, errors) = run(directory, tool, &["--version"]);
    assert!(
        ok,
        "{tool} is not installed ({errors}); run scripts/install-c-tools.sh"
    );
}

const MSP430_FLAGS: &[&str] = &["--target=msp430", "-O2", "-ffreestanding"];
const AVR_FLAGS: &[&str] = &["-mmcu=atmega2560", "-O2"];

fn compile(directory: &Path, compiler: &str, target: &[&str], extra: &[&str]) {
    let mut args: Vec<&str> = target.to_vec();
    args.extend(HOST_FLAGS);
    args.extend(extra);
    let (ok, _, errors) = run(directory, compiler, &args);
    assert!(ok, "{compiler} {args:?} fails:\n{errors}");
}

/// The rust-lld of the nightly toolchain (the PIL's linker).
fn lld(directory: &Path) -> String {
    let (ok, sysroot, errors) = run(directory, "rustc", &["+nightly", "--print", "sysroot"]);
    assert!(ok, "no nightly toolchain for rust-lld: {errors}");
    let path = format!(
        "{}/lib/rustlib/x86_64-unknown-linux-gnu/bin/gcc-ld/ld.lld",
        sysroot.trim()
    );
    assert!(Path::new(&path).exists(), "{path} is missing");
    path
}

/// Runs `elf` in simavr on `mcu`; the UART's text, cleaned of simavr's colours and the
/// '.' it ends each line with.
fn simavr_console(directory: &Path, mcu: &str, elf: &str) -> String {
    let (ok, _, console) = run(directory, "simavr", &["-m", mcu, "-f", "16000000", elf]);
    assert!(ok, "simavr {elf} failed:\n{console}");
    console
        .replace("\u{1b}[32m", "")
        .replace("\u{1b}[0m", "")
        .lines()
        .map(|line| format!("{}\n", line.trim_end_matches('.')))
        .collect()
}

/// Links `objects` into the MSP430 image `elf` with rust-lld and the harness's script.
fn link_msp430(directory: &Path, objects: &[String], extra: &[&str], elf: &str) {
    let linker = lld(directory);
    let mut args = vec!["-T", "msp430.ld"];
    args.extend(extra);
    args.extend(["-o", elf]);
    args.extend(objects.iter().map(String::as_str));
    let (ok, _, errors) = run(directory, &linker, &args);
    assert!(ok, "the MSP430 image {elf} does not link:\n{errors}");
}

/// `text` and `data` bytes of an object, as `size` (Berkeley format) prints them; on the
/// AVR the `const` tables are in `data` (copied to RAM at reset).
fn text_size(directory: &Path, tool: &str, object: &str) -> String {
    let (ok, output, errors) = run(directory, tool, &[object]);
    assert!(ok, "{tool} {object}: {errors}");
    let columns: Vec<u64> = output
        .lines()
        .nth(1)
        .map(|line| {
            line.split_whitespace()
                .take(2)
                .filter_map(|t| t.parse().ok())
                .collect()
        })
        .unwrap_or_default();
    match columns.as_slice() {
        [text, data] => format!("text {text} B, data {data} B"),
        _ => panic!("{tool} {object}: unexpected output {output}"),
    }
}

#[test]
#[ignore = "needs the C tools: scripts/c-checks.sh"]
fn the_c_builds_and_links_for_msp430_with_a_16_bit_int() {
    require_tools();
    let firmware = firmware();
    let directory = scratch("c_msp430");
    require(&directory, "clang");
    let stem = write_module_harness(&directory, &firmware.modules, None);
    let source = format!("{stem}.c");
    compile(
        &directory,
        "clang",
        MSP430_FLAGS,
        &["-c", &source, "-o", "library.o"],
    );
    for file in [
        source.as_str(),
        "modules.c",
        "module_harness.c",
        "msp430_main.c",
    ] {
        let object = file.replace(".c", ".harness.o");
        compile(
            &directory,
            "clang",
            MSP430_FLAGS,
            &["-DTWSBR_HARNESS", "-c", file, "-o", &object],
        );
    }
    let objects = [
        source.replace(".c", ".harness.o"),
        "modules.harness.o".into(),
        "module_harness.harness.o".into(),
        "msp430_main.harness.o".into(),
    ];
    link_msp430(&directory, &objects, &[], "harness.elf");
    println!(
        "msp430 (clang -O2): the library (the modules and the Balancer): {}; the linked module harness image: {}",
        text_size(&directory, "llvm-size", "library.o"),
        text_size(&directory, "llvm-size", "harness.elf")
    );
}

/// The AVR of the Balancer's image: the ATmega1284, whose 16 KiB of RAM hold the `const`
/// tables of every module (8.7 KB on the bundled robot; avr-gcc keeps them in `.data`,
/// copied to RAM at reset, and the ATmega2560's 8 KiB do not).
const AVR_BALANCER_MCU: &str = "atmega1284";

#[test]
#[ignore = "needs the C tools: scripts/c-checks.sh"]
fn the_c_balancer_builds_and_links_for_msp430_with_a_16_bit_int() {
    require_tools();
    let directory = scratch("c_msp430_balancer");
    require(&directory, "clang");
    let stem = write_balancer_harness(&directory, None, vectors());
    let source = format!("{stem}.c");
    let mut objects = Vec::new();
    for file in [source.as_str(), "balancer_harness.c", "msp430_main.c"] {
        let object = file.replace(".c", ".balancer.o");
        compile(
            &directory,
            "clang",
            MSP430_FLAGS,
            &[
                "-DBALANCER_HARNESS",
                "-ffunction-sections",
                "-fdata-sections",
                "-c",
                file,
                "-o",
                &object,
            ],
        );
        objects.push(object);
    }
    link_msp430(&directory, &objects, &["--gc-sections"], "balancer.elf");
    println!(
        "msp430 (clang -O2): the linked Balancer harness image: {}",
        text_size(&directory, "llvm-size", "balancer.elf")
    );
}

/// Builds the Balancer harness for the AVR (with `source` as the generated `.c`), runs it
/// in simavr over `count` vectors per law; the parsed report.
fn avr_balancer_report(directory: &Path, source: Option<&str>, count: u32) -> Vec<BalancerReport> {
    let stem = write_balancer_harness(directory, source, count);
    let library = format!("{stem}.c");
    let mcu = format!("-mmcu={AVR_BALANCER_MCU}");
    compile(
        directory,
        "avr-gcc",
        &[&mcu, "-O2"],
        &[
            "-ffunction-sections",
            "-fdata-sections",
            "-Wl,--gc-sections",
            "-DBALANCER_HARNESS",
            &library,
            "balancer_harness.c",
            "avr_main.c",
            "-o",
            "balancer.elf",
        ],
    );
    let console = simavr_console(directory, AVR_BALANCER_MCU, "balancer.elf");
    match parse_balancer_report(&console) {
        Some(reports) => reports,
        None => panic!("balancer.elf: incomplete report:\n{console}"),
    }
}

#[test]
#[ignore = "needs the C tools: scripts/c-checks.sh"]
fn the_c_balancer_is_bit_exact_on_avr_in_simavr_and_a_perturbed_build_is_caught() {
    require_tools();
    let count = vectors();
    let directory = scratch("c_avr_balancer");
    require(&directory, "avr-gcc");
    let expected = expected_balancer_reports(count);
    let parsed = avr_balancer_report(&directory, None, count);
    let problems = compare_balancer(&expected, &parsed, false);
    assert!(
        problems.is_empty(),
        "the C Balancer on AVR vs the Rust Balancer:\n{}",
        problems.join("\n")
    );
    for law in &parsed {
        println!(
            "avr ({AVR_BALANCER_MCU}): balancer law {}: {count} vectors bit-exact with the Rust Balancer (hash {:08x})",
            law.law, law.hash
        );
    }
    println!(
        "avr ({AVR_BALANCER_MCU}, avr-gcc -O2): the linked Balancer harness image: {}",
        text_size(&directory, "avr-size", "balancer.elf")
    );

    let (_, _, source) = c_files(firmware());
    let perturbed = perturbed_c_source(&source);
    let directory = scratch("c_avr_balancer_perturbed");
    let parsed = avr_balancer_report(&directory, Some(&perturbed), count);
    let problems = compare_balancer(&expected, &parsed, false);
    println!("perturbed build on avr: {}", problems.join("; "));
    assert_eq!(
        problems,
        vec![format!(
            "law 0: hash {:08x}, expected {:08x}",
            parsed[0].hash, expected[0].hash
        )],
        "exactly pole placement's hash differs"
    );
}

/// Builds one AVR image per module (with `source` as the generated `.c`) and runs each in
/// simavr; the parsed report of every module. The library, the harness and the main are
/// compiled once; each image adds its own vector table.
fn avr_reports(directory: &Path, source: Option<&str>) -> Vec<ParsedModule> {
    let firmware = firmware();
    let stem = write_module_harness(directory, &firmware.modules, source);
    let sections = ["-ffunction-sections", "-fdata-sections", "-DTWSBR_HARNESS"];
    let shared = [
        format!("{stem}.c"),
        "module_harness.c".into(),
        "avr_main.c".into(),
    ];
    let mut objects = Vec::new();
    for file in &shared {
        let object = format!("{file}.o");
        let mut extra = sections.to_vec();
        extra.extend(["-c", file, "-o", &object]);
        compile(directory, "avr-gcc", AVR_FLAGS, &extra);
        objects.push(object);
    }
    let mut parsed = Vec::new();
    for (index, module) in firmware.modules.iter().enumerate() {
        let name = &module.program().name;
        let table = format!("modules_{name}.c");
        write(
            directory,
            &table,
            &module_subset_table(&stem, &[(index, module)], AVR_MODULE_VECTORS),
        );
        let elf = format!("{name}.elf");
        let mut extra = sections.to_vec();
        extra.push("-Wl,--gc-sections");
        extra.extend(objects.iter().map(String::as_str));
        extra.extend([table.as_str(), "-o", &elf]);
        compile(directory, "avr-gcc", AVR_FLAGS, &extra);
        let console = simavr_console(directory, "atmega2560", &elf);
        match parse_report(&console) {
            Some(mut modules) => parsed.append(&mut modules),
            None => panic!("{elf}: incomplete report:\n{console}"),
        }
    }
    parsed
}

#[test]
#[ignore = "needs the C tools: scripts/c-checks.sh"]
fn the_c_modules_are_bit_exact_on_avr_in_simavr() {
    require_tools();
    let firmware = firmware();
    let directory = scratch("c_avr");
    require(&directory, "avr-gcc");
    let parsed = avr_reports(&directory, None);
    let expected = expected_reports(&firmware.modules, AVR_MODULE_VECTORS);
    let problems = compare(&expected, &parsed, false);
    assert!(
        problems.is_empty(),
        "C on AVR vs the interpreter:\n{}",
        problems.join("\n")
    );
    for module in &parsed {
        println!(
            "avr: {}: {} vectors bit-exact (hash {:08x})",
            module.name, module.count, module.hash
        );
    }
    let stem = c_files(firmware).0;
    let library = format!("{stem}.c");
    compile(
        &directory,
        "avr-gcc",
        AVR_FLAGS,
        &["-c", &library, "-o", "library.o"],
    );
    println!(
        "avr (avr-gcc -O2): the library (the modules and the Balancer): {}",
        text_size(&directory, "avr-size", "library.o")
    );
    let host = format!("{stem}.c");
    compile(&directory, "cc", &[], &["-O2", "-c", &host, "-o", "host.o"]);
    println!(
        "host (cc -O2): the library (the modules and the Balancer): {}",
        text_size(&directory, "size", "host.o")
    );
}

#[test]
#[ignore = "needs the C tools: scripts/c-checks.sh"]
fn a_c_build_with_one_constant_changed_is_caught_on_avr() {
    require_tools();
    let firmware = firmware();
    let (_, _, source) = c_files(firmware);
    let perturbed = perturbed_c_source(&source);
    let directory = scratch("c_avr_perturbed");
    let parsed = avr_reports(&directory, Some(&perturbed));
    let expected = expected_reports(&firmware.modules, AVR_MODULE_VECTORS);
    let problems = compare(&expected, &parsed, false);
    println!("{}", problems.join("\n"));
    assert_eq!(
        problems.len(),
        1,
        "exactly pole placement's hash differs: {problems:?}"
    );
    assert!(
        problems[0].starts_with("pole_placement: hash"),
        "{problems:?}"
    );
}

/// Why a MISRA finding on the generated C is accepted, or `None` if it is not. `rule` is
/// the rule's number, `code` the flagged line.
fn accepted_misra_finding(rule: &str, code: &str) -> Option<&'static str> {
    let code = code.trim();
    let defined_macro = code
        .strip_prefix("#define ")
        .and_then(|rest| rest.split_whitespace().next());
    let function = code
        .strip_prefix("void ")
        .and_then(|rest| rest.split('(').next());
    match rule {
        // The formats and the law count are the API's documentation for callers: the
        // library itself reads the formats through its constants.
        "2.5"
            if defined_macro.is_some_and(|m| m.ends_with("_FRAC") || m.ends_with("_LAW_COUNT")) =>
        {
            Some(
                "an API macro for callers (a field's format or the number of laws), unused inside the library",
            )
        }
        // Each module's init and step, and init_law, are API: a caller's translation
        // unit calls them, which cppcheck, seeing one unit, cannot know.
        "8.7"
            if function.is_some_and(|f| {
                f.ends_with("_init") || f.ends_with("_step") || f.ends_with("_init_law")
            }) =>
        {
            Some(
                "a public API function (called from the user's code, outside this translation unit)",
            )
        }
        // The module `kalman_init` (the filter's start-up) is a member of the Balancer's
        // struct, named like the function `kalman_init` (the `kalman` module's reset):
        // a member is in its struct's name space, so C cannot confuse the two.
        "5.8" if code.contains("kalman_init") => Some(
            "the Balancer's member `kalman_init` (the start-up module's state) and the function `kalman_init` (the filter's reset) share a name; a member lives in its struct's name space",
        ),
        _ => None,
    }
}

#[test]
#[ignore = "needs the C tools: scripts/c-checks.sh"]
fn cppcheck_misra_findings_are_each_accepted_with_a_reason() {
    require_tools();
    let firmware = firmware();
    let directory = scratch("c_misra");
    require(&directory, "cppcheck");
    let (stem, header, source) = c_files(firmware);
    write(&directory, &format!("{stem}.h"), &header);
    write(&directory, &format!("{stem}.c"), &source);
    write(
        &directory,
        codegen::emit::c::RUNTIME_FILE,
        codegen::emit::c::RUNTIME_HEADER,
    );
    let library = format!("{stem}.c");
    let (ok, _, findings) = run(
        &directory,
        "cppcheck",
        &["--addon=misra", "--quiet", "--std=c99", "-I.", &library],
    );
    assert!(ok, "cppcheck failed:\n{findings}");
    let lines: Vec<&str> = findings.lines().collect();
    let mut unexpected = Vec::new();
    let mut accepted: std::collections::BTreeMap<(String, &str), Vec<String>> =
        std::collections::BTreeMap::new();
    for (k, line) in lines.iter().enumerate() {
        let Some(rule) = line.split("[misra-c2012-").nth(1) else {
            continue;
        };
        let rule = rule.trim_end_matches(']');
        let code = lines.get(k + 1).copied().unwrap_or("");
        match accepted_misra_finding(rule, code) {
            Some(reason) => accepted
                .entry((rule.to_string(), reason))
                .or_default()
                .push(code.trim().to_string()),
            None => unexpected.push(format!("{line}\n    {code}")),
        }
    }
    let total: usize = accepted.values().map(Vec::len).sum();
    println!("cppcheck --addon=misra: {total} findings, each accepted with its reason:");
    for ((rule, reason), codes) in &accepted {
        println!("  rule {rule} ({} findings): {reason}", codes.len());
        for code in codes {
            println!("      {code}");
        }
    }
    assert!(
        unexpected.is_empty(),
        "MISRA findings without a reason:\n{}",
        unexpected.join("\n")
    );
    assert!(
        total > 0 || !findings.contains("misra"),
        "the addon did not run:\n{findings}"
    );
}
