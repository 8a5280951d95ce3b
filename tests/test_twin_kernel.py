"""The twin's one-call engine (railtwin._core.TwinKernel): for the LS-SVM and the SVR, with the
paper's and the physics inputs, it returns what the numpy chain returns (features bit for bit,
predictions to rounding, the same flags and verdict); the LTD run's own record is not checked a
second time, any other record is; bad inputs are refused."""

from __future__ import annotations

import dataclasses

import numpy as np
import pandas as pd
import pytest

railtwin = pytest.importorskip("railtwin._core") and __import__("railtwin")

from railtwin import features as feat
from railtwin.chain import FeatureSpec, feature_matrix
from railtwin.columns import FEATURE_COLUMNS, OUTPUT_COLUMNS
from railtwin.constants import GRAVITY_MPS2
from railtwin.errors import InvalidInputError
from railtwin.surrogate import MultiOutputSurrogate
from railtwin.twin import DigitalTwin

TRACK = railtwin.Track.single_curve(600.0, 0.10, 0.001, 200.0, 0.005)


@pytest.fixture(scope="module")
def run():
    ltd = railtwin.ltd.simulate(railtwin.Consist.paper_default(), TRACK, 20.0)
    return ltd, feature_matrix(ltd, TRACK)


def _fit(method: str, inputs: str, feats: np.ndarray, tmp_path_factory) -> DigitalTwin:
    """A small model around the run's features, saved and loaded like `railtwin fit`'s."""
    lo, hi = feats.min(axis=0), feats.max(axis=0)
    span = np.where(hi > lo, hi - lo, np.abs(lo) * 0.1 + 1e-3)
    lo, hi = lo - 0.3 * span, hi + 0.3 * span
    rng = np.random.default_rng(1)
    x = lo + rng.random((160, len(FEATURE_COLUMNS))) * (hi - lo)
    z = (x - lo) / (hi - lo)
    y = np.column_stack([np.sin(3 * z[:, 5 + j % 4]) + 0.1 * j for j in range(len(OUTPUT_COLUMNS))])
    model = MultiOutputSurrogate(method, inputs=inputs, n_trials=4, seed=0).fit(
        pd.DataFrame(x, columns=FEATURE_COLUMNS), pd.DataFrame(y, columns=OUTPUT_COLUMNS)
    )
    path = tmp_path_factory.mktemp(f"{method}-{inputs}")
    model.save(path, feature_spec=FeatureSpec().with_inputs(inputs))
    return DigitalTwin.load(path)


@pytest.mark.parametrize(("method", "inputs"), [("lssvm", "paper"), ("svr", "physics")])
def test_the_native_engine_equals_the_numpy_chain(run, method, inputs, tmp_path_factory):
    ltd, feats = run
    twin = _fit(method, inputs, feats, tmp_path_factory)
    assert twin.engine == "native"
    fast = twin.assess(ltd, TRACK)
    kernel, twin._kernel = twin._kernel, None  # the same twin on the numpy path
    try:
        slow = twin.assess(ltd, TRACK)
    finally:
        twin._kernel = kernel
    np.testing.assert_array_equal(fast.features, slow.features)
    np.testing.assert_array_equal(fast.features, feats)
    scale = np.abs(slow.prediction).max(axis=0)
    np.testing.assert_allclose(fast.prediction, slow.prediction, rtol=0, atol=1e-10 * scale.max())
    np.testing.assert_array_equal(fast.std, slow.std)
    np.testing.assert_allclose(fast.utilisation, slow.utilisation, rtol=1e-9)
    np.testing.assert_allclose(fast.p_exceed, slow.p_exceed, rtol=1e-9, atol=1e-300)
    np.testing.assert_allclose(fast.training_distance, slow.training_distance, rtol=1e-9)
    for name in ("exceeded", "in_range", "extrapolated"):
        np.testing.assert_array_equal(getattr(fast, name), getattr(slow, name))
    np.testing.assert_array_equal(fast.limits, slow.limits)
    # and the table is built from the same arrays
    assert fast.table()[list(OUTPUT_COLUMNS)].to_numpy().tolist() == fast.prediction.tolist()


def test_a_matern_gp_stays_on_the_numpy_path(run, tmp_path):
    """(the RBF GP has its own native engine: tests/test_twin_ard_kernel.py)"""
    _, feats = run
    rng = np.random.default_rng(2)
    x = feats.min(axis=0) + rng.random((40, 9)) * (np.ptp(feats, axis=0) + 1.0)
    y = rng.normal(size=(40, len(OUTPUT_COLUMNS)))
    model = MultiOutputSurrogate("gp", kernel="matern52", n_restarts=0).fit(
        pd.DataFrame(x, columns=FEATURE_COLUMNS), pd.DataFrame(y, columns=OUTPUT_COLUMNS)
    )
    assert DigitalTwin(model, spec=FeatureSpec()).engine == "python"


def test_the_run_record_is_checked_once(run, monkeypatch):
    """The LTD core verified its own record while recording it: the kernel is told to skip its
    check for that record, and to check a copy (which could have been edited) in full."""
    ltd, feats = run
    assert ltd.record_verified
    assert not ltd.position.flags.writeable
    seen = []
    kernel = feat._native()

    def spy(*args, **kwargs):
        seen.append(kwargs["check"])
        return kernel(*args, **kwargs)

    monkeypatch.setattr(feat, "_native", lambda: spy)
    copy = dataclasses.replace(ltd, position=ltd.position.copy())
    assert not copy.record_verified
    np.testing.assert_array_equal(feature_matrix(ltd, TRACK), feats)
    np.testing.assert_array_equal(feature_matrix(copy, TRACK), feats)
    assert seen == [False, True]


def test_an_edited_record_is_refused_by_the_native_engine(run, tmp_path_factory):
    ltd, feats = run
    twin = _fit("lssvm", "paper", feats, tmp_path_factory)
    position = ltd.position.copy()
    position[3000, 4] = np.nan
    with pytest.raises(InvalidInputError, match="NaN"):
        twin.assess(dataclasses.replace(ltd, position=position), TRACK)
    position = ltd.position.copy()
    position[3000, 4] = position[2998, 4] - 1.0
    with pytest.raises(InvalidInputError, match="monotonic"):
        twin.assess(dataclasses.replace(ltd, position=position), TRACK)


def test_the_kernel_refuses_bad_inputs(run, tmp_path_factory):
    _, feats = run
    kernel = _fit("lssvm", "paper", feats, tmp_path_factory)._kernel
    x = feats.copy()
    x[2, 6] = np.nan
    with pytest.raises(InvalidInputError, match="NaN"):
        kernel.predict(x)
    with pytest.raises(InvalidInputError, match="shape"):
        kernel.predict(feats[:, :8])
    mean, std, outside, dist = kernel.predict(feats)
    assert mean.shape == std.shape == (len(feats), len(OUTPUT_COLUMNS))
    assert outside.shape == feats.shape and dist.shape == (len(feats),)


def test_a_stalled_run_is_reported_as_a_stall_by_the_native_engine(run, tmp_path_factory):
    from railtwin.errors import SimulationError

    _, feats = run
    twin = _fit("lssvm", "paper", feats, tmp_path_factory)
    steep = railtwin.Track.single_curve(600.0, 0.1, 0.001, 200.0, 0.1)  # 100 per mille
    with pytest.warns(RuntimeWarning):
        ltd = railtwin.ltd.simulate(railtwin.Consist.paper_default(), steep, 20.0)
    assert ltd.stop_reason == "stalled"
    with pytest.raises(SimulationError, match="the train stalled at t = "):
        twin.assess(ltd, steep)


def test_the_axle_load_follows_the_consist_of_each_run(run, tmp_path_factory):
    """The twin keeps the last consist's axle load; a run of another train (lighter wagons)
    between two runs of the first gets its own limits, and the first gets its own back."""
    ltd, feats = run
    twin = _fit("lssvm", "paper", feats, tmp_path_factory)
    light = railtwin.ltd.simulate(railtwin.Consist.freight(wagon_mass=60000.0), TRACK, 20.0)
    radius = float(feats[0, 0])

    def expected(mass_kg: float) -> np.ndarray:
        lim = railtwin.en14363.limits(mass_kg * GRAVITY_MPS2 / 4.0, radius_m=radius)
        return np.array([lim[c].value for c in twin.output_names])

    for result, mass in ((ltd, 90000.0), (light, 60000.0), (ltd, 90000.0)):
        masses = np.asarray(result.consist.masses)[1:]
        assert np.all(masses == mass)
        got = twin.assess(result, TRACK)
        np.testing.assert_allclose(got.limits, expected(mass), rtol=1e-12)
    # an explicit axle load wins over the kept one
    forced = twin.assess(ltd, TRACK, axle_load_n=150e3)
    np.testing.assert_allclose(
        forced.limits,
        [railtwin.en14363.limits(150e3, radius_m=radius)[c].value for c in twin.output_names],
        rtol=1e-12,
    )


def test_last_timings_split_the_native_call(run, tmp_path_factory):
    """The native engine reports the kernel's own split (features, prediction and verdict)
    and the rest of assess, which add up to the total."""
    ltd, feats = run
    twin = _fit("lssvm", "paper", feats, tmp_path_factory)
    assert np.isnan(twin._kernel.last_timings).all()  # before any call
    twin.assess(ltd, TRACK)
    t = twin.last_timings
    assert set(t) == {"features_s", "predict_s", "limits_s", "total_s"}
    assert all(np.isfinite(v) and v >= 0.0 for v in t.values())
    assert t["features_s"] > 0.0 and t["predict_s"] > 0.0
    assert t["features_s"] + t["predict_s"] <= t["total_s"]
    assert t["features_s"] + t["predict_s"] + t["limits_s"] == pytest.approx(t["total_s"])


@pytest.mark.parametrize("method", ["lssvm", "svr"])
def test_the_kernels_own_assessment_is_the_one_of_its_arrays(run, method, tmp_path_factory):
    """TwinKernel.assess_into makes the Assessment itself: the same object as the one built
    in Python from TwinKernel.assess's arrays, field for field and bit for bit, frozen, its
    fields in their order."""
    ltd, feats = run
    twin = _fit(method, "paper", feats, tmp_path_factory)
    assert twin._plans
    made = twin.assess(ltd, TRACK)
    twin._plans = False  # the tuple call and the dataclass built in Python
    try:
        built = twin.assess(ltd, TRACK)
    finally:
        twin._plans = True
    assert type(made) is type(built)
    names = [f.name for f in dataclasses.fields(made)]
    assert list(vars(made)) == names
    for name in names:
        a, b = getattr(made, name), getattr(built, name)
        if isinstance(a, np.ndarray):
            assert (
                a.dtype == b.dtype and a.shape == b.shape and a.flags.writeable == b.flags.writeable
            ), name
            np.testing.assert_array_equal(a, b, err_msg=name)
            assert np.array_equal(a.view(np.uint8), b.view(np.uint8)), name  # the same bits
        else:
            assert a == b, name
    assert made.vehicles is built.vehicles  # the shared read-only wagon numbers
    assert made.limits is built.limits  # the kept limits
    with pytest.raises(ValueError, match="read-only"):
        made.limits[0] = 0.0  # shared by the next assessments: nobody may change them
    with pytest.raises(dataclasses.FrozenInstanceError):
        made.std_kind = "x"  # type: ignore[misc]
    pd.testing.assert_frame_equal(made.table(), built.table())


def test_the_plan_is_kept_for_the_same_track_and_train_only(run, tmp_path_factory):
    ltd, feats = run
    twin = _fit("lssvm", "paper", feats, tmp_path_factory)
    twin.assess(ltd, TRACK)
    plan = twin._plan_of[4]
    twin.assess(ltd, TRACK)
    assert twin._plan_of[4] is plan  # the next run of the same train on the same line
    forced = twin.assess(ltd, TRACK, axle_load_n=150e3)
    assert twin._plan_of[4] is not plan and twin._plan_of[2] == 150e3
    radius = float(feats[0, 0])
    want = [railtwin.en14363.limits(150e3, radius_m=radius)[c].value for c in twin.output_names]
    np.testing.assert_allclose(forced.limits, want, rtol=1e-12)
    # another line: its own window, curve and limits (a sharper curve)
    sharp = railtwin.Track.single_curve(400.0, 0.10, 0.001, 200.0, 0.005)
    other = railtwin.ltd.simulate(railtwin.Consist.paper_default(), sharp, 20.0)
    got = twin.assess(other, sharp)
    assert twin._plan_of[0] is sharp
    np.testing.assert_array_equal(got.features, feature_matrix(other, sharp))
    assert got.features[0, 0] == 400.0
    # a consist that is not a frozen Consist may change its masses: its plan is not kept
    twin._plan_of = None
    odd = dataclasses.replace(ltd, consist=type("Masses", (), {"masses": ltd.consist.masses})())
    np.testing.assert_array_equal(twin.assess(odd, TRACK).limits, twin.assess(ltd, TRACK).limits)
    assert twin._plan_of[1] is ltd.consist


def test_a_plan_must_fit_the_assessment_and_the_run(run, tmp_path_factory):
    from railtwin._core import AssessPlan
    from railtwin.twin import Assessment

    ltd, feats = run
    twin = _fit("lssvm", "paper", feats, tmp_path_factory)
    twin.assess(ltd, TRACK)
    plan = twin._plan_of[4]
    geom = twin._geometry(TRACK)
    args = {
        "window": geom.window,
        "curve": geom.curve,
        "curve_row": geom.curve_row,
        "limits": twin.assess(ltd, TRACK).limits,
        "distance_threshold": 1.0,
        "assessment": Assessment,
    }
    with pytest.raises(InvalidInputError, match="the plan's fields lack"):
        AssessPlan(**args, fields={"vehicles": np.arange(1, 19)})
    fields = dict.fromkeys(f.name for f in dataclasses.fields(Assessment))
    fields["vehicles"] = np.arange(1, 5)  # a plan for 4 wagons, a run of 18
    short = AssessPlan(**args, fields=fields)
    with pytest.raises(InvalidInputError, match="4 wagons, the run has 18"):
        twin._kernel.assess_into(short, ltd.time, ltd.position, ltd.coupler_force, False)
    assert twin._kernel.assess_into(
        plan, ltd.time, ltd.position, ltd.coupler_force
    ).features.shape == (18, 9)
