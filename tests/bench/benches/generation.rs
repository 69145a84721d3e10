//! Generation time of the whole committed catalogue (`ritz_codegen::catalogue::generate`:
//! expansion, emission and formatting of every variant, in memory — what `cargo codegen`
//! does before comparing or writing files). The issue's target: under 1 s in release.
//!
//! ```text
//! cargo bench -p ritz-benches --bench generation
//! ```

use criterion::{Criterion, criterion_group, criterion_main};

fn generation(c: &mut Criterion) {
    let mut group = c.benchmark_group("catalogue");
    group.sample_size(10);
    group.bench_function("generate", |b| {
        b.iter(|| ritz_codegen::catalogue::generate().expect("the catalogue generates"))
    });
    group.finish();
}

criterion_group!(benches, generation);
criterion_main!(benches);
