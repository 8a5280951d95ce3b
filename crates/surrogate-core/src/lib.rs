//! Evaluation of the fitted kernel surrogates: what the digital twin computes after every LTD
//! run, for every wagon, from its surrogate inputs.
//!
//! The models are fitted in Python (`railtwin.surrogate`, the paper's LS-SVM and SVR with one
//! isotropic RBF width per output); this crate only evaluates them. Python hands over the
//! fitted arrays once ([`IsoRbfSurrogate::new`]), then each call does, for n points:
//!
//! 1. the input transform (the raw inputs, or with [`Transform::Physics`] also 1/R, ln R and the
//!    unbalanced acceleration) and the standardisation;
//! 2. the squared distances to the L training points, once for all outputs; outputs that share
//!    a kernel width share one kernel row ([`exp_nonpositive_slice`]); points go in blocks with
//!    the vector along the points, so no sum is split across vector lanes;
//! 3. the outputs in physical units, their constant residual std, the per-input range flags and
//!    the distance to the nearest training point;
//! 4. optionally ([`Limits`]) the EN 14363 utilisation, the exceedance probability
//!    P(|y| > limit) for y ~ N(mean, std^2), and the extrapolation flag.
//!
//! Why in Rust: the same work in numpy is some thirty array calls, whose fixed costs (each a few
//! microseconds, more right after an LTD run has flushed the caches) add up to several times the
//! arithmetic at the twin's 18 wagons. One call keeps the whole add-on of the twin at a few per
//! cent of the LTD run. The numbers agree with the numpy evaluation to rounding (the tests of
//! `tests/test_twin_kernel.py` hold them to it).

use thiserror::Error;

mod ard;
mod exp;

pub use ard::{ArdOutput, ArdPrediction, ArdRbfSurrogate, ArdStdBasis, ArdWorkspace};
pub use exp::{exp_nonpositive, exp_nonpositive_slice, EXP_FLOOR_ARG};

/// Errors of the evaluation: a model or an input that does not fit.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum SurrogateError {
    /// Bad model arrays or bad inputs (shapes, NaN, non-positive widths, ...).
    #[error("{0}")]
    InvalidInput(String),
}

/// Result alias of the crate.
pub type SurrogateResult<T> = Result<T, SurrogateError>;

fn invalid<T>(msg: impl Into<String>) -> SurrogateResult<T> {
    Err(SurrogateError::InvalidInput(msg.into()))
}

/// Which model features are computed from the raw inputs (`railtwin.surrogate.transforms`).
#[derive(Clone, Debug, PartialEq)]
pub enum Transform {
    /// The raw inputs as they are (the paper's).
    Paper,
    /// The raw inputs, then 1/R (1/m), ln(R / 1 m) and v^2/R - g E / d_cp (m/s^2), from the
    /// columns `radius`, `superelevation` and `speed` of the raw inputs.
    Physics {
        /// Column of the radius, m.
        radius: usize,
        /// Column of the superelevation, m.
        superelevation: usize,
        /// Column of the mean speed, m/s.
        speed: usize,
        /// Gravity, m/s^2 (the cores' value).
        gravity_mps2: f64,
        /// Contact-point distance, m (the cores' value).
        contact_point_distance_m: f64,
    },
}

impl Transform {
    fn extra(&self) -> usize {
        match self {
            Transform::Paper => 0,
            Transform::Physics { .. } => 3,
        }
    }

    /// Writes the model features of one raw row into `out` (raw.len() + extra values).
    fn apply(&self, raw: &[f64], out: &mut [f64]) -> SurrogateResult<()> {
        out[..raw.len()].copy_from_slice(raw);
        if let Transform::Physics {
            radius,
            superelevation,
            speed,
            gravity_mps2,
            contact_point_distance_m,
        } = *self
        {
            let (r, e, v) = (raw[radius], raw[superelevation], raw[speed]);
            if r <= 0.0 {
                return invalid("the 'physics' inputs need a positive radius_m");
            }
            let d = raw.len();
            out[d] = 1.0 / r;
            out[d + 1] = r.ln();
            out[d + 2] = v * v / r - gravity_mps2 * e / contact_point_distance_m;
        }
        Ok(())
    }
}

/// One kernel width and the outputs that use it.
#[derive(Clone, Debug)]
struct Group {
    /// -1 / (2 sigma^2), sigma in standardised feature units.
    gamma: f64,
    /// Training rows with a non-zero coefficient in any of the group's outputs (None: all).
    rows: Option<Vec<usize>>,
    /// Dual coefficients, one contiguous run per output: (outs.len(), rows).
    coef: Vec<f64>,
    /// Output columns of the group.
    outs: Vec<usize>,
}

/// A fitted multi-output isotropic-RBF surrogate (LS-SVM or SVR): y_j(x) = b_j + sum_l a_jl
/// exp(-|z - z_l|^2 / (2 sigma_j^2)) on standardised features z, then scaled back.
#[derive(Clone, Debug)]
pub struct IsoRbfSurrogate {
    /// Raw inputs per point.
    d_raw: usize,
    /// Model features per point (after the transform).
    d: usize,
    /// Training points.
    l: usize,
    /// Outputs.
    m: usize,
    transform: Transform,
    raw_min: Vec<f64>,
    raw_max: Vec<f64>,
    feature_mean: Vec<f64>,
    feature_scale: Vec<f64>,
    output_mean: Vec<f64>,
    output_scale: Vec<f64>,
    /// Constant std of each output in standardised units (RMS LOO / CV residual).
    residual_std: Vec<f64>,
    intercept: Vec<f64>,
    /// Standardised training features, row-major (l, d).
    train: Vec<f64>,
    groups: Vec<Group>,
}

/// The fitted arrays of one output (standardised units).
#[derive(Clone, Debug)]
pub struct IsoOutput {
    /// Kernel width sigma.
    pub sigma: f64,
    /// Training rows of the support vectors.
    pub support: Vec<usize>,
    /// Their dual coefficients.
    pub dual_coef: Vec<f64>,
    /// Bias b.
    pub intercept: f64,
    /// Constant std (RMS LOO / CV residual).
    pub residual_std: f64,
}

/// Everything but the per-output arrays of [`IsoRbfSurrogate::new`].
#[derive(Clone, Debug)]
pub struct Scaling {
    /// Training range of each raw input, physical units.
    pub raw_min: Vec<f64>,
    /// See `raw_min`.
    pub raw_max: Vec<f64>,
    /// Mean and scale of each model feature (standardisation).
    pub feature_mean: Vec<f64>,
    /// See `feature_mean`.
    pub feature_scale: Vec<f64>,
    /// Mean and scale of each output.
    pub output_mean: Vec<f64>,
    /// See `output_mean`.
    pub output_scale: Vec<f64>,
}

fn all_finite(name: &str, v: &[f64]) -> SurrogateResult<()> {
    if v.iter().all(|x| x.is_finite()) {
        Ok(())
    } else {
        invalid(format!("{name} contains NaN or infinite values"))
    }
}

impl IsoRbfSurrogate {
    /// A surrogate from its fitted arrays: `train` the standardised training features (l, d)
    /// row-major, one [`IsoOutput`] per output.
    pub fn new(
        transform: Transform,
        scaling: Scaling,
        train: &[f64],
        l: usize,
        outputs: &[IsoOutput],
    ) -> SurrogateResult<Self> {
        let d_raw = scaling.raw_min.len();
        let d = d_raw + transform.extra();
        let m = outputs.len();
        if l == 0 || d_raw == 0 || m == 0 {
            return invalid("a surrogate needs training points, inputs and outputs");
        }
        if scaling.raw_max.len() != d_raw
            || scaling.feature_mean.len() != d
            || scaling.feature_scale.len() != d
            || scaling.output_mean.len() != m
            || scaling.output_scale.len() != m
            || train.len() != l * d
        {
            return invalid(format!(
                "surrogate arrays do not fit {d_raw} raw inputs, {d} features, {l} training \
                 points and {m} outputs"
            ));
        }
        if let Transform::Physics {
            radius,
            superelevation,
            speed,
            ..
        } = transform
        {
            if radius.max(superelevation).max(speed) >= d_raw {
                return invalid("physics transform columns out of range");
            }
        }
        for (name, v) in [
            ("raw_min", &scaling.raw_min),
            ("raw_max", &scaling.raw_max),
            ("feature_mean", &scaling.feature_mean),
            ("feature_scale", &scaling.feature_scale),
            ("output_mean", &scaling.output_mean),
            ("output_scale", &scaling.output_scale),
        ] {
            all_finite(name, v)?;
        }
        all_finite("training features", train)?;
        if scaling.feature_scale.iter().any(|&s| s <= 0.0) {
            return invalid("feature scales must be positive");
        }
        let mut sigmas: Vec<f64> = Vec::new();
        for (j, o) in outputs.iter().enumerate() {
            if !(o.sigma.is_finite() && o.sigma > 0.0) {
                return invalid(format!(
                    "output {j}: kernel width must be > 0, got {}",
                    o.sigma
                ));
            }
            if o.support.len() != o.dual_coef.len() || o.support.iter().any(|&r| r >= l) {
                return invalid(format!(
                    "output {j}: support rows and coefficients do not fit"
                ));
            }
            all_finite("dual coefficients", &o.dual_coef)?;
            if !(o.intercept.is_finite() && o.residual_std.is_finite() && o.residual_std >= 0.0) {
                return invalid(format!("output {j}: bad intercept or residual std"));
            }
            if !sigmas.contains(&o.sigma) {
                sigmas.push(o.sigma);
            }
        }
        sigmas.sort_by(f64::total_cmp);
        let groups = sigmas
            .iter()
            .map(|&sigma| {
                let outs: Vec<usize> = (0..m).filter(|&j| outputs[j].sigma == sigma).collect();
                let mut used = vec![false; l];
                for &j in &outs {
                    for &r in &outputs[j].support {
                        used[r] = true;
                    }
                }
                let rows: Vec<usize> = (0..l).filter(|&r| used[r]).collect();
                // a gather of most rows costs as much as computing all of them
                let rows = if rows.len() * 10 > l * 6 {
                    None
                } else {
                    Some(rows)
                };
                let n_rows = rows.as_ref().map_or(l, Vec::len);
                let mut coef = vec![0.0; outs.len() * n_rows];
                for (c, &j) in outs.iter().enumerate() {
                    for (&r, &a) in outputs[j].support.iter().zip(&outputs[j].dual_coef) {
                        let at = match &rows {
                            None => r,
                            Some(rs) => rs.binary_search(&r).expect("row in the union"),
                        };
                        coef[c * n_rows + at] += a;
                    }
                }
                Group {
                    gamma: -0.5 / (sigma * sigma),
                    rows,
                    coef,
                    outs,
                }
            })
            .collect();
        Ok(Self {
            d_raw,
            d,
            l,
            m,
            transform,
            raw_min: scaling.raw_min,
            raw_max: scaling.raw_max,
            feature_mean: scaling.feature_mean,
            feature_scale: scaling.feature_scale,
            output_mean: scaling.output_mean,
            output_scale: scaling.output_scale,
            residual_std: outputs.iter().map(|o| o.residual_std).collect(),
            intercept: outputs.iter().map(|o| o.intercept).collect(),
            train: train.to_vec(),
            groups,
        })
    }

    /// Raw inputs per point.
    pub fn n_inputs(&self) -> usize {
        self.d_raw
    }

    /// Outputs per point.
    pub fn n_outputs(&self) -> usize {
        self.m
    }

    /// Training points.
    pub fn n_train(&self) -> usize {
        self.l
    }

    /// Number of distinct kernel widths (one kernel row each per point).
    pub fn n_widths(&self) -> usize {
        self.groups.len()
    }

    /// Predictions for the `n` points of `raw` ((n, n_inputs) row-major, physical units).
    pub fn predict(&self, raw: &[f64]) -> SurrogateResult<Prediction> {
        let mut ws = Workspace::default();
        self.predict_in(&mut ws, raw)
    }

    /// [`Self::predict`] with the scratch buffers of `ws`.
    pub fn predict_in(&self, ws: &mut Workspace, raw: &[f64]) -> SurrogateResult<Prediction> {
        if !raw.len().is_multiple_of(self.d_raw) {
            return invalid(format!(
                "inputs of {} values are not rows of {} inputs",
                raw.len(),
                self.d_raw
            ));
        }
        all_finite("inputs", raw)?;
        let n = raw.len() / self.d_raw;
        let mut pred = Prediction {
            n,
            m: self.m,
            d_raw: self.d_raw,
            mean: vec![0.0; n * self.m],
            std: vec![0.0; n * self.m],
            outside: vec![false; n * self.d_raw],
            distance: vec![0.0; n],
        };
        let mut z = vec![0.0; self.d];
        ws.z.resize(self.d, [0.0; LANES]);
        ws.d2.resize(self.l, [0.0; LANES]);
        ws.k.resize(self.l, [0.0; LANES]);
        ws.out.resize(self.m, [0.0; LANES]);
        for start in (0..n).step_by(LANES) {
            let b = (n - start).min(LANES);
            for zk in ws.z.iter_mut() {
                *zk = [0.0; LANES]; // padding lanes of a partial block: ignored
            }
            for p in 0..b {
                let i = start + p;
                let row = &raw[i * self.d_raw..(i + 1) * self.d_raw];
                for (j, &x) in row.iter().enumerate() {
                    pred.outside[i * self.d_raw + j] = x < self.raw_min[j] || x > self.raw_max[j];
                }
                self.transform.apply(row, &mut z)?;
                for (k, &zk) in z.iter().enumerate() {
                    ws.z[k][p] = (zk - self.feature_mean[k]) / self.feature_scale[k];
                }
            }
            dispatch::block(self, ws);
            for p in 0..b {
                let i = start + p;
                pred.distance[i] = ws.min_d2[p].sqrt();
                for j in 0..self.m {
                    let y = ws.out[j][p];
                    pred.mean[i * self.m + j] =
                        (y + self.intercept[j]) * self.output_scale[j] + self.output_mean[j];
                    pred.std[i * self.m + j] = self.residual_std[j] * self.output_scale[j];
                }
            }
        }
        Ok(pred)
    }
}

/// Points evaluated together, one vector register of them on AVX-512: every array below holds
/// a block's points along its last, fixed-size axis.
const LANES: usize = 8;

/// The evaluation of one block of [`LANES`] points, compiled once per instruction set in
/// [`dispatch`]. Every loop is elementwise along the points, with no reduction across lanes, so
/// the compiler vectorises it at the full register width and each point's sums run in the same
/// order on every machine:
///
/// - `ws.z` (d): the standardised features;
/// - `ws.d2` (l): squared distances to each training point, their minimum in `ws.min_d2`;
/// - per kernel width, `ws.k` (rows) its kernel values, then each of its outputs' dual sums
///   into `ws.out` (m): the standardised outputs less their intercept.
#[inline(always)]
fn block_body(s: &IsoRbfSurrogate, ws: &mut Workspace) {
    let (l, d) = (s.l, s.d);
    let z = &ws.z[..d];
    let d2 = &mut ws.d2[..l];
    let mut min_d2 = [f64::INFINITY; LANES];
    for (t, row) in s.train.chunks_exact(d).zip(d2.iter_mut()) {
        let mut acc = [0.0; LANES];
        for (&tf, zf) in t.iter().zip(z) {
            for i in 0..LANES {
                let diff = zf[i] - tf;
                acc[i] += diff * diff;
            }
        }
        for i in 0..LANES {
            min_d2[i] = min_d2[i].min(acc[i]);
        }
        *row = acc;
    }
    ws.min_d2 = min_d2;
    for g in &s.groups {
        let n_rows = g.rows.as_ref().map_or(l, Vec::len);
        let k = &mut ws.k[..n_rows];
        // one flat, elementwise pass: the kernel value of each (training point, lane)
        match &g.rows {
            None => {
                for (kv, &dv) in k.as_flattened_mut().iter_mut().zip(d2.as_flattened()) {
                    *kv = exp_nonpositive(g.gamma * dv);
                }
            }
            Some(rows) => {
                for (kv, &r) in k.iter_mut().zip(rows) {
                    for (x, &dv) in kv.iter_mut().zip(&d2[r]) {
                        *x = exp_nonpositive(g.gamma * dv);
                    }
                }
            }
        }
        for (c, &j) in g.outs.iter().enumerate() {
            let mut acc = [0.0; LANES];
            for (kv, &a) in k.iter().zip(&g.coef[c * n_rows..(c + 1) * n_rows]) {
                for i in 0..LANES {
                    acc[i] += kv[i] * a;
                }
            }
            ws.out[j] = acc;
        }
    }
}

/// The block evaluation for the widest instruction set the CPU has (AVX-512 target features
/// need Rust 1.89, the workspace's rust-version). Wider vectors only change
/// how many lanes run at once; no fused multiply-add is enabled, so every lane does the same
/// IEEE operations and the results are the same on every machine.
mod dispatch {
    use super::{block_body, IsoRbfSurrogate, Workspace};

    #[cfg(target_arch = "x86_64")]
    #[allow(unsafe_code)]
    pub(super) fn block(s: &IsoRbfSurrogate, ws: &mut Workspace) {
        use std::sync::OnceLock;
        static LEVEL: OnceLock<u8> = OnceLock::new();
        let level = *LEVEL.get_or_init(|| {
            if std::env::var_os("RAILTWIN_NO_SIMD").is_some() {
                0
            } else if is_x86_feature_detected!("avx512f") {
                2
            } else if is_x86_feature_detected!("avx2") {
                1
            } else {
                0
            }
        });
        // SAFETY: each branch runs only where the CPU reports the features it was compiled for.
        unsafe {
            match level {
                2 => block_avx512(s, ws),
                1 => block_avx2(s, ws),
                _ => block_body(s, ws),
            }
        }
    }

    #[cfg(target_arch = "x86_64")]
    #[allow(unsafe_code)]
    #[target_feature(enable = "avx512f")]
    unsafe fn block_avx512(s: &IsoRbfSurrogate, ws: &mut Workspace) {
        block_body(s, ws)
    }

    #[cfg(target_arch = "x86_64")]
    #[allow(unsafe_code)]
    #[target_feature(enable = "avx2")]
    unsafe fn block_avx2(s: &IsoRbfSurrogate, ws: &mut Workspace) {
        block_body(s, ws)
    }

    #[cfg(not(target_arch = "x86_64"))]
    pub(super) fn block(s: &IsoRbfSurrogate, ws: &mut Workspace) {
        block_body(s, ws)
    }
}

/// Scratch buffers of [`IsoRbfSurrogate::predict_in`], kept between calls.
#[derive(Clone, Debug, Default)]
pub struct Workspace {
    z: Vec<[f64; LANES]>,
    d2: Vec<[f64; LANES]>,
    k: Vec<[f64; LANES]>,
    min_d2: [f64; LANES],
    out: Vec<[f64; LANES]>,
}

/// Predictions for n points (row-major arrays).
#[derive(Clone, Debug, PartialEq)]
pub struct Prediction {
    /// Points.
    pub n: usize,
    /// Outputs per point.
    pub m: usize,
    /// Raw inputs per point.
    pub d_raw: usize,
    /// (n, m) outputs, physical units.
    pub mean: Vec<f64>,
    /// (n, m) their std (the constant residual std of each output).
    pub std: Vec<f64>,
    /// (n, d_raw) raw input outside its training range.
    pub outside: Vec<bool>,
    /// (n,) Euclidean distance to the nearest training point, standardised feature units.
    pub distance: Vec<f64>,
}

/// The EN 14363 side of an assessment: the limit of each output and the distance threshold of
/// the extrapolation flag.
#[derive(Clone, Debug)]
pub struct Limits {
    /// (m,) limit of each output, its units (> 0).
    pub limit: Vec<f64>,
    /// A point farther than this from the training set (standardised units) is extrapolated.
    pub distance_threshold: f64,
}

/// What the twin reports per point beside the [`Prediction`] (row-major arrays).
#[derive(Clone, Debug, PartialEq)]
pub struct Verdict {
    /// (n, m) |mean| / limit.
    pub utilisation: Vec<f64>,
    /// (n, m) P(|y| > limit) for y ~ N(mean, std^2); a zero std gives 0 or 1.
    pub p_exceed: Vec<f64>,
    /// (n, m) utilisation > 1.
    pub exceeded: Vec<bool>,
    /// (n,) any input outside its range, or farther than the threshold.
    pub extrapolated: Vec<bool>,
}

/// Standard normal CDF, 0.5 erfc(-z / sqrt 2) (accurate in both tails).
pub fn normal_cdf(z: f64) -> f64 {
    0.5 * libm::erfc(-z * std::f64::consts::FRAC_1_SQRT_2)
}

impl Prediction {
    /// Utilisation, exceedance probability and flags against `limits`.
    pub fn verdict(&self, limits: &Limits) -> SurrogateResult<Verdict> {
        if limits.limit.len() != self.m {
            return invalid(format!(
                "{} limits given for {} outputs",
                limits.limit.len(),
                self.m
            ));
        }
        if limits.limit.iter().any(|&v| !(v.is_finite() && v > 0.0)) {
            return invalid("limits must be finite and > 0");
        }
        if limits.distance_threshold.is_nan() || limits.distance_threshold < 0.0 {
            return invalid("the distance threshold must be >= 0");
        }
        let nm = self.n * self.m;
        let mut v = Verdict {
            utilisation: vec![0.0; nm],
            p_exceed: vec![0.0; nm],
            exceeded: vec![false; nm],
            extrapolated: vec![false; self.n],
        };
        for i in 0..self.n {
            for j in 0..self.m {
                let at = i * self.m + j;
                let (mu, s, lim) = (self.mean[at], self.std[at], limits.limit[j]);
                let u = mu.abs() / lim;
                v.utilisation[at] = u;
                v.exceeded[at] = u > 1.0;
                v.p_exceed[at] = if s > 0.0 {
                    (normal_cdf((mu - lim) / s) + normal_cdf((-lim - mu) / s)).clamp(0.0, 1.0)
                } else if mu.abs() > lim {
                    1.0
                } else {
                    0.0
                };
            }
            let out = &self.outside[i * self.d_raw..(i + 1) * self.d_raw];
            v.extrapolated[i] =
                out.iter().any(|&o| o) || self.distance[i] > limits.distance_threshold;
        }
        Ok(v)
    }
}

#[cfg(test)]
mod tests;
