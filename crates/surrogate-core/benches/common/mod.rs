//! The models `benches/predict.rs` and `examples/predict_timing.rs` time: the size that
//! `railtwin reproduce` fits (496 training points, 12 features with the "physics" transform,
//! 20 outputs on 8 distinct kernel widths), with 18 points to predict (the paper's train's
//! wagons) and EN 14363-like limits. The values are pseudo-random (a fixed LCG): the cost does
//! not depend on them.

use surrogate_core::{
    ArdOutput, ArdRbfSurrogate, ArdStdBasis, IsoOutput, IsoRbfSurrogate, Limits, Scaling, Transform,
};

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

/// A GP of the size `railtwin reproduce` fits with its std (the ARD kernel: a length scale
/// per feature and output; std bases of rank 150), or without std bases the LS-SVM-ARD; with
/// the 18 points and the limits of [`paper_sized_model`]. The bases are pseudo-random columns,
/// not eigenvectors: the cost does not depend on their values.
#[allow(dead_code)] // (the predict_timing example uses only the isotropic model)
pub fn paper_sized_ard(with_std: bool) -> (ArdRbfSurrogate, Vec<f64>, Limits) {
    let (l, d_raw, m, rank) = (496usize, 9usize, 20usize, 150usize);
    let d = d_raw + 3;
    let mut state = 7u64;
    let mut next = move || {
        state = state
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1);
        (state >> 11) as f64 / (1u64 << 53) as f64
    };
    let train: Vec<f64> = (0..l * d).map(|_| 3.0 * next() - 1.5).collect();
    let outputs: Vec<ArdOutput> = (0..m)
        .map(|_| ArdOutput {
            length_scale: (0..d).map(|_| 0.5 + 2.0 * next()).collect(),
            amplitude: 1.0,
            dual_coef: (0..l).map(|_| next() - 0.5).collect(),
            intercept: 0.0,
            residual_std: 0.2,
            std_basis: with_std.then(|| ArdStdBasis {
                noise: 1e-2,
                rank,
                basis: (0..l * rank).map(|_| (next() - 0.5) * 0.1).collect(),
                eigenvalues: (0..=rank).map(|i| 40.0 * 0.97f64.powi(i as i32)).collect(),
            }),
        })
        .collect();
    let (_, raw, limits) = paper_sized_model();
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
    let model = ArdRbfSurrogate::new(transform, scaling, &train, l, &outputs, 1e-3).unwrap();
    (model, raw, limits)
}
