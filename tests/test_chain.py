"""The feature spec travels from the dataset to the twin: a model trained on a dataset built with
a non-default window margin is served with exactly the dataset's features, and a mismatched spec
is refused. Also: the spec's file round trip, the chain against the numpy reference, and the
locomotive's speed recorded per sample instead of printed."""

from __future__ import annotations

import json
import warnings

import numpy as np
import pandas as pd
import pytest

railtwin = pytest.importorskip("railtwin._core") and __import__("railtwin")

from click.testing import CliRunner
from railtwin import chain
from railtwin.chain import FeatureSpec, FeatureSpecWarning
from railtwin.cli.main import cli
from railtwin.columns import FEATURE_COLUMNS
from railtwin.dataset import build, load
from railtwin.dataset.config import load_config
from railtwin.dataset.pipeline import _ltd_kwargs
from railtwin.errors import InvalidInputError, ProfileError
from railtwin.features import features_all
from railtwin.surrogate import MultiOutputSurrogate
from railtwin.twin import DigitalTwin

MARGIN_M = 25.0  # not the default 50 m
N_SAMPLES = 24
SEED = 5


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    """A dataset built by the real evaluator's LTD and feature chain with a 25 m margin (the
    wagon MB replaced by a made-up map, see railtwin.dataset._testing), and an LS-SVM fitted on
    it by ``railtwin fit``."""
    root = tmp_path_factory.mktemp("chain")
    mapping = {
        "samples": N_SAMPLES,
        "seed": SEED,
        "simulation": {"window_margin_m": MARGIN_M},
        "evaluator": {"function": "railtwin.dataset._testing:features_only_evaluate"},
    }
    folder = build(N_SAMPLES, SEED, root / "ds", workers=1, config=mapping)
    models = root / "model"
    res = CliRunner().invoke(
        cli,
        [
            "fit",
            str(folder),
            "--method",
            "lssvm",
            "--train-size",
            str(N_SAMPLES - 4),
            "--trials",
            "3",
            "--out",
            str(models),
            "--quiet",
        ],
    )
    assert res.exit_code == 0, res.output
    df, meta = load(folder)
    return folder, models, df, meta, load_config(None, mapping)


def test_the_dataset_and_the_model_record_the_spec(trained):
    _folder, models, _, meta, _ = trained
    assert meta["feature_spec"] == FeatureSpec(window_margin_m=MARGIN_M).to_dict()
    doc = json.loads((models / "model.json").read_text())
    assert doc["feature_spec"]["window_margin_m"] == MARGIN_M
    assert doc["feature_spec"]["inputs"] == "paper"
    assert DigitalTwin.load(models).spec == FeatureSpec(window_margin_m=MARGIN_M)


def test_the_twin_gives_back_the_dataset_features_exactly(trained):
    _, models, df, _, cfg = trained
    twin = DigitalTwin.load(models)
    ok = df[df["status"] == "ok"]
    assert len(ok) >= N_SAMPLES - 2
    default_differs = False
    for _, row in ok.head(4).iterrows():
        # the same LTD run as the dataset's, then the twin on it
        track = chain.single_curve_track(row, cfg.simulation.tangent_length_m)
        ltd, _ = chain.run_ltd(
            railtwin.Consist.paper_default(), track, row["speed_mps"], **_ltd_kwargs(cfg)
        )
        got = twin.assess(ltd, track).features[int(row["wagon_index"]) - 1]
        want = row[list(FEATURE_COLUMNS)].to_numpy(dtype=float)
        # the LTD-side features are the very numbers the dataset stored
        np.testing.assert_array_equal(got[4:], want[4:])
        # the track's come back from the Track object (1 / curvature etc.): within rounding
        np.testing.assert_allclose(got[:4], want[:4], rtol=4e-16, atol=0.0)
        # and another window (20 m; the default 50 m is longer than this run) gives other
        # forces: the comparison above can fail
        other = chain.feature_matrix(ltd, track, FeatureSpec(window_margin_m=20.0))
        other = other[int(row["wagon_index"]) - 1]
        default_differs |= not np.array_equal(other[5:], want[5:])
    assert default_differs


def test_a_mismatched_spec_is_refused(trained):
    _, models, df, _, cfg = trained
    with pytest.raises(InvalidInputError, match="window_margin_m: 25.0 vs 50.0"):
        DigitalTwin.load(models, spec=FeatureSpec())
    twin = DigitalTwin.load(models)
    row = df.iloc[0]
    track = chain.single_curve_track(row, cfg.simulation.tangent_length_m)
    ltd, _ = chain.run_ltd(
        railtwin.Consist.paper_default(), track, row["speed_mps"], **_ltd_kwargs(cfg)
    )
    # a features table computed with another spec is refused, the model's own accepted
    with pytest.raises(InvalidInputError, match="another spec"):
        twin.predict_features(chain.features(ltd, track, FeatureSpec(window_margin_m=20.0)))
    assert twin.predict_features(twin.features(ltd, track)).shape == (ltd.n_vehicles - 1, 20)


def test_a_model_without_a_spec_is_served_with_the_default_and_a_warning(tmp_path):
    rng = np.random.default_rng(0)
    x = pd.DataFrame(rng.random((40, 9)), columns=FEATURE_COLUMNS)
    model = MultiOutputSurrogate("lssvm", n_trials=2).fit(x, x[["radius_m"]] * 2.0)
    model.save(tmp_path / "m")  # no feature_spec: as a model saved before specs existed
    with pytest.warns(FeatureSpecWarning, match="records no feature_spec"):
        twin = DigitalTwin(MultiOutputSurrogate.load(tmp_path / "m"))
    assert twin.spec == FeatureSpec()
    # a spec given for it is taken as given (no warning)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        given = DigitalTwin(MultiOutputSurrogate.load(tmp_path / "m"), spec=FeatureSpec(run_in_m=5))
    assert given.spec.run_in_m == 5


def test_spec_round_trip_and_bad_blocks():
    spec = FeatureSpec(window_margin_m=30.0, percentiles=(1.0, 99.0), inputs="physics")
    assert FeatureSpec.from_dict(json.loads(json.dumps(spec.to_dict()))) == spec
    with pytest.raises(ProfileError, match="schema_version"):
        FeatureSpec.from_dict({**spec.to_dict(), "schema_version": 99})
    with pytest.raises(ProfileError, match="unknown setting"):
        FeatureSpec.from_dict({**spec.to_dict(), "margin": 3})
    with pytest.raises(ProfileError, match="filter_order"):
        FeatureSpec.from_dict({**spec.to_dict(), "filter_order": 3})
    with pytest.raises(InvalidInputError, match="window_margin_m"):
        FeatureSpec(window_margin_m=float("nan"))
    # what the feature kernel cannot compute is refused when the spec is made, not at the
    # first LTD run: a pair of percentiles that does not bracket the median, a filter order
    # beyond the kernel's
    for bad in [(60.0, 70.0), (10.0, 40.0), (50.0, 50.0)]:
        with pytest.raises(InvalidInputError, match="percentiles"):
            FeatureSpec(percentiles=bad)
    with pytest.raises(InvalidInputError, match="filter_order"):
        FeatureSpec(filter_order=34)
    assert FeatureSpec(percentiles=(50.0, 99.0), filter_order=32).filter_order == 32
    # a dataset.json written before the spec existed: the spec of its simulation settings
    old = {"config": {"simulation": {"window_margin_m": 20.0, "run_in_m": 10.0}}}
    assert chain.spec_of_dataset(old) == FeatureSpec(window_margin_m=20.0, run_in_m=10.0)
    # a table made by other means records neither: unknown, not guessed
    assert chain.spec_of_dataset({}) is None
    with pytest.raises(ProfileError, match="must be a table"):
        chain.spec_of_dataset({"config": {"simulation": 3}})


def test_the_kernel_chain_matches_the_numpy_reference():
    track = railtwin.Track.single_curve(500.0, 0.12, 0.002, 150.0, 0.003)
    ltd = railtwin.ltd.simulate(railtwin.Consist.paper_default(), track, 20.0, after_curve=80.0)
    spec = FeatureSpec(window_margin_m=70.0)
    got = chain.feature_matrix(ltd, track, spec)
    ref = features_all(ltd, track, window=spec.window(track), engine="numpy").to_numpy()
    np.testing.assert_allclose(got, ref, rtol=1e-9)


def test_the_locomotive_speed_is_recorded_not_printed():
    # 15 per mille up at 120 km/h: the locomotive's envelope clips the controller at the start
    track = railtwin.Track.single_curve(3000.0, 0.0, 0.001, 200.0, 0.015)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a printed RuntimeWarning would fail here
        ltd, held = chain.run_ltd(railtwin.Consist.paper_default(), track, 120 / 3.6, t_end=5.0)
    assert not held and ltd.traction_limited.any()
    flat = railtwin.Track.single_curve(3000.0, 0.0, 0.001, 200.0, 0.0)
    _, held = chain.run_ltd(railtwin.Consist.paper_default(), flat, 15.0, t_end=5.0)
    assert held
