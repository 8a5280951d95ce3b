"""The digital twin on a real LTD run with a small synthetic model folder: predictions for every
wagon equal the model's own, inputs outside the training data are flagged, and the EN 14363
verdict follows the limits."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

railtwin = pytest.importorskip("railtwin._core") and __import__("railtwin")

from railtwin.chain import FeatureSpec
from railtwin.columns import FEATURE_COLUMNS, OUTPUT_COLUMNS
from railtwin.constants import GRAVITY_MPS2
from railtwin.features import features_all
from railtwin.surrogate import MultiOutputSurrogate
from railtwin.twin import DigitalTwin


@pytest.fixture(scope="module")
def run():
    track = railtwin.Track.single_curve(600.0, 0.10, 0.001, 200.0, 0.005)
    ltd = railtwin.ltd.simulate(railtwin.Consist.paper_default(), track, 20.0)
    return ltd, track, features_all(ltd, track)


def _linear_truth(x: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """A smooth known map from the 9 features to 20 outputs of realistic size."""
    z = (x - lo) / np.where(hi > lo, hi - lo, 1.0)
    # Depends on the four coupler-force features only (the others are constant along one run).
    w = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.4, 0.3, 0.2, 0.1])
    base = z @ w
    y = np.empty((len(x), len(OUTPUT_COLUMNS)))
    for j, name in enumerate(OUTPUT_COLUMNS):
        scale = 20e3 if name.startswith("sumY") else 0.1
        y[:, j] = scale * (1.0 + 0.2 * base + 0.01 * j)
    return y


@pytest.fixture(scope="module")
def model_dir(run, tmp_path_factory):
    """Trained on a box around the first 12 wagons' features: wagons far to the rear carry much
    smaller coupler forces and lie outside it."""
    _, _, feats = run
    inner = feats.loc[1:12, list(FEATURE_COLUMNS)].to_numpy()
    lo, hi = inner.min(axis=0), inner.max(axis=0)
    span = np.where(hi > lo, hi - lo, np.abs(lo) * 0.1 + 1e-3)
    lo, hi = lo - 0.25 * span, hi + 0.25 * span
    rng = np.random.default_rng(0)
    x = lo + rng.random((400, len(FEATURE_COLUMNS))) * (hi - lo)
    y = _linear_truth(x, lo, hi)
    model = MultiOutputSurrogate("lssvm", n_trials=6, seed=0).fit(
        pd.DataFrame(x, columns=FEATURE_COLUMNS), pd.DataFrame(y, columns=OUTPUT_COLUMNS)
    )
    path = tmp_path_factory.mktemp("models") / "lssvm"
    model.save(path, feature_spec=FeatureSpec())
    return path, lo, hi


def test_predictions_for_every_wagon(run, model_dir):
    ltd, track, feats = run
    path, lo, hi = model_dir
    twin = DigitalTwin.load(path)
    table = twin.assess(ltd, track).table()
    assert list(table.index) == list(range(1, ltd.n_vehicles))
    # The twin's predictions are the model's predictions on the wagons' features ...
    direct = MultiOutputSurrogate.load(path).predict(feats)
    np.testing.assert_allclose(table[list(OUTPUT_COLUMNS)].to_numpy(), direct, rtol=1e-12)
    # ... and inside the training box they match the known map closely.
    inside = ~table["extrapolated"].to_numpy()
    assert inside.sum() >= 8
    truth = _linear_truth(feats[list(FEATURE_COLUMNS)].to_numpy(), lo, hi)
    err = np.abs(table[list(OUTPUT_COLUMNS)].to_numpy() - truth)[inside]
    assert np.all(err <= 0.05 * np.abs(truth[inside]))


def test_extrapolation_is_flagged(run, model_dir):
    ltd, track, _ = run
    twin = DigitalTwin.load(model_dir[0])
    table = twin.assess(ltd, track).table()
    # The last wagon has no rear coupler force and tiny front forces: outside the training box.
    assert bool(table.loc[ltd.n_vehicles - 1, "extrapolated"])
    assert not bool(table.loc[ltd.n_vehicles - 1, "in_range_front_force_median_N"])
    assert bool(table.loc[ltd.n_vehicles - 1, "in_range_radius_m"])
    # Wagons whose features lie inside every training range and near the samples are not flagged.
    assert not table.loc[2:11, "extrapolated"].any()
    assert (table["training_distance"] >= 0).all()


def test_verdict_follows_limits(run, model_dir):
    ltd, track, _ = run
    twin = DigitalTwin.load(model_dir[0])
    table = twin.assess(ltd, track).table()
    lim = railtwin.en14363.limits(90e3 * GRAVITY_MPS2 / 4, radius_m=600.0)
    for name in OUTPUT_COLUMNS:
        util = table[name].abs() / lim[name].value
        np.testing.assert_allclose(table[f"util_{name}"], util)
        np.testing.assert_array_equal(table[f"exceeded_{name}"], util > 1.0)
    assert (table["n_exceeded"] == 0).all()  # Y/Q ~ 0.1, ΣY ~ 20 kN: far below the limits
    assert set(twin.last_timings) == {"features_s", "predict_s", "limits_s", "total_s"}


def test_foreign_model_inputs_are_refused(tmp_path):
    x = np.random.default_rng(1).random((30, 3))
    model = MultiOutputSurrogate("lssvm", n_trials=2).fit(
        x, x[:, :1] * 2.0, input_names=["a", "b", "c"], output_names=["y"]
    )
    model.save(tmp_path / "m")
    with pytest.raises(railtwin.InvalidInputError, match="features"):
        DigitalTwin.load(tmp_path / "m")


def test_exceedance_probability_and_band():
    from railtwin.twin import exceedance_probability, utilisation_band
    from scipy.stats import norm

    mean = np.array([[0.5, -0.5, 1.0, 0.0, 2.0]])
    std = np.array([[0.1, 0.1, 0.2, 0.5, 0.0]])
    p = exceedance_probability(mean, std, 0.6)
    sd = np.where(std > 0, std, 1.0)  # (the zero-std case is checked on its own below)
    want = norm.sf(0.6, mean, sd) + norm.cdf(-0.6, mean, sd)
    np.testing.assert_allclose(p[0, :4], want[0, :4], rtol=1e-12)
    assert p[0, 0] == pytest.approx(p[0, 1])  # |y|: the sign does not matter
    assert p[0, 4] == 1.0  # a sure value above the limit
    lo, hi = utilisation_band(mean, std, 0.6, level=0.9)
    z = norm.ppf(0.95)
    assert hi[0, 0] == pytest.approx((0.5 + z * 0.1) / 0.6)
    assert lo[0, 0] == pytest.approx((0.5 - z * 0.1) / 0.6)
    assert lo[0, 1] == pytest.approx(lo[0, 0]) and hi[0, 1] == pytest.approx(hi[0, 0])
    assert lo[0, 3] == 0.0  # an interval around zero starts at zero utilisation


def _table_checks(table, model, feats, axle_load_n):
    _, std = model.predict(feats, return_std=True)
    got = table[[f"std_{c}" for c in OUTPUT_COLUMNS]].to_numpy()
    # the GP's std from the native engine rounds var = c + s - q (q ~ c) its own way
    # (tests/test_twin_ard_kernel.py); a residual std is copied
    np.testing.assert_allclose(
        got, std, rtol=1e-6 if table.attrs["std_kind"] == "predictive" else 1e-12
    )
    lim = railtwin.en14363.limits(axle_load_n, radius_m=600.0)
    from railtwin.twin import exceedance_probability

    for j, name in enumerate(OUTPUT_COLUMNS):
        # the probability of the table's own mean and std
        p = exceedance_probability(table[name], got[:, j], lim[name].value)
        np.testing.assert_allclose(table[f"p_exceed_{name}"], p, rtol=1e-12, atol=1e-300)
    p_all = table[[f"p_exceed_{c}" for c in OUTPUT_COLUMNS]].to_numpy()
    np.testing.assert_allclose(table["max_p_exceed"], p_all.max(axis=1))
    assert list(table["riskiest_output"]) == [OUTPUT_COLUMNS[i] for i in p_all.argmax(axis=1)]
    assert table.attrs["limits"]["YQ_11"] == pytest.approx(lim["YQ_11"].value)


def test_probabilities_with_the_residual_std(run, model_dir):
    ltd, track, feats = run
    twin = DigitalTwin.load(model_dir[0])
    table = twin.assess(ltd, track).table()
    assert table.attrs["std_kind"] == "residual"
    _table_checks(table, twin.surrogate, feats, 90e3 * GRAVITY_MPS2 / 4)
    # far below the limits: (practically) no risk
    assert (table["max_p_exceed"] < 1e-6).all()
    # a lower axle load lowers the ΣY limit; with it the probability rises for every wagon
    low = twin.assess(ltd, track, axle_load_n=20e3).table()
    assert (low["p_exceed_sumY_1_N"] >= table["p_exceed_sumY_1_N"]).all()


def test_gp_twin_is_less_sure_outside_its_training_data(run, tmp_path):
    _, _, feats = run
    inner = feats.loc[1:12, list(FEATURE_COLUMNS)].to_numpy()
    lo, hi = inner.min(axis=0), inner.max(axis=0)
    span = np.where(hi > lo, hi - lo, np.abs(lo) * 0.1 + 1e-3)
    lo, hi = lo - 0.25 * span, hi + 0.25 * span
    rng = np.random.default_rng(3)
    x = lo + rng.random((150, len(FEATURE_COLUMNS))) * (hi - lo)
    y = _linear_truth(x, lo, hi) * (1 + 0.02 * rng.normal(size=(150, len(OUTPUT_COLUMNS))))
    model = MultiOutputSurrogate("gp", seed=0).fit(
        pd.DataFrame(x, columns=FEATURE_COLUMNS), pd.DataFrame(y, columns=OUTPUT_COLUMNS)
    )
    model.save(tmp_path / "gp", feature_spec=FeatureSpec())
    ltd, track, feats = run
    table = DigitalTwin.load(tmp_path / "gp").assess(ltd, track).table()
    assert table.attrs["std_kind"] == "predictive"
    _table_checks(table, model, feats, 90e3 * GRAVITY_MPS2 / 4)
    last = ltd.n_vehicles - 1
    assert bool(table.loc[last, "extrapolated"])  # the flag stays beside the std
    # the truth is linear, so the length scales are long and the std grows slowly; a constant
    # (residual) std would fail this
    for name in ("YQ_11", "sumY_1_N"):
        assert table.loc[last, f"std_{name}"] > 1.1 * table.loc[2:11, f"std_{name}"].max()


def test_a_run_is_assessed_only_with_its_own_track(run, model_dir):
    ltd, _, _ = run
    twin = DigitalTwin.load(model_dir[0])
    other = railtwin.Track.single_curve(400.0, 0.10, 0.001, 200.0, 0.005)
    with pytest.raises(railtwin.InvalidInputError, match="another track"):
        twin.assess(ltd, other)
    # the same line built again is the same track; without one the run's own is used
    same = railtwin.Track.single_curve(600.0, 0.10, 0.001, 200.0, 0.005)
    pd.testing.assert_frame_equal(twin.assess(ltd, same).table(), twin.assess(ltd).table())
    assert twin.assess(ltd).table()["radius_m"].eq(600.0).all()


def test_one_pass_prediction_and_flags_equal_the_separate_calls(run, model_dir):
    # the twin's one-pass call (distances from the kernel's own squared distances for LS-SVM)
    # gives the same numbers as predict, out_of_range and the k-d tree's distance_to_training
    _, _, feats = run
    model = MultiOutputSurrogate.load(model_dir[0])
    x = feats[list(FEATURE_COLUMNS)].to_numpy()
    mean, std, outside, dist = model.predict_with_flags(x)
    want_mean, want_std = model.predict(x, return_std=True)
    np.testing.assert_array_equal(mean, want_mean)
    np.testing.assert_array_equal(std, want_std)
    np.testing.assert_array_equal(outside, model.out_of_range(x))
    np.testing.assert_allclose(dist, model.distance_to_training(x), rtol=1e-9, atol=1e-7)
    assert dist.max() > 0.5  # the rear wagons lie well outside the box: the check has teeth


def _assess_in_worker(twin: DigitalTwin, track):
    """An LTD run on `track` and its assessment in another process (the twin and the track
    travel there, the assessment back)."""
    ltd = railtwin.ltd.simulate(railtwin.Consist.paper_default(), track, 20.0)
    return twin.assess(ltd, track)


def test_a_twin_travels_to_another_process(run, model_dir):
    """A twin pickles (for a process pool or a Dask worker) without its compiled kernel and
    what it kept from the last runs, and assesses there exactly as here."""
    import concurrent.futures
    import multiprocessing
    import pickle

    ltd, track, _ = run
    twin = DigitalTwin.load(model_dir[0])
    here = twin.assess(ltd, track)
    copy = pickle.loads(pickle.dumps(twin))
    assert copy.engine == twin.engine == "native"
    assert copy._plan_of is None and copy._kernel is not twin._kernel
    there = copy.assess(ltd, track)
    for name in ("features", "prediction", "std", "p_exceed", "limits"):
        a, b = getattr(here, name), getattr(there, name)
        assert np.array_equal(a.view(np.uint8), b.view(np.uint8)), name  # the same bits
    assert not there.limits.flags.writeable  # made anew, read-only as in this process
    ctx = multiprocessing.get_context("fork")
    with concurrent.futures.ProcessPoolExecutor(1, mp_context=ctx) as pool:
        far = pool.submit(_assess_in_worker, twin, track).result(timeout=120)
    for name in ("features", "prediction", "std", "p_exceed", "exceeded", "extrapolated"):
        a, b = getattr(here, name), getattr(far, name)
        assert np.array_equal(a.view(np.uint8), b.view(np.uint8)), name
    pd.testing.assert_frame_equal(far.table(), here.table())
