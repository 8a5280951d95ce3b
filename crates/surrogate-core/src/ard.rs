//! The ARD-kernel surrogates (`railtwin.surrogate.predict.ARDPredictor`): the GP with its
//! predictive std and the LS-SVM-ARD, one RBF kernel with a length scale per feature for every
//! output, k_j(z, z') = c_j exp(-|(z - z') / l_j|^2 / 2), y_j(z) = b_j + sum_l a_jl k_j(z, z_l).
//!
//! The GP's variance is var = c + s - q with q = k*^T (K + s I)^-1 k*, taken from the r leading
//! eigenvectors V (L, r) of the training kernel matrix as in `ARDPredictor._std`: p = V^T k*,
//! kept = |p|^2, tail = max(|k*|^2 - kept, 0), q = sum_i p_i^2 / (lambda_i + s) + tail /
//! (lambda_r+1 + s) (the low end of q: the variance is never underestimated), with the error
//! bound tail (1/s - 1/(lambda_r+1 + s)). Where that bound exceeds `2 std_rtol max(var, s)`
//! the entry is flagged in [`ArdPrediction::needs_exact`] and its std left at the low-rank
//! value: the exact variance needs a Cholesky factor of the (L, L) kernel matrix per output,
//! which Python already holds (`ARDPredictor._exact_var`), and the flag is rare (a point far
//! from everything the training set resolves), so the caller fills those entries.
//!
//! Cost and layout: the std product is n L r multiply-adds per output (~3 10^7 at the twin's
//! 18 wagons and r ~ 150; the bases are ~12.7 MB), so it is arranged to read each basis once
//! per call, front to back: every basis is stored as tiles of [`COLS`] columns, each tile its
//! L rows contiguous (31 KB at L = 496), all tiles of all outputs one after the other, and up
//! to [`BLOCKS_PER_PASS`] blocks of points pass over a tile together while the next tile is
//! pulled into the cache. As in the isotropic engine, points go in blocks of [`LANES`] with
//! the points along the vector lanes, a last block of at most 4 points narrowed to 2 or 4
//! lanes (the twin's 18 wagons are 8 + 8 + 2): kernel values, dual sums, distances and the
//! std product (the tile's columns broadcast, one accumulator vector per column) are all
//! elementwise along the points, each sum over the training points in their order. No sum is
//! split across lanes and no fused multiply-add is enabled, so every value has the same bits
//! on every instruction set, in every block, lane, block width and chunk (tested).
//! (Vectorising the product along the basis columns instead would waste no padding lanes,
//! but LLVM leaves that form scalar: slower when measured.)
//!
//! Against the numpy chain: the kernel values here come from direct differences (numpy's
//! from an expanded product), the sums run in another order; the means agree to rounding
//! (~1e-12 of their scale, ~1e-10 for the LS-SVM-ARD's large dual coefficients); the
//! variance var = c + s - q keeps the rounding of q ~ c whole, ~1e-9 of c, so a std near the
//! noise floor agrees to ~1e-7 relative, both engines as close to a long-double evaluation.

use crate::{
    all_finite, block_lanes, exp_nonpositive, invalid, Prediction, Scaling, SurrogateResult,
    Transform, LANES,
};

/// Points per evaluation: bounds the kernel buffer ((points, L) values, 4 MB at L = 496).
const CHUNK_POINTS: usize = 1024;

/// Basis columns per tile of the std product: one accumulator vector each (8 of the 32
/// AVX-512 registers), enough independent sums to hide the add latency.
const COLS: usize = 8;

/// The predictive-variance arrays of one GP output (standardised units).
#[derive(Clone, Debug)]
pub struct ArdStdBasis {
    /// Noise variance s (> 0).
    pub noise: f64,
    /// Rank r of the basis.
    pub rank: usize,
    /// The r leading eigenvectors of the noise-free training kernel matrix, (L, r) row-major.
    pub basis: Vec<f64>,
    /// Their r eigenvalues, then the next one: (r + 1,).
    pub eigenvalues: Vec<f64>,
}

/// The fitted arrays of one ARD output (standardised units).
#[derive(Clone, Debug)]
pub struct ArdOutput {
    /// Length scale of each model feature (d,), > 0.
    pub length_scale: Vec<f64>,
    /// Kernel amplitude c (1 for the LS-SVM-ARD).
    pub amplitude: f64,
    /// Dual coefficient of every training point (L,).
    pub dual_coef: Vec<f64>,
    /// Bias b (0 for the GP).
    pub intercept: f64,
    /// Constant std reported without a basis (RMS LOO residual of the LS-SVM-ARD).
    pub residual_std: f64,
    /// The GP's std basis (all outputs have one, or none has).
    pub std_basis: Option<ArdStdBasis>,
}

/// The std bases of all outputs, laid out for one front-to-back pass.
#[derive(Clone, Debug)]
struct StdBases {
    /// s per output.
    noise: Vec<f64>,
    /// r per output.
    rank: Vec<usize>,
    /// First tile of each output in `tiles` (m + 1 entries; tiles of L rows each).
    tile_start: Vec<usize>,
    /// Per output, per tile of COLS columns, L rows of COLS values (zero past the rank).
    tiles: Vec<[f64; COLS]>,
    /// 1 / (lambda_i + s) per output, r_j values each, starting at `weight_start[j]`.
    weight: Vec<f64>,
    weight_start: Vec<usize>,
    /// 1 / (lambda_r+1 + s) per output: the weight of the unresolved tail.
    weight_next: Vec<f64>,
    /// 1 / s - weight_next: the tail's bound on the error of q.
    weight_gap: Vec<f64>,
    /// Relative tolerance of the std.
    rtol: f64,
}

/// A fitted multi-output ARD RBF surrogate (GP or LS-SVM-ARD), see the module notes.
#[derive(Clone, Debug)]
pub struct ArdRbfSurrogate {
    d_raw: usize,
    d: usize,
    l: usize,
    m: usize,
    transform: Transform,
    raw_min: Vec<f64>,
    raw_max: Vec<f64>,
    feature_mean: Vec<f64>,
    feature_scale: Vec<f64>,
    output_mean: Vec<f64>,
    output_scale: Vec<f64>,
    residual_std: Vec<f64>,
    intercept: Vec<f64>,
    amplitude: Vec<f64>,
    /// (m, L) dual coefficients.
    dual: Vec<f64>,
    /// (m, d) 1 / l_jk.
    inv_length: Vec<f64>,
    /// Standardised training features (L, d) row-major (the distance flag).
    train: Vec<f64>,
    /// Per output the training features divided by its length scales: (m, L, d).
    train_scaled: Vec<f64>,
    std: Option<StdBases>,
}

/// What [`ArdRbfSurrogate::predict`] returns.
#[derive(Clone, Debug, PartialEq)]
pub struct ArdPrediction {
    /// Mean, std (the GP's predictive std, else the residual std), range flags, distance.
    pub prediction: Prediction,
    /// (n, m) entries whose low-rank std bound exceeds the tolerance: their std in
    /// `prediction` is the low-rank value (never below the exact one by more than rounding)
    /// and the caller replaces it with the exact one (all false without a std basis).
    pub needs_exact: Vec<bool>,
    /// Number of true entries of `needs_exact`.
    pub n_needs_exact: usize,
}

fn check_scaling(
    scaling: &Scaling,
    transform: &Transform,
    d: usize,
    m: usize,
) -> SurrogateResult<()> {
    let d_raw = scaling.raw_min.len();
    if scaling.raw_max.len() != d_raw
        || scaling.feature_mean.len() != d
        || scaling.feature_scale.len() != d
        || scaling.output_mean.len() != m
        || scaling.output_scale.len() != m
    {
        return invalid(format!(
            "scaling arrays do not fit {d_raw} raw inputs, {d} features and {m} outputs"
        ));
    }
    if let Transform::Physics {
        radius,
        superelevation,
        speed,
        ..
    } = *transform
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
    if scaling.feature_scale.iter().any(|&s| s <= 0.0) {
        return invalid("feature scales must be positive");
    }
    Ok(())
}

impl ArdRbfSurrogate {
    /// A surrogate from its fitted arrays: `train` the standardised training features (l, d)
    /// row-major, one [`ArdOutput`] per output, `std_rtol` the relative tolerance of the std
    /// (`ARDPredictor.std_rtol`; unused without std bases).
    pub fn new(
        transform: Transform,
        scaling: Scaling,
        train: &[f64],
        l: usize,
        outputs: &[ArdOutput],
        std_rtol: f64,
    ) -> SurrogateResult<Self> {
        let d_raw = scaling.raw_min.len();
        let d = d_raw + transform.extra();
        let m = outputs.len();
        if l == 0 || d_raw == 0 || m == 0 {
            return invalid("a surrogate needs training points, inputs and outputs");
        }
        check_scaling(&scaling, &transform, d, m)?;
        if train.len() != l * d {
            return invalid(format!(
                "training features of {} values are not ({l}, {d})",
                train.len()
            ));
        }
        all_finite("training features", train)?;
        let mut inv_length = Vec::with_capacity(m * d);
        let mut dual = Vec::with_capacity(m * l);
        for (j, o) in outputs.iter().enumerate() {
            if o.length_scale.len() != d || o.dual_coef.len() != l {
                return invalid(format!(
                    "output {j}: {} length scales and {} dual coefficients for {d} features \
                     and {l} training points",
                    o.length_scale.len(),
                    o.dual_coef.len()
                ));
            }
            if o.length_scale.iter().any(|&s| !(s.is_finite() && s > 0.0)) {
                return invalid(format!("output {j}: length scales must be finite and > 0"));
            }
            if !(o.amplitude.is_finite() && o.amplitude > 0.0) {
                return invalid(format!("output {j}: the amplitude must be finite and > 0"));
            }
            if !(o.intercept.is_finite() && o.residual_std.is_finite() && o.residual_std >= 0.0) {
                return invalid(format!("output {j}: bad intercept or residual std"));
            }
            all_finite("dual coefficients", &o.dual_coef)?;
            inv_length.extend(o.length_scale.iter().map(|&s| 1.0 / s));
            dual.extend_from_slice(&o.dual_coef);
        }
        let mut train_scaled = Vec::with_capacity(m * l * d);
        for j in 0..m {
            let inv = &inv_length[j * d..(j + 1) * d];
            for row in train.chunks_exact(d) {
                train_scaled.extend(row.iter().zip(inv).map(|(&t, &i)| t * i));
            }
        }
        let n_bases = outputs.iter().filter(|o| o.std_basis.is_some()).count();
        let std = match n_bases {
            0 => None,
            b if b == m => Some(Self::std_bases(outputs, l, std_rtol)?),
            _ => return invalid("either every output has a std basis or none has"),
        };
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
            amplitude: outputs.iter().map(|o| o.amplitude).collect(),
            dual,
            inv_length,
            train: train.to_vec(),
            train_scaled,
            std,
        })
    }

    fn std_bases(outputs: &[ArdOutput], l: usize, rtol: f64) -> SurrogateResult<StdBases> {
        if !(rtol.is_finite() && (0.0..1.0).contains(&rtol)) {
            return invalid(format!("std_rtol must be in [0, 1), got {rtol}"));
        }
        let mut s = StdBases {
            noise: Vec::new(),
            rank: Vec::new(),
            tile_start: vec![0],
            tiles: Vec::new(),
            weight: Vec::new(),
            weight_start: vec![0],
            weight_next: Vec::new(),
            weight_gap: Vec::new(),
            rtol,
        };
        for (j, o) in outputs.iter().enumerate() {
            let b = o.std_basis.as_ref().expect("checked by the caller");
            let r = b.rank;
            if !(b.noise.is_finite() && b.noise > 0.0) {
                return invalid(format!("output {j}: the noise must be finite and > 0"));
            }
            if b.basis.len() != l * r || b.eigenvalues.len() != r + 1 {
                return invalid(format!(
                    "output {j}: a std basis of {} values and {} eigenvalues is not ({l}, {r}) \
                     and {}",
                    b.basis.len(),
                    b.eigenvalues.len(),
                    r + 1
                ));
            }
            all_finite("std basis", &b.basis)?;
            all_finite("std eigenvalues", &b.eigenvalues)?;
            // the same operations as ARDPredictor.__init__, so the same weights
            let w: Vec<f64> = b.eigenvalues.iter().map(|&e| 1.0 / (e + b.noise)).collect();
            if w.iter().any(|&x| !(x.is_finite() && x > 0.0)) {
                return invalid(format!(
                    "output {j}: eigenvalues + noise must be > 0 (a kernel matrix is \
                     positive semidefinite)"
                ));
            }
            for t in 0..r.div_ceil(COLS) {
                for row in b.basis.chunks_exact(r.max(1)).take(l) {
                    let mut tile = [0.0; COLS];
                    for (c, x) in tile.iter_mut().enumerate() {
                        if let Some(&v) = row.get(t * COLS + c) {
                            *x = v;
                        }
                    }
                    s.tiles.push(tile);
                }
            }
            s.tile_start.push(s.tiles.len() / l);
            s.weight.extend_from_slice(&w[..r]);
            s.weight_start.push(s.weight.len());
            s.weight_next.push(w[r]);
            s.weight_gap.push(1.0 / b.noise - w[r]);
            s.noise.push(b.noise);
            s.rank.push(r);
        }
        Ok(s)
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

    /// True for a GP (a predictive std from the bases), false for the LS-SVM-ARD.
    pub fn has_std(&self) -> bool {
        self.std.is_some()
    }

    /// Sum of the basis ranks (0 without std bases).
    pub fn total_rank(&self) -> usize {
        self.std.as_ref().map_or(0, |s| s.rank.iter().sum())
    }

    /// Predictions for the `n` points of `raw` ((n, n_inputs) row-major, physical units).
    pub fn predict(&self, raw: &[f64]) -> SurrogateResult<ArdPrediction> {
        self.predict_in(&mut ArdWorkspace::default(), raw)
    }

    /// [`Self::predict`] with the scratch buffers of `ws`.
    pub fn predict_in(&self, ws: &mut ArdWorkspace, raw: &[f64]) -> SurrogateResult<ArdPrediction> {
        self.predict_at(None, ws, raw)
    }

    /// [`Self::predict_in`] with the code of instruction-set `level` (lowered to what the CPU
    /// has; `None`: the dispatched one), so that the tests can compare the levels.
    fn predict_at(
        &self,
        level: Option<u8>,
        ws: &mut ArdWorkspace,
        raw: &[f64],
    ) -> SurrogateResult<ArdPrediction> {
        if !raw.len().is_multiple_of(self.d_raw) {
            return invalid(format!(
                "inputs of {} values are not rows of {} inputs",
                raw.len(),
                self.d_raw
            ));
        }
        all_finite("inputs", raw)?;
        let n = raw.len() / self.d_raw;
        if n > CHUNK_POINTS {
            // the same bits in chunks (every value is computed within its own lane)
            let mut out: Option<ArdPrediction> = None;
            for chunk in raw.chunks(CHUNK_POINTS * self.d_raw) {
                let part = self.predict_at(level, ws, chunk)?;
                match out.as_mut() {
                    None => out = Some(part),
                    Some(o) => {
                        let (a, b) = (&mut o.prediction, part.prediction);
                        a.n += b.n;
                        a.mean.extend(b.mean);
                        a.std.extend(b.std);
                        a.outside.extend(b.outside);
                        a.distance.extend(b.distance);
                        o.needs_exact.extend(part.needs_exact);
                        o.n_needs_exact += part.n_needs_exact;
                    }
                }
            }
            return Ok(out.expect("n > 0"));
        }
        let (d, l, m) = (self.d, self.l, self.m);
        let n_blocks = n.div_ceil(LANES);
        let mut outside = vec![false; n * self.d_raw];
        // the standardised features, by blocks of LANES points (padding lanes zero)
        ws.z.clear();
        ws.z.resize(n_blocks * d, [0.0; LANES]);
        let mut f = vec![0.0; d];
        for (i, row) in raw.chunks_exact(self.d_raw).enumerate() {
            for (k, &x) in row.iter().enumerate() {
                outside[i * self.d_raw + k] = x < self.raw_min[k] || x > self.raw_max[k];
            }
            self.transform.apply(row, &mut f)?;
            let (b, p) = (i / LANES, i % LANES);
            for (k, &fk) in f.iter().enumerate() {
                ws.z[b * d + k][p] = (fk - self.feature_mean[k]) / self.feature_scale[k];
            }
        }
        ws.n = n;
        ws.mean.clear();
        ws.mean.resize(n_blocks * m, [0.0; LANES]);
        ws.std.clear();
        ws.std.resize(n_blocks * m, [0.0; LANES]);
        ws.bad.clear();
        ws.bad.resize(n_blocks * m, [false; LANES]);
        ws.min_d2.clear();
        ws.min_d2.resize(n_blocks, [0.0; LANES]);
        ws.k.resize(n_blocks * l, [0.0; LANES]);
        ws.zs.resize(d, [0.0; LANES]);
        if self.std.is_some() {
            let max_tiles = self.std.as_ref().map_or(0, |s| {
                s.tile_start
                    .windows(2)
                    .map(|w| w[1] - w[0])
                    .max()
                    .unwrap_or(0)
            });
            ws.products.clear();
            ws.products
                .resize(max_tiles * COLS * n_blocks, [0.0; LANES]);
        }
        match level {
            None => dispatch::run(self, ws),
            Some(level) => dispatch::run_at(level, self, ws),
        }
        let mut pred = Prediction {
            n,
            m,
            d_raw: self.d_raw,
            mean: vec![0.0; n * m],
            std: vec![0.0; n * m],
            outside,
            distance: vec![0.0; n],
        };
        let mut needs_exact = vec![false; n * m];
        let mut n_needs_exact = 0;
        for i in 0..n {
            let (b, p) = (i / LANES, i % LANES);
            pred.distance[i] = ws.min_d2[b][p].sqrt();
            for j in 0..m {
                let at = i * m + j;
                let y = ws.mean[b * m + j][p];
                pred.mean[at] =
                    (y + self.intercept[j]) * self.output_scale[j] + self.output_mean[j];
                let s = if self.std.is_some() {
                    ws.std[b * m + j][p]
                } else {
                    self.residual_std[j]
                };
                pred.std[at] = s * self.output_scale[j];
                if ws.bad[b * m + j][p] {
                    needs_exact[at] = true;
                    n_needs_exact += 1;
                }
            }
        }
        Ok(ArdPrediction {
            prediction: pred,
            needs_exact,
            n_needs_exact,
        })
    }
}

/// Scratch buffers of [`ArdRbfSurrogate::predict_in`], kept between calls.
#[derive(Clone, Debug, Default)]
pub struct ArdWorkspace {
    /// Points of the call.
    n: usize,
    /// (blocks, d) standardised features.
    z: Vec<[f64; LANES]>,
    /// (d) one block's features over one output's length scales.
    zs: Vec<[f64; LANES]>,
    /// (blocks, L) one output's kernel values (the std product's left side).
    k: Vec<[f64; LANES]>,
    /// (blocks) squared distance to the nearest training point.
    min_d2: Vec<[f64; LANES]>,
    /// (blocks, m) dual sums, std and needs-exact flags, standardised units.
    mean: Vec<[f64; LANES]>,
    std: Vec<[f64; LANES]>,
    bad: Vec<[bool; LANES]>,
    /// (blocks) one output's |k*|^2.
    sum_sq: Vec<[f64; LANES]>,
    /// (r padded to COLS, blocks) one output's products V^T k*, by blocks of LANES points.
    products: Vec<[f64; LANES]>,
}

/// Blocks of points that pass over a basis tile together: each tile value loaded once is
/// used for all of them, which keeps the std product compute-bound (one block at a time needs
/// a cache line per 8 vector multiply-adds, about the core's whole memory bandwidth);
/// 3 x [`COLS`] accumulators + 3 kernel vectors + 1 broadcast fill 28 of the 32 AVX-512
/// registers.
const BLOCKS_PER_PASS: usize = 3;

/// The products of `NB` blocks of points with one tile: per block (COLS) lane vectors, column
/// c the sum over the training points l, in their order, of k[l] * tile[l][c].
///
/// `ahead` is the tile read next (of the same length): one value of each of its 64-byte
/// rows is loaded along the way, so that its cache lines come from memory while this tile is
/// computed. Right after an LTD run the bases (12.7 MB) are out of the caches and the product,
/// one cache line per 24 vector multiply-adds, waits on memory; the early loads measured
/// ~0.4 ms less on that first call (~0.1 ms more when everything is cached).
#[inline(always)]
fn product_tile<const NB: usize, const W: usize>(
    k: [&[[f64; LANES]]; NB],
    tile: &[[f64; COLS]],
    ahead: &[[f64; COLS]],
) -> [[[f64; W]; COLS]; NB] {
    let k = k.map(|kb| &kb[..tile.len()]); // one length: no bounds checks in the loop
    let ahead = &ahead[..tile.len()];
    let mut acc = [[[0.0; W]; COLS]; NB];
    let mut touch = 0.0;
    for (l, v) in tile.iter().enumerate() {
        touch += ahead[l][0];
        for (ab, kb) in acc.iter_mut().zip(&k) {
            let kv = &kb[l];
            for (a, &w) in ab.iter_mut().zip(v) {
                for i in 0..W {
                    a[i] += kv[i] * w;
                }
            }
        }
    }
    std::hint::black_box(touch); // (the loads are for the cache, the sum for nothing)
    acc
}

/// [`product_tile`] for blocks `first..first + NB` (their first `W` lanes), written to the
/// tile's columns of `products` ((columns, blocks) lane vectors).
#[inline(always)]
fn product_blocks<const NB: usize, const W: usize>(
    k: &[[f64; LANES]],
    l: usize,
    first: usize,
    tile: &[[f64; COLS]],
    ahead: &[[f64; COLS]],
    c0: usize,
    products: &mut [[f64; LANES]],
    n_blocks: usize,
) {
    let kb: [&[[f64; LANES]]; NB] =
        std::array::from_fn(|b| &k[(first + b) * l..(first + b + 1) * l]);
    let acc = product_tile::<NB, W>(kb, tile, ahead);
    for (b, ab) in acc.iter().enumerate() {
        for (c, a) in ab.iter().enumerate() {
            products[(c0 + c) * n_blocks + first + b][..W].copy_from_slice(a);
        }
    }
}

/// Lanes computed in block `b` of `n_blocks` for `n` points: all [`LANES`], the last block
/// narrowed as in the isotropic engine ([`block_lanes`]); the lanes past the width are neither
/// computed nor read.
#[inline(always)]
fn block_width(b: usize, n_blocks: usize, n: usize) -> usize {
    if b + 1 < n_blocks {
        LANES
    } else {
        block_lanes(n - b * LANES)
    }
}

/// The whole evaluation of one call, compiled once per instruction set in [`dispatch`]:
/// distances, then per output the kernel values, dual sums and |k*|^2 by blocks of points, and
/// for the GP the std product and its reductions.
#[inline(always)]
fn run_body(s: &ArdRbfSurrogate, ws: &mut ArdWorkspace) {
    let (m, n) = (s.m, ws.n);
    let n_blocks = n.div_ceil(LANES);
    for b in 0..n_blocks {
        match block_width(b, n_blocks, n) {
            2 => nearest_of_block::<2>(s, ws, b),
            4 => nearest_of_block::<4>(s, ws, b),
            _ => nearest_of_block::<LANES>(s, ws, b),
        }
    }
    for j in 0..m {
        // (taken out of the workspace while the blocks borrow it)
        let mut sum_sq = std::mem::take(&mut ws.sum_sq);
        sum_sq.clear();
        sum_sq.resize(n_blocks, [0.0; LANES]);
        for (b, sq_out) in sum_sq.iter_mut().enumerate() {
            match block_width(b, n_blocks, n) {
                2 => output_of_block::<2>(s, ws, j, b, sq_out),
                4 => output_of_block::<4>(s, ws, j, b, sq_out),
                _ => output_of_block::<LANES>(s, ws, j, b, sq_out),
            }
        }
        if let Some(st) = &s.std {
            std_of_output(s, st, ws, j, &sum_sq);
        }
        ws.sum_sq = sum_sq;
    }
}

/// The squared distance of block `b`'s first `W` lanes to the nearest training point.
#[inline(always)]
fn nearest_of_block<const W: usize>(s: &ArdRbfSurrogate, ws: &mut ArdWorkspace, b: usize) {
    let d = s.d;
    let z = &ws.z[b * d..(b + 1) * d];
    let mut min_d2 = [f64::INFINITY; W];
    for t in s.train.chunks_exact(d) {
        let mut acc = [0.0; W];
        for (&tf, zf) in t.iter().zip(z) {
            for i in 0..W {
                let diff = zf[i] - tf;
                acc[i] += diff * diff;
            }
        }
        for i in 0..W {
            min_d2[i] = min_d2[i].min(acc[i]);
        }
    }
    ws.min_d2[b][..W].copy_from_slice(&min_d2);
}

/// Output `j` for block `b`'s first `W` lanes: the kernel values (into `ws.k`), the dual sum
/// (into `ws.mean`) and, for the GP, |k*|^2 (into `sq_out`).
#[inline(always)]
fn output_of_block<const W: usize>(
    s: &ArdRbfSurrogate,
    ws: &mut ArdWorkspace,
    j: usize,
    b: usize,
    sq_out: &mut [f64; LANES],
) {
    let (d, l, m) = (s.d, s.l, s.m);
    let inv = &s.inv_length[j * d..(j + 1) * d];
    let train = &s.train_scaled[j * l * d..(j + 1) * l * d];
    let dual = &s.dual[j * l..(j + 1) * l];
    let c = s.amplitude[j];
    for ((zs, z), &ik) in ws.zs.iter_mut().zip(&ws.z[b * d..(b + 1) * d]).zip(inv) {
        for i in 0..W {
            zs[i] = z[i] * ik;
        }
    }
    let zs = &ws.zs[..d];
    let k = &mut ws.k[b * l..(b + 1) * l];
    for (kv, t) in k.iter_mut().zip(train.chunks_exact(d)) {
        let mut acc = [0.0; W];
        for (&tf, zf) in t.iter().zip(zs) {
            for i in 0..W {
                let diff = zf[i] - tf;
                acc[i] += diff * diff;
            }
        }
        for i in 0..W {
            kv[i] = c * exp_nonpositive(-0.5 * acc[i]);
        }
    }
    let mut mean = [0.0; W];
    for (kv, &a) in k.iter().zip(dual) {
        for i in 0..W {
            mean[i] += kv[i] * a;
        }
    }
    ws.mean[b * m + j][..W].copy_from_slice(&mean);
    if s.std.is_some() {
        let mut sq = [0.0; W];
        for kv in k.iter() {
            for i in 0..W {
                sq[i] += kv[i] * kv[i];
            }
        }
        sq_out[..W].copy_from_slice(&sq);
    }
}

/// The std of output `j` for every point from its kernel values (`ws.k`) and |k*|^2
/// (`sum_sq`), by blocks: the basis product tile by tile (each tile read once for every
/// [`BLOCKS_PER_PASS`] blocks: once per call at up to 24 points), then the reductions. A last
/// block of at most 4 points runs narrowed ([`block_width`]: 2 or 4 lanes) in a pass of its
/// own over each tile, which is then in cache (joining it to the full blocks' pass measured
/// no faster); running its points along the tile's columns instead would save its lanes too,
/// but LLVM leaves that form scalar and it measured slower.
#[inline(always)]
fn std_of_output(
    s: &ArdRbfSurrogate,
    st: &StdBases,
    ws: &mut ArdWorkspace,
    j: usize,
    sum_sq: &[[f64; LANES]],
) {
    let (l, m) = (s.l, s.m);
    let n_blocks = sum_sq.len();
    let tiles = &st.tiles[st.tile_start[j] * l..st.tile_start[j + 1] * l];
    let (k, products) = (&ws.k[..], &mut ws.products[..]);
    let total = st.tiles.len() / l;
    let n = ws.n;
    // the full blocks, then a narrowed last one on its own (see `block_width`)
    let last_w = match n_blocks {
        0 => LANES,
        _ => block_width(n_blocks - 1, n_blocks, n),
    };
    let n_full = if last_w < LANES {
        n_blocks - 1
    } else {
        n_blocks
    };
    for (t, tile) in tiles.chunks_exact(l).enumerate() {
        let next = (st.tile_start[j] + t + 1).min(total - 1);
        let ahead = &st.tiles[next * l..(next + 1) * l];
        let c0 = t * COLS;
        let mut first = 0;
        while first < n_full {
            let nb = (n_full - first).min(BLOCKS_PER_PASS);
            match nb {
                3 => product_blocks::<3, LANES>(k, l, first, tile, ahead, c0, products, n_blocks),
                2 => product_blocks::<2, LANES>(k, l, first, tile, ahead, c0, products, n_blocks),
                _ => product_blocks::<1, LANES>(k, l, first, tile, ahead, c0, products, n_blocks),
            }
            first += nb;
        }
        if n_full < n_blocks {
            match last_w {
                2 => product_blocks::<1, 2>(k, l, n_full, tile, ahead, c0, products, n_blocks),
                _ => product_blocks::<1, 4>(k, l, n_full, tile, ahead, c0, products, n_blocks),
            }
        }
    }
    let w = &st.weight[st.weight_start[j]..st.weight_start[j + 1]];
    let (noise, c) = (st.noise[j], s.amplitude[j]);
    let (w_next, w_gap) = (st.weight_next[j], st.weight_gap[j]);
    for (b, sq) in sum_sq.iter().enumerate() {
        let at = b * m + j;
        let products = &ws.products[..];
        let (std, bad) = (&mut ws.std[at], &mut ws.bad[at]);
        let args = (products, n_blocks, b, w, sq, std, bad);
        match block_width(b, n_blocks, n) {
            2 => std_of_block::<2>(args, c + noise, noise, w_next, w_gap, st.rtol),
            4 => std_of_block::<4>(args, c + noise, noise, w_next, w_gap, st.rtol),
            _ => std_of_block::<LANES>(args, c + noise, noise, w_next, w_gap, st.rtol),
        }
    }
}

/// (products, blocks, block, weights, |k*|^2, std out, needs-exact out) of [`std_of_block`].
type StdArgs<'a> = (
    &'a [[f64; LANES]],
    usize,
    usize,
    &'a [f64],
    &'a [f64; LANES],
    &'a mut [f64; LANES],
    &'a mut [bool; LANES],
);

/// The std and needs-exact flag of block `b`'s first `W` lanes from its basis products
/// (see the module notes): `prior` = c + s.
#[inline(always)]
fn std_of_block<const W: usize>(
    (products, n_blocks, b, w, sq, std_out, bad_out): StdArgs<'_>,
    prior: f64,
    noise: f64,
    w_next: f64,
    w_gap: f64,
    rtol: f64,
) {
    let mut kept = [0.0; W];
    let mut q = [0.0; W];
    for (col, &wc) in w.iter().enumerate() {
        let pv = &products[col * n_blocks + b];
        for i in 0..W {
            let p2 = pv[i] * pv[i];
            kept[i] += p2;
            q[i] += p2 * wc;
        }
    }
    for i in 0..W {
        let tail = (sq[i] - kept[i]).max(0.0);
        let qi = q[i] + tail * w_next;
        let var = prior - qi;
        bad_out[i] = tail * w_gap > 2.0 * rtol * var.max(noise);
        std_out[i] = var.max(0.0).sqrt();
    }
}

/// [`run_body`] for the widest instruction set the CPU has, as the isotropic engine's
/// dispatch: wider vectors only change how many lanes run at once; no fused multiply-add is
/// enabled, so the results are the same on every machine.
mod dispatch {
    use super::{run_body, ArdRbfSurrogate, ArdWorkspace};

    /// [`run_body`] at the CPU's widest level (or the generic one under `RAILTWIN_NO_SIMD`).
    pub(super) fn run(s: &ArdRbfSurrogate, ws: &mut ArdWorkspace) {
        run_at(crate::dispatch::level(), s, ws)
    }

    /// [`run_body`] compiled for instruction-set `level`, lowered to what the CPU has (the
    /// tests compare the levels).
    #[cfg(target_arch = "x86_64")]
    #[allow(unsafe_code)]
    pub(super) fn run_at(level: u8, s: &ArdRbfSurrogate, ws: &mut ArdWorkspace) {
        use crate::dispatch::{supported, AVX2, AVX512};
        // SAFETY: each branch runs only where the CPU reports the features it was compiled for
        // (`supported` asks the CPU; the level is lowered to it).
        unsafe {
            match level.min(supported()) {
                AVX512 => run_avx512(s, ws),
                AVX2 => run_avx2(s, ws),
                _ => run_body(s, ws),
            }
        }
    }

    #[cfg(target_arch = "x86_64")]
    #[allow(unsafe_code)]
    #[target_feature(enable = "avx512f")]
    unsafe fn run_avx512(s: &ArdRbfSurrogate, ws: &mut ArdWorkspace) {
        run_body(s, ws)
    }

    #[cfg(target_arch = "x86_64")]
    #[allow(unsafe_code)]
    #[target_feature(enable = "avx2")]
    unsafe fn run_avx2(s: &ArdRbfSurrogate, ws: &mut ArdWorkspace) {
        run_body(s, ws)
    }

    #[cfg(not(target_arch = "x86_64"))]
    pub(super) fn run_at(_level: u8, s: &ArdRbfSurrogate, ws: &mut ArdWorkspace) {
        run_body(s, ws)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Deterministic uniform numbers in [0, 1) (a 64-bit LCG).
    struct Lcg(u64);

    impl Lcg {
        fn next(&mut self) -> f64 {
            self.0 = self
                .0
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            (self.0 >> 11) as f64 / (1u64 << 53) as f64
        }
    }

    const D_RAW: usize = 4;

    fn physics() -> Transform {
        Transform::Physics {
            radius: 0,
            superelevation: 1,
            speed: 3,
            gravity_mps2: 9.81,
            contact_point_distance_m: 1.5,
        }
    }

    /// r orthonormal columns (Gram-Schmidt of random ones), (l, r) row-major, and descending
    /// eigenvalues (r + 1): the formula holds for any basis, these make the tail meaningful.
    fn basis(rng: &mut Lcg, l: usize, r: usize) -> (Vec<f64>, Vec<f64>) {
        let mut cols: Vec<Vec<f64>> = Vec::new();
        for _ in 0..r {
            let mut v: Vec<f64> = (0..l).map(|_| rng.next() - 0.5).collect();
            for u in &cols {
                let dot: f64 = u.iter().zip(&v).map(|(a, b)| a * b).sum();
                v.iter_mut().zip(u).for_each(|(x, y)| *x -= dot * y);
            }
            let norm = v.iter().map(|x| x * x).sum::<f64>().sqrt();
            v.iter_mut().for_each(|x| *x /= norm);
            cols.push(v);
        }
        let flat = (0..l)
            .flat_map(|i| cols.iter().map(move |c| c[i]))
            .collect();
        let eig = (0..=r).map(|i| 40.0 * 0.6f64.powi(i as i32)).collect();
        (flat, eig)
    }

    /// A GP-like model (with bases of ranks that are not multiples of COLS) or, without std,
    /// an LS-SVM-ARD-like one.
    fn model(
        transform: Transform,
        l: usize,
        m: usize,
        with_std: bool,
    ) -> (Vec<f64>, Vec<ArdOutput>, Scaling) {
        let mut rng = Lcg(11);
        let d = D_RAW + transform.extra();
        let train: Vec<f64> = (0..l * d).map(|_| 2.0 * rng.next() - 1.0).collect();
        let outputs = (0..m)
            .map(|j| ArdOutput {
                length_scale: (0..d).map(|_| 0.4 + 2.0 * rng.next()).collect(),
                amplitude: if with_std { 0.5 + rng.next() } else { 1.0 },
                dual_coef: (0..l).map(|_| rng.next() - 0.5).collect(),
                intercept: if with_std { 0.0 } else { rng.next() - 0.5 },
                residual_std: 0.1 + 0.01 * j as f64,
                std_basis: with_std.then(|| {
                    let r = [3, 8, 13, 1][j % 4];
                    let (basis, eigenvalues) = basis(&mut rng, l, r);
                    ArdStdBasis {
                        noise: 0.01 + 0.02 * rng.next(),
                        rank: r,
                        basis,
                        eigenvalues,
                    }
                }),
            })
            .collect();
        let scaling = Scaling {
            raw_min: vec![100.0; D_RAW],
            raw_max: vec![1000.0; D_RAW],
            feature_mean: (0..d).map(|k| 300.0 + k as f64).collect(),
            feature_scale: (0..d).map(|k| 200.0 + 10.0 * k as f64).collect(),
            output_mean: (0..m).map(|j| 0.1 * j as f64).collect(),
            output_scale: (0..m).map(|j| 1.0 + j as f64).collect(),
        };
        (train, outputs, scaling)
    }

    fn inputs(n: usize, seed: u64) -> Vec<f64> {
        let mut rng = Lcg(seed);
        (0..n * D_RAW).map(|_| 80.0 + 900.0 * rng.next()).collect()
    }

    /// The formula of the module notes term by term, one point and output at a time, with
    /// libm's exp: (mean, std, needs exact) in physical units.
    fn reference(
        transform: &Transform,
        train: &[f64],
        outputs: &[ArdOutput],
        scaling: &Scaling,
        rtol: f64,
        raw: &[f64],
    ) -> Vec<(f64, f64, bool)> {
        let d = D_RAW + transform.extra();
        let l = train.len() / d;
        let mut out = Vec::new();
        for row in raw.chunks_exact(D_RAW) {
            let mut f = vec![0.0; d];
            transform.apply(row, &mut f).unwrap();
            let z: Vec<f64> = (0..d)
                .map(|k| (f[k] - scaling.feature_mean[k]) / scaling.feature_scale[k])
                .collect();
            for (j, o) in outputs.iter().enumerate() {
                let k: Vec<f64> = train
                    .chunks_exact(d)
                    .map(|t| {
                        let r2: f64 = (0..d)
                            .map(|q| ((z[q] - t[q]) / o.length_scale[q]).powi(2))
                            .sum();
                        o.amplitude * (-0.5 * r2).exp()
                    })
                    .collect();
                let y: f64 =
                    k.iter().zip(&o.dual_coef).map(|(a, b)| a * b).sum::<f64>() + o.intercept;
                let (s, bad) = match &o.std_basis {
                    None => (o.residual_std, false),
                    Some(b) => {
                        let r = b.rank;
                        let (mut kept, mut q) = (0.0, 0.0);
                        for c in 0..r {
                            let p: f64 = (0..l).map(|i| k[i] * b.basis[i * r + c]).sum();
                            kept += p * p;
                            q += p * p / (b.eigenvalues[c] + b.noise);
                        }
                        let tail = (k.iter().map(|x| x * x).sum::<f64>() - kept).max(0.0);
                        q += tail / (b.eigenvalues[r] + b.noise);
                        let var = o.amplitude + b.noise - q;
                        let gap = 1.0 / b.noise - 1.0 / (b.eigenvalues[r] + b.noise);
                        (
                            var.max(0.0).sqrt(),
                            tail * gap > 2.0 * rtol * var.max(b.noise),
                        )
                    }
                };
                out.push((
                    y * scaling.output_scale[j] + scaling.output_mean[j],
                    s * scaling.output_scale[j],
                    bad,
                ));
            }
        }
        out
    }

    fn check_against_reference(transform: Transform, with_std: bool, n: usize, rtol: f64) -> usize {
        let (l, m) = (37, 5);
        let (train, outputs, scaling) = model(transform.clone(), l, m, with_std);
        let s = ArdRbfSurrogate::new(
            transform.clone(),
            scaling.clone(),
            &train,
            l,
            &outputs,
            rtol,
        )
        .unwrap();
        assert_eq!(s.has_std(), with_std);
        let raw = inputs(n, 5);
        let got = s.predict(&raw).unwrap();
        let want = reference(&transform, &train, &outputs, &scaling, rtol, &raw);
        let p = &got.prediction;
        assert_eq!((p.n, p.m), (n, m));
        let mut flagged = 0;
        for (at, &(mean, std, bad)) in want.iter().enumerate() {
            let j = at % m;
            let scale = scaling.output_scale[j];
            assert!(
                (p.mean[at] - mean).abs() <= 1e-12 * scale * 10.0,
                "mean {at}: {} vs {mean}",
                p.mean[at]
            );
            assert!(
                (p.std[at] - std).abs() <= 1e-10 * scale,
                "std {at}: {} vs {std}",
                p.std[at]
            );
            assert_eq!(got.needs_exact[at], bad, "flag {at}");
            flagged += usize::from(bad);
        }
        assert_eq!(got.n_needs_exact, flagged);
        // the flags and distances as the isotropic engine computes them
        for i in 0..n {
            let mut f = vec![0.0; s.d];
            transform
                .apply(&raw[i * D_RAW..(i + 1) * D_RAW], &mut f)
                .unwrap();
            let z: Vec<f64> = (0..s.d)
                .map(|k| (f[k] - scaling.feature_mean[k]) / scaling.feature_scale[k])
                .collect();
            let near = train
                .chunks_exact(s.d)
                .map(|t| {
                    t.iter()
                        .zip(&z)
                        .map(|(a, b)| (a - b) * (a - b))
                        .sum::<f64>()
                })
                .fold(f64::INFINITY, f64::min)
                .sqrt();
            assert!((p.distance[i] - near).abs() <= 1e-12 * near.max(1.0));
            for k in 0..D_RAW {
                let x = raw[i * D_RAW + k];
                assert_eq!(p.outside[i * D_RAW + k], !(100.0..=1000.0).contains(&x));
            }
        }
        flagged
    }

    #[test]
    fn the_gp_equals_the_term_by_term_formula() {
        // n around the lane and tile widths: partial blocks and partial tiles
        for n in [1, 2, 3, 5, 7, 8, 13, 16, 18, 24, 25, 34] {
            check_against_reference(Transform::Paper, true, n, 1e-3);
            check_against_reference(physics(), true, n, 1e-3);
        }
    }

    #[test]
    fn the_lssvm_ard_equals_the_term_by_term_formula() {
        for n in [1, 8, 18] {
            check_against_reference(Transform::Paper, false, n, 1e-3);
            check_against_reference(physics(), false, n, 1e-3);
        }
    }

    #[test]
    fn a_loose_bound_is_flagged() {
        // rtol 0: every entry with a tail is flagged (the small bases leave tails everywhere);
        // a looser tolerance flags fewer
        let strict = check_against_reference(Transform::Paper, true, 18, 0.0);
        assert_eq!(strict, 18 * 5);
        assert!(check_against_reference(Transform::Paper, true, 18, 0.9) < strict);
    }

    #[test]
    fn no_points_and_the_same_bits_with_a_kept_workspace() {
        let (train, outputs, scaling) = model(physics(), 37, 5, true);
        let s = ArdRbfSurrogate::new(physics(), scaling, &train, 37, &outputs, 1e-3).unwrap();
        let empty = s.predict(&[]).unwrap();
        assert_eq!(empty.prediction.n, 0);
        let mut ws = ArdWorkspace::default();
        let big = s.predict_in(&mut ws, &inputs(30, 1)).unwrap();
        // a call of several chunks gives the bits of its chunks
        let many = inputs(CHUNK_POINTS + 13, 4);
        let whole = s.predict(&many).unwrap();
        let tail = s.predict(&many[CHUNK_POINTS * D_RAW..]).unwrap();
        assert_eq!(whole.prediction.n, CHUNK_POINTS + 13);
        assert_eq!(
            whole.prediction.std[CHUNK_POINTS * 5..],
            tail.prediction.std[..]
        );
        assert_eq!(
            whole.prediction.mean[CHUNK_POINTS * 5..],
            tail.prediction.mean[..]
        );
        let raw = inputs(11, 2);
        // a workspace that held a larger call gives the same bits as a fresh one
        assert_eq!(
            s.predict_in(&mut ws, &raw).unwrap(),
            s.predict(&raw).unwrap()
        );
        assert_eq!(big.prediction.n, 30);
    }

    #[test]
    fn a_point_has_the_same_bits_wherever_it_is_evaluated() {
        // every sum runs along one lane in the training points' order, whatever the block,
        // its lane, the pass over the bases or the number of points
        let (train, outputs, scaling) = model(physics(), 37, 5, true);
        let s = ArdRbfSurrogate::new(physics(), scaling, &train, 37, &outputs, 1e-3).unwrap();
        let raw = inputs(34, 9);
        let all = s.predict(&raw).unwrap();
        for (from, to) in [(0, 1), (16, 18), (29, 34), (3, 11), (30, 34), (8, 34)] {
            let part = s.predict(&raw[from * D_RAW..to * D_RAW]).unwrap();
            let (a, b) = (&all.prediction, &part.prediction);
            assert_eq!(a.mean[from * 5..to * 5], b.mean[..], "{from}..{to}");
            assert_eq!(a.std[from * 5..to * 5], b.std[..], "{from}..{to}");
            assert_eq!(all.needs_exact[from * 5..to * 5], part.needs_exact[..]);
        }
    }

    #[test]
    fn every_instruction_set_level_gives_the_same_bits() {
        // the lanes of a block, full or narrowed (1-2 and 3-4 points in a last block), do the
        // same operations on every level; on a CPU without AVX-512 (or AVX2) the higher
        // levels run the next lower code, and the comparison holds trivially for them
        use crate::dispatch::{AVX2, AVX512, GENERIC};
        for with_std in [true, false] {
            let (train, outputs, scaling) = model(physics(), 37, 5, with_std);
            let s = ArdRbfSurrogate::new(physics(), scaling, &train, 37, &outputs, 1e-3).unwrap();
            let mut ws = ArdWorkspace::default();
            for n in [1, 2, 3, 4, 5, 8, 9, 12, 18, 26] {
                let raw = inputs(n, 5);
                let generic = s.predict_at(Some(GENERIC), &mut ws, &raw).unwrap();
                for level in [AVX2, AVX512] {
                    let p = s.predict_at(Some(level), &mut ws, &raw).unwrap();
                    let bits = |p: &ArdPrediction| {
                        let q = &p.prediction;
                        (q.mean.iter().chain(&q.std).chain(&q.distance))
                            .map(|v| v.to_bits())
                            .collect::<Vec<_>>()
                    };
                    assert_eq!(
                        bits(&p),
                        bits(&generic),
                        "std {with_std}, {n} points, {level}"
                    );
                    assert_eq!(p.needs_exact, generic.needs_exact);
                }
            }
        }
    }

    #[test]
    fn bad_models_and_inputs_are_refused() {
        let (train, outputs, scaling) = model(Transform::Paper, 37, 5, true);
        let new = |outputs: &[ArdOutput], rtol: f64| {
            ArdRbfSurrogate::new(Transform::Paper, scaling.clone(), &train, 37, outputs, rtol)
        };
        let s = new(&outputs, 1e-3).unwrap();
        assert!(s.predict(&[1.0; 7]).is_err());
        let mut nan = inputs(3, 1);
        nan[4] = f64::NAN;
        assert!(s.predict(&nan).is_err());
        assert!(new(&outputs, 1.5).is_err());
        let mut o = outputs.clone();
        o[1].length_scale[2] = 0.0;
        assert!(new(&o, 1e-3).is_err());
        let mut o = outputs.clone();
        o[2].std_basis = None; // some outputs with a basis, some without
        assert!(new(&o, 1e-3).is_err());
        let mut o = outputs.clone();
        o[0].std_basis.as_mut().unwrap().eigenvalues.pop();
        assert!(new(&o, 1e-3).is_err());
        let mut o = outputs.clone();
        o[0].std_basis.as_mut().unwrap().noise = 0.0;
        assert!(new(&o, 1e-3).is_err());
        let mut o = outputs;
        o[3].dual_coef.pop();
        assert!(new(&o, 1e-3).is_err());
        let p = ArdRbfSurrogate::new(physics(), scaling.clone(), &train, 37, &[], 1e-3);
        assert!(p.is_err());
    }
}
