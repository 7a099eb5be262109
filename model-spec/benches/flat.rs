//! Benchmark: one evaluation of the bundled spec's six state derivatives (at a fixed state
//! and input), by the tree evaluator and by flat programs: fused and exact over `f64`,
//! exact over intervals.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use model_spec::Spec;
use model_spec::expr::Expr;
use model_spec::flat::{Arithmetic, FlatProgram, Signature};
use model_spec::interval::Interval;

fn bench_flat(c: &mut Criterion) {
    let spec = match Spec::bundled() {
        Ok(spec) => spec,
        Err(diagnostics) => panic!("the bundled spec must validate:\n{diagnostics}"),
    };
    let dynamics = spec.expanded_dynamics();
    let names: Vec<&str> = spec
        .states
        .iter()
        .map(|s| s.name.as_str())
        .chain(spec.inputs.iter().map(|u| u.name.as_str()))
        .collect();
    let point = [0.1, -0.3, 0.5, 0.2, 0.05, 0.1, 1.2, -0.4];
    let nominal = |name: &str| spec.parameter(name);
    let signature = Signature::new(&names).with_constants(&nominal);
    let compile = |arithmetic| match FlatProgram::compile(&dynamics, &signature, arithmetic) {
        Ok(program) => program,
        Err(error) => panic!("{error}"),
    };
    let mut group = c.benchmark_group("bundled_dynamics");
    group.bench_function("tree_f64", |b| {
        let env = |name: &str| {
            names
                .iter()
                .position(|n| *n == name)
                .map(|i| point[i])
                .or_else(|| spec.parameter(name))
        };
        b.iter(|| {
            dynamics
                .iter()
                .map(|e: &Expr| e.eval(&env).unwrap_or(f64::NAN))
                .sum::<f64>()
        })
    });
    for (name, arithmetic) in [
        ("fused_f64", Arithmetic::Fused),
        ("exact_f64", Arithmetic::Exact),
    ] {
        let program = compile(arithmetic);
        let Ok(mut registers) = program.registers::<f64>(&[]) else {
            panic!("the constants evaluate");
        };
        let mut out = vec![0.0; dynamics.len()];
        group.bench_function(name, |b| {
            b.iter(|| {
                let ok = program.eval(&mut registers, black_box(&point), &mut out);
                (ok.is_ok(), out[1])
            })
        });
    }
    let program = compile(Arithmetic::Exact);
    let Ok(mut registers) = program.registers::<Interval>(&[]) else {
        panic!("the constants enclose");
    };
    let boxes = point.map(|x| Interval::new(x - 0.01, x + 0.01).unwrap_or(Interval::ENTIRE));
    let mut out = vec![Interval::ENTIRE; dynamics.len()];
    group.bench_function("exact_interval", |b| {
        b.iter(|| {
            let ok = program.eval(&mut registers, black_box(&boxes), &mut out);
            (ok.is_ok(), out[1])
        })
    });
    group.finish();
}

criterion_group!(benches, bench_flat);
criterion_main!(benches);
