"""EN 14363 post-processing of wheel-rail forces and coupler forces, and the limit values.

Every safety output and every coupler-force input of the paper (section 3) goes through the same
chain: a low-pass filter with a 20 Hz cut-off in time, then a sliding mean over 2 m of track, then
a statistic: the percentile-max (the larger magnitude of the 0.15 % and 99.85 % percentiles) or
the median.

The module constants below are the standard's settings and the defaults;
:func:`safety_outputs` takes each of them as an argument, and
:func:`railtwin.chain.safety_outputs` passes those of the dataset's or model's
:class:`~railtwin.chain.FeatureSpec`, so outputs are processed as the stored spec says.

Sources for the processing. Checked: the paper (section 3: 20 Hz low-pass, 2 m sliding mean,
max |P0.15|, |P99.85|; median = P50) and the table of assessment quantities of UIC 518 /
EN 14363 reproduced in the GENSYS acceptance-test course notes
(gensys.se/course/UIC518_tests.html): (ΣY)_2m and (Y/Q)_2m are low-pass filtered with a
cut-off of (at least) 20 Hz, smoothed by a sliding mean over 2 m with a sampling interval of
0.5 m and evaluated at F1 = 0.15 % / F2 = 99.85 %. Not checked (our reading of EN 14363:2016,
whose text the search tool could not reach; verify against your copy): that the standard's
signal-processing clause (7.5, with its annex on data processing) names the low-pass as a
4-pole Butterworth.

Design choices (why):

- **Filter**: 4th-order Butterworth, 20 Hz, as second-order sections (numerically safe at high
  sample rates), applied forward and backward (:func:`scipy.signal.sosfiltfilt`) so that it has
  zero phase and peaks do not move along the track. Forward-backward squares the magnitude: the
  combined response is 0.5 (-6 dB) at 20 Hz and falls at 8 poles. At 2 Hz it is 1 - 1e-8.
  If the sample rate is at most 40 Hz the record holds nothing above its Nyquist frequency
  (<= 20 Hz), so there is nothing to remove and the filter is skipped.
- **Sliding mean over distance, exact**: the mean over [s - 1 m, s + 1 m] of the signal,
  linearly interpolated between samples along the position, computed from its running integral
  (piecewise-quadratic, exact for the interpolant). It is exact at any (non-uniform) speed, needs
  no resampling step in the input and has the closed-form response sin(πw/λ)/(πw/λ) of a 2 m box.
  Resampling first and box-averaging on a grid would add an interpolation error and a
  grid-dependent response. The mean is evaluated where the caller asks (``at``): the samples
  themselves by default, or a uniform 0.5 m grid over the assessment window in
  :func:`safety_outputs` and :mod:`railtwin.features` (the standard's 0.5 m evaluation step), so
  that the percentiles are taken over distance, as the standard does, and all vehicles of a
  train share one grid (vectorised statistics).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd
from scipy import signal as _sig

from railtwin.columns import OUTPUT_COLUMNS, WHEELS
from railtwin.errors import InvalidInputError
from railtwin.window import Window, assessment_window

#: Low-pass cut-off, Hz (EN 14363 assessment quantities Y/Q, ΣY; paper section 3).
CUTOFF_HZ = 20.0
#: Butterworth order of the low-pass (EN 14363:2016 signal processing; see module docstring).
FILTER_ORDER = 4
#: Length of the sliding mean, m (EN 14363 (Y/Q)_2m, (ΣY)_2m; paper section 3).
SLIDING_WINDOW_M = 2.0
#: Step of the distance grid on which the sliding mean is evaluated for statistics, m
#: (EN 14363 / UIC 518: sliding mean 2 m, evaluated every 0.5 m).
GRID_STEP_M = 0.5
#: Percentiles of the percentile-max, % (EN 14363 F1 = 0.15 %, F2 = 99.85 %; paper section 3).
PERCENTILES = (0.15, 99.85)
#: Relative tolerance on the spacing of time samples before the record counts as non-uniform.
_UNIFORM_DT_RTOL = 1e-3


# --------------------------------------------------------------------------- validation helpers
def _as_2d(x: np.ndarray) -> tuple[np.ndarray, bool]:
    if x.ndim == 1:
        return x[:, None], True
    if x.ndim == 2:
        return x, False
    raise InvalidInputError(f"expected a 1-D (n,) or 2-D (n, k) array, got shape {x.shape}")


def _finite(name: str, x: np.ndarray) -> None:
    # a sum is finite iff all terms are (unless it overflows, ~1e308): one cheap reduction first
    if np.isfinite(np.sum(x)):
        return
    bad = int(np.count_nonzero(~np.isfinite(x)))
    if bad:
        raise InvalidInputError(f"{name} contains {bad} NaN or infinite value(s)")


def _check_position(position: np.ndarray, window_m: float) -> None:
    """position (n, k): finite, non-decreasing along axis 0, covering at least one window."""
    _finite("position", position)
    if position.shape[0] < 2:
        raise InvalidInputError("need at least 2 samples")
    ds = np.diff(position, axis=0)
    if np.any(ds < 0.0):
        i, j = np.argwhere(ds < 0.0)[0]
        raise InvalidInputError(
            f"position is not monotonic (non-decreasing): it goes back at sample {i + 1}"
            + (f" of column {j}" if position.shape[1] > 1 else "")
        )
    travel = position[-1] - position[0]
    if np.any(travel < window_m):
        raise InvalidInputError(
            f"signal covers {float(travel.min()):.3g} m of track, shorter than the "
            f"{window_m:g} m sliding-mean window"
        )


def _sample_rate(time: np.ndarray | None, sample_rate_hz: float | None, n: int) -> float:
    if time is None:
        if sample_rate_hz is None:
            raise InvalidInputError("give the time samples (time=...) or sample_rate_hz=...")
        fs = float(sample_rate_hz)
        if not np.isfinite(fs) or fs <= 0.0:
            raise InvalidInputError(f"sample_rate_hz must be positive and finite, got {fs}")
        return fs
    time = np.asarray(time, dtype=float)
    if time.shape != (n,):
        raise InvalidInputError(f"time must have shape ({n},), got {time.shape}")
    _finite("time", time)
    dt = np.diff(time)
    if np.any(dt <= 0.0):
        raise InvalidInputError("time must be strictly increasing")
    dt0 = float(np.median(dt))
    if np.max(np.abs(dt - dt0)) > _UNIFORM_DT_RTOL * dt0:
        raise InvalidInputError(
            "time samples are not uniformly spaced; the low-pass filter needs a constant "
            "sample rate (resample the record first)"
        )
    return 1.0 / dt0


def _is_real(v: object) -> bool:
    return isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, bool)


def _check_cutoff(cutoff_hz: float) -> float:
    if not (_is_real(cutoff_hz) and np.isfinite(cutoff_hz) and cutoff_hz > 0.0):
        raise InvalidInputError(
            f"cutoff_hz must be a positive finite number (Hz), got {cutoff_hz!r}"
        )
    return float(cutoff_hz)


def _check_order(order: int) -> int:
    # even: the compiled feature kernel (ltd_core::post) builds its filter of pole pairs and
    # refuses odd orders, and the FeatureSpec checks the same, so features and outputs accept
    # the same settings
    ok = isinstance(order, (int, np.integer)) and not isinstance(order, bool)
    if not (ok and order >= 2 and order % 2 == 0):
        raise InvalidInputError(f"filter order must be an even integer >= 2, got {order!r}")
    return int(order)


def _check_window_m(window_m: float) -> float:
    if not (_is_real(window_m) and np.isfinite(window_m) and window_m > 0.0):
        raise InvalidInputError(
            f"sliding window must be a positive finite length (m), got {window_m!r}"
        )
    return float(window_m)


def _check_percentiles(percentiles: tuple[float, float]) -> tuple[float, float]:
    p = tuple(percentiles) if isinstance(percentiles, (tuple, list, np.ndarray)) else None
    if (
        p is None
        or len(p) != 2
        or not all(_is_real(v) and np.isfinite(v) for v in p)
        or not 0.0 <= p[0] < p[1] <= 100.0
    ):
        raise InvalidInputError(
            f"percentiles must be (low, high) in % with 0 <= low < high <= 100, got {percentiles!r}"
        )
    return float(p[0]), float(p[1])


# --------------------------------------------------------------------------- processing
def lowpass(
    signal: np.ndarray,
    sample_rate_hz: float,
    cutoff_hz: float = CUTOFF_HZ,
    order: int = FILTER_ORDER,
) -> np.ndarray:
    """Zero-phase Butterworth low-pass of ``signal`` along axis 0 (all columns at once).

    ``cutoff_hz`` (Hz, > 0) and ``order`` (even, >= 2; forward-backward doubles it). If the
    cut-off is at or above half the sample rate (``sample_rate_hz <= 2 cutoff_hz``) the record
    holds nothing above its Nyquist frequency that the filter would remove, so the signal is
    returned unchanged (a copy), as in the compiled feature kernel (``ltd_core::post``).
    """
    x = np.asarray(signal, dtype=float)
    cutoff_hz = _check_cutoff(cutoff_hz)
    order = _check_order(order)
    if sample_rate_hz <= 2.0 * cutoff_hz:
        return x.copy()  # nothing above the Nyquist frequency to remove
    sos = _butter_sos(order, cutoff_hz, sample_rate_hz)
    try:
        return _sig.sosfiltfilt(sos, x, axis=0)
    except ValueError as err:  # too short for the filter's edge padding
        raise InvalidInputError(
            f"signal of {x.shape[0]} samples is too short for the {order}-pole low-pass "
            f"filter: {err}"
        ) from None


_SOS_CACHE: dict[tuple[int, float, float], np.ndarray] = {}


def _butter_sos(order: int, cutoff_hz: float, fs: float) -> np.ndarray:
    key = (order, cutoff_hz, fs)
    sos = _SOS_CACHE.get(key)
    if sos is None:
        sos = _sig.butter(order, cutoff_hz, btype="low", fs=fs, output="sos")
        if len(_SOS_CACHE) > 64:
            _SOS_CACHE.clear()
        _SOS_CACHE[key] = sos
    return sos


def _interp_columns(xq: np.ndarray, xp: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Segment index k (n_q, k) into each column of sorted ``xp`` (n, k) and offset xq - xp[k].

    One :func:`numpy.searchsorted` for all columns: each column is shifted by a multiple of a
    span larger than any column's range, which makes the flattened array globally sorted.
    """
    n, m = xp.shape
    # queries lie inside their column's range (callers clip them), so this span separates columns
    span = float(np.max(xp) - np.min(xp)) + 1.0
    shift = span * np.arange(m)
    flat = (xp + shift).T.ravel()
    idx = np.searchsorted(flat, (xq + shift).T.ravel(), side="right").reshape(m, -1).T
    idx -= (n * np.arange(m))[None, :] + 1
    np.clip(idx, 0, n - 2, out=idx)
    cols = np.broadcast_to(np.arange(m), idx.shape)
    return idx, xq - xp[idx, cols]


def sliding_mean(
    signal: np.ndarray,
    position: np.ndarray,
    window_m: float = SLIDING_WINDOW_M,
    at: np.ndarray | None = None,
) -> np.ndarray:
    """Exact mean over ``window_m`` of track of ``signal`` (linear between samples).

    ``signal`` (n,) or (n, k); ``position`` (n,) shared or (n, k) one per column, m,
    non-decreasing. ``at``: positions where the mean is wanted, m, (n_q,) shared by all columns
    or (n_q, k); default the input positions. Near the ends of the record the window is cut to
    the covered part (mean over what exists). Returns the shape of ``signal`` with n_q rows.
    """
    x, squeeze = _as_2d(np.asarray(signal, dtype=float))
    p = np.asarray(position, dtype=float)
    if p.ndim == 1 and p.shape[0] == x.shape[0]:
        p = np.broadcast_to(p[:, None], x.shape)
    if p.shape != x.shape:
        raise InvalidInputError(
            f"position must have shape ({x.shape[0]},) or {x.shape} like the signal, got {p.shape}"
        )
    if not (np.isfinite(window_m) and window_m > 0.0):
        raise InvalidInputError(f"window_m must be positive, got {window_m}")
    _finite("signal", x)
    _check_position(p, window_m)
    if at is None:
        q = p
    else:
        q = np.asarray(at, dtype=float)
        _finite("at", q)
        if q.ndim == 1:
            q = np.broadcast_to(q[:, None], (q.shape[0], x.shape[1]))
        if q.ndim != 2 or q.shape[1] != x.shape[1]:
            raise InvalidInputError(f"at must be (n_q,) or (n_q, {x.shape[1]}), got {q.shape}")
        lo_ok = q >= p[0] - 1e-9
        hi_ok = q <= p[-1] + 1e-9
        if not (np.all(lo_ok) and np.all(hi_ok)):
            raise InvalidInputError(
                f"evaluation positions [{q.min():.6g}, {q.max():.6g}] m leave the signal's "
                f"range [{p[0].max():.6g}, {p[-1].min():.6g}] m"
            )
    (mean,) = _box_means([x], p, q, window_m)
    return mean[:, 0] if squeeze else mean


def _integrals_at(xs: list[np.ndarray], p: np.ndarray, pts: np.ndarray) -> list[np.ndarray]:
    """∫ x dp from the first sample to ``pts`` (n_pts, k), exact for x linear between samples,
    for several signals (n, k) sharing positions ``p`` (n, k): the segment search is done once.
    ``pts`` must lie inside each column's range."""
    m = p.shape[1]
    k, d = _interp_columns(pts, p)
    flat = k * m + np.arange(m)  # row-major flat index of (k, column)
    dp = np.diff(p, axis=0)
    h = dp.ravel()[flat]
    out = []
    for x in xs:
        x = np.ascontiguousarray(x)
        integral = np.empty_like(x)
        integral[0] = 0.0
        np.cumsum(0.5 * (x[1:] + x[:-1]) * dp, axis=0, out=integral[1:])
        x0 = x.ravel()[flat]
        dx = x.ravel()[flat + m] - x0
        slope = np.divide(dx, h, out=np.zeros_like(dx), where=h > 0.0)
        out.append(integral.ravel()[flat] + d * (x0 + 0.5 * slope * d))
    return out


def _box_means(
    xs: list[np.ndarray], p: np.ndarray, q: np.ndarray, window_m: float
) -> list[np.ndarray]:
    """Unchecked core of :func:`sliding_mean` for several signals (n, k) sharing positions
    ``p`` (n, k) and evaluation points ``q`` (n_q, k)."""
    half = 0.5 * window_m
    lo = np.maximum(q - half, p[0])
    hi = np.minimum(q + half, p[-1])
    nq = q.shape[0]
    width = hi - lo
    return [(f[nq:] - f[:nq]) / width for f in _integrals_at(xs, p, np.concatenate([lo, hi]))]


def _box_means_on_grid(
    xs: list[np.ndarray], p: np.ndarray, grid: np.ndarray, window_m: float = SLIDING_WINDOW_M
) -> list[np.ndarray]:
    """:func:`_box_means` on a uniform ``grid`` (n_q,) whose step divides half the window: the
    window ends of point i are then grid points i - m and i + m (extended by m on each side),
    so the running integral is evaluated n_q + 2m times instead of 2 n_q. Ends are clipped to
    each column's record as in :func:`sliding_mean`."""
    step = grid[1] - grid[0] if grid.size > 1 else window_m
    m = round(0.5 * window_m / step)
    if grid.size < 2 or m < 1 or abs(m * step - 0.5 * window_m) > 1e-9 * window_m:
        q = np.clip(grid[:, None], p[0][None, :], p[-1][None, :])
        return _box_means(xs, p, q, window_m)
    ext = grid[0] + step * np.arange(-m, grid.size + m)
    pts = np.clip(ext[:, None], p[0][None, :], p[-1][None, :])
    width = pts[2 * m :] - pts[: -2 * m]
    return [(f[2 * m :] - f[: -2 * m]) / width for f in _integrals_at(xs, p, pts)]


def process(
    signal: np.ndarray,
    position: np.ndarray,
    time: np.ndarray | None = None,
    *,
    sample_rate_hz: float | None = None,
    cutoff_hz: float = CUTOFF_HZ,
    window_m: float = SLIDING_WINDOW_M,
    at: np.ndarray | None = None,
    order: int = FILTER_ORDER,
) -> np.ndarray:
    """EN 14363 processing: 20 Hz zero-phase low-pass in time, then 2 m sliding mean in distance.

    ``signal`` (n,) or (n, k) sampled uniformly in ``time`` (n,) s (or at ``sample_rate_hz``);
    ``position`` (n,) or (n, k) of the vehicle centre along the track, m, non-decreasing.
    ``at``: where to evaluate the sliding mean (see :func:`sliding_mean`); ``cutoff_hz`` and
    ``order`` the low-pass's (see :func:`lowpass`), ``window_m`` the sliding mean's. Raises
    :class:`~railtwin.errors.InvalidInputError` for NaNs, a non-monotonic position, a record
    shorter than the window or non-uniform time samples.
    """
    x = np.asarray(signal, dtype=float)
    if x.ndim not in (1, 2) or x.shape[0] < 2:
        raise InvalidInputError(f"signal must be (n,) or (n, k) with n >= 2, got {x.shape}")
    _finite("signal", x)
    fs = _sample_rate(time, sample_rate_hz, x.shape[0])
    return sliding_mean(lowpass(x, fs, cutoff_hz, order), position, window_m, at)


def _stat_input(x: np.ndarray) -> np.ndarray:
    x = np.asarray(x, dtype=float)
    if x.size == 0:
        raise InvalidInputError("cannot take a percentile of an empty signal")
    _finite("processed signal", x)
    return x


def percentile_max(
    x: np.ndarray, axis: int | None = None, percentiles: tuple[float, float] = PERCENTILES
) -> np.ndarray | float:
    """max(|P_low|, |P_high|) of a processed signal; by default max(|P0.15|, |P99.85|) (paper
    section 3, EN 14363 F1/F2).

    ``percentiles`` (low, high) in %, 0 <= low < high <= 100. Percentiles by linear
    interpolation between order statistics (numpy's default).
    """
    pct = _check_percentiles(percentiles)
    lo, hi = np.percentile(_stat_input(x), pct, axis=axis)
    out = np.maximum(np.abs(lo), np.abs(hi))
    return float(out) if np.ndim(out) == 0 else out


def median(x: np.ndarray, axis: int | None = None) -> np.ndarray | float:
    """50th percentile of a processed signal (paper section 3)."""
    out = np.percentile(_stat_input(x), 50.0, axis=axis)
    return float(out) if np.ndim(out) == 0 else out


def assessment_grid(window: Window, step_m: float = GRID_STEP_M) -> np.ndarray:
    """Uniform positions over ``window`` (both ends included), every ``step_m`` m."""
    if not (np.isfinite(step_m) and step_m > 0.0):
        raise InvalidInputError(f"step_m must be positive, got {step_m}")
    length = window.end_m - window.start_m
    if not (np.isfinite(length) and length > 0.0):
        raise InvalidInputError(f"empty assessment window [{window.start_m}, {window.end_m}] m")
    n = int(np.floor(length / step_m + 1e-9)) + 1
    return window.start_m + step_m * np.arange(n)


def check_coverage(
    position: np.ndarray,
    window: Window,
    what: str = "signal",
    window_m: float = SLIDING_WINDOW_M,
) -> None:
    """Raise unless every column of ``position`` (n, k) covers ``window``.

    Half the sliding-mean window ``window_m`` (m) of slack is allowed at each end (the mean is
    then taken over the part that exists).
    """
    p = np.asarray(position, dtype=float)
    p = p[:, None] if p.ndim == 1 else p
    half = 0.5 * _check_window_m(window_m)
    short = (p[0] > window.start_m + half) | (p[-1] < window.end_m - half)
    if np.any(short):
        j = int(np.argmax(short))
        raise InvalidInputError(
            f"{what} (column {j}) covers [{p[0, j]:.6g}, {p[-1, j]:.6g}] m of track, shorter "
            f"than the assessment window [{window.start_m:.6g}, {window.end_m:.6g}] m"
        )


# --------------------------------------------------------------------------- safety outputs
def safety_outputs(
    wagon_result,
    window: Window | None = None,
    *,
    track=None,
    step_m: float = GRID_STEP_M,
    cutoff_hz: float = CUTOFF_HZ,
    filter_order: int = FILTER_ORDER,
    sliding_window_m: float = SLIDING_WINDOW_M,
    percentiles: tuple[float, float] = PERCENTILES,
) -> dict[str, float]:
    """The paper's 20 safety outputs of a wagon run, keyed by :data:`railtwin.columns.OUTPUT_COLUMNS`.

    From ``wagon_result`` (``time`` (n,) s, ``s`` (n,) m, ``Q``/``Y`` (n, 8) N in the order of
    :data:`~railtwin.columns.WHEELS`, ``sum_Y`` (n, 4) N, ``static_Q`` (8,) N):

    - ``YQ_<wheel>``: Y and Q low-passed, their ratio, 2 m sliding mean, percentile-max;
    - ``dQQ_<wheel>``: ΔQ/Q0 = (Q0 - Q)/Q0 with Q0 the static wheel load, processed likewise;
    - ``sumY_<ws>_N``: ΣY of each wheelset, processed likewise, N.

    All are magnitudes (percentile-max). The statistics are taken on a uniform ``step_m`` grid
    over ``window``; if no window is given, the assessment window of ``track``
    (:func:`railtwin.window.assessment_window`), else the whole record.

    The processing settings default to the EN 14363 ones of this module: ``cutoff_hz`` (Hz)
    and ``filter_order`` of the zero-phase Butterworth low-pass (:func:`lowpass`; a cut-off at
    or above half the record's sample rate leaves the signals unfiltered, there being nothing
    above the Nyquist frequency to remove), ``sliding_window_m`` (m) of the sliding mean and
    ``percentiles`` (low, high, %) of the percentile-max. :func:`railtwin.chain.safety_outputs`
    passes those of a :class:`~railtwin.chain.FeatureSpec`. Bad settings raise
    :class:`~railtwin.errors.InvalidInputError`.
    """
    # settings first: a bad one is named before any work on the record
    cutoff_hz = _check_cutoff(cutoff_hz)
    filter_order = _check_order(filter_order)
    sliding_window_m = _check_window_m(sliding_window_m)
    percentiles = _check_percentiles(percentiles)
    time = np.asarray(wagon_result.time, dtype=float)
    s = np.asarray(wagon_result.s, dtype=float)
    q = np.asarray(wagon_result.Q, dtype=float)
    y = np.asarray(wagon_result.Y, dtype=float)
    sum_y = np.asarray(wagon_result.sum_Y, dtype=float)
    q0 = np.asarray(wagon_result.static_Q, dtype=float)
    n = time.shape[0]
    for name, arr, shape in (
        ("s", s, (n,)),
        ("Q", q, (n, 8)),
        ("Y", y, (n, 8)),
        ("sum_Y", sum_y, (n, 4)),
        ("static_Q", q0, (8,)),
    ):
        if arr.shape != shape:
            raise InvalidInputError(f"wagon result {name} must have shape {shape}, got {arr.shape}")
        _finite(f"wagon result {name}", arr)
    if np.any(q0 <= 0.0):
        raise InvalidInputError(f"static wheel loads must be positive, got {q0}")
    _check_position(s[:, None], sliding_window_m)
    fs = _sample_rate(time, None, n)
    if window is None:
        window = (
            assessment_window(track) if track is not None else Window(float(s[0]), float(s[-1]))
        )
    check_coverage(s, window, "wagon record", sliding_window_m)
    grid = assessment_grid(window, step_m)

    filtered = lowpass(np.concatenate([y, q, sum_y], axis=1), fs, cutoff_hz, filter_order)
    y_f, q_f, sum_y_f = filtered[:, :8], filtered[:, 8:16], filtered[:, 16:]
    half = 0.5 * sliding_window_m
    inside = Window(window.start_m - half, window.end_m + half).contains(s)
    lifted = np.any((q_f <= 0.0) & inside[:, None], axis=0)
    if np.any(lifted):
        wheels = [WHEELS[i] for i in np.flatnonzero(lifted)]
        raise InvalidInputError(
            f"vertical wheel force Q <= 0 (wheel lift) on wheel(s) {wheels} inside the "
            "assessment window: Y/Q is undefined"
        )
    with np.errstate(divide="ignore", invalid="ignore"):
        yq = np.where(q_f > 0.0, y_f / q_f, 0.0)  # Q <= 0 only outside the window
    dqq = (q0[None, :] - q_f) / q0[None, :]
    quantities = np.concatenate([yq, dqq, sum_y_f], axis=1)
    (smoothed,) = _box_means_on_grid(
        [quantities], np.broadcast_to(s[:, None], quantities.shape), grid, sliding_window_m
    )
    # axis=0: one value per column
    values = np.atleast_1d(percentile_max(smoothed, axis=0, percentiles=percentiles))
    return {name: float(v) for name, v in zip(OUTPUT_COLUMNS, values, strict=True)}


# --------------------------------------------------------------------------- limit values
@dataclass(frozen=True)
class Limit:
    """A limit value with its source."""

    value: float
    unit: str
    clause: str


# Limit values. The numbers (Y/Q 0.8, ΣY = α (10 + 2 Q0/3) kN with α = 0.85 for freight wagons,
# ΔQ/Q0 0.6 on twisted track) are the long-standing UIC 518 / EN 14363 values found throughout
# the vehicle-dynamics literature; the search tool reached no text of the standard itself, so
# the clause numbers below are our reading of EN 14363:2016 and the small-radius value 1.2 is
# the least certain: check both against your copy before relying on `assess`.

#: Radius below which EN 14363 applies its small-radius Y/Q rule, m.
SMALL_RADIUS_M = 250.0
#: (Y/Q)_lim for curves of R >= 250 m.
YQ_LIMIT = Limit(
    0.8,
    "-",
    "EN 14363:2016 7.6 limit values for running safety, (Y/Q)_lim = 0.8 for R >= 250 m "
    "(same value as UIC 518 and EN 14363:2005 5.3.2.2)",
)
#: (Y/Q)_lim in small-radius curves (R < 250 m).
YQ_LIMIT_SMALL_RADIUS = Limit(
    1.2,
    "-",
    "EN 14363:2016 small-radius curves (R < 250 m): (Y/Q)_lim = 1.2, the value of the "
    "derailment test on twisted track in a 150 m curve (EN 14363:2016 6.1); value recalled, "
    "not checked against the text: verify",
)
#: (ΔQ/Q0)_lim. EN 14363 sets no ΔQ/Q limit for running tests; the wheel-unloading limit of the
#: twisted-track test is the only one it gives, so it is used here by analogy.
DQQ_LIMIT = Limit(
    0.6,
    "-",
    "EN 14363:2016 6.1 (safety against derailment on twisted track, wheel unloading "
    "ΔQ/Q0 <= 0.6), applied by analogy",
)
#: α of the ΣY (track-shift, Prud'homme) limit by vehicle type.
SUM_Y_ALPHA: dict[str, float] = {"freight": 0.85, "locomotive": 1.0, "passenger": 1.0}
SUM_Y_CLAUSE = (
    "EN 14363:2016 7.6 limit values for running safety, (ΣY_2m)_lim = α (10 + 2 Q0/3) kN "
    "(Q0 static axle load in kN; α = 1 for locomotives, power heads and passenger vehicles, "
    "0.85 for freight wagons)"
)


def yq_limit(radius_m: float | None = None) -> Limit:
    """(Y/Q)_lim for a curve of ``radius_m`` (None: the stricter R >= 250 m value)."""
    if radius_m is None:
        return YQ_LIMIT
    r = float(radius_m)
    if not (np.isfinite(r) or r == np.inf) or r <= 0.0:
        raise InvalidInputError(f"radius_m must be positive, got {radius_m}")
    return YQ_LIMIT if r >= SMALL_RADIUS_M else YQ_LIMIT_SMALL_RADIUS


def sum_y_limit(axle_load_n: float, vehicle_type: str = "freight") -> Limit:
    """(ΣY)_lim = α (10 kN + 2 Q0 / 3) in N, for the static axle load ``axle_load_n`` (N)."""
    q0 = float(axle_load_n)
    if not np.isfinite(q0) or q0 <= 0.0:
        raise InvalidInputError(f"axle_load_n must be positive and finite, got {axle_load_n}")
    try:
        alpha = SUM_Y_ALPHA[vehicle_type]
    except KeyError:
        raise InvalidInputError(
            f"vehicle_type must be one of {sorted(SUM_Y_ALPHA)}, got {vehicle_type!r}"
        ) from None
    return Limit(alpha * (10e3 + 2.0 * q0 / 3.0), "N", SUM_Y_CLAUSE)


def limits(
    axle_load_n: float, radius_m: float | None = None, vehicle_type: str = "freight"
) -> dict[str, Limit]:
    """The limit of each of the 20 outputs, keyed by OUTPUT_COLUMNS."""
    yq, sy = yq_limit(radius_m), sum_y_limit(axle_load_n, vehicle_type)
    out: dict[str, Limit] = {}
    for name in OUTPUT_COLUMNS:
        out[name] = yq if name.startswith("YQ_") else DQQ_LIMIT if name.startswith("dQQ_") else sy
    return out


def assess(
    outputs,
    *,
    axle_load_n: float,
    radius_m: float | None = None,
    vehicle_type: str = "freight",
) -> pd.DataFrame:
    """Compare outputs with their EN 14363 limits.

    Returns a DataFrame indexed by output name with columns ``value``, ``limit``, ``unit``,
    ``utilisation`` (|value| / limit), ``exceeded`` (bool), ``excess`` (|value| - limit where
    exceeded, else 0, in the output's unit) and ``clause``. Outputs not given are skipped.
    """
    outputs = dict(outputs)  # a mapping or a pandas Series (whose iteration gives values)
    lim = limits(axle_load_n, radius_m, vehicle_type)
    rows = []
    for name in OUTPUT_COLUMNS:
        if name not in outputs:
            continue
        v = float(outputs[name])
        if not np.isfinite(v):
            raise InvalidInputError(f"output {name} is not finite: {v}")
        limit = lim[name]
        mag = abs(v)
        rows.append(
            {
                "output": name,
                "value": v,
                "limit": limit.value,
                "unit": limit.unit,
                "utilisation": mag / limit.value,
                "exceeded": mag > limit.value,
                "excess": max(mag - limit.value, 0.0),
                "clause": limit.clause,
            }
        )
    unknown = [k for k in outputs if k not in lim]
    if unknown:
        raise InvalidInputError(f"unknown output name(s) {unknown}; expected OUTPUT_COLUMNS")
    return pd.DataFrame(rows).set_index("output")


__all__ = [
    "CUTOFF_HZ",
    "FILTER_ORDER",
    "GRID_STEP_M",
    "PERCENTILES",
    "SLIDING_WINDOW_M",
    "Limit",
    "assess",
    "assessment_grid",
    "check_coverage",
    "limits",
    "lowpass",
    "median",
    "percentile_max",
    "process",
    "safety_outputs",
    "sliding_mean",
    "sum_y_limit",
    "yq_limit",
]
