//! Speed of one twin prediction: 18 wagons (the paper's train) through a model of the size
//! `railtwin reproduce` fits (496 training points, 12 features with the "physics" transform,
//! 20 outputs on 8 distinct kernel widths), with the EN 14363 verdict.

use criterion::{criterion_group, criterion_main, Criterion};
use surrogate_core::Workspace;

mod common;

fn bench(c: &mut Criterion) {
    let (s, raw, limits) = common::paper_sized_model();
    let mut ws = Workspace::default();
    c.bench_function("iso_rbf_18_points_496_train_20_outputs", |b| {
        b.iter(|| {
            let p = s.predict_in(&mut ws, std::hint::black_box(&raw)).unwrap();
            std::hint::black_box(p.verdict(&limits).unwrap())
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
