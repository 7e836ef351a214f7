"""A library's own model in Pinocchio: the one place its embedded URDF becomes a model, with
the file's joint order mapped onto it, the sole frames, the contact's geometry and the weight."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from exotools.constants import GRAVITY, SIDES
from exotools.gait.library import GaitLibrary
from exotools.model.loaders import load_pinocchio


@dataclass(frozen=True)
class LibraryModel:
    """The model a library's gaits were planned on (Pinocchio's model; make its data with
    `model.createData()`)."""

    model: pin.Model
    #: where each of the library's joints (its column order) sits in q and in v
    q_index: np.ndarray
    v_index: np.ndarray
    #: the sole frames' ids, by side
    sole_frames: dict[str, int]
    sole_half_length: float
    sole_half_width: float
    friction: float
    #: the whole model's mass
    mass_kg: float

    @property
    def weight_n(self) -> float:
        return self.mass_kg * GRAVITY

    @property
    def sole_corners(self) -> np.ndarray:
        """The sole's four corners in its frame, (4, 3): x then y over (−, +)."""
        x, y = self.sole_half_length, self.sole_half_width
        return np.array([[sx * x, sy * y, 0.0] for sx in (-1, 1) for sy in (-1, 1)])


def library_model(library: GaitLibrary) -> LibraryModel:
    """The model embedded in `library` (an invalid URDF is an ExotoolsError)."""
    model = load_pinocchio(library.model["urdf"])
    ids = [model.getJointId(name) for name in library.joint_names]
    contact = library.contact
    return LibraryModel(
        model=model,
        q_index=np.array([model.joints[j].idx_q for j in ids]),
        v_index=np.array([model.joints[j].idx_v for j in ids]),
        sole_frames={s: model.getFrameId(contact.frames[s]) for s in SIDES},
        sole_half_length=float(contact.sole_half_length),
        sole_half_width=float(contact.sole_half_width),
        friction=float(contact.friction),
        mass_kg=float(pin.computeTotalMass(model)),
    )
