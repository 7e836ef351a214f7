"""The simulated device's settings: models/plant.toml, typed (docs/simulation.md, "The
simulated device"). Pure data; exotools.simulation.device builds them into Drake.

A `PlantConfig` holds the drives' viscous damping and Coulomb friction, their reflected rotor
inertia and the ground contact (a spring-damper per sole-corner point, each with its own seeded
friction coefficient). `models/plant.toml` is the default device, with every value's source;
`RIGID` gives back the optimizer's own model (no losses, no drive inertia, one friction
coefficient, Drake's default near-rigid, inelastic point contact).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

from controllers.config import JointGains
from exotools import paths
from exotools.errors import ExotoolsError
from exotools.typed_config import as_table, build, merge, read_toml, require

PLANT_FILE = paths.MODELS_DIR / "plant.toml"
#: the plant names a scenario may give besides a file
PLANTS = ("device", "rigid")


def _non_negative_gains(gains: JointGains, where: str) -> None:
    for f in dataclasses.fields(gains):
        require(getattr(gains, f.name) >= 0.0, f"{where}.{f.name} must be >= 0")


@dataclass(frozen=True)
class JointLosses:
    """Each drive's viscous damping (N·m·s/rad) and Coulomb friction (N·m), per joint role; the
    friction is a saturated ramp of the joint rate, proportional below `coulomb_velocity_rad_s`."""

    viscous_damping: JointGains
    coulomb_friction: JointGains
    coulomb_velocity_rad_s: float

    def check(self, where: str) -> None:
        """Losses are non-negative; the ramp has a width."""
        _non_negative_gains(self.viscous_damping, f"{where}.viscous_damping")
        _non_negative_gains(self.coulomb_friction, f"{where}.coulomb_friction")
        require(
            1e-4 <= self.coulomb_velocity_rad_s <= 10.0,
            f"{where}.coulomb_velocity_rad_s must be in [1e-4, 10]",
        )


@dataclass(frozen=True)
class DriveInertia:
    """Each drive's rotor inertia reflected through its gear (kg·m²), per joint role."""

    reflected_inertia: JointGains

    def check(self, where: str) -> None:
        """Inertias are non-negative."""
        _non_negative_gains(self.reflected_inertia, f"{where}.reflected_inertia")


@dataclass(frozen=True)
class GroundContact:
    """The soles' contact with the ground.

    `model = "spring_damper"`: each contact point is a spring of `stiffness_n_m` and a damper
    of `damping_n_s_m` (SAP's linear model: stiffness and relaxation time c/k).
    `"rigid"`: Drake's default point contact, which the optimizer's model stands for (5e5 N/m
    and 0.2 s per pair: an inelastic, near-rigid impact). Each point's friction coefficient is
    the model's times a seeded draw from U[1 − friction_spread, 1 + friction_spread].
    """

    model: Literal["spring_damper", "rigid"]
    stiffness_n_m: float
    damping_n_s_m: float
    friction_spread: float

    def check(self, where: str) -> None:
        """A positive spring and a non-negative damper; a spread that keeps μ positive."""
        require(1e3 <= self.stiffness_n_m <= 1e9, f"{where}.stiffness_n_m must be in [1e3, 1e9]")
        require(0.0 <= self.damping_n_s_m <= 1e7, f"{where}.damping_n_s_m must be in [0, 1e7]")
        require(0.0 <= self.friction_spread <= 0.9, f"{where}.friction_spread must be in [0, 0.9]")


@dataclass(frozen=True)
class PlantConfig:
    """The simulated device (models/plant.toml's layout)."""

    joints: JointLosses
    drives: DriveInertia
    contact: GroundContact


#: the optimizer's own model
RIGID = PlantConfig(
    joints=JointLosses(JointGains(*[0.0] * 6), JointGains(*[0.0] * 6), 0.05),
    drives=DriveInertia(JointGains(*[0.0] * 6)),
    contact=GroundContact("rigid", 1e6, 0.0, 0.0),
)


def load_plant(plant: str = "device", overrides: dict | None = None) -> PlantConfig:
    """The device `plant` names ("device": models/plant.toml, "rigid": `RIGID`, else a TOML
    file in plant.toml's layout), with `overrides` (same layout, any subset) laid over it."""
    from exotools.constants import JOINT_ROLES

    source = {"device": str(PLANT_FILE), "rigid": "the rigid plant"}.get(plant, plant)
    try:
        if plant == "rigid":
            raw = as_table(RIGID)
        else:
            raw = read_toml(PLANT_FILE if plant == "device" else Path(plant), "plant")
            require(isinstance(raw, dict), "a plant file holds tables")
        if overrides:
            raw = merge(raw, overrides, spread=JOINT_ROLES)
        return build(PlantConfig, raw)
    except ExotoolsError as e:
        raise ExotoolsError(f"plant {source}: {e}") from None
