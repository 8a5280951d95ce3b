//! Butterworth low-pass design (scipy's `butter(..., output="sos")`) and zero-phase
//! forward-backward filtering (scipy's `sosfiltfilt` with its defaults).

use super::simd::{self, SimdLevel};
use super::{invalid, PostResult};

/// Minimal complex number for the filter design (four operations do not justify a dependency).
#[derive(Clone, Copy, Debug)]
struct Cx {
    re: f64,
    im: f64,
}

impl Cx {
    fn new(re: f64, im: f64) -> Self {
        Self { re, im }
    }
    fn add(self, o: Self) -> Self {
        Self::new(self.re + o.re, self.im + o.im)
    }
    fn sub(self, o: Self) -> Self {
        Self::new(self.re - o.re, self.im - o.im)
    }
    fn mul(self, o: Self) -> Self {
        Self::new(
            self.re * o.re - self.im * o.im,
            self.re * o.im + self.im * o.re,
        )
    }
    fn div(self, o: Self) -> Self {
        let d = o.re * o.re + o.im * o.im;
        Self::new(
            (self.re * o.re + self.im * o.im) / d,
            (self.im * o.re - self.re * o.im) / d,
        )
    }
    fn scale(self, s: f64) -> Self {
        Self::new(self.re * s, self.im * s)
    }
    fn abs(self) -> f64 {
        self.re.hypot(self.im)
    }
}

/// One second-order section `[b0, b1, b2, a0, a1, a2]` (a0 = 1), scipy's `sos` row layout.
pub type Sos = [f64; 6];

/// Highest Butterworth order accepted: EN 14363 uses order 4; far above that the sections lose
/// their accuracy in double precision, and the order sizes the allocations.
pub const MAX_FILTER_ORDER: usize = 32;

/// Digital Butterworth low-pass of even `order` and cut-off `cutoff_hz` at sample rate `fs_hz`,
/// as second-order sections (the design of `scipy.signal.butter(order, cutoff_hz, fs=fs_hz,
/// output="sos")`). Requires 0 < cutoff < fs / 2.
pub fn butter_lowpass_sos(order: usize, cutoff_hz: f64, fs_hz: f64) -> PostResult<Vec<Sos>> {
    if order == 0 || !order.is_multiple_of(2) {
        return invalid(format!(
            "filter order must be even and positive, got {order}"
        ));
    }
    if order > MAX_FILTER_ORDER {
        return invalid(format!(
            "filter order must be at most {MAX_FILTER_ORDER} (MAX_FILTER_ORDER), got {order}"
        ));
    }
    if !(cutoff_hz.is_finite() && cutoff_hz > 0.0) {
        return invalid(format!("cutoff_hz must be positive, got {}", cutoff_hz));
    }
    let wn = 2.0 * cutoff_hz / fs_hz; // normalised to Nyquist
    if !(wn > 0.0 && wn < 1.0) {
        return invalid(format!(
            "cut-off {} Hz must lie strictly between 0 and half the sample rate {} Hz",
            cutoff_hz, fs_hz
        ));
    }
    // Analogue prototype poles p_m = -exp(i pi m / 2N), m = -N+1, -N+3, ..., N-1; prewarped
    // cut-off for the bilinear transform at an internal rate of 2 (so 2 fs = 4).
    let n = order as i64;
    let warped = 4.0 * (std::f64::consts::PI * wn / 2.0).tan();
    let four = Cx::new(4.0, 0.0);
    let mut poles = Vec::with_capacity(order);
    let mut prod = Cx::new(1.0, 0.0);
    for m in (-n + 1..n).step_by(2) {
        let theta = std::f64::consts::PI * m as f64 / (2 * n) as f64;
        let p = Cx::new(-theta.cos(), -theta.sin()).scale(warped);
        prod = prod.mul(four.sub(p));
        poles.push(four.add(p).div(four.sub(p)));
    }
    // gain: k = warped^N * Re(1 / prod(4 - p)); every zero lies at z = -1
    let gain = warped.powf(order as f64) * Cx::new(1.0, 0.0).div(prod).re;
    // One pole of each conjugate pair (imaginary part > 0), then sections filled from the last
    // with the pole nearest the unit circle (the least damped pair ends the cascade).
    let mut upper: Vec<Cx> = poles.into_iter().filter(|p| p.im > 0.0).collect();
    let n_sec = order / 2;
    let mut sos = vec![[0.0; 6]; n_sec];
    for si in (0..n_sec).rev() {
        let (idx, _) = upper
            .iter()
            .enumerate()
            .fold((0, f64::INFINITY), |best, (i, p)| {
                let d = (1.0 - p.abs()).abs();
                if d < best.1 {
                    (i, d)
                } else {
                    best
                }
            });
        let p = upper.remove(idx);
        sos[si] = [
            1.0,
            2.0,
            1.0,
            1.0,
            -(p.re + p.re),
            p.re * p.re + p.im * p.im,
        ];
    }
    for b in &mut sos[0][..3] {
        *b *= gain;
    }
    Ok(sos)
}

/// Most signals [`ZeroPhaseFilter::filter_lanes`] takes at once.
pub const LANES: usize = 8;

/// Lanes of one vector of the lockstep passes at `level` (2, 4 doubles: SSE2, AVX2): a block
/// of signals is padded to a multiple of it.
#[inline(always)]
pub(super) fn vector_lanes(level: SimdLevel) -> usize {
    match level {
        SimdLevel::Generic => 2,
        SimdLevel::Avx2 => 4,
    }
}

/// Zero-phase (forward-backward) filtering with a cascade of second-order sections, as
/// `scipy.signal.sosfiltfilt(sos, x)` with its defaults (odd padding of `padlen` samples,
/// steady-state initial conditions). Holds its scratch buffers; reuse it across signals.
///
/// Signals are filtered side by side in a sample-major block (row i holds sample i of every
/// signal), in lockstep: the recursion of one signal is a chain of dependent multiplies and
/// adds (latency-bound), and the independent signals of a row fill the vectors and the
/// floating-point units meanwhile. Every lane does exactly the arithmetic of a lone signal, in
/// the same order (the same numbers bit for bit).
#[derive(Clone, Debug)]
pub struct ZeroPhaseFilter {
    sos: Vec<Sos>,
    /// Steady-state section states for a unit constant input (scipy's `sosfilt_zi`).
    pub(super) zi: Vec<[f64; 2]>,
    padlen: usize,
    /// Sample-major block of [`Self::filter`] / [`Self::filter_lanes`].
    block: Vec<f64>,
}

impl ZeroPhaseFilter {
    /// A filter for `sos` (rows with a0 = 1).
    pub fn new(sos: Vec<Sos>) -> Self {
        let mut zi = Vec::with_capacity(sos.len());
        let mut scale = 1.0;
        for s in &sos {
            let (b0, b1, b2, a1, a2) = (s[0], s[1], s[2], s[4], s[5]);
            // Transposed direct form II in steady state under x = 1: y = G = sum(b)/sum(a),
            // z1 = b2 - a2 G, z0 = b1 - a1 G + z1 (the solution of scipy's lfilter_zi system).
            let sum_b = b0 + b1 + b2;
            let sum_a = 1.0 + a1 + a2;
            let z0 = ((b1 - a1 * b0) + (b2 - a2 * b0)) / sum_a;
            let z1 = (b2 - a2 * b0) - a2 * z0;
            zi.push([scale * z0, scale * z1]);
            scale *= sum_b / sum_a;
        }
        // scipy's default pad: 3 taps per coefficient order, less the trailing zero b2/a2 pairs
        let zero_b2 = sos.iter().filter(|s| s[2] == 0.0).count();
        let zero_a2 = sos.iter().filter(|s| s[5] == 0.0).count();
        let ntaps = 2 * sos.len() + 1 - zero_b2.min(zero_a2);
        Self {
            sos,
            zi,
            padlen: 3 * ntaps,
            block: Vec::new(),
        }
    }

    /// The sections.
    pub fn sos(&self) -> &[Sos] {
        &self.sos
    }

    /// Samples of odd extension added at each end; a signal needs more samples than this.
    pub fn padlen(&self) -> usize {
        self.padlen
    }

    fn check_len(&self, n: usize) -> PostResult<()> {
        if n <= self.padlen {
            return invalid(format!(
                "signal of {n} samples is too short for the {}-pole low-pass filter: The length \
                 of the input vector x must be greater than padlen, which is {}.",
                2 * self.sos.len(),
                self.padlen
            ));
        }
        Ok(())
    }

    /// Filters the signals of a sample-major `block` in place: `stride` lanes (a multiple of
    /// `V`) per row, n + 2 [`Self::padlen`] rows, the n samples in rows padlen..padlen + n (the
    /// other rows are overwritten with the odd extension). `n` > padlen (checked by the
    /// caller). Lanes past the signals must hold finite values (zeros).
    #[inline(always)]
    pub(super) fn filter_block<const V: usize>(&self, block: &mut [f64], stride: usize, n: usize) {
        filter_block::<V>(&self.sos, &self.zi, self.padlen, block, stride, n);
    }

    /// Filters `x` into `out` (same length); `x.len()` must exceed [`Self::padlen`].
    pub fn filter(&mut self, x: &[f64], out: &mut [f64]) -> PostResult<()> {
        assert_eq!(out.len(), x.len(), "output length must match the input");
        self.filter_lanes(x.len(), 1, |_, i| x[i], |_, i, v| out[i] = v)
    }

    /// Filters `lanes` (<= [`LANES`]) signals of `n` samples side by side: sample i of signal
    /// l is `x(l, i)`; each filtered sample is handed to `out(l, i, value)`. The same numbers
    /// as [`Self::filter`] on each signal alone.
    pub fn filter_lanes(
        &mut self,
        n: usize,
        lanes: usize,
        x: impl Fn(usize, usize) -> f64,
        out: impl FnMut(usize, usize, f64),
    ) -> PostResult<()> {
        assert!(lanes <= LANES, "at most {LANES} lanes");
        self.check_len(n)?;
        if lanes == 0 {
            return Ok(());
        }
        lanes_at(simd::simd_level(), self, n, lanes, x, out);
        Ok(())
    }
}

simd::multiversion! {
    /// [`ZeroPhaseFilter::filter_block`] at `level`'s vector width.
    pub(super) fn filter_block_at(
        f: &ZeroPhaseFilter,
        block: &mut [f64],
        stride: usize,
        n: usize,
    ) -> () = filter_block_body;
}

#[inline(always)]
fn filter_block_body(
    level: SimdLevel,
    f: &ZeroPhaseFilter,
    block: &mut [f64],
    stride: usize,
    n: usize,
) {
    match vector_lanes(level) {
        4 => f.filter_block::<4>(block, stride, n),
        _ => f.filter_block::<2>(block, stride, n),
    }
}

simd::multiversion! {
    fn lanes_at<X: Fn(usize, usize) -> f64, O: FnMut(usize, usize, f64)>(
        f: &mut ZeroPhaseFilter,
        n: usize,
        lanes: usize,
        x: X,
        out: O,
    ) -> () = lanes_body;
}

/// [`ZeroPhaseFilter::filter_lanes`] at `level` (after the checks).
#[inline(always)]
fn lanes_body(
    level: SimdLevel,
    f: &mut ZeroPhaseFilter,
    n: usize,
    lanes: usize,
    x: impl Fn(usize, usize) -> f64,
    out: impl FnMut(usize, usize, f64),
) {
    match vector_lanes(level) {
        4 => f.lanes_v::<4>(n, lanes, x, out),
        _ => f.lanes_v::<2>(n, lanes, x, out),
    }
}

impl ZeroPhaseFilter {
    /// [`Self::filter_lanes`] in a block of `V`-lane vectors.
    #[inline(always)]
    fn lanes_v<const V: usize>(
        &mut self,
        n: usize,
        lanes: usize,
        x: impl Fn(usize, usize) -> f64,
        mut out: impl FnMut(usize, usize, f64),
    ) {
        let stride = lanes.div_ceil(V) * V;
        let pad = self.padlen;
        let mut block = std::mem::take(&mut self.block);
        block.clear();
        block.resize((n + 2 * pad) * stride, 0.0);
        for (i, row) in block[pad * stride..]
            .chunks_exact_mut(stride)
            .take(n)
            .enumerate()
        {
            for (l, v) in row[..lanes].iter_mut().enumerate() {
                *v = x(l, i);
            }
        }
        self.filter_block::<V>(&mut block, stride, n);
        for (i, row) in block[pad * stride..]
            .chunks_exact(stride)
            .take(n)
            .enumerate()
        {
            for (l, &v) in row[..lanes].iter().enumerate() {
                out(l, i, v);
            }
        }
        self.block = block;
    }
}

/// [`ZeroPhaseFilter::filter_block`] on the filter's parts.
#[inline(always)]
fn filter_block<const V: usize>(
    sos: &[Sos],
    zi: &[[f64; 2]],
    pad: usize,
    block: &mut [f64],
    stride: usize,
    n: usize,
) {
    filter_tiles::<V>(sos, zi, pad, block, stride, n);
}

/// Zero-phase filtering of the signals in the sample-major `block` (n + 2 pad rows of
/// `stride` lanes): odd extension, then the cascade forward and backward over the whole
/// block, each section started from its steady state for the pass's first input row.
///
/// A section's output depends only on its input sequence, so the cascade may run one section
/// at a time (the same arithmetic as sample by sample through all sections); it does so on
/// tiles of `TILE` rows, all sections on a tile before the next, so that a tile stays in L1
/// (the block does not), and `GROUP` vectors of lanes at a time (their states in registers:
/// enough independent recursions to hide each one's latency).
#[inline(always)]
fn filter_tiles<const V: usize>(
    sos: &[Sos],
    zi: &[[f64; 2]],
    pad: usize,
    block: &mut [f64],
    stride: usize,
    n: usize,
) {
    assert!(stride.is_multiple_of(V) && n > pad && block.len() == (n + 2 * pad) * stride);
    let rows = n + 2 * pad;
    // odd extension, scipy's `odd_ext`: 2 x[0] - x[pad - i] before, 2 x[n-1] - x[n-2-i] after
    // (the mirrored rows all lie inside the signal: n > pad)
    for i in 0..pad {
        for l in 0..stride {
            block[i * stride + l] =
                2.0 * block[pad * stride + l] - block[(2 * pad - i) * stride + l];
            block[(pad + n + i) * stride + l] =
                2.0 * block[(pad + n - 1) * stride + l] - block[(pad + n - 2 - i) * stride + l];
        }
    }
    let n_vec = stride / V;
    // per section, per vector of lanes: (z0, z1), carried from tile to tile
    let mut state: Vec<[[f64; V]; 2]> = vec![[[0.0; V]; 2]; sos.len() * n_vec];
    for forward in [true, false] {
        let r0 = if forward { 0 } else { rows - 1 };
        let first = &block[r0 * stride..(r0 + 1) * stride];
        for (s, z) in zi.iter().zip(state.chunks_exact_mut(n_vec)) {
            for (v, st) in z.iter_mut().enumerate() {
                *st = [
                    std::array::from_fn(|l| s[0] * first[v * V + l]),
                    std::array::from_fn(|l| s[1] * first[v * V + l]),
                ];
            }
        }
        let mut t = 0;
        while t < rows {
            let tile = TILE.min(rows - t);
            // rows of this tile: t..t + tile forward, from the end backward
            let lo = if forward { t } else { rows - t - tile };
            let rows_tile = &mut block[lo * stride..(lo + tile) * stride];
            for (sec, st) in sos.iter().zip(state.chunks_exact_mut(n_vec)) {
                let mut v = 0;
                while v < n_vec {
                    let c = (n_vec - v).min(GROUP);
                    let st = &mut st[v..v + c];
                    let col = v * V;
                    match c {
                        1 => pass::<V, 1>(sec, st, rows_tile, stride, col, forward),
                        2 => pass::<V, 2>(sec, st, rows_tile, stride, col, forward),
                        3 => pass::<V, 3>(sec, st, rows_tile, stride, col, forward),
                        4 => pass::<V, 4>(sec, st, rows_tile, stride, col, forward),
                        _ => pass::<V, GROUP>(sec, st, rows_tile, stride, col, forward),
                    }
                    v += c;
                }
            }
            t += tile;
        }
    }
}

/// Rows of a tile of [`filter_tiles`]: 128 rows of 20 lanes are 20 kB.
const TILE: usize = 128;

/// Vectors of lanes run through one section together (their states in registers).
const GROUP: usize = 5;

/// One section over `C` vectors of `V` lanes (columns col..col + C V) of the sample-major
/// rows `rows` (`stride` values each), in place, in the given direction, from and back into
/// the states `st` (z0, z1 per vector). Each lane does the arithmetic of a lone signal; the
/// lanes of a vector share the instructions.
#[inline(always)]
fn pass<const V: usize, const C: usize>(
    s: &Sos,
    st: &mut [[[f64; V]; 2]],
    rows: &mut [f64],
    stride: usize,
    col: usize,
    forward: bool,
) {
    let mut z: [[[f64; V]; 2]; C] = std::array::from_fn(|c| st[c]);
    // the coefficients as locals: the compiler cannot tell that the stores to the block leave
    // them unchanged, and would reload them every row
    let [b0, b1, b2, _, a1, a2] = *s;
    // explicit loops, no closure (a closure would be a function of its own, compiled without
    // the caller's instruction set); C fixed so that all of it unrolls
    let n = rows.len() / stride;
    for t in 0..n {
        let r = if forward { t } else { n - 1 - t };
        let row = &mut rows[r * stride + col..][..C * V];
        for (c, [z0, z1]) in z.iter_mut().enumerate() {
            let x: &mut [f64; V] = (&mut row[c * V..(c + 1) * V]).try_into().expect("V lanes");
            let v = *x;
            let mut y = [0.0; V];
            for l in 0..V {
                y[l] = b0 * v[l] + z0[l];
                z0[l] = b1 * v[l] - a1 * y[l] + z1[l];
                z1[l] = b2 * v[l] - a2 * y[l];
            }
            *x = y;
        }
    }
    st[..C].copy_from_slice(&z);
}
