"""The model a command works on: the lumped exoskeleton of a ModelSpec, or any biped's
robot description. Both give what a gait library records and what the simulation needs."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from exotools.model.params import ModelSpec


@dataclass(frozen=True)
class ModelSelection:
    """A canonical URDF with its library metadata, contact table and per-robot settings."""

    name: str
    urdf: str
    contact: dict
    metadata: dict  # the library's "model" fields besides name and urdf
    gait_options: dict = field(default_factory=dict)  # overrides of gait_opt/defaults.toml
    source: str = ""  # where the model comes from, for error messages
    gains_file: Path | None = None

    @property
    def library_model(self) -> dict:
        """The gait library's "model" table."""
        return {"name": self.name, **self.metadata, "urdf": self.urdf}


def exoskeleton(spec: ModelSpec) -> ModelSelection:
    """The lumped human + exoskeleton model of `spec`."""
    from exotools.model.urdf import build_urdf

    geo = spec.device.geometry
    return ModelSelection(
        name=spec.device.name,
        urdf=build_urdf(spec),
        contact={
            "frames": {"left": "left_sole", "right": "right_sole"},
            "friction": spec.device.friction,
            "sole_half_length": geo.sole_length_m / 2,
            "sole_half_width": geo.sole_width_m / 2,
        },
        metadata={
            "patient": {"mass_kg": spec.patient.mass_kg, "height_m": spec.patient.height_m},
            "variant": spec.variant.as_dict(),
        },
    )


def robot(path: str | Path) -> ModelSelection:
    """The biped of the robot description file at `path`."""
    from exotools.model.canonical_urdf import canonical_urdf
    from exotools.model.robot_description import load_robot_description

    desc = load_robot_description(path)
    return ModelSelection(
        name=desc.name,
        urdf=canonical_urdf(desc),
        contact=desc.contact,
        metadata={"robot": desc.name, "robot_sha256": desc.sha256},
        gait_options=desc.gait_options,
        gains_file=desc.gains_file,
        source=str(desc.path),
    )
