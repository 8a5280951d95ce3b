//! Times one twin prediction (the model of `benches/predict.rs`: 18 points, 496 training
//! points, 12 features, 20 outputs on 8 widths) as the minimum and median over batches, which
//! a machine shared with other work disturbs less than criterion's mean. `predict_in` alone
//! and with the EN 14363 verdict. `RAILTWIN_NO_SIMD=1` times the generic code.
use surrogate_core::{IsoOutput, IsoRbfSurrogate, Limits, Scaling, Transform, Workspace};

fn main() {
    let (l, d_raw, m) = (496usize, 9usize, 20usize);
    let d = d_raw + 3;
    let mut state = 1u64;
    let mut next = move || {
        state = state
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1);
        (state >> 11) as f64 / (1u64 << 53) as f64
    };
    let train: Vec<f64> = (0..l * d).map(|_| 3.0 * next() - 1.5).collect();
    let outputs: Vec<IsoOutput> = (0..m)
        .map(|j| IsoOutput {
            sigma: 1.0 + (j % 8) as f64 * 0.4,
            support: (0..l).collect(),
            dual_coef: (0..l).map(|_| next() - 0.5).collect(),
            intercept: 0.0,
            residual_std: 0.2,
        })
        .collect();
    let scaling = Scaling {
        raw_min: vec![0.0; d_raw],
        raw_max: vec![1e6; d_raw],
        feature_mean: vec![0.0; d],
        feature_scale: vec![1.0; d],
        output_mean: vec![0.0; m],
        output_scale: vec![1.0; m],
    };
    let transform = Transform::Physics {
        radius: 0,
        superelevation: 1,
        speed: 4,
        gravity_mps2: 9.81,
        contact_point_distance_m: 1.5,
    };
    let s = IsoRbfSurrogate::new(transform, scaling, &train, l, &outputs).unwrap();
    let raw: Vec<f64> = (0..18 * d_raw).map(|_| 0.2 + next()).collect();
    let limits = Limits {
        limit: vec![0.8; m],
        distance_threshold: 3.0,
    };
    let mut ws = Workspace::default();
    let (batches, per_batch) = (400, 20);
    let mut time = |with_verdict: bool| {
        let mut per_call: Vec<f64> = (0..batches)
            .map(|_| {
                let t = std::time::Instant::now();
                for _ in 0..per_batch {
                    let p = s.predict_in(&mut ws, std::hint::black_box(&raw)).unwrap();
                    if with_verdict {
                        std::hint::black_box(p.verdict(&limits).unwrap());
                    } else {
                        std::hint::black_box(p);
                    }
                }
                t.elapsed().as_secs_f64() / per_batch as f64 * 1e6
            })
            .collect();
        per_call.sort_by(f64::total_cmp);
        (per_call[0], per_call[batches / 2])
    };
    time(true); // warm-up
    let (min_p, med_p) = time(false);
    let (min_v, med_v) = time(true);
    println!(
        "predict_in: min {min_p:.1} us, median {med_p:.1} us; with verdict: min {min_v:.1} us, \
         median {med_v:.1} us"
    );
}
