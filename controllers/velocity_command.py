"""The commanded walking speed over time: a constant, a start from rest, or a user schedule."""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

from pydrake.systems.primitives import TrajectorySource
from pydrake.trajectories import PiecewisePolynomial

from controllers.config import StartConfig
from exotools.errors import ExotoolsError


@dataclass(frozen=True)
class VelocitySchedule:
    """Commanded forward velocity, linear between (time s, velocity m/s) points, held outside."""

    points: tuple[tuple[float, float], ...]

    def __post_init__(self):
        """Finite points, times strictly increasing, velocities non-negative."""
        if not self.points:
            raise ExotoolsError("a velocity schedule needs at least one point")
        for t, v in self.points:
            if not (math.isfinite(t) and math.isfinite(v)):
                raise ExotoolsError(f"velocity schedule point {t}:{v} is not finite")
            if t < 0 or v < 0:
                raise ExotoolsError(f"velocity schedule point {t:g}:{v:g} is negative")
        times = [t for t, _ in self.points]
        if any(b <= a for a, b in itertools.pairwise(times)):
            raise ExotoolsError("velocity schedule times must increase strictly")

    @classmethod
    def parse(cls, text: str) -> VelocitySchedule:
        """From "T:V,T:V,..." (e.g. "0:0,2:0.05,8:0.15")."""
        points = []
        for item in text.split(","):
            try:
                t, v = (float(x) for x in item.split(":"))
            except ValueError:
                raise ExotoolsError(
                    f"velocity schedule item {item!r} is not TIME:VELOCITY"
                ) from None
            points.append((t, v))
        return cls(tuple(points))

    @classmethod
    def constant(cls, velocity: float) -> VelocitySchedule:
        """The same command throughout."""
        return cls(((0.0, float(velocity)),))

    @classmethod
    def from_rest(cls, velocity: float, slowest: float, start: StartConfig) -> VelocitySchedule:
        """Stand for `start.stand_s`, then ramp from the slowest gait to `velocity`."""
        walk = start.stand_s
        points = [(0.0, 0.0)] if walk > 0 else []
        points.append((walk, slowest))
        if velocity > slowest:
            points.append((walk + (velocity - slowest) / start.acceleration_m_s2, velocity))
        return cls(tuple(points))

    def check_within(self, slowest: float, fastest: float, start: str) -> None:
        """Refuse commands the library cannot walk: above its fastest gait, ending below its
        slowest, or (for a start on the orbit) starting below it."""
        for t, v in self.points:
            if v > fastest + 1e-9:
                raise ExotoolsError(
                    f"commanded velocity {v:g} m/s at {t:g} s is outside the library's range "
                    f"({slowest:g} to {fastest:g} m/s)"
                )
        if self.final < slowest - 1e-9:
            raise ExotoolsError(
                f"commanded velocity {self.final:g} m/s is outside the library's range "
                f"({slowest:g} to {fastest:g} m/s)"
            )
        if start == "orbit" and self.at(0.0) < slowest - 1e-9:
            raise ExotoolsError(
                f"a start on the orbit needs a command of at least {slowest:g} m/s at 0 s"
            )

    @property
    def final(self) -> float:
        """The velocity held after the last point."""
        return self.points[-1][1]

    def at(self, t: float) -> float:
        """The command at time t."""
        return float(self.trajectory().value(t)[0, 0])

    def trajectory(self) -> PiecewisePolynomial:
        """The schedule as a first-order-hold trajectory."""
        times = [t for t, _ in self.points]
        values = [[v for _, v in self.points]]
        if len(times) == 1:
            times, values = [times[0], times[0] + 1.0], [values[0] * 2]
        return PiecewisePolynomial.FirstOrderHold(times, values)

    def source(self) -> TrajectorySource:
        """A Drake source system whose output is the command."""
        return TrajectorySource(self.trajectory())

    def __str__(self) -> str:
        """The same "T:V,..." text `parse` reads."""
        return ",".join(f"{t:g}:{v:g}" for t, v in self.points)
