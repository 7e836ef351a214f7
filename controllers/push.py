"""A push on the pelvis: a constant force applied for a while (paper: 400 N or 200 N, 0.1 s)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.primitives import TrajectorySource
from pydrake.trajectories import PiecewisePolynomial

from exotools.errors import ExotoolsError

#: Latest start and longest duration of a push, s: a day of simulated walking (at the measured
#: real-time factor of about 0.6, well over a day of computing), beyond any run.
MAX_TIME_S = 86_400.0
#: Shortest push, s: the simulated plant's time step (1 ms); a shorter push can fall between two
#: steps and not act at all.
MIN_DURATION_S = 1e-3
#: Largest push force, N (magnitude of FX, FY): 25 times the paper's largest push (400 N); on
#: the 135 kg model it is 7.5 g, an impact rather than a push.
MAX_FORCE_N = 10_000.0


@dataclass(frozen=True)
class Push:
    """Force (N, world frame) at the pelvis origin from `start` for `duration` seconds."""

    start: float
    duration: float
    force: tuple[float, float, float]

    @classmethod
    def parse(cls, text: str) -> Push:
        """'T:DURATION:FX[,FY]' (s, s, N; FX forward, FY to the left) -> Push.

        Raises ExotoolsError naming the part that is malformed or out of bounds: T in
        [0, MAX_TIME_S], DURATION in [MIN_DURATION_S, MAX_TIME_S], the force's magnitude at most
        MAX_FORCE_N (NaN and infinities are out of every bound).
        """
        try:
            start_text, duration_text, force_text = text.split(":")
            start, duration = float(start_text), float(duration_text)
            components = [float(f) for f in force_text.split(",")]
            if len(components) not in (1, 2):
                raise ValueError
        except ValueError:
            raise ExotoolsError(
                f"malformed push {text!r}: expected T:DURATION:FX[,FY] in s, s, N"
            ) from None
        if not 0.0 <= start <= MAX_TIME_S:  # False for NaN
            raise ExotoolsError(
                f"malformed push {text!r}: start T must be in [0, {MAX_TIME_S:g}] s, got {start:g}"
            )
        if not MIN_DURATION_S <= duration <= MAX_TIME_S:
            raise ExotoolsError(
                f"malformed push {text!r}: DURATION must be in [{MIN_DURATION_S:g}, "
                f"{MAX_TIME_S:g}] s, got {duration:g}"
            )
        fx, fy = components[0], components[1] if len(components) == 2 else 0.0
        magnitude = math.hypot(fx, fy)  # inf if either is; NaN if either is NaN
        if not magnitude <= MAX_FORCE_N:
            raise ExotoolsError(
                f"malformed push {text!r}: the force must be finite and at most "
                f"{MAX_FORCE_N:g} N in magnitude, got {magnitude:g} N"
            )
        return cls(start, duration, (fx, fy, 0.0))

    @property
    def end(self) -> float:
        """When the push stops (s)."""
        return self.start + self.duration

    @property
    def impulse(self) -> np.ndarray:
        """Force × duration (N·s)."""
        return np.asarray(self.force) * self.duration


#: the most pushes one run takes
MAX_PUSHES = 100


def check_pushes(pushes: list[Push]) -> None:
    """At most MAX_PUSHES, and at no instant more than MAX_FORCE_N in all (the limit holds for
    the pushes together, not for each alone: 20 000 pushes of 100 N at one instant are 2 MN)."""
    if len(pushes) > MAX_PUSHES:
        raise ExotoolsError(f"{len(pushes)} pushes: a run takes at most {MAX_PUSHES}")
    for t in sorted({p.start for p in pushes}):
        total = np.sum([p.force for p in pushes if p.start <= t < p.end], axis=0)
        if np.hypot(total[0], total[1]) > MAX_FORCE_N:
            raise ExotoolsError(
                f"the pushes acting at {t:g} s add up to {np.hypot(total[0], total[1]):g} N, "
                f"more than {MAX_FORCE_N:g} N"
            )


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
