//! Benchmark: the whole design of the bundled spec (what `twsbr design` computes), and the
//! spec validation in front of it. The target is well under 1 s in release.

use criterion::{Criterion, criterion_group, criterion_main};
use model_spec::Spec;

fn bench_design(c: &mut Criterion) {
    let spec = match Spec::bundled() {
        Ok(spec) => spec,
        Err(diagnostics) => panic!("the bundled spec must validate:\n{diagnostics}"),
    };
    let mut group = c.benchmark_group("bundled_spec");
    group.sample_size(20);
    group.bench_function("validate", |b| b.iter(|| Spec::bundled().is_ok()));
    group.bench_function("design", |b| b.iter(|| design::design(&spec).complete()));
    group.finish();
}

criterion_group!(benches, bench_design);
criterion_main!(benches);
