"""Options of the gait optimization, read from TOML (gait_opt/defaults.toml) and validated.

Each section of the file is a frozen dataclass below, read through the typed loader
(`exotools.typed_config`): every key must be known, of its type and within its range, or the
load fails naming the file and the key. A library stores its options as plain tables, which
`load_options` returns; `gait_options` gives them typed, the form the transcription, the guess
and the solver read.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

from exotools.constants import JOINT_ROLES
from exotools.errors import ExotoolsError
from exotools.gait.library_file import MAX_DOMAIN_DURATION_S
from exotools.joint_roles import PerJointRole
from exotools.typed_config import as_table, build, key_path, merge, read_toml, require

DEFAULTS_FILE = Path(__file__).with_name("defaults.toml")

#: the most knots per domain (the solve time grows about cubically with them)
MAX_KNOTS = 64
#: the highest Bezier degree (the Bernstein basis is ill-conditioned past it)
MAX_BEZIER_DEGREE = 20
#: the most curve phases between two knots
MAX_SAMPLES = 20
#: the most solver iterations
MAX_ITERATIONS = 100_000


def _within(
    where: str,
    name: str,
    value: float,
    low: float,
    high: float,
    low_open: bool = False,
) -> None:
    """Refuse `value` outside [low, high] (or (low, high] with `low_open`), naming the key."""
    above = value > low if low_open else value >= low
    if not (above and value <= high):
        bracket = "(" if low_open else "["
        raise ExotoolsError(
            f"{key_path(where, name)} must be in {bracket}{low:g}, {high:g}], not {value!r}"
        )


def _duration_range(where: str, name: str, bounds: tuple[float, ...]) -> None:
    """A [shortest, longest] pair of domain durations, 0 < shortest <= longest <= the cap."""
    key = key_path(where, name)
    require(len(bounds) == 2, f"{key} must be [shortest, longest], not {list(bounds)}")
    low, high = bounds
    require(
        0 < low <= high <= MAX_DOMAIN_DURATION_S,
        f"{key} must satisfy 0 < shortest <= longest <= {MAX_DOMAIN_DURATION_S:g} s, not {list(bounds)}",
    )


@dataclass(frozen=True)
class Transcription:
    """[transcription]: the collocation grid and the domain durations."""

    method: Literal["trapezoidal", "hermite_simpson"]
    knots_single_support: int
    knots_double_support: int
    single_support_duration_s: tuple[float, ...]
    double_support_duration_s: tuple[float, ...]
    symmetric_durations: bool
    half_cycle: bool

    def check(self, where: str) -> None:
        """Knot counts in [2, MAX_KNOTS], duration bounds ordered and below the library's cap."""
        for name in ("knots_single_support", "knots_double_support"):
            _within(where, name, getattr(self, name), 2, MAX_KNOTS)
        for name in ("single_support_duration_s", "double_support_duration_s"):
            _duration_range(where, name, getattr(self, name))


@dataclass(frozen=True)
class Contact:
    """[contact]: how far the centre of pressure stays inside the sole, and how the double
    support hands the weight over."""

    zmp_margin_m: float
    even_transfer: bool
    transfer_band_intervals: float

    def check(self, where: str) -> None:
        """A margin in [0, 0.1] m; a transfer band in [0, 10] knot intervals."""
        _within(where, "zmp_margin_m", self.zmp_margin_m, 0.0, 0.1)
        _within(where, "transfer_band_intervals", self.transfer_band_intervals, 0.0, 10.0)


@dataclass(frozen=True)
class Effort(PerJointRole):
    """[effort]: the share of each drive's limit the plan leaves free, per joint role (the
    servo's torque beyond the plan needs it)."""

    def check(self, where: str) -> None:
        """Each reserve in [0, 0.95]: the plan keeps at least 5 % of every limit."""
        for name in JOINT_ROLES:
            _within(where, name, getattr(self, name), 0.0, 0.95)


@dataclass(frozen=True)
class Torso:
    """[torso]: bounds of the pelvis orientation (degrees)."""

    max_roll_deg: float
    max_pitch_deg: float
    max_yaw_deg: float

    def check(self, where: str) -> None:
        """Each bound in [0, 90] degrees."""
        for name in ("max_roll_deg", "max_pitch_deg", "max_yaw_deg"):
            _within(where, name, getattr(self, name), 0.0, 90.0)


@dataclass(frozen=True)
class Swing:
    """[swing]: clearance, touchdown speed and lateral gap of the swing sole."""

    min_height_peak_m: float
    max_height_peak_m: float
    max_impact_speed_m_s: float
    min_lateral_gap_m: float
    max_lateral_gap_m: float
    min_sole_gap_m: float
    samples_between_knots: int

    def check(self, where: str) -> None:
        """Heights and gaps within a leg's reach, each maximum above its minimum; at most
        MAX_SAMPLES phases between two knots."""
        _within(where, "min_height_peak_m", self.min_height_peak_m, 0.0, 1.0)
        _within(where, "max_height_peak_m", self.max_height_peak_m, self.min_height_peak_m, 2.0)
        _within(where, "max_impact_speed_m_s", self.max_impact_speed_m_s, 0.0, 5.0)
        _within(where, "min_lateral_gap_m", self.min_lateral_gap_m, 0.0, 2.0)
        _within(where, "max_lateral_gap_m", self.max_lateral_gap_m, self.min_lateral_gap_m, 5.0)
        _within(where, "min_sole_gap_m", self.min_sole_gap_m, 0.0, 0.5)
        _within(where, "samples_between_knots", self.samples_between_knots, 0, MAX_SAMPLES)


@dataclass(frozen=True)
class Cost:
    """[cost]: weights of the cost terms and the torque scale."""

    torque_weight: float
    torque_scale_nm: float
    acceleration_weight: float
    slack_weight: float

    def check(self, where: str) -> None:
        """Weights >= 0, a torque scale > 0 (the typed loader bounds them in size)."""
        for name in ("torque_weight", "acceleration_weight", "slack_weight"):
            _within(where, name, getattr(self, name), 0.0, math.inf)
        _within(where, "torque_scale_nm", self.torque_scale_nm, 0.0, math.inf, low_open=True)


@dataclass(frozen=True)
class Guess:
    """[guess]: the kinematic initial guess."""

    step_length_at_zero_m: float
    step_length_per_m_s: float
    double_support_fraction: float
    lateral_sway_m: float
    pelvis_height_fraction: float
    pelvis_ahead_of_ankle_m: float
    swing_height_m: float

    def check(self, where: str) -> None:
        """Lengths within a leg's reach, fractions in (0, 1)."""
        _within(where, "step_length_at_zero_m", self.step_length_at_zero_m, 0.0, 2.0)
        _within(where, "step_length_per_m_s", self.step_length_per_m_s, 0.0, 10.0)
        _within(where, "double_support_fraction", self.double_support_fraction, 0.0, 0.95, True)
        _within(where, "lateral_sway_m", self.lateral_sway_m, 0.0, 0.5)
        _within(where, "pelvis_height_fraction", self.pelvis_height_fraction, 0.5, 1.0)
        _within(where, "pelvis_ahead_of_ankle_m", self.pelvis_ahead_of_ankle_m, -0.5, 0.5)
        _within(where, "swing_height_m", self.swing_height_m, 0.0, 1.0)


@dataclass(frozen=True)
class Bezier:
    """[bezier]: the virtual constraints' degree, and how closely they follow the knots."""

    degree: int
    max_between_knots_rad: float
    max_rate_gap_rad_s: float
    max_rate_gap_at_liftoff_rad_s: float

    def check(self, where: str) -> None:
        """A degree in [1, MAX_BEZIER_DEGREE] (a curve of degree 0 is a constant, no gait) and
        a positive gap to the knots' Hermite; the rate gaps >= 0 (0: no such bound)."""
        _within(where, "degree", self.degree, 1, MAX_BEZIER_DEGREE)
        _within(where, "max_between_knots_rad", self.max_between_knots_rad, 0.0, 1.0, low_open=True)
        _within(where, "max_rate_gap_rad_s", self.max_rate_gap_rad_s, 0.0, 10.0)
        _within(
            where, "max_rate_gap_at_liftoff_rad_s", self.max_rate_gap_at_liftoff_rad_s, 0.0, 10.0
        )


@dataclass(frozen=True)
class DynamicsOptions:
    """[dynamics]: which library evaluates the dynamics residual."""

    backend: Literal["pinocchio", "drake"]


@dataclass(frozen=True)
class Solver:
    """[solver], except [solver.ipopt] (IPOPT's own options, checked by `_ipopt_options`)."""

    name: str
    max_iterations: int
    tolerance: float
    constraint_tolerance: float
    dual_tolerance: float
    complementarity_tolerance: float
    acceptable_iterations: int
    acceptable_tolerance: float
    acceptable_dual_tolerance: float
    acceptable_complementarity: float

    def check(self, where: str) -> None:
        """ipopt or snopt (any case), iteration counts and tolerances in range."""
        require(
            self.name.lower() in ("ipopt", "snopt"),
            f"{key_path(where, 'name')} must be ipopt or snopt, not {self.name!r}",
        )
        _within(where, "max_iterations", self.max_iterations, 1, MAX_ITERATIONS)
        _within(where, "acceptable_iterations", self.acceptable_iterations, 0, MAX_ITERATIONS)
        for name in (
            "tolerance",
            "constraint_tolerance",
            "dual_tolerance",
            "complementarity_tolerance",
            "acceptable_tolerance",
            "acceptable_dual_tolerance",
            "acceptable_complementarity",
        ):
            _within(where, name, getattr(self, name), 0.0, 1.0, low_open=True)


@dataclass(frozen=True)
class GaitOptions:
    """Every option of the gait optimization, one field per section of defaults.toml."""

    transcription: Transcription
    contact: Contact
    effort: Effort
    torso: Torso
    swing: Swing
    cost: Cost
    guess: Guess
    bezier: Bezier
    dynamics: DynamicsOptions
    solver: Solver


def _ipopt_options(table: Any, where: str) -> dict[str, str | int | float]:
    """[solver.ipopt], passed to IPOPT as it is: names to strings, integers or finite numbers."""
    require(isinstance(table, dict), f"[{where}] must be a table")
    for key, value in table.items():
        require(
            isinstance(value, str | int | float) and not isinstance(value, bool),
            f"{key_path(where, key)} must be a string or a number, not {value!r}",
        )
        require(
            not isinstance(value, float) or math.isfinite(value),
            f"{key_path(where, key)} must be finite, not {value!r}",
        )
    return dict(table)


def gait_options(table: dict, where: str = "") -> tuple[GaitOptions, dict]:
    """The typed options of a whole table and its [solver.ipopt] pass-through; an unknown key,
    a wrong type or a value out of range is an ExotoolsError naming the key."""
    require(isinstance(table, dict), "the gait options must be a table")
    solver = table.get("solver")
    require(isinstance(solver, dict), f"[{key_path(where, 'solver')}] must be a table")
    ipopt = _ipopt_options(solver.get("ipopt", {}), key_path(where, "solver.ipopt"))
    rest = {**table, "solver": {k: v for k, v in solver.items() if k != "ipopt"}}
    return build(GaitOptions, rest, where), ipopt


def _validated(table: dict, where: str) -> dict:
    """`table` checked through the dataclasses, back as plain types (tuples as lists)."""
    typed, ipopt = gait_options(table, where)
    options = as_table(typed)
    options["solver"]["ipopt"] = ipopt
    return options


def _lay_over(options: dict, section: str, table: Any, where: str) -> dict:
    """`options` with `table` laid over its `section` (`where` prefixes the keys in errors).

    Keys must exist already, except in [solver.ipopt]: it may add IPOPT options of its own.
    """
    require(section in options, f"unknown gait option section [{section}]")
    ipopt = None
    if section == "solver" and isinstance(table, dict) and isinstance(table.get("ipopt"), dict):
        ipopt = {**options["solver"]["ipopt"], **table["ipopt"]}
        table = {k: v for k, v in table.items() if k != "ipopt"}
    merged = merge(options[section], table, where)
    if ipopt is not None:
        merged["ipopt"] = ipopt
    return {**options, section: merged}


def load_options(
    path: str | Path | None = None,
    overrides: dict[str, Any] | None = None,
    base: dict[str, dict] | None = None,
    base_source: str = "robot description",
) -> dict:
    """Default options, updated in turn by `base` (a robot's own, {section: table}, read from
    `base_source`), a TOML file and {"section.key": value} overrides; each layer validated
    (every key's type and range), its errors naming where it came from and the key."""
    options = read_toml(DEFAULTS_FILE, "gait option defaults")
    for section, table in (base or {}).items():
        try:
            options = _lay_over(options, section, table, "")
        except ExotoolsError as e:
            raise ExotoolsError(f"{base_source}: [gait.{section}]: {e}") from None
    try:  # the defaults, with a robot's own options over them
        options = _validated(options, "gait" if base else "")
    except ExotoolsError as e:
        raise ExotoolsError(f"{base_source if base else DEFAULTS_FILE}: {e}") from None
    if path is not None:
        user = read_toml(path, "gait options")
        try:
            for section, table in user.items():
                options = _lay_over(options, section, table, section)
            options = _validated(options, "")
        except ExotoolsError as e:
            raise ExotoolsError(f"gait options {str(path)!r}: {e}") from None
    for dotted, value in (overrides or {}).items():
        section, _, key = dotted.partition(".")
        try:
            options = _validated(_lay_over(options, section, {key: value}, section), "")
        except ExotoolsError as e:
            raise ExotoolsError(f"gait option {dotted}: {e}") from None
    return options
