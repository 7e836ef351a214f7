"""A push on the pelvis: a constant force applied for a while (paper: 400 N or 200 N, 0.1 s)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.primitives import TrajectorySource
from pydrake.trajectories import PiecewisePolynomial

from exotools.errors import ExotoolsError


@dataclass(frozen=True)
class Push:
    """Force (N, world frame) at the pelvis origin from `start` for `duration` seconds."""

    start: float
    duration: float
    force: tuple[float, float, float]

    @classmethod
    def parse(cls, text: str) -> Push:
        """'T:DURATION:FX[,FY]' (s, s, N; FX forward, FY to the left) -> Push."""
        try:
            start, duration, force = text.split(":")
            components = [float(f) for f in force.split(",")]
            if len(components) not in (1, 2):
                raise ValueError
            values = [float(start), float(duration), *components]
        except ValueError:
            raise ExotoolsError(
                f"malformed push {text!r}: expected T:DURATION:FX[,FY] in s, s, N"
            ) from None
        if not all(math.isfinite(x) for x in values) or values[0] < 0 or values[1] <= 0:
            raise ExotoolsError(f"malformed push {text!r}: need T >= 0 and DURATION > 0")
        fy = components[1] if len(components) == 2 else 0.0
        return cls(values[0], values[1], (components[0], fy, 0.0))

    @property
    def impulse(self) -> np.ndarray:
        """Force × duration (N·s)."""
        return np.asarray(self.force) * self.duration


def pelvis_push_source(
    plant: MultibodyPlant, pushes: list[Push], body: str = "pelvis"
) -> TrajectorySource:
    """A Drake source of the pushes as generalized forces, for the plant's
    `applied_generalized_force` input.

    A world-frame force at the origin of a floating body is, in generalized coordinates, the
    same vector on the translational velocities of its floating joint (Drake's are the body
    origin's velocity in the world frame). The force is a zero-order hold over the pushes'
    start and end times, summed where they overlap, so the whole run needs no Python per step.
    """
    floating = plant.GetBodyByName(body)
    if not floating.is_floating_base_body():
        raise ValueError(f"the push needs a floating body, and {body!r} is not one")
    translational = floating.floating_velocities_start_in_v() + 3
    times = sorted({0.0, *(t for p in pushes for t in (p.start, p.start + p.duration))})
    times.append(times[-1] + 1.0)
    values = np.zeros((plant.num_velocities(), len(times)))
    for k, t in enumerate(times[:-1]):
        for push in pushes:
            if push.start <= t < push.start + push.duration:
                values[translational : translational + 3, k] += push.force
    return TrajectorySource(PiecewisePolynomial.ZeroOrderHold(times, values))
