"""The shared track: the paper's layout (Fig. 3, eq. 9), vectorised evaluation, bad input."""

import numpy as np
import pytest
import railtwin
from railtwin.errors import InvalidInputError


def test_single_curve_layout_follows_eq9():
    t = railtwin.Track.single_curve(600.0, 0.10, 0.001, 200.0, 0.005)
    # tangent 800, clothoid E/t_r = 100, curve 200, clothoid 100, tangent 800
    assert t.length == pytest.approx(2000.0)
    s = np.array([100.0, 850.0, 1000.0, 1150.0, 1900.0])
    k = t.curvature(s)
    assert isinstance(k, np.ndarray) and k.shape == (5,)
    np.testing.assert_allclose(k, [0, -0.5 / 600, -1 / 600, -0.5 / 600, 0], atol=1e-15)
    np.testing.assert_allclose(t.superelevation(s), [0, -0.05, -0.1, -0.05, 0], atol=1e-15)
    np.testing.assert_allclose(t.grade(s), 0.005)
    assert t.curved_extent == pytest.approx((800.0, 1200.0))
    assert t.curvature(1000.0) == pytest.approx(-1 / 600)


def test_left_curve_mirrors_right():
    r = railtwin.Track.single_curve(300.0, 0.12, 0.002, 100.0, 0.0)
    l = railtwin.Track.single_curve(300.0, 0.12, 0.002, 100.0, 0.0, direction="left")
    s = np.linspace(0, r.length, 101)
    np.testing.assert_array_equal(r.curvature(s), -l.curvature(s))
    np.testing.assert_array_equal(r.superelevation(s), -l.superelevation(s))


def test_from_sections_round_trip():
    t = railtwin.Track.single_curve(500.0, 0.08, 0.001, 150.0, -0.01)
    t2 = railtwin.Track.from_sections(t.sections())
    s = np.linspace(-10, t.length + 10, 333)
    np.testing.assert_array_equal(t.curvature(s), t2.curvature(s))
    np.testing.assert_array_equal(t.heading(s), t2.heading(s))


@pytest.mark.parametrize(
    "args",
    [
        (float("nan"), 0.1, 0.001, 100.0, 0.0),
        (-300.0, 0.1, 0.001, 100.0, 0.0),
        (300.0, -0.1, 0.001, 100.0, 0.0),
        (300.0, 0.1, 0.0, 100.0, 0.0),
        (300.0, 0.1, 0.001, 0.0, 0.0),
    ],
)
def test_bad_input_raises_invalid_input(args):
    with pytest.raises(InvalidInputError):
        railtwin.Track.single_curve(*args)
    with pytest.raises(ValueError):  # also a ValueError
        railtwin.Track.single_curve(*args)


def test_malformed_sections():
    with pytest.raises(InvalidInputError, match="section"):
        railtwin.Track.from_sections([{"kind": "spiral", "length_m": 10}])
    with pytest.raises(InvalidInputError):
        railtwin.Track.from_sections([])


TANGENT = {"kind": "tangent", "length_m": 100.0}


@pytest.mark.parametrize(
    ("sections", "message"),
    [
        # NaN and the infinities reach the core's validation, which names the value
        ([TANGENT, {"kind": "tangent", "length_m": float("nan")}], "section 1 length_m.*NaN"),
        ([{"kind": "tangent", "length_m": 50.0, "grade": float("inf")}], "section 0 grade"),
        # the bad section is named by its index, the problem on one line
        ([TANGENT, TANGENT, {"kind": "tangent"}], "section 2: missing field `length_m`$"),
        ([TANGENT, {**TANGENT, "grades": 0.01}], "section 1: unknown field `grades`"),
        ([{"kind": "tangent", "length_m": "100"}], "section 0: invalid type: string"),
        ([TANGENT, 3], "section 1: invalid type: integer"),
        ([{"kind": "tangent", "length_m": None}], r"sections\[0\].length_m must be a number"),
        ({"kind": "tangent", "length_m": 100.0}, "must be a list of dicts, got dict"),
        ("tangent", "must be a list of dicts, got str"),
    ],
)
def test_bad_sections_are_named(sections, message):
    with pytest.raises(InvalidInputError, match=message) as info:
        railtwin.Track.from_sections(sections)
    assert "\n" not in str(info.value)


def test_sections_take_ints_tuples_and_numpy_floats():
    ref = railtwin.Track.from_sections(
        [
            TANGENT,
            {
                "kind": "circular",
                "length_m": 50.0,
                "curvature_start_per_m": 0.002,
                "curvature_end_per_m": 0.002,
            },
        ]
    )
    alt = railtwin.Track.from_sections(
        (
            {"kind": "tangent", "length_m": 100},
            {
                "kind": "circular",
                "length_m": np.float64(50.0),
                "curvature_start_per_m": 0.002,
                "curvature_end_per_m": np.float64(0.002),
            },
        )
    )
    assert alt.sections() == ref.sections()


def _track_file(tmp_path, text):
    f = tmp_path / "track.toml"
    f.write_text(text)
    return f


def test_track_file_unknown_section_key_is_named_with_a_suggestion(tmp_path):
    from railtwin.errors import ProfileError
    from railtwin.track import load_track

    f = _track_file(
        tmp_path, '[[sections]]\nkind = "circular"\nlength_m = 100.0\ncurvature_per_m = 0.002\n'
    )
    with pytest.raises(
        ProfileError, match=r"curvature_per_m.*did you mean 'curvature_(start|end)_per_m'"
    ):
        load_track(f)
    f = _track_file(
        tmp_path,
        "[single_curve]\nradius = 600.0\nsuperelevation = 0.1\ntwist = 0.001\ncurve_lenght = 200.0\n",
    )
    with pytest.raises(ProfileError, match="did you mean 'curve_length'"):
        load_track(f)


@pytest.mark.parametrize(
    "section",
    [
        # a circular curve given only its start curvature used to ramp to 0
        {"kind": "circular", "length_m": 100.0, "curvature_start_per_m": 0.002},
        # a "tangent" that curves
        {
            "kind": "tangent",
            "length_m": 100.0,
            "curvature_start_per_m": 0.001,
            "curvature_end_per_m": 0.001,
        },
        # a tangent whose cant changes is a transition
        {"kind": "tangent", "length_m": 100.0, "cant_end_m": 0.05},
        # a circular curve of zero curvature
        {"kind": "circular", "length_m": 100.0},
    ],
)
def test_each_section_kind_has_its_shape(section):
    with pytest.raises(InvalidInputError, match=section["kind"]):
        railtwin.Track.from_sections([section])


def test_twist_and_cant_are_bounded():
    # 4 per mille (Table 1's largest) passes; 1 m/m (a per-mille value in m/m) does not
    railtwin.Track.single_curve(600.0, 0.16, 0.004, 100.0)
    with pytest.raises(InvalidInputError, match="twist"):
        railtwin.Track.single_curve(600.0, 0.10, 1.0, 100.0)
    with pytest.raises(InvalidInputError, match="superelevation"):
        railtwin.Track.single_curve(600.0, 0.4, 0.001, 100.0)
    with pytest.raises(InvalidInputError, match="per mille"):
        railtwin.Track.from_sections(
            [{"kind": "clothoid", "length_m": 1.0, "cant_end_m": 0.1, "curvature_end_per_m": 0.001}]
        )
    with pytest.raises(InvalidInputError, match="cant"):
        railtwin.Track.from_sections(
            [
                {
                    "kind": "circular",
                    "length_m": 10.0,
                    "curvature_start_per_m": 0.001,
                    "curvature_end_per_m": 0.001,
                    "cant_start_m": 0.5,
                    "cant_end_m": 0.5,
                }
            ]
        )
    # a valid clothoid still builds
    railtwin.Track.from_sections(
        [{"kind": "clothoid", "length_m": 50.0, "curvature_end_per_m": -0.002, "cant_end_m": -0.08}]
    )
