//! Speed of one twin prediction: 18 wagons (the paper's train) through models of the size
//! `railtwin reproduce` fits (496 training points, 12 features with the "physics" transform,
//! 20 outputs): the isotropic LS-SVM / SVR engine (8 distinct kernel widths) with the EN 14363
//! verdict, and the ARD engine as the GP (std bases of rank 150) and as the LS-SVM-ARD.

use criterion::{criterion_group, criterion_main, Criterion};
use surrogate_core::{ArdWorkspace, Workspace};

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
    for (name, with_std) in [
        ("ard_gp_18_points_496_train_20_outputs_rank_150", true),
        ("ard_lssvm_18_points_496_train_20_outputs", false),
    ] {
        let (s, raw, _) = common::paper_sized_ard(with_std);
        let mut ws = ArdWorkspace::default();
        c.bench_function(name, |b| {
            b.iter(|| std::hint::black_box(s.predict_in(&mut ws, std::hint::black_box(&raw))))
        });
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
