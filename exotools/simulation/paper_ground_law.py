"""The paper's simulator's ground contact, as a pure law: Jiminy's `spring_damper` model
(docs/simulation.md, "The paper's simulator").

Per contact point, on a flat ground of normal z (`duburcqa/jiminy` at tag 1.8.12, commit
2354bc0, `core/src/engine/engine.cc`, `Engine::computeContactDynamics`, lines 3197-3238; the
paper-era commit ab67a29, 2021-04-16, has the same law in `core/src/engine/EngineMultiRobot.cc`,
lines 2983-3016):

- the depth d = z, the point in contact when d < 0 (`computeContactDynamicsAtFrame`, lines
  3142-3145: a first-order projection on the ground's normal);
- the normal force F_n = −min(k d + c ḋ, 0) (lines 3212-3214): a spring and a damper that can
  only push, the damper acting both ways;
- the tangential force −μ min(|v_t| / v_ε, 1) F_n v_t (lines 3218-3222), with v_t the slip
  velocity, not normalized: above v_ε a viscous law of slope μ F_n, so a block pushed at F
  slides at (F / W) / μ and never sticks;
- the whole force times tanh(2 (−d) / ε) when ε > 0 (lines 3225-3230): a blending of the
  first millimetre of penetration.

No torsion or other term: Jiminy's law has none.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from exotools.typed_config import require


@dataclass(frozen=True)
class SpringDamperLaw:
    """The law's coefficients: the spring (N/m) and damper (N·s/m) per point, the friction
    coefficient μ (force ratio per m/s of slip above v_ε, s/m: not a Coulomb coefficient),
    the friction ramp's width v_ε (m/s) and the blending depth ε (m; 0: none)."""

    stiffness_n_m: float
    damping_n_s_m: float
    friction: float
    transition_velocity_m_s: float
    transition_eps_m: float

    def check(self, where: str) -> None:
        """Finite, positive coefficients (ε may be 0: no blending)."""
        for name, low, high in (
            ("stiffness_n_m", 1e3, 1e9),
            ("damping_n_s_m", 0.0, 1e7),
            ("friction", 1e-3, 100.0),
            ("transition_velocity_m_s", 1e-5, 1.0),
            ("transition_eps_m", 0.0, 0.1),
        ):
            value = getattr(self, name)
            require(
                np.isfinite(value) and low <= value <= high,
                f"{where}.{name} must be in [{low:g}, {high:g}], not {value!r}",
            )


def point_forces(law: SpringDamperLaw, positions: np.ndarray, velocities: np.ndarray) -> np.ndarray:
    """The ground's force on each point (world frame, N), from the points' world positions and
    velocities (each an (n, 3) array), on the ground z = 0."""
    depth = positions[:, 2]
    into = depth < 0.0
    forces = np.zeros_like(positions)
    if not np.any(into):
        return forces
    d, v = depth[into], velocities[into]
    normal = -np.minimum(law.stiffness_n_m * d + law.damping_n_s_m * v[:, 2], 0.0)
    tangential = v.copy()
    tangential[:, 2] = 0.0
    ratio = np.minimum(np.linalg.norm(tangential, axis=1) / law.transition_velocity_m_s, 1.0)
    f = -(law.friction * ratio * normal)[:, None] * tangential
    f[:, 2] += normal
    if law.transition_eps_m > 0.0:
        f *= np.tanh(2.0 * (-d) / law.transition_eps_m)[:, None]
    forces[into] = f
    return forces
