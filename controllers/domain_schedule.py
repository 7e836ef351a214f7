"""When the controller changes domain: its mode, and the law of one tick, as pure functions of
numbers (controllers.virtual_constraint reads the ports and holds the state)."""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
from pydrake.common.containers import namedview

#: The controller's discrete state: current domain and its start time, single supports done,
#: whether it walks yet (a start from rest stands until the command reaches the library), the
#: velocity of the gait it walks, and the τ at which the previous domain ended.
Mode = namedview("Mode", ["domain", "start_time", "steps", "walking", "gait_velocity", "end_tau"])
# the fields of Mode, by index, for the per-tick code
DOMAIN, START, STEPS, WALKING, GAIT_VELOCITY, END_TAU = range(6)


def next_mode(
    old: Sequence[float],
    now: float,
    command: float,
    tau: float,
    touched: bool,
    swings: Sequence[float],
    min_velocity: float,
    gait_velocity: Callable[[float], float],
    out: np.ndarray,
) -> None:
    """Write into `out` (which holds `old`) the mode after the tick at `now`.

    Standing, the robot starts to walk when the `command` reaches the library's slowest gait.
    Walking, the domain ends when its τ reaches 1 or, in single support, when `touched` (the
    swing sole's touchdown, looked for after a τ of the caller's choosing); the next domain
    starts now on the gait `gait_velocity(command)` (the command clamped to the library), with
    the τ the last one ended at, and a single support that ends counts a step. `swings` holds
    each domain's swing side (0 in double support)."""
    if not old[WALKING]:
        if command >= min_velocity - 1e-9:
            out[WALKING] = 1.0
            out[START] = now
            out[GAIT_VELOCITY] = gait_velocity(command)
        return
    d = int(old[DOMAIN])
    if tau >= 1.0 or touched:
        out[DOMAIN] = (d + 1) % len(swings)
        out[END_TAU] = min(max(tau, 0.0), 1.0)
        out[START] = now
        out[STEPS] = old[STEPS] + (1.0 if swings[d] != 0.0 else 0.0)
        out[GAIT_VELOCITY] = gait_velocity(command)
