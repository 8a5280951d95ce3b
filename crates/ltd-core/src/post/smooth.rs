//! The exact distance-weighted sliding mean on a uniform grid
//! (`railtwin.en14363._box_means_on_grid`) and numpy's linear percentiles.

use super::simd::{self, SimdLevel};
use super::{invalid, PostResult};

/// Running integrals ∫ x dp of the two signals `x` and `y` (piecewise linear in the shared
/// positions `p`, non-decreasing, at least 2 samples) from `p[0]` to each point of `pts`
/// (non-decreasing, inside `[p[0], p[last]]`), into `out_x` / `out_y`. One forward walk: the
/// segment of a point is the last sample at or before it (the last segment for the end
/// point), and the integral is accumulated sample by sample as numpy's `cumsum` does.
///
/// The walk only keeps what each point needs (in `scratch`, 8 values a point); the points are
/// then evaluated in a branch-free loop with nothing carried from point to point, which
/// vectorises (the division by the segment's length is the costly part). The same operations
/// in the same order as evaluating each point during the walk: the same numbers.
#[inline(always)]
fn integrals_at(
    p: &[f64],
    x: &[f64],
    y: &[f64],
    pts: &[f64],
    out_x: &mut [f64],
    out_y: &mut [f64],
    scratch: &mut Vec<f64>,
) {
    // blocks of points small enough that the walk's values stay in L1 until evaluated
    const B: usize = 128;
    let n = pts.len();
    scratch.clear();
    scratch.resize(8 * B, 0.0);
    let (h, rest) = scratch.split_at_mut(B);
    let (d, rest) = rest.split_at_mut(B);
    let (x0, rest) = rest.split_at_mut(B);
    let (dx, rest) = rest.split_at_mut(B);
    let (ax, rest) = rest.split_at_mut(B);
    let (y0, rest) = rest.split_at_mut(B);
    let (dy, ay) = rest.split_at_mut(B);
    let (out_x, out_y) = (&mut out_x[..n], &mut out_y[..n]);
    let mut walk = Walk2 {
        k: 0,
        sx: 0.0,
        sy: 0.0,
    };
    for (b, q) in pts.chunks(B).enumerate() {
        let m = q.len();
        walk.run(
            p,
            x,
            y,
            q,
            [
                &mut h[..m],
                &mut d[..m],
                &mut x0[..m],
                &mut dx[..m],
                &mut ax[..m],
                &mut y0[..m],
                &mut dy[..m],
                &mut ay[..m],
            ],
        );
        eval_points(h, d, x0, dx, ax, &mut out_x[b * B..b * B + m]);
        eval_points(h, d, y0, dy, ay, &mut out_y[b * B..b * B + m]);
    }
}

/// The state of [`integrals_at`]'s walk between blocks of points: the current segment and
/// the two running integrals up to its start.
#[derive(Clone, Copy)]
struct Walk2 {
    k: usize,
    sx: f64,
    sy: f64,
}

impl Walk2 {
    /// Walks on over the points `pts`, storing per point into `o` the segment's length h and
    /// the point's offset d in it, and for each signal the value at the segment's start, its
    /// change over the segment and the integral up to the segment's start.
    #[inline(always)]
    fn run(&mut self, p: &[f64], x: &[f64], y: &[f64], pts: &[f64], o: [&mut [f64]; 8]) {
        let [h, d, x0, dx, ax, y0, dy, ay] = o;
        // (at least 2 samples: `last` = p.len() - 2 does not wrap, so `k < last` bounds
        // k + 1 and the compiler drops the per-sample bounds checks)
        assert!(p.len() >= 2, "at least 2 samples");
        let last = p.len() - 2;
        let (x, y) = (&x[..p.len()], &y[..p.len()]);
        // (outputs cut to the points: the stores need no bounds checks either)
        let m = pts.len();
        let (h, d, x0, dx) = (&mut h[..m], &mut d[..m], &mut x0[..m], &mut dx[..m]);
        let (ax, y0, dy, ay) = (&mut ax[..m], &mut y0[..m], &mut dy[..m], &mut ay[..m]);
        let Self {
            mut k,
            mut sx,
            mut sy,
        } = *self;
        for (i, &q) in pts.iter().enumerate() {
            while k < last && p[k + 1] <= q {
                let dp = p[k + 1] - p[k];
                sx += 0.5 * (x[k + 1] + x[k]) * dp;
                sy += 0.5 * (y[k + 1] + y[k]) * dp;
                k += 1;
            }
            h[i] = p[k + 1] - p[k];
            d[i] = q - p[k];
            x0[i] = x[k];
            dx[i] = x[k + 1] - x[k];
            ax[i] = sx;
            y0[i] = y[k];
            dy[i] = y[k + 1] - y[k];
            ay[i] = sy;
        }
        *self = Self { k, sx, sy };
    }
}

/// `out[i] = a[i] + d[i] (x0[i] + 0.5 slope d[i])`, slope = dx / h (0 on a zero-length
/// segment): the integral at each point from the walk's values.
#[inline(always)]
fn eval_points(h: &[f64], d: &[f64], x0: &[f64], dx: &[f64], a: &[f64], out: &mut [f64]) {
    let n = out.len();
    let (h, d, x0, dx, a) = (&h[..n], &d[..n], &x0[..n], &dx[..n], &a[..n]);
    for i in 0..n {
        let slope = if h[i] > 0.0 { dx[i] / h[i] } else { 0.0 };
        out[i] = a[i] + d[i] * (x0[i] + 0.5 * slope * d[i]);
    }
}

/// `out[i] = (f_hi[i] - f_lo[i]) / (q_hi[i] - q_lo[i])`: the means over the windows from the
/// integrals at their ends. Where four windows in a row have the full length `full` and it is
/// a power of two (2 m: the usual case away from clipped ends), the division is a
/// multiplication by its reciprocal, which is exact: x / 2^e and x * 2^-e are both the
/// correctly rounded x 2^-e (a division costs several multiplications).
#[inline(always)]
fn window_means(
    f_hi: &[f64],
    f_lo: &[f64],
    q_hi: &[f64],
    q_lo: &[f64],
    full: f64,
    out: &mut [f64],
) {
    const L: usize = 4;
    let n = out.len();
    let (f_hi, f_lo, q_hi, q_lo) = (&f_hi[..n], &f_lo[..n], &q_hi[..n], &q_lo[..n]);
    let pow2 = full.is_finite() && full > 0.0 && full.to_bits() & ((1u64 << 52) - 1) == 0;
    let inv = 1.0 / full; // exact for a power of two (of a normal range)
    let pow2 = pow2 && inv.is_normal() && full.is_normal();
    let n4 = n / L * L;
    let mut i = 0;
    while i < n4 {
        let width: [f64; L] = std::array::from_fn(|l| q_hi[i + l] - q_lo[i + l]);
        let diff: [f64; L] = std::array::from_fn(|l| f_hi[i + l] - f_lo[i + l]);
        let o = &mut out[i..i + L];
        if pow2 && width.iter().all(|&w| w == full) {
            for l in 0..L {
                o[l] = diff[l] * inv;
            }
        } else {
            for l in 0..L {
                o[l] = diff[l] / width[l];
            }
        }
        i += L;
    }
    for i in n4..n {
        let width = q_hi[i] - q_lo[i];
        out[i] = (f_hi[i] - f_lo[i]) / width;
    }
}

/// The uniform evaluation grid over a window: `start + step k`, k = 0..n, both ends included
/// (`railtwin.en14363.assessment_grid`). Returns (n, start).
pub fn grid_len(start_m: f64, end_m: f64, step_m: f64) -> PostResult<usize> {
    if !(step_m.is_finite() && step_m > 0.0) {
        return invalid(format!("step_m must be positive, got {}", step_m));
    }
    let length = end_m - start_m;
    if !(length.is_finite() && length > 0.0) {
        return invalid(format!(
            "empty assessment window [{}, {}] m",
            start_m, end_m
        ));
    }
    Ok((length / step_m + 1e-9).floor() as usize + 1)
}

/// Sliding-mean evaluator on a uniform grid, with its scratch buffers (reuse across signals).
#[derive(Clone, Debug)]
pub struct GridMean {
    n_q: usize,
    half_m: f64,
    /// Length of the sliding mean, m.
    window_m: f64,
    /// The unclipped points (see `new`).
    grid: Vec<f64>,
    /// Grid points per half window when the step divides it (the shared-ends branch), else 0.
    pub(super) m: usize,
    pts: Vec<f64>,
    pts_hi: Vec<f64>,
    f: [Vec<f64>; 4],
    /// Scratch of [`integrals_at`].
    scratch: Vec<f64>,
}

impl GridMean {
    /// Mean over `window_m` at the `n_q` points `start_m + step_m k`.
    pub fn new(start_m: f64, step_m: f64, n_q: usize, window_m: f64) -> Self {
        // numpy builds the grid first and reads its step back: mirror that rounding
        let step = if n_q > 1 {
            (start_m + step_m) - start_m
        } else {
            window_m
        };
        let m_f = (0.5 * window_m / step).round_ties_even();
        let shared =
            n_q >= 2 && m_f >= 1.0 && (m_f * step - 0.5 * window_m).abs() <= 1e-9 * window_m;
        let m = if shared { m_f as usize } else { 0 };
        let n_pts = if shared { n_q + 2 * m } else { n_q };
        let step_used = if shared { step } else { step_m };
        // the points before clipping to a record (the same for every record): the extended
        // grid start + step (i - m) with its window ends (shared ends), or the grid itself
        let grid = if shared {
            let mf = m as f64;
            (0..n_pts)
                .map(|i| start_m + step_used * (i as f64 - mf))
                .collect()
        } else {
            (0..n_q).map(|i| start_m + step_used * i as f64).collect()
        };
        Self {
            n_q,
            half_m: 0.5 * window_m,
            window_m,
            grid,
            m,
            pts: vec![0.0; n_pts],
            pts_hi: vec![0.0; if shared { 0 } else { n_q }],
            f: std::array::from_fn(|_| vec![0.0; n_pts]),
            scratch: Vec::new(),
        }
    }

    /// Number of grid points.
    pub fn n_q(&self) -> usize {
        self.n_q
    }

    /// The exact sliding means of `front` and `rear` (sampled at positions `p`, non-decreasing,
    /// at least 2 samples) at the grid points, into `out_front` / `out_rear` (`n_q` each). Window ends
    /// are clipped to the record, the mean is then over what exists.
    #[inline(always)]
    pub fn means2(
        &mut self,
        p: &[f64],
        front: &[f64],
        rear: &[f64],
        out_front: &mut [f64],
        out_rear: &mut [f64],
    ) {
        let (p0, p1) = (p[0], p[p.len() - 1]);
        let clip = |v: f64| v.max(p0).min(p1);
        let n_q = self.n_q;
        let (out_front, out_rear) = (&mut out_front[..n_q], &mut out_rear[..n_q]);
        let [fa, fb, fc, fd] = &mut self.f;
        if self.m > 0 {
            // window ends of point i are extended-grid points i and i + 2m
            for (v, &g) in self.pts.iter_mut().zip(&self.grid) {
                *v = clip(g);
            }
            integrals_at(p, front, rear, &self.pts, fa, fb, &mut self.scratch);
            let w = 2 * self.m;
            let (lo, hi) = (&self.pts[..n_q], &self.pts[w..]);
            window_means(&fa[w..], fa, hi, lo, self.window_m, out_front);
            window_means(&fb[w..], fb, hi, lo, self.window_m, out_rear);
        } else {
            for (i, &g) in self.grid.iter().enumerate() {
                let q = clip(g);
                self.pts[i] = (q - self.half_m).max(p0);
                self.pts_hi[i] = (q + self.half_m).min(p1);
            }
            integrals_at(p, front, rear, &self.pts, fa, fb, &mut self.scratch);
            integrals_at(p, front, rear, &self.pts_hi, fc, fd, &mut self.scratch);
            window_means(fc, fa, &self.pts_hi, &self.pts, self.window_m, out_front);
            window_means(fd, fb, &self.pts_hi, &self.pts, self.window_m, out_rear);
        }
    }
}

/// Order statistics kept by a scan at each end of the data in [`percentiles_linear`]: the
/// 0.15 % / 99.85 % percentiles of the ~10^3 grid values of a wagon fall within the few
/// smallest / largest, where a scan is cheaper than a selection.
const END_K: usize = 8;

/// Lanes of the vectorised scans (eight doubles: two AVX2 vectors, four SSE2).
const W: usize = 8;

/// The `END_K` smallest of `values` ascending (`low`) or largest descending (not `low`): the
/// first `END_K` of a stable sort of `sign * v` (ties in the order of `values`; NaN never
/// taken; +inf / placeholders are `INFINITY` either way).
///
/// An insertion scan keeps them; what makes it fast is skipping, eight values at a time, every
/// block with no value that could enter. A value `u` cannot be among the `END_K` first if
/// (a) `u >= buf[END_K - 1]` (`END_K` values kept already come before it), or (b) `u > t`, `t`
/// the largest of the eight lane minima of a first pass (eight distinct values lie at or below
/// `t`, all smaller than `u`). Skipping such values leaves the result unchanged, and a block
/// that holds any other value is scanned value by value with the plain rule, so the kept values
/// are exactly those of the plain scan over all values.
#[inline(always)]
fn end_statistics(values: &[f64], low: bool) -> [f64; END_K] {
    let sign = if low { 1.0 } else { -1.0 };
    let mut buf = [f64::INFINITY; END_K];
    let blocks = values.chunks_exact(W);
    let rest = blocks.remainder();
    let mut m = [f64::INFINITY; W];
    for c in blocks.clone() {
        lane_min(&mut m, c, sign);
    }
    let t = max_of(&m);
    for c in blocks {
        if end_hit(c, sign, buf[END_K - 1], t) {
            for &v in c {
                insert_end(&mut buf, sign * v);
            }
        }
    }
    for &v in rest {
        insert_end(&mut buf, sign * v);
    }
    buf.map(|v| sign * v)
}

/// The plain rule of the end scans: `u` enters the sorted `buf` if below its last entry, after
/// the entries at or below it.
#[inline(always)]
fn insert_end(buf: &mut [f64; END_K], u: f64) {
    if u < buf[END_K - 1] {
        let mut j = END_K - 1;
        while j > 0 && buf[j - 1] > u {
            buf[j] = buf[j - 1];
            j -= 1;
        }
        buf[j] = u;
    }
}

/// Lane minima of `sign * c` into `m`.
#[inline(always)]
fn lane_min(m: &mut [f64; W], c: &[f64], sign: f64) {
    for l in 0..W {
        let u = sign * c[l];
        m[l] = if u < m[l] { u } else { m[l] };
    }
}

#[inline(always)]
fn max_of(m: &[f64; W]) -> f64 {
    m.iter()
        .fold(f64::NEG_INFINITY, |a, &b| if b > a { b } else { a })
}

/// Whether block `c` holds a value that may enter an end scan (see [`end_statistics`]).
#[inline(always)]
fn end_hit(c: &[f64], sign: f64, thr: f64, t: f64) -> bool {
    let mut hit = false;
    for &v in c {
        let u = sign * v;
        hit |= (u < thr) & (u <= t);
    }
    hit
}

/// Whether block `c` holds a key in `lo..=hi`.
#[inline(always)]
fn band_hit(c: &[f64], lo: i64, hi: i64) -> bool {
    let mut hit = false;
    for &v in c {
        let k = key(v);
        hit |= (k >= lo) & (k <= hi);
    }
    hit
}

/// [`end_statistics`] at both ends and the sample-guided band of [`select_pair`] for rank
/// `k`, in two sweeps over `values` instead of six: the first takes the lane minima of both
/// ends and counts the band, the second runs both end scans and gathers the band. Each scan
/// sees the same values in the same order and applies the same rule as on its own, so the
/// results are those of the separate calls. The pair is `None` where [`select_pair`] would
/// have to retry with a wider band or give up (the caller then calls it).
#[inline(always)]
fn ends_and_pair(
    values: &[f64],
    k: usize,
    band: &mut Vec<i64>,
) -> ([f64; END_K], [f64; END_K], Option<(f64, f64)>) {
    let n = values.len();
    // `neg * v` as the plain scan's `sign * v`: the same operation
    let neg = -1.0;
    let (lo, hi) = sample_band(values, k, 3);
    let blocks = values.chunks_exact(W);
    let rest = blocks.remainder();
    let (mut m_lo, mut m_hi) = ([f64::INFINITY; W], [f64::INFINITY; W]);
    let (mut below, mut within) = ([0u64; W], [0u64; W]);
    for c in blocks.clone() {
        lane_min(&mut m_lo, c, 1.0);
        lane_min(&mut m_hi, c, neg);
        count_block(c, lo, hi, &mut below, &mut within);
    }
    for &v in rest {
        let kv = key(v);
        below[0] += u64::from(kv < lo);
        within[0] += u64::from((kv >= lo) & (kv <= hi));
    }
    let (t_lo, t_hi) = (max_of(&m_lo), max_of(&m_hi));
    let below = below.iter().sum::<u64>() as usize;
    let within = within.iter().sum::<u64>() as usize;
    let last = k + 1 >= n;
    let use_band = below <= k && below + within > k + usize::from(!last);
    band.clear();
    let (mut b_lo, mut b_hi) = ([f64::INFINITY; END_K], [f64::INFINITY; END_K]);
    for c in blocks {
        if end_hit(c, 1.0, b_lo[END_K - 1], t_lo) {
            for &v in c {
                insert_end(&mut b_lo, v);
            }
        }
        if end_hit(c, neg, b_hi[END_K - 1], t_hi) {
            for &v in c {
                insert_end(&mut b_hi, neg * v);
            }
        }
        if use_band && band_hit(c, lo, hi) {
            push_band(c, lo, hi, band);
        }
    }
    for &v in rest {
        insert_end(&mut b_lo, v);
        insert_end(&mut b_hi, neg * v);
    }
    if use_band {
        push_band(rest, lo, hi, band);
    }
    let pair = match (use_band, lo == hi) {
        (true, true) => checked_pair(lo, lo),
        (true, false) => pair_in_band(band, k - below, last),
        (false, _) => None,
    };
    (b_lo, b_hi.map(|v| neg * v), pair)
}

/// Adds block `c`'s keys below `lo` and within `lo..=hi` to the lane counts.
#[inline(always)]
fn count_block(c: &[f64], lo: i64, hi: i64, below: &mut [u64; W], within: &mut [u64; W]) {
    for l in 0..W {
        let k = key(c[l]);
        // each test as a whole-lane mask (0 or all ones), subtracted: the vector compares'
        // own results, with no narrowing of booleans and widening back
        let is_below = -i64::from(k < lo);
        let not_above = -i64::from(k <= hi);
        below[l] = below[l].wrapping_sub(is_below as u64);
        within[l] = within[l].wrapping_sub((!is_below & not_above) as u64);
    }
}

/// Appends the keys of `c` in `lo..=hi` to `band`, in order.
#[inline(always)]
fn push_band(c: &[f64], lo: i64, hi: i64, band: &mut Vec<i64>) {
    for &v in c {
        let k = key(v);
        if (k >= lo) & (k <= hi) {
            band.push(k);
        }
    }
}

/// Keys bracketing rank `k` of `values`: the order statistics `margin` below and above its
/// expected rank in a sorted strided sample (the ends open where the sample runs out).
#[inline(always)]
fn sample_band(values: &[f64], k: usize, margin: usize) -> (i64, i64) {
    let n = values.len();
    let mut sample: [i64; SAMPLE] = std::array::from_fn(|i| key(values[i * n / SAMPLE]));
    sample.sort_unstable();
    let r = k * SAMPLE / n;
    let lo = if r >= margin {
        sample[r - margin]
    } else {
        i64::MIN
    };
    let hi = if r + margin < SAMPLE {
        sample[r + margin]
    } else {
        i64::MAX
    };
    (lo, hi)
}

/// Statistics j and j + 1 (j again if `last`) of the keys in `band` (as doubles), or `None`
/// where the plain selection's answer could differ in its bits (see [`select_pair`]).
#[inline(always)]
fn pair_in_band(band: &mut [i64], j: usize, last: bool) -> Option<(f64, f64)> {
    let (_, &mut a, right) = band.select_nth_unstable(j);
    let b = if last {
        a
    } else {
        right.iter().copied().fold(i64::MAX, i64::min)
    };
    checked_pair(a, b)
}

/// The statistics of keys `a` and `b` as doubles, or `None` where the plain selection's answer
/// could differ in its bits (see [`select_pair`]).
#[inline(always)]
fn checked_pair(a: i64, b: i64) -> Option<(f64, f64)> {
    let (a, b) = (from_key(a), from_key(b));
    if a.is_nan() || b.is_nan() || (b == 0.0 && b.is_sign_negative()) {
        return None;
    }
    Some((a, b))
}

/// Integer key of a double whose order is `f64::total_cmp`'s (sign-magnitude to two's
/// complement: negative values have their other 63 bits flipped); its own inverse.
#[inline(always)]
fn key(v: f64) -> i64 {
    let b = v.to_bits() as i64;
    b ^ (((b >> 63) as u64) >> 1) as i64
}

#[inline(always)]
fn from_key(k: i64) -> f64 {
    f64::from_bits((k ^ (((k >> 63) as u64) >> 1) as i64) as u64)
}

/// Values below which the sample-guided selection gives up on a small array (a plain
/// selection is as fast there).
const SELECT_MIN_N: usize = 256;
/// Sample of the sample-guided selection.
const SAMPLE: usize = 64;

/// Order statistics `k` and `k + 1` (`k` again past the end) of `values` in
/// `f64::total_cmp` order, without reordering `values`: the pair the plain path of
/// [`percentiles_linear`] takes from `select_nth_unstable_by` (statistic k) and the minimum of
/// what lies above it (k + 1). `None` where that path's answer could differ in its bits (a NaN
/// or a negative zero as statistic k + 1, where `f64::min` over the values above picks by
/// position, not order) or where the guess of the band misses: the caller then runs the plain
/// path.
///
/// A strided sample's order statistics bracket a band of keys that should hold ranks k and
/// k + 1; one vectorised pass counts the values below and within it; if the ranks fall inside,
/// the band's values (a few percent of the array) are gathered and the two statistics selected
/// among them. Exact whatever the guess: a wrong band is only slower (the next try, then the
/// plain path).
#[inline(always)]
pub(super) fn select_pair(values: &[f64], k: usize, band: &mut Vec<i64>) -> Option<(f64, f64)> {
    let n = values.len();
    if n < SELECT_MIN_N {
        return None;
    }
    let last = k + 1 >= n; // no statistic k + 1: b = a
    for margin in [3usize, 12] {
        let (lo, hi) = sample_band(values, k, margin);
        let (below, within) = count_band(values, lo, hi);
        // ranks below..below + within lie in the band
        if below > k || below + within <= k + usize::from(!last) {
            continue;
        }
        if lo == hi {
            // a band of one key: both statistics are it
            return checked_pair(lo, lo);
        }
        // ties (e.g. the steps of a time axis take a few values, thousands of times each):
        // a band holding only its two end keys fixes every rank in it by their counts
        let (n_lo, n_hi) = count_equal(values, lo, hi);
        if n_lo + n_hi == within {
            let at = |r: usize| if r < below + n_lo { lo } else { hi };
            let b = if last { at(k) } else { at(k + 1) };
            return checked_pair(at(k), b);
        }
        band.clear();
        gather_band(values, lo, hi, band);
        debug_assert_eq!(band.len(), within);
        return pair_in_band(band, k - below, last);
    }
    None
}

/// (number of keys equal to `lo`, number equal to `hi`).
#[inline(always)]
fn count_equal(values: &[f64], lo: i64, hi: i64) -> (usize, usize) {
    let n_lo = values.iter().map(|&v| usize::from(key(v) == lo)).sum();
    let n_hi = values.iter().map(|&v| usize::from(key(v) == hi)).sum();
    (n_lo, n_hi)
}

/// (number of keys below `lo`, number in `lo..=hi`), in `W` lanes.
#[inline(always)]
fn count_band(values: &[f64], lo: i64, hi: i64) -> (usize, usize) {
    let mut below = [0u64; W];
    let mut within = [0u64; W];
    let blocks = values.chunks_exact(W);
    for &v in blocks.remainder() {
        let k = key(v);
        below[0] += u64::from(k < lo);
        within[0] += u64::from((k >= lo) & (k <= hi));
    }
    for c in blocks {
        count_block(c, lo, hi, &mut below, &mut within);
    }
    (
        below.iter().sum::<u64>() as usize,
        within.iter().sum::<u64>() as usize,
    )
}

/// Appends the keys in `lo..=hi` to `band`, skipping blocks of `W` with none.
#[inline(always)]
fn gather_band(values: &[f64], lo: i64, hi: i64, band: &mut Vec<i64>) {
    let blocks = values.chunks_exact(W);
    let rest = blocks.remainder();
    for c in blocks {
        if band_hit(c, lo, hi) {
            push_band(c, lo, hi, band);
        }
    }
    push_band(rest, lo, hi, band);
}

/// Percentiles `percent` (ascending, in %) of `values` by linear interpolation between order
/// statistics, numpy's default method (virtual index (n - 1) q, the weight applied from the
/// nearer neighbour like numpy's `_lerp`). Reorders `values`; `out` gets one value each.
pub fn percentiles_linear(values: &mut [f64], percent: &[f64], out: &mut [f64]) {
    percentiles_at(simd::simd_level(), values, percent, out, &mut Vec::new());
}

simd::multiversion! {
    /// [`GridMean::means2`] compiled for `level`.
    pub(super) fn means2_at(
        g: &mut GridMean,
        p: &[f64],
        front: &[f64],
        rear: &[f64],
        out_front: &mut [f64],
        out_rear: &mut [f64],
    ) -> () = means2_body;
}

#[inline(always)]
fn means2_body(
    _level: SimdLevel,
    g: &mut GridMean,
    p: &[f64],
    front: &[f64],
    rear: &[f64],
    out_front: &mut [f64],
    out_rear: &mut [f64],
) {
    g.means2(p, front, rear, out_front, out_rear)
}

simd::multiversion! {
    pub(super) fn percentiles_at(
        values: &mut [f64],
        percent: &[f64],
        out: &mut [f64],
        scratch: &mut Vec<i64>,
    ) -> () = percentiles_body;
}

/// [`percentiles_linear`] with a scratch buffer (compiled per instruction set).
#[inline(always)]
pub(super) fn percentiles_body(
    _level: SimdLevel,
    values: &mut [f64],
    percent: &[f64],
    out: &mut [f64],
    scratch: &mut Vec<i64>,
) {
    let n = values.len();
    assert!(n > 0, "percentile of an empty array");
    assert_eq!(percent.len(), out.len());
    assert!(
        percent.windows(2).all(|w| w[0] <= w[1]),
        "percentiles must be ascending"
    );
    let index = |q: f64| {
        let v = (n - 1) as f64 * (q / 100.0);
        if v >= (n - 1) as f64 {
            (n - 1, 0.0)
        } else {
            (v.floor() as usize, v - v.floor())
        }
    };
    let lerp = |a: f64, b: f64, gamma: f64| {
        let diff = b - a;
        if gamma >= 0.5 {
            b - diff * (1.0 - gamma)
        } else {
            a + diff * gamma
        }
    };
    // order statistics lo and lo + 1 (clipped) from the end scans where both lie in them
    let big = n > 4 * END_K;
    // the kernel's case (both ends and one selection, as 0.15 / 50 / 99.85 %): fused sweeps
    if big && n >= SELECT_MIN_N && percent.len() <= 8 {
        let (mut low, mut high, mut sel, mut other) = (false, false, None, false);
        for q in percent {
            let (lo, _) = index(*q);
            let hi = (lo + 1).min(n - 1);
            if hi < END_K {
                low = true;
            } else if lo >= n - END_K {
                high = true;
            } else {
                match sel {
                    None => sel = Some(lo),
                    Some(s) if s == lo => {}
                    Some(_) => other = true,
                }
            }
        }
        if let (true, true, Some(k), false) = (low, high, sel, other) {
            let (s_lo, s_hi, pair) = ends_and_pair(values, k, scratch);
            if let Some((a, b)) = pair.or_else(|| select_pair(values, k, scratch)) {
                for (q, o) in percent.iter().zip(out.iter_mut()) {
                    let (lo, gamma) = index(*q);
                    let hi = (lo + 1).min(n - 1);
                    *o = if hi < END_K {
                        lerp(s_lo[lo], s_lo[hi], gamma)
                    } else if lo >= n - END_K {
                        lerp(s_hi[n - 1 - lo], s_hi[n - 1 - hi], gamma)
                    } else {
                        lerp(a, b, gamma)
                    };
                }
                return;
            }
        }
    }
    let (mut low, mut high) = (None, None);
    let mut done = [false; 8];
    assert!(percent.len() <= done.len(), "at most 8 percentiles at once");
    if big {
        for (k, (q, o)) in percent.iter().zip(out.iter_mut()).enumerate() {
            let (lo, gamma) = index(*q);
            let hi = (lo + 1).min(n - 1);
            if hi < END_K {
                if low.is_none() {
                    low = Some(end_statistics(values, true));
                }
                let s = low.as_ref().expect("just set");
                *o = lerp(s[lo], s[hi], gamma);
                done[k] = true;
            } else if lo >= n - END_K {
                if high.is_none() {
                    high = Some(end_statistics(values, false));
                }
                let s = high.as_ref().expect("just set");
                *o = lerp(s[n - 1 - lo], s[n - 1 - hi], gamma);
                done[k] = true;
            }
        }
    }
    // the rest: the sample-guided selection, which leaves `values` as they are; if it gives up
    // on any percentile, the plain selection below does them all (on the values in their
    // original order, so even its order-dependent corners come out as they always did)
    let mut fast = [0.0; 8];
    let mut all_fast = true;
    for (k, q) in percent.iter().enumerate() {
        if done[k] {
            continue;
        }
        let (lo, gamma) = index(*q);
        match select_pair(values, lo, scratch) {
            Some((a, b)) => fast[k] = lerp(a, b, gamma),
            None => {
                all_fast = false;
                break;
            }
        }
    }
    if all_fast {
        for (k, o) in out.iter_mut().enumerate() {
            if !done[k] {
                *o = fast[k];
            }
        }
        return;
    }
    // plain selection, from the highest index down: after selecting index i in
    // values[..end], the i + 1 smallest values fill values[..=i], so the next (lower)
    // selection can shrink to them
    let mut end = n;
    let mut prev: Option<(usize, f64, f64)> = None; // (index, value, next order statistic)
    for (k, (q, o)) in percent.iter().zip(out.iter_mut()).enumerate().rev() {
        if done[k] {
            continue;
        }
        let (lo, gamma) = index(*q);
        let (a, b) = match prev {
            Some((i, a, b)) if i == lo => (a, b),
            _ => {
                let part = &mut values[..end];
                let (_, &mut a, right) = part.select_nth_unstable_by(lo, f64::total_cmp);
                // the next order statistic: the smallest of what lies above (or a past the end)
                let b = if lo + 1 >= n {
                    a
                } else if right.is_empty() {
                    prev.map_or(a, |(_, pa, _)| pa)
                } else {
                    right.iter().copied().fold(f64::INFINITY, f64::min)
                };
                end = lo + 1;
                (a, b)
            }
        };
        prev = Some((lo, a, b));
        *o = lerp(a, b, gamma);
    }
}
