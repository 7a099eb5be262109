//! The verify suite against the linked firmware: the adapter, the spec-hash guard, Monte
//! Carlo reproducibility, operating-region checks and the report directory.

mod common;

use common::Linked;
use verify::directory::OutputDirectory;
use verify::fixed::{RawCommand, check_spec, from_raw, raw_command, to_raw};
use verify::monte_carlo::{Draw, run_draw, splitmix64, template};
use verify::suite::{SuiteOptions, back_to_back, region_violations, run_suite};
use verify::{ControllerKind, Firmware, FixedController, RunOptions, TimeSeries};

/// The firmware and the float reference read the same `[commands]` limits of the spec.
#[test]
fn command_limits_match_the_firmware() {
    let limits = common::bundled().0.commands;
    let lean = from_raw(
        generated::balancer::LEAN_LIMIT,
        generated::balancer::LEAN_FRAC,
    );
    let rate = from_raw(
        generated::balancer::RATE_LIMIT,
        generated::balancer::RATE_FRAC,
    );
    let lsb = |frac: i32| 2f64.powi(-frac);
    assert!((lean - limits.max_lean).abs() <= lsb(generated::balancer::LEAN_FRAC));
    assert!((rate - limits.max_yaw_rate).abs() <= lsb(generated::balancer::RATE_FRAC));
}

#[test]
fn commands_and_torques_convert_with_the_published_formats() {
    let formats = Linked.formats();
    assert_eq!(formats.torque_frac, generated::balancer::TORQUE_FRAC);
    assert_eq!(to_raw(1.5, 12), 6144);
    assert_eq!(to_raw(1e9, 12), i16::MAX);
    assert_eq!(to_raw(-1e9, 12), i16::MIN);
    assert_eq!(to_raw(f64::NAN, 12), 0);
    assert_eq!(from_raw(-8192, 13), -1.0);
    let goto = raw_command(&model_spec::spec::Operation::Goto { x: 3.0 }, &formats);
    assert_eq!(
        goto,
        RawCommand::GoTo {
            x: to_raw(3.0, generated::balancer::POSITION_FRAC)
        }
    );
    assert!(FixedController::named(&Linked, ControllerKind::Lqr).is_none());
}

#[test]
fn the_spec_must_be_the_one_the_firmware_was_generated_from() {
    let (spec, _) = common::bundled();
    assert_eq!(check_spec(&Linked, &spec.source.text, "bundled"), Ok(()));
    let edited = format!("{}\n# edited\n", spec.source.text);
    let error = check_spec(&Linked, &edited, "mine.toml").expect_err("a different spec is refused");
    assert!(error.contains("mine.toml"), "{error}");
    assert!(
        error.contains(&verify::fixed::sha256_hex(edited.as_bytes())),
        "{error}"
    );
    assert!(error.contains(&Linked.spec_sha256()), "{error}");
    assert!(error.contains("twsbr verify mine.toml"), "{error}");
}

#[test]
fn the_firmware_balances_from_20_degrees_like_its_reference() {
    let (spec, design) = common::bundled();
    let scenario = common::scenario("tilt_20deg");
    for kind in ControllerKind::PAPER {
        let pair = back_to_back(
            &Linked,
            spec,
            design,
            kind,
            scenario,
            1,
            &RunOptions::default(),
        )
        .expect("the pair runs");
        assert!(pair.float.passed, "{kind}: {:?}", pair.float.failures);
        assert!(pair.fixed.passed, "{kind}: {:?}", pair.fixed.failures);
        assert!(pair.deviation.same_length);
        assert_eq!(pair.deviation.samples, pair.float.run.series.len());
        // Both balance the same robot: far closer than the 20° they start from.
        assert!(
            pair.deviation.theta_deg < 2.0,
            "{kind}: {:?}",
            pair.deviation
        );
    }
}

#[test]
fn a_run_outside_the_operating_region_is_reported() {
    let (spec, _) = common::bundled();
    let mut series = TimeSeries::default();
    for i in 0..3 {
        series.t.push(i as f64);
        series.theta.push(0.0);
        series.theta_dot.push(0.0);
        series.x.push(2.0 * i as f64 + 2.0);
        series.x_dot.push(0.0);
        series.delta.push(0.0);
        series.delta_dot.push(0.0);
    }
    let violations = region_violations(spec, &series);
    assert_eq!(violations.len(), 1, "{violations:?}");
    assert!(
        violations[0].starts_with("x reached 6.000"),
        "{violations:?}"
    );
}

#[test]
fn monte_carlo_draws_are_reproducible_from_their_seed() {
    let (spec, _) = common::bundled();
    let scenario = template(spec).expect("the bundled spec has a balance scenario");
    assert_eq!(scenario.name, "tilt_20deg");
    let theta_max = 20f64.to_radians();
    let seed = splitmix64(2011);
    let draw = Draw::from_seed(spec, seed, theta_max + 1e-12);
    assert_eq!(draw, Draw::from_seed(spec, seed, theta_max + 1e-12));
    assert!(draw.theta0.abs() <= theta_max + 1e-12);
    assert!(!draw.parameters.is_empty());
    for (name, value) in &draw.parameters {
        let (lo, hi) = spec.parameters[name].range();
        assert!((lo..=hi).contains(value), "{name} = {value}");
    }
    assert_ne!(draw, Draw::from_seed(spec, splitmix64(2012), theta_max));
    let run = |kind| {
        let mut fixed = FixedController::named(&Linked, kind).expect("the firmware has it");
        run_draw(spec, &scenario, &draw, &mut fixed, &RunOptions::default()).expect("runs")
    };
    assert_eq!(
        run(ControllerKind::Backstepping),
        run(ControllerKind::Backstepping)
    );
}

#[test]
fn the_report_is_written_whole_or_not_at_all() {
    let (spec, design) = common::bundled();
    let options = SuiteOptions {
        monte_carlo: 2,
        ..SuiteOptions::default()
    };
    let result = run_suite(&Linked, spec, design, &options, &|| {}).expect("the suite runs");
    assert_eq!(result.runs.len(), 4 * spec.scenarios.len());
    assert_eq!(result.monte_carlo.runs, 2);
    assert_eq!(result.monte_carlo.per_controller.len(), 4);
    // `passed` is exactly "no failed check".
    assert_eq!(result.passed, result.failures.is_empty());
    assert!(result.paper_claims.iter().any(|c| c.checked));
    assert!(
        result
            .paper_claims
            .iter()
            .any(|c| c.name == "standing_pitch_fig13_14" && !c.checked)
    );

    let base = std::env::temp_dir().join(format!("twsbr-verify-test-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&base);
    let directory = base.join("report");
    let claimed = OutputDirectory::claim(&directory, "verify", false).expect("a new directory");
    let files =
        verify::output::write_report(&result, &design.certificates, &claimed).expect("written");
    assert!(files.iter().all(|f| f.exists()), "{files:?}");
    for scenario in &spec.scenarios {
        for ext in ["svg", "png"] {
            let figure = directory
                .join("figures")
                .join(format!("{}.{ext}", scenario.name));
            assert!(
                figure.metadata().map_or(0, |m| m.len()) > 1000,
                "{figure:?}"
            );
        }
    }
    assert_eq!(result.erratum_runs.len(), 4);
    assert!(directory.join("figures/erratum1_goto_3m.png").exists());
    let json: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(directory.join("report.json")).expect("json written"),
    )
    .expect("valid JSON");
    assert_eq!(json["passed"], serde_json::Value::Bool(result.passed));
    let run = &json["runs"][0];
    for key in [
        "controller",
        "scenario",
        "passed",
        "float",
        "fixed",
        "deviation",
    ] {
        assert!(!run[key].is_null(), "runs[0].{key}");
    }
    for key in ["theta_deg", "x_m", "torque_nm"] {
        assert!(run["deviation"][key].is_number(), "deviation.{key}");
    }
    assert!(run["float"]["metrics"].is_object());
    assert!(json["paper_claims"].is_array());
    for key in ["runs", "upright_fraction", "per_controller"] {
        assert!(!json["monte_carlo"][key].is_null(), "monte_carlo.{key}");
    }

    // A report that cannot be written leaves nothing behind, and the old one intact.
    let blocker = base.join("not-a-directory");
    std::fs::write(&blocker, "a file").expect("writable");
    assert!(
        OutputDirectory::claim(&blocker.join("report"), "verify", false)
            .and_then(|claimed| verify::output::write_report(
                &result,
                &design.certificates,
                &claimed
            ))
            .is_err()
    );
    let leftovers: Vec<_> = std::fs::read_dir(&base)
        .expect("readable")
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    assert!(
        leftovers.iter().all(|n| !n.contains("partial")),
        "{leftovers:?}"
    );
    assert!(directory.join("report.md").exists());
    let _ = std::fs::remove_dir_all(&base);
}

#[test]
fn the_standing_claim_stands_both_laws_on_the_firmware_with_the_specs_noise() {
    let (spec, _) = common::bundled();
    let options = RunOptions::default();
    let claim = verify::suite::standing_claim(&Linked, spec, &options)
        .expect("it runs")
        .expect("the bundled spec has PID and backstepping");
    assert_eq!(claim.name, "standing_pitch_fig13_14");
    assert!(
        claim.evidence.contains("PID: largest |θ|"),
        "{}",
        claim.evidence
    );
    assert!(
        claim.evidence.contains("backstepping: largest |θ|"),
        "{}",
        claim.evidence
    );
    for kind in [ControllerKind::Pid, ControllerKind::Backstepping] {
        let noisy = verify::wobble::standing_pitch(&Linked, spec, kind, options.sensors, 1)
            .expect("it runs")
            .expect("it stands");
        let ideal = verify::wobble::standing_pitch(
            &Linked,
            spec,
            kind,
            verify::sensors::SensorOptions::ideal(),
            1,
        )
        .expect("it runs")
        .expect("it stands");
        // The last 10 s of 30 s at the sample rate, upright, and the noise shows.
        assert_eq!(noisy.len(), ideal.len());
        assert!(noisy.len() as f64 >= 10.0 / spec.target.sample_time);
        let peak = noisy.iter().map(|t| t.abs()).fold(0.0, f64::max);
        assert!(peak > 0.0 && peak < 5f64.to_radians(), "{kind}: {peak}");
        assert_ne!(noisy, ideal, "{kind}");
    }
}
