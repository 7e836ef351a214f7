"""The terms both simulators of `exotools crosscheck` run on: `terms.toml`, typed."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Literal

from exotools.typed_config import build, read_toml, require

TERMS_FILE = Path(__file__).with_name("terms.toml")
JIMINY_MODELS = ("spring_damper", "constraint")


def _positive(where: str, name: str, value: float, high: float) -> None:
    require(0.0 < value <= high, f"{where}.{name} must be in (0, {high:g}], not {value!r}")


@dataclass(frozen=True)
class ContactTerms:
    """Jiminy's contact laws to run, and spring_damper's friction regularization and blending
    depth."""

    models: tuple[Literal["spring_damper", "constraint"], ...]
    transition_velocity_m_s: float
    transition_eps_m: float

    def check(self, where: str) -> None:
        """At least one law, each once; a regularization speed in (0, 1] m/s; a blending depth
        in (0, 0.1] m."""
        require(self.models, f"{where}.models must name at least one of {JIMINY_MODELS}")
        require(len(set(self.models)) == len(self.models), f"{where}.models repeats a law")
        _positive(where, "transition_velocity_m_s", self.transition_velocity_m_s, 1.0)
        _positive(where, "transition_eps_m", self.transition_eps_m, 0.1)


@dataclass(frozen=True)
class ServoTerms:
    """The clock PD's gains, the same on every joint."""

    kp: float
    kd: float

    def check(self, where: str) -> None:
        """Positive gains, at most 1e5 and 1e4."""
        _positive(where, "kp", self.kp, 1e5)
        _positive(where, "kd", self.kd, 1e4)


@dataclass(frozen=True)
class DrakeTerms:
    """Whether Drake also replays each gait with the device's own servo, and the plant step of
    its replays on the paper's ground (its law is explicit over a step)."""

    also_own_servo: bool
    paper_ground_time_step_s: float

    def check(self, where: str) -> None:
        """A step of 0.1-1 ms."""
        require(
            1e-4 <= self.paper_ground_time_step_s <= 1e-3,
            f"{where}.paper_ground_time_step_s must be in [1e-4, 1e-3]",
        )


@dataclass(frozen=True)
class WalkTerms:
    """How long each gait is replayed, and which."""

    cycles: int
    velocities: tuple[float, ...]

    def check(self, where: str) -> None:
        """1 to 50 cycles; speeds in (0, 5] m/s."""
        require(1 <= self.cycles <= 50, f"{where}.cycles must be in [1, 50], not {self.cycles}")
        for v in self.velocities:
            _positive(where, "velocities", v, 5.0)


@dataclass(frozen=True)
class BlockTerms:
    """The sliding block: its mass and size, the pushes (shares of its weight), the length."""

    mass_kg: float
    size_m: tuple[float, ...]
    push_ratios: tuple[float, ...]
    duration_s: float

    def check(self, where: str) -> None:
        """A real box, pushes in (0, 2], at least 1 s after the push starts at 0.5 s."""
        _positive(where, "mass_kg", self.mass_kg, 1e4)
        require(len(self.size_m) == 3, f"{where}.size_m must be [length, width, height]")
        for s in self.size_m:
            _positive(where, "size_m", s, 10.0)
        require(self.push_ratios, f"{where}.push_ratios must hold at least one push")
        for r in self.push_ratios:
            _positive(where, "push_ratios", r, 2.0)
        require(
            2.0 <= self.duration_s <= 30.0,
            f"{where}.duration_s must be in [2, 30] (the push "
            "starts at 0.5 s, the slip is measured over the last 1.5 s)",
        )


@dataclass(frozen=True)
class LandingTerms:
    """The sole landings: the tilts about the sole's long axis, the length."""

    tilts_deg: tuple[float, ...]
    duration_s: float

    def check(self, where: str) -> None:
        """Tilts in [0, 20] degrees; 0.1-5 s."""
        require(self.tilts_deg, f"{where}.tilts_deg must hold at least one tilt")
        for a in self.tilts_deg:
            require(0.0 <= a <= 20.0, f"{where}.tilts_deg must be in [0, 20], not {a!r}")
        require(0.1 <= self.duration_s <= 5.0, f"{where}.duration_s must be in [0.1, 5]")


@dataclass(frozen=True)
class StepperTerms:
    """The logging and command period, and Jiminy's largest integration step."""

    log_period_s: float
    jiminy_max_step_s: float

    def check(self, where: str) -> None:
        """Periods in [1e-4, 1e-2] s."""
        for name in ("log_period_s", "jiminy_max_step_s"):
            value = getattr(self, name)
            require(1e-4 <= value <= 1e-2, f"{where}.{name} must be in [1e-4, 1e-2] s")


@dataclass(frozen=True)
class CrossCheckTerms:
    """terms.toml."""

    contact: ContactTerms
    servo: ServoTerms
    drake: DrakeTerms
    walk: WalkTerms
    block: BlockTerms
    landing: LandingTerms
    stepper: StepperTerms

    def check(self, where: str) -> None:
        """The paper ground's plant step divides the control period: the PD is commanded
        every `stepper.log_period_s` on both sides."""
        require(
            abs(self.paper_ground_plant_steps * self.drake.paper_ground_time_step_s
                - self.stepper.log_period_s) < 1e-12,
            f"{where}: drake.paper_ground_time_step_s must divide stepper.log_period_s "
            f"({self.stepper.log_period_s:g} s)",
        )  # fmt: skip

    @property
    def paper_ground_plant_steps(self) -> int:
        """Plant steps per control period on Drake's paper ground."""
        return max(1, round(self.stepper.log_period_s / self.drake.paper_ground_time_step_s))


def load_terms(path: str | Path = TERMS_FILE) -> CrossCheckTerms:
    """The typed terms of `path`; a bad key or value is an ExotoolsError naming it."""
    return build(CrossCheckTerms, read_toml(path, "crosscheck terms"))
