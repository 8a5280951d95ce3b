"""The digital twin: surrogate predictions of the EN 14363 safety outputs for every wagon of an
LTD run, at almost no cost (paper section 4: "an add-on module in an LTD simulator").

``DigitalTwin.load(MODELS)`` reads a model folder written by ``railtwin fit`` (one tuned scalar
model per safety output); ``twin.assess(ltd_result, track)`` computes the 9 surrogate inputs of
every wagon from the LTD run (:func:`railtwin.chain.feature_matrix`, with the FeatureSpec the
model was trained with), predicts the 20 outputs with
their standard deviations, checks them against the EN 14363 limits, gives the probability that
each output exceeds its limit, and says for each wagon whether its inputs lie inside the training
data, so that an extrapolated prediction is never mistaken for a safe one. The result is an
:class:`Assessment` of arrays; ``.table()`` turns it into a pandas table when one is wanted.

The std is the GP's predictive std (it grows away from the training data) or, for the paper's
LS-SVM and SVR, their constant RMS leave-one-out / cross-validation residual. A prediction y with
std s is taken as normal, so P(|y| > limit) = Phi((mu - limit) / s) + Phi((-limit - mu) / s).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, fields
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from railtwin._core import Consist
from railtwin.chain import FeatureSpec, feature_matrix, spec_of_model
from railtwin.columns import FEATURE_COLUMNS, OUTPUT_COLUMNS
from railtwin.constants import GRAVITY_MPS2
from railtwin.errors import InvalidInputError
from railtwin.features import _check_not_stalled, _ltd_arrays, record_verified

#: Central predictive interval drawn around the utilisation (plots).
BAND_LEVEL = 0.90

#: A wagon whose standardised distance to its nearest training sample exceeds this multiple of
#: the training set's own median nearest-neighbour distance is flagged as extrapolated. Estimate:
#: inside the sampled cloud a new point is on average about one typical spacing from a sample;
#: three spacings means it lies in a hole or outside the cloud.
DEFAULT_DISTANCE_FACTOR = 3.0


@dataclass(frozen=True, eq=False)
class Assessment:
    """The twin's verdict on every wagon of one LTD run, as arrays (rows = wagons front to rear,
    ``vehicles`` their indices, 1 = behind the locomotive); :meth:`table` is the same as a
    pandas table, built once on request.

    ``features`` (n, d) the surrogate inputs (columns ``input_names``); ``prediction`` and
    ``std`` (n, m) the outputs (columns ``output_names``) and their std (see ``std_kind``);
    ``limits`` (m,) the EN 14363 limits; ``utilisation`` (n, m) |prediction| / limit;
    ``p_exceed`` (n, m) the probability that |output| exceeds its limit; ``exceeded`` (n, m) the
    prediction exceeds it; ``in_range`` (n, d) each input inside its training range;
    ``training_distance`` (n,) the standardised distance to the nearest training sample;
    ``extrapolated`` (n,) outside the training data (see :meth:`DigitalTwin._flags`);
    ``feature_spec`` how the features were computed (the model's own).
    """

    vehicles: np.ndarray
    input_names: tuple[str, ...]
    output_names: tuple[str, ...]
    features: np.ndarray
    prediction: np.ndarray
    std: np.ndarray
    limits: np.ndarray
    utilisation: np.ndarray
    p_exceed: np.ndarray
    exceeded: np.ndarray
    in_range: np.ndarray
    training_distance: np.ndarray
    extrapolated: np.ndarray
    std_kind: str
    feature_spec: FeatureSpec

    @property
    def max_utilisation(self) -> np.ndarray:
        return self.utilisation.max(axis=1, initial=0.0)

    @property
    def max_p_exceed(self) -> np.ndarray:
        return self.p_exceed.max(axis=1, initial=0.0)

    @property
    def n_exceeded(self) -> np.ndarray:
        return self.exceeded.sum(axis=1)

    def table(self) -> pd.DataFrame:
        """One row per wagon (index ``vehicle``). Columns: the features; the outputs and their
        ``std_<output>``; ``util_<output>``, ``p_exceed_<output>``, ``exceeded_<output>``;
        ``n_exceeded``, ``max_utilisation``, ``worst_output``, ``max_p_exceed``,
        ``riskiest_output``; ``in_range_<input>``, ``training_distance``, ``extrapolated``.
        ``attrs``: ``limits`` (output -> limit), ``std_kind``, ``feature_spec``. Built on the
        first call and kept (the same object is returned afterwards)."""
        return self._table

    @cached_property
    def _table(self) -> pd.DataFrame:
        names = list(self.output_names)
        index = pd.Index(self.vehicles, name="vehicle")
        numeric = pd.DataFrame(
            np.column_stack(
                [
                    self.features,
                    self.prediction,
                    self.std,
                    self.utilisation,
                    self.p_exceed,
                    self.max_utilisation,
                    self.max_p_exceed,
                    self.training_distance,
                ]
            ),
            index=index,
            columns=[
                *self.input_names,
                *names,
                *(f"std_{c}" for c in names),
                *(f"util_{c}" for c in names),
                *(f"p_exceed_{c}" for c in names),
                "max_utilisation",
                "max_p_exceed",
                "training_distance",
            ],
        )
        flags = pd.DataFrame(
            np.column_stack([self.exceeded, self.in_range, self.extrapolated]),
            index=index,
            columns=[
                *(f"exceeded_{c}" for c in names),
                *(f"in_range_{n}" for n in self.input_names),
                "extrapolated",
            ],
        )
        label = np.array(names, dtype=object)
        counts = pd.DataFrame(
            {
                "n_exceeded": self.n_exceeded,
                "worst_output": label[self.utilisation.argmax(axis=1)] if names else "",
                "riskiest_output": label[self.p_exceed.argmax(axis=1)] if names else "",
            },
            index=index,
        )
        table = pd.concat([numeric, counts, flags], axis=1)
        table.attrs["limits"] = dict(zip(names, self.limits.tolist()))
        table.attrs["std_kind"] = self.std_kind
        table.attrs["feature_spec"] = self.feature_spec.to_dict()
        return table


#: What a :class:`DigitalTwin` keeps for its own process only (see ``__getstate__``).
_PER_PROCESS = (
    "_kernel",
    "_plans",
    "_plan_of",
    "_geometry_of",
    "_axle_of",
    "_vehicles",
    "_limits_cache",
)


class DigitalTwin:
    """Surrogate safety assessment of every wagon of an LTD run.

    Parameters
    ----------
    surrogate:
        A fitted :class:`railtwin.surrogate.MultiOutputSurrogate`: it records the training
        inputs' ranges and spacing, which the extrapolation flags use, and the
        :class:`~railtwin.chain.FeatureSpec` its training features were computed with
        (``feature_spec_``), which the twin computes the features with.
    distance_factor:
        Threshold of the distance flag, in units of the training set's median nearest-neighbour
        distance.
    spec:
        The feature spec to serve with. Leave it out to use the model's. A spec that differs
        from the one the model records is refused (:class:`InvalidInputError`): the model would
        be fed features computed differently from those it learnt from. For a model that records
        none (saved by an older railtwin) it is taken as given; without it the default spec is
        assumed with a :class:`~railtwin.chain.FeatureSpecWarning`.
    source:
        Where the model came from (a folder), for messages; ``load`` sets it.
    """

    def __init__(
        self,
        surrogate: Any,
        distance_factor: float = DEFAULT_DISTANCE_FACTOR,
        *,
        spec: FeatureSpec | None = None,
        source: str | None = None,
    ) -> None:
        self.surrogate = surrogate
        self.input_names = tuple(getattr(surrogate, "input_names_", FEATURE_COLUMNS))
        self.output_names = tuple(getattr(surrogate, "output_names_", OUTPUT_COLUMNS))
        if set(self.input_names) != set(FEATURE_COLUMNS):
            raise InvalidInputError(
                f"model inputs {self.input_names} are not the twin's features {FEATURE_COLUMNS}"
            )
        # column order of the model's inputs in the chain's feature matrix
        self._order = [FEATURE_COLUMNS.index(n) for n in self.input_names]
        self._identity_order = self._order == list(range(len(FEATURE_COLUMNS)))
        if not (np.isfinite(distance_factor) and distance_factor > 0):
            raise InvalidInputError(f"distance_factor must be > 0, got {distance_factor}")
        self.distance_factor = float(distance_factor)
        inputs = str(getattr(surrogate, "inputs", "paper"))
        block = getattr(surrogate, "feature_spec_", None)
        if spec is not None and block is None:
            self.spec = spec.with_inputs(inputs)
        else:
            where = f"{source}/model.json" if source else "the model's model.json"
            self.spec = spec_of_model(block, where=where, inputs=inputs)
            if spec is not None:
                diffs = self.spec.differences(spec.with_inputs(inputs))
                if diffs:
                    raise InvalidInputError(
                        "the model was trained on features computed with another spec than the "
                        f"one given ({'; '.join(diffs)}; the model's first): serve it with its "
                        "own spec (leave spec out), or fit a model on data built with the "
                        "settings you want"
                    )
        self.last_timings: dict[str, float] = {}
        self._start_in_process()

    def _start_in_process(self) -> None:
        """What the twin keeps for its own process only (:data:`_PER_PROCESS`): the compiled
        kernel and, empty until the first runs, what it keeps from the last ones."""
        self._limits_cache: dict[tuple[float, float], np.ndarray] = {}
        self._geometry_of: tuple[Any, _Geometry] | None = None
        # the last consist (frozen, so its identity fixes its masses) and its axle load, N
        self._axle_of: tuple[Any, float] | None = None
        # the wagon numbers 1..n of an assessment, read-only and shared, per n
        self._vehicles: dict[int, np.ndarray] = {}
        # the last (track, consist, axle_load_n, wagons, the kernel's plan): see _plan
        self._plan_of: tuple[Any, Any, float | None, int, Any] | None = None
        self._kernel = _native_kernel(self.surrogate, self.spec) if self._identity_order else None
        # whether the kernel makes the Assessment itself (TwinKernel.assess_into,
        # ArdTwinKernel.assess_into; False only to compare with the tuple call in the tests)
        self._plans = hasattr(self._kernel, "assess_into")

    def __getstate__(self) -> dict[str, Any]:
        """The twin for another process (a process pool, a Dask worker): the model, its spec
        and settings. The compiled kernel and what is kept from the last runs (tracks,
        consists, plans, the shared read-only limits and wagon numbers) belong to this process
        and are made anew there. Not a file format: a model is kept as its folder
        (``MultiOutputSurrogate.save`` / :meth:`load`)."""
        state = self.__dict__.copy()
        for name in _PER_PROCESS:
            state.pop(name, None)
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self._start_in_process()

    @property
    def engine(self) -> str:
        """ "native" (features, prediction and verdict in one compiled call: the LS-SVM and
        SVR by :class:`railtwin._core.TwinKernel`, the GP and LS-SVM-ARD with the RBF kernel by
        :class:`railtwin._core.ArdTwinKernel`) or "python" (the kernel features, then the numpy
        predictor: the Matern GPs)."""
        return "python" if self._kernel is None else "native"

    @classmethod
    def load(cls, models: str | Path, **kwargs: Any) -> DigitalTwin:
        """A twin from a model folder written by ``railtwin fit`` (or
        ``MultiOutputSurrogate.save``)."""
        from railtwin.surrogate import MultiOutputSurrogate

        kwargs.setdefault("source", str(models))
        return cls(MultiOutputSurrogate.load(models), **kwargs)

    def _check_spec(self, feats: pd.DataFrame) -> None:
        """Refuse a features table whose recorded spec differs from the model's."""
        block = feats.attrs.get("feature_spec") if hasattr(feats, "attrs") else None
        if block is None:
            return
        diffs = self.spec.differences(FeatureSpec.from_dict(block), inputs=False)
        if diffs:
            raise InvalidInputError(
                "the features were computed with another spec than the model was trained on ("
                + "; ".join(diffs)
                + "; the model's first): compute them with railtwin.chain.features(ltd, track, "
                "twin.spec)"
            )

    def _inputs(self, feats: pd.DataFrame) -> np.ndarray:
        self._check_spec(feats)
        if tuple(feats.columns) == self.input_names:  # the chain's own order: no reindexing
            return feats.to_numpy(dtype=float)
        missing = [c for c in self.input_names if c not in feats.columns]
        if missing:
            raise InvalidInputError(f"features table lacks columns {missing}")
        return feats.loc[:, list(self.input_names)].to_numpy(dtype=float)

    def features(self, ltd_result: Any, track: Any = None) -> pd.DataFrame:
        """The features of every wagon of the run, computed with the model's spec."""
        from railtwin.chain import features

        return features(ltd_result, _track_of_run(ltd_result, track), self.spec)

    def predict_features(self, feats: pd.DataFrame) -> pd.DataFrame:
        """Predicted outputs (columns = output names) for a table of features (one computed with
        another spec than the model's is refused)."""
        y = np.asarray(self.surrogate.predict(self._inputs(feats)), dtype=float)
        return pd.DataFrame(y, index=feats.index, columns=list(self.output_names))

    @property
    def std_kind(self) -> str:
        """ "predictive" (GP: the std of each prediction) or "residual" (the model's constant
        RMS LOO / CV residual)."""
        return "predictive" if getattr(self.surrogate, "has_predictive_std", False) else "residual"

    def _flags(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(outside (n, d), distance (n,), extrapolated (n,)) for inputs ``x`` (n, d): an input
        outside its training range, or the point farther from the training set than
        ``distance_factor`` times the training samples' median spacing, is an extrapolation."""
        outside = np.asarray(self.surrogate.out_of_range(x), dtype=bool)
        dist = np.asarray(self.surrogate.distance_to_training(x), dtype=float)
        spacing = float(self.surrogate.nn_distance_["p50"])
        return outside, dist, outside.any(axis=1) | (dist > self.distance_factor * spacing)

    def domain_flags(self, feats: pd.DataFrame) -> pd.DataFrame:
        """Per-input in-range flags, the standardised distance to the nearest training sample, and
        the overall ``extrapolated`` flag (see :meth:`_flags`)."""
        outside, dist, far = self._flags(self._inputs(feats))
        out = pd.DataFrame(
            ~outside, index=feats.index, columns=[f"in_range_{n}" for n in self.input_names]
        )
        out["training_distance"] = dist
        out["extrapolated"] = far
        return out

    def _limits(self, axle_load_n: float, radius_m: float) -> np.ndarray:
        """The limit of each output (m,), kept per (axle load, radius): the twin runs after every
        LTD run, mostly on the same train and few curves."""
        key = (axle_load_n, radius_m)
        lim = self._limits_cache.get(key)
        if lim is None:
            from railtwin import en14363

            limits = en14363.limits(axle_load_n, radius_m=radius_m)
            lim = np.array([limits[c].value for c in self.output_names], dtype=float)
            lim.flags.writeable = False  # shared by every assessment of this train and curve
            if len(self._limits_cache) > 64:
                self._limits_cache.clear()
            self._limits_cache[key] = lim
        return lim

    def assess(
        self,
        ltd_result: Any,
        track: Any = None,
        *,
        axle_load_n: float | None = None,
    ) -> Assessment:
        """Every wagon of the run: the features (computed with the model's spec), the predicted
        outputs with their std, the EN 14363 limits, utilisations and exceedance probabilities,
        and the extrapolation flags, as an :class:`Assessment` of arrays (``.table()`` gives
        the pandas table). ``axle_load_n`` defaults to the mean wagon weight per axle of the
        consist (4 axles per wagon).

        ``track`` defaults to the track the LTD run was made on (``ltd_result.track``); another
        track than the run's is an :class:`InvalidInputError` (its curve would be assessed with
        the forces of a different one). The work is done on numpy arrays and no table is built:
        the twin runs after every LTD run, so its cost counts (``last_timings``).
        """
        track = _track_of_run(ltd_result, track)
        if self._kernel is not None:
            return self._assess_native(self._kernel, ltd_result, track, axle_load_n)
        t0 = time.perf_counter()
        feats = feature_matrix(ltd_result, track, self.spec)
        x = feats if self._identity_order else feats[:, self._order]
        t1 = time.perf_counter()
        if hasattr(self.surrogate, "predict_with_flags"):  # one pass over the inputs
            pred, std, outside, dist = self.surrogate.predict_with_flags(x)
            spacing = float(self.surrogate.nn_distance_["p50"])
            far = outside.any(axis=1) | (dist > self.distance_factor * spacing)
        else:
            pred, std = self.surrogate.predict(x, return_std=True)
            pred, std = np.asarray(pred, dtype=float), np.asarray(std, dtype=float)
            outside, dist, far = self._flags(x)
        t2 = time.perf_counter()
        radius = float(feats[0, 0]) if len(feats) else float("nan")  # FEATURE_COLUMNS[0]
        lim = self._limits(self._axle_load(ltd_result, axle_load_n), radius)
        util = np.abs(pred) / lim
        out = self._assessment(
            x,
            pred,
            std,
            lim,
            util,
            exceedance_probability(pred, std, lim),
            util > 1.0,
            ~outside,
            dist,
            far,
        )
        t3 = time.perf_counter()
        self.last_timings = {
            "features_s": t1 - t0,
            "predict_s": t2 - t1,
            "limits_s": t3 - t2,
            "total_s": t3 - t0,
        }
        return out

    def _assessment(
        self,
        x: np.ndarray,
        pred: np.ndarray,
        std: np.ndarray,
        lim: np.ndarray,
        util: np.ndarray,
        p_exceed: np.ndarray,
        exceeded: np.ndarray,
        in_range: np.ndarray,
        dist: np.ndarray,
        far: np.ndarray,
    ) -> Assessment:
        """The :class:`Assessment` of both engines' arrays."""
        return Assessment(
            **self._fixed_fields(len(x), lim),
            features=x,
            prediction=pred,
            std=std,
            utilisation=util,
            p_exceed=p_exceed,
            exceeded=exceeded,
            in_range=in_range,
            training_distance=dist,
            extrapolated=far,
        )

    def _fixed_fields(self, wagons: int, lim: np.ndarray) -> dict[str, Any]:
        """The :class:`Assessment` fields that the twin, the train and the curve fix (not the
        run): the wagon numbers, the names, the limits, the std kind and the feature spec."""
        return {
            "vehicles": self._vehicles_of(wagons),
            "input_names": self.input_names,
            "output_names": self.output_names,
            "limits": lim,
            "std_kind": self.std_kind,
            "feature_spec": self.spec,
        }

    def _geometry(self, track: Any) -> _Geometry:
        """The window and curve of ``track`` (kept for the last track: a twin follows the
        LTD runs of one line; tracks are immutable)."""
        kept = self._geometry_of
        if kept is not None and kept[0] is track:
            return kept[1]
        from railtwin.features import _full_curve

        win = self.spec.window(track)
        curve = _full_curve(track)
        geom = _Geometry(
            window=(win.start_m, win.end_m),
            curve=(curve["_start_m"], curve["curve_length_m"]),
            curve_row=tuple(float(curve[c]) for c in FEATURE_COLUMNS[:4]),
        )
        self._geometry_of = (track, geom)
        return geom

    def _vehicles_of(self, n: int) -> np.ndarray:
        """The wagon numbers 1..n, read-only and shared by every assessment of n wagons."""
        vehicles = self._vehicles.get(n)
        if vehicles is None:
            vehicles = np.arange(1, n + 1)
            vehicles.flags.writeable = False
            if len(self._vehicles) > 64:  # (a bounded cache, like the limits')
                self._vehicles.clear()
            self._vehicles[n] = vehicles
        return vehicles

    def _assess_native(
        self, kernel: Any, ltd_result: Any, track: Any, axle_load_n: float | None
    ) -> Assessment:
        """:meth:`assess` in one compiled call (:class:`railtwin._core.TwinKernel` or
        :class:`railtwin._core.ArdTwinKernel`; the latter leaves the rare GP entries whose
        low-rank std bound is too loose to :meth:`_exact_std`).

        Right after an LTD run every cache is cold, and each Python or numpy call here costs
        microseconds (about 1 % of the run for a handful): so the LTD's own verified arrays go
        to the kernel as they are, the axle load, limits, geometry and wagon numbers are kept
        from the last run, and the kernel returns the :class:`Assessment` itself, from the
        run's :meth:`_plan` (the tuple's unpacking and the dataclass's construction alone cost
        some 30 us); the ARD kernel calls back :meth:`_fill_exact_std` for its rare loose std
        bounds."""
        t0 = time.perf_counter()
        verified = record_verified(ltd_result)
        if verified:  # the LTD's read-only float64 arrays, of the right shapes by construction
            time_s = ltd_result.time
            position = ltd_result.position
            force = ltd_result.coupler_force
        else:
            time_s, position, force = _ltd_arrays(ltd_result)
        if getattr(ltd_result, "stop_reason", None) == "stalled":
            _check_not_stalled(ltd_result, position, time_s, self.spec.window(track))
        if self._plans:
            plan = self._plan(ltd_result, track, axle_load_n, position)
            out = kernel.assess_into(plan, time_s, position, force, not verified)
        else:
            out = self._assess_arrays(
                kernel, ltd_result, track, axle_load_n, verified, time_s, position, force
            )
        total = time.perf_counter() - t0
        # the two compiled parts as the kernel timed them; "limits_s" is the rest (the Python
        # around the call, the arrays handed over, any exact std)
        features_s, predict_s = kernel.last_timings
        self.last_timings = {
            "features_s": features_s,
            "predict_s": predict_s,
            "limits_s": max(total - features_s - predict_s, 0.0),
            "total_s": total,
        }
        return out

    def _assess_arrays(
        self,
        kernel: Any,
        ltd_result: Any,
        track: Any,
        axle_load_n: float | None,
        verified: bool,
        time_s: np.ndarray,
        position: np.ndarray,
        force: np.ndarray,
    ) -> Assessment:
        """The compiled call that returns the assessment's arrays (either kernel's ``assess``),
        and the :class:`Assessment` of them: what ``assess_into`` makes in one call (the tests
        hold the two to the same object)."""
        geom = self._geometry(track)
        lim = self._limits(self._axle_load(ltd_result, axle_load_n), geom.curve_row[0])
        x, pred, std, util, p_exc, exceeded, in_range, dist, far, *exact = kernel.assess(
            time_s,
            position,
            force,
            window=geom.window,
            curve=geom.curve,
            curve_row=geom.curve_row,
            limits=lim,
            distance_threshold=self.distance_factor * self._spacing,
            check=not verified,
        )
        if exact and exact[0] is not None:  # the ARD kernel's rare loose std bounds
            self._exact_std(x, pred, std, p_exc, lim, exact[0])
        return self._assessment(x, pred, std, lim, util, p_exc, exceeded, in_range, dist, far)

    def _plan(
        self, ltd_result: Any, track: Any, axle_load_n: float | None, position: np.ndarray
    ) -> Any:
        """The :class:`railtwin._core.AssessPlan` of a run for the kernel's ``assess_into``: what
        the track (window, curve, curve row) and the train (the axle load, so the limits; the
        wagon numbers) fix, and the :class:`Assessment`'s other fields. Kept for the last
        track, train and wagon count when they cannot change under it: the track is
        immutable, the axle load a frozen :class:`~railtwin.Consist`'s or the one given (as
        :meth:`_axle_load` keeps it)."""
        consist = getattr(ltd_result, "consist", None)
        wagons = position.shape[1] - 1
        kept = self._plan_of
        if (
            kept is not None
            and kept[0] is track
            and kept[1] is consist
            and kept[2] == axle_load_n
            and kept[3] == wagons
        ):
            return kept[4]
        from railtwin._core import AssessPlan

        geom = self._geometry(track)
        lim = self._limits(self._axle_load(ltd_result, axle_load_n), geom.curve_row[0])
        fields: dict[str, Any] = dict.fromkeys(_ASSESSMENT_FIELDS)  # (in their order)
        fields.update(self._fixed_fields(wagons, lim))
        plan = AssessPlan(
            window=geom.window,
            curve=geom.curve,
            curve_row=geom.curve_row,
            limits=lim,
            distance_threshold=self.distance_factor * self._spacing,
            assessment=Assessment,
            fields=fields,
            exact_std=self._fill_exact_std if getattr(self._kernel, "has_std", False) else None,
        )
        if axle_load_n is not None or isinstance(consist, Consist):
            self._plan_of = (track, consist, axle_load_n, wagons, plan)
        return plan

    def _fill_exact_std(self, out: Assessment, needs_exact: np.ndarray) -> None:
        """:meth:`_exact_std` on the arrays of the kernel's own assessment ``out`` (fresh for
        this run: filled in place before the twin returns it)."""
        self._exact_std(
            out.features, out.prediction, out.std, out.p_exceed, out.limits, needs_exact
        )

    def _exact_std(
        self,
        x: np.ndarray,
        pred: np.ndarray,
        std: np.ndarray,
        p_exceed: np.ndarray,
        lim: np.ndarray,
        needs_exact: np.ndarray,
    ) -> None:
        """The exact GP std (and its exceedance probability) in place of the native engine's
        low-rank one at the entries ``needs_exact`` (n, m), where its error bound exceeds the
        model's ``std_rtol``: the variance from the Cholesky factor the numpy predictor keeps
        (``ARDPredictor.exact_var``), as the numpy chain computes it. Rare: a wagon far from
        everything the training set resolves."""
        sur = self.surrogate
        rows = np.flatnonzero(needs_exact.any(axis=1))
        bad = needs_exact[rows]
        var = sur._predictor.exact_var(sur._scaled(x[rows]), bad)
        r, c = np.nonzero(bad)
        s = np.sqrt(np.maximum(var[r, c], 0.0)) * sur.output_scale_[c]
        std[rows[r], c] = s
        p_exceed[rows[r], c] = exceedance_probability(pred[rows[r], c], s, lim[c])

    @cached_property
    def _spacing(self) -> float:
        """The median nearest-neighbour distance of the training inputs (fitted state)."""
        return float(self.surrogate.nn_distance_["p50"])

    def _axle_load(self, ltd_result: Any, axle_load_n: float | None) -> float:
        """:func:`_axle_load`, kept for the last consist (a frozen object: the same object has
        the same masses)."""
        if axle_load_n is not None:
            return float(axle_load_n)
        consist = getattr(ltd_result, "consist", None)
        kept = self._axle_of
        if kept is not None and kept[0] is consist:
            return kept[1]
        load = _axle_load(ltd_result, None)
        if isinstance(consist, Consist):  # frozen (anything else may change: not kept)
            self._axle_of = (consist, load)
        return load


#: The fields of an :class:`Assessment`, in their order.
_ASSESSMENT_FIELDS = tuple(f.name for f in fields(Assessment))


@dataclass(frozen=True)
class _Geometry:
    """What the twin needs of a track: the assessment window and the full curve (m), and the
    curve's four surrogate inputs (FEATURE_COLUMNS[:4])."""

    window: tuple[float, float]
    curve: tuple[float, float]
    curve_row: tuple[float, ...]


def _axle_load(ltd_result: Any, axle_load_n: float | None) -> float:
    """The given axle load, or the consist's mean wagon weight per axle (4 axles), N."""
    if axle_load_n is not None:
        return float(axle_load_n)
    masses = np.asarray(ltd_result.consist.masses, dtype=float)[1:]
    return float(masses.mean() * GRAVITY_MPS2 / 4.0)


def _native_kernel(surrogate: Any, spec: FeatureSpec) -> Any:
    """The compiled kernel of a surrogate served with ``spec``: :class:`railtwin._core.TwinKernel`
    for an LS-SVM or SVR, :class:`railtwin._core.ArdTwinKernel` for a GP (with its std bases)
    or LS-SVM-ARD with the RBF kernel; None for anything else (a Matern GP) or a build without
    them."""
    try:
        from railtwin._core import TwinKernel
    except ImportError:
        return None
    method = getattr(surrogate, "method", None)
    if method in ("gp", "lssvm-ard"):
        return _native_ard_kernel(surrogate, spec)
    if method not in ("lssvm", "svr"):
        return None
    models = surrogate.models_
    return TwinKernel(
        train=np.ascontiguousarray(surrogate.X_train_scaled_, dtype=float),
        sigma=[float(mo.sigma) for mo in models],
        support=[np.asarray(mo.support, dtype=np.int64).tolist() for mo in models],
        dual_coef=[np.asarray(mo.dual_coef, dtype=float).tolist() for mo in models],
        intercept=[float(mo.intercept) for mo in models],
        residual_std=[float(mo.residual_std) for mo in models],
        **_kernel_common(surrogate, spec),
    )


def _kernel_common(surrogate: Any, spec: FeatureSpec) -> dict[str, Any]:
    """The arguments both native kernels take alike: the input transform, the training range,
    the standardisation and the feature processing settings."""
    settings = spec.kernel_settings()
    return {
        "transform": str(surrogate.inputs),
        "raw_min": np.asarray(surrogate.input_min_, dtype=float),
        "raw_max": np.asarray(surrogate.input_max_, dtype=float),
        "feature_mean": np.asarray(surrogate.input_mean_, dtype=float),
        "feature_scale": np.asarray(surrogate.input_scale_, dtype=float),
        "output_mean": np.asarray(surrogate.output_mean_, dtype=float),
        "output_scale": np.asarray(surrogate.output_scale_, dtype=float),
        "cutoff_hz": settings["cutoff_hz"],
        "order": settings["order"],
        "sliding_window_m": settings["sliding_window_m"],
        "grid_step_m": settings["grid_step_m"],
        "settle_s": settings["settle_s"],
        "percentiles": settings["percentiles"],
        "physics_columns": _physics_columns(surrogate),
    }


def _physics_columns(surrogate: Any) -> tuple[int, int, int] | None:
    """The raw columns of radius, superelevation and mean speed for the "physics" inputs."""
    if str(surrogate.inputs) != "physics":
        return None
    names = list(surrogate.input_names_)
    return (
        names.index("radius_m"),
        names.index("superelevation_m"),
        names.index("mean_speed_mps"),
    )


def _native_ard_kernel(surrogate: Any, spec: FeatureSpec) -> Any:
    """The :class:`railtwin._core.ArdTwinKernel` of a GP or LS-SVM-ARD surrogate, from the
    arrays of its fitted :class:`~railtwin.surrogate.predict.ARDPredictor`; None for a kernel
    other than the RBF, or a GP without std bases."""
    try:
        from railtwin._core import ArdTwinKernel
    except ImportError:
        return None
    predictor: Any = getattr(surrogate, "_predictor", None)
    if getattr(predictor, "kernel", None) != "rbf" or not hasattr(predictor, "outputs"):
        return None
    gp = surrogate.method == "gp"
    if gp and not predictor.has_std:
        return None
    outputs = predictor.outputs
    std: dict[str, Any] = {}
    if gp:
        std = {
            "noise": np.array([o.noise for o in outputs], dtype=float),
            "std_basis": [np.ascontiguousarray(o.std_basis, dtype=float) for o in outputs],
            "std_eigenvalues": [np.asarray(o.std_eigenvalues, dtype=float) for o in outputs],
            "std_rtol": predictor.std_rtol,
        }
    return ArdTwinKernel(
        train=np.ascontiguousarray(predictor.X_train, dtype=float),
        length_scale=np.array([o.length_scale for o in outputs], dtype=float),
        amplitude=np.array([o.amplitude for o in outputs], dtype=float),
        dual_coef=np.array([o.dual_coef for o in outputs], dtype=float),
        intercept=np.array([o.intercept for o in outputs], dtype=float),
        # (the GP's std comes from its bases: its residual std is undefined, NaN)
        residual_std=np.array(
            [0.0 if gp else mo.residual_std for mo in surrogate.models_], dtype=float
        ),
        **_kernel_common(surrogate, spec),
        **std,
    )


def _track_of_run(ltd_result: Any, track: Any) -> Any:
    """The track to assess: the run's own, or ``track`` if it is the same line."""
    run_track = getattr(ltd_result, "track", None)
    if track is None:
        if run_track is None:
            raise InvalidInputError("the LTD result carries no track: give the track it ran on")
        return run_track
    if run_track is not None and run_track is not track:
        try:
            same = run_track.sections() == track.sections()
        except AttributeError:
            raise InvalidInputError(f"track must be a railtwin.Track, got {track!r}") from None
        if not same:
            a, b = run_track.sections(), track.sections()
            i = next((k for k, (x, y) in enumerate(zip(a, b)) if x != y), min(len(a), len(b)))
            where = (
                f"section {i}: {a[i]} in the run, {b[i]} given"
                if i < min(len(a), len(b))
                else f"{len(a)} sections in the run, {len(b)} given"
            )
            raise InvalidInputError(
                f"the LTD run was made on another track than the given one ({where}): assess a "
                "run with the track it ran on (or leave the track out)"
            )
    return track


def exceedance_probability(mean: np.ndarray, std: np.ndarray, limit: np.ndarray) -> np.ndarray:
    """P(|y| > limit) for y ~ N(mean, std^2), elementwise (limit broadcast along rows); a zero
    std gives 0 or 1."""
    from scipy.special import ndtr

    mean, std = np.asarray(mean, dtype=float), np.asarray(std, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        p = ndtr((mean - limit) / std) + ndtr((-limit - mean) / std)
    sure = std <= 0
    if np.any(sure):
        p = np.where(sure, (np.abs(mean) > limit).astype(float), p)
    return np.clip(p, 0.0, 1.0)


def utilisation_band(
    mean: np.ndarray, std: np.ndarray, limit: np.ndarray | float, level: float = BAND_LEVEL
) -> tuple[np.ndarray, np.ndarray]:
    """The central ``level`` interval of y ~ N(mean, std^2) as utilisation |y| / limit:
    (low, high); an interval that contains 0 starts at 0."""
    from scipy.special import ndtri

    z = float(ndtri(0.5 + level / 2.0))
    lo, hi = mean - z * std, mean + z * std
    a, b = np.abs(lo), np.abs(hi)
    low = np.where((lo <= 0) & (hi >= 0), 0.0, np.minimum(a, b))
    return low / limit, np.maximum(a, b) / limit


__all__ = [
    "BAND_LEVEL",
    "DEFAULT_DISTANCE_FACTOR",
    "Assessment",
    "DigitalTwin",
    "exceedance_probability",
    "utilisation_band",
]
