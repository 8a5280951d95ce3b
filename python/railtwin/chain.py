"""One simulation chain, layout -> LTD -> features -> wagon MB -> EN 14363 outputs, and the
:class:`FeatureSpec` that says how the features and the safety outputs are computed.

Every path that turns a run into surrogate inputs or safety outputs calls these functions: the
dataset evaluator (:func:`railtwin.dataset.pipeline.evaluate_sample`), ``railtwin validate``,
:meth:`railtwin.twin.DigitalTwin.assess` and the twin's benchmarks. So a model is served with
features computed exactly as those it was trained on:

- the spec a dataset was built with is stored in its ``dataset.json`` (``feature_spec``);
- ``railtwin fit`` / ``reproduce`` copy it, with the model's input transform, into every model
  folder (``model.json``: ``feature_spec``);
- the twin computes the features with the model's spec, and refuses a spec or a features table
  that differs from it (:class:`~railtwin.errors.InvalidInputError` naming the differences);
- the safety outputs of a dataset row and of ``railtwin validate`` are processed with the same
  spec (:func:`safety_outputs`: window, grid step, low-pass, sliding mean and percentiles), so
  the settings a ``dataset.json`` records are those its outputs were computed with.

Files written before the spec existed: a ``dataset.json`` without ``feature_spec`` gets the spec
its recorded ``simulation`` settings imply (margin and run-in were already recorded there; the
processing settings had no alternative then, so this is exact). A model folder without one is
served with the default spec and a :class:`FeatureSpecWarning` that says how to record it.

The features come from one engine, the compiled kernel ``ltd_core::post`` (all wagons of a run
at once, a few tenths of a millisecond for the paper's train); the numpy path of
:mod:`railtwin.features` stays as the reference the tests hold it to.
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from railtwin import en14363
from railtwin.columns import FEATURE_COLUMNS, OUTPUT_COLUMNS
from railtwin.errors import InvalidInputError, ProfileError
from railtwin.features import FILTER_SETTLE_S, kernel_features
from railtwin.window import DEFAULT_MARGIN_M, DEFAULT_RUN_IN_M, Window, assessment_window

#: Schema version of the ``feature_spec`` block (in dataset.json and model.json).
FEATURE_SPEC_SCHEMA_VERSION = 1
#: Highest Butterworth order of the feature kernel (ltd_core::post::MAX_FILTER_ORDER): beyond
#: it the sections lose their accuracy in double precision.
MAX_FILTER_ORDER = 32
#: Input transforms a spec may name (:mod:`railtwin.surrogate.transforms`).
_TRANSFORMS = ("paper", "physics")


class FeatureSpecWarning(UserWarning):
    """A model or dataset file records no feature spec; the default one is assumed."""


@dataclass(frozen=True)
class FeatureSpec:
    """How the 9 surrogate inputs are computed from an LTD run, and which transform the model
    applies to them. Stored with the data (dataset.json) and with every model (model.json).

    ``window_margin_m`` (m) and ``run_in_m`` (m) as in :mod:`railtwin.window`; ``cutoff_hz``,
    ``filter_order``, ``sliding_window_m`` (m), ``grid_step_m`` (m) and ``percentiles`` (%) are
    the EN 14363 processing of the coupler forces (defaults: :mod:`railtwin.en14363`);
    ``settle_s`` (s) the record kept around each wagon's stretch for the filter; ``inputs`` the
    model's input transform ("paper" or "physics"; a dataset's spec says "paper": it stores the
    raw features). The safety outputs (:func:`safety_outputs`) use the same window, run-in,
    grid step, cut-off, filter order, sliding window and percentiles
    (:meth:`output_settings`); ``settle_s`` is for the features only (the wagon record is its
    own run over the window).
    """

    window_margin_m: float = DEFAULT_MARGIN_M
    run_in_m: float = DEFAULT_RUN_IN_M
    cutoff_hz: float = en14363.CUTOFF_HZ
    filter_order: int = en14363.FILTER_ORDER
    sliding_window_m: float = en14363.SLIDING_WINDOW_M
    grid_step_m: float = en14363.GRID_STEP_M
    settle_s: float = FILTER_SETTLE_S
    percentiles: tuple[float, float] = en14363.PERCENTILES
    inputs: str = "paper"

    def __post_init__(self) -> None:
        errors = []
        for name in ("window_margin_m", "run_in_m", "settle_s"):
            v = getattr(self, name)
            if not _is_number(v) or not (math.isfinite(v) and v >= 0.0):
                errors.append(f"{name} must be a finite number >= 0, got {v!r}")
        for name in ("cutoff_hz", "sliding_window_m", "grid_step_m"):
            v = getattr(self, name)
            if not _is_number(v) or not (math.isfinite(v) and v > 0.0):
                errors.append(f"{name} must be a finite number > 0, got {v!r}")
        order = self.filter_order
        if (
            isinstance(order, bool)
            or not isinstance(order, int)
            or not 2 <= order <= MAX_FILTER_ORDER
            or order % 2
        ):
            errors.append(
                f"filter_order must be an even integer in [2, {MAX_FILTER_ORDER}], got {order!r}"
            )
        p = self.percentiles
        if (
            not isinstance(p, tuple)
            or len(p) != 2
            or not all(_is_number(q) for q in p)
            or not 0.0 <= p[0] <= 50.0 <= p[1] <= 100.0
            or p[0] == p[1]
        ):
            # the features take the median too: the pair must bracket it
            errors.append(
                f"percentiles must be (low, high) with 0 <= low <= 50 <= high <= 100 and "
                f"low < high, got {p!r}"
            )
        if self.inputs not in _TRANSFORMS:
            errors.append(f"inputs must be one of {_TRANSFORMS}, got {self.inputs!r}")
        if errors:
            raise InvalidInputError("invalid feature spec: " + "; ".join(errors))

    # ------------------------------------------------------------------ files
    def to_dict(self) -> dict[str, Any]:
        """The JSON block stored in dataset.json and model.json."""
        d = dataclasses.asdict(self)
        d["percentiles"] = list(self.percentiles)
        return {"schema_version": FEATURE_SPEC_SCHEMA_VERSION, **d}

    @classmethod
    def from_dict(cls, block: Any, *, where: str = "feature_spec") -> FeatureSpec:
        """The spec of a stored block; a malformed or newer one is a :class:`ProfileError`."""
        if not isinstance(block, Mapping):
            raise ProfileError(f"{where}: expected a table, got {block!r}")
        version = block.get("schema_version")
        if version != FEATURE_SPEC_SCHEMA_VERSION:
            raise ProfileError(
                f"{where}: schema_version {version!r} is not supported (this railtwin reads "
                f"{FEATURE_SPEC_SCHEMA_VERSION}; written by a newer version?)"
            )
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(block) - known - {"schema_version"})
        if unknown:
            raise ProfileError(f"{where}: unknown setting(s) {unknown}")
        values = {k: v for k, v in block.items() if k in known}
        if "percentiles" in values and isinstance(values["percentiles"], list):
            values["percentiles"] = tuple(values["percentiles"])
        try:
            return cls(**values)
        except InvalidInputError as exc:
            raise ProfileError(f"{where}: {exc}") from None

    @classmethod
    def of_simulation(cls, simulation: Any) -> FeatureSpec:
        """The spec of a build's ``[simulation]`` settings (window margin and run-in)."""
        return cls(
            window_margin_m=float(simulation.window_margin_m),
            run_in_m=float(simulation.run_in_m),
        )

    def with_inputs(self, inputs: str) -> FeatureSpec:
        return dataclasses.replace(self, inputs=inputs)

    # ------------------------------------------------------------------ comparing
    def differences(self, other: FeatureSpec, *, inputs: bool = True) -> list[str]:
        """``name: mine vs other`` for every setting that differs (``inputs=False``: only the
        settings of the features themselves, not the model's transform)."""
        out = []
        for f in dataclasses.fields(self):
            if f.name == "inputs" and not inputs:
                continue
            a, b = getattr(self, f.name), getattr(other, f.name)
            if a != b:
                out.append(f"{f.name}: {a!r} vs {b!r}")
        return out

    # ------------------------------------------------------------------ use
    def window(self, track: Any) -> Window:
        """The assessment window of ``track`` with this margin."""
        return assessment_window(track, margin=self.window_margin_m)

    def kernel_settings(self) -> dict[str, Any]:
        """The keyword arguments of ``railtwin._core.post_wagon_features``."""
        return {
            "cutoff_hz": self.cutoff_hz,
            "order": self.filter_order,
            "sliding_window_m": self.sliding_window_m,
            "grid_step_m": self.grid_step_m,
            "settle_s": self.settle_s,
            "percentiles": self.percentiles,
        }

    def output_settings(self) -> dict[str, Any]:
        """The processing keyword arguments of :func:`railtwin.en14363.safety_outputs`."""
        return {
            "step_m": self.grid_step_m,
            "cutoff_hz": self.cutoff_hz,
            "filter_order": self.filter_order,
            "sliding_window_m": self.sliding_window_m,
            "percentiles": self.percentiles,
        }


def _is_number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


#: The spec of a default build and of ``railtwin fit`` without a recorded one.
DEFAULT_SPEC = FeatureSpec()


def spec_of_dataset(meta: Mapping[str, Any], *, where: str = "dataset.json") -> FeatureSpec | None:
    """The spec a dataset was built with: its ``feature_spec`` block, or for a folder written
    before the block existed the spec of its recorded ``simulation`` settings (exact: the
    margin and run-in were recorded, the processing had no other settings then). None for a
    table whose metadata records neither (made by other means than ``railtwin dataset
    build``): how its features were computed is unknown."""
    block = meta.get("feature_spec")
    if block is not None:
        return FeatureSpec.from_dict(block, where=f"{where}: feature_spec")
    config = meta.get("config")
    sim = config.get("simulation") if isinstance(config, Mapping) else None
    if sim is None:
        return None
    if not isinstance(sim, Mapping):
        raise ProfileError(f"{where}: config.simulation must be a table, got {sim!r}")
    try:
        return FeatureSpec(
            window_margin_m=float(sim.get("window_margin_m", DEFAULT_MARGIN_M)),
            run_in_m=float(sim.get("run_in_m", DEFAULT_RUN_IN_M)),
        )
    except (TypeError, ValueError, InvalidInputError) as exc:
        raise ProfileError(f"{where}: simulation settings: {exc}") from None


def spec_of_model(block: Any, *, where: str, inputs: str) -> FeatureSpec:
    """The spec stored in a model document, or -- for a model saved before specs were stored --
    the default one (with the model's transform) and a :class:`FeatureSpecWarning`."""
    if block is None:
        warnings.warn(
            f"{where} records no feature_spec (saved by an older railtwin): the twin assumes "
            f"the default one (window margin {DEFAULT_MARGIN_M:g} m, run-in "
            f"{DEFAULT_RUN_IN_M:g} m, EN 14363 processing). If its dataset was built with other "
            "settings, fit the model again with this railtwin, which records them",
            FeatureSpecWarning,
            stacklevel=3,
        )
        return DEFAULT_SPEC.with_inputs(inputs)
    spec = FeatureSpec.from_dict(block, where=f"{where}: feature_spec")
    if spec.inputs != inputs:
        raise ProfileError(
            f"{where}: feature_spec says inputs {spec.inputs!r} but the model's transform is "
            f"{inputs!r}"
        )
    return spec


# ---------------------------------------------------------------------- the chain


def single_curve_track(sample: Mapping[Any, Any], tangent_length_m: float) -> Any:
    """The track of a Table 1 sample: one right-hand curve with its transitions."""
    import railtwin

    return railtwin.Track.single_curve(
        float(sample["radius_m"]),
        float(sample["superelevation_m"]),
        float(sample["twist_m_per_m"]),
        float(sample["curve_length_m"]),
        float(sample["grade_m_per_m"]),
        direction="right",
        tangent_length=tangent_length_m,
    )


def run_ltd(consist: Any, track: Any, speed_mps: float, **options: Any) -> tuple[Any, bool]:
    """The LTD run and whether the locomotive held its reference speed throughout (its
    tractive-effort envelope never clipped the controller). The run's warning about a start
    outside steady state is recorded in that flag instead of printed: a dataset build runs
    thousands of samples, and one line per sample would bury everything else."""
    import railtwin

    with warnings.catch_warnings():
        warnings.filterwarnings(
            "ignore",
            message="the locomotive cannot hold the reference speed",
            category=RuntimeWarning,
        )
        ltd = railtwin.ltd.simulate(consist, track, speed_mps, **options)
    held = not bool(np.any(np.asarray(ltd.traction_limited)))
    return ltd, held


def feature_matrix(ltd: Any, track: Any, spec: FeatureSpec = DEFAULT_SPEC) -> np.ndarray:
    """The 9 features (columns :data:`~railtwin.columns.FEATURE_COLUMNS`) of every wagon of
    the LTD run, rows = vehicles 1..n_v-1 front to rear, computed by the compiled kernel with
    ``spec``. Raises :class:`InvalidInputError` for a bad or too short record, and
    :class:`~railtwin.errors.SimulationError` for a train that stalled before the window."""
    return kernel_features(ltd, track, spec.window(track), spec.kernel_settings())


def wagon_features(
    ltd: Any, track: Any, vehicle: int, spec: FeatureSpec = DEFAULT_SPEC
) -> np.ndarray:
    """The 9 features (9,) of wagon ``vehicle`` (1 = first wagon) alone: the row of
    :func:`feature_matrix` for it, from a record reduced to the wagon and its two couplers.
    For a run that ended before every wagon covered its window (a train brought to a stand
    under the air brake), where the whole matrix cannot be computed."""
    from types import SimpleNamespace

    position = np.asarray(ltd.position, dtype=float)
    force = np.asarray(ltd.coupler_force, dtype=float)
    n_v = position.shape[1]
    if not isinstance(vehicle, (int, np.integer)) or not 1 <= int(vehicle) < n_v:
        raise InvalidInputError(
            f"vehicle must be a wagon, an int in [1, {n_v - 1}], got {vehicle!r}"
        )
    v = int(vehicle)
    # The kernel reads wagon j's front coupler j - 1 and rear coupler j (none behind the last
    # vehicle): the vehicle ahead, the wagon, and (if it has a rear coupler) a copy of the wagon
    # as the vehicle behind, whose own features are not used.
    if v < n_v - 1:
        cols, couplers = [v - 1, v, v], [v - 1, v]
    else:
        cols, couplers = [v - 1, v], [v - 1]
    sub = SimpleNamespace(
        time=ltd.time,
        position=position[:, cols],
        coupler_force=force[:, couplers],
        stop_reason=getattr(ltd, "stop_reason", None),
    )
    return kernel_features(sub, track, spec.window(track), spec.kernel_settings())[0]


def features(ltd: Any, track: Any, spec: FeatureSpec = DEFAULT_SPEC) -> Any:
    """:func:`feature_matrix` as a DataFrame indexed by vehicle (name ``vehicle``), with the spec
    in ``attrs["feature_spec"]`` (the twin checks it)."""
    import pandas as pd

    x = feature_matrix(ltd, track, spec)
    out = pd.DataFrame(
        x,
        index=pd.Index(np.arange(1, x.shape[0] + 1), name="vehicle"),
        columns=pd.Index(FEATURE_COLUMNS),
        copy=False,
    )
    out.attrs["feature_spec"] = spec.to_dict()
    return out


def wagon_run(
    ltd: Any,
    track: Any,
    vehicle: int,
    speed_mps: float,
    spec: FeatureSpec = DEFAULT_SPEC,
    *,
    wagon: Any = None,
    **wagon_options: Any,
) -> Any:
    """Wagon ``vehicle`` of the LTD run through the wagon MB model, recorded over the spec's
    window after its run-in (:func:`railtwin.mb_run.run_wagon`): the expensive truth behind a
    dataset row and behind ``railtwin validate``."""
    from railtwin.mb_run import run_wagon

    return run_wagon(
        ltd,
        track,
        vehicle,
        speed_mps,
        spec.window(track),
        wagon=wagon,
        run_in_m=spec.run_in_m,
        **wagon_options,
    )


def safety_outputs(result: Any, track: Any, spec: FeatureSpec = DEFAULT_SPEC) -> dict[str, float]:
    """The 20 EN 14363 outputs of a wagon run that ended "ok", keyed by
    :data:`~railtwin.columns.OUTPUT_COLUMNS`, processed as ``spec`` says: over its window, on its
    grid step, with its low-pass cut-off and order, sliding window and percentiles
    (:meth:`FeatureSpec.output_settings`). The default spec gives exactly
    ``railtwin.en14363.safety_outputs(result, window=...)``."""
    raw = en14363.safety_outputs(
        result, window=spec.window(track), track=track, **spec.output_settings()
    )
    return {k: float(raw[k]) for k in OUTPUT_COLUMNS}


def wagon_outputs(
    ltd: Any,
    track: Any,
    vehicle: int,
    speed_mps: float,
    spec: FeatureSpec = DEFAULT_SPEC,
    *,
    wagon: Any = None,
    **wagon_options: Any,
) -> tuple[Any, dict[str, float]]:
    """(:func:`wagon_run`, its :func:`safety_outputs` with ``spec``); the outputs are NaN
    unless the run's status is "ok"."""
    result = wagon_run(ltd, track, vehicle, speed_mps, spec, wagon=wagon, **wagon_options)
    if str(result.status) != "ok":
        return result, dict.fromkeys(OUTPUT_COLUMNS, math.nan)
    return result, safety_outputs(result, track, spec)


__all__ = [
    "DEFAULT_SPEC",
    "FEATURE_SPEC_SCHEMA_VERSION",
    "FILTER_SETTLE_S",
    "FeatureSpec",
    "FeatureSpecWarning",
    "feature_matrix",
    "features",
    "run_ltd",
    "safety_outputs",
    "single_curve_track",
    "spec_of_dataset",
    "spec_of_model",
    "wagon_features",
    "wagon_outputs",
    "wagon_run",
]
