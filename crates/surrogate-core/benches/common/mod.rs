//! The models `benches/predict.rs` and `examples/predict_timing.rs` time: the size that
//! `railtwin reproduce` fits (496 training points, 12 features with the "physics" transform,
//! 20 outputs), with 18 points to predict (the paper's train's wagons) and EN 14363-like
//! limits. The values are pseudo-random (a fixed LCG): the cost does not depend on them.

use surrogate_core::{
    ArdOutput, ArdRbfSurrogate, ArdStdBasis, IsoOutput, IsoRbfSurrogate, Limits, Scaling, Transform,
};

/// Training points, raw inputs, outputs.
const L: usize = 496;
const D_RAW: usize = 9;
const M: usize = 20;
/// Model features: the raw inputs and the 3 the physics transform adds.
const D: usize = D_RAW + 3;

/// Uniform numbers in [0, 1) from a 64-bit LCG started at `seed`.
fn uniform(seed: u64) -> impl FnMut() -> f64 {
    let mut state = seed;
    move || {
        state = state
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1);
        (state >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// The identity standardisation over a wide raw range, and the physics transform.
fn scaling_and_transform() -> (Scaling, Transform) {
    let scaling = Scaling {
        raw_min: vec![0.0; D_RAW],
        raw_max: vec![1e6; D_RAW],
        feature_mean: vec![0.0; D],
        feature_scale: vec![1.0; D],
        output_mean: vec![0.0; M],
        output_scale: vec![1.0; M],
    };
    let transform = Transform::Physics {
        radius: 0,
        superelevation: 1,
        speed: 4,
        gravity_mps2: 9.81,
        contact_point_distance_m: 1.5,
    };
    (scaling, transform)
}

/// The 18 points to predict (18, 9) row-major and the limits of the 20 outputs.
fn points_and_limits() -> (Vec<f64>, Limits) {
    let mut next = uniform(2);
    let raw: Vec<f64> = (0..18 * D_RAW).map(|_| 0.2 + next()).collect();
    let limits = Limits {
        limit: vec![0.8; M],
        distance_threshold: 3.0,
    };
    (raw, limits)
}

/// The isotropic LS-SVM / SVR engine's model (20 outputs on 8 distinct kernel widths), the
/// points and the limits.
pub fn paper_sized_model() -> (IsoRbfSurrogate, Vec<f64>, Limits) {
    let mut next = uniform(1);
    let train: Vec<f64> = (0..L * D).map(|_| 3.0 * next() - 1.5).collect();
    let outputs: Vec<IsoOutput> = (0..M)
        .map(|j| IsoOutput {
            sigma: 1.0 + (j % 8) as f64 * 0.4,
            support: (0..L).collect(),
            dual_coef: (0..L).map(|_| next() - 0.5).collect(),
            intercept: 0.0,
            residual_std: 0.2,
        })
        .collect();
    let (scaling, transform) = scaling_and_transform();
    let model = IsoRbfSurrogate::new(transform, scaling, &train, L, &outputs).unwrap();
    let (raw, limits) = points_and_limits();
    (model, raw, limits)
}

/// The ARD engine's model (a length scale per feature and output) as the GP, with std bases
/// of rank 150, or without them as the LS-SVM-ARD; the points and the limits. The bases are
/// pseudo-random columns, not eigenvectors: the cost does not depend on their values.
#[allow(dead_code)] // (the predict_timing example uses only the isotropic model)
pub fn paper_sized_ard(with_std: bool) -> (ArdRbfSurrogate, Vec<f64>, Limits) {
    const RANK: usize = 150;
    let mut next = uniform(7);
    let train: Vec<f64> = (0..L * D).map(|_| 3.0 * next() - 1.5).collect();
    let outputs: Vec<ArdOutput> = (0..M)
        .map(|_| ArdOutput {
            length_scale: (0..D).map(|_| 0.5 + 2.0 * next()).collect(),
            amplitude: 1.0,
            dual_coef: (0..L).map(|_| next() - 0.5).collect(),
            intercept: 0.0,
            residual_std: 0.2,
            std_basis: with_std.then(|| ArdStdBasis {
                noise: 1e-2,
                rank: RANK,
                basis: (0..L * RANK).map(|_| (next() - 0.5) * 0.1).collect(),
                eigenvalues: (0..=RANK).map(|i| 40.0 * 0.97f64.powi(i as i32)).collect(),
            }),
        })
        .collect();
    let (scaling, transform) = scaling_and_transform();
    let model = ArdRbfSurrogate::new(transform, scaling, &train, L, &outputs, 1e-3).unwrap();
    let (raw, limits) = points_and_limits();
    (model, raw, limits)
}
