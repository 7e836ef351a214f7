"""A push on the pelvis: a constant force applied for a while (paper: 400 N or 200 N, 0.1 s)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.multibody.math import SpatialForce
from pydrake.multibody.plant import ExternallyAppliedSpatialForce, MultibodyPlant
from pydrake.systems.framework import LeafSystem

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


class PelvisPush(LeafSystem):
    """Output `spatial_forces`: the pushes active at the current time, for the plant's
    `applied_spatial_force` input."""

    def __init__(self, plant: MultibodyPlant, pushes: list[Push], body: str = "pelvis"):
        """The pushes act on `body` at its origin."""
        super().__init__()
        self._body = plant.GetBodyByName(body).index()
        self._pushes = list(pushes)
        self.spatial_forces_port = self.DeclareAbstractOutputPort(
            "spatial_forces",
            lambda: AbstractValue.Make([ExternallyAppliedSpatialForce()]),
            self._calc,
            prerequisites_of_calc={self.time_ticket()},
        )

    def _calc(self, context, output) -> None:
        t = context.get_time()
        forces = []
        for push in self._pushes:
            if push.start <= t < push.start + push.duration:
                f = ExternallyAppliedSpatialForce()
                f.body_index = self._body
                f.p_BoBq_B = np.zeros(3)
                f.F_Bq_W = SpatialForce(np.zeros(3), np.asarray(push.force, dtype=float))
                forces.append(f)
        output.set_value(forces)
