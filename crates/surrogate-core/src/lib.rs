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
//!    a kernel width share its kernel values ([`exp_nonpositive`]), summed into their dual sums
//!    as they are computed; points go in blocks with the vector along the points (8 lanes, the
//!    last block of a call 2 or 4 when that holds it), so no sum is split across vector lanes;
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
mod erfc;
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
    /// Dual coefficients, the group's outputs of one training row together: (rows, outs.len()).
    coef: Vec<f64>,
    /// Output columns of the group.
    outs: Vec<usize>,
}

/// Up to [`LANES`] width groups over all training rows side by side, one group per lane, for
/// the few points of a call's last block: one point's kernel values of 8 widths fill a vector
/// that 2 points on 8 lanes would leave three-quarters empty.
#[derive(Clone, Debug)]
struct GroupPack {
    /// -1 / (2 sigma^2) of each lane's group (0 on lanes without a group: ignored).
    gamma: [f64; LANES],
    /// Output slots: the output column of each lane's group in the slot, [`NO_OUTPUT`] where
    /// the group has fewer outputs.
    outs: Vec<[usize; LANES]>,
    /// Dual coefficients per training row, output slot and lane: (l, outs.len(), LANES), the
    /// group's own row coefficients, 0 where the slot has no output.
    coef: Vec<f64>,
}

/// An output slot of a [`GroupPack`] lane that holds no output.
const NO_OUTPUT: usize = usize::MAX;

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
    /// The groups over all rows (`rows` None), [`LANES`] to a pack.
    packs: Vec<GroupPack>,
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
                        coef[at * outs.len() + c] += a;
                    }
                }
                Group {
                    gamma: -0.5 / (sigma * sigma),
                    rows,
                    coef,
                    outs,
                }
            })
            .collect::<Vec<Group>>();
        let dense: Vec<&Group> = groups.iter().filter(|g| g.rows.is_none()).collect();
        let packs = dense
            .chunks(LANES)
            .map(|pack| {
                let slots = pack.iter().map(|g| g.outs.len()).max().unwrap_or(0);
                let mut gamma = [0.0; LANES];
                let mut outs = vec![[NO_OUTPUT; LANES]; slots];
                let mut coef = vec![0.0; l * slots * LANES];
                for (lane, g) in pack.iter().enumerate() {
                    gamma[lane] = g.gamma;
                    let n_outs = g.outs.len();
                    for (c, &j) in g.outs.iter().enumerate() {
                        outs[c][lane] = j;
                        for r in 0..l {
                            coef[(r * slots + c) * LANES + lane] = g.coef[r * n_outs + c];
                        }
                    }
                }
                GroupPack { gamma, outs, coef }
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
            packs,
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

    /// Whether the `points` of a block of `lanes` go through the [`GroupPack`]s: when that
    /// computes no more kernel values (empty lanes included) than the width groups would, on
    /// vectors of [`LANES`] where a narrow block has narrower ones. Only for the last block of
    /// a call: a full block of [`LANES`] points leaves no lane empty.
    fn packs_pay(&self, lanes: usize, points: usize) -> bool {
        let dense = self.groups.iter().filter(|g| g.rows.is_none()).count();
        points < LANES && points * self.packs.len() * LANES <= dense * lanes
    }

    /// Predictions for the `n` points of `raw` ((n, n_inputs) row-major, physical units).
    pub fn predict(&self, raw: &[f64]) -> SurrogateResult<Prediction> {
        let mut ws = Workspace::default();
        self.predict_in(&mut ws, raw)
    }

    /// [`Self::predict`] with the scratch buffers of `ws`.
    pub fn predict_in(&self, ws: &mut Workspace, raw: &[f64]) -> SurrogateResult<Prediction> {
        self.predict_at(dispatch::level(), ws, raw)
    }

    /// [`Self::predict_in`] with the block code of instruction-set `level` (lowered to what
    /// the CPU has), so that the tests can compare the levels.
    fn predict_at(
        &self,
        level: u8,
        ws: &mut Workspace,
        raw: &[f64],
    ) -> SurrogateResult<Prediction> {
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
        ws.z.resize(self.d * LANES, 0.0);
        ws.d2.resize(self.l * LANES, 0.0);
        ws.out.resize(self.m * LANES, 0.0);
        // sums of a group's outputs or of a pack's output slots, never more than m
        ws.acc.resize(self.m * LANES, 0.0);
        for start in (0..n).step_by(LANES) {
            let b = (n - start).min(LANES);
            let lanes = block_lanes(b);
            // padding lanes of a partial block: evaluated, ignored
            ws.z[..self.d * lanes].fill(0.0);
            for p in 0..b {
                let i = start + p;
                let row = &raw[i * self.d_raw..(i + 1) * self.d_raw];
                for (j, &x) in row.iter().enumerate() {
                    pred.outside[i * self.d_raw + j] = x < self.raw_min[j] || x > self.raw_max[j];
                }
                self.transform.apply(row, &mut z)?;
                for (k, &zk) in z.iter().enumerate() {
                    ws.z[k * lanes + p] = (zk - self.feature_mean[k]) / self.feature_scale[k];
                }
            }
            match lanes {
                2 => dispatch::block::<2>(level, self, ws, b),
                4 => dispatch::block::<4>(level, self, ws, b),
                _ => dispatch::block::<LANES>(level, self, ws, b),
            }
            for p in 0..b {
                let i = start + p;
                pred.distance[i] = ws.min_d2[p].sqrt();
                for j in 0..self.m {
                    let y = ws.out[j * lanes + p];
                    pred.mean[i * self.m + j] =
                        (y + self.intercept[j]) * self.output_scale[j] + self.output_mean[j];
                    pred.std[i * self.m + j] = self.residual_std[j] * self.output_scale[j];
                }
            }
        }
        Ok(pred)
    }
}

/// Points evaluated together at most, one vector register of them on AVX-512: the block
/// buffers hold a block's points along their last, fixed-size axis.
const LANES: usize = 8;

/// Lanes of a block of `points` points (<= [`LANES`]): the last block of a call is narrowed
/// to 2 or 4 lanes when that holds its points, so that it does not pay for 8 (the twin's 18
/// wagons are 8 + 8 + 2). Each lane is computed on its own, so a point's bits do not depend on
/// the width of its block.
pub(crate) fn block_lanes(points: usize) -> usize {
    match points {
        0..=2 => 2,
        3..=4 => 4,
        _ => LANES,
    }
}

/// The evaluation of one block of `L` points, compiled once per instruction set (and per `L`)
/// in [`dispatch`]. Every loop is elementwise along the points, with no reduction across lanes,
/// so the compiler vectorises it at the full register width and each point's sums run in the
/// same order on every machine:
///
/// - `ws.z` (d, L): the standardised features;
/// - `ws.d2` (l, L): squared distances to each training point, their minimum in `ws.min_d2`;
/// - per kernel width, training row by training row, the row's kernel values and at once
///   their terms of each of the width's outputs' dual sums, in `ws.acc` (outputs of the width,
///   L), then into `ws.out` (m, L): the standardised outputs less their intercept;
/// - or, for the `points` of a call's last block when [`IsoRbfSurrogate::packs_pay`],
///   point by point the same sums for [`LANES`] widths at once ([`GroupPack`]) and the
///   remaining widths as above. The operations of each sum are the same either way, so are
///   its bits.
///
/// Why the kernel values are not first stored for all rows: the dual sums are chains of
/// dependent additions (one per output and lane); summed in a pass of their own they run at
/// the adder's latency, while next to the exponentials of the following rows they come free.
#[inline(always)]
fn block_body<const L: usize>(s: &IsoRbfSurrogate, ws: &mut Workspace, points: usize) {
    let (l, d) = (s.l, s.d);
    let (z, _) = ws.z[..d * L].as_chunks::<L>();
    let (d2, _) = ws.d2[..l * L].as_chunks_mut::<L>();
    let mut min_d2 = [f64::INFINITY; L];
    for (t, row) in s.train.chunks_exact(d).zip(d2.iter_mut()) {
        let mut acc = [0.0; L];
        for (&tf, zf) in t.iter().zip(z) {
            for i in 0..L {
                let diff = zf[i] - tf;
                acc[i] += diff * diff;
            }
        }
        for i in 0..L {
            min_d2[i] = min_d2[i].min(acc[i]);
        }
        *row = acc;
    }
    ws.min_d2[..L].copy_from_slice(&min_d2);
    let d2 = &*d2;
    let (out, _) = ws.out[..s.m * L].as_chunks_mut::<L>();
    let packed = s.packs_pay(L, points);
    if packed {
        for pack in &s.packs {
            let acc = &mut ws.acc[..pack.outs.len() * LANES];
            // p is the lane of the point in d2 and in out, not an index into one slice
            #[allow(clippy::needless_range_loop)]
            for p in 0..points {
                match pack.outs.len() {
                    1 => pack_sums::<L, 1>(pack, d2, p, acc),
                    2 => pack_sums::<L, 2>(pack, d2, p, acc),
                    3 => pack_sums::<L, 3>(pack, d2, p, acc),
                    4 => pack_sums::<L, 4>(pack, d2, p, acc),
                    _ => pack_sums_any::<L>(pack, d2, p, acc),
                }
                for (slot, sums) in pack.outs.iter().zip(acc.as_chunks::<LANES>().0) {
                    for (&j, &sum) in slot.iter().zip(sums) {
                        if j != NO_OUTPUT {
                            out[j][p] = sum;
                        }
                    }
                }
            }
        }
    }
    for g in &s.groups {
        if packed && g.rows.is_none() {
            continue; // summed in its pack
        }
        let acc = &mut ws.acc[..g.outs.len() * L];
        // the usual few outputs per width with their sums in registers, more through memory
        match g.outs.len() {
            1 => group_sums::<L, 1>(g, d2, acc),
            2 => group_sums::<L, 2>(g, d2, acc),
            3 => group_sums::<L, 3>(g, d2, acc),
            4 => group_sums::<L, 4>(g, d2, acc),
            _ => group_sums_any::<L>(g, d2, acc),
        }
        for (&j, a) in g.outs.iter().zip(acc.as_chunks::<L>().0) {
            out[j] = *a;
        }
    }
}

/// One training row's terms of a width group's dual sums: `sums[c] += coef[c] k` for the
/// kernel values k = exp(gamma d2) of a block's points. (A function, not a closure: closures
/// are not inlined into the `#[target_feature]` callers for sure, and compiled on their own
/// they lose the callers' instruction set.)
#[inline(always)]
fn add_kernel_row<const L: usize>(gamma: f64, d2: &[f64; L], coef: &[f64], sums: &mut [[f64; L]]) {
    let mut k = [0.0; L];
    for i in 0..L {
        k[i] = exp::exp_nonpositive_arg(gamma * d2[i]);
    }
    for (sum, &a) in sums.iter_mut().zip(coef) {
        for i in 0..L {
            sum[i] += k[i] * a;
        }
    }
}

/// The dual sums of a width group of `C` outputs into `acc` ((C, L)): per output and lane
/// the sum over the group's rows, in row order, of coefficient times kernel value.
#[inline(always)]
fn group_sums<const L: usize, const C: usize>(g: &Group, d2: &[[f64; L]], acc: &mut [f64]) {
    let mut sums = [[0.0; L]; C];
    let (coef_rows, _) = g.coef.as_chunks::<C>();
    match &g.rows {
        None => {
            for (dv, coef) in d2.iter().zip(coef_rows) {
                add_kernel_row(g.gamma, dv, coef, &mut sums);
            }
        }
        Some(rows) => {
            for (&r, coef) in rows.iter().zip(coef_rows) {
                add_kernel_row(g.gamma, &d2[r], coef, &mut sums);
            }
        }
    }
    acc.copy_from_slice(sums.as_flattened());
}

/// [`group_sums`] for any number of outputs, the running sums in `acc` itself.
#[inline(always)]
fn group_sums_any<const L: usize>(g: &Group, d2: &[[f64; L]], acc: &mut [f64]) {
    let (sums, _) = acc.as_chunks_mut::<L>();
    sums.fill([0.0; L]);
    let coef_rows = g.coef.chunks_exact(g.outs.len());
    match &g.rows {
        None => {
            for (dv, coef) in d2.iter().zip(coef_rows) {
                add_kernel_row(g.gamma, dv, coef, sums);
            }
        }
        Some(rows) => {
            for (&r, coef) in rows.iter().zip(coef_rows) {
                add_kernel_row(g.gamma, &d2[r], coef, sums);
            }
        }
    }
}

/// One training row's terms of a pack's dual sums for one point: `sums[c][i] += coef[c][i]
/// k[i]` for the kernel values k[i] = exp(gamma[i] d2) of the lanes' widths.
#[inline(always)]
fn add_pack_row(gamma: &[f64; LANES], d2: f64, coef: &[[f64; LANES]], sums: &mut [[f64; LANES]]) {
    let mut k = [0.0; LANES];
    for i in 0..LANES {
        k[i] = exp::exp_nonpositive_arg(gamma[i] * d2);
    }
    for (sum, a) in sums.iter_mut().zip(coef) {
        for i in 0..LANES {
            sum[i] += k[i] * a[i];
        }
    }
}

/// The dual sums of a pack of `S` output slots for point `p` of a block into `acc`
/// ((S, LANES)), over all rows in row order: per lane, term for term the sums of
/// [`group_sums`].
#[inline(always)]
fn pack_sums<const L: usize, const S: usize>(
    pack: &GroupPack,
    d2: &[[f64; L]],
    p: usize,
    acc: &mut [f64],
) {
    let mut sums = [[0.0; LANES]; S];
    let (coef_rows, _) = pack.coef.as_chunks::<LANES>();
    for (dv, coef) in d2.iter().zip(coef_rows.chunks_exact(S)) {
        add_pack_row(&pack.gamma, dv[p], coef, &mut sums);
    }
    acc.copy_from_slice(sums.as_flattened());
}

/// [`pack_sums`] for any number of output slots, the running sums in `acc` itself.
#[inline(always)]
fn pack_sums_any<const L: usize>(pack: &GroupPack, d2: &[[f64; L]], p: usize, acc: &mut [f64]) {
    let (sums, _) = acc.as_chunks_mut::<LANES>();
    sums.fill([0.0; LANES]);
    let (coef_rows, _) = pack.coef.as_chunks::<LANES>();
    for (dv, coef) in d2.iter().zip(coef_rows.chunks_exact(pack.outs.len())) {
        add_pack_row(&pack.gamma, dv[p], coef, sums);
    }
}

/// The block evaluation for the widest instruction set the CPU has (AVX-512 target features
/// need Rust 1.89, the workspace's rust-version). Wider vectors only change
/// how many lanes run at once; no fused multiply-add is enabled, so every lane does the same
/// IEEE operations and the results are the same on every machine.
mod dispatch {
    use super::{block_body, IsoRbfSurrogate, Workspace};

    /// Instruction-set levels of the block code: the generic build (SSE2 on x86_64), AVX2 and
    /// AVX-512.
    pub(crate) const GENERIC: u8 = 0;
    pub(crate) const AVX2: u8 = 1;
    pub(crate) const AVX512: u8 = 2;

    /// The highest level the CPU has.
    #[cfg(target_arch = "x86_64")]
    pub(crate) fn supported() -> u8 {
        use std::sync::OnceLock;
        static SUPPORTED: OnceLock<u8> = OnceLock::new();
        *SUPPORTED.get_or_init(|| {
            if is_x86_feature_detected!("avx512f") {
                AVX512
            } else if is_x86_feature_detected!("avx2") {
                AVX2
            } else {
                GENERIC
            }
        })
    }

    #[cfg(not(target_arch = "x86_64"))]
    pub(crate) fn supported() -> u8 {
        GENERIC
    }

    /// Whether a value of `RAILTWIN_NO_SIMD` asks for the generic code: set to anything but
    /// empty or `0`, the rule of `ltd_core::post`'s dispatch too (one switch for the process).
    pub(crate) fn simd_disabled(value: Option<&std::ffi::OsStr>) -> bool {
        value.is_some_and(|v| !v.is_empty() && v != "0")
    }

    /// The level the predictions use (the isotropic and the ARD engines alike): the highest the
    /// CPU has, or the generic code when the environment sets `RAILTWIN_NO_SIMD`.
    pub(crate) fn level() -> u8 {
        use std::sync::OnceLock;
        static LEVEL: OnceLock<u8> = OnceLock::new();
        *LEVEL.get_or_init(|| {
            if simd_disabled(std::env::var_os("RAILTWIN_NO_SIMD").as_deref()) {
                GENERIC
            } else {
                supported()
            }
        })
    }

    /// The block of `L` lanes with the code of `level`, lowered to the highest level the CPU
    /// has.
    #[cfg(target_arch = "x86_64")]
    #[allow(unsafe_code)]
    pub(super) fn block<const L: usize>(
        level: u8,
        s: &IsoRbfSurrogate,
        ws: &mut Workspace,
        points: usize,
    ) {
        // SAFETY: each branch runs only where the CPU reports the features it was compiled for
        // (`supported` asks the CPU).
        unsafe {
            match level.min(supported()) {
                AVX512 => block_avx512::<L>(s, ws, points),
                AVX2 => block_avx2::<L>(s, ws, points),
                _ => block_body::<L>(s, ws, points),
            }
        }
    }

    #[cfg(target_arch = "x86_64")]
    #[allow(unsafe_code)]
    #[target_feature(enable = "avx512f")]
    unsafe fn block_avx512<const L: usize>(s: &IsoRbfSurrogate, ws: &mut Workspace, points: usize) {
        block_body::<L>(s, ws, points)
    }

    #[cfg(target_arch = "x86_64")]
    #[allow(unsafe_code)]
    #[target_feature(enable = "avx2")]
    unsafe fn block_avx2<const L: usize>(s: &IsoRbfSurrogate, ws: &mut Workspace, points: usize) {
        block_body::<L>(s, ws, points)
    }

    /// `xs[i] = libm::erfc(xs[i])` ([`crate::erfc`]) with the code of `level`, lowered to the
    /// highest level the CPU has.
    #[cfg(target_arch = "x86_64")]
    #[allow(unsafe_code)]
    pub(super) fn erfc_in_place(level: u8, xs: &mut [f64]) {
        // SAFETY: as in `block`
        unsafe {
            match level.min(supported()) {
                AVX512 => erfc_avx512(xs),
                AVX2 => erfc_avx2(xs),
                _ => crate::erfc::erfc_body(xs),
            }
        }
    }

    #[cfg(target_arch = "x86_64")]
    #[allow(unsafe_code)]
    #[target_feature(enable = "avx512f")]
    unsafe fn erfc_avx512(xs: &mut [f64]) {
        crate::erfc::erfc_body(xs)
    }

    #[cfg(target_arch = "x86_64")]
    #[allow(unsafe_code)]
    #[target_feature(enable = "avx2")]
    unsafe fn erfc_avx2(xs: &mut [f64]) {
        crate::erfc::erfc_body(xs)
    }

    #[cfg(not(target_arch = "x86_64"))]
    pub(super) fn erfc_in_place(_level: u8, xs: &mut [f64]) {
        crate::erfc::erfc_body(xs)
    }

    #[cfg(not(target_arch = "x86_64"))]
    pub(super) fn block<const L: usize>(
        _level: u8,
        s: &IsoRbfSurrogate,
        ws: &mut Workspace,
        points: usize,
    ) {
        block_body::<L>(s, ws, points)
    }
}

/// Scratch buffers of [`IsoRbfSurrogate::predict_in`], kept between calls.
#[derive(Clone, Debug, Default)]
pub struct Workspace {
    /// A block's standardised features, (d, lanes) row-major.
    z: Vec<f64>,
    /// Its squared distances to the training points, (l, lanes).
    d2: Vec<f64>,
    /// Running dual sums of one width group's outputs, (outputs of the group, lanes).
    acc: Vec<f64>,
    /// Smallest squared distance of each point (the first `lanes` entries).
    min_d2: [f64; LANES],
    /// Standardised outputs less their intercept, (m, lanes).
    out: Vec<f64>,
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
        self.verdict_at(dispatch::level(), limits)
    }

    /// [`Self::verdict`] with the erfc code of instruction-set `level`, so that the tests can
    /// compare the levels. The exceedance probability is [`normal_cdf`]'s sum, its erfc
    /// calls all at once ([`erfc`]: libm's bits, vectorised).
    fn verdict_at(&self, level: u8, limits: &Limits) -> SurrogateResult<Verdict> {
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
        // the erfc arguments of normal_cdf((mu - lim) / s) of every entry, then those of
        // normal_cdf((-lim - mu) / s), (2, n, m); row by row with the limits alongside (no
        // index arithmetic per entry: the loops vectorise, divisions included). An entry with
        // a zero std has no erfc: 28, which erfc takes as its constant 0, instead of a libm
        // call for nothing
        let mut tails = vec![0.0; 2 * nm];
        let (upper, lower) = tails.split_at_mut(nm);
        let rows = self
            .mean
            .chunks_exact(self.m)
            .zip(self.std.chunks_exact(self.m));
        for (((mean, std), up), low) in rows
            .zip(upper.chunks_exact_mut(self.m))
            .zip(lower.chunks_exact_mut(self.m))
        {
            for j in 0..self.m {
                let (mu, s, lim) = (mean[j], std[j], limits.limit[j]);
                let positive = s > 0.0;
                up[j] = if positive {
                    -((mu - lim) / s) * std::f64::consts::FRAC_1_SQRT_2
                } else {
                    28.0
                };
                low[j] = if positive {
                    -((-lim - mu) / s) * std::f64::consts::FRAC_1_SQRT_2
                } else {
                    28.0
                };
            }
        }
        dispatch::erfc_in_place(level, &mut tails);
        let (upper, lower) = tails.split_at(nm);
        for i in 0..self.n {
            for j in 0..self.m {
                let at = i * self.m + j;
                let (mu, s, lim) = (self.mean[at], self.std[at], limits.limit[j]);
                let u = mu.abs() / lim;
                v.utilisation[at] = u;
                v.exceeded[at] = u > 1.0;
                v.p_exceed[at] = if s > 0.0 {
                    // normal_cdf's 0.5 erfc, of both tails
                    (0.5 * upper[at] + 0.5 * lower[at]).clamp(0.0, 1.0)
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
