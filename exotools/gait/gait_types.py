"""A gait as the library stores it (its four domains, their Bezier curves and knots) and as a
controller reads it (:class:`GaitReference`)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

DOMAIN_NAMES = ("left_single_support", "double_support", "right_single_support", "double_support")
DOMAIN_STANCE = (("left",), ("left", "right"), ("right",), ("left", "right"))


@dataclass
class Domain:
    """One domain of a gait: its virtual constraints and its knots (arrays)."""

    name: str
    stance: tuple[str, ...]
    duration: float
    bezier: np.ndarray  # (n_joints, M+1)
    knots: dict[str, Any]  # t, q, v, a, u (arrays) and wrench: {side: array}

    def to_json(self) -> dict:
        """The domain as plain JSON types."""
        k = self.knots
        return {
            "name": self.name,
            "stance": list(self.stance),
            "duration": float(self.duration),
            "bezier": np.asarray(self.bezier).tolist(),
            "knots": {
                **{key: np.asarray(k[key]).tolist() for key in ("t", "q", "v", "a", "u")},
                "wrench": {s: np.asarray(w).tolist() for s, w in k["wrench"].items()},
            },
        }


@dataclass
class Gait:
    """One periodic walking gait at one velocity."""

    velocity: float
    period: float
    step_length: float
    solver: dict
    domains: list[Domain]
    #: return-map stability records (exotools.gait.stability_record), one per closed loop
    stability: list[dict] = field(default_factory=list)

    def reference(self) -> GaitReference:
        """What a controller needs of this gait."""
        domains = []
        for d in self.domains:
            t = np.asarray(d.knots["t"])
            domains.append(
                DomainReference(
                    d.name,
                    d.stance,
                    d.duration,
                    np.asarray(d.bezier),
                    (t - t[0]) / d.duration,
                    np.asarray(d.knots["u"]),
                    np.asarray(d.knots["v"])[:, 6:],
                    _pelvis_roll_pitch(d),
                    _pelvis_velocity(d),
                )
            )
        return GaitReference(float(self.velocity), tuple(domains))

    def to_json(self) -> dict:
        """The gait as plain JSON types."""
        return {
            "velocity": float(self.velocity),
            "period": float(self.period),
            "step_length": float(self.step_length),
            "solver": self.solver,
            "domains": [d.to_json() for d in self.domains],
            **({"stability": self.stability} if self.stability else {}),
        }


@dataclass(frozen=True)
class DomainReference:
    """What a controller needs of one domain: stance, duration, Bezier coefficients, and at the
    knots' phases the optimized joint torques (for feedforward) and joint rates."""

    name: str
    stance: tuple[str, ...]
    duration: float
    bezier: np.ndarray
    tau_knots: np.ndarray
    torque_knots: np.ndarray
    joint_rate_knots: np.ndarray
    pelvis_rp_knots: np.ndarray  # pelvis roll and pitch at the knots
    pelvis_velocity_knots: np.ndarray  # pelvis linear velocity (heading frame) at the knots


@dataclass(frozen=True)
class GaitReference:
    """A gait for the controller: a stored gait or one re-timed between them."""

    velocity: float
    domains: tuple[DomainReference, ...]

    @property
    def period(self) -> float:
        """Duration of the whole cycle."""
        return float(sum(d.duration for d in self.domains))


def _pelvis_roll_pitch(domain: Domain) -> np.ndarray:
    """Roll and pitch of the pelvis at each knot of a domain, (N, 2)."""
    quats = np.asarray(domain.knots["q"])[:, 3:7]
    x, y, z, w = quats.T
    roll = np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = np.arcsin(np.clip(2 * (w * y - z * x), -1.0, 1.0))
    return np.column_stack([roll, pitch])


def _pelvis_velocity(domain: Domain) -> np.ndarray:
    """Linear velocity of the pelvis at each knot of a domain, in the pelvis's heading (yaw)
    frame, (N, 3): what the regulators compare the robot's heading-frame velocity with.

    Knot velocities are Pinocchio's free-flyer velocities, in the pelvis frame.
    """
    import pinocchio as pin

    q, v = np.asarray(domain.knots["q"]), np.asarray(domain.knots["v"])
    out = []
    for qk, vk in zip(q, v, strict=True):
        rotation = pin.Quaternion(qk[6], *qk[3:6]).toRotationMatrix()
        yaw = np.arctan2(rotation[1, 0], rotation[0, 0])
        c, s = np.cos(yaw), np.sin(yaw)
        heading = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        out.append(heading.T @ rotation @ vk[:3])
    return np.array(out)
