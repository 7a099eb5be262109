//! Benchmark: the full default suite on the bundled spec (every controller × every
//! scenario float and fixed, the paper's claims, 1000 Monte Carlo draws), as
//! `twsbr verify` runs it minus the report files. The target is under 60 s on 2 cores.
//! Prints each wall time and the median of `TWSBR_SUITE_BENCH_RUNS` runs (default 3).

// The bundled spec's firmware adapter (`Linked`), shared with the integration tests.
#[path = "../tests/common/mod.rs"]
mod common;

use common::Linked;

use std::time::Instant;

use model_spec::Spec;
use verify::suite::{SuiteOptions, run_suite};

fn main() {
    // `cargo test --benches` runs bench targets as tests: nothing to time then.
    if std::env::args().all(|arg| arg != "--bench") {
        return;
    }
    let spec = match Spec::bundled() {
        Ok(spec) => spec,
        Err(diagnostics) => panic!("the bundled spec must validate:\n{diagnostics}"),
    };
    let runs: usize = std::env::var("TWSBR_SUITE_BENCH_RUNS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(3)
        .max(1);
    let mut seconds = Vec::new();
    for i in 0..runs {
        let start = Instant::now();
        // The design is part of what `twsbr verify` does.
        let design = design::design(&spec);
        let result = match run_suite(&Linked, &spec, &design, &SuiteOptions::default(), &|| {}) {
            Ok(result) => result,
            Err(error) => panic!("the suite could not run: {error}"),
        };
        let elapsed = start.elapsed().as_secs_f64();
        println!(
            "suite run {}: {elapsed:.2} s ({} pairs, {} Monte Carlo draws, {} threads)",
            i + 1,
            result.runs.len(),
            result.monte_carlo.runs,
            rayon::current_num_threads()
        );
        seconds.push(elapsed);
    }
    seconds.sort_by(f64::total_cmp);
    println!(
        "suite/default_1000_monte_carlo median: {:.2} s",
        seconds[runs / 2]
    );
}
