"""Long-train dynamics (LTD): the paper's train model (Bosso et al. 2024, section 3.1, eqs. 1-8).

Each vehicle is a point mass moving along the track (eq. 2), pulled and pushed by hysteretic
buffer-and-hook couplers read from look-up tables (eq. 8, Zhang's smoothing), resisted by grade
(eq. 4), running resistance (eq. 5 wagons, eq. 6 locomotive) and curve resistance (eq. 7), each
evaluated as the mean over the vehicle's own length; the leading locomotive follows a reference
speed with the proportional controller of eq. 3, limited by its tractive-effort curve. The
engine is Rust (``ltd_core``); the run releases the GIL.

Sign conventions: coupler force positive in TENSION; coupler deflection positive in EXTENSION
(0 = buffers just touching); coupler ``i`` joins vehicle ``i`` (front) and ``i + 1``; vehicle 0 is
the locomotive. Positions are track positions s (m) of vehicle centres.

A consist file (``Consist.from_file``) is TOML, ``schema_version = 1``::

    schema_version = 1
    [locomotive]            # optional, default: Siemens ES64F4 / DB class 189
    mass_kg = 87000.0
    length_m = 19.58
    [[wagons]]              # groups of identical wagons, front to rear
    count = 18
    mass_kg = 90000.0
    length_m = 15.74
    [coupler]               # optional; LUT CSVs as in crates/ltd-core/data (paths relative to the file)
    buffer_lut = "buffer.csv"
    hook_lut = "hook.csv"
    slack_m = 0.005
    v_th_mps = 5e-4
    [traction]              # optional: max_traction_n, max_traction_power_w, max_brake_n, max_brake_power_w
    [wagons.brake]          # optional, per group (also [locomotive.brake]); unset keys keep defaults
    position = "G"          # "G" or "P"
    block = "cast_iron"     # or "composite"
    braked_weight_empty_kg = 24000.0
    braked_weight_loaded_kg = 58000.0
    changeover_mass_kg = 50000.0
    active = true           # false: the brake is isolated
    [air_brake]             # optional: pipe, distributor and cylinder parameters (AirBrakeParams)

Air brake (``brake_schedule``): the UIC automatic brake as an empirical model. A brake-valve command
travels down the brake pipe (250 m/s in emergency, 200 m/s in service); each vehicle's distributor
applies once its pipe pressure has dropped by 0.45 bar and asks its cylinder for 3.8 bar times
drop / 1.5 bar, which the cylinder follows at the filling and release rates of its G (24 s / 52 s)
or P (4 s / 17 s) position; cylinder pressure times the rigging gives the block force, sized from
the vehicle's braked weight (empty or loaded by its mass); cast-iron blocks follow Karwatzki's
friction law, composite blocks a flatter one; no wheel uses more than 0.15 adhesion. While the air
brake is applied the speed controller is off. Sources and estimates: ``ltd_core::brake`` and
``docs/air_brakes.md``.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from railtwin._core import Consist, Track, ltd_simulate
from railtwin.constants import CONTACT_POINT_DISTANCE_M as CONTACT_POINT_DISTANCE
from railtwin.constants import GRAVITY_MPS2 as GRAVITY
from railtwin.constants import speed_eq1
from railtwin.errors import InvalidInputError

#: 1 bar, Pa (brake pressures are given in bar, returned in Pa).
BAR = 1.0e5

#: A brake-valve command: "emergency", "release" or ("service", bar of pipe drop).
BrakeCommandSpec = str | tuple[str, float]

__all__ = [
    "BAR",
    "CONTACT_POINT_DISTANCE",
    "Consist",
    "LtdResult",
    "simulate",
    "speed_from_unbalanced_acceleration",
]


@dataclass(frozen=True)
class LtdResult:
    """Outcome of :func:`simulate`, sampled on a fixed time grid ``time = k / output_rate``.

    Arrays (n_t samples, n_v vehicles, n_c = n_v - 1 couplers):

    - ``time`` (n_t,) s;
    - ``position`` (n_t, n_v): track position s of each vehicle's centre, m;
    - ``speed`` (n_t, n_v): m/s;
    - ``coupler_force`` (n_t, n_c): N, positive in tension; coupler i joins vehicle i and i + 1;
    - ``coupler_deflection`` (n_t, n_c): m, positive in extension (0 = buffers just touching);
    - ``traction_force`` (n_t,): tractive (+) or dynamic-braking (-) force of the locomotive, N;
    - ``reference_position`` (n_t,): the controller's reference position x_set (eq. 3), m;
    - ``traction_limited`` (n_t,) bool: eq. 3 demanded more than the locomotive's tractive-effort
      (or braking) envelope, so the force was clipped and the reference speed is not held;
    - ``brake_pipe_pressure`` (n_t, n_v): brake-pipe pressure at each vehicle, Pa gauge;
    - ``brake_cylinder_pressure`` (n_t, n_v): brake-cylinder pressure, Pa gauge;
    - ``brake_force`` (n_t, n_v): air-brake force on each vehicle, N, positive against forward
      motion (a run without ``brake_schedule`` has the pipe at its running pressure, the
      cylinders empty and no brake force throughout: read-only constant views, copy them to
      edit).

    Also the ``consist`` and ``track`` of the run, ``stop_reason`` ("passed_curve", "stalled", "stopped"
    (at a stand under the air brake), "t_end", "track_end"), ``integrator``, counters ``n_steps``, ``n_rejected``, ``n_rhs_evals``, the
    controller gains ``k_pos`` (N/m) and ``k_velo`` (N s/m), and ``wall_time`` (s, the Rust run).
    """

    time: npt.NDArray[np.float64]
    position: npt.NDArray[np.float64]
    speed: npt.NDArray[np.float64]
    coupler_force: npt.NDArray[np.float64]
    coupler_deflection: npt.NDArray[np.float64]
    traction_force: npt.NDArray[np.float64]
    reference_position: npt.NDArray[np.float64]
    traction_limited: npt.NDArray[np.bool_]
    brake_pipe_pressure: npt.NDArray[np.float64]
    brake_cylinder_pressure: npt.NDArray[np.float64]
    brake_force: npt.NDArray[np.float64]
    consist: Consist
    track: Track
    stop_reason: str
    integrator: str
    n_steps: int
    n_rejected: int
    n_rhs_evals: int
    k_pos: float
    k_velo: float
    wall_time: float
    options: dict[str, Any] = field(default_factory=dict)
    #: The (time, position, coupler_force) arrays the LTD core verified while recording them
    #: (positions finite and never decreasing); set by :func:`simulate` only, not copied by
    #: ``dataclasses.replace``.
    _verified: tuple[Any, ...] | None = field(default=None, init=False, repr=False, compare=False)

    @property
    def record_verified(self) -> bool:
        """True when this result still holds, unchanged, the record the LTD core verified while
        recording it: the same read-only time, position and coupler-force arrays. The feature
        kernel then skips its own pass over the record (a run's own output needs no second
        check; a record built or edited by other means is checked in full)."""
        v = self._verified
        return (
            v is not None
            and v[0] is self.time
            and v[1] is self.position
            and v[2] is self.coupler_force
            and not (v[0].flags.writeable or v[1].flags.writeable or v[2].flags.writeable)
        )

    @property
    def n_vehicles(self) -> int:
        """Number of vehicles."""
        return int(self.position.shape[1])

    @property
    def duration(self) -> float:
        """Simulated time span, s."""
        return float(self.time[-1] - self.time[0]) if self.time.size else 0.0

    @property
    def realtime_factor(self) -> float:
        """Simulated seconds per wall-clock second of the Rust run."""
        return self.duration / self.wall_time if self.wall_time > 0 else math.inf

    def _check_vehicle(self, v: int) -> int:
        n = self.n_vehicles
        if not isinstance(v, (int, np.integer)) or not 0 <= int(v) < n:
            raise InvalidInputError(f"vehicle index must be an int in [0, {n - 1}], got {v!r}")
        return int(v)

    def front_coupler_force(self, v: int) -> npt.NDArray[np.float64]:
        """Force on the front coupler of vehicle ``v`` (n_t,), N, + tension; zeros for the
        locomotive (v = 0), which has no front coupler."""
        v = self._check_vehicle(v)
        if v == 0:
            return np.zeros_like(self.time)
        return self.coupler_force[:, v - 1].copy()

    def rear_coupler_force(self, v: int) -> npt.NDArray[np.float64]:
        """Force on the rear coupler of vehicle ``v`` (n_t,), N, + tension; zeros for the last
        vehicle."""
        v = self._check_vehicle(v)
        if v == self.n_vehicles - 1:
            return np.zeros_like(self.time)
        return self.coupler_force[:, v].copy()

    def vehicle_position(self, v: int) -> npt.NDArray[np.float64]:
        """Track position of the centre of vehicle ``v`` (n_t,), m."""
        return self.position[:, self._check_vehicle(v)].copy()

    def vehicle_speed(self, v: int) -> npt.NDArray[np.float64]:
        """Speed of vehicle ``v`` (n_t,), m/s."""
        return self.speed[:, self._check_vehicle(v)].copy()


def simulate(
    consist: Consist,
    track: Track,
    speed: float | None = None,
    *,
    integrator: str = "rkc",
    dt: float | None = None,
    output_rate: float = 100.0,
    speed_profile: tuple[npt.ArrayLike, npt.ArrayLike] | None = None,
    t_end: float | None = None,
    start_rear: float = 0.0,
    stop_after_curve: bool = True,
    after_curve: float = 60.0,
    rtol: float | None = None,
    atol: float | None = None,
    h_max: float | None = None,
    k_pos: float | None = None,
    k_velo: float | None = None,
    brake_schedule: Sequence[tuple[float, BrakeCommandSpec]] | None = None,
    electric_brake: float = 0.0,
) -> LtdResult:
    """Runs the train along the track at a reference speed, from steady state.

    consist: the train (``Consist.paper_default()``); track: a ``railtwin.Track``; speed: the
    locomotive's constant reference speed, m/s (or give ``speed_profile = (s, v)``: reference
    speed v (m/s) against the locomotive-centre position s (m), piecewise linear, held beyond its
    ends).

    The run starts in steady state (every coupler carrying the resistance of the vehicles behind
    it, eqs. 4-7) with the rear of the train at ``start_rear`` (m) and ends when the rear of the
    train is ``after_curve`` m (default 60 m: the assessment window's 50 m margin plus room for
    the zero-phase filter) past the curved part of the track (``stop_after_curve``), at ``t_end``
    (s), or when the front reaches the end of the track, whichever comes first.

    integrator: ``"rkc"`` (default; explicit fixed-step Runge-Kutta-Chebyshev, step ``dt``
    default 5 ms, stage count adapted to the stiffness of the eq. 8 smoothing band), ``"rk4"``
    (fixed step ``dt``, default 1e-4 s; both defaults shrink for stiffer LUTs or lighter
    vehicles so that the coupler spring modes stay resolved; raises InvalidInputError when dt exceeds the stability
    limit of the band), ``"ros2"`` (linearly implicit Rosenbrock-W, fixed step ``dt`` default
    2.5 ms, stable for any step but less accurate in the coupler forces at equal step),
    ``"ros2_adaptive"`` (the same with step-size control; the fastest option in steady running,
    defaults rtol = atol = 1e-7, h_max = 0.05 s) or ``"dopri5"`` (adaptive Dormand-Prince 5(4),
    defaults rtol = 1e-7, atol = 1e-8, h_max = 0.01 s). For the adaptive methods ``rtol`` applies
    to speeds and ``atol`` to positions (m) and speeds (m/s). Output is sampled at
    ``output_rate`` Hz.

    k_pos (N/m), k_velo (N s/m): controller gains of eq. 3 (default: critically damped rigid-train
    loop at 0.5 rad/s, K_pos = 0.25 M, K_velo = M for the train mass M in kg).

    brake_schedule: brake-valve commands ``[(t_s, command), ...]`` in strictly increasing time,
    each command ``"emergency"``, ``"release"`` or ``("service", bar_of_pipe_drop)`` (a smaller
    drop after a larger one releases partially; 1.5 bar is a full service). While the air brake is
    applied (from the first application until the cylinders have emptied after a release) the
    speed controller is off and the locomotive gives only ``electric_brake`` (N, >= 0, within its
    braking envelope; default 0). A train brought to a stand ends the run (``stop_reason``
    "stopped"). The vehicles' brake settings come from the consist (``Consist.with_brakes``).

    Raises InvalidInputError for bad parameters, a track shorter than the train or an unstable
    step, SimulationError for a run that diverges. Never returns NaNs. The recorded output must
    fit a memory budget (environment variable ``RAILTWIN_MEMORY_BUDGET_MB``, default 1 GiB),
    checked against an estimate before the run and enforced while recording; a consist has at
    most 2000 vehicles and a track at most 1000 km. Ctrl-C stops a run within ~0.1 s
    (KeyboardInterrupt).
    """
    s_prof = v_prof = None
    if speed_profile is not None:
        try:
            s_arr, v_arr = speed_profile
        except (TypeError, ValueError):
            raise InvalidInputError("speed_profile must be a pair (s, v) of arrays") from None
        try:
            s_np, v_np = np.asarray(s_arr, dtype=float), np.asarray(v_arr, dtype=float)
        except (TypeError, ValueError):
            raise InvalidInputError("speed_profile: s and v must be arrays of numbers") from None
        if s_np.ndim != 1 or s_np.shape != v_np.shape:
            raise InvalidInputError(
                f"speed_profile: s and v must be 1-D of the same length, got {s_np.shape} and "
                f"{v_np.shape}"
            )
        s_prof, v_prof = s_np.tolist(), v_np.tolist()
    if speed is not None:
        speed = float(speed)
    brake_times, brake_commands, brake_drops = _parse_brake_schedule(brake_schedule)
    if not isinstance(electric_brake, (int, float, np.integer, np.floating)) or isinstance(
        electric_brake, bool
    ):
        raise InvalidInputError(f"electric_brake must be a number (N), got {electric_brake!r}")
    raw = ltd_simulate(
        consist,
        track,
        speed,
        integrator=integrator,
        dt=dt,
        rtol=rtol,
        atol=atol,
        h_max=h_max,
        output_rate=output_rate,
        t_end=t_end,
        start_rear=start_rear,
        stop_after_curve=stop_after_curve,
        after_curve=after_curve,
        speed_profile_s=s_prof,
        speed_profile_v=v_prof,
        k_pos=k_pos,
        k_velo=k_velo,
        brake_times=brake_times,
        brake_commands=brake_commands,
        brake_drops=brake_drops,
        electric_brake=float(electric_brake),
    )
    if (
        raw.brake_pipe_pressure is not None
        and raw.brake_cylinder_pressure is not None
        and raw.brake_force is not None
    ):
        pipe, cyl, fb = raw.brake_pipe_pressure, raw.brake_cylinder_pressure, raw.brake_force
    else:  # a run without a brake schedule: the running pressure and no brake, as read-only
        # views of one value each (no n_t x n_v arrays to allocate and fill on every run)
        shape = raw.position.shape
        pipe = np.broadcast_to(np.float64(consist.brake_pipe_running_pressure), shape)
        cyl = fb = np.broadcast_to(np.float64(0.0), shape)
    if raw.traction_limited.size and raw.traction_limited[0]:
        warnings.warn(
            "the locomotive cannot hold the reference speed at the start (its tractive-effort "
            "envelope is exceeded): the run does not start in steady state",
            RuntimeWarning,
            stacklevel=2,
        )
    options = {
        "speed": speed,
        "dt": dt,
        "output_rate": output_rate,
        "t_end": t_end,
        "start_rear": start_rear,
        "stop_after_curve": stop_after_curve,
        "after_curve": after_curve,
        "speed_profile": speed_profile is not None,
        "brake_schedule": None if brake_schedule is None else list(brake_schedule),
        "electric_brake": float(electric_brake),
    }
    for arr in (raw.time, raw.position, raw.coupler_force):
        arr.flags.writeable = False  # the record the core verified stays as it was
    result = LtdResult(
        time=raw.time,
        position=raw.position,
        speed=raw.speed,
        coupler_force=raw.coupler_force,
        coupler_deflection=raw.coupler_deflection,
        traction_force=raw.traction_force,
        reference_position=raw.reference_position,
        traction_limited=raw.traction_limited,
        brake_pipe_pressure=pipe,
        brake_cylinder_pressure=cyl,
        brake_force=fb,
        consist=consist,
        track=track,
        stop_reason=raw.stop_reason,
        integrator=integrator,
        n_steps=int(raw.n_steps),
        n_rejected=int(raw.n_rejected),
        n_rhs_evals=int(raw.n_rhs_evals),
        k_pos=float(raw.k_pos),
        k_velo=float(raw.k_velo),
        wall_time=float(raw.wall_time),
        options=options,
    )
    if raw.positions_monotone:
        object.__setattr__(result, "_verified", (raw.time, raw.position, raw.coupler_force))
    return result


def _parse_brake_schedule(
    schedule: Sequence[tuple[float, BrakeCommandSpec]] | None,
) -> tuple[list[float] | None, list[str] | None, list[float] | None]:
    """Splits ``[(t, command), ...]`` into times (s), command names and pipe drops (Pa); the
    order, time and pressure checks are the core's."""
    if schedule is None:
        return None, None, None
    if isinstance(schedule, (str, bytes)) or not isinstance(schedule, Sequence):
        raise InvalidInputError(
            "brake_schedule must be a list of (t_s, command) pairs, e.g. [(5.0, 'emergency')]"
        )
    times: list[float] = []
    names: list[str] = []
    drops: list[float] = []
    for k, entry in enumerate(schedule):
        if isinstance(entry, (str, bytes)) or not isinstance(entry, Sequence) or len(entry) != 2:
            raise InvalidInputError(
                f"brake_schedule entry {k}: expected a pair (t_s, command), got {entry!r}"
            )
        t, cmd = entry
        if isinstance(t, bool) or not isinstance(t, (int, float, np.integer, np.floating)):
            raise InvalidInputError(f"brake_schedule entry {k}: time must be a number, got {t!r}")
        if cmd in ("emergency", "release"):
            name, drop_bar = str(cmd), 0.0
        elif (
            isinstance(cmd, (tuple, list))
            and len(cmd) == 2
            and cmd[0] == "service"
            and isinstance(cmd[1], (int, float, np.integer, np.floating))
            and not isinstance(cmd[1], bool)
        ):
            name, drop_bar = "service", float(cmd[1])
        else:
            raise InvalidInputError(
                f"brake_schedule entry {k}: command must be 'emergency', 'release' or "
                f"('service', bar_of_pipe_drop), got {cmd!r}"
            )
        times.append(float(t))
        names.append(name)
        drops.append(drop_bar * BAR)
    return times, names, drops


def speed_from_unbalanced_acceleration(
    radius: npt.ArrayLike, superelevation: npt.ArrayLike, a_nc: npt.ArrayLike
) -> Any:
    """Paper eq. 1: the speed (m/s) at which a curve of ``radius`` (m) with ``superelevation``
    (m) gives the unbalanced lateral acceleration ``a_nc`` (m/s²):
    ``sqrt(R (a_nc + g E / d_cp))`` (:func:`railtwin.constants.speed_eq1`). Vectorised; returns a
    float for scalar input. Raises InvalidInputError for non-finite input, R <= 0 or a negative
    radicand (a cant deficiency the curve cannot have)."""
    r = np.asarray(radius, dtype=float)
    e = np.asarray(superelevation, dtype=float)
    a = np.asarray(a_nc, dtype=float)
    if not (np.all(np.isfinite(r)) and np.all(np.isfinite(e)) and np.all(np.isfinite(a))):
        raise InvalidInputError("radius, superelevation and a_nc must be finite")
    if np.any(r <= 0):
        raise InvalidInputError("radius must be > 0")
    if np.any(np.abs(e) >= CONTACT_POINT_DISTANCE):
        raise InvalidInputError("superelevation must be below the contact-point distance 1.5 m")
    if np.any(a + GRAVITY * e / CONTACT_POINT_DISTANCE < 0):
        raise InvalidInputError("a_nc + g E / d_cp must be >= 0")
    v = speed_eq1(r, e, a)
    return float(v) if v.ndim == 0 else v
