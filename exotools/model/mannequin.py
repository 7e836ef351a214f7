"""The patient mannequin: example-robot-data's `human_description` meshes placed on our links.

The Gepetto human model has its own frames (x forward, y up, z to the right) and proportions.
Its visuals are posed once at the neutral configuration with Pinocchio, re-expressed in our link
frames (x forward, y left, z up) and scaled to the device's link lengths and the patient height.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np
import pinocchio as pin

from exotools import paths
from exotools.constants import SIDES
from exotools.model.loaders import ROBOT_DATA_PACKAGE
from exotools.model.meshes import read_stl

# human frame -> our frame: a rotation of +90 degrees about x (y up becomes z up)
_R = pin.utils.rotate("x", np.pi / 2)
# the human joint each leg segment's visuals hang from -> (our link, the joint at its proximal end)
_LEG_SEGMENTS = {
    "hip_Y": ("thigh", "hip_Z"),
    "knee_Z": ("shin", "knee_Z"),
    "ankle_X": ("foot", "ankle_Z"),
}
REFERENCE_HEIGHT_M = 1.75  # height of the human_description subject at scale 1


@dataclass(frozen=True)
class MannequinVisual:
    """One mesh placed in one of our links."""

    link_role: str
    side: str | None
    uri: str
    xyz: tuple[float, float, float]
    rpy: tuple[float, float, float]
    scale: tuple[float, float, float]


def human_urdf_path() -> Path:
    """The human_description URDF inside example-robot-data."""
    return paths.example_robot_data_dir() / "robots" / "human_description" / "robots" / "human.urdf"


@lru_cache(maxsize=1)
def _posed_visuals():
    share = paths.example_robot_data_dir().parent
    model, visual = pin.buildModelsFromUrdf(
        str(human_urdf_path()), package_dirs=[str(share)], geometry_types=pin.GeometryType.VISUAL
    )
    data = model.createData()
    vdata = pin.GeometryData(visual)
    pin.forwardKinematics(model, data, pin.neutral(model))
    pin.updateGeometryPlacements(model, data, visual, vdata)
    joints = {name: data.oMi[model.getJointId(name)].copy() for name in model.names}
    posed = []
    for i, g in enumerate(visual.geometryObjects):
        rel = Path(g.meshPath).resolve().relative_to(share.resolve() / ROBOT_DATA_PACKAGE)
        posed.append((model.names[g.parentJoint], rel.as_posix(), vdata.oMg[i].copy(), g.meshScale))
    return joints, posed


def _lowest_point(rel_path: str, placement: pin.SE3, scale: np.ndarray) -> float:
    vertices, _ = read_stl(paths.example_robot_data_dir() / rel_path)
    world = (placement.rotation @ (vertices * scale).T).T + placement.translation
    return float(world[:, 1].min())  # y is up in the human frame


def mannequin_visuals(
    thigh_length: float,
    shin_length: float,
    ankle_height: float,
    sole_thickness: float,
    height: float,
) -> list[MannequinVisual]:
    """Mannequin meshes for our links, scaled to the given lengths (m) and patient height (m)."""
    joints, posed = _posed_visuals()
    upper_scale = height / REFERENCE_HEIGHT_M
    hip_l, hip_r = joints["left_hip_Z"].translation, joints["right_hip_Z"].translation
    pelvis_origin = 0.5 * (hip_l + hip_r)
    human_thigh = np.linalg.norm(joints["left_knee_Z"].translation - hip_l)
    human_shin = np.linalg.norm(
        joints["left_ankle_Z"].translation - joints["left_knee_Z"].translation
    )
    seg_scale = {
        "thigh": thigh_length / human_thigh,
        "shin": shin_length / human_shin,
        "foot": upper_scale,
    }
    out = []
    for parent, rel, placement, mesh_scale in posed:
        side, _, joint = parent.partition("_")
        offset = np.zeros(3)
        if side in SIDES and joint in _LEG_SEGMENTS:
            role, proximal = _LEG_SEGMENTS[joint]
            s = seg_scale[role]
            origin = joints[f"{side}_{proximal}"].translation
            if role == "foot":  # rest the foot on the sole plate
                lowest = (_lowest_point(rel, placement, mesh_scale) - origin[1]) * s
                offset[2] = -(ankle_height - sole_thickness) - lowest
        else:  # head, arms, trunk and pelvis ride on our pelvis
            s, origin, side, role = upper_scale, pelvis_origin, None, "pelvis"
        xyz = s * (_R @ (placement.translation - origin)) + offset
        rot = _R @ placement.rotation
        out.append(
            MannequinVisual(
                role,
                side,
                f"package://{ROBOT_DATA_PACKAGE}/{rel}",
                tuple(float(x) for x in xyz),
                tuple(float(x) for x in pin.rpy.matrixToRpy(rot)),
                tuple(float(x) for x in s * np.asarray(mesh_scale)),
            )
        )
    return out
