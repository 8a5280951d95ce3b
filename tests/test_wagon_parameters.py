"""railtwin.Wagon parameters: the dict of `parameters`, `with_parameters` and `from_parameters`,
all validated in Rust (names, types, NaN and ranges), and exact round trips."""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest
import railtwin
from railtwin.errors import InvalidInputError


@pytest.fixture(scope="module")
def wagon() -> railtwin.Wagon:
    return railtwin.Wagon.paper_default()


def same(a: object, b: object) -> bool:
    """Equal with the same types and the same key order at every level."""
    if isinstance(a, dict):
        return isinstance(b, dict) and list(a) == list(b) and all(same(a[k], b[k]) for k in a)
    return type(a) is type(b) and a == b


def test_parameters_are_a_fresh_nested_dict_of_plain_values(wagon) -> None:
    p = wagon.parameters
    assert list(p)[:3] == ["schema_version", "carbody", "bogie"]
    assert list(p["carbody"])[:2] == ["half_mass_kg", "half_ixx_kgm2"]
    assert type(p["schema_version"]) is int
    assert type(p["longitudinal"]["free"]) is bool
    assert type(p["carbody"]["half_mass_kg"]) is float
    for section, values in p.items():
        if section in ("schema_version", "longitudinal"):
            continue
        assert all(type(v) is float for v in values.values()), section
    # a copy: editing it leaves the wagon as it was
    p["carbody"]["half_mass_kg"] = 1.0
    assert wagon.parameters["carbody"]["half_mass_kg"] == 40710.0


def test_with_parameters_changes_one_value_and_keeps_all_others(wagon) -> None:
    before = wagon.parameters
    lighter = wagon.with_parameters(carbody={"half_mass_kg": 30_000.0})
    want = copy.deepcopy(before)
    want["carbody"]["half_mass_kg"] = 30_000.0
    assert same(lighter.parameters, want)
    assert lighter.total_mass == pytest.approx(90_000.0 - 2 * 10_710.0)
    # the original is unchanged
    assert same(wagon.parameters, before)


def test_with_parameters_several_sections_and_nested_types(wagon) -> None:
    before = wagon.parameters
    # an int for a float parameter is that float; a numpy float is a float
    w = wagon.with_parameters(
        carbody={"half_mass_kg": 30_000, "cog_height_m": np.float64(1.9)},
        longitudinal={"free": False},
    )
    p = w.parameters
    assert type(p["carbody"]["half_mass_kg"]) is float and p["carbody"]["half_mass_kg"] == 30e3
    assert type(p["carbody"]["cog_height_m"]) is float and p["carbody"]["cog_height_m"] == 1.9
    assert p["longitudinal"]["free"] is False
    want = copy.deepcopy(before)
    want["carbody"].update(half_mass_kg=30_000.0, cog_height_m=1.9)
    want["longitudinal"]["free"] = False
    assert same(p, want)
    # nothing to change: the same parameters
    assert same(wagon.with_parameters().parameters, before)


def test_from_parameters_round_trips_exactly(wagon) -> None:
    p = wagon.parameters
    again = railtwin.Wagon.from_parameters(p)
    assert same(again.parameters, p)
    assert again.to_toml() == wagon.to_toml()
    # values that are not short decimals survive too
    odd = wagon.with_parameters(carbody={"half_mass_kg": 40710.0 + 1e-9, "cog_height_m": 1 / 3})
    assert same(railtwin.Wagon.from_parameters(odd.parameters).parameters, odd.parameters)


@pytest.mark.parametrize(
    "value, match",
    [
        (math.nan, r"carbody\.half_mass_kg = nan must be a finite number"),
        (math.inf, r"carbody\.half_mass_kg = inf must be a finite number"),
        (-math.inf, r"carbody\.half_mass_kg = -inf must be a finite number"),
        (-1.0, r"carbody\.half_mass_kg must be finite and > 0, got -1"),
    ],
)
def test_bad_masses_are_named(wagon, value, match) -> None:
    with pytest.raises(InvalidInputError, match=match):
        wagon.with_parameters(carbody={"half_mass_kg": value})
    p = wagon.parameters
    p["carbody"]["half_mass_kg"] = value
    with pytest.raises(InvalidInputError, match=match):
        railtwin.Wagon.from_parameters(p)


def test_non_finite_in_any_section_is_named(wagon) -> None:
    p = wagon.parameters
    p["secondary"]["friction_relaxation_time_s"] = math.nan
    with pytest.raises(
        InvalidInputError, match=r"secondary\.friction_relaxation_time_s = nan must be a finite"
    ):
        railtwin.Wagon.from_parameters(p)


@pytest.mark.parametrize(
    "sections, match",
    [
        ({"no_such": {"x": 1.0}}, r"unknown parameter section 'no_such'"),
        ({"schema_version": {}}, r"unknown parameter section 'schema_version'"),
        ({"bogie": {"no_such": 1.0}}, r"unknown parameter bogie\.no_such"),
    ],
)
def test_unknown_names_are_named(wagon, sections, match) -> None:
    with pytest.raises(InvalidInputError, match=match):
        wagon.with_parameters(**sections)


def test_from_parameters_names_unknown_and_missing_parameters(wagon) -> None:
    p = wagon.parameters
    p["bogie"]["no_such"] = 1.0
    with pytest.raises(InvalidInputError, match=r"unknown parameter bogie\.no_such"):
        railtwin.Wagon.from_parameters(p)
    p = wagon.parameters
    p["no_such"] = {"x": 1.0}
    with pytest.raises(InvalidInputError, match=r"unknown parameter section 'no_such'"):
        railtwin.Wagon.from_parameters(p)
    p = wagon.parameters
    del p["bogie"]["mass_kg"]
    with pytest.raises(InvalidInputError, match=r"missing field `mass_kg`"):
        railtwin.Wagon.from_parameters(p)


@pytest.mark.parametrize(
    "sections, match",
    [
        (
            {"carbody": {"half_mass_kg": True}},
            r"carbody\.half_mass_kg must be a number, got boolean true",
        ),
        (
            {"carbody": {"half_mass_kg": "heavy"}},
            r"carbody\.half_mass_kg must be a number, got string \"heavy\"",
        ),
        (
            {"carbody": {"half_mass_kg": None}},
            r"carbody\.half_mass_kg must be a number, bool, str, list or dict, got NoneType",
        ),
        (
            {"carbody": {"half_mass_kg": np.float32(3.0)}},
            r"carbody\.half_mass_kg must be a number, bool, str, list or dict, got float32",
        ),
        (
            {"carbody": {"half_mass_kg": [1.0]}},
            r"carbody\.half_mass_kg must be a number, got array",
        ),
        (
            {"carbody": {"half_mass_kg": {"value": 1.0}}},
            r"carbody\.half_mass_kg must be a number, got table",
        ),
        (
            {"longitudinal": {"free": 1}},
            r"longitudinal\.free must be a boolean \(true or false\), got integer 1",
        ),
        (
            {"carbody": 30e3},
            r"parameter section carbody must be a table of named values, got float 30000",
        ),
        ({"carbody": {1: 2.0}}, r"carbody: parameter names must be str, got 1"),
    ],
)
def test_wrong_types_name_the_parameter_and_the_type(wagon, sections, match) -> None:
    with pytest.raises(InvalidInputError, match=match):
        wagon.with_parameters(**sections)


def test_from_parameters_needs_a_dict() -> None:
    with pytest.raises(InvalidInputError, match=r"wagon parameters must be a dict"):
        railtwin.Wagon.from_parameters([1, 2])
    p = railtwin.Wagon.paper_default().parameters
    p["schema_version"] = 2.0
    with pytest.raises(InvalidInputError, match=r"schema_version must be an integer, got float 2"):
        railtwin.Wagon.from_parameters(p)
