//! The model both `benches/predict.rs` and `examples/predict_timing.rs` time: the size that
//! `railtwin reproduce` fits (496 training points, 12 features with the "physics" transform,
//! 20 outputs on 8 distinct kernel widths), with 18 points to predict (the paper's train's
//! wagons) and EN 14363-like limits. The values are pseudo-random (a fixed LCG): the cost does
//! not depend on them.

use surrogate_core::{IsoOutput, IsoRbfSurrogate, Limits, Scaling, Transform};

/// (the model, the raw inputs of 18 points (18, 9) row-major, the limits of its 20 outputs).
pub fn paper_sized_model() -> (IsoRbfSurrogate, Vec<f64>, Limits) {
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
    let model = IsoRbfSurrogate::new(transform, scaling, &train, l, &outputs).unwrap();
    let raw: Vec<f64> = (0..18 * d_raw).map(|_| 0.2 + next()).collect();
    let limits = Limits {
        limit: vec![0.8; m],
        distance_threshold: 3.0,
    };
    (model, raw, limits)
}
