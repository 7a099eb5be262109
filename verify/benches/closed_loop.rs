//! Benchmark: one closed-loop run of 10 s at the spec's 200 Hz (2000 controller steps,
//! 10 000 RK4 steps of the compiled nonlinear plant, sensors with noise) on the bundled
//! spec, with each float reference controller and each controller of the linked
//! fixed-point firmware. The target is under 5 ms per run.

// The bundled spec's firmware adapter (`Linked`), shared with the integration tests.
#[path = "../tests/common/mod.rs"]
mod common;

use common::Linked;

use criterion::{Criterion, criterion_group, criterion_main};
use model_spec::Spec;
use verify::report::ControllerSetup;
use verify::{Controller, ControllerKind, FixedController, Plant, RunOptions, run_scenario};

fn bench_closed_loop(c: &mut Criterion) {
    let spec = match Spec::bundled() {
        Ok(spec) => spec,
        Err(diagnostics) => panic!("the bundled spec must validate:\n{diagnostics}"),
    };
    let design = design::design(&spec);
    let Some(base) = spec.scenarios.iter().find(|s| s.name == "tilt_5deg") else {
        panic!("the bundled spec has tilt_5deg");
    };
    let mut scenario = base.clone();
    scenario.duration = 10.0;
    scenario.pass.settle_time = 10.0;
    let options = RunOptions::default();
    let mut group = c.benchmark_group("closed_loop_10s_200Hz");
    group.sample_size(50);
    for kind in ControllerKind::PAPER {
        let mut plant = match Plant::from_spec(&spec) {
            Ok(plant) => plant,
            Err(error) => panic!("plant: {error}"),
        };
        let float = match ControllerSetup::nominal(kind).build(&spec, &design) {
            Ok(controller) => controller,
            Err(error) => panic!("{kind}: {error}"),
        };
        let Some(fixed) = FixedController::named(&Linked, kind) else {
            panic!("the firmware has {kind}");
        };
        let controllers: [(&str, Box<dyn Controller>); 2] =
            [("float", Box::new(float)), ("fixed", Box::new(fixed))];
        for (side, mut controller) in controllers {
            group.bench_function(format!("{side}/{}", kind.name()), |b| {
                b.iter(|| {
                    run_scenario(&spec, &mut plant, &mut *controller, &scenario, 7, &options)
                        .map(|run| run.series.len())
                })
            });
        }
    }
    group.finish();
}

criterion_group!(benches, bench_closed_loop);
criterion_main!(benches);
