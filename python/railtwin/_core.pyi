# Type stubs of the native module railtwin._core (checked with mypy.stubtest in tests).
# Sections are kept apart so that each part of the binding edits only its own.

from collections.abc import Callable
from typing import Any, final, overload

import numpy as np
import numpy.typing as npt

__version__: str
#: Gravity of the LTD and wagon cores, m/s² (ltd_core::resistance::G_MPS2).
GRAVITY_MPS2: float
#: Nominal contact-point distance of a wheelset, m (ltd_core::track::CONTACT_POINT_DISTANCE_M).
CONTACT_POINT_DISTANCE_M: float
#: Integrator names of ltd_simulate; the first is the default.
LTD_INTEGRATORS: list[str]
__all__ = [
    "CONTACT_POINT_DISTANCE_M",
    "GRAVITY_MPS2",
    "LTD_INTEGRATORS",
    "ArdTwinKernel",
    "AssessPlan",
    "Consist",
    "ContactModel",
    "LtdRun",
    "Track",
    "TwinKernel",
    "Wagon",
    "WagonRun",
    "__version__",
    "embedded_profile",
    "ltd_simulate",
    "post_butter_sos",
    "post_en14363_settings",
    "post_lowpass",
    "post_percentiles",
    "post_wagon_features",
    "read_profile",
    "simulate_wagon",
]

# ---------------------------------------------------------------- track (track.rs)

@final
class Track:
    @staticmethod
    def single_curve(
        radius: float,
        superelevation: float,
        twist: float,
        curve_length: float,
        grade: float = 0.0,
        *,
        direction: str = "right",
        tangent_length: float = 800.0,
    ) -> Track: ...
    @staticmethod
    def from_sections(sections: Any) -> Track: ...
    def sections(self) -> list[dict[str, Any]]: ...
    def section_starts(self) -> npt.NDArray[np.float64]: ...
    @property
    def length(self) -> float: ...
    @property
    def curved_extent(self) -> tuple[float, float] | None: ...
    @overload
    def curvature(self, s: float) -> float: ...
    @overload
    def curvature(self, s: npt.ArrayLike) -> npt.NDArray[np.float64]: ...
    @overload
    def superelevation(self, s: float) -> float: ...
    @overload
    def superelevation(self, s: npt.ArrayLike) -> npt.NDArray[np.float64]: ...
    @overload
    def twist(self, s: float) -> float: ...
    @overload
    def twist(self, s: npt.ArrayLike) -> npt.NDArray[np.float64]: ...
    @overload
    def grade(self, s: float) -> float: ...
    @overload
    def grade(self, s: npt.ArrayLike) -> npt.NDArray[np.float64]: ...
    @overload
    def heading(self, s: float) -> float: ...
    @overload
    def heading(self, s: npt.ArrayLike) -> npt.NDArray[np.float64]: ...

# ---------------------------------------------------------------- ltd (ltd.rs)

@final
class Consist:
    @staticmethod
    def paper_default() -> Consist: ...
    @staticmethod
    def freight(
        n_wagons: int = 18, wagon_mass: float = 90000.0, wagon_length: float = 15.74
    ) -> Consist: ...
    @staticmethod
    def from_file(path: Any) -> Consist: ...
    def with_coupler(self, *, slack: float | None = None, v_th: float | None = None) -> Consist: ...
    def with_brakes(
        self,
        *,
        position: str | None = None,
        block: str | None = None,
        braked_weight_empty: float | None = None,
        braked_weight_loaded: float | None = None,
        changeover_mass: float | None = None,
        active: bool | None = None,
        vehicles: list[int] | None = None,
    ) -> Consist: ...
    @property
    def brake_positions(self) -> list[str | None]: ...
    @property
    def brake_blocks(self) -> list[str | None]: ...
    @property
    def braked_weights(self) -> npt.NDArray[np.float64]: ...
    @property
    def brake_pipe_running_pressure(self) -> float: ...
    @property
    def brake_percentage(self) -> float: ...
    @property
    def masses(self) -> npt.NDArray[np.float64]: ...
    @property
    def lengths(self) -> npt.NDArray[np.float64]: ...
    @property
    def kinds(self) -> list[str]: ...
    @property
    def n_vehicles(self) -> int: ...
    @property
    def n_couplers(self) -> int: ...
    @property
    def total_mass(self) -> float: ...
    @property
    def length(self) -> float: ...
    @property
    def slack(self) -> float: ...
    @property
    def v_th(self) -> float: ...
    def coupler_curves(
        self, d: npt.NDArray[np.float64]
    ) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]: ...
    def element_hysteresis_energy(self) -> tuple[float, float]: ...
    def strokes(self) -> tuple[float, float]: ...

@final
class LtdRun:
    """The typed record of one LTD run (fields documented on ``railtwin.ltd.LtdResult``)."""

    @property
    def time(self) -> npt.NDArray[np.float64]: ...
    @property
    def position(self) -> npt.NDArray[np.float64]: ...
    @property
    def speed(self) -> npt.NDArray[np.float64]: ...
    @property
    def coupler_force(self) -> npt.NDArray[np.float64]: ...
    @property
    def coupler_deflection(self) -> npt.NDArray[np.float64]: ...
    @property
    def traction_force(self) -> npt.NDArray[np.float64]: ...
    @property
    def reference_position(self) -> npt.NDArray[np.float64]: ...
    @property
    def traction_limited(self) -> npt.NDArray[np.bool_]: ...
    @property
    def brake_pipe_pressure(self) -> npt.NDArray[np.float64] | None: ...
    @property
    def brake_cylinder_pressure(self) -> npt.NDArray[np.float64] | None: ...
    @property
    def brake_force(self) -> npt.NDArray[np.float64] | None: ...
    @property
    def stop_reason(self) -> str: ...
    @property
    def positions_monotone(self) -> bool: ...
    @property
    def n_steps(self) -> int: ...
    @property
    def n_rejected(self) -> int: ...
    @property
    def n_rhs_evals(self) -> int: ...
    @property
    def wall_time(self) -> float: ...
    @property
    def k_pos(self) -> float: ...
    @property
    def k_velo(self) -> float: ...

def ltd_simulate(
    consist: Consist,
    track: Track,
    speed: float | None = None,
    *,
    integrator: str = "rkc",
    dt: float | None = None,
    rtol: float | None = None,
    atol: float | None = None,
    h_max: float | None = None,
    output_rate: float = 100.0,
    t_end: float | None = None,
    start_rear: float = 0.0,
    stop_after_curve: bool = True,
    after_curve: float = 60.0,
    speed_profile_s: list[float] | None = None,
    speed_profile_v: list[float] | None = None,
    k_pos: float | None = None,
    k_velo: float | None = None,
    brake_times: list[float] | None = None,
    brake_commands: list[str] | None = None,
    brake_drops: list[float] | None = None,
    electric_brake: float = 0.0,
) -> LtdRun: ...

# ---------------------------------------------------------------- contact (contact.rs)

@final
class ContactModel:
    @staticmethod
    def s1002_uic60(
        *,
        friction: float = 0.3,
        shear_modulus: float = 82.0e9,
        poisson: float = 0.28,
        method: str = "polach",
    ) -> ContactModel: ...
    @staticmethod
    def for_wagon(
        wagon: Wagon,
        *,
        friction: float = 0.3,
        shear_modulus: float = 82.0e9,
        poisson: float = 0.28,
        method: str = "polach",
    ) -> ContactModel: ...
    @property
    def virtual_penetration(self) -> float: ...
    @staticmethod
    def from_files(
        wheel_path: str,
        rail_path: str,
        *,
        gauge: float = 1.435,
        gauge_depth: float = 0.014,
        rail_inclination: float = 0.024994793618920156,
        rail_profile_inclined: bool = True,
        back_to_back: float = 1.360,
        flange_back_offset: float = 0.070,
        nominal_radius: float = 0.46,
        friction: float = 0.3,
        shear_modulus: float = 82.0e9,
        poisson: float = 0.28,
        method: str = "polach",
    ) -> ContactModel: ...
    def with_params(
        self,
        *,
        friction: float = 0.3,
        shear_modulus: float = 82.0e9,
        poisson: float = 0.28,
        method: str = "polach",
    ) -> ContactModel: ...
    def wheelset_forces(
        self,
        lateral_shift: float,
        yaw: float,
        vertical_load: float,
        speed: float,
        *,
        spin: float | None = None,
    ) -> dict[str, Any]: ...
    def evaluate(
        self,
        lateral_shift: float,
        height: float,
        roll: float,
        yaw: float,
        speed: float,
        spin: float,
        *,
        lateral_velocity: float = 0.0,
        vertical_velocity: float = 0.0,
        roll_rate: float = 0.0,
        yaw_rate: float = 0.0,
        track_curvature: float = 0.0,
    ) -> dict[str, Any]: ...
    def geometry_table(self) -> dict[str, npt.NDArray[np.float64]]: ...
    def rolling_radius_difference(
        self, y: list[float] | npt.ArrayLike
    ) -> npt.NDArray[np.float64]: ...
    def equivalent_conicity(self, amplitude: float) -> float: ...
    @property
    def max_lateral_shift(self) -> float: ...
    @property
    def nominal_rolling_radius(self) -> float: ...
    @property
    def contact_half_distance(self) -> float: ...
    @property
    def params(self) -> dict[str, Any]: ...

def read_profile(path: str) -> dict[str, Any]: ...
def embedded_profile(name: str) -> dict[str, Any]: ...

# ---------------------------------------------------------------- wagon (wagon.rs)

@final
class Wagon:
    @staticmethod
    def paper_default() -> Wagon: ...
    @staticmethod
    def from_file(path: Any) -> Wagon: ...
    @staticmethod
    def from_toml(text: str, name: str = "<string>") -> Wagon: ...
    @staticmethod
    def default_parameter_file() -> str: ...
    @staticmethod
    def from_parameters(parameters: Any) -> Wagon: ...
    def to_toml(self) -> str: ...
    def parameters(self) -> Any: ...
    def with_parameters(self, overrides: Any) -> Wagon: ...
    @property
    def total_mass(self) -> float: ...

@final
class WagonRun:
    """The record of one wagon run (fields documented by railtwin.wagon.WagonResult)."""

    @property
    def time(self) -> npt.NDArray[np.float64]: ...
    @property
    def s(self) -> npt.NDArray[np.float64]: ...
    @property
    def speed(self) -> npt.NDArray[np.float64]: ...
    @property
    def Q(self) -> npt.NDArray[np.float64]: ...
    @property
    def Y(self) -> npt.NDArray[np.float64]: ...
    @property
    def sum_Y(self) -> npt.NDArray[np.float64]: ...
    @property
    def static_Q(self) -> npt.NDArray[np.float64]: ...
    @property
    def carbody(self) -> npt.NDArray[np.float64]: ...
    @property
    def bogies(self) -> npt.NDArray[np.float64]: ...
    @property
    def wheelsets(self) -> npt.NDArray[np.float64]: ...
    @property
    def axle_boxes(self) -> npt.NDArray[np.float64]: ...
    @property
    def primary_compression(self) -> npt.NDArray[np.float64]: ...
    @property
    def status(self) -> str: ...
    @property
    def status_reason(self) -> str: ...
    @property
    def dt(self) -> float: ...
    @property
    def steps(self) -> int: ...

def simulate_wagon(
    wagon: Wagon,
    track: Track,
    speed: float,
    front_s: npt.NDArray[np.float64],
    front_f: npt.NDArray[np.float64],
    rear_s: npt.NDArray[np.float64],
    rear_f: npt.NDArray[np.float64],
    *,
    s_start: float | None = None,
    s_end: float | None = None,
    record_from: float | None = None,
    output_rate: float = 200.0,
    dt: float = 4.0e-4,
    speed_s: npt.NDArray[np.float64] | None = None,
    speed_v: npt.NDArray[np.float64] | None = None,
    contact: str | ContactModel | None = None,  # None: "profile"
    couplers_aligned_at: str = "ends",
    lift_time: float = 0.1,
    contact_friction: float | None = None,
    initial_wheelset_shift: float = 0.0,
) -> WagonRun: ...

# ---------------------------------------------------------------- post (post.rs)
#
# The EN 14363 feature kernel (ltd_core::post), used by railtwin.chain.feature_matrix.

def post_wagon_features(
    time: npt.NDArray[np.float64],
    position: npt.NDArray[np.float64],
    coupler_force: npt.NDArray[np.float64],
    *,
    window_start: float,
    window_end: float,
    curve_start: float,
    curve_length: float,
    cutoff_hz: float,
    order: int,
    sliding_window_m: float,
    grid_step_m: float,
    settle_s: float,
    percentiles: tuple[float, float],
    sample_rate_hz: float | None = None,
    check: bool = True,
) -> npt.NDArray[np.float64]: ...
def post_butter_sos(order: int, cutoff_hz: float, fs_hz: float) -> npt.NDArray[np.float64]: ...
def post_lowpass(
    x: npt.NDArray[np.float64], fs_hz: float, cutoff_hz: float, order: int
) -> npt.NDArray[np.float64]: ...
def post_en14363_settings() -> dict[str, Any]: ...
def post_percentiles(x: npt.NDArray[np.float64], q: list[float]) -> npt.NDArray[np.float64]: ...

# ---------------------------------------------------------------- twin (twin.rs)
#
# A fitted LS-SVM / SVR surrogate evaluated in one call per LTD run (surrogate_core), used by
# railtwin.twin.DigitalTwin.

@final
class TwinKernel:
    def __new__(
        cls,
        *,
        transform: str,
        raw_min: npt.NDArray[np.float64],
        raw_max: npt.NDArray[np.float64],
        feature_mean: npt.NDArray[np.float64],
        feature_scale: npt.NDArray[np.float64],
        output_mean: npt.NDArray[np.float64],
        output_scale: npt.NDArray[np.float64],
        train: npt.NDArray[np.float64],
        sigma: list[float],
        support: list[list[int]],
        dual_coef: list[list[float]],
        intercept: list[float],
        residual_std: list[float],
        cutoff_hz: float,
        order: int,
        sliding_window_m: float,
        grid_step_m: float,
        settle_s: float,
        percentiles: tuple[float, float],
        physics_columns: tuple[int, int, int] | None = None,
        gravity_mps2: float = ...,
        contact_point_distance_m: float = ...,
    ) -> TwinKernel: ...
    @property
    def n_inputs(self) -> int: ...
    @property
    def n_outputs(self) -> int: ...
    @property
    def n_widths(self) -> int: ...
    @property
    def last_timings(self) -> tuple[float, float]: ...
    def predict(
        self, x: npt.NDArray[np.float64]
    ) -> tuple[
        npt.NDArray[np.float64],
        npt.NDArray[np.float64],
        npt.NDArray[np.bool_],
        npt.NDArray[np.float64],
    ]: ...
    # (features (n_w, 9), mean, std, utilisation, p_exceed (n_w, m), exceeded (n_w, m) bool,
    # in_range (n_w, 9) bool, distance (n_w,), extrapolated (n_w,) bool)
    def assess(
        self,
        time: npt.NDArray[np.float64],
        position: npt.NDArray[np.float64],
        coupler_force: npt.NDArray[np.float64],
        *,
        window: tuple[float, float],
        curve: tuple[float, float],
        curve_row: tuple[float, ...],
        limits: npt.NDArray[np.float64],
        distance_threshold: float,
        sample_rate_hz: float | None = None,
        check: bool = True,
    ) -> tuple[Any, ...]: ...
    # assess with the plan's track and train arguments, returning plan's class (the twin's
    # Assessment) with the plan's fields, assess's arrays in their places
    def assess_into(
        self,
        plan: AssessPlan,
        time: npt.NDArray[np.float64],
        position: npt.NDArray[np.float64],
        coupler_force: npt.NDArray[np.float64],
        check: bool = True,
    ) -> Any: ...

# What TwinKernel.assess_into and ArdTwinKernel.assess_into take for a track and a train:
# assess's window, curve, curve row, limits and distance threshold; the class to make
# (assessment) and all its fields in order (the 9 of assess's arrays with placeholders,
# "vehicles" of the plan's wagons); for the GP exact_std(assessment, needs_exact), which puts
# the exact std in the assessment's arrays where the low-rank bound is loose.
@final
class AssessPlan:
    def __new__(
        cls,
        *,
        window: tuple[float, float],
        curve: tuple[float, float],
        curve_row: tuple[float, ...],
        limits: npt.NDArray[np.float64],
        distance_threshold: float,
        assessment: type,
        fields: dict[str, Any],
        exact_std: Callable[[Any, npt.NDArray[np.bool_]], None] | None = None,
    ) -> AssessPlan: ...

# ---------------------------------------------------------------- twin_ard (twin_ard.rs)
#
# A fitted ARD-RBF surrogate (GP with its predictive std, LS-SVM-ARD) evaluated in one call per
# LTD run (surrogate_core::ArdRbfSurrogate), used by railtwin.twin.DigitalTwin.

@final
class ArdTwinKernel:
    def __new__(
        cls,
        *,
        transform: str,
        raw_min: npt.NDArray[np.float64],
        raw_max: npt.NDArray[np.float64],
        feature_mean: npt.NDArray[np.float64],
        feature_scale: npt.NDArray[np.float64],
        output_mean: npt.NDArray[np.float64],
        output_scale: npt.NDArray[np.float64],
        train: npt.NDArray[np.float64],
        length_scale: npt.NDArray[np.float64],
        amplitude: npt.NDArray[np.float64],
        dual_coef: npt.NDArray[np.float64],
        intercept: npt.NDArray[np.float64],
        residual_std: npt.NDArray[np.float64],
        cutoff_hz: float,
        order: int,
        sliding_window_m: float,
        grid_step_m: float,
        settle_s: float,
        percentiles: tuple[float, float],
        noise: npt.NDArray[np.float64] | None = None,
        std_basis: list[npt.NDArray[np.float64]] | None = None,
        std_eigenvalues: list[npt.NDArray[np.float64]] | None = None,
        std_rtol: float = 1e-3,
        physics_columns: tuple[int, int, int] | None = None,
        gravity_mps2: float = ...,
        contact_point_distance_m: float = ...,
    ) -> ArdTwinKernel: ...
    @property
    def n_inputs(self) -> int: ...
    @property
    def n_outputs(self) -> int: ...
    @property
    def n_train(self) -> int: ...
    @property
    def has_std(self) -> bool: ...
    @property
    def last_timings(self) -> tuple[float, float]: ...
    # (mean, std (n, m), outside (n, d) bool, distance (n,), needs_exact (n, m) bool or None)
    def predict(
        self, x: npt.NDArray[np.float64]
    ) -> tuple[
        npt.NDArray[np.float64],
        npt.NDArray[np.float64],
        npt.NDArray[np.bool_],
        npt.NDArray[np.float64],
        npt.NDArray[np.bool_] | None,
    ]: ...
    # TwinKernel.assess's tuple, then needs_exact (n_w, m) bool or None
    def assess(
        self,
        time: npt.NDArray[np.float64],
        position: npt.NDArray[np.float64],
        coupler_force: npt.NDArray[np.float64],
        *,
        window: tuple[float, float],
        curve: tuple[float, float],
        curve_row: tuple[float, ...],
        limits: npt.NDArray[np.float64],
        distance_threshold: float,
        sample_rate_hz: float | None = None,
        check: bool = True,
    ) -> tuple[Any, ...]: ...
    # TwinKernel.assess_into; the plan's exact_std fills the loose std bounds (a plan without
    # one is refused where there are any)
    def assess_into(
        self,
        plan: AssessPlan,
        time: npt.NDArray[np.float64],
        position: npt.NDArray[np.float64],
        coupler_force: npt.NDArray[np.float64],
        check: bool = True,
    ) -> Any: ...
