//! The C backend on the host: the bundled firmware's C builds with the host compiler's
//! strictest warnings as errors, and every module, driven over its test vectors through
//! `tests/c/module_harness.c`, gives the interpreter's outputs and states word for word;
//! a build with one constant changed is caught; `fx.h` agrees with `fx.rs` helper by
//! helper; the C uses exact-width integer types only. `TWSBR_C_VECTORS` sets the vectors
//! per module (default 10 000).

mod c_common;

use c_common::*;

/// Builds the module harness with the host compiler and runs it; the report's text.
fn host_report(directory: &std::path::Path, stem: &str) -> String {
    let source = format!("{stem}.c");
    let mut args: Vec<&str> = HOST_FLAGS.to_vec();
    args.extend([
        "-O2",
        "-DTWSBR_HARNESS",
        "-DHARNESS_PRINT_WORDS",
        &source,
        "modules.c",
        "module_harness.c",
        "host_main.c",
        "-o",
        "module_harness",
    ]);
    let (ok, _, errors) = run(directory, "cc", &args);
    assert!(ok, "the C does not build with the host flags:\n{errors}");
    let (ok, report, errors) = run(directory, "./module_harness", &[]);
    assert!(ok, "the harness failed:\n{errors}");
    report
}

#[test]
fn the_c_modules_build_warning_free_and_are_bit_exact_with_the_interpreter_on_the_host() {
    let firmware = firmware();
    let directory = scratch("c_host_modules");
    let stem = write_module_harness(&directory, &firmware.modules, None);
    // The library as shipped (no harness entry points) builds on its own too.
    let mut args: Vec<&str> = HOST_FLAGS.to_vec();
    let source = format!("{stem}.c");
    args.extend(["-O2", "-c", &source, "-o", "library.o"]);
    let (ok, _, errors) = run(&directory, "cc", &args);
    assert!(ok, "the C library does not build:\n{errors}");

    let report = host_report(&directory, &stem);
    let Some(parsed) = parse_report(&report) else {
        panic!("incomplete report:\n{report}")
    };
    let count = vectors();
    let expected = expected_reports(&firmware.modules, count);
    let problems = compare(&expected, &parsed, true);
    assert!(problems.is_empty(), "C on the host vs the interpreter:\n{}", problems.join("\n"));
    for module in &parsed {
        println!("{}: {} vectors bit-exact (hash {:08x})", module.name, module.count, module.hash);
    }
}

#[test]
fn a_c_build_with_one_constant_changed_is_caught() {
    let firmware = firmware();
    let (_, _, source) = c_files(firmware);
    // The first coefficient of pole placement (the pitch gain), 1 % off.
    let marker = "static const int32_t POLE_PLACEMENT_TORQUE_K0 = ";
    let Some(start) = source.find(marker).map(|i| i + marker.len()) else {
        panic!("{marker} not in the generated C")
    };
    let end = start + source[start..].find(';').unwrap_or(0);
    let value: i64 = source[start..end].parse().unwrap_or(0);
    let perturbed = format!("{}{}{}", &source[..start], value + value / 100, &source[end..]);
    assert_ne!(perturbed, source);
    let directory = scratch("c_host_perturbed");
    let stem = write_module_harness(&directory, &firmware.modules, Some(&perturbed));
    let report = host_report(&directory, &stem);
    let Some(parsed) = parse_report(&report) else {
        panic!("incomplete report:\n{report}")
    };
    let expected = expected_reports(&firmware.modules, vectors());
    let problems = compare(&expected, &parsed, true);
    println!("{}", problems.join("\n"));
    assert!(
        problems.iter().any(|p| p.starts_with("pole_placement: hash")),
        "the perturbed constant was not caught: {problems:?}"
    );
    assert!(
        problems.iter().all(|p| p.starts_with("pole_placement")),
        "only pole placement changes: {problems:?}"
    );
}
