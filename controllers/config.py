"""Typed controller settings, read from controllers/gains.toml and optional user overrides.

Every table of the gains file becomes a frozen dataclass. Loading checks each key against the
dataclass: an unknown or mistyped key, a non-finite number or a value out of range fails at load
with the file and the key named, before any simulation is built.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

from exotools.constants import JOINT_ROLES
from exotools.errors import ExotoolsError
from exotools.joint_roles import NonNegativePerRole
from exotools.typed_config import build, merge, read_toml, require

GAINS_FILE = Path(__file__).with_name("gains.toml")
ESTIMATOR_FILE = Path(__file__).with_name("estimator.toml")


@dataclass(frozen=True)
class JointGains(NonNegativePerRole):
    """One gain per joint role, the same on both legs (one number in a file: every role)."""


@dataclass(frozen=True)
class ServoConfig:
    """The joint servo u = u_ff − Kp (q − q_d − δq) − Kd (q̇ − q̇_d).

    `servo = "plant"` runs it as Drake's PD-controlled actuators (implicit in SAP, saturated at
    the effort limits); `"explicit"` computes it in the controller once per control step.
    `feedforward` adds the gait's optimized torque u_ff (the paper's PD has none).

    `rates` is what q̇_d is: `"curve"`, the phase derivative of the virtual constraints over
    the domain's duration (the paper's); `"knots"`, the optimized joint rates at the gait's
    knots, linear between them (the rates the gait was solved with, continuous at lift-off).
    """

    kp: JointGains
    kd: JointGains
    servo: Literal["plant", "explicit"]
    feedforward: bool
    rates: Literal["curve", "knots"]

    def check(self, where: str) -> None:
        """Both gain sets are non-negative."""
        self.kp.check(f"{where}.kp")
        self.kd.check(f"{where}.kd")


@dataclass(frozen=True)
class BalanceConfig:
    """Pelvis roll/pitch corrections on the joint targets (0, 0: the paper's controller)."""

    torso_gain: float
    swing_foot_gain: float


@dataclass(frozen=True)
class SchedulingConfig:
    """A single support ends at τ ≥ 1, or at swing touchdown after `early_touchdown_after_tau`.

    `carry_over_tau` > 0 keeps the joint reference continuous where the controller changes
    domain or gait: the jump between the old reference's last value and the new one's first
    is added to the new reference and faded out by τ = `carry_over_tau` (a cubic with zero
    slope at both ends); 0, the paper's: the reference jumps to the new gait.
    """

    early_touchdown_after_tau: float
    carry_over_tau: float

    def check(self, where: str) -> None:
        """The early-touchdown phase is a phase."""
        require(
            0.0 <= self.early_touchdown_after_tau <= 1.0,
            f"{where}.early_touchdown_after_tau must be in [0, 1]",
        )
        require(0.0 <= self.carry_over_tau <= 1.0, f"{where}.carry_over_tau must be in [0, 1]")


@dataclass(frozen=True)
class StartConfig:
    """The start from rest: stand for `stand_s`, then ramp the command at `acceleration_m_s2`."""

    stand_s: float
    acceleration_m_s2: float

    def check(self, where: str) -> None:
        """A non-negative standing time and a positive ramp."""
        require(self.stand_s >= 0.0, f"{where}.stand_s must be >= 0")
        require(self.acceleration_m_s2 > 0.0, f"{where}.acceleration_m_s2 must be > 0")


@dataclass(frozen=True)
class ContactConfig:
    """Sole contact from its normal force, with hysteresis, as fractions of the nominal weight;
    the on threshold also clears the force sensor's noise by `min_on_deviations` of it."""

    on_fraction: float
    off_fraction: float
    min_on_deviations: float

    def check(self, where: str) -> None:
        """0 < off < on, and a finite, non-negative noise clearance."""
        require(
            0.0 < self.off_fraction < self.on_fraction,
            f"{where}: need 0 < off_fraction < on_fraction",
        )
        require(
            0.0 <= self.min_on_deviations < 1e3,
            f"{where}: min_on_deviations must be in [0, 1000)",
        )

    def thresholds(self, weight_n: float, force_std_n: float) -> tuple[float, float]:
        """(on, off) in N for a robot of nominal weight `weight_n` whose sensors read white
        noise of `force_std_n` per sample: the fractions of the weight, the on threshold raised
        to `min_on_deviations` noise deviations where the weight's share is below that, so that
        noise alone does not flag a touch."""
        on = max(self.on_fraction * weight_n, self.min_on_deviations * force_std_n)
        return on, self.off_fraction * weight_n


@dataclass(frozen=True)
class FootPlacementConfig:
    """The paper's heuristic regulator (docs/simulation.md, "Foot-placement regulator")."""

    kp_x: float
    kd_x: float
    kp_y: float
    kd_y: float
    velocity_measure: Literal["step", "window"]
    mid_step_window: float
    average_steps: Literal[1, 2]
    stance_offset: Literal["hold", "release", "both"]
    max_offset: float
    forward_on_at_s: float
    lateral_on_at_s: float
    heading_gain: float
    max_heading_offset: float
    speed_gain: float
    max_speed_offset: float
    sample_period_s: float

    def check(self, where: str) -> None:
        """The window is a phase interval; the clips are positive; the sampling period is at
        most 0.1 s (0: every control tick)."""
        require(0.0 < self.mid_step_window <= 1.0, f"{where}.mid_step_window must be in (0, 1]")
        require(0.0 <= self.sample_period_s <= 0.1, f"{where}.sample_period_s must be in [0, 0.1]")
        require(self.max_offset > 0.0, f"{where}.max_offset must be > 0")
        require(self.max_heading_offset > 0.0, f"{where}.max_heading_offset must be > 0")
        require(self.max_speed_offset > 0.0, f"{where}.max_speed_offset must be > 0")


@dataclass(frozen=True)
class AdaptiveConfig:
    """The paper's neural-network term Ψ_i = k_i Ŵ_iᵀ σ(V̂_iᵀ x̄_i)."""

    neurons: int
    seed: int
    learning_rate: float
    leakage: float
    lateral_learning_on_at_s: float
    k_x: float
    k_y: float
    velocity_scale: float
    angle_scale: float
    error_scale: float

    def check(self, where: str) -> None:
        """Positive sizes and scales."""
        require(self.neurons > 0, f"{where}.neurons must be > 0")
        require(self.seed >= 0, f"{where}.seed must be >= 0")
        require(self.learning_rate >= 0.0, f"{where}.learning_rate must be >= 0")
        require(self.leakage >= 0.0, f"{where}.leakage must be >= 0")
        require(
            self.lateral_learning_on_at_s >= 0.0, f"{where}.lateral_learning_on_at_s must be >= 0"
        )
        require(
            self.learning_rate * self.leakage < 1.0,
            f"{where}: learning_rate * leakage must be < 1 (each step keeps 1 - their product of Ŵ)",
        )
        for name in ("velocity_scale", "angle_scale", "error_scale"):
            require(getattr(self, name) > 0.0, f"{where}.{name} must be > 0")


@dataclass(frozen=True)
class ControllerGains:
    """Everything in a gains file, one typed table per section."""

    pd: ServoConfig
    balance: BalanceConfig
    scheduling: SchedulingConfig
    start: StartConfig
    contact: ContactConfig
    foot_placement: FootPlacementConfig
    adaptive: AdaptiveConfig

    def replace(self, section: str, **values) -> ControllerGains:
        """A copy with some keys of one section changed (checked like a file)."""
        table = dataclasses.asdict(getattr(self, section))
        table.update(values)
        sections = {
            f.name: dataclasses.asdict(getattr(self, f.name)) for f in dataclasses.fields(self)
        }
        sections[section] = table
        return build(ControllerGains, sections)


def load_gains(
    path: str | Path | None = None, overrides: dict | None = None, table: dict | None = None
) -> ControllerGains:
    """The default gains, with those of `path` and then `overrides` laid over them (same
    layout, any subset). `table` is `path`'s content when the caller has read it already (one
    read: the file cannot change between the two)."""
    source = str(path or GAINS_FILE) + (" with overrides" if overrides else "")
    try:
        raw = read_toml(GAINS_FILE, "gains")
        if path is not None:
            own = table if table is not None else read_toml(path, "gains")
            raw = merge(raw, own, spread=JOINT_ROLES)
        if overrides:
            raw = merge(raw, overrides, spread=JOINT_ROLES)
        return build(ControllerGains, raw)
    except ExotoolsError as e:
        raise ExotoolsError(f"gains {source}: {e}") from None


def _non_negative(settings, where: str) -> None:
    """Every number of a settings table is >= 0 (noise densities, spreads, ranges)."""
    for f in dataclasses.fields(settings):
        value = getattr(settings, f.name)
        if isinstance(value, float):
            require(value >= 0.0, f"{_at(where, f.name)} must be >= 0, not {value!r}")


def _at(where: str, name: str) -> str:
    return f"{where}.{name}" if where else name


@dataclass(frozen=True)
class ImuSettings:
    """The pelvis IMU (controllers/imu.py): white noise per sample at 1 kHz (the same density
    at another sample rate), bias random walk per √s,
    the spread of the seeded initial bias, and the sensor's range."""

    gyro_std: float
    accel_std: float
    gyro_bias_walk: float
    accel_bias_walk: float
    initial_gyro_bias_std: float
    initial_accel_bias_std: float
    max_rate_rad_s: float
    max_accel_m_s2: float

    check = _non_negative


@dataclass(frozen=True)
class FilterNoise:
    """The invariant EKF's continuous-time noise densities, and its leg-kinematics noise (m)."""

    gyro: float
    accel: float
    gyro_bias: float
    accel_bias: float
    contact: float
    kinematics: float

    check = _non_negative


@dataclass(frozen=True)
class InitialSpread:
    """The filter's initial standard deviations (also the spread of its perturbed start)."""

    orientation: float
    velocity: float
    position: float
    gyro_bias: float
    accel_bias: float

    check = _non_negative


@dataclass(frozen=True)
class EncoderSettings:
    """Absolute joint encoders: resolution and white noise per sample."""

    resolution_rad: float
    angle_std_rad: float
    rate_std_rad_s: float

    check = _non_negative


@dataclass(frozen=True)
class SoleForceSettings:
    """The soles' force sensors: white noise per sample (N)."""

    force_std_n: float

    check = _non_negative


@dataclass(frozen=True)
class EstimatorStart:
    """Whether the filter starts off the true state by one seeded draw of its initial spread."""

    perturbed: bool


@dataclass(frozen=True)
class SensorSettings:
    """Everything in an estimator settings file (controllers/estimator.toml)."""

    imu: ImuSettings
    filter: FilterNoise
    initial_std: InitialSpread
    encoders: EncoderSettings
    sole_force: SoleForceSettings
    start: EstimatorStart


def load_estimator_config(path: str | Path | None = None) -> SensorSettings:
    """Sensor noise and filter settings: controllers/estimator.toml, with those of `path` laid
    over it (same layout, any subset), checked like the gains."""
    source = str(path or ESTIMATOR_FILE)
    try:
        raw = read_toml(ESTIMATOR_FILE, "estimator settings")
        if path is not None:
            user = read_toml(path, "estimator settings")
            for table in user:
                require(table in raw, f"unknown table [{table}]")
            raw = merge(raw, user)
        return build(SensorSettings, raw)
    except ExotoolsError as e:
        raise ExotoolsError(f"estimator settings {source}: {e}") from None


def scale_imu(settings: SensorSettings, noise: float = 1.0, bias: float = 1.0) -> SensorSettings:
    """The settings with the IMU's white noise times `noise` and its bias (initial spread and
    random walk) times `bias`; the filter's noise model and initial bias spread scale with
    them, so it stays matched to its sensor (a sweep of sensor quality, not of mistuning)."""
    for name, value in (("noise", noise), ("bias", bias)):
        if not (math.isfinite(value) and value >= 0):
            raise ExotoolsError(f"IMU {name} scale must be a finite number >= 0, got {value!r}")
    imu, filt, std = settings.imu, settings.filter, settings.initial_std
    return dataclasses.replace(
        settings,
        imu=dataclasses.replace(
            imu,
            gyro_std=imu.gyro_std * noise,
            accel_std=imu.accel_std * noise,
            gyro_bias_walk=imu.gyro_bias_walk * bias,
            accel_bias_walk=imu.accel_bias_walk * bias,
            initial_gyro_bias_std=imu.initial_gyro_bias_std * bias,
            initial_accel_bias_std=imu.initial_accel_bias_std * bias,
        ),
        filter=dataclasses.replace(
            filt,
            gyro=filt.gyro * noise,
            accel=filt.accel * noise,
            gyro_bias=filt.gyro_bias * bias,
            accel_bias=filt.accel_bias * bias,
        ),
        initial_std=dataclasses.replace(
            std, gyro_bias=std.gyro_bias * bias, accel_bias=std.accel_bias * bias
        ),
    )


#: The project's additions to the paper's controller (docs/simulation.md, "Profiles"): each as
#: (section, key, its value when off). The `paper` profile has every one off.
ADDITIONS = {
    "heading term": ("foot_placement", "heading_gain", 0.0),
    "gait-speed term": ("foot_placement", "speed_gain", 0.0),
    "torso balance": ("balance", "torso_gain", 0.0),
    "swing-foot balance": ("balance", "swing_foot_gain", 0.0),
    "feedforward": ("pd", "feedforward", False),
    "knot-rate reference": ("pd", "rates", "curve"),
    "leakage": ("adaptive", "leakage", 0.0),
    "late lateral learning": ("adaptive", "lateral_learning_on_at_s", 0.0),
    "reference carry-over": ("scheduling", "carry_over_tau", 0.0),
}
#: `paper`: the paper's controller and nothing else; `extended`: the gains as the files give them
PROFILES = ("paper", "extended")


def check_additions(profile: str, additions: tuple[str, ...] | list[str]) -> None:
    """Named additions are known ones, each once, and only beside the `paper` profile (the
    `extended` one has them all)."""
    for name in additions:
        require(name in ADDITIONS, f"unknown addition {name!r}; known: {sorted(ADDITIONS)}")
    require(len(set(additions)) == len(additions), "an addition is named twice")
    require(
        not additions or profile == "paper",
        "additions are switched on one by one beside the paper profile; the extended profile "
        "has every one",
    )


def with_profile(
    gains: ControllerGains,
    profile: str,
    *user_tables: dict | None,
    additions: tuple[str, ...] = (),
) -> ControllerGains:
    """The gains of `profile`: for `paper`, every addition off but those named in `additions`
    (at the gains' values). An addition that a user's gains file or override table
    (`user_tables`) switches on without being named is an error under `paper`: an addition is
    measured in its own study, never mixed into the paper's rows."""
    require(profile in PROFILES, f"profile must be one of {list(PROFILES)}, not {profile!r}")
    check_additions(profile, additions)
    if profile == "extended":
        return gains
    for name, (section, key, off) in ADDITIONS.items():
        if name in additions:
            continue
        for table in user_tables:
            value = (table or {}).get(section, {}).get(key, off)
            require(
                value == off,
                f"gains {section}.{key} = {value!r} switches on the {name}, which the paper "
                "profile has off; use profile 'extended'",
            )
    off = [(s, k, v) for name, (s, k, v) in ADDITIONS.items() if name not in additions]
    for section in {s for s, _, _ in off}:
        gains = gains.replace(section, **{k: v for s, k, v in off if s == section})
    return gains
