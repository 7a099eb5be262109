//! End-to-end tests of `twsbr generate`: a changed parameter gives different firmware that
//! still builds with a plain `cargo build`; a spec that does not certify or does not
//! validate writes nothing and exits 1 or 2; a directory holding a user's file is refused
//! (or, forced, written beside it), and a user's file is never overwritten.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn twsbr(arguments: &[&str]) -> Output {
    match Command::new(env!("CARGO_BIN_EXE_twsbr"))
        .args(arguments)
        .output()
    {
        Ok(output) => output,
        Err(error) => panic!("cannot run twsbr: {error}"),
    }
}

fn scratch(name: &str) -> PathBuf {
    let directory =
        std::env::temp_dir().join(format!("twsbr-cli-generate-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&directory);
    if let Err(error) = std::fs::create_dir_all(&directory) {
        panic!("cannot create {}: {error}", directory.display());
    }
    directory
}

fn bundled_text() -> String {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("model-spec/robots/asac2011.toml");
    std::fs::read_to_string(path).unwrap_or_default()
}

fn generate(spec: Option<&Path>, out: &Path) -> Output {
    generate_forced(spec, out, false)
}

fn generate_forced(spec: Option<&Path>, out: &Path, force: bool) -> Output {
    let mut arguments = vec!["generate".to_string()];
    arguments.extend(spec.map(|s| s.display().to_string()));
    arguments.extend(["--out".to_string(), out.display().to_string()]);
    if force {
        arguments.push("--force".into());
    }
    let arguments: Vec<&str> = arguments.iter().map(String::as_str).collect();
    twsbr(&arguments)
}

fn read(path: &Path) -> String {
    std::fs::read_to_string(path).unwrap_or_default()
}

#[test]
fn a_heavier_body_gives_different_firmware_that_builds() {
    let root = scratch("mass");
    let bundled_out = root.join("bundled");
    let heavy_out = root.join("heavy");
    let heavy_spec = root.join("heavy.toml");
    let text = bundled_text();
    let heavier = text.replace("Mb = { value = 7.0,", "Mb = { value = 8.0,");
    assert_ne!(
        text, heavier,
        "the bundled spec no longer has `Mb = {{ value = 7.0,`"
    );
    if let Err(error) = std::fs::write(&heavy_spec, heavier) {
        panic!("cannot write the spec copy: {error}");
    }
    for (spec, out) in [
        (None, &bundled_out),
        (Some(heavy_spec.as_path()), &heavy_out),
    ] {
        let output = generate(spec, out);
        assert_eq!(
            output.status.code(),
            Some(0),
            "generate failed:\n{}",
            String::from_utf8_lossy(&output.stderr)
        );
    }
    let read = |dir: &Path| std::fs::read_to_string(dir.join("src/lib.rs")).unwrap_or_default();
    let (bundled, heavy) = (read(&bundled_out), read(&heavy_out));
    assert!(!bundled.is_empty() && !heavy.is_empty());
    assert_ne!(
        bundled, heavy,
        "a different body mass must give different firmware"
    );
    let build = Command::new(env!("CARGO"))
        .args(["build", "--offline", "--quiet"])
        .current_dir(&heavy_out)
        .env_remove("CARGO_TARGET_DIR")
        .output();
    match build {
        Ok(build) => assert!(
            build.status.success(),
            "the generated crate does not build:\n{}",
            String::from_utf8_lossy(&build.stderr)
        ),
        Err(error) => panic!("cannot run cargo: {error}"),
    }
    let _ = std::fs::remove_dir_all(&root);
}

#[test]
fn an_uncertified_design_writes_nothing_and_exits_1() {
    let root = scratch("uncertified");
    let spec =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/design/infeasible_lmi.toml");
    let out = root.join("out");
    let output = generate(Some(&spec), &out);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("does not certify"), "{stderr}");
    assert!(stderr.contains("pid.decay"), "{stderr}");
    assert!(
        !out.exists(),
        "nothing may be written for an uncertified design"
    );
    let _ = std::fs::remove_dir_all(&root);
}

#[test]
fn an_invalid_spec_writes_nothing_and_exits_2() {
    let root = scratch("invalid");
    let spec =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/invalid/mass_not_positive.toml");
    let out = root.join("out");
    let output = generate(Some(&spec), &out);
    assert_eq!(output.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&output.stderr).contains("a mass must be > 0"));
    assert!(!out.exists());
    let _ = std::fs::remove_dir_all(&root);
}

#[test]
fn lang_c_writes_a_header_a_source_and_the_runtime_that_build_warning_free() {
    let out = scratch("lang-c");
    let output = twsbr(&[
        "generate",
        "--lang",
        "c",
        "--out",
        &out.display().to_string(),
    ]);
    assert_eq!(
        output.status.code(),
        Some(0),
        "generate --lang c failed:\n{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let mut written: Vec<String> = std::fs::read_dir(&out)
        .map(|entries| {
            entries
                .filter_map(|e| e.ok().map(|e| e.file_name().to_string_lossy().into_owned()))
                .collect()
        })
        .unwrap_or_default();
    written.sort();
    // The three C files and the tool's marker, nothing else.
    assert_eq!(
        written,
        [".twsbr-output", "asac2011.c", "asac2011.h", "fx.h"]
    );
    let header = std::fs::read_to_string(out.join("asac2011.h")).unwrap_or_default();
    assert!(header.contains("void pole_placement_step(pole_placement_state *state"));
    let build = Command::new("cc")
        .args([
            "-std=c99",
            "-Wall",
            "-Wextra",
            "-Wconversion",
            "-Wsign-conversion",
            "-pedantic",
            "-Werror",
            "-c",
            "asac2011.c",
            "-o",
            "asac2011.o",
        ])
        .current_dir(&out)
        .output();
    match build {
        Ok(build) => assert!(
            build.status.success(),
            "the generated C does not build:\n{}",
            String::from_utf8_lossy(&build.stderr)
        ),
        Err(error) => panic!("cannot run cc: {error}"),
    }
}

/// The spec with `sensors.encoders.counter_bits` set to `bits`: the bundled text with that
/// one field changed, written under `root`.
fn counter_spec(bits: u32, root: &Path) -> PathBuf {
    // Written from the bundled text for every width: a committed copy would drift from it.
    let text = bundled_text();
    let line = "counter_bits = 16 #";
    assert!(
        text.contains(line),
        "the bundled spec no longer has `{line}`"
    );
    let path = root.join(format!("counter_bits_{bits}.toml"));
    if let Err(error) = std::fs::write(
        &path,
        text.replace(line, &format!("counter_bits = {bits} #")),
    ) {
        panic!("cannot write {}: {error}", path.display());
    }
    path
}

/// The generated crate's `src/lib.rs` as a module: its inner docs and attributes dropped.
fn as_module(library: &str) -> String {
    library
        .lines()
        .filter(|line| !line.starts_with("//!") && !line.starts_with("#!["))
        .map(|line| format!("{line}\n"))
        .collect()
}

/// Drives each firmware's `Balancer` (pole placement, holding x = 0) through a straight run
/// out to 3000 counts and back, the counters wrapped at each firmware's width, and prints
/// `bits,step,left,right` per sample.
const COUNTER_DRIVER: &str = r#"
mod fw8;
mod fw12;
mod fw16;
mod fw32;

/// Samples out and back, then held at the origin.
const STEPS: i64 = 2200;

/// The wheel count at a sample: 3 counts a sample out to 3000 and back to 0.
fn count(step: i64) -> i64 {
    if step < 1000 { 3 * step } else if step < 2000 { 3 * (2000 - step) } else { 0 }
}

macro_rules! run {
    ($fw:ident, $bits:expr) => {{
        use $fw::balancer::{Balancer, Command, PitchLaw, SensorReadings};
        let mut balancer = Balancer::new(PitchLaw::PolePlacement);
        balancer.command(Command::Balance);
        for step in 0..STEPS {
            let register = count(step).rem_euclid(1i64 << $bits) as _;
            let out = balancer.step(&SensorReadings {
                gyro: GYRO_CODE,
                accel_x: ACCEL_X_CODE,
                accel_z: ACCEL_Z_CODE,
                encoder_left: register,
                encoder_right: register,
            });
            println!("{},{step},{},{}", $bits, out.left, out.right);
        }
    }};
}

fn main() {
    run!(fw8, 8);
    run!(fw12, 12);
    run!(fw16, 16);
    run!(fw32, 32);
}
"#;

#[test]
fn every_counter_width_generates_firmware_that_builds_and_wraps_at_its_width() {
    let root = scratch("counters");
    let driver = root.join("driver");
    if let Err(error) = std::fs::create_dir_all(driver.join("src")) {
        panic!("cannot create the driver crate: {error}");
    }
    for bits in [8, 12, 16, 32] {
        let spec = counter_spec(bits, &root);
        let out = root.join(format!("fw{bits}"));
        let output = generate(Some(&spec), &out);
        assert_eq!(
            output.status.code(),
            Some(0),
            "generate with {bits}-bit counters failed:\n{}",
            String::from_utf8_lossy(&output.stderr)
        );
        let library = std::fs::read_to_string(out.join("src/lib.rs")).unwrap_or_default();
        let register = if bits <= 16 { "u16" } else { "u32" };
        assert!(
            library.contains(&format!("pub encoder_left: {register},")),
            "{bits}-bit counters must arrive in a {register}"
        );
        if let Err(error) =
            std::fs::write(driver.join(format!("src/fw{bits}.rs")), as_module(&library))
        {
            panic!("cannot write the driver: {error}");
        }
    }
    // The bundled robot at rest: gyro at mid-scale, the accelerometer reading +1 g up.
    let spec = match model_spec::Spec::bundled() {
        Ok(spec) => spec,
        Err(diagnostics) => panic!("{diagnostics}"),
    };
    let mid = |bits: u32| 1u32 << (bits - 1);
    let accelerometer = &spec.sensors.accelerometer;
    let gravity = spec.parameter("g").unwrap_or_default();
    let up = f64::from(mid(accelerometer.adc_bits))
        + (gravity / accelerometer.full_scale * f64::from(mid(accelerometer.adc_bits))).round();
    let main = format!(
        "const GYRO_CODE: u16 = {};\nconst ACCEL_X_CODE: u16 = {};\nconst ACCEL_Z_CODE: u16 = {up};\n{COUNTER_DRIVER}",
        mid(spec.sensors.gyro.adc_bits),
        mid(accelerometer.adc_bits),
    );
    let manifest = "[package]\nname = \"counter_wrap_driver\"\nversion = \"0.1.0\"\nedition = \"2024\"\n\n[workspace]\n";
    for (path, text) in [("src/main.rs", main.as_str()), ("Cargo.toml", manifest)] {
        if let Err(error) = std::fs::write(driver.join(path), text) {
            panic!("cannot write the driver: {error}");
        }
    }
    let run = Command::new(env!("CARGO"))
        .args(["run", "--offline", "--quiet"])
        .current_dir(&driver)
        .env_remove("CARGO_TARGET_DIR")
        .output();
    let run = match run {
        Ok(run) => run,
        Err(error) => panic!("cannot run cargo: {error}"),
    };
    assert!(
        run.status.success(),
        "the four firmwares do not build together:\n{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let mut torques: std::collections::BTreeMap<u32, Vec<(i32, i32)>> = Default::default();
    for line in String::from_utf8_lossy(&run.stdout).lines() {
        let fields: Vec<i64> = line.split(',').filter_map(|f| f.parse().ok()).collect();
        let [bits, _, left, right] = fields[..] else {
            panic!("malformed driver line {line:?}")
        };
        torques
            .entry(bits as u32)
            .or_default()
            .push((left as i32, right as i32));
    }
    let reference = &torques[&16];
    assert_eq!(reference.len(), 2200);
    // The run moves the position loop: the torque far out is not the torque at rest.
    let distinct: std::collections::BTreeSet<_> = reference.iter().collect();
    assert!(
        reference[999] != reference[0] && distinct.len() > 100,
        "the drive does not reach the position loop ({} distinct torques)",
        distinct.len()
    );
    // 3000 counts is beyond ±2^7 and ±2^11, inside ±2^15: the 8- and 12-bit counters wrap
    // (many times, for 8 bits), the 16- and 32-bit ones do not, and every firmware sees the
    // same position at every sample.
    for bits in [8, 12, 32] {
        let run = &torques[&bits];
        let first_difference = run.iter().zip(reference).position(|(a, b)| a != b);
        assert_eq!(
            first_difference, None,
            "{bits}-bit counters: the torques differ from the 16-bit run from sample {first_difference:?}"
        );
    }
    let _ = std::fs::remove_dir_all(&root);
}

#[test]
fn a_users_file_in_the_output_directory_survives() {
    let root = scratch("users-file");
    let out = root.join("crate");
    let notes = out.join("notes.txt");
    std::fs::create_dir_all(&out).expect("writable");
    std::fs::write(&notes, "my notes").expect("writable");

    let output = generate(None, &out);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains(&out.display().to_string()), "{stderr}");
    assert!(stderr.contains("notes.txt"), "{stderr}");
    assert!(stderr.contains("--force"), "{stderr}");
    assert!(!out.join("Cargo.toml").exists());

    let output = generate_forced(None, &out, true);
    assert_eq!(
        output.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    assert!(read(&out.join("src/lib.rs")).contains("generated by twsbr"));
    assert_eq!(read(&notes), "my notes");

    // The tool's own directory now: a second run needs no --force and leaves what a build
    // put beside the crate alone.
    std::fs::write(out.join("Cargo.lock"), "# a build's lock file").expect("writable");
    let output = generate(None, &out);
    assert_eq!(
        output.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    assert_eq!(read(&notes), "my notes");
    assert_eq!(read(&out.join("Cargo.lock")), "# a build's lock file");
    let _ = std::fs::remove_dir_all(&root);
}

#[test]
fn a_hand_written_library_is_never_overwritten_even_when_forced() {
    let root = scratch("hand-written");
    let out = root.join("crate");
    let library = out.join("src/lib.rs");
    std::fs::create_dir_all(out.join("src")).expect("writable");
    std::fs::write(&library, "//! My own firmware.").expect("writable");
    let output = generate_forced(None, &out, true);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("src/lib.rs"), "{stderr}");
    assert!(stderr.contains("was not written by twsbr"), "{stderr}");
    assert_eq!(read(&library), "//! My own firmware.");
    assert!(!out.join("Cargo.toml").exists(), "nothing is written");
    let _ = std::fs::remove_dir_all(&root);
}
