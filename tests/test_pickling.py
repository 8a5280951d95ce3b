"""Tracks, consists and LTD results pickle (for a process pool or a Dask worker) and come back
as the same line, the same train and the same record: a run of the copies is the run of the
originals bit for bit. A malformed consist state is refused with the package's error."""

from __future__ import annotations

import pickle
import warnings

import numpy as np
import pytest

railtwin = pytest.importorskip("railtwin._core") and __import__("railtwin")

from railtwin.chain import feature_matrix
from railtwin.errors import InvalidInputError


def _bits(a) -> np.ndarray:
    return np.ascontiguousarray(np.asarray(a, dtype=float)).view(np.uint64)


def _run(consist, track):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return railtwin.ltd.simulate(consist, track, 20.0)


TRACKS = [
    railtwin.Track.single_curve(600.0, 0.10, 0.001, 200.0, 0.005),
    railtwin.Track.single_curve(350.0, 0.15, 0.0015, 120.0, -0.004, direction="left"),
    railtwin.Track.from_sections(
        [
            {"kind": "tangent", "length_m": 500.0, "grade": 0.002},
            {
                "kind": "clothoid",
                "length_m": 80.0,
                "curvature_end_per_m": 1 / 450.0,
                "cant_end_m": 0.12,
            },
            {
                "kind": "circular",
                "length_m": 150.0,
                "curvature_start_per_m": 1 / 450.0,
                "curvature_end_per_m": 1 / 450.0,
                "cant_start_m": 0.12,
                "cant_end_m": 0.12,
            },
            {"kind": "tangent", "length_m": 700.0},
        ]
    ),
]


@pytest.mark.parametrize("track", TRACKS)
def test_a_track_comes_back_as_the_same_line(track):
    copy = pickle.loads(pickle.dumps(track))
    assert copy.sections() == track.sections()
    assert copy.length == track.length and copy.curved_extent == track.curved_extent
    s = np.linspace(0.0, track.length, 4001)
    for f in ("curvature", "superelevation", "grade", "heading"):
        assert np.array_equal(_bits(getattr(copy, f)(s)), _bits(getattr(track, f)(s))), f


def _consists():
    paper = railtwin.Consist.paper_default()
    return [
        paper,
        railtwin.Consist.freight(7, 60e3, 14.0),
        paper.with_coupler(slack=0.05, v_th=0.2),
        paper.with_brakes(position="P", block="composite", vehicles=[1, 2, 3]),
        paper.with_brakes(active=False, vehicles=[5]),
    ]


@pytest.mark.parametrize("which", range(5))
def test_a_consist_comes_back_as_the_same_train(which):
    consist = _consists()[which]
    copy = pickle.loads(pickle.dumps(consist))
    for name in ("masses", "lengths", "brake_positions", "brake_blocks", "braked_weights"):
        a, b = getattr(copy, name), getattr(consist, name)
        assert list(a) == list(b), name
    assert copy.strokes() == consist.strokes()
    track = TRACKS[0]
    here, there = _run(consist, track), _run(copy, track)
    for name in ("time", "position", "speed", "coupler_force", "traction_force"):
        assert np.array_equal(_bits(getattr(there, name)), _bits(getattr(here, name))), name


def test_a_consist_file_comes_back_as_the_same_train(tmp_path):
    f = tmp_path / "c.toml"
    f.write_text(
        "schema_version = 1\n"
        "[[wagons]]\ncount = 3\nmass_kg = 90000.0\nlength_m = 15.74\n"
        "[wagons.brake]\nposition = 'P'\nblock = 'composite'\nbraked_weight_loaded_kg = 65000.0\n"
        "[[wagons]]\ncount = 2\nmass_kg = 25000.0\nlength_m = 15.74\n"
        "[air_brake]\nfill_time_p_s = 5.0\n"
    )
    consist = railtwin.Consist.from_file(f)
    copy = pickle.loads(pickle.dumps(consist))
    assert list(copy.braked_weights) == list(consist.braked_weights)
    assert copy.brake_positions == consist.brake_positions
    here, there = _run(consist, TRACKS[0]), _run(copy, TRACKS[0])
    assert np.array_equal(_bits(there.coupler_force), _bits(here.coupler_force))


def test_a_malformed_consist_state_is_refused():
    state = railtwin.Consist.paper_default().__reduce__()[1][0]
    with pytest.raises(InvalidInputError, match="malformed consist state"):
        railtwin.Consist._from_state(state.replace("mass_kg", "mass", 1))
    with pytest.raises(InvalidInputError, match="malformed consist state"):
        railtwin.Consist._from_state("not = [toml")
    with pytest.raises(InvalidInputError):  # a value out of range: the consist's own checks
        railtwin.Consist._from_state(state.replace("mass_kg = 90000.0", "mass_kg = -1.0", 1))


def test_an_ltd_result_comes_back_as_the_same_record():
    """The copy holds the same arrays (writable now: no longer the record the core verified,
    so the feature kernel checks it) and gives the same features."""
    track = TRACKS[0]
    ltd = _run(railtwin.Consist.paper_default(), track)
    copy = pickle.loads(pickle.dumps(ltd))
    for name in ("time", "position", "speed", "coupler_force", "coupler_deflection"):
        assert np.array_equal(_bits(getattr(copy, name)), _bits(getattr(ltd, name))), name
    assert ltd.record_verified and not copy.record_verified
    assert copy.stop_reason == ltd.stop_reason and copy.n_steps == ltd.n_steps
    assert np.array_equal(
        _bits(feature_matrix(copy, copy.track)), _bits(feature_matrix(ltd, track))
    )
