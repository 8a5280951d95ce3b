"""The 9 surrogate inputs of the paper (section 3) from an LTD run, for one vehicle or all wagons.

- radius, |superelevation|, twist and length of the full curve come from the track: the circular
  section (contiguous circular sections of equal curvature and cant count as one) and the
  transitions next to it (twist = |Δcant| / length of the steeper adjacent transition; 0 if the
  curve has none);
- mean speed of the vehicle while its centre is in the full curve = L_fc / (time to cross it),
  which is exactly the time average of its speed over that crossing (crossing times
  interpolated linearly in the vehicle's position record);
- median and percentile-max of the front and rear coupler forces (N, + tension), processed with
  :mod:`railtwin.en14363` (20 Hz zero-phase low-pass in time, exact 2 m sliding mean over the
  vehicle centre's position) and evaluated every 0.5 m over the assessment window of
  :func:`railtwin.window.assessment_window`. The percentile-max is a magnitude (the paper's
  "maximum absolute value between the 99.85 % and 0.15 % percentiles").

:func:`features_all` does the same for every wagon at once, because the twin calls it after
every LTD run: each wagon only needs the stretch of the record while it is in the window (plus
a settling margin for the filter), so those rows are gathered into (L, n_wagons) arrays; each
coupler is filtered once over the union of the stretches of its two wagons (one
``sosfiltfilt`` call, axis 0); then one vectorised sliding mean over all (coupler, wagon) pairs
on the window's grid, shared by all wagons, and one percentile call.

The chain's one feature engine is the compiled kernel (``ltd_core::post`` via
``railtwin._core.post_wagon_features``, called by :func:`kernel_features`, which
:func:`railtwin.chain.feature_matrix` and the dataset, ``validate`` and the twin use): the same
filter design and padding as scipy, the same segmentation, the same sliding-mean and percentile
definitions, so it agrees with the numpy/scipy path here to rounding (tested to 1e-9 relative in
``tests/test_features_fast.py`` and ``tests/test_chain.py``). The numpy path (:func:`features`,
``features_all(engine="numpy")``) stays as that reference; ``features_all`` falls back to it
when the native module is not available.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from railtwin import en14363
from railtwin.columns import FEATURE_COLUMNS
from railtwin.errors import InvalidInputError, SimulationError
from railtwin.window import Window, assessment_window

#: Time kept before and after the samples a vehicle's window needs, s: the slowest pole of the
#: 20 Hz 4-pole Butterworth decays at 2π·20·sin(π/8) = 48 1/s, so after 0.5 s an edge transient
#: of the forward-backward pass is down to e^-24 ≈ 4e-11 of its size.
FILTER_SETTLE_S = 0.5
#: Column index of the features table, built once (an Index of strings costs ~0.3 ms to make).
_COLUMNS = pd.Index(FEATURE_COLUMNS)


def _full_curve(track) -> dict[str, float]:
    """radius, |superelevation|, twist and length of the track's one full (circular) curve."""
    sections = list(track.sections())
    curves: list[list[int]] = []
    for i, sec in enumerate(sections):
        if sec.get("kind") != "circular":
            continue
        prev = curves[-1][-1] if curves else None
        if (
            prev == i - 1
            and sec.get("curvature_start_per_m", 0.0)
            == sections[prev].get("curvature_start_per_m", 0.0)
            and sec.get("cant_start_m", 0.0) == sections[prev].get("cant_start_m", 0.0)
        ):
            curves[-1].append(i)
        else:
            curves.append([i])
    if len(curves) != 1:
        raise InvalidInputError(
            f"the features need a track with exactly one full (circular) curve, found {len(curves)}"
        )
    idx = curves[0]
    first = sections[idx[0]]
    k = float(first.get("curvature_start_per_m", 0.0))
    if k == 0.0:
        raise InvalidInputError("the circular section has zero curvature")
    twists = []
    for j in (idx[0] - 1, idx[-1] + 1):
        if 0 <= j < len(sections) and sections[j].get("kind") == "clothoid":
            sec = sections[j]
            dc = float(sec.get("cant_end_m", 0.0)) - float(sec.get("cant_start_m", 0.0))
            twists.append(abs(dc) / float(sec["length_m"]))
    return {
        "radius_m": 1.0 / abs(k),
        "superelevation_m": abs(float(first.get("cant_start_m", 0.0))),
        "twist_m_per_m": max(twists) if twists else 0.0,
        "curve_length_m": float(sum(float(sections[i]["length_m"]) for i in idx)),
        "_start_m": float(sum(float(s["length_m"]) for s in sections[: idx[0]])),
    }


def _crossing_times(
    position: np.ndarray, time: np.ndarray, s_m: float, first_row: np.ndarray
) -> np.ndarray:
    """Time (k,) at which each column of ``position`` (n, k) reaches ``s_m``, linear between
    samples (positions non-decreasing). Row i of column j is sample ``first_row[j] + i`` of
    ``time`` (rows past its end repeat the last sample)."""
    if np.any(position[-1] < s_m) or np.any(position[0] > s_m):
        j = int(np.argmax((position[-1] < s_m) | (position[0] > s_m)))
        raise InvalidInputError(
            f"vehicle record (column {j}) covers [{position[0, j]:.6g}, {position[-1, j]:.6g}] m "
            f"and does not cross s = {s_m:.6g} m"
        )
    m = position.shape[1]
    k, d = en14363._interp_columns(np.full((1, m), s_m), position)
    k, d = k[0], d[0]
    cols = np.arange(m)
    h = position[k + 1, cols] - position[k, cols]
    frac = np.divide(d, h, out=np.zeros_like(h), where=h > 0.0)
    last = time.shape[0] - 1
    t0 = time[np.minimum(first_row + k, last)]
    t1 = time[np.minimum(first_row + k + 1, last)]
    return t0 + frac * (t1 - t0)


def _ltd_arrays(ltd_result) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """time (n_t,), position (n_t, n_v) and coupler_force (n_t, n_v - 1) of an LTD result,
    shapes checked (values not)."""
    time = np.asarray(ltd_result.time, dtype=float)
    position = np.asarray(ltd_result.position, dtype=float)
    force = np.asarray(ltd_result.coupler_force, dtype=float)
    n = time.shape[0]
    if time.ndim != 1 or position.ndim != 2 or position.shape[0] != n or n < 2:
        raise InvalidInputError(
            f"LTD result: time (n_t,) and position (n_t, n_v) expected, got {time.shape} and "
            f"{position.shape}"
        )
    n_v = position.shape[1]
    if n_v < 2:
        raise InvalidInputError("LTD result has no wagon (a single vehicle)")
    if force.shape != (n, n_v - 1):
        raise InvalidInputError(
            f"LTD result: coupler_force must have shape ({n}, {n_v - 1}), got {force.shape}"
        )
    return time, position, force


def _validate_ltd(ltd_result) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    time, position, force = _ltd_arrays(ltd_result)
    for name, arr in (("time", time), ("position", position), ("coupler_force", force)):
        en14363._finite(f"LTD result {name}", arr)
    if np.any(position[1:] < position[:-1]):
        raise InvalidInputError("LTD result position is not monotonic (a vehicle moves back)")
    return time, position, force


def _segments(
    position: np.ndarray, window: Window, curve: dict, fs: float
) -> tuple[np.ndarray, int]:
    """First row (k,) and common length L of the part of the record each vehicle (column of
    ``position`` (n, k)) needs: from entering the window or the full curve (less half the
    sliding mean) to leaving them, plus :data:`FILTER_SETTLE_S` on each side for the filter."""
    half = 0.5 * en14363.SLIDING_WINDOW_M
    c0, c1 = curve["_start_m"], curve["_start_m"] + curve["curve_length_m"]
    s0, s1 = min(window.start_m, c0) - half, max(window.end_m, c1) + half
    n, k = position.shape
    i0 = np.empty(k, dtype=np.intp)
    i1 = np.empty(k, dtype=np.intp)
    for j in range(k):  # k binary searches: cheaper than touching the whole record
        col = position[:, j]
        i0[j] = np.searchsorted(col, s0, side="left")
        i1[j] = np.searchsorted(col, s1, side="right")
    pad = int(np.ceil(FILTER_SETTLE_S * fs))
    i0 = np.maximum(i0 - pad, 0)
    return i0, min(int(np.max(i1 - i0)) + pad, n)


def _rows(i0: np.ndarray, length: int, n: int) -> np.ndarray:
    """Row indices (length, k) from each ``i0``; rows past the end repeat the last one."""
    return np.minimum(i0[None, :] + np.arange(length)[:, None], n - 1)


def _coupler_statistics(
    fs: float,
    pos: np.ndarray,
    front: np.ndarray,
    rear: np.ndarray,
    window: Window,
) -> tuple[np.ndarray, ...]:
    """Median and percentile-max (k,) of the low-passed ``front`` and ``rear`` forces (n, k),
    2 m-averaged over the vehicle centres ``pos`` (n, k), on the window's 0.5 m grid."""
    en14363.check_coverage(pos, window, "vehicle record")
    grid = en14363.assessment_grid(window, en14363.GRID_STEP_M)
    means = en14363._box_means_on_grid([front, rear], pos, grid)
    stats = np.percentile(
        np.concatenate(means, axis=1),
        (en14363.PERCENTILES[0], 50.0, en14363.PERCENTILES[1]),
        axis=0,
    )
    k = pos.shape[1]
    pmax = np.maximum(np.abs(stats[0]), np.abs(stats[2]))
    return stats[1, :k], stats[1, k:], pmax[:k], pmax[k:]


def _check_not_stalled(ltd_result, position: np.ndarray, time: np.ndarray, win: Window) -> None:
    """A run that ended because the train came to a stand before the window is a stall, not a
    short record: say so (SimulationError) instead of reporting the record's coverage."""
    if getattr(ltd_result, "stop_reason", None) != "stalled":
        return
    rear = float(position[-1].min())
    if rear < win.end_m:
        raise SimulationError(
            f"the train stalled at t = {time[-1]:.1f} s with its last vehicle at s = {rear:.1f} m, "
            f"before the end of the assessment window ({win.end_m:.1f} m): the locomotive "
            "cannot haul it over this track (grade and curve resistance beyond its tractive "
            "effort), so there is no record to assess"
        )


def _window(track, window: Window | None) -> Window:
    return assessment_window(track) if window is None else window


def features(
    ltd_result,
    track,
    vehicle: int,
    *,
    window: Window | None = None,
) -> dict[str, float]:
    """The 9 surrogate inputs for ``vehicle`` (0 = locomotive, 1.. = wagons), keyed by
    :data:`railtwin.columns.FEATURE_COLUMNS`. ``window`` defaults to the track's assessment
    window. Uses the result's ``front_coupler_force`` / ``rear_coupler_force`` methods."""
    time, position, _ = _validate_ltd(ltd_result)
    n_v = position.shape[1]
    if isinstance(vehicle, bool) or not isinstance(vehicle, (int, np.integer)):
        raise InvalidInputError(f"vehicle must be an integer index, got {vehicle!r}")
    if not 0 <= vehicle < n_v:
        raise InvalidInputError(f"vehicle {vehicle} out of range 0..{n_v - 1}")
    curve = _full_curve(track)
    win = _window(track, window)
    _check_not_stalled(ltd_result, position, time, win)
    fs = en14363._sample_rate(time, None, time.shape[0])
    forces = np.column_stack(
        [
            np.asarray(ltd_result.front_coupler_force(vehicle), dtype=float),
            np.asarray(ltd_result.rear_coupler_force(vehicle), dtype=float),
        ]
    )
    if forces.shape != (time.shape[0], 2):
        raise InvalidInputError(f"coupler forces of vehicle {vehicle} have the wrong length")
    i0, length = _segments(position[:, [vehicle]], win, curve, fs)
    rows = _rows(i0, length, time.shape[0])[:, 0]
    pos = position[rows, vehicle : vehicle + 1]
    filtered = en14363.lowpass(forces[rows], fs)
    med_f, med_r, max_f, max_r = _coupler_statistics(fs, pos, filtered[:, :1], filtered[:, 1:], win)
    c0, c1 = curve["_start_m"], curve["_start_m"] + curve["curve_length_m"]
    duration = _crossing_times(pos, time, c1, i0) - _crossing_times(pos, time, c0, i0)
    out = {
        "radius_m": curve["radius_m"],
        "superelevation_m": curve["superelevation_m"],
        "twist_m_per_m": curve["twist_m_per_m"],
        "curve_length_m": curve["curve_length_m"],
        "mean_speed_mps": float(curve["curve_length_m"] / duration[0]),
        "front_force_median_N": float(med_f[0]),
        "rear_force_median_N": float(med_r[0]),
        "front_force_max_N": float(max_f[0]),
        "rear_force_max_N": float(max_r[0]),
    }
    return {k: out[k] for k in FEATURE_COLUMNS}


_ENGINES = ("auto", "rust", "numpy")
_NATIVE: list = []  # [post_wagon_features or None], looked up once


def record_verified(ltd_result) -> bool:
    """Whether ``ltd_result`` is an unchanged record that the LTD core verified while recording
    it (:attr:`railtwin.ltd.LtdResult.record_verified`): the feature kernel then skips its own
    check of the whole record, which right after a run costs about 0.5 % of the run."""
    return bool(getattr(ltd_result, "record_verified", False))


def _native():
    """The compiled kernel ``railtwin._core.post_wagon_features``, or None without it."""
    if not _NATIVE:
        try:
            from railtwin._core import post_wagon_features
        except ImportError:  # pure-Python install or a native module without the kernel
            post_wagon_features = None
        _NATIVE.append(post_wagon_features)
    return _NATIVE[0]


def features_all(
    ltd_result,
    track,
    *,
    window: Window | None = None,
    engine: str = "auto",
) -> pd.DataFrame:
    """:func:`features` of every wagon (vehicles 1..n_v-1) at once: a DataFrame indexed by
    vehicle index (name ``vehicle``) with columns FEATURE_COLUMNS. Reads ``coupler_force``
    directly: coupler i joins vehicles i and i+1, so wagon v has coupler v-1 in front and
    coupler v behind (none for the last wagon). Vehicles are ordered front to rear.

    ``engine``: ``"rust"`` (the compiled kernel), ``"numpy"`` (numpy/scipy) or ``"auto"``
    (the default: rust if the native module has it, else numpy). Both give the same numbers
    to rounding and raise the same errors for a bad record."""
    if engine not in _ENGINES:
        raise InvalidInputError(f"engine must be one of {_ENGINES}, got {engine!r}")
    kernel = None if engine == "numpy" else _native()
    if kernel is None:
        if engine == "rust":
            raise InvalidInputError(
                "engine='rust' needs the native module railtwin._core with post_wagon_features "
                "(build the package, e.g. pip install -e .)"
            )
        return _features_all_numpy(ltd_result, track, window)
    table = kernel_features(ltd_result, track, _window(track, window), EN14363_SETTINGS, kernel)
    return pd.DataFrame(
        table,
        index=pd.Index(np.arange(1, table.shape[0] + 1), name="vehicle"),
        columns=_COLUMNS,
        copy=False,
    )


#: The kernel's processing settings of the EN 14363 defaults (railtwin.chain.FeatureSpec
#: records them with every dataset and model).
EN14363_SETTINGS: dict = {
    "cutoff_hz": en14363.CUTOFF_HZ,
    "order": en14363.FILTER_ORDER,
    "sliding_window_m": en14363.SLIDING_WINDOW_M,
    "grid_step_m": en14363.GRID_STEP_M,
    "settle_s": FILTER_SETTLE_S,
    "percentiles": en14363.PERCENTILES,
}


def kernel_features(ltd_result, track, window: Window, settings: dict, kernel=None) -> np.ndarray:
    """The 9 features (n_w, 9) of every wagon by the compiled kernel, over ``window`` with the
    kernel's processing ``settings`` (:meth:`railtwin.chain.FeatureSpec.kernel_settings`). The
    one feature engine of the chain; ``kernel`` defaults to ``railtwin._core``'s."""
    if kernel is None:
        kernel = _native()
        if kernel is None:
            raise InvalidInputError(
                "the features need the native module railtwin._core with post_wagon_features "
                "(build the package, e.g. pip install -e .)"
            )
    time, position, force = _ltd_arrays(ltd_result)
    curve = _full_curve(track)
    _check_not_stalled(ltd_result, position, time, window)
    ltd_side = kernel(
        time,
        position,
        force,
        window_start=window.start_m,
        window_end=window.end_m,
        curve_start=curve["_start_m"],
        curve_length=curve["curve_length_m"],
        check=not record_verified(ltd_result),
        **settings,
    )
    n_w = ltd_side.shape[0]
    table = np.empty((n_w, len(FEATURE_COLUMNS)))
    for j, name in enumerate(FEATURE_COLUMNS[:4]):
        table[:, j] = curve[name]
    table[:, 4:] = ltd_side  # the kernel's columns are FEATURE_COLUMNS[4:]
    return table


def _features_all_numpy(ltd_result, track, window: Window | None) -> pd.DataFrame:
    """The numpy/scipy engine of :func:`features_all`."""
    time, position, force = _validate_ltd(ltd_result)
    n_t, n_v = position.shape
    curve = _full_curve(track)
    win = _window(track, window)
    _check_not_stalled(ltd_result, position, time, win)
    fs = en14363._sample_rate(time, None, n_t)
    n_w = n_v - 1
    i0, length = _segments(position[:, 1:], win, curve, fs)  # wagon v: rows i0[v-1] + 0..L-1
    cols = np.arange(n_w)
    rows = _rows(i0, length, n_t)  # (L, n_w)
    pos = np.take(position, rows * n_v + (cols + 1))  # flat indexing: cheaper than 2-D fancy
    # Coupler c is the rear one of wagon c (c >= 1) and the front one of wagon c + 1: filter
    # each coupler once, over the union of its wagons' rows.
    start = i0.copy()
    start[1:] = np.minimum(i0[1:], i0[:-1])
    c_len = int(np.max(np.maximum(i0, np.r_[i0[0], i0[:-1]]) - start)) + length
    c_len = min(c_len, n_t)
    filtered = en14363.lowpass(np.take(force, _rows(start, c_len, n_t) * n_w + cols), fs)

    def seen_by(wagon_col: np.ndarray, coupler: np.ndarray) -> np.ndarray:
        r = np.clip(rows[:, wagon_col] - start[coupler], 0, c_len - 1)
        return np.take(filtered, r * n_w + coupler)

    front = seen_by(cols, cols)  # wagon v (column v-1) sees coupler v-1 in front
    rear = np.zeros_like(front)
    rear[:, :-1] = seen_by(cols[:-1], cols[1:])  # and coupler v behind, except the last wagon
    med_f, med_r, max_f, max_r = _coupler_statistics(fs, pos, front, rear, win)
    c0, c1 = curve["_start_m"], curve["_start_m"] + curve["curve_length_m"]
    duration = _crossing_times(pos, time, c1, i0) - _crossing_times(pos, time, c0, i0)
    columns = {
        "radius_m": np.full(n_w, curve["radius_m"]),
        "superelevation_m": np.full(n_w, curve["superelevation_m"]),
        "twist_m_per_m": np.full(n_w, curve["twist_m_per_m"]),
        "curve_length_m": np.full(n_w, curve["curve_length_m"]),
        "mean_speed_mps": curve["curve_length_m"] / duration,
        "front_force_median_N": med_f,
        "rear_force_median_N": med_r,
        "front_force_max_N": max_f,
        "rear_force_max_N": max_r,
    }
    return pd.DataFrame(
        np.column_stack([columns[c] for c in FEATURE_COLUMNS]),
        index=pd.Index(np.arange(1, n_v), name="vehicle"),
        columns=_COLUMNS,
        copy=False,
    )


__all__ = ["EN14363_SETTINGS", "FILTER_SETTLE_S", "features", "features_all", "kernel_features"]
