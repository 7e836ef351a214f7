"""The offset plan: what a regulator hands the virtual-constraint controller on its
`offset_plan` input port, [domain, steps, δq at the domain's start (n), δq at its end (n)].

The controller blends the two along smoothstep(τ) while it is in that domain after that many
single supports; domain −1 plans every domain (a constant δq). So a regulator's Python runs at
its own sampling period, not at every control tick, and the desired trajectories never jump.
"""

from __future__ import annotations

import numpy as np

from exotools.constants import smoothstep


def offset_plan(domain: float, steps: float, start, end) -> np.ndarray:
    """The plan of one domain: δq from `start` to `end` over it."""
    return np.concatenate([[domain, steps], start, end])


def constant_plan(offsets) -> np.ndarray:
    """A plan that holds `offsets` in every domain."""
    return offset_plan(-1.0, -1.0, offsets, offsets)


def plan_applies(plan: np.ndarray, domain: float, steps: float) -> bool:
    """Whether `plan` is the plan of that domain after that many single supports."""
    return plan[0] < 0.0 or (plan[0] == domain and plan[1] == steps)


def plan_offsets(plan: np.ndarray, tau: float) -> np.ndarray:
    """δq of `plan` at phase τ."""
    n = (len(plan) - 2) // 2
    start, end = plan[2 : 2 + n], plan[2 + n :]
    return start + (end - start) * smoothstep(tau)
