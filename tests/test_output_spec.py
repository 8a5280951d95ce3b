"""The FeatureSpec's EN 14363 processing settings reach the 20 safety outputs.

``chain.safety_outputs`` must process a wagon record with the spec's cut-off, filter order,
sliding window and percentiles (not the module defaults), so that the settings a dataset.json
records are the ones its outputs were computed with. Each test below fails if a setting is
ignored: the closed forms on synthetic records differ between the settings compared.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np
import pytest
from railtwin import chain, en14363
from railtwin.columns import OUTPUT_COLUMNS
from railtwin.errors import InvalidInputError
from railtwin.window import Window

Q0 = 22.5e3 * 9.80665 / 2.0  # static wheel load of a 22.5 t axle, N


@dataclass
class Wagon:
    """The fields of a ``railtwin.wagon.WagonResult`` that the outputs read."""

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


def _wagon(yq_fn, speed=15.0, fs=200.0, s0=100.0, s1=700.0) -> Wagon:
    """Constant Q = Q0 on every wheel and Y = yq_fn(s, t) Q0 on every wheel."""
    time = np.arange(0.0, (s1 - s0) / speed, 1.0 / fs)
    s = s0 + speed * time
    q = np.full((time.size, 8), Q0)
    y = np.repeat((yq_fn(s, time) * Q0)[:, None], 8, axis=1)
    sum_y = y[:, 0::2] + y[:, 1::2]
    return Wagon(time, s, q, y, sum_y, np.full(8, Q0))


def _noisy_wagon() -> Wagon:
    """A record with content at every frequency and in every column: every processing setting
    changes its outputs."""
    rng = np.random.default_rng(7)
    w = _wagon(lambda s, t: 0.3 + 0.05 * np.sin(2 * np.pi * s / 37.0))
    n = w.time.size
    w.Q = Q0 * (1.0 + 0.1 * rng.standard_normal((n, 8)))
    w.Y = w.Y + 0.1 * Q0 * rng.standard_normal((n, 8))
    w.sum_Y = w.Y[:, 0::2] + w.Y[:, 1::2]
    return w


WINDOW = Window(110.0, 690.0)
TRACK = MiniTrack(800.0, (200.0, 600.0))  # its window with a 10 m margin is [190, 610] m


def _box_gain(window_m: float, wavelength_m: float) -> float:
    """Response of a box mean of length window_m to a sinusoid of wavelength_m."""
    x = math.pi * window_m / wavelength_m
    return math.sin(x) / x


def _filter_gain(freq_hz: float, cutoff_hz: float, order: int, fs_hz: float) -> float:
    """Forward-backward digital Butterworth: its squared magnitude, 1 / (1 + r^(2 order)) with
    r = tan(pi f / fs) / tan(pi fc / fs) (the bilinear transform prewarped at the cut-off)."""
    r = math.tan(math.pi * freq_hz / fs_hz) / math.tan(math.pi * cutoff_hz / fs_hz)
    return 1.0 / (1.0 + r ** (2 * order))


def _interp_gain(freq_hz: float, fs_hz: float) -> float:
    """The sliding mean reads the record linearly interpolated between samples: a triangle
    kernel, whose response to a sampled tone is sinc^2(f / fs)."""
    x = math.pi * freq_hz / fs_hz
    return (math.sin(x) / x) ** 2


# A 30 Hz tone on Y/Q at 300 m/s: a 10 m wavelength, which the 2 m mean keeps (gain
# sin(0.2 pi)/(0.2 pi) = 0.935) and the 0.5 m grid samples at its crests (s = 102.5 + 10 k m), so
# the percentile-max is 0.3 + 0.1 x filter gain x box gain x interpolation gain. 2 kHz samples
# keep the interpolation gain near 1 (0.9993); the window stays 100 m (0.33 s) inside the record,
# clear of the filter's end transients.
TONE_HZ, TONE_SPEED, TONE_FS = 30.0, 300.0, 2000.0
TONE_WINDOW = Window(200.0, 600.0)


def _tone_wagon() -> Wagon:
    return _wagon(
        lambda s, t: 0.3 + 0.1 * np.sin(2 * np.pi * TONE_HZ * t), speed=TONE_SPEED, fs=TONE_FS
    )


def _tone_output(cutoff_hz: float | None, order: int = 4, window_m: float = 2.0) -> float:
    gain = _box_gain(window_m, TONE_SPEED / TONE_HZ) * _interp_gain(TONE_HZ, TONE_FS)
    if cutoff_hz is not None:
        gain *= _filter_gain(TONE_HZ, cutoff_hz, order, TONE_FS)
    return 0.3 + 0.1 * gain


# --------------------------------------------------------------------------- the default spec
def test_default_spec_gives_the_module_outputs_bit_for_bit_on_a_wagon_run() -> None:
    import railtwin

    track = railtwin.Track.single_curve(300.0, 0.1, 0.001, 40.0, tangent_length=60.0)
    window = chain.DEFAULT_SPEC.window(track)
    run = railtwin.wagon.simulate(
        railtwin.Wagon.paper_default(),
        track,
        15.0,
        front_force=-50e3,
        rear_force=-50e3,
        s_start=max(0.0, window.start_m - 30.0),
        s_end=window.end_m,
        record_from=window.start_m,
    )
    assert run.status == "ok", run.status_reason
    default = chain.safety_outputs(run, track)
    assert default == en14363.safety_outputs(run, track=track)  # ==: bit for bit
    assert chain.safety_outputs(run, track, chain.FeatureSpec()) == default
    # another cut-off in the spec changes the outputs of the same run (5 Hz removes part of
    # the wheel-rail force content the default 20 Hz keeps)
    other = chain.safety_outputs(run, track, dataclasses.replace(chain.DEFAULT_SPEC, cutoff_hz=5.0))
    assert other == en14363.safety_outputs(run, track=track, cutoff_hz=5.0)
    change = max(abs(other[k] / default[k] - 1.0) for k in OUTPUT_COLUMNS if default[k] != 0.0)
    assert change > 1e-4


def test_default_spec_gives_the_module_outputs_bit_for_bit_on_a_synthetic_record() -> None:
    w = _noisy_wagon()
    assert chain.safety_outputs(w, TRACK) == en14363.safety_outputs(w, track=TRACK)
    explicit = en14363.safety_outputs(
        w,
        track=TRACK,
        step_m=en14363.GRID_STEP_M,
        cutoff_hz=en14363.CUTOFF_HZ,
        filter_order=en14363.FILTER_ORDER,
        sliding_window_m=en14363.SLIDING_WINDOW_M,
        percentiles=en14363.PERCENTILES,
    )
    assert explicit == en14363.safety_outputs(w, track=TRACK)


@pytest.mark.parametrize(
    ("setting", "value", "argument"),
    [
        ("cutoff_hz", 8.0, "cutoff_hz"),
        ("filter_order", 8, "filter_order"),
        ("sliding_window_m", 5.0, "sliding_window_m"),
        ("percentiles", (5.0, 95.0), "percentiles"),
        ("grid_step_m", 0.25, "step_m"),
        ("window_margin_m", 10.0, None),
    ],
)
def test_every_setting_of_the_spec_reaches_the_outputs(setting, value, argument) -> None:
    w = _noisy_wagon()
    spec = dataclasses.replace(chain.DEFAULT_SPEC, **{setting: value})
    got = chain.safety_outputs(w, TRACK, spec)
    kwargs = {} if argument is None else {argument: value}
    assert got == en14363.safety_outputs(w, window=spec.window(TRACK), **kwargs)
    default = chain.safety_outputs(w, TRACK)
    assert all(got[k] != default[k] for k in OUTPUT_COLUMNS), setting


def test_wagon_outputs_pass_the_spec_on(monkeypatch) -> None:
    # the chain's MB run replaced by the synthetic record: wagon_outputs must process it with
    # the spec it was given
    w = _noisy_wagon()
    monkeypatch.setattr(chain, "wagon_run", lambda *args, **kwargs: w)
    spec = dataclasses.replace(chain.DEFAULT_SPEC, cutoff_hz=8.0, percentiles=(1.0, 99.0))
    _, outputs = chain.wagon_outputs(None, TRACK, 1, 15.0, spec)
    assert outputs == chain.safety_outputs(w, TRACK, spec)
    assert outputs != chain.safety_outputs(w, TRACK)


# --------------------------------------------------------------------------- closed forms
def test_cutoff_keeps_or_removes_a_30hz_component() -> None:
    w = _tone_wagon()
    out = {c: en14363.safety_outputs(w, window=TONE_WINDOW, cutoff_hz=c)["YQ_11"] for c in (20, 45)}
    assert out[20] == pytest.approx(_tone_output(20.0), abs=1e-5)
    assert out[20] < 0.304  # 30 Hz is above a 20 Hz cut-off: 4 % of it left
    assert out[45] == pytest.approx(_tone_output(45.0), abs=1e-5)
    assert out[45] > 0.389  # 30 Hz is below a 45 Hz cut-off: 96 % of it kept
    # the same through the spec (its window [190, 610] m holds crests too)
    spec = dataclasses.replace(chain.DEFAULT_SPEC, cutoff_hz=45.0)
    assert chain.safety_outputs(w, TRACK, spec)["YQ_11"] == pytest.approx(out[45], abs=1e-5)
    assert chain.safety_outputs(w, TRACK)["YQ_11"] == pytest.approx(out[20], abs=1e-5)


def test_filter_order_sets_the_attenuation() -> None:
    # the 30 Hz tone against a 25 Hz cut-off: gain 1/(1 + 1.2^(2n)), 0.19 at n = 4 and 0.05 at
    # n = 8 (forward-backward)
    w = _tone_wagon()
    for order in (4, 8):
        got = en14363.safety_outputs(w, window=TONE_WINDOW, cutoff_hz=25.0, filter_order=order)
        assert got["YQ_11"] == pytest.approx(_tone_output(25.0, order), abs=1e-5), order


def test_cutoff_at_or_above_nyquist_leaves_the_record_unfiltered() -> None:
    # fs = 2 kHz: a cut-off of half of it or more has nothing to remove (as in the feature
    # kernel), so the 30 Hz tone passes whole and only the sliding mean acts. Half the sample
    # rate exactly as the outputs measure it (1 / median step; 2 kHz to within rounding).
    w = _tone_wagon()
    nyquist = 0.5 / float(np.median(np.diff(w.time)))
    at_nyquist = en14363.safety_outputs(w, window=TONE_WINDOW, cutoff_hz=nyquist)
    assert at_nyquist == en14363.safety_outputs(w, window=TONE_WINDOW, cutoff_hz=1e6)
    assert at_nyquist["YQ_11"] == pytest.approx(_tone_output(None), abs=1e-6)
    np.testing.assert_array_equal(en14363.lowpass(w.Y, TONE_FS, 0.5 * TONE_FS), w.Y)
    below = en14363.safety_outputs(w, window=TONE_WINDOW, cutoff_hz=0.99 * nyquist)
    assert below != at_nyquist


def test_sliding_window_sets_the_gain_on_a_tone() -> None:
    # a 5 m box over the 10 m wavelength: gain sin(pi/2)/(pi/2) = 0.637 against 0.935 for 2 m
    w = _tone_wagon()
    got = en14363.safety_outputs(w, window=TONE_WINDOW, sliding_window_m=5.0)
    assert got["YQ_11"] == pytest.approx(_tone_output(20.0, window_m=5.0), abs=1e-5)


def test_sliding_window_sets_the_mean_of_a_short_plateau() -> None:
    # Y/Q = 0.1 with a 1 m plateau of 0.5 at s = [400.25, 401.25] m: a box of w >= 1 m that
    # holds it averages 0.1 + 0.4 (1 m / w); 0.3 for 2 m, 0.18 for 5 m. The grid points whose
    # box holds the plateau have 0.25 m or more between box and plateau ends; at 1 m/s that is
    # 0.25 s, five periods of the 20 Hz filter, whose step response has settled by then.
    w = _wagon(
        lambda s, t: np.where((s >= 400.25) & (s <= 401.25), 0.5, 0.1),
        speed=1.0,
        s0=300.0,
        s1=500.0,
    )
    window = Window(310.0, 490.0)
    for length, want in ((2.0, 0.3), (5.0, 0.18)):
        got = en14363.safety_outputs(w, window=window, sliding_window_m=length)
        assert got["YQ_11"] == pytest.approx(want, abs=1e-3), length


def test_sliding_mean_of_a_ramp_does_not_depend_on_the_window() -> None:
    # the mean of a linear signal over a centred box is its centre value, whatever the box
    # length (the record runs 10 m past the assessment window, more than half of either box)
    w = _wagon(lambda s, t: 0.1 + 0.6 * (s - 110.0) / 580.0)
    two = en14363.safety_outputs(w, window=WINDOW)
    five = en14363.safety_outputs(w, window=WINDOW, sliding_window_m=5.0)
    assert two["YQ_11"] == pytest.approx(0.1 + 0.6 * 0.9985, rel=1e-9)
    assert five["YQ_11"] == pytest.approx(two["YQ_11"], rel=1e-9)


def test_sliding_window_sets_the_slack_at_the_record_ends() -> None:
    # half the sliding window of slack at each end of the assessment window: a record that
    # stops 2 m short of it is accepted with a 5 m window (2.5 m slack), refused with 2 m
    w = _wagon(lambda s, t: np.full_like(s, 0.2))
    short = Window(110.0, w.s[-1] + 2.0)
    with pytest.raises(InvalidInputError, match="shorter than the assessment window"):
        en14363.safety_outputs(w, window=short)
    got = en14363.safety_outputs(w, window=short, sliding_window_m=5.0)
    assert got["YQ_11"] == pytest.approx(0.2, rel=1e-9)


@pytest.mark.parametrize(
    ("percentiles", "want"),
    [
        ((0.15, 99.85), 0.1 + 0.6 * 0.9985),
        ((5.0, 95.0), 0.1 + 0.6 * 0.95),
        ((0.0, 50.0), 0.4),
    ],
)
def test_percentiles_of_a_ramp(percentiles, want) -> None:
    # Y/Q rises linearly from 0.1 to 0.7 over the window, so on the uniform grid the p %
    # percentile (linear between order statistics) is exactly 0.1 + 0.6 p / 100; the filter and
    # the box mean leave a linear signal unchanged
    w = _wagon(lambda s, t: 0.1 + 0.6 * (s - 110.0) / 580.0)
    got = en14363.safety_outputs(w, window=WINDOW, percentiles=percentiles)
    assert got["YQ_11"] == pytest.approx(want, rel=1e-9)
    assert got["sumY_1_N"] == pytest.approx(2.0 * want * Q0, rel=1e-9)
    spec = dataclasses.replace(chain.DEFAULT_SPEC, percentiles=percentiles, window_margin_m=0.0)
    ramp_track = MiniTrack(800.0, (WINDOW.start_m, WINDOW.end_m))  # its window is WINDOW
    assert chain.safety_outputs(w, ramp_track, spec)["YQ_11"] == pytest.approx(want, rel=1e-9)


def test_percentile_max_takes_the_larger_magnitude_of_the_given_percentiles() -> None:
    k = np.arange(-600.0, 401.0)  # -600 .. 400 m: P5 = -550, P95 = 350
    assert en14363.percentile_max(k, percentiles=(5.0, 95.0)) == pytest.approx(550.0)
    assert en14363.percentile_max(-k, percentiles=(5.0, 95.0)) == pytest.approx(550.0)
    # P50 = -100, P60 = 0: the low one is the larger magnitude
    assert en14363.percentile_max(k, percentiles=(50.0, 60.0)) == pytest.approx(100.0)
    assert en14363.percentile_max(k) == en14363.percentile_max(k, percentiles=(0.15, 99.85))


# --------------------------------------------------------------------------- bad settings
BAD = [
    ("cutoff_hz", 0.0, "cutoff_hz"),
    ("cutoff_hz", -20.0, "cutoff_hz"),
    ("cutoff_hz", math.nan, "cutoff_hz"),
    ("cutoff_hz", math.inf, "cutoff_hz"),
    ("cutoff_hz", "20", "cutoff_hz"),
    ("filter_order", 3, "order"),
    ("filter_order", 0, "order"),
    ("filter_order", -4, "order"),
    ("filter_order", 4.0, "order"),
    ("filter_order", True, "order"),
    ("sliding_window_m", 0.0, "sliding window"),
    ("sliding_window_m", -2.0, "sliding window"),
    ("sliding_window_m", math.nan, "sliding window"),
    ("percentiles", (5.0, 5.0), "percentiles"),
    ("percentiles", (95.0, 5.0), "percentiles"),
    ("percentiles", (-1.0, 99.0), "percentiles"),
    ("percentiles", (1.0, 101.0), "percentiles"),
    ("percentiles", (math.nan, 99.0), "percentiles"),
    ("percentiles", (99.0,), "percentiles"),
    ("percentiles", 99.0, "percentiles"),
]


@pytest.mark.parametrize(("name", "value", "match"), BAD)
def test_bad_settings_are_clear_errors(name, value, match) -> None:
    w = _wagon(lambda s, t: np.full_like(s, 0.2))
    with pytest.raises(InvalidInputError, match=match):
        en14363.safety_outputs(w, window=WINDOW, **{name: value})
    # the spec refuses the same values before any record is processed
    with pytest.raises(InvalidInputError, match=name):
        dataclasses.replace(chain.DEFAULT_SPEC, **{name: value})


def test_bad_settings_of_the_helpers_are_clear_errors() -> None:
    x = np.ones((200, 2))
    for kwargs in ({"cutoff_hz": 0.0}, {"cutoff_hz": math.nan}, {"order": 5}, {"order": 2.5}):
        with pytest.raises(InvalidInputError):
            en14363.lowpass(x, 200.0, **kwargs)
    for p in ((10.0, 10.0), (0.0, 100.1), (-0.1, 50.0)):
        with pytest.raises(InvalidInputError, match="percentiles"):
            en14363.percentile_max(x, percentiles=p)
    with pytest.raises(InvalidInputError, match="sliding window"):
        en14363.check_coverage(np.linspace(0.0, 10.0, 11), Window(1.0, 9.0), window_m=0.0)
