//! Benchmark: checking every certificate file of the bundled spec (the committed copies in
//! `tests/fixtures/accepted/`, as `twsbr design --certificates` writes them). The target is
//! under 1 s for all of them.

use std::path::Path;

use criterion::{Criterion, criterion_group, criterion_main};

fn bench_check(c: &mut Criterion) {
    let directory = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/accepted");
    let files = match certcheck::certificate_files(&directory) {
        Ok(files) if !files.is_empty() => files,
        other => panic!(
            "no certificate fixtures in {}: {other:?}",
            directory.display()
        ),
    };
    let texts: Vec<(String, String)> = files
        .iter()
        .map(|path| {
            let text = std::fs::read_to_string(path)
                .unwrap_or_else(|error| panic!("cannot read {}: {error}", path.display()));
            (path.display().to_string(), text)
        })
        .collect();
    let mut group = c.benchmark_group("bundled_certificates");
    group.sample_size(20);
    group.bench_function("check_all", |b| {
        b.iter(|| {
            texts
                .iter()
                .all(|(path, text)| certcheck::check_text(path, text).is_ok_and(|v| v.accepted()))
        })
    });
    group.finish();
}

criterion_group!(benches, bench_check);
criterion_main!(benches);
