//! The C backend on the 16-bit-`int` targets and under MISRA C:2012, with the tools
//! `scripts/install-c-tools.sh` installs. These tests are ignored by `cargo test`; run
//! them with `scripts/c-checks.sh` (which installs the tools, sets `TWSBR_C_TOOLS=1` and
//! passes `--ignored`). Each fails, never passes, when its tool is missing.
//!
//! - clang `--target=msp430` (16-bit `int`): the firmware's C and the module harness build
//!   with the host's warning flags and link (with rust-lld, and EABI helpers written in
//!   C) into an MSP430 image.
//! - avr-gcc for the ATmega2560 (16-bit `int`, an 8-bit CPU), run in simavr: every module,
//!   one image each (the tables of all of them exceed its 8 KiB of RAM), over its test
//!   vectors, gives the interpreter's hash of every output and state word; a build with
//!   one constant changed is caught there too.
//! - cppcheck's MISRA C:2012 addon: the only findings are rule 2.5 (unused macro) on the
//!   `_FRAC` macros, which are the API's format documentation for callers.
//! - Code size of the modules (no harness) with the host `size`, `llvm-size` and `avr-size`.

mod c_common;

use std::path::Path;

use c_common::*;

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
    let linker = lld(&directory);
    let objects = [
        source.replace(".c", ".harness.o"),
        "modules.harness.o".into(),
        "module_harness.harness.o".into(),
        "msp430_main.harness.o".into(),
    ];
    let mut args = vec!["-T", "msp430.ld", "-o", "harness.elf"];
    args.extend(objects.iter().map(String::as_str));
    let (ok, _, errors) = run(&directory, &linker, &args);
    assert!(ok, "the MSP430 image does not link:\n{errors}");
    println!(
        "msp430 (clang -O2): the modules: {}; the linked harness image: {}",
        text_size(&directory, "llvm-size", "library.o"),
        text_size(&directory, "llvm-size", "harness.elf")
    );
}

/// Builds one AVR image per module (with `source` as the generated `.c`) and runs each in
/// simavr; the parsed report of every module.
fn avr_reports(directory: &Path, source: Option<&str>) -> Vec<ParsedModule> {
    let firmware = firmware();
    let stem = write_module_harness(directory, &firmware.modules, source);
    let mut parsed = Vec::new();
    for (index, module) in firmware.modules.iter().enumerate() {
        let name = &module.program().name;
        let table = format!("modules_{name}.c");
        write(
            directory,
            &table,
            &module_subset_table(&stem, &[(index, module)], vectors()),
        );
        let elf = format!("{name}.elf");
        let library = format!("{stem}.c");
        compile(
            directory,
            "avr-gcc",
            AVR_FLAGS,
            &[
                "-ffunction-sections",
                "-fdata-sections",
                "-Wl,--gc-sections",
                "-DTWSBR_HARNESS",
                &library,
                &table,
                "module_harness.c",
                "avr_main.c",
                "-o",
                &elf,
            ],
        );
        let (ok, _, console) = run(
            directory,
            "simavr",
            &["-m", "atmega2560", "-f", "16000000", &elf],
        );
        assert!(ok, "simavr {elf} failed:\n{console}");
        // simavr prints the UART's lines in colour, each ending in '.'.
        let cleaned: String = console
            .replace("\u{1b}[32m", "")
            .replace("\u{1b}[0m", "")
            .lines()
            .map(|line| format!("{}\n", line.trim_end_matches('.')))
            .collect();
        match parse_report(&cleaned) {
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
    let expected = expected_reports(&firmware.modules, vectors());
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
        "avr (avr-gcc -O2): the modules: {}",
        text_size(&directory, "avr-size", "library.o")
    );
    let host = format!("{stem}.c");
    compile(&directory, "cc", &[], &["-O2", "-c", &host, "-o", "host.o"]);
    println!(
        "host (cc -O2): the modules: {}",
        text_size(&directory, "size", "host.o")
    );
}

#[test]
#[ignore = "needs the C tools: scripts/c-checks.sh"]
fn a_c_build_with_one_constant_changed_is_caught_on_avr() {
    require_tools();
    let firmware = firmware();
    let (_, _, source) = c_files(firmware);
    let marker = "static const int32_t POLE_PLACEMENT_K_THETA = ";
    let Some(start) = source.find(marker).map(|i| i + marker.len()) else {
        panic!("{marker} not in the generated C")
    };
    let end = start + source[start..].find(';').unwrap_or(0);
    let value: i64 = source[start..end].parse().unwrap_or(0);
    let perturbed = format!(
        "{}{}{}",
        &source[..start],
        value + value / 100,
        &source[end..]
    );
    let directory = scratch("c_avr_perturbed");
    let parsed = avr_reports(&directory, Some(&perturbed));
    let expected = expected_reports(&firmware.modules, vectors());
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

#[test]
#[ignore = "needs the C tools: scripts/c-checks.sh"]
fn cppcheck_misra_finds_only_the_unused_frac_macros() {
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
    let mut frac_macros = 0;
    for (k, line) in lines.iter().enumerate() {
        let Some(rule) = line.split("[misra-c2012-").nth(1) else {
            continue;
        };
        let rule = rule.trim_end_matches(']');
        let code = lines.get(k + 1).copied().unwrap_or("");
        let is_frac_macro = code.starts_with("#define ")
            && code
                .split_whitespace()
                .nth(1)
                .is_some_and(|m| m.ends_with("_FRAC"));
        if rule == "2.5" && is_frac_macro {
            frac_macros += 1;
        } else {
            unexpected.push(format!("{line}\n    {code}"));
        }
    }
    println!(
        "cppcheck --addon=misra: {frac_macros} findings, all rule 2.5 on `_FRAC` macros (API for callers)"
    );
    assert!(
        unexpected.is_empty(),
        "MISRA findings:\n{}",
        unexpected.join("\n")
    );
    assert!(
        frac_macros > 0 || !findings.contains("misra"),
        "the addon did not run:\n{findings}"
    );
}
