"""How far the joint reference jumps when the controller changes gait at a domain switch.

A new command takes effect when the next domain starts, on that domain of the gait at the
command (controllers.virtual_constraint). Between two gaits of a library the reference then
jumps from the old gait's domain end to the new gait's next domain start; within one gait the
domains meet. The jumps measure how smoothly a library varies with speed, which the paper's
controller (no carry-over, `[scheduling] carry_over_tau`) passes straight to the servo.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from exotools.errors import ExotoolsError
from exotools.gait.bezier import evaluate
from exotools.gait.library import GaitLibrary


@dataclass(frozen=True)
class GaitChange:
    """The jump from `slower`'s domain `domain` end to `faster`'s next domain start (rad, per
    joint in the library's order), and the same gap within `slower` (zero on a valid gait)."""

    slower: float
    faster: float
    domain: str
    next_domain: str
    jump: np.ndarray
    own_gap: float

    @property
    def largest(self) -> float:
        """The largest |jump| over the joints."""
        return float(np.max(np.abs(self.jump)))


def gait_changes(library: GaitLibrary) -> list[GaitChange]:
    """Every domain switch between each pair of neighbouring gaits, from the slower to the
    faster (the other way is the same jump, reversed)."""
    if len(library.gaits) < 2:
        raise ExotoolsError("a library of one gait never changes gait")
    changes = []
    for slow, fast in zip(library.gaits, library.gaits[1:], strict=False):
        a, b = slow.reference().domains, fast.reference().domains
        for d, domain in enumerate(a):
            n = (d + 1) % len(a)
            end = evaluate(domain.bezier, 1.0)[0]
            changes.append(
                GaitChange(
                    slower=slow.velocity,
                    faster=fast.velocity,
                    domain=domain.name,
                    next_domain=b[n].name,
                    jump=evaluate(b[n].bezier, 0.0)[0] - end,
                    own_gap=float(np.max(np.abs(evaluate(a[n].bezier, 0.0)[0] - end))),
                )
            )
    return changes
