"""The 16-body freight wagon on two Y25 bogies (paper section 3.2), loaded by LTD coupler forces.

The model lives in Rust (``wagon_mb::vehicle``): carbody as two halves with a torsion spring, two
Y25 frames, four wheelsets with their eight axle boxes; Y25 primary (tare and load springs,
Lenoir friction vertically and laterally, axle-box guide clearances), centre bowl with yaw
friction and side bearers with preload and friction; S1002/UIC60 wheel-rail contact (Polach) on a
track-following frame. All parameters, with their sources, are in one TOML file
(:meth:`Wagon.default_parameter_file`).

Example::

    import railtwin
    wagon = railtwin.Wagon.paper_default()
    track = railtwin.Track.single_curve(600.0, 0.10, 0.001, 200.0)
    out = railtwin.wagon.simulate(wagon, track, 24.0, front_force=([0.0], [-80e3]),
                                  rear_force=([0.0], [-80e3]))
    out.status, out.Y.shape
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from railtwin import _core
from railtwin._core import ContactModel
from railtwin.errors import InvalidInputError

__all__ = ["STATUSES", "Wagon", "WagonResult", "simulate"]

#: Status strings a run can end with.
STATUSES: tuple[str, ...] = (
    "ok",
    "derailed",
    "wheel_lift",
    "diverged",
    "cannot_pass",
    "invalid",
    "stopped",
)

FloatArray = npt.NDArray[np.float64]


class Wagon:
    """Parameters of the wagon (immutable; build variants with :meth:`with_parameters`)."""

    def __init__(self, native: Any) -> None:
        if not isinstance(native, _core.Wagon):
            raise InvalidInputError(
                "use Wagon.paper_default(), Wagon.from_file() or Wagon.from_parameters()"
            )
        self._native = native

    @classmethod
    def paper_default(cls) -> Wagon:
        """The paper's wagon: 90 t (22.5 t per axle) on two Y25 bogies."""
        return cls(_core.Wagon.paper_default())

    @classmethod
    def from_file(cls, path: str | Path) -> Wagon:
        """Reads a TOML parameter file (same layout as :meth:`default_parameter_file`)."""
        return cls(_core.Wagon.from_file(Path(path)))

    @classmethod
    def from_toml(cls, text: str) -> Wagon:
        """Parses TOML parameter text."""
        return cls(_core.Wagon.from_toml(text))

    @classmethod
    def from_parameters(cls, parameters: dict[str, Any]) -> Wagon:
        """From a complete nested dict as returned by :attr:`parameters`.

        Validated in Rust: an unknown name, a value of the wrong type, a NaN or infinite number
        or a value out of its physical range raises :class:`InvalidInputError` naming the
        parameter (``section.name``).
        """
        return cls(_core.Wagon.from_parameters(parameters))

    @staticmethod
    def default_parameter_file() -> str:
        """The documented default parameter file (TOML, with the source of every value)."""
        return str(_core.Wagon.default_parameter_file())

    @property
    def parameters(self) -> dict[str, Any]:
        """All parameters as a nested dict (a copy), SI units as named."""
        return self._native.parameters()  # a fresh dict on every call

    def with_parameters(self, **sections: dict[str, Any]) -> Wagon:
        """A copy with some values changed, e.g. ``with_parameters(carbody={"half_mass_kg": 30e3})``.

        All other values are kept exactly. Unknown sections or names, values of the wrong type
        and values :meth:`from_parameters` would refuse raise :class:`InvalidInputError` naming
        them.
        """
        return Wagon(self._native.with_parameters(sections))

    def to_toml(self) -> str:
        """The parameters as TOML text (for `from_file`)."""
        return str(self._native.to_toml())

    @property
    def total_mass(self) -> float:
        """Total mass, kg."""
        return float(self._native.total_mass)

    def __repr__(self) -> str:
        return repr(self._native)


@dataclass(frozen=True)
class WagonResult:
    """Output of :func:`simulate`. Time series are sampled at ``output_rate``; forces are means
    over each output interval.

    Wheel columns follow ``railtwin.columns.WHEELS`` (11 = wheelset 1 right, 12 = wheelset 1
    left, 21, ...; wheelset 1 leads). ``Q`` is the vertical wheel force; ``Y`` the lateral force
    of the wheel on its rail, positive towards the outside (field side) of that rail, so a
    flanging wheel has ``Y > 0``; ``sum_Y`` the lateral force of each wheelset on the track,
    positive to the left (track frame). Body states are relative to the track frame at each
    body's position (m, rad).
    """

    time: FloatArray
    s: FloatArray
    speed: FloatArray
    Q: FloatArray
    Y: FloatArray
    sum_Y: FloatArray
    static_Q: FloatArray
    #: (n_t, 6): y, z, roll front half, roll rear half, pitch, yaw.
    carbody: FloatArray
    #: (n_t, 2, 5): per bogie y, z, roll, pitch, yaw.
    bogies: FloatArray
    #: (n_t, 4, 5): per wheelset y, z, roll, yaw, spin rate (rad/s).
    wheelsets: FloatArray
    #: (n_t, 8, 2): lateral, vertical displacement of each axle box (paper wheel order).
    axle_boxes: FloatArray
    #: (n_t, 8): primary spring-nest compression, m.
    primary_compression: FloatArray
    status: str
    status_reason: str
    dt: float
    steps: int
    extras: dict[str, Any] = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        """Whether the run reached its end."""
        return self.status == "ok"

    @property
    def YQ(self) -> FloatArray:
        """Y/Q of each wheel (n_t, 8); NaN where the wheel is unloaded."""
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(self.Q > 0.0, self.Y / self.Q, np.nan)


#: The fields of WagonResult that the typed record of the run (``_core.WagonRun``) carries.
_RUN_FIELDS = tuple(f.name for f in fields(WagonResult) if f.name != "extras")


def _shift(x: Any) -> float:
    try:
        return float(x)
    except (TypeError, ValueError):
        raise InvalidInputError("initial_wheelset_shift must be a number (m)") from None


def _force_function(name: str, f: Any) -> tuple[FloatArray, FloatArray]:
    """(s, force) arrays from a pair of 1-D sequences or a scalar constant (a Python or numpy
    number, or a 0-d array)."""
    if isinstance(f, bool):
        raise InvalidInputError(f"{name} must be a pair (positions, forces) or a number, got {f!r}")
    if isinstance(f, (numbers.Real, np.number)) or (isinstance(f, np.ndarray) and f.ndim == 0):
        try:
            value = float(f)
        except (TypeError, ValueError):
            raise InvalidInputError(f"{name} must be a real number, got {f!r}") from None
        if not math.isfinite(value):
            raise InvalidInputError(f"{name} must be finite")
        return np.array([0.0]), np.array([value])
    try:
        s, v = f
    except (TypeError, ValueError):
        raise InvalidInputError(f"{name} must be a pair (positions, forces) or a number") from None
    try:
        s_a = np.ascontiguousarray(np.asarray(s, dtype=np.float64))
        v_a = np.ascontiguousarray(np.asarray(v, dtype=np.float64))
    except (TypeError, ValueError):
        raise InvalidInputError(f"{name}: positions and forces must be arrays of numbers") from None
    # never ravel: (2, 3) positions with (3, 2) forces would pair values that do not belong
    if s_a.ndim != 1 or s_a.shape != v_a.shape or s_a.size == 0:
        raise InvalidInputError(
            f"{name}: positions and forces must be 1-D of the same non-zero length, got {s_a.shape} and {v_a.shape}"
        )
    if not (np.all(np.isfinite(s_a)) and np.all(np.isfinite(v_a))):
        raise InvalidInputError(f"{name}: non-finite values")
    if np.any(np.diff(s_a) < 0.0):
        raise InvalidInputError(f"{name}: positions must be non-decreasing")
    return s_a, v_a


def simulate(
    wagon: Wagon,
    track: Any,
    speed: float,
    front_force: Any = 0.0,
    rear_force: Any = 0.0,
    *,
    s_start: float | None = None,
    s_end: float | None = None,
    record_from: float | None = None,
    output_rate: float = 200.0,
    dt: float = 4.0e-4,
    speed_history: Any = None,
    contact: str | ContactModel = "profile",
    couplers_aligned_at: str = "ends",
    lift_time: float = 0.1,
    contact_friction: float | None = None,
    initial_wheelset_shift: float = 0.0,
) -> WagonResult:
    """Runs the wagon over ``track`` (a :class:`railtwin.Track`).

    speed: initial and nominal forward speed, m/s. front_force, rear_force: coupler forces as
    ``(s, f)`` with positions s of the wagon centre (m, non-decreasing) and forces f (N, positive
    in tension), linear in between and constant beyond the ends; a number means a constant.
    s_start, s_end: run range of the wagon centre (default: the whole track with the wagon on
    it). record_from: record from this position on (default: from the start). output_rate: Hz.
    dt: largest time step, s (0.4 ms default; see the integrator's documentation).
    speed_history: optional ``(s, v)`` from an LTD run: the speed is then prescribed along the
    track; without it the wagon runs freely from ``speed`` under the coupler forces, grade,
    contact forces and the running resistance of paper eq. 5 (unless the parameter file sets
    ``longitudinal.free = false``, which holds ``speed``). contact: "profile" (S1002/UIC60,
    Polach; default), "simplified" (conical wheels, Kalker-linear), or a
    :class:`railtwin.contact.ContactModel` (other profiles, friction, method), used as it is.
    couplers_aligned_at:
    "ends" (coupler forces along the ideal track tangent at the coupler points) or "centre"
    (along the tangent at the wagon centre). lift_time: a wheel out of contact this long ends the
    run with status "wheel_lift", s. contact_friction: wheel-rail friction coefficient of the
    profile contact (default: the contact model's 0.3). initial_wheelset_shift: lateral offset
    of every wheelset at the start, m (within ±6 mm): a kick for stability checks, since the ideal
    track has no irregularity to excite the lateral motion.

    A run that derails, lifts a wheel, diverges, cannot pass the curve or leaves the model's
    validity ends early with ``status`` and ``status_reason`` set; it never raises for that.
    Invalid input raises :class:`railtwin.errors.InvalidInputError`, as does an output above the
    memory budget (``RAILTWIN_MEMORY_BUDGET_MB``, default 1 GiB; see ``railtwin.ltd.simulate``)
    or a ``record_from`` at or beyond ``s_end`` (nothing would be recorded).

    Sharp curves (down to Table 1's R = 30 m) run with the profile contact; an earlier
    flange-contact rattle below R = 130 m and its cause are described in the ``wagon_mb::vehicle``
    docs.
    """
    if not isinstance(wagon, Wagon):
        raise InvalidInputError("wagon must be a railtwin.Wagon")
    try:
        speed = float(speed)
    except (TypeError, ValueError):
        raise InvalidInputError("speed must be a number (m/s)") from None
    fs, ff = _force_function("front_force", front_force)
    rs, rf = _force_function("rear_force", rear_force)
    speed_s = speed_v = None
    if speed_history is not None:
        speed_s, speed_v = _force_function("speed_history", speed_history)
    native = getattr(track, "_native", track)
    run = _core.simulate_wagon(
        wagon._native,
        native,
        speed,
        fs,
        ff,
        rs,
        rf,
        s_start=s_start,
        s_end=s_end,
        record_from=record_from,
        output_rate=float(output_rate),
        dt=float(dt),
        speed_s=speed_s,
        speed_v=speed_v,
        contact=contact,
        couplers_aligned_at=couplers_aligned_at,
        lift_time=float(lift_time),
        contact_friction=None if contact_friction is None else float(contact_friction),
        initial_wheelset_shift=_shift(initial_wheelset_shift),
    )
    return WagonResult(**{name: getattr(run, name) for name in _RUN_FIELDS})
