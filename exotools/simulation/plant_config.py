"""The simulated device's settings: models/plant.toml, typed (docs/simulation.md, "The
simulated device"). Pure data; exotools.simulation.device builds them into Drake.

A `PlantConfig` holds the drives' viscous damping and Coulomb friction, their reflected rotor
inertia and the ground contact (a spring-damper per sole-corner point, each with its own seeded
friction coefficient). `models/plant.toml` is the default device, with every value's source;
`RIGID` gives back the optimizer's own model (no losses, no drive inertia, one friction
coefficient, Drake's default near-rigid, inelastic point contact).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Literal

from exotools import paths
from exotools.errors import ExotoolsError, shown
from exotools.joint_roles import NonNegativePerRole
from exotools.simulation.paper_ground_law import SpringDamperLaw
from exotools.typed_config import as_table, build, merge, read_toml, require

PLANT_FILE = paths.MODELS_DIR / "plant.toml"
#: the paper's ground: the [contact] table that replaces the device's in "paper-ground"
PAPER_GROUND_FILE = paths.MODELS_DIR / "paper_ground.toml"
#: the plant names a scenario may give besides a file
PLANTS = ("device", "rigid", "paper-ground")


@dataclass(frozen=True)
class JointLosses:
    """Each drive's viscous damping (N·m·s/rad) and Coulomb friction (N·m), per joint role; the
    friction is a saturated ramp of the joint rate, proportional below `coulomb_velocity_rad_s`."""

    viscous_damping: NonNegativePerRole
    coulomb_friction: NonNegativePerRole
    coulomb_velocity_rad_s: float

    def check(self, where: str) -> None:
        """The ramp has a width (each loss is non-negative by its type)."""
        require(
            1e-4 <= self.coulomb_velocity_rad_s <= 10.0,
            f"{where}.coulomb_velocity_rad_s must be in [1e-4, 10]",
        )


@dataclass(frozen=True)
class DriveInertia:
    """Each drive's rotor inertia reflected through its gear (kg·m²), per joint role."""

    reflected_inertia: NonNegativePerRole


@dataclass(frozen=True)
class JiminyFriction:
    """The friction terms of Jiminy's `spring_damper` law (models/paper_ground.toml): its
    coefficient μ (a force ratio per m/s of slip, not Coulomb's), its ramp's width v_ε (m/s)
    and its blending depth ε (m)."""

    friction: float
    transition_velocity_m_s: float
    transition_eps_m: float


@dataclass(frozen=True)
class GroundContact:
    """The soles' contact with the ground.

    `model = "spring_damper"`: each contact point is a spring of `stiffness_n_m` and a damper
    of `damping_n_s_m` (SAP's linear model: stiffness and relaxation time c/k), with Coulomb
    friction. `"rigid"`: Drake's default point contact, which the optimizer's model stands for
    (5e5 N/m and 0.2 s per pair: an inelastic, near-rigid impact). Each point's friction
    coefficient is the model's times a seeded draw from U[1 − friction_spread, 1 + friction_spread].
    `"jiminy_spring_damper"`: the paper's simulator's law at each point, with the same spring
    and damper and the `jiminy` friction terms (exotools.simulation.paper_ground_law; one μ for
    every point, as in Jiminy: no spread).
    """

    model: Literal["spring_damper", "rigid", "jiminy_spring_damper"]
    stiffness_n_m: float
    damping_n_s_m: float
    friction_spread: float
    jiminy: JiminyFriction | None = None

    def check(self, where: str) -> None:
        """A positive spring and a non-negative damper; a spread that keeps μ positive; the
        friction terms exactly when the law is Jiminy's."""
        require(1e3 <= self.stiffness_n_m <= 1e9, f"{where}.stiffness_n_m must be in [1e3, 1e9]")
        require(0.0 <= self.damping_n_s_m <= 1e7, f"{where}.damping_n_s_m must be in [0, 1e7]")
        require(0.0 <= self.friction_spread <= 0.9, f"{where}.friction_spread must be in [0, 0.9]")
        skating = not self.in_drake
        require(
            (self.jiminy is not None) == skating,
            f"{where}.jiminy (the law's friction terms) goes with model = "
            '"jiminy_spring_damper", and only with it',
        )
        if skating:
            require(
                self.friction_spread == 0.0, f"{where}.friction_spread must be 0 on Jiminy's law"
            )
            self.law().check(f"{where}.jiminy")

    @property
    def in_drake(self) -> bool:
        """Whether Drake's own contact computes this ground (else the paper's ground system)."""
        return self.model != "jiminy_spring_damper"

    def law(self) -> SpringDamperLaw:
        """Jiminy's law with this contact's spring, damper and friction terms."""
        if self.jiminy is None:
            raise ExotoolsError(f"the {self.model!r} ground has no Jiminy law")
        return SpringDamperLaw(
            self.stiffness_n_m,
            self.damping_n_s_m,
            self.jiminy.friction,
            self.jiminy.transition_velocity_m_s,
            self.jiminy.transition_eps_m,
        )


@dataclass(frozen=True)
class PlantConfig:
    """The simulated device (models/plant.toml's layout)."""

    joints: JointLosses
    drives: DriveInertia
    contact: GroundContact


#: the optimizer's own model
RIGID = PlantConfig(
    joints=JointLosses(NonNegativePerRole(*[0.0] * 6), NonNegativePerRole(*[0.0] * 6), 0.05),
    drives=DriveInertia(NonNegativePerRole(*[0.0] * 6)),
    contact=GroundContact("rigid", 1e6, 0.0, 0.0),
)


def load_plant(plant: str = "device", overrides: dict | None = None) -> PlantConfig:
    """The device `plant` names ("device": models/plant.toml, "rigid": `RIGID`,
    "paper-ground": the device on the paper's simulator's ground, models/plant.toml with its
    [contact] replaced by models/paper_ground.toml's; else a TOML file in plant.toml's
    layout), with `overrides` (same layout, any subset) laid over it."""
    from exotools.constants import JOINT_ROLES

    source = {
        "device": str(PLANT_FILE),
        "rigid": "the rigid plant",
        "paper-ground": f"{PLANT_FILE} with {PAPER_GROUND_FILE}",
    }.get(plant, plant)
    try:
        if plant == "rigid":
            raw = as_table(RIGID)
        else:
            own = plant not in ("device", "paper-ground")
            raw = read_toml(Path(plant) if own else PLANT_FILE, "plant")
            require(isinstance(raw, dict), "a plant file holds tables")
            if plant == "paper-ground":
                ground = read_toml(PAPER_GROUND_FILE, "the paper's ground")
                require(
                    isinstance(ground, dict) and set(ground) == {"contact"},
                    f"{PAPER_GROUND_FILE.name} holds one table, [contact]",
                )
                raw["contact"] = ground["contact"]
        if overrides:
            raw = merge(raw, overrides, spread=JOINT_ROLES)
        return build(PlantConfig, raw)
    except ExotoolsError as e:
        raise ExotoolsError(f"plant {shown(source)}: {e}") from None
