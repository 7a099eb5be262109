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
    host_run(
        directory,
        &["-DTWSBR_HARNESS", "-DHARNESS_PRINT_WORDS"],
        &[&source, "modules.c", "module_harness.c", "host_main.c"],
        "module_harness",
    )
}

/// Builds the Balancer harness with the host compiler and runs it; the report's text.
fn balancer_host_report(directory: &std::path::Path, stem: &str) -> String {
    let source = format!("{stem}.c");
    host_run(
        directory,
        &["-DBALANCER_HARNESS", "-DHARNESS_PRINT_WORDS"],
        &[&source, "balancer_harness.c", "host_main.c"],
        "balancer_harness",
    )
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
    assert!(
        problems.is_empty(),
        "C on the host vs the interpreter:\n{}",
        problems.join("\n")
    );
    for module in &parsed {
        println!(
            "{}: {} vectors bit-exact (hash {:08x})",
            module.name, module.count, module.hash
        );
    }
}

#[test]
fn a_c_build_with_one_constant_changed_is_caught() {
    let firmware = firmware();
    let (_, _, source) = c_files(firmware);
    // The first coefficient of pole placement (the pitch gain), 1 % off.
    let perturbed = perturbed_c_source(&source);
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
        problems
            .iter()
            .any(|p| p.starts_with("pole_placement: hash")),
        "the perturbed constant was not caught: {problems:?}"
    );
    assert!(
        problems.iter().all(|p| p.starts_with("pole_placement")),
        "only pole placement changes: {problems:?}"
    );
    let index = firmware
        .modules
        .iter()
        .position(|m| m.program().name == "pole_placement")
        .unwrap_or(0);
    let differing = expected[index]
        .words
        .iter()
        .zip(&parsed[index].words)
        .filter(|(a, b)| a != b)
        .count();
    println!(
        "perturbed build: {differing} of {} pole_placement outputs differ",
        expected[index].words.len()
    );
    assert!(differing > 0);
}

/// The special values of `fx_harness.c`'s draws.
const SPECIAL32: [i32; 18] = [
    0,
    1,
    -1,
    2,
    -2,
    32767,
    -32768,
    32768,
    -32769,
    65535,
    65536,
    -65536,
    i32::MAX,
    i32::MIN,
    i32::MAX - 1,
    i32::MIN + 1,
    1 << 30,
    -(1 << 30),
];

#[test]
fn the_c_balancer_is_bit_exact_with_the_rust_balancer_under_every_law_on_the_host() {
    let count = vectors();
    let directory = scratch("c_host_balancer");
    let stem = write_balancer_harness(&directory, None, count);
    let report = balancer_host_report(&directory, &stem);
    let Some(parsed) = parse_balancer_report(&report) else {
        panic!(
            "incomplete report:\n{}",
            &report[report.len().saturating_sub(2000)..]
        )
    };
    let expected = expected_balancer_reports(count);
    assert_eq!(
        expected.len(),
        4,
        "the bundled firmware holds the four laws"
    );
    let problems = compare_balancer(&expected, &parsed, true);
    assert!(
        problems.is_empty(),
        "the C Balancer vs the Rust Balancer:\n{}",
        problems.join("\n")
    );
    for law in &parsed {
        // A stream of torques that never moves would prove little.
        let distinct: std::collections::BTreeSet<[i32; 2]> = law.torques.iter().copied().collect();
        assert!(
            distinct.len() > 100,
            "law {}: only {} distinct torque pairs",
            law.law,
            distinct.len()
        );
        println!(
            "balancer law {}: {} vectors bit-exact with the Rust Balancer ({} distinct torque pairs, hash {:08x})",
            law.law,
            law.torques.len(),
            distinct.len(),
            law.hash
        );
    }
}

#[test]
fn a_c_balancer_with_one_constant_changed_is_caught() {
    let firmware = firmware();
    let (_, _, source) = c_files(firmware);
    let perturbed = perturbed_c_source(&source);
    let count = vectors().min(2000);
    let directory = scratch("c_host_balancer_perturbed");
    let stem = write_balancer_harness(&directory, Some(&perturbed), count);
    let report = balancer_host_report(&directory, &stem);
    let Some(parsed) = parse_balancer_report(&report) else {
        panic!("incomplete report")
    };
    let problems = compare_balancer(&expected_balancer_reports(count), &parsed, true);
    println!("{}", problems.join("\n"));
    // Law 0 is pole placement; the others do not read its gain.
    assert!(
        problems.iter().any(|p| p.starts_with("law 0: hash")),
        "the perturbed constant was not caught: {problems:?}"
    );
    assert!(
        problems.iter().all(|p| p.starts_with("law 0")),
        "only pole placement changes: {problems:?}"
    );
}

fn arg32(rng: &mut VectorRng) -> i32 {
    let h = rng.next_bits();
    if h & 7 == 0 {
        SPECIAL32[((h >> 3) % 18) as usize]
    } else {
        rng.next_bits() as i32
    }
}

fn arg16(rng: &mut VectorRng) -> i16 {
    arg32(rng) as i16
}

/// Folds one result word into a section's count and hash.
type Fold<'a> = &'a mut dyn FnMut(i32);

/// The counts and hashes `fx_harness.c` prints, computed with the Rust runtime.
fn runtime_report() -> Vec<(String, u32, u32)> {
    use codegen::fixed::runtime as fx;
    let mut report = Vec::new();
    let mut rng = VectorRng::new(0x2011_B0B0);
    let table65: Vec<i16> = (0..65).map(|_| arg16(&mut rng)).collect();
    let table33: Vec<i16> = (0..33).map(|i| (i * 804) as i16).collect();
    let mut section = |name: &str, cases: &mut dyn FnMut(Fold)| {
        let (mut count, mut h) = (0u32, HASH_START);
        cases(&mut |word| {
            count += 1;
            h = hash(h, word);
        });
        report.push((name.to_string(), count, h));
    };
    let all16 = || (i16::MIN..=i16::MAX).map(i32::from);
    section("neg16", &mut |fold| {
        all16().for_each(|a| fold(i32::from(fx::neg16(a as i16))))
    });
    section("abs16", &mut |fold| {
        all16().for_each(|a| fold(i32::from(fx::abs16(a as i16))))
    });
    section("i16_of_bits", &mut |fold| {
        (0..=u16::MAX).for_each(|b| fold(i32::from(b as i16)))
    });
    section("unary32", &mut |fold| {
        for _ in 0..1_000_000 {
            let x = arg32(&mut rng);
            fold(i32::from(fx::sat16(x)));
            fold(i32::from(fx::narrow16(x)));
            fold(fx::neg32(x));
            fold(fx::abs32(x));
            fold(fx::neg32_exact(x));
            fold(fx::i32_of_bits(x as u32));
        }
    });
    section("binary16", &mut |fold| {
        for _ in 0..16 {
            let (lo, hi, b) = (arg16(&mut rng), arg16(&mut rng), arg16(&mut rng));
            for x in i16::MIN..=i16::MAX {
                fold(i32::from(fx::clamp16(x, lo, hi)));
                fold(i32::from(fx::clamp_u16(x as u16, lo as u16, hi as u16)));
                fold(i32::from(fx::min16(x, b)));
                fold(i32::from(fx::max16(x, b)));
                fold(fx::mul16(x, b));
                fold(fx::mul16x32(x, arg32(&mut rng)));
                fold(i32::from(fx::div32_16(arg32(&mut rng), x)));
            }
        }
    });
    section("binary32", &mut |fold| {
        for _ in 0..1_000_000 {
            let (x, y, z) = (arg32(&mut rng), arg32(&mut rng), arg32(&mut rng));
            fold(fx::clamp32(x, y, z));
            fold(fx::i32_of_bits(fx::clamp_u32(x as u32, y as u32, z as u32)));
            fold(fx::min32(x, y));
            fold(fx::max32(x, y));
            fold(fx::add32(x, y));
            fold(fx::sub32(x, y));
            fold(fx::add32_exact(x, y));
            fold(fx::sub32_exact(x, y));
            fold(fx::mul16x32(z as i16, y));
            fold(i32::from(fx::div32_16(x, z as i16)));
        }
    });
    section("shifts", &mut |fold| {
        for _ in 0..1_000_000 {
            let x = arg32(&mut rng);
            let k = rng.next_bits() % 40;
            fold(fx::shr_round32(x, k));
            fold(i32::from(fx::shr_round_sat16(x, k)));
            fold(i32::from(fx::shr_round16(x, k)));
            fold(fx::shl_sat32(x, k));
            fold(i32::from(fx::shl_sat16(x, k)));
            fold(fx::shl32(x, k));
        }
    });
    section("lookup", &mut |fold| {
        for shift in [0, 3, 9, 15, 20] {
            for x0 in [-32768, -1000, 0, 5000] {
                for x in i16::MIN..=i16::MAX {
                    fold(i32::from(fx::lookup(&table65, x, x0, shift)));
                }
            }
        }
    });
    section("interpolate", &mut |fold| {
        for i in 0..1_000_000u32 {
            let offset = arg32(&mut rng);
            let shift = rng.next_bits() % 21;
            let length = match i % 3 {
                0 => 65,
                1 => 1,
                _ => 0,
            };
            fold(fx::interpolate(&table65[..length], offset, shift));
        }
    });
    section("atan2", &mut |fold| {
        for _ in 0..16 {
            let x = arg16(&mut rng);
            for a in i16::MIN..=i16::MAX {
                fold(fx::atan2(a, x, &table33, 10, 51472, 102_944));
                fold(fx::atan2(x, a, &table33, 10, 51472, 102_944));
            }
        }
        for _ in 0..1_000_000 {
            let y = arg16(&mut rng);
            let x = arg16(&mut rng);
            fold(fx::atan2(y, x, &table33, 10, 51472, 102_944));
        }
    });
    report
}

#[test]
fn fx_h_is_bit_exact_with_fx_rs_helper_by_helper() {
    let directory = scratch("c_host_fx");
    write(&directory, "fx.h", codegen::emit::c::RUNTIME_HEADER);
    write(&directory, "vectors.h", &harness_file("vectors.h"));
    write(&directory, "fx_harness.c", &harness_file("fx_harness.c"));
    let mut args: Vec<&str> = HOST_FLAGS.to_vec();
    args.extend(["-O2", "fx_harness.c", "-o", "fx_harness"]);
    let (ok, _, errors) = run(&directory, "cc", &args);
    assert!(
        ok,
        "fx_harness.c does not build with the host flags:\n{errors}"
    );
    let (ok, output, errors) = run(&directory, "./fx_harness", &[]);
    assert!(
        ok && output.ends_with("END\n"),
        "fx_harness failed:\n{errors}"
    );
    let got: Vec<(String, u32, u32)> = output
        .lines()
        .filter_map(|line| {
            let fields: Vec<&str> = line.strip_prefix("F ")?.split_whitespace().collect();
            Some((
                fields.first()?.to_string(),
                fields.get(1)?.parse().ok()?,
                fields.get(2)?.parse().ok()?,
            ))
        })
        .collect();
    let expected = runtime_report();
    assert_eq!(got.len(), expected.len(), "sections: {got:?}");
    for (c, rust) in got.iter().zip(&expected) {
        assert_eq!(c, rust, "fx.h vs fx.rs (name, cases, hash)");
        println!("{}: {} cases bit-exact", c.0, c.1);
    }
}
