//! The float reference controllers in closed loop on the bundled spec.

mod common;

use model_spec::spec::PositionCombine;
use verify::report::ControllerSetup;
use verify::{ControllerKind, RunOptions, Termination};

#[test]
fn every_controller_balances_from_5_degrees() {
    for kind in ControllerKind::ALL {
        for seed in 1..=3 {
            let entry = common::run(
                ControllerSetup::nominal(kind),
                "tilt_5deg",
                seed,
                &RunOptions::default(),
            );
            assert!(
                entry.verdict.pass,
                "{kind} seed {seed}: {:?}",
                entry.verdict.failures
            );
            assert!(entry.metrics.upright);
            assert!(
                entry.metrics.pitch_settling_time.is_some_and(|t| t < 2.0),
                "{kind}: {:?}",
                entry.metrics
            );
        }
    }
}

#[test]
fn pole_placement_recovers_from_20_degrees() {
    let setup = ControllerSetup::nominal(ControllerKind::PolePlacement);
    let noisy = common::run(setup, "tilt_20deg", 1, &RunOptions::default());
    assert!(noisy.verdict.pass, "{:?}", noisy.verdict.failures);
    let ideal = common::run(setup, "tilt_20deg", 1, &common::ideal());
    assert!(ideal.verdict.pass, "{:?}", ideal.verdict.failures);
    // It comes back to where it started.
    let error = ideal
        .metrics
        .final_position_error
        .expect("a position reference");
    assert!(error < 0.01, "{error}");
    assert!(ideal.metrics.position_settling_time.is_some());
}

#[test]
fn additive_position_loop_tracks_3m_and_printed_does_not() {
    for kind in [ControllerKind::Backstepping, ControllerKind::SlidingMode] {
        let additive = common::run(
            ControllerSetup {
                combine: Some(PositionCombine::Additive),
                ..ControllerSetup::nominal(kind)
            },
            "goto_3m",
            1,
            &common::ideal(),
        );
        assert!(
            additive.verdict.pass,
            "{kind}: {:?}",
            additive.verdict.failures
        );
        assert!(additive.metrics.position_settling_time.is_some());
        let printed = common::run(
            ControllerSetup {
                combine: Some(PositionCombine::Printed),
                ..ControllerSetup::nominal(kind)
            },
            "goto_3m",
            1,
            &common::ideal(),
        );
        assert!(!printed.verdict.pass, "{kind}");
        assert!(printed.metrics.position_settling_time.is_none());
        // The position torque is computed (and clamped) but cancels: the robot stays put.
        let error = printed
            .metrics
            .final_position_error
            .expect("a position reference");
        assert!(error > 2.9, "{kind}: {error}");
        assert!(
            printed
                .run
                .series
                .position_torque
                .iter()
                .all(|c| c.abs() > 0.7)
        );
    }
}

#[test]
fn plain_accelerometer_angle_loses_the_robot() {
    // The finding behind the default compensation: without it the sampled loop is unstable.
    // The robot tips past the scenario's fall limit (45°): from 20° it falls within the
    // run; from 5° the growth is slower (the bias estimate, held to the spec's
    // `bias_limit` as the firmware holds it, saturates) and it is past 45° and tipping
    // when the run ends.
    for scenario in ["tilt_5deg", "tilt_20deg"] {
        let entry = common::run(
            ControllerSetup::plain_accelerometer(ControllerKind::PolePlacement),
            scenario,
            1,
            &common::ideal(),
        );
        let limit = std::f64::consts::FRAC_PI_4;
        assert!(
            entry.metrics.max_abs_theta > limit,
            "{scenario}: max |theta| {} ({:?})",
            entry.metrics.max_abs_theta,
            entry.run.termination
        );
        assert!(!entry.verdict.pass, "{scenario}");
        if scenario == "tilt_20deg" {
            assert!(
                matches!(entry.run.termination, Termination::Fallen { .. }),
                "{:?}",
                entry.run.termination
            );
        }
    }
}

#[test]
fn goto_moves_both_ways() {
    for kind in ControllerKind::PAPER {
        for name in ["goto_plus_1m", "goto_minus_1m", "goto_3m"] {
            let entry = common::run(ControllerSetup::nominal(kind), name, 1, &common::ideal());
            assert!(
                entry.verdict.pass,
                "{kind} {name}: {:?}",
                entry.verdict.failures
            );
        }
    }
}

#[test]
fn forward_backward_and_turns_follow_the_commands() {
    for kind in ControllerKind::PAPER {
        let moving = common::run(
            ControllerSetup::nominal(kind),
            "forward_backward",
            1,
            &common::ideal(),
        );
        assert!(moving.verdict.pass, "{kind}: {:?}", moving.verdict.failures);
        let s = &moving.run.series;
        let at = |t: f64| s.t.iter().position(|&u| u >= t - 1e-9).unwrap_or(0);
        // Leaning forward (1 to 2.5 s) drives forward; leaning back (2.5 to 5 s) brakes;
        // balance stops.
        assert!(s.x_dot[at(2.4)] > 0.3, "{kind}: {}", s.x_dot[at(2.4)]);
        assert!(s.x_dot[at(4.9)] < s.x_dot[at(2.4)], "{kind}");
        let peak = s.x_dot.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        assert!(
            s.x_dot[s.len() - 1].abs() < 0.1 * peak,
            "{kind}: {}",
            s.x_dot[s.len() - 1]
        );
        assert!(s.theta[at(2.4)] > 0.0 && s.theta[at(4.9)] < 0.0, "{kind}");

        let turning = common::run(ControllerSetup::nominal(kind), "turn", 1, &common::ideal());
        assert!(
            turning.verdict.pass,
            "{kind}: {:?}",
            turning.verdict.failures
        );
        let s = &turning.run.series;
        assert!(
            (s.delta_dot[at(2.5)] - 1.0).abs() < 0.05,
            "{kind}: {}",
            s.delta_dot[at(2.5)]
        );
        assert!(
            (s.delta_dot[at(4.5)] + 1.0).abs() < 0.05,
            "{kind}: {}",
            s.delta_dot[at(4.5)]
        );
        // A turn regulates the rate only, so left then right comes back near the start
        // (within a tenth of the 2 rad turned each way: the encoder's rate quantum
        // integrates), and balance holds the heading it finds.
        let end = s.delta[s.len() - 1];
        assert!(end.abs() < 0.2, "{kind}: back near the heading ({end})");
        assert!(
            (s.delta[at(6.0)] - end).abs() < 0.02,
            "{kind}: heading held after the turn ({} then {end})",
            s.delta[at(6.0)]
        );
        assert!(s.x.iter().all(|x| x.abs() < 0.05), "{kind}: turns in place");
    }
}

#[test]
fn push_is_rejected() {
    for kind in ControllerKind::PAPER {
        let entry = common::run(
            ControllerSetup::nominal(kind),
            "push_while_standing",
            2,
            &RunOptions::default(),
        );
        assert!(entry.verdict.pass, "{kind}: {:?}", entry.verdict.failures);
        let s = &entry.run.series;
        let before = s
            .theta_dot
            .iter()
            .take(400)
            .fold(0.0f64, |m, v| m.max(v.abs()));
        let after = s
            .theta_dot
            .iter()
            .skip(400)
            .take(5)
            .fold(0.0f64, |m, v| m.max(v.abs()));
        assert!(
            after > 0.4 && before < 0.2,
            "{kind}: the kick lands at 2 s ({before}, {after})"
        );
    }
}
