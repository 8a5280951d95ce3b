"""The twin's one-call engine for the ARD models (railtwin._core.ArdTwinKernel): for the GP (with
its predictive std, paper and physics inputs) and the LS-SVM-ARD it returns what the numpy chain
returns (features bit for bit, mean to rounding, the std to the precision of its own formula, the
same flags and verdict); entries whose low-rank std bound is too loose get the exact std; a
Matern GP stays on the numpy chain; bad inputs are refused."""

from __future__ import annotations

import copy
import dataclasses

import numpy as np
import pandas as pd
import pytest

railtwin = pytest.importorskip("railtwin._core") and __import__("railtwin")

from railtwin._core import ArdTwinKernel
from railtwin.chain import FeatureSpec, feature_matrix
from railtwin.columns import FEATURE_COLUMNS, OUTPUT_COLUMNS
from railtwin.errors import InvalidInputError
from railtwin.surrogate import MultiOutputSurrogate
from railtwin.twin import DigitalTwin, _native_ard_kernel

TRACK = railtwin.Track.single_curve(600.0, 0.10, 0.001, 200.0, 0.005)


@pytest.fixture(scope="module")
def run():
    ltd = railtwin.ltd.simulate(railtwin.Consist.paper_default(), TRACK, 20.0)
    return ltd, feature_matrix(ltd, TRACK)


def _data(feats: np.ndarray, n: int) -> tuple[pd.DataFrame, pd.DataFrame]:
    """n samples around the run's features with smooth outputs of differing widths."""
    lo, hi = feats.min(axis=0), feats.max(axis=0)
    span = np.where(hi > lo, hi - lo, np.abs(lo) * 0.1 + 1e-3)
    lo, hi = lo - 0.3 * span, hi + 0.3 * span
    rng = np.random.default_rng(1)
    x = lo + rng.random((n, len(FEATURE_COLUMNS))) * (hi - lo)
    z = (x - lo) / (hi - lo)
    y = np.column_stack(
        [
            np.sin((2 + j % 3) * z[:, 5 + j % 4]) + 0.3 * z[:, j % 5] + 0.02 * rng.normal(size=n)
            for j in range(len(OUTPUT_COLUMNS))
        ]
    )
    return pd.DataFrame(x, columns=FEATURE_COLUMNS), pd.DataFrame(y, columns=OUTPUT_COLUMNS)


_MODELS: dict[tuple[str, str], MultiOutputSurrogate] = {}


def _model(method: str, inputs: str, feats: np.ndarray, tmp_path_factory) -> MultiOutputSurrogate:
    """A small fitted model, saved and loaded like `railtwin fit`'s (kept for the module)."""
    key = (method, inputs)
    if key not in _MODELS:
        x, y = _data(feats, 120)
        kw = {"n_restarts": 0} if method == "gp" else {"n_trials": 4}
        model = MultiOutputSurrogate(method, inputs=inputs, seed=0, **kw).fit(x, y)
        path = tmp_path_factory.mktemp(f"{method}-{inputs}")
        model.save(path, feature_spec=FeatureSpec().with_inputs(inputs))
        _MODELS[key] = MultiOutputSurrogate.load(path)
    return _MODELS[key]


def _both(twin: DigitalTwin, ltd):
    """The assessment by the native engine, then by the numpy chain (the same twin)."""
    fast = twin.assess(ltd, TRACK)
    kernel, twin._kernel = twin._kernel, None
    try:
        slow = twin.assess(ltd, TRACK)
    finally:
        twin._kernel = kernel
    return fast, slow


def _assert_close_to_scale(got: np.ndarray, want: np.ndarray, rel: float) -> None:
    """|got - want| <= rel x the largest |want| of each column."""
    scale = np.abs(want).max(axis=0)
    worst = (np.abs(got - want) / scale).max()
    assert worst <= rel, f"{worst:.3g} of the column scale"


def _assert_same_variance(model: MultiOutputSurrogate, got: np.ndarray, want: np.ndarray):
    """The variances agree to 1e-8 of the prior variance c + s of each output: the rounding
    of q = k*^T (K + s I)^-1 k* (~1e-9 c measured), which var = c + s - q keeps whole."""
    P = model._predictor
    prior = (P.amplitude + P.noise) * model.output_scale_**2
    worst = (np.abs(got**2 - want**2) / prior).max()
    assert worst <= 1e-8, f"{worst:.3g} of the prior variance"


def _long_double_std(model: MultiOutputSurrogate, x: np.ndarray) -> np.ndarray:
    """The GP's low-rank std formula (ARDPredictor._std) in long double with direct
    differences: the value both engines round."""
    P = model._predictor
    Z = model._scaled(x).astype(np.longdouble)
    T = P.X_train.astype(np.longdouble)
    std = np.empty((len(x), P.m))
    for j, o in enumerate(P.outputs):
        d2 = (((Z[:, None, :] - T[None]) / o.length_scale.astype(np.longdouble)) ** 2).sum(-1)
        K = o.amplitude * np.exp(-0.5 * d2)
        V, e = o.std_basis.astype(np.longdouble), o.std_eigenvalues.astype(np.longdouble)
        r = V.shape[1]
        p2 = (K @ V) ** 2
        tail = np.maximum((K * K).sum(1) - p2.sum(1), 0)
        q = (p2 / (e[:r] + o.noise)).sum(1) + tail / (e[r] + o.noise)
        std[:, j] = np.sqrt(np.maximum(o.amplitude + o.noise - q, 0))
    return std * model.output_scale_


@pytest.mark.parametrize(
    ("method", "inputs"), [("gp", "paper"), ("gp", "physics"), ("lssvm-ard", "paper")]
)
def test_the_native_engine_equals_the_numpy_chain(run, method, inputs, tmp_path_factory):
    ltd, feats = run
    model = _model(method, inputs, feats, tmp_path_factory)
    twin = DigitalTwin(model)
    assert twin.engine == "native"
    assert isinstance(twin._kernel, ArdTwinKernel)
    assert twin._kernel.has_std == (method == "gp")
    fast, slow = _both(twin, ltd)
    np.testing.assert_array_equal(fast.features, slow.features)
    np.testing.assert_array_equal(fast.features, feats)
    _assert_close_to_scale(fast.prediction, slow.prediction, 1e-10)
    if method == "gp":
        _assert_same_variance(model, fast.std, slow.std)
        # var = c + s - q cancels (q ~ c, var ~ s): both engines carry the rounding of q, so
        # the std agrees only to ~1e-6 relative, and both are as close to the exact value
        exact = _long_double_std(model, feats)
        err_fast = np.abs(fast.std - exact) / exact
        err_slow = np.abs(slow.std - exact) / exact
        assert err_fast.max() <= 3 * err_slow.max() + 1e-12
    else:
        np.testing.assert_array_equal(fast.std, slow.std)
    np.testing.assert_allclose(fast.utilisation, slow.utilisation, rtol=1e-9)
    # (p_exceed moves with the std, the more the deeper in its tail)
    np.testing.assert_allclose(fast.p_exceed, slow.p_exceed, rtol=1e-4, atol=1e-15)
    np.testing.assert_allclose(fast.training_distance, slow.training_distance, rtol=1e-9)
    for name in ("exceeded", "in_range", "extrapolated"):
        np.testing.assert_array_equal(getattr(fast, name), getattr(slow, name))
    np.testing.assert_array_equal(fast.limits, slow.limits)
    assert fast.std_kind == slow.std_kind


@pytest.mark.parametrize("method", ["gp", "lssvm-ard"])
def test_predict_equals_the_numpy_predictor_over_many_points(run, method, tmp_path_factory):
    """Points across several blocks and passes of blocks, some far outside the training set."""
    _, feats = run
    model = _model(method, "physics", feats, tmp_path_factory)
    kernel = DigitalTwin(model)._kernel
    x, _ = _data(feats, 61)
    x = x.to_numpy().copy()
    x[::7] *= 1.5  # outside the training range
    mean, std, outside, dist, exact = kernel.predict(x)
    want_mean, want_std, want_out, want_dist = model.predict_with_flags(x)
    _assert_close_to_scale(mean, want_mean, 1e-10)
    if method == "gp":
        _assert_same_variance(model, std, want_std)
    else:
        np.testing.assert_array_equal(std, want_std)
    np.testing.assert_array_equal(outside, want_out)
    np.testing.assert_allclose(dist, want_dist, rtol=1e-9)
    assert exact is None  # no loose bound at std_rtol 1e-3 here
    assert outside[::7].any(axis=1).all()


def test_a_loose_bound_gets_the_exact_std(run, tmp_path_factory):
    """With a tolerance of 0 every entry with an unresolved tail is flagged by the kernel and
    filled by Python from the Cholesky factor: the std is then the exact GP std."""
    ltd, feats = run
    model = copy.deepcopy(_model("gp", "paper", feats, tmp_path_factory))
    model.std_rtol = 0.0
    model._finish()
    twin = DigitalTwin(model)
    assert twin.engine == "native"
    _, _, _, _, exact = twin._kernel.predict(feats)
    assert exact is not None and exact.mean() > 0.5
    before = model._predictor.n_exact_rows
    fast, slow = _both(twin, ltd)
    assert model._predictor.n_exact_rows > before
    np.testing.assert_allclose(fast.std, slow.std, rtol=1e-12)
    # the exact GP std, from the GP's own dense solve
    P = model._predictor
    Z = model._scaled(feats)
    for j in (0, 7, 19):
        o = P.outputs[j]
        A = Z / o.length_scale
        B = P.X_train / o.length_scale
        Ks = o.amplitude * np.exp(-0.5 * ((A[:, None, :] - B[None]) ** 2).sum(-1))
        Kt = o.amplitude * np.exp(-0.5 * ((B[:, None, :] - B[None]) ** 2).sum(-1))
        Kt += o.noise * np.eye(len(B))
        var = o.amplitude + o.noise - np.einsum("ij,ji->i", Ks, np.linalg.solve(Kt, Ks.T))
        np.testing.assert_allclose(fast.std[:, j], np.sqrt(var) * model.output_scale_[j], rtol=1e-6)
    # the exceedance probabilities follow the exact std
    np.testing.assert_allclose(fast.p_exceed, slow.p_exceed, rtol=1e-9, atol=1e-300)


def _assert_same_assessment(made, built) -> None:
    """Two assessments field for field and bit for bit."""
    assert type(made) is type(built)
    for f in dataclasses.fields(made):
        a, b = getattr(made, f.name), getattr(built, f.name)
        if isinstance(a, np.ndarray):
            assert a.dtype == b.dtype and a.shape == b.shape, f.name
            assert np.array_equal(a.view(np.uint8), b.view(np.uint8)), f.name
        else:
            assert a == b, f.name


@pytest.mark.parametrize("method, rtol", [("gp", None), ("gp", 0.0), ("lssvm-ard", None)])
def test_the_ard_kernels_own_assessment_is_the_one_of_its_arrays(
    run, method, rtol, tmp_path_factory
):
    """ArdTwinKernel.assess_into makes the Assessment itself, the loose std bounds filled by
    the plan's exact_std (all of them at a tolerance of 0): the same object, bit for bit, as
    the one built in Python from ArdTwinKernel.assess's arrays and the exact std."""
    ltd, feats = run
    model = _model(method, "paper", feats, tmp_path_factory)
    if rtol is not None:
        model = copy.deepcopy(model)
        model.std_rtol = rtol
        model._finish()
    twin = DigitalTwin(model)
    assert twin.engine == "native" and twin._plans
    made = twin.assess(ltd, TRACK)
    twin._plans = False  # the tuple call and the dataclass built in Python
    try:
        built = twin.assess(ltd, TRACK)
    finally:
        twin._plans = True
    _assert_same_assessment(made, built)
    if rtol == 0.0:
        *_, exact = twin._kernel.predict(made.features)
        assert exact is not None and exact.any()  # the fill-in ran
        # a plan without the fill-in is refused where a bound is loose, not silently kept
        plan = twin._plan_of[4]
        args = {
            "window": twin._geometry(TRACK).window,
            "curve": twin._geometry(TRACK).curve,
            "curve_row": twin._geometry(TRACK).curve_row,
            "limits": made.limits,
            "distance_threshold": 1.0,
            "assessment": type(made),
            "fields": {f.name: None for f in dataclasses.fields(made)}
            | {"vehicles": made.vehicles},
        }
        from railtwin._core import AssessPlan

        with pytest.raises(InvalidInputError, match="no exact_std"):
            twin._kernel.assess_into(AssessPlan(**args), ltd.time, ltd.position, ltd.coupler_force)
        assert plan is twin._plan_of[4]


def test_a_gp_twin_travels_to_another_process(run, tmp_path_factory):
    """A GP twin pickles without its kernel and plan (whose exact-std fill-in is a method of
    the twin) and assesses in the copy as in the original, loose bounds filled alike."""
    import pickle

    ltd, feats = run
    model = copy.deepcopy(_model("gp", "paper", feats, tmp_path_factory))
    model.std_rtol = 0.0  # every unresolved tail filled with the exact std
    model._finish()
    twin = DigitalTwin(model)
    here = twin.assess(ltd, TRACK)
    other = pickle.loads(pickle.dumps(twin))
    assert other._plan_of is None
    _assert_same_assessment(other.assess(ltd, TRACK), here)


def test_a_matern_gp_and_a_gp_without_bases_stay_on_the_numpy_chain(run):
    _, feats = run
    x, y = _data(feats, 40)
    matern = MultiOutputSurrogate("gp", kernel="matern52", n_restarts=0).fit(x, y)
    assert DigitalTwin(matern, spec=FeatureSpec()).engine == "python"
    rbf = MultiOutputSurrogate("gp", n_restarts=0).fit(x, y)
    assert DigitalTwin(rbf, spec=FeatureSpec()).engine == "native"
    bare = copy.deepcopy(rbf)
    for mo in bare.models_:
        mo.std_basis = mo.std_eigenvalues = None
    bare._finish()
    assert _native_ard_kernel(bare, FeatureSpec()) is None


def _arrays(model: MultiOutputSurrogate) -> dict:
    """The constructor arguments of the model's kernel (to spoil one at a time)."""
    P = model._predictor
    return {
        "transform": "paper",
        "raw_min": model.input_min_,
        "raw_max": model.input_max_,
        "feature_mean": model.input_mean_,
        "feature_scale": model.input_scale_,
        "output_mean": model.output_mean_,
        "output_scale": model.output_scale_,
        "train": P.X_train,
        "length_scale": np.array([o.length_scale for o in P.outputs]),
        "amplitude": P.amplitude.copy(),
        "dual_coef": P._dual.copy(),
        "intercept": P.intercept.copy(),
        "residual_std": np.zeros(P.m),
        "noise": P.noise.copy(),
        "std_basis": [np.ascontiguousarray(o.std_basis) for o in P.outputs],
        "std_eigenvalues": [o.std_eigenvalues for o in P.outputs],
        "cutoff_hz": 20.0,
        "order": 4,
        "sliding_window_m": 10.0,
        "grid_step_m": 0.5,
        "settle_s": 1.0,
        "percentiles": (0.15, 99.85),
    }


def test_the_ard_kernel_refuses_bad_inputs(run, tmp_path_factory):
    _, feats = run
    model = _model("gp", "paper", feats, tmp_path_factory)
    kernel = DigitalTwin(model)._kernel
    x = feats.copy()
    x[2, 6] = np.nan
    with pytest.raises(InvalidInputError, match="NaN"):
        kernel.predict(x)
    with pytest.raises(InvalidInputError, match="shape"):
        kernel.predict(feats[:, :8])
    good = _arrays(model)
    assert "std bases" in repr(ArdTwinKernel(**good))
    spoilt = {
        "length_scale": good["length_scale"] * np.r_[1.0, -1.0, np.ones(7)],
        "amplitude": good["amplitude"][:-1],
        "dual_coef": good["dual_coef"][:, :-1],
        "noise": np.zeros_like(good["noise"]),
        "std_basis": good["std_basis"][:-1],
        "std_eigenvalues": [e[:-1] for e in good["std_eigenvalues"]],
        "std_rtol": 2.0,
        "transform": "physics",
    }
    for name, value in spoilt.items():
        with pytest.raises(InvalidInputError):
            ArdTwinKernel(**{**good, name: value})
    # the std arrays go together
    with pytest.raises(InvalidInputError, match="together"):
        ArdTwinKernel(**{**good, "noise": None})
    bare = {k: v for k, v in good.items() if k not in ("noise", "std_basis", "std_eigenvalues")}
    assert not ArdTwinKernel(**bare).has_std
