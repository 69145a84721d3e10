//! Kinematics benchmarks: every catalogue model, every compiled variant, the generic
//! evaluator at the same orders and the exact reference.
//!
//! Benchmark ids are `model/label/function`:
//!
//! - `label` is `strategy_order[_segments]` for a compiled variant (`recursive_4`,
//!   `expanded_2`, `magnus_4_8`), `generic_order` for the generic evaluator at every
//!   truncation order the model compiles, `exact` for the exact reference
//!   (`ritz::reference::exact::pose`);
//! - `function` is `tip`, `at` (general `ξ`), `tip_jacobian` or `jacobian_at` (the exact
//!   reference has no Jacobian: `tip` and `at` only).
//!
//! The variants come from `ModelInfo::variants` and `ModelInfo::magnus`, so a new variant
//! is benchmarked as soon as the catalogue has it. Each iteration takes the next `q` (and `ξ`) from a ring of
//! pre-generated random inputs, through `std::hint::black_box`, so nothing is hoisted out
//! of the loop.
//!
//! ```text
//! cargo bench -p ritz-benches --bench kinematics                      # everything
//! cargo bench -p ritz-benches --bench kinematics -- 'planar/recursive_4/'  # a regex filter
//! RITZ_BENCH_MEASUREMENT=3 cargo bench -p ritz-benches --bench kinematics -- spatial
//! ```
//!
//! Times: `RITZ_BENCH_WARM_UP` (s, default 0.3), `RITZ_BENCH_MEASUREMENT` (s, default 1),
//! `RITZ_BENCH_SAMPLES` (default 20); criterion's `--warm-up-time`, `--measurement-time`
//! and `--sample-size` override them. docs/BENCHMARKS.md describes the groups.

use std::hint::black_box;

use criterion::measurement::WallTime;
use criterion::{BenchmarkGroup, BenchmarkId, Criterion, criterion_group, criterion_main};
use ritz::nalgebra::{Matrix3, Vector3};
use ritz::reference::exact::{self, RitzField};
use ritz::reference::generic::GenericKinematics;
use ritz::{Kinematics, ModelInfo, Variant};

mod support;

use support::{RING, Random, config};

/// Inputs of one model: a ring of coordinate vectors and of stations `ξ`.
struct Inputs {
    q: Vec<Vec<f64>>,
    xi: Vec<f64>,
}

impl Inputs {
    /// `q_i` uniform in `[−1, 1]` (curvatures up to about a radian over the beam, shear
    /// angles up to a radian: inside the range the catalogue is tested on), `ξ` uniform in
    /// `[0.05, 0.95]`. Seeded by the model name, so every run times the same inputs.
    fn new(model: &ModelInfo) -> Inputs {
        let mut random = Random::seeded(model.name);
        let n = model.coordinates.len();
        let q = (0..RING)
            .map(|_| (0..n).map(|_| random.uniform(-1.0, 1.0)).collect())
            .collect();
        let xi = (0..RING).map(|_| random.uniform(0.05, 0.95)).collect();
        Inputs { q, xi }
    }
}

/// The four functions of one kinematics: `label/tip`, `label/at`, `label/tip_jacobian`,
/// `label/jacobian_at`.
fn bench_kinematics(
    group: &mut BenchmarkGroup<'_, WallTime>,
    label: &str,
    kinematics: &dyn Kinematics,
    inputs: &Inputs,
) {
    let n = kinematics.n_coordinates();
    group.bench_function(BenchmarkId::new(label, "tip"), |b| {
        let mut i = 0;
        b.iter(|| {
            i = (i + 1) % RING;
            kinematics.tip(black_box(&inputs.q[i]))
        });
    });
    group.bench_function(BenchmarkId::new(label, "at"), |b| {
        let mut i = 0;
        b.iter(|| {
            i = (i + 1) % RING;
            kinematics.at(black_box(inputs.xi[i]), black_box(&inputs.q[i]))
        });
    });
    let mut d_rotation = vec![Matrix3::zeros(); n];
    let mut d_displacement = vec![Vector3::zeros(); n];
    group.bench_function(BenchmarkId::new(label, "tip_jacobian"), |b| {
        let mut i = 0;
        b.iter(|| {
            i = (i + 1) % RING;
            let pose = kinematics.tip_jacobian(
                black_box(&inputs.q[i]),
                &mut d_rotation,
                &mut d_displacement,
            );
            black_box((&d_rotation, &d_displacement));
            pose
        });
    });
    group.bench_function(BenchmarkId::new(label, "jacobian_at"), |b| {
        let mut i = 0;
        b.iter(|| {
            i = (i + 1) % RING;
            let pose = kinematics.jacobian_at(
                black_box(inputs.xi[i]),
                black_box(&inputs.q[i]),
                &mut d_rotation,
                &mut d_displacement,
            );
            black_box((&d_rotation, &d_displacement));
            pose
        });
    });
}

/// The exact reference at the tip and at `ξ` (step doubling to about `1e-14`; its cost
/// grows with the total rotation, so with the size of `q`).
fn bench_exact(group: &mut BenchmarkGroup<'_, WallTime>, model: &ModelInfo, inputs: &Inputs) {
    let coordinates = model.coordinates;
    group.bench_function(BenchmarkId::new("exact", "tip"), |b| {
        let mut i = 0;
        b.iter(|| {
            i = (i + 1) % RING;
            let field = RitzField {
                coordinates,
                q: black_box(&inputs.q[i]),
            };
            exact::pose(&field, 1.0).pose
        });
    });
    group.bench_function(BenchmarkId::new("exact", "at"), |b| {
        let mut i = 0;
        b.iter(|| {
            i = (i + 1) % RING;
            let field = RitzField {
                coordinates,
                q: black_box(&inputs.q[i]),
            };
            exact::pose(&field, black_box(inputs.xi[i])).pose
        });
    });
}

/// `strategy_order`, or `strategy_order_segments` for a variant with segments (Magnus),
/// with `_v2`, `_v3`, … appended should a label repeat (criterion wants unique ids).
fn variant_labels(variants: &[&Variant]) -> Vec<String> {
    let mut labels: Vec<String> = Vec::with_capacity(variants.len());
    for variant in variants {
        let base = match variant.segments {
            Some(segments) => format!("{}_{}_{segments}", variant.path.name(), variant.order),
            None => format!("{}_{}", variant.path.name(), variant.order),
        };
        let mut label = base.clone();
        let mut k = 1;
        while labels.contains(&label) {
            k += 1;
            label = format!("{base}_v{k}");
        }
        labels.push(label);
    }
    labels
}

fn kinematics(c: &mut Criterion) {
    for &model in ritz_catalogue::catalogue() {
        let inputs = Inputs::new(model);
        let mut group = c.benchmark_group(model.name);
        // The series strategies, then Magnus (kept apart in `ModelInfo`).
        let variants: Vec<&Variant> = model.variants.iter().chain(model.magnus).collect();
        for (variant, label) in variants.iter().zip(variant_labels(&variants)) {
            bench_kinematics(&mut group, &label, variant.kinematics, &inputs);
        }
        for order in model.all_orders() {
            let generic = GenericKinematics::new(model.coordinates, order).unwrap_or_else(|e| {
                panic!("{}: generic evaluator at order {order}: {e}", model.name)
            });
            bench_kinematics(&mut group, &format!("generic_{order}"), &generic, &inputs);
        }
        bench_exact(&mut group, model, &inputs);
        group.finish();
    }
}

criterion_group! {
    name = benches;
    config = config();
    targets = kinematics
}
criterion_main!(benches);
