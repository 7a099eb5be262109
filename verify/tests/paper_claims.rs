//! The paper's claims checked with the float reference on the bundled spec. The findings
//! are printed (`cargo test -p verify --test paper_claims -- --nocapture`); the assertions
//! hold only what the simulation shows, not what the paper says.

mod common;

use verify::ControllerKind;
use verify::RunOptions;
use verify::report::{ControllerSetup, markdown_table, paper_claims, run_matrix, summary_table};

#[test]
fn claims_on_the_bundled_spec() {
    let (spec, design) = common::bundled();
    let setups: Vec<ControllerSetup> = ControllerKind::ALL
        .iter()
        .map(|&kind| ControllerSetup::nominal(kind))
        .collect();
    let noisy = RunOptions::default();
    let ideal = common::ideal();
    let matrix = run_matrix(spec, design, &setups, &[1], &noisy);
    println!(
        "## Float reference, seed 1 (noise and bias)\n\n{}",
        markdown_table(&matrix)
    );
    let clean = run_matrix(spec, design, &setups, &[1], &ideal);
    println!(
        "## Float reference, ideal sensors\n\n{}",
        markdown_table(&clean)
    );
    assert_eq!(matrix.len(), setups.len() * spec.scenarios.len());
    assert!(matrix.iter().chain(&clean).all(Result::is_ok));
    // With ideal sensors every controller passes every scenario of the spec.
    for entry in clean.iter().flatten() {
        assert!(
            entry.verdict.pass,
            "{} {}: {:?}",
            entry.controller, entry.scenario, entry.verdict.failures
        );
    }

    let seeds: Vec<u64> = (1..=8).collect();
    for (label, options, seeds) in [("ideal sensors", ideal, vec![1]), ("8 seeds", noisy, seeds)] {
        let claims = paper_claims(spec, design, &seeds, &options).expect("the claims run");
        println!("## Claims, {label}\n");
        println!("{}", summary_table(&claims.from_5deg));
        println!("{}", summary_table(&claims.from_20deg));
        println!("{}", summary_table(&claims.goto_3m));
        println!(
            "backstepping and sliding mode settle faster than PID and pole placement: {}\n\
             ... and overshoot less: {}\n\
             printed fails to track 3 m while additive tracks: {}\n",
            claims.nonlinear_settle_faster,
            claims.nonlinear_overshoot_less,
            claims.printed_fails_additive_tracks
        );
        assert_eq!(claims.from_5deg.len(), 4);
        assert!(
            claims
                .from_5deg
                .iter()
                .chain(&claims.from_20deg)
                .all(|s| s.passed == s.runs)
        );
        // Erratum 1, as simulated: the printed form ends far from the target (with biased
        // sensors its drift is a random walk that may pass through the band; with ideal
        // sensors it never settles, asserted below).
        let band = common::scenario("goto_3m")
            .pass
            .final_position_error
            .unwrap_or(0.05);
        assert!(
            claims
                .goto_3m
                .iter()
                .filter(|s| s.controller.ends_with("(printed)"))
                .all(|s| s
                    .median_final_position_error
                    .is_some_and(|e| e > 2.0 * band)),
            "{:?}",
            claims.goto_3m
        );
        // Backstepping settles fastest from both angles.
        assert_eq!(claims.from_5deg[0].controller, "backstepping");
        assert_eq!(claims.from_20deg[0].controller, "backstepping");
        if label == "ideal sensors" {
            assert!(claims.printed_fails_additive_tracks);
            assert!(
                claims
                    .goto_3m
                    .iter()
                    .filter(|s| s.controller.ends_with("(printed)"))
                    .all(|s| s.position_settled == 0)
            );
        }
    }
}
