//! EN 14363 post-processing of an LTD record: the coupler-force and speed features of every wagon.
//!
//! This is the compiled twin of `railtwin.features.features_all` (Python, numpy/scipy), which the
//! digital twin calls after every LTD run. It computes the same numbers the same way, step by
//! step, so the two agree to rounding (see `tests/test_features_fast.py`):
//!
//! - low-pass: Butterworth as second-order sections, designed like `scipy.signal.butter(order,
//!   fc, fs=fs, output="sos")` (analogue prototype poles, bilinear transform with the cut-off
//!   prewarped, the pole pair nearest the unit circle in the last section, the gain in the
//!   first), applied forward and backward like `scipy.signal.sosfiltfilt` (odd extension of
//!   3 (2 n_sections + 1) samples at each end, each pass started from the steady state of a
//!   constant input equal to its first sample);
//! - sliding mean: the exact distance-weighted mean over 2 m of the piecewise-linear signal,
//!   as `railtwin.en14363._box_means_on_grid` defines it (running trapezoid integral, window
//!   clipped to the record), on the window's 0.5 m grid;
//! - statistics: percentiles by linear interpolation between order statistics (numpy's
//!   default), found without a sort: scans at the two ends for the extreme percentiles, and for
//!   the median a count and a selection inside a narrow band of values bracketed by a strided
//!   sample (exact: where the band misses, or where `select_nth_unstable`'s answer could depend
//!   on the order of ties, the selection falls back to it);
//! - mean speed in the full curve: curve length over the time between the crossings of its two
//!   ends, interpolated linearly in the position record.
//!
//! Written by hand, not with a DSP crate, because the point is speed *and* bit-level agreement
//! with the scipy design (a different design or padding would move the numbers); single
//! thread, and the buffers live in a [`FeatureWorkspace`] that callers keep between calls.
//!
//! The hot loops are compiled twice, for the build's baseline (SSE2 on x86-64) and for AVX2,
//! and the second runs where the CPU has it (detected once; `RAILTWIN_NO_SIMD=1` pins the
//! first; see `simd.rs`): the crate is built for generic x86-64, which leaves the machines'
//! wider vectors unused, and the filter, the sliding mean's divisions and the scans are
//! vector work. Results are the same bit for bit on either path: the vector code does each
//! lane's IEEE operations in the scalar order, sums are never reassociated and nothing is
//! fused (the tests hold both paths to fingerprints of the outputs from before the dispatch).
//! The coupler forces are filtered all together, lane by lane in one sample-major block,
//! which hides the latency of each signal's recursion behind the others.

use thiserror::Error;

/// Errors of the post-processing kernel. The messages are those of the Python path
/// (`railtwin.features`), so either engine reports a bad record the same way.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum PostError {
    /// Bad input: NaN, a vehicle moving back, non-uniform time, a record too short, ...
    #[error("{0}")]
    InvalidInput(String),
}

/// Result alias of the module.
pub type PostResult<T> = std::result::Result<T, PostError>;

fn invalid<T>(msg: String) -> PostResult<T> {
    Err(PostError::InvalidInput(msg))
}

mod filter;
mod simd;
mod smooth;

pub use filter::{butter_lowpass_sos, Sos, ZeroPhaseFilter, LANES};
pub use simd::{simd_level, with_simd_level, SimdLevel};
pub use smooth::{grid_len, percentiles_linear, GridMean};

/// Number of NaN or infinite values. With SSE2 only (`Generic`), blocks are summed in eight
/// independent lanes (one add per value) and only a block whose sum is not finite is counted
/// value by value (a sum is finite iff its terms are, short of overflow, which only sends a
/// block to the exact count). With AVX2 the values that are not finite are counted directly:
/// a branch-free reduction the compiler vectorises cleanly at that width. The same count
/// either way.
#[inline(always)]
fn count_non_finite(level: SimdLevel, data: &[f64]) -> usize {
    match level {
        SimdLevel::Generic => data
            .chunks(1024)
            .map(|block| {
                if sum_is_finite(block) {
                    0
                } else {
                    block.iter().filter(|v| !v.is_finite()).count()
                }
            })
            .sum(),
        _ => data.iter().map(|&v| usize::from(!v.is_finite())).sum(),
    }
}

/// Whether the sum of `a` (in eight lanes) is finite: true if all values are finite, short of
/// an overflow (which callers resolve by counting).
#[inline(always)]
fn sum_is_finite(a: &[f64]) -> bool {
    let mut acc = [0.0f64; 8];
    let mut it = a.chunks_exact(8);
    for c in &mut it {
        for l in 0..8 {
            acc[l] += c[l];
        }
    }
    (acc.iter().sum::<f64>() + it.remainder().iter().sum::<f64>()).is_finite()
}

/// Whether any value of `a` may be NaN or infinite: exactly that with AVX2, and with SSE2
/// "the sum is not finite" (see [`count_non_finite`]; the caller counts after a yes).
#[inline(always)]
fn maybe_non_finite(level: SimdLevel, a: &[f64]) -> bool {
    match level {
        SimdLevel::Generic => !sum_is_finite(a),
        _ => a.iter().fold(false, |bad, &v| bad | !v.is_finite()),
    }
}

/// Whether `b[i] < a[i]` anywhere (a vehicle moving back between two rows).
#[inline(always)]
fn any_below(a: &[f64], b: &[f64]) -> bool {
    a.iter().zip(b).fold(false, |back, (x, y)| back | (y < x))
}

// ------------------------------------------------------------------------------------ record

/// Memory order of a (n_t, n_cols) record held in one slice.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Layout {
    /// C order: sample-major, `data[i * n_cols + j]` (numpy's default, the LTD's output).
    RowMajor,
    /// Fortran order: `data[j * n_t + i]`.
    ColMajor,
}

/// A read-only (n_t, n_cols) record: rows are time samples, columns vehicles or couplers.
#[derive(Clone, Copy, Debug)]
pub struct Record<'a> {
    data: &'a [f64],
    n_t: usize,
    n_cols: usize,
    layout: Layout,
    /// Distance in `data` between consecutive samples of a column / columns of a sample.
    row_stride: usize,
    col_stride: usize,
}

impl<'a> Record<'a> {
    /// Wraps `data` (length n_t n_cols) in the given layout.
    pub fn new(data: &'a [f64], n_t: usize, n_cols: usize, layout: Layout) -> PostResult<Self> {
        if data.len() != n_t * n_cols {
            return invalid(format!(
                "record of {} values cannot have shape ({n_t}, {n_cols})",
                data.len()
            ));
        }
        let (row_stride, col_stride) = match layout {
            Layout::RowMajor => (n_cols, 1),
            Layout::ColMajor => (1, n_t),
        };
        Ok(Self {
            data,
            n_t,
            n_cols,
            layout,
            row_stride,
            col_stride,
        })
    }

    /// Number of samples.
    pub fn n_t(&self) -> usize {
        self.n_t
    }

    /// Number of columns.
    pub fn n_cols(&self) -> usize {
        self.n_cols
    }

    #[inline(always)]
    fn at(&self, i: usize, j: usize) -> f64 {
        self.data[i * self.row_stride + j * self.col_stride]
    }

    /// `dst[i * row_step + c * lane_step]` = column `col0 + c` at row `starts[c] + i`, for
    /// c < starts.len() and i < n, rows past the end repeating the last one. Destination row
    /// by destination row: the writes run in sequence, the reads are one strided stream per
    /// column (which the prefetchers follow), no index arithmetic beyond an add.
    #[inline(always)]
    fn gather(
        &self,
        col0: usize,
        starts: &[usize],
        n: usize,
        dst: &mut [f64],
        row_step: usize,
        lane_step: usize,
        offs: &mut Vec<usize>,
    ) {
        let last = self.n_t - 1;
        // rows no column clips: every value at offs[c] + i row_stride
        let direct = starts
            .iter()
            .map(|&s| self.n_t.saturating_sub(s))
            .min()
            .unwrap_or(0)
            .min(n);
        offs.clear();
        offs.extend(
            starts
                .iter()
                .enumerate()
                .map(|(c, &s)| s.min(last) * self.row_stride + (col0 + c) * self.col_stride),
        );
        if lane_step == 1 {
            // lanes side by side in each destination row: row by row (one write stream)
            for i in 0..direct {
                let base = i * self.row_stride;
                let row = &mut dst[i * row_step..i * row_step + offs.len()];
                for (d, &o) in row.iter_mut().zip(offs.iter()) {
                    *d = self.data[o + base];
                }
            }
        } else if direct > 0 {
            // each lane a contiguous run of the destination: lane by lane (one read stream,
            // one write stream at a time)
            for (c, &o) in offs.iter().enumerate() {
                let run = &mut dst[c * lane_step..c * lane_step + (direct - 1) * row_step + 1];
                let src = &self.data[o..];
                for (d, s) in run
                    .iter_mut()
                    .step_by(row_step)
                    .zip(src.iter().step_by(self.row_stride))
                {
                    *d = *s;
                }
            }
        }
        for i in direct..n {
            for (c, &s) in starts.iter().enumerate() {
                dst[i * row_step + c * lane_step] = self.at((s + i).min(last), col0 + c);
            }
        }
    }

    #[inline(always)]
    fn non_finite(&self, level: SimdLevel) -> usize {
        count_non_finite(level, self.data)
    }

    /// (any value not finite, a column that goes back): one pass over the record, which
    /// for a long train is tens of MB and memory-bound, a block of rows at a time (each row
    /// against the one before it, the previous block's last row too). No early exit inside a
    /// block: the branch-free tests over it vectorise.
    #[inline(always)]
    #[cfg(test)] // (the check calls `scan_at` with its own level)
    fn scan_monotone(&self) -> (bool, bool) {
        self.scan_at(simd_level())
    }

    /// [`Self::scan_monotone`], the tests chosen for `level` (see [`count_non_finite`]).
    #[inline(always)]
    fn scan_at(&self, level: SimdLevel) -> (bool, bool) {
        let (n, c) = (self.n_t, self.n_cols);
        let (mut bad, mut goes_back) = (false, false);
        match self.layout {
            Layout::RowMajor => {
                let rows = (4096 / c.max(1)).max(1); // rows per block
                for i in (0..n).step_by(rows) {
                    let end = (i + rows).min(n);
                    bad |= maybe_non_finite(level, &self.data[i * c..end * c]);
                    let from = i.max(1);
                    if from < end {
                        goes_back |= any_below(
                            &self.data[(from - 1) * c..(end - 1) * c],
                            &self.data[from * c..end * c],
                        );
                    }
                }
            }
            Layout::ColMajor => {
                for col in self.data.chunks_exact(n.max(1)) {
                    bad |= maybe_non_finite(level, col);
                    goes_back |= n > 1 && any_below(&col[..n - 1], &col[1..]);
                }
            }
        }
        (bad, goes_back)
    }

    /// Number of samples of column `j` (non-decreasing) below `x` (`inclusive`: at or below).
    #[inline(always)]
    fn count_below(&self, j: usize, x: f64, inclusive: bool) -> usize {
        let (mut lo, mut hi) = (0, self.n_t);
        while lo < hi {
            let mid = lo + (hi - lo) / 2;
            let v = self.at(mid, j);
            if v < x || (inclusive && v == x) {
                lo = mid + 1;
            } else {
                hi = mid;
            }
        }
        lo
    }
}

// ---------------------------------------------------------------------------------- features

/// Settings of [`wagon_features`]; [`FeatureSettings::en14363`] gives the project's values.
#[derive(Clone, Debug, PartialEq)]
pub struct FeatureSettings {
    /// Assessment window of the vehicle centre, m (`railtwin.window.assessment_window`).
    pub window_start_m: f64,
    /// End of the assessment window, m.
    pub window_end_m: f64,
    /// Start of the full (circular) curve, m.
    pub curve_start_m: f64,
    /// Length of the full curve, m.
    pub curve_length_m: f64,
    /// Low-pass cut-off, Hz (EN 14363 / paper section 3: 20 Hz).
    pub cutoff_hz: f64,
    /// Butterworth order (even; the project uses 4, see `railtwin.en14363`).
    pub order: usize,
    /// Length of the sliding mean, m (EN 14363: 2 m).
    pub sliding_window_m: f64,
    /// Step of the evaluation grid, m (EN 14363 / UIC 518: 0.5 m).
    pub grid_step_m: f64,
    /// Record kept on each side of the samples a wagon needs, s, so the filter's edge
    /// transient has died out (`railtwin.features.FILTER_SETTLE_S` = 0.5 s).
    pub settle_s: f64,
    /// Low and high percentile of the percentile-max, % (EN 14363 F1/F2: 0.15, 99.85).
    pub percentiles: [f64; 2],
}

impl FeatureSettings {
    /// The project's EN 14363 values for a window and a curve.
    pub fn en14363(
        window_start_m: f64,
        window_end_m: f64,
        curve_start_m: f64,
        curve_length_m: f64,
    ) -> Self {
        Self {
            window_start_m,
            window_end_m,
            curve_start_m,
            curve_length_m,
            cutoff_hz: 20.0,
            order: 4,
            sliding_window_m: 2.0,
            grid_step_m: 0.5,
            settle_s: 0.5,
            percentiles: [0.15, 99.85],
        }
    }
}

/// Columns of each row of [`wagon_features`], in this order.
pub const WAGON_FEATURES: [&str; 5] = [
    "mean_speed_mps",
    "front_force_median_N",
    "rear_force_median_N",
    "front_force_max_N",
    "rear_force_max_N",
];

/// Checks an LTD record as `railtwin.features` does: all values finite, no vehicle moving back.
pub fn check_ltd_record(time_s: &[f64], position_m: &Record, force_n: &Record) -> PostResult<()> {
    check_at(simd_level(), time_s, position_m, force_n)
}

simd::multiversion! {
    fn check_at(time_s: &[f64], position_m: &Record, force_n: &Record) -> PostResult<()> = check_body;
}

#[inline(always)]
fn check_body(
    level: SimdLevel,
    time_s: &[f64],
    position_m: &Record,
    force_n: &Record,
) -> PostResult<()> {
    let (pos_bad, goes_back) = position_m.scan_at(level);
    let pos_bad = if pos_bad {
        position_m.non_finite(level)
    } else {
        0
    };
    for (name, bad) in [
        ("time", count_non_finite(level, time_s)),
        ("position", pos_bad),
        ("coupler_force", force_n.non_finite(level)),
    ] {
        if bad > 0 {
            return invalid(format!(
                "LTD result {name} contains {bad} NaN or infinite value(s)"
            ));
        }
    }
    if goes_back {
        return invalid("LTD result position is not monotonic (a vehicle moves back)".into());
    }
    Ok(())
}

/// Sample rate of uniformly spaced `time_s`, Hz: 1 / median step, rejecting steps that differ
/// from it by more than 0.1 % (`railtwin.en14363._sample_rate`).
pub fn sample_rate_hz(time_s: &[f64]) -> PostResult<f64> {
    rate_at(simd_level(), time_s)
}

simd::multiversion! {
    fn rate_at(time_s: &[f64]) -> PostResult<f64> = rate_body;
}

#[inline(always)]
fn rate_body(_level: SimdLevel, time_s: &[f64]) -> PostResult<f64> {
    if time_s.len() < 2 {
        return invalid("need at least 2 time samples".into());
    }
    // the steps, on the fly (no copy unless they differ): NaN steps count as not increasing,
    // as numpy's `dt <= 0` check with `any` does not
    let (t0, t1) = (&time_s[..time_s.len() - 1], &time_s[1..]);
    let bad = t0.iter().zip(t1).fold(false, |b, (a, c)| {
        let d = c - a;
        b | d.is_nan() | (d <= 0.0)
    });
    if bad {
        return invalid("time must be strictly increasing".into());
    }
    let m = t0.len();
    let mid = m / 2;
    let d0 = t1[0] - t0[0];
    let uniform = t0.iter().zip(t1).fold(true, |u, (a, c)| u & (c - a == d0));
    let dt: Vec<f64> = if uniform {
        Vec::new()
    } else {
        t0.iter().zip(t1).map(|(a, c)| c - a).collect()
    };
    // the median step: order statistics mid - 1 and mid (mid alone for odd m), exactly those
    // of `select_nth_unstable` (and the maximum below it): all steps are positive numbers,
    // whose order and values leave no choice
    let k = if m % 2 == 0 { mid - 1 } else { mid };
    let pair = if uniform {
        Some((d0, d0)) // equal steps: every statistic is that step
    } else {
        smooth::select_pair(&dt, k, &mut Vec::new())
    };
    let (lo_max, hi) = match pair {
        Some((a, b)) if m % 2 == 0 => (a, b),
        Some((a, _)) => (a, a),
        None => {
            let mut dt = dt.clone();
            let (left, &mut hi, _) = dt.select_nth_unstable_by(mid, f64::total_cmp);
            let lo_max = if m % 2 == 0 {
                left.iter().copied().fold(f64::NEG_INFINITY, f64::max)
            } else {
                hi
            };
            (lo_max, hi)
        }
    };
    let dt0 = if m % 2 == 0 { (lo_max + hi) / 2.0 } else { hi };
    // the largest deviation (a maximum: in any order the same; for equal steps the one
    // deviation, 0 unless d0 + d0 overflowed)
    let worst = if uniform {
        0.0_f64.max((d0 - dt0).abs())
    } else {
        dt.iter().fold(0.0_f64, |w, &d| w.max((d - dt0).abs()))
    };
    if worst > 1e-3 * dt0 {
        return invalid(
            "time samples are not uniformly spaced; the low-pass filter needs a constant sample \
             rate (resample the record first)"
                .into(),
        );
    }
    Ok(1.0 / dt0)
}

/// For every wagon (vehicles 1..n_v of `position_m`, front to rear), the five LTD-side
/// features [`WAGON_FEATURES`]: mean speed in the full curve (m/s) and the median and
/// percentile-max of the front and rear coupler forces (N, + tension) after the EN 14363
/// processing, evaluated on the window's grid. `force_n` has the n_v - 1 couplers (coupler i
/// joins vehicles i and i + 1); the last wagon's rear force is zero. `fs_hz` is the record's
/// sample rate ([`sample_rate_hz`]). Does not re-check the record ([`check_ltd_record`]).
///
/// Each wagon uses only the rows while it is in the window or the full curve (less half the
/// sliding mean), plus `settle_s` on each side; each coupler is filtered once over the union of
/// its two wagons' rows, all segments of one common length (rows past the end repeat the last):
/// the same segmentation as the Python path, so the filter's edge transients are the same too.
pub fn wagon_features(
    time_s: &[f64],
    position_m: &Record,
    force_n: &Record,
    fs_hz: f64,
    set: &FeatureSettings,
) -> PostResult<Vec<[f64; 5]>> {
    wagon_features_in(
        &mut FeatureWorkspace::default(),
        time_s,
        position_m,
        force_n,
        fs_hz,
        set,
    )
}

/// Buffers and the filter of [`wagon_features_in`], kept between calls: a caller that runs
/// it after every LTD run then neither redesigns the filter nor pays for fresh large
/// allocations (which the allocator maps anew, page by page, each time).
#[derive(Clone, Debug, Default)]
pub struct FeatureWorkspace {
    /// Sample-major block of all couplers' segments, filtered in place.
    block: Vec<f64>,
    /// The filtered segments of the two couplers of the current wagon (see `copy_out`).
    segments: [Vec<f64>; 2],
    /// The current wagon's positions at its rows.
    pos: Vec<f64>,
    /// Offsets of [`Record::gather`].
    offs: Vec<usize>,
    /// Keys of the percentiles' selection band.
    band: Vec<i64>,
    /// The sliding-mean evaluator, keyed by (window start, step, points, window) bits.
    grid: Option<((u64, u64, usize, u64), GridMean)>,
    /// One wagon's front and rear forces where copied, its two sliding means.
    front: Vec<f64>,
    rear: Vec<f64>,
    mean_front: Vec<f64>,
    mean_rear: Vec<f64>,
    /// The last filter, keyed by (order, cut-off bits, sample-rate bits).
    filter: Option<((usize, u64, u64), ZeroPhaseFilter)>,
}

/// [`wagon_features`] with the buffers of `ws` (same numbers).
pub fn wagon_features_in(
    ws: &mut FeatureWorkspace,
    time_s: &[f64],
    position_m: &Record,
    force_n: &Record,
    fs_hz: f64,
    set: &FeatureSettings,
) -> PostResult<Vec<[f64; 5]>> {
    features_body(simd_level(), ws, time_s, position_m, force_n, fs_hz, set)
}

/// [`wagon_features_in`] with the stages compiled for `level`.
fn features_body(
    level: SimdLevel,
    ws: &mut FeatureWorkspace,
    time_s: &[f64],
    position_m: &Record,
    force_n: &Record,
    fs_hz: f64,
    set: &FeatureSettings,
) -> PostResult<Vec<[f64; 5]>> {
    let n_t = position_m.n_t();
    let n_v = position_m.n_cols();
    if time_s.len() != n_t
        || n_t < 2
        || n_v < 2
        || force_n.n_t() != n_t
        || force_n.n_cols() != n_v - 1
    {
        return invalid(format!(
            "LTD record: time ({n_t},), position ({n_t}, n_v >= 2) and coupler_force ({n_t}, n_v - 1) \
             expected, got ({},), ({n_t}, {n_v}) and ({}, {})",
            time_s.len(),
            force_n.n_t(),
            force_n.n_cols()
        ));
    }
    if !(fs_hz.is_finite() && fs_hz > 0.0) {
        return invalid(format!("sample rate must be positive, got {}", fs_hz));
    }
    let [p_lo, p_hi] = set.percentiles;
    if !(0.0..=50.0).contains(&p_lo) || !(50.0..=100.0).contains(&p_hi) {
        return invalid(format!(
            "percentiles must satisfy 0 <= low <= 50 <= high <= 100, got [{}, {}]",
            p_lo, p_hi
        ));
    }
    let n_w = n_v - 1;
    let last = n_t - 1;

    // rows each wagon needs: [i0, i0 + len)
    let half = 0.5 * set.sliding_window_m;
    let c0 = set.curve_start_m;
    let c1 = set.curve_start_m + set.curve_length_m;
    let s0 = set.window_start_m.min(c0) - half;
    let s1 = set.window_end_m.max(c1) + half;
    let pad = (set.settle_s * fs_hz).ceil() as usize;
    let mut i0 = vec![0usize; n_w];
    let mut span = 0usize;
    for (w, start) in i0.iter_mut().enumerate() {
        let a = position_m.count_below(w + 1, s0, false).saturating_sub(pad);
        let b = position_m.count_below(w + 1, s1, true);
        *start = a;
        span = span.max(b.saturating_sub(a)); // (b >= a for monotonic positions)
    }
    let len = (span + pad).min(n_t).max(2); // n_t >= 2: at least one segment to interpolate in
                                            // coupler c: front of wagon c, rear of wagon c - 1
    let start: Vec<usize> = (0..n_w)
        .map(|c| if c == 0 { i0[0] } else { i0[c].min(i0[c - 1]) })
        .collect();
    let c_extra = (1..n_w)
        .map(|c| i0[c].max(i0[c - 1]) - start[c])
        .max()
        .unwrap_or(0);
    let c_len = (c_extra + len).min(n_t);

    let filter = if fs_hz <= 2.0 * set.cutoff_hz {
        if !(set.cutoff_hz.is_finite() && set.cutoff_hz > 0.0) {
            return invalid(format!("cutoff_hz must be positive, got {}", set.cutoff_hz));
        }
        None // nothing above the Nyquist frequency to remove
    } else {
        let key = (set.order, set.cutoff_hz.to_bits(), fs_hz.to_bits());
        if ws.filter.as_ref().map(|(k, _)| *k) != Some(key) {
            let f = ZeroPhaseFilter::new(butter_lowpass_sos(set.order, set.cutoff_hz, fs_hz)?);
            ws.filter = Some((key, f));
        }
        let f = &mut ws.filter.as_mut().expect("filter just set").1;
        if c_len <= f.padlen() {
            return invalid(format!(
                "signal of {c_len} samples is too short for the {}-pole low-pass filter: The \
                 length of the input vector x must be greater than padlen, which is {}.",
                set.order,
                f.padlen()
            ));
        }
        Some(f)
    };

    // checks over all wagons first, in the Python path's order (coverage, then the crossings)
    let row = |w: usize, i: usize| (i0[w] + i).min(last);
    let first_last = |w: usize| {
        (
            position_m.at(row(w, 0), w + 1),
            position_m.at(row(w, len - 1), w + 1),
        )
    };
    for w in 0..n_w {
        let (a, b) = first_last(w);
        if a > set.window_start_m + half || b < set.window_end_m - half {
            return invalid(format!(
                "vehicle record (column {w}) covers [{a:.1}, {b:.1}] m of track, shorter than the \
                 assessment window [{:.1}, {:.1}] m",
                set.window_start_m, set.window_end_m
            ));
        }
    }
    let n_q = grid_len(set.window_start_m, set.window_end_m, set.grid_step_m)?;
    for s in [c1, c0] {
        for w in 0..n_w {
            let (a, b) = first_last(w);
            if b < s || a > s {
                return invalid(format!(
                    "vehicle record (column {w}) covers [{a:.1}, {b:.1}] m and does not cross \
                     s = {s:.1} m"
                ));
            }
        }
    }

    // every coupler filtered once, all side by side in one sample-major block (row i holds
    // sample start[c] + i of every coupler c, lanes past n_w zero), each coupler's segment
    // then copied out as its wagons come (below)
    let v = filter::vector_lanes(level);
    let stride = n_w.div_ceil(v) * v;
    let pad = filter.as_ref().map_or(0, |f| f.padlen());
    let block = &mut ws.block;
    // (old contents are kept by the resize but every value is written below)
    block.resize((c_len + 2 * pad) * stride, 0.0);
    // (rows past the record's end repeat its last row; lanes past n_w are zero)
    force_n.gather(
        0,
        &start[..n_w],
        c_len,
        &mut block[pad * stride..],
        stride,
        1,
        &mut ws.offs,
    );
    for c in n_w..stride {
        let dst = &mut block[pad * stride + c..];
        dst.iter_mut()
            .step_by(stride)
            .take(c_len)
            .for_each(|x| *x = 0.0);
    }
    if let Some(f) = filter {
        filter::filter_block_at(level, f, block, stride, c_len);
    }
    // the filtered sample s of coupler c: rows[(pad + s) * stride + c]; each coupler's segment
    // is copied out just before its first wagon needs it, into the one of two buffers that
    // the coupler before it no longer uses: a working set smaller by a copy of every segment
    // (390 kB for the paper train), hot 3-4 % faster than that copy
    let rows = &block[pad * stride..];
    let copy_out = |c: usize, seg: &mut Vec<f64>| {
        seg.clear();
        seg.extend(rows[c..].iter().step_by(stride).take(c_len));
    };
    let grid_key = (
        set.window_start_m.to_bits(),
        set.grid_step_m.to_bits(),
        n_q,
        set.sliding_window_m.to_bits(),
    );
    if ws.grid.as_ref().map(|(k, _)| *k) != Some(grid_key) {
        let g = GridMean::new(
            set.window_start_m,
            set.grid_step_m,
            n_q,
            set.sliding_window_m,
        );
        ws.grid = Some((grid_key, g));
    }
    let grid = &mut ws.grid.as_mut().expect("grid just set").1;
    ws.mean_front.resize(n_q, 0.0);
    ws.mean_rear.resize(n_q, 0.0);
    let (mean_front, mean_rear) = (&mut ws.mean_front[..], &mut ws.mean_rear[..]);
    let pct = [set.percentiles[0], 50.0, set.percentiles[1]];
    let mut stats = [0.0; 3];
    let mut out = Vec::with_capacity(n_w);
    let [seg_a, seg_b] = &mut ws.segments;
    copy_out(0, seg_a);
    for w in 0..n_w {
        // rows i0 + i, clipped to the record's end: a direct run, then the last row repeated
        ws.pos.resize(len, 0.0);
        position_m.gather(w + 1, &i0[w..w + 1], len, &mut ws.pos, 1, len, &mut ws.offs);
        let pos = &ws.pos[..len];
        let direct = len.min(n_t - i0[w].min(last));
        // wagon w sees coupler w in front and coupler w + 1 behind, at its own rows (both
        // couplers' segments start at or before the wagon's first row)
        let (f_seg, r_seg) = if w % 2 == 0 {
            (&mut *seg_a, &mut *seg_b)
        } else {
            (&mut *seg_b, &mut *seg_a)
        };
        if w + 1 < n_w {
            copy_out(w + 1, r_seg);
        }
        let front = seen(f_seg, i0[w] - start[w], direct, len, &mut ws.front);
        let rear = if w + 1 < n_w {
            seen(r_seg, i0[w] - start[w + 1], direct, len, &mut ws.rear)
        } else {
            ws.rear.clear();
            ws.rear.resize(len, 0.0);
            &ws.rear[..]
        };
        smooth::means2_at(level, grid, pos, front, rear, mean_front, mean_rear);
        smooth::percentiles_at(level, mean_front, &pct, &mut stats, &mut ws.band);
        let (med_f, max_f) = (stats[1], stats[0].abs().max(stats[2].abs()));
        smooth::percentiles_at(level, mean_rear, &pct, &mut stats, &mut ws.band);
        let (med_r, max_r) = (stats[1], stats[0].abs().max(stats[2].abs()));
        let duration =
            crossing_time(time_s, pos, i0[w], c1) - crossing_time(time_s, pos, i0[w], c0);
        out.push([set.curve_length_m / duration, med_f, med_r, max_f, max_r]);
    }
    Ok(out)
}

/// The filtered coupler segment `seg` seen at a wagon's `len` rows: `seg[off + i]`, rows past
/// `direct` repeating the record's last one ([`copy_seen`]). A slice of `seg` itself where no
/// row is clipped (the usual case), else a copy in `buf`.
#[inline(always)]
fn seen<'s>(
    seg: &'s [f64],
    off: usize,
    direct: usize,
    len: usize,
    buf: &'s mut Vec<f64>,
) -> &'s [f64] {
    if direct == len && off + len <= seg.len() {
        &seg[off..off + len]
    } else {
        buf.resize(len, 0.0);
        copy_seen(seg, off, direct, buf);
        &buf[..]
    }
}

/// `dst[i] = seg[min(off + min(i, direct - 1), seg.len() - 1)]`: the filtered coupler segment
/// `seg` seen at a wagon's rows (offset `off` into the segment, rows past `direct` repeating
/// the record's last one), as contiguous copies.
#[inline(always)]
fn copy_seen(seg: &[f64], off: usize, direct: usize, dst: &mut [f64]) {
    let n_seg = seg.len();
    let run = direct.min(n_seg.saturating_sub(off)).min(dst.len());
    dst[..run].copy_from_slice(&seg[off..off + run]);
    if run < dst.len() {
        let tail = seg[(off + direct - 1).min(n_seg - 1)];
        dst[run..].fill(tail);
    }
}

/// Time at which the positions `pos` (rows `first_row + i` of `time_s`, clipped to its end)
/// reach `s_m`, linear between samples; `s_m` lies within `pos` (checked by the caller).
#[inline(always)]
fn crossing_time(time_s: &[f64], pos: &[f64], first_row: usize, s_m: f64) -> f64 {
    let k = pos
        .partition_point(|&v| v <= s_m)
        .saturating_sub(1)
        .min(pos.len() - 2);
    let d = s_m - pos[k];
    let h = pos[k + 1] - pos[k];
    let frac = if h > 0.0 { d / h } else { 0.0 };
    let last = time_s.len() - 1;
    let t0 = time_s[(first_row + k).min(last)];
    let t1 = time_s[(first_row + k + 1).min(last)];
    t0 + frac * (t1 - t0)
}

#[cfg(test)]
mod tests;
