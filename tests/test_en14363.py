"""EN 14363 processing: closed-form responses of the filter and the 2 m mean, percentiles, the
20 safety outputs of hand-built wagon results, limit values and bad input."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest
from railtwin import en14363
from railtwin.columns import OUTPUT_COLUMNS, WHEELS
from railtwin.errors import InvalidInputError
from railtwin.window import Window, assessment_window


def _amplitude(x: np.ndarray, phase: np.ndarray) -> float:
    """Amplitude of the component of x at the given phase, by least squares on sin and cos."""
    a = np.column_stack([np.sin(phase), np.cos(phase), np.ones_like(phase)])
    coef = np.linalg.lstsq(a, x, rcond=None)[0]
    return float(np.hypot(coef[0], coef[1]))


# --------------------------------------------------------------------------- 2 m sliding mean
@pytest.mark.parametrize("wavelength_m", [2.0, 2.5, 3.0, 5.0, 10.0, 40.0])
def test_sliding_mean_attenuates_like_a_2m_box(wavelength_m):
    s = np.arange(0.0, 120.0, 0.01)
    x = np.sin(2 * np.pi * s / wavelength_m)
    m = en14363.sliding_mean(x, s)
    inner = slice(200, -200)  # away from the truncated ends
    gain = _amplitude(m[inner], 2 * np.pi * s[inner] / wavelength_m)
    expected = abs(np.sin(np.pi * 2.0 / wavelength_m) / (np.pi * 2.0 / wavelength_m))
    assert gain == pytest.approx(expected, abs=2e-4)


def test_sliding_mean_is_over_distance_not_time():
    # a vehicle with strongly varying speed: samples uniform in time, not in distance
    t = np.linspace(0.0, 60.0, 60001)
    s = 2.0 * t + 1.5 * np.sin(0.8 * t)  # speed 0.8..3.2 m/s, always forward
    wavelength = 4.0
    x = np.cos(2 * np.pi * s / wavelength)
    m = en14363.sliding_mean(x, s)
    inner = (s > 5.0) & (s < s[-1] - 5.0)
    expected = abs(np.sinc(2.0 / wavelength))  # numpy sinc(x) = sin(πx)/(πx)
    np.testing.assert_allclose(m[inner], expected * x[inner], atol=2e-4)


def test_sliding_mean_exact_for_linear_and_at_grid():
    s = np.sort(np.random.default_rng(3).uniform(0.0, 50.0, 400))
    x = 3.0 - 0.2 * s
    grid = np.linspace(5.0, 45.0, 81)
    np.testing.assert_allclose(en14363.sliding_mean(x, s, at=grid), 3.0 - 0.2 * grid, atol=1e-12)


def test_sliding_mean_two_columns_own_positions():
    s = np.linspace(0.0, 30.0, 3001)
    s2 = np.column_stack([s, s + 7.0])
    x = np.column_stack([np.sin(2 * np.pi * s / 3.0), np.sin(2 * np.pi * s / 3.0)])
    one = en14363.sliding_mean(x[:, 0], s)
    both = en14363.sliding_mean(x, s2)
    np.testing.assert_allclose(both[:, 0], one, atol=1e-12)
    np.testing.assert_allclose(both[:, 1], one, atol=1e-12)  # same signal over shifted positions


# --------------------------------------------------------------------------- 20 Hz low-pass
FS = 1000.0


def _tone(freq_hz: float) -> tuple[np.ndarray, np.ndarray]:
    t = np.arange(0.0, 4.0, 1.0 / FS)
    return t, np.sin(2 * np.pi * freq_hz * t)


def test_2hz_passes_the_filter_unchanged():
    _, x = _tone(2.0)
    y = en14363.lowpass(x, FS)
    np.testing.assert_allclose(y[500:-500], x[500:-500], atol=1e-6)


def test_60hz_is_removed():
    _, x = _tone(60.0)
    y = en14363.lowpass(x, FS)
    assert np.max(np.abs(y[500:-500])) < 3e-4


@pytest.mark.parametrize("freq_hz, rtol", [(10.0, 1e-3), (20.0, 0.01), (40.0, 0.05), (60.0, 0.1)])
def test_filter_gain_is_a_squared_4_pole_butterworth(freq_hz, rtol):
    # forward-backward 4-pole Butterworth: |H|^2 = 1 / (1 + (f / 20 Hz)^8) (bilinear warping
    # grows with f at 1 kHz sampling, hence the looser tolerance at 40 and 60 Hz)
    t, x = _tone(freq_hz)
    y = en14363.lowpass(x, FS)
    gain = _amplitude(y[500:-500], 2 * np.pi * freq_hz * t[500:-500])
    assert gain == pytest.approx(1.0 / (1.0 + (freq_hz / 20.0) ** 8), rel=rtol)


def test_filter_has_zero_phase():
    t = np.arange(0.0, 4.0, 1.0 / FS)
    pulse = np.exp(-(((t - 2.0) / 0.05) ** 2))  # smooth pulse, mostly below 20 Hz
    y = en14363.lowpass(pulse, FS)
    assert t[np.argmax(y)] == pytest.approx(2.0, abs=1.0 / FS)


def test_process_filters_in_time_then_averages_in_distance():
    t = np.arange(0.0, 20.0, 1.0 / FS)
    v = 10.0
    s = 100.0 + v * t
    slow = 5.0 + 0.01 * s  # linear in s: unchanged by both stages
    hum = np.sin(2 * np.pi * 60.0 * t)  # removed by the low-pass
    corrugation = np.sin(
        2 * np.pi * s / 2.0
    )  # 5 Hz in time: passes the filter; the 2 m mean kills it
    y = en14363.process(slow + hum + corrugation, s, t)
    inner = slice(2000, -2000)
    np.testing.assert_allclose(y[inner], slow[inner], atol=5e-4)


def test_process_passes_the_filter_order_on():
    """process() with an order equals lowpass() of that order followed by the sliding mean,
    and a different order gives a different result (the argument is not ignored)."""
    t = np.arange(0.0, 20.0, 1.0 / FS)
    s = 100.0 + 10.0 * t
    x = np.sin(2 * np.pi * 18.0 * t) + 0.01 * s  # near the cut-off: the order matters
    for order in (2, 4, 8):
        want = en14363.sliding_mean(en14363.lowpass(x, FS, order=order), s)
        np.testing.assert_array_equal(en14363.process(x, s, sample_rate_hz=FS, order=order), want)
    assert not np.allclose(en14363.process(x, s, t, order=2), en14363.process(x, s, t, order=8))
    np.testing.assert_array_equal(en14363.process(x, s, t), en14363.process(x, s, t, order=4))
    with pytest.raises(InvalidInputError):
        en14363.process(x, s, t, order=3)


def test_low_sample_rate_skips_filter():
    t = np.arange(0.0, 30.0, 1.0 / 40.0)  # Nyquist 20 Hz: nothing above the cut-off exists
    x = np.sin(2 * np.pi * 15.0 * t)
    np.testing.assert_array_equal(en14363.lowpass(x, 40.0), x)


# --------------------------------------------------------------------------- statistics
def test_percentiles_against_numpy():
    rng = np.random.default_rng(7)
    x = rng.normal(1.0, 2.0, 5001)
    lo, hi = np.percentile(x, [0.15, 99.85])
    assert en14363.percentile_max(x) == pytest.approx(max(abs(lo), abs(hi)))
    assert en14363.median(x) == pytest.approx(np.median(x))
    # known data: 0..1000 -> percentiles 1.5 and 998.5
    k = np.arange(1001.0)
    assert en14363.percentile_max(k) == pytest.approx(998.5)
    assert en14363.percentile_max(-k) == pytest.approx(998.5)
    assert en14363.median(k) == pytest.approx(500.0)
    # the low tail wins when it is larger in magnitude
    assert en14363.percentile_max(np.concatenate([-2 * k, k])) == pytest.approx(
        abs(np.percentile(np.concatenate([-2 * k, k]), 0.15))
    )
    cols = np.column_stack([k, -3 * k])
    np.testing.assert_allclose(en14363.percentile_max(cols, axis=0), [998.5, 3 * 998.5])


# --------------------------------------------------------------------------- safety outputs
@dataclass
class Wagon:
    time: np.ndarray
    s: np.ndarray
    Q: np.ndarray
    Y: np.ndarray
    sum_Y: np.ndarray
    static_Q: np.ndarray
    status: str = "ok"


@dataclass
class MiniTrack:
    length: float
    curved_extent: tuple[float, float] | None


Q0 = 22.5e3 * 9.80665 / 2.0  # static wheel load of a 22.5 t axle, N


def _wagon(q_fn, y_fn, speed=15.0, fs=200.0, s0=100.0, s1=700.0) -> Wagon:
    time = np.arange(0.0, (s1 - s0) / speed, 1.0 / fs)
    s = s0 + speed * time
    q = np.column_stack([q_fn(s, i) for i in range(8)])
    y = np.column_stack([y_fn(s, i) for i in range(8)])
    sum_y = np.column_stack([y[:, 2 * w] + y[:, 2 * w + 1] for w in range(4)])
    return Wagon(time, s, q, y, sum_y, np.full(8, Q0))


def test_static_loads_give_zero_unloading():
    w = _wagon(lambda s, i: np.full_like(s, Q0), lambda s, i: np.zeros_like(s))
    out = en14363.safety_outputs(w)
    assert list(out) == list(OUTPUT_COLUMNS)
    for name, value in out.items():
        assert value == pytest.approx(0.0, abs=1e-9), name


def test_outputs_of_known_steady_forces_in_wheel_order():
    # wheel i carries Q = (1 - 0.05 (i+1)) Q0 and Y = 0.1 (i+1) Q: outputs known per wheel
    w = _wagon(
        lambda s, i: np.full_like(s, (1 - 0.05 * (i + 1)) * Q0),
        lambda s, i: np.full_like(s, 0.1 * (i + 1) * (1 - 0.05 * (i + 1)) * Q0),
    )
    out = en14363.safety_outputs(w)
    for i, wheel in enumerate(WHEELS):
        assert out[f"YQ_{wheel}"] == pytest.approx(0.1 * (i + 1), rel=1e-9)
        assert out[f"dQQ_{wheel}"] == pytest.approx(0.05 * (i + 1), rel=1e-9)
    for ws in range(4):
        fy = [0.1 * (i + 1) * (1 - 0.05 * (i + 1)) * Q0 for i in (2 * ws, 2 * ws + 1)]
        assert out[f"sumY_{ws + 1}_N"] == pytest.approx(sum(fy), rel=1e-9)


def test_outputs_follow_the_assessment_window_of_the_track():
    # Y/Q of wheel 11 is 0.6 only between s = 300 and 320 m, 0.1 elsewhere. A track whose
    # window holds the bump sees 0.6 (percentile-max); one whose window misses it sees 0.1.
    def y_fn(s, i):
        base = 0.1 * Q0 * np.ones_like(s)
        return np.where((s > 300) & (s < 320) & (i == 0), 0.6 * Q0, base)

    w = _wagon(lambda s, i: np.full_like(s, Q0), y_fn)
    hit = en14363.safety_outputs(w, track=MiniTrack(800.0, (280.0, 340.0)))
    miss = en14363.safety_outputs(w, track=MiniTrack(800.0, (500.0, 560.0)))
    assert hit["YQ_11"] == pytest.approx(0.6, rel=1e-3)
    assert miss["YQ_11"] == pytest.approx(0.1, rel=1e-9)
    assert miss["YQ_12"] == pytest.approx(0.1, rel=1e-9)
    explicit = en14363.safety_outputs(w, window=assessment_window(MiniTrack(800.0, (280.0, 340.0))))
    assert explicit == hit


def test_short_plateau_sets_the_percentile_max():
    # a plateau of 0.5 over 30 m of 580 m is 5 % of the window: far above the 99.85 % level
    # (the filter's step overshoot adds < 1e-4)
    def y_fn(s, i):
        return np.where((s > 400) & (s < 430), 0.5, 0.2) * Q0 * np.ones_like(s)

    w = _wagon(lambda s, i: np.full_like(s, Q0), y_fn)
    out = en14363.safety_outputs(w, window=Window(110.0, 690.0))
    assert out["YQ_11"] == pytest.approx(0.5, rel=2e-4)
    assert out["YQ_11"] >= 0.5


def test_safety_outputs_bad_input():
    good = _wagon(lambda s, i: np.full_like(s, Q0), lambda s, i: np.zeros_like(s))
    nan = _wagon(lambda s, i: np.full_like(s, Q0), lambda s, i: np.zeros_like(s))
    nan.Y[10, 3] = np.nan
    with pytest.raises(InvalidInputError, match="NaN"):
        en14363.safety_outputs(nan)
    back = _wagon(lambda s, i: np.full_like(s, Q0), lambda s, i: np.zeros_like(s))
    back.s[50] = back.s[48]
    with pytest.raises(InvalidInputError, match="monotonic"):
        en14363.safety_outputs(back)
    with pytest.raises(InvalidInputError, match="assessment window"):
        en14363.safety_outputs(good, window=Window(50.0, 400.0))
    lift = _wagon(
        lambda s, i: np.where((s > 400) & (s < 401) & (i == 5), -100.0, Q0) * np.ones_like(s),
        lambda s, i: np.zeros_like(s),
    )
    with pytest.raises(InvalidInputError, match="wheel lift"):
        en14363.safety_outputs(lift)
    bad_shape = _wagon(lambda s, i: np.full_like(s, Q0), lambda s, i: np.zeros_like(s))
    bad_shape.Q = bad_shape.Q[:, :6]
    with pytest.raises(InvalidInputError, match="shape"):
        en14363.safety_outputs(bad_shape)


def test_process_bad_input():
    t = np.arange(0.0, 2.0, 0.01)
    s = 10.0 * t
    with pytest.raises(InvalidInputError, match="NaN"):
        en14363.process(np.where(t > 1, np.nan, 1.0), s, t)
    with pytest.raises(InvalidInputError, match="monotonic"):
        en14363.process(np.ones_like(t), s[::-1], t)
    with pytest.raises(InvalidInputError, match="shorter"):
        en14363.process(np.ones_like(t), 0.005 * t, t)  # 1 cm of track
    with pytest.raises(InvalidInputError, match="uniform"):
        en14363.process(np.ones_like(t), s, t**2 + t)
    with pytest.raises(InvalidInputError, match="time"):
        en14363.process(np.ones_like(t), s)
    with pytest.raises(InvalidInputError, match="empty"):
        en14363.percentile_max(np.array([]))


# --------------------------------------------------------------------------- limits
def test_limit_values():
    assert en14363.yq_limit(600.0).value == 0.8
    assert en14363.yq_limit(250.0).value == 0.8
    assert en14363.yq_limit(249.0).value == 1.2
    assert en14363.yq_limit(None).value == 0.8  # the stricter value when the radius is unknown
    axle = 22.5e3 * 9.80665  # 22.5 t axle, N (paper section 3.1)
    # α (10 + 2 Q0/3) kN with Q0 = 220.65 kN: 0.85 * 157.10 kN = 133.54 kN for a freight wagon
    assert en14363.sum_y_limit(axle).value == pytest.approx(0.85 * (10e3 + 2 * axle / 3))
    assert en14363.sum_y_limit(axle).value == pytest.approx(133.53e3, rel=1e-4)
    assert en14363.sum_y_limit(axle, "locomotive").value == pytest.approx(157.10e3, rel=1e-4)
    with pytest.raises(InvalidInputError):
        en14363.sum_y_limit(-1.0)
    with pytest.raises(InvalidInputError):
        en14363.sum_y_limit(axle, "tram")


def test_assess_reports_exceedance_and_amount():
    axle = 22.5e3 * 9.80665
    outputs = {name: 0.0 for name in OUTPUT_COLUMNS}
    outputs["YQ_11"] = 0.95
    outputs["dQQ_22"] = 0.3
    outputs["sumY_1_N"] = 150e3
    table = en14363.assess(outputs, axle_load_n=axle, radius_m=400.0)
    assert list(table.index) == list(OUTPUT_COLUMNS)
    assert set(table.index[table["exceeded"]]) == {"YQ_11", "sumY_1_N"}
    assert table.loc["YQ_11", "excess"] == pytest.approx(0.15)
    assert table.loc["sumY_1_N", "excess"] == pytest.approx(150e3 - 0.85 * (10e3 + 2 * axle / 3))
    assert table.loc["dQQ_22", "utilisation"] == pytest.approx(0.5)
    assert table.loc["dQQ_22", "excess"] == 0.0
    assert "EN 14363" in table.loc["YQ_11", "clause"]
    # in a 200 m curve the Y/Q limit is 1.2: 0.95 is then within it
    small = en14363.assess(outputs, axle_load_n=axle, radius_m=200.0)
    assert not small.loc["YQ_11", "exceeded"]
    with pytest.raises(InvalidInputError, match="unknown"):
        en14363.assess({"YQ_99": 1.0}, axle_load_n=axle)


def test_grid_fast_path_equals_general_sliding_mean():
    # the grid path reuses grid points as window ends; it must equal the general evaluation
    rng = np.random.default_rng(5)
    s = np.cumsum(rng.uniform(0.05, 0.4, 2000))  # non-uniform spacing along the track
    x = np.column_stack([np.sin(s / 3.0), rng.normal(size=s.size)])
    grid = en14363.assessment_grid(Window(s[0] + 0.3, s[-1] - 0.2))  # ends within 1 m of data
    (fast,) = en14363._box_means_on_grid([x], np.column_stack([s, s]), grid)
    slow = en14363.sliding_mean(x, s, at=grid)
    np.testing.assert_allclose(fast, slow, rtol=1e-12, atol=1e-12)
