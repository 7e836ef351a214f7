"""A gait as knot arrays per domain: the initial guess, the solver's answer, the library entry."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from gait_opt.hybrid import CYCLE

if TYPE_CHECKING:
    from gait_opt.options import GaitOptions


@dataclass
class DomainTrajectory:
    """Knots of one domain: times, q (Pinocchio), v, a, u, the wrench of each stance sole, and
    the Bezier coefficients of its virtual constraints (None for a guess that has none)."""

    name: str
    stance: tuple[str, ...]
    duration: float
    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    a: np.ndarray
    u: np.ndarray
    wrench: dict[str, np.ndarray]
    bezier: np.ndarray | None = None

    @property
    def knots(self) -> int:
        """Number of knots."""
        return len(self.t)


@dataclass
class GaitTrajectory:
    """One periodic four-domain gait."""

    velocity: float
    domains: list[DomainTrajectory]
    impulses: dict[int, np.ndarray] = field(default_factory=dict)  # per impact domain index

    @property
    def period(self) -> float:
        """Duration of the whole cycle (two steps)."""
        return float(sum(d.duration for d in self.domains))

    @property
    def stride(self) -> float:
        """Forward distance covered by one cycle."""
        return float(self.domains[-1].q[-1, 0] - self.domains[0].q[0, 0])


def knot_counts(options: GaitOptions) -> list[int]:
    """Knots per domain of the cycle."""
    tr = options.transcription
    return [tr.knots_single_support if dom.single else tr.knots_double_support for dom in CYCLE]
