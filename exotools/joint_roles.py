"""One number per joint role of a leg, the same on both legs: the base of every per-role table
(the servo's gains, the device's drive losses, the gait's torque reserve)."""

from __future__ import annotations

import typing
from dataclasses import dataclass

import numpy as np

from exotools.constants import JOINT_ROLES
from exotools.errors import ExotoolsError


@dataclass(frozen=True)
class PerJointRole:
    """A value for each of JOINT_ROLES; a joint ("left_knee") takes its role's."""

    hip_frontal: float
    hip_transverse: float
    hip_sagittal: float
    knee: float
    ankle_sagittal: float
    ankle_frontal: float

    def for_joints(self, joint_names: list[str]) -> np.ndarray:
        """The values in the order of `joint_names` ("left_knee", ...)."""
        return np.array([self.of_joint(n) for n in joint_names])

    def of_joint(self, joint_name: str) -> float:
        """The value of one joint, by its role ("right_hip_sagittal" -> hip_sagittal)."""
        role = joint_name.split("_", 1)[-1]
        if role not in JOINT_ROLES:
            raise ExotoolsError(f"joint {joint_name!r} has no role (one of {JOINT_ROLES})")
        return float(getattr(self, role))


@dataclass(frozen=True)
class NonNegativePerRole(PerJointRole):
    """A non-negative value per joint role (a gain, a loss, an inertia); one number in a file
    fills every role."""

    SCALAR_FILLS_ALL: typing.ClassVar[bool] = True

    def check(self, where: str) -> None:
        """Each value is >= 0."""
        for role in JOINT_ROLES:
            if not getattr(self, role) >= 0.0:  # NaN fails too
                raise ExotoolsError(f"{where}.{role} must be >= 0")
