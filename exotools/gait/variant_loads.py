"""What one gait asks of each model variant in single support: the centre of pressure and the
drives' share of their limits, knot by knot.

In single support on a flat sole the motion fixes a model's joint torques and stance wrench
(exotools.model.variants.single_support_forces), so these are the motion's alone: the same
numbers for a plain and a robust gait, whichever model the gait was optimized for. That is
what lets two libraries be compared variant by variant.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from exotools.constants import GRAVITY
from exotools.errors import ExotoolsError
from exotools.gait.check import LibraryChecker
from exotools.gait.gait_types import Gait
from exotools.gait.library import GaitLibrary
from exotools.model.variants import (
    VariantSpec,
    check_same_kinematics,
    single_support_forces,
    variant_model,
)

#: the name of the library's own model among the variants
NOMINAL = "nominal"


@dataclass(frozen=True)
class VariantLoad:
    """One model's single-support knots of one gait, in gait time order (`t` from the gait's
    start).

    `cop_forward` is the CoP along the stance sole (m, from its centre), `cop_outward` across
    it, positive away from the other foot; `effort_share` is the largest |u| / limit over the
    drives; `normal_share` the normal force over the model's weight.
    """

    name: str
    t: np.ndarray
    phase: np.ndarray  # τ of the single support, 0 at lift-off, 1 at touchdown
    stance: np.ndarray  # "left" or "right", the stance sole
    cop_forward: np.ndarray
    cop_outward: np.ndarray
    effort_share: np.ndarray
    normal_share: np.ndarray

    def cop_to_edge(self, half_length: float, half_width: float) -> np.ndarray:
        """Each knot's least distance from the CoP to the sole's edge (m; negative: outside)."""
        return np.minimum(
            half_length - np.abs(self.cop_forward), half_width - np.abs(self.cop_outward)
        )


def single_support_loads(
    library: GaitLibrary, gait: Gait, variants: list[VariantSpec]
) -> list[VariantLoad]:
    """The library's own model first, then each variant, over the gait's single supports."""
    checker = LibraryChecker(library)
    models = [(NOMINAL, checker.model)]
    for spec in variants:
        model = variant_model(spec)
        check_same_kinematics(checker.model, model, spec.name)
        models.append((spec.name, model))
    return [_loads(checker, gait, name, model) for name, model in models]


def _loads(checker: LibraryChecker, gait: Gait, name: str, model) -> VariantLoad:
    data = model.createData()
    effort = model.effortLimit[6:]
    weight = float(sum(i.mass for i in model.inertias)) * GRAVITY
    rows = []
    start = 0.0
    for dom in gait.domains:
        k = dom.knots
        if len(dom.stance) == 1:
            side = dom.stance[0]
            frame = checker.frames[side]
            outward = 1.0 if side == "left" else -1.0
            t0 = float(k["t"][0])
            for i in range(len(k["t"])):
                q, v, a = (
                    checker.q_pin(k["q"][i]),
                    checker.v_pin(k["v"][i]),
                    checker.v_pin(k["a"][i]),
                )
                u, w = single_support_forces(model, data, frame, q, v, a)
                fz, tx, ty = w[2], w[3], w[4]
                rows.append(
                    (
                        start + float(k["t"][i]) - t0,
                        (float(k["t"][i]) - t0) / dom.duration,
                        side,
                        -ty / fz,
                        outward * tx / fz,
                        float(np.max(np.abs(u) / effort)),
                        fz / weight,
                    )
                )
        start += dom.duration
    if not rows:
        raise ExotoolsError(f"the {gait.velocity:g} m/s gait has no single support")
    t, phase, stance, forward, across, share, normal = (
        np.array(c) for c in zip(*rows, strict=True)
    )
    return VariantLoad(name, t, phase, stance, forward, across, share, normal)
