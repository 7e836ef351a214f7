"""How far apart two gait libraries are, gait by gait: the largest difference of each quantity
a run reads. A hash only says whether two libraries are the same; this says by how much they
differ (a rebuild against the committed library, `make library`)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from exotools.gait.gait_types import Gait
from exotools.gait.library import GaitLibrary

#: the quantities compared per gait: (name, unit, the arrays of a gait)
QUANTITIES = (
    ("bezier", "rad", lambda g: [d.bezier for d in g.domains]),
    ("duration", "s", lambda g: [np.array([d.duration]) for d in g.domains]),
    ("q", "m|rad", lambda g: [d.knots["q"] for d in g.domains]),
    ("v", "m/s|rad/s", lambda g: [d.knots["v"] for d in g.domains]),
    ("u", "N·m", lambda g: [d.knots["u"] for d in g.domains]),
    (
        "wrench",
        "N|N·m",
        lambda g: [w for d in g.domains for _, w in sorted(d.knots["wrench"].items())],
    ),
)


@dataclass(frozen=True)
class GaitDifference:
    """The largest absolute difference of each quantity between two gaits at one velocity;
    None for a quantity whose arrays differ in shape (another knot count or degree)."""

    velocity: float
    largest: dict[str, float | None]

    @property
    def identical(self) -> bool:
        """Whether every compared value is the same, bit for bit."""
        return all(v == 0.0 for v in self.largest.values())

    def line(self) -> str:
        """`V m/s: largest difference bezier X rad, duration Y s, ...`."""
        if self.identical:
            return f"{self.velocity:g} m/s: identical"
        parts = [
            f"{name} {'other shape' if self.largest[name] is None else f'{self.largest[name]:.3g}'}"
            + ("" if self.largest[name] is None else f" {unit}")
            for name, unit, _ in QUANTITIES
        ]
        return f"{self.velocity:g} m/s: largest difference " + ", ".join(parts)


def gait_difference(a: Gait, b: Gait) -> GaitDifference:
    """The largest difference of every quantity between two gaits."""
    largest: dict[str, float | None] = {}
    for name, _, arrays in QUANTITIES:
        pairs = list(zip(arrays(a), arrays(b), strict=False))
        if len(arrays(a)) != len(arrays(b)) or any(np.shape(x) != np.shape(y) for x, y in pairs):
            largest[name] = None
            continue
        largest[name] = max(
            (float(np.max(np.abs(np.asarray(x) - np.asarray(y)))) for x, y in pairs if np.size(x)),
            default=0.0,
        )
    return GaitDifference(float(a.velocity), largest)


def compare_libraries(a: GaitLibrary, b: GaitLibrary) -> tuple[list[str], bool]:
    """(lines, same): first whether the content hashes and the model, contact and options
    agree, then one line per velocity (the largest differences, or the gait held by one only).
    `same` is whether the content hashes are equal."""
    ha, hb = a.content_sha256(), b.content_sha256()
    same = ha == hb
    lines = [f"content hash: {ha[:12]} and {hb[:12]}" + (" (the same)" if same else " (different)")]
    for key in ("model", "joint_names", "contact", "options"):
        if getattr(a, key) != getattr(b, key):
            lines.append(f"the {key.replace('_', ' ')} differ")
    velocities = sorted(set(a.velocities) | set(b.velocities))
    for v in velocities:
        in_a, in_b = v in a.velocities, v in b.velocities
        if in_a and in_b:
            lines.append(gait_difference(a.gait(v), b.gait(v)).line())
        else:
            lines.append(f"{v:g} m/s: only in the {'first' if in_a else 'second'} library")
    return lines, same
