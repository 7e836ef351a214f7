"""Rewrite a robot description's source URDF into the URDF the rest of exotools expects.

- The 12 leg joints are renamed ``{side}_{role}`` and their axes turned to the standard signs (docs/model.md) (left
  leg x, z, y, y, y, x; the right leg's frontal and transverse axes mirrored), limits following,
  so that an offset on a joint means the same motion on every robot.
- Every other movable joint is welded at its locked angle; Pinocchio and Drake lump it.
- The root link becomes ``pelvis``, each ankle_frontal joint's child ``{side}_foot``, and a
  ``{side}_sole`` link is welded at the sole centre.
- Collisions become four sole-corner spheres per foot; the source's transmissions and simulator
  tags become one effort transmission per leg joint.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pinocchio as pin

from exotools.constants import JOINT_ROLES, SIDES
from exotools.model.robot_description import RobotDescription, RobotDescriptionError
from exotools.model.urdf import SOLE_SPHERE_RADIUS, add_transmissions, sole_corner_collisions

# the standard joint axes (docs/model.md, "Structure") in the pelvis frame at the zero configuration
STANDARD_AXES = {
    "left": {"hip_frontal": "x", "hip_transverse": "z", "hip_sagittal": "y", "knee": "y",
             "ankle_sagittal": "y", "ankle_frontal": "x"},
    "right": {"hip_frontal": "-x", "hip_transverse": "-z", "hip_sagittal": "y", "knee": "y",
              "ankle_sagittal": "y", "ankle_frontal": "-x"},
}  # fmt: skip
_UNIT = {"x": np.array([1.0, 0, 0]), "y": np.array([0, 1.0, 0]), "z": np.array([0, 0, 1.0])}
MAX_AXIS_TILT_DEG = 45.0  # an axis may lean this far from the standard (an inclined ankle, say)
MAX_SOLE_TILT_DEG = 5.0
MOVABLE = {"revolute", "continuous", "prismatic"}
_JOINT_MOTION_TAGS = ("axis", "limit", "dynamics", "mimic", "safety_controller", "calibration")


def _floats(text: str | None, default=(0.0, 0.0, 0.0)) -> np.ndarray:
    return np.array([float(x) for x in text.split()]) if text else np.array(default, dtype=float)


def _fmt(values) -> str:
    return " ".join(f"{float(v):.12g}" for v in values)


def _axis(joint: ET.Element) -> np.ndarray:
    el = joint.find("axis")
    axis = _floats(el.get("xyz") if el is not None else None, (1.0, 0.0, 0.0))
    return axis / np.linalg.norm(axis)


def _set_origin(joint: ET.Element, xyz: np.ndarray, rotation: np.ndarray) -> None:
    origin = joint.find("origin")
    if origin is None:
        origin = ET.SubElement(joint, "origin")
    origin.set("xyz", _fmt(xyz))
    origin.set("rpy", _fmt(pin.rpy.matrixToRpy(rotation)))


def _weld(joint: ET.Element, angle: float) -> None:
    """Turn a movable joint into a fixed one, frozen at `angle` (rad, or m if prismatic)."""
    origin = joint.find("origin")
    xyz = _floats(origin.get("xyz") if origin is not None else None)
    rotation = pin.rpy.rpyToMatrix(_floats(origin.get("rpy") if origin is not None else None))
    axis = _axis(joint)
    if joint.get("type") == "prismatic":
        xyz = xyz + rotation @ axis * angle
    else:
        rotation = rotation @ pin.AngleAxis(angle, axis).matrix()
    _set_origin(joint, xyz, rotation)
    for tag in _JOINT_MOTION_TAGS:
        for el in joint.findall(tag):
            joint.remove(el)
    joint.set("type", "fixed")


def _absolute_mesh_paths(robot: ET.Element, folder: Path) -> None:
    """Relative mesh file names are relative to the source URDF; keep them valid."""
    for mesh in robot.iter("mesh"):
        name = mesh.get("filename", "")
        if name and "://" not in name and not Path(name).is_absolute():
            mesh.set("filename", str((folder / name).resolve()))


def canonical_urdf(desc: RobotDescription) -> str:
    """The description's robot as a canonical exotools URDF (see the module docstring)."""
    try:
        robot = ET.fromstring(desc.urdf_source)
    except ET.ParseError as e:
        raise RobotDescriptionError(f"{desc.urdf_path}: not valid URDF XML: {e}") from None
    where = str(desc.path)
    joints = {j.get("name"): j for j in robot.findall("joint")}
    links = {lk.get("name"): lk for lk in robot.findall("link")}
    parent_joint = {j.find("child").get("link"): j for j in joints.values()}
    roots = [name for name in links if name not in parent_joint]
    if len(roots) != 1:
        raise RobotDescriptionError(f"{desc.urdf_path}: expected one root link, found {roots}")
    root = roots[0]
    if desc.root_link and desc.root_link != root:
        raise RobotDescriptionError(
            f"{where}: robot.root_link: {desc.root_link!r} is not the URDF's root ({root!r})"
        )

    role_of: dict[str, tuple[str, str]] = {}
    for side in SIDES:
        for role in JOINT_ROLES:
            source = desc.legs[side][role]
            key = f"legs.{side}.{role}"
            if source not in joints:
                raise RobotDescriptionError(f"{where}: {key}: no joint {source!r} in the URDF")
            if joints[source].get("type") not in ("revolute", "continuous"):
                raise RobotDescriptionError(f"{where}: {key}: {source!r} is not a revolute joint")
            role_of[source] = (side, role)
    feet = {}
    for side in SIDES:
        foot = joints[desc.legs[side]["ankle_frontal"]].find("child").get("link")
        chain, link = set(), foot
        while link in parent_joint:
            chain.add(parent_joint[link].get("name"))
            link = parent_joint[link].find("parent").get("link")
        missing = [r for r in JOINT_ROLES if desc.legs[side][r] not in chain]
        if missing:
            raise RobotDescriptionError(
                f"{where}: legs.{side}.{missing[0]}: {desc.legs[side][missing[0]]!r} is not "
                f"between the root and the {side} ankle_frontal joint"
            )
        feet[side] = foot
    for joint_name in desc.locked_positions:
        if joint_name not in joints:
            raise RobotDescriptionError(f"{where}: locked.{joint_name}: no such joint in the URDF")
        if joint_name in role_of:
            raise RobotDescriptionError(f"{where}: locked.{joint_name}: it is a leg joint")
        limit = joints[joint_name].find("limit")
        angle = desc.locked_positions[joint_name]
        if limit is not None and joints[joint_name].get("type") != "continuous":
            low, high = (float(limit.get(k, "nan")) for k in ("lower", "upper"))
            if low <= high and not low - 1e-9 <= angle <= high + 1e-9:
                raise RobotDescriptionError(
                    f"{where}: locked.{joint_name}: {angle:g} is outside the joint's limits "
                    f"[{low:g}, {high:g}]"
                )

    for name, joint in joints.items():
        kind = joint.get("type")
        if name in role_of or kind == "fixed":
            continue
        if kind not in MOVABLE:
            raise RobotDescriptionError(
                f"{desc.urdf_path}: joint {name!r} of type {kind!r} cannot be locked"
            )
        _weld(joint, desc.locked_positions.get(name, 0.0))

    for joint in joints.values():
        for el in joint.findall("mimic"):
            joint.remove(el)
    for el in list(robot):
        if el.tag not in ("link", "joint", "material"):
            robot.remove(el)
    for link in links.values():
        for el in link.findall("collision"):
            link.remove(el)
    _absolute_mesh_paths(robot, desc.urdf_path.parent)

    renamed_links = {root: "pelvis", **{feet[s]: f"{s}_foot" for s in SIDES}}
    new_names = set(renamed_links.values()) | {f"{s}_sole" for s in SIDES}
    clash = sorted(new_names & (set(links) - set(renamed_links)))
    if clash:
        raise RobotDescriptionError(f"{desc.urdf_path}: a link is already named {clash[0]!r}")
    for old, new in renamed_links.items():
        links[old].set("name", new)
    for joint in joints.values():
        for tag in ("parent", "child"):
            el = joint.find(tag)
            el.set("link", renamed_links.get(el.get("link"), el.get("link")))
    leg_names = {f"{s}_{r}" for s in SIDES for r in JOINT_ROLES}
    clash = sorted(leg_names & (set(joints) - set(role_of)))
    if clash:
        raise RobotDescriptionError(f"{desc.urdf_path}: a joint is already named {clash[0]!r}")
    for source, (side, role) in role_of.items():
        joints[source].set("name", f"{side}_{role}")
        joints[source].set("type", "revolute")

    for side in SIDES:
        x, y, z = desc.sole_offset
        offset = np.array([x, y if side == "left" else -y, z])
        ET.SubElement(robot, "link", name=f"{side}_sole")
        weld = ET.SubElement(robot, "joint", name=f"{side}_sole_fixed", type="fixed")
        ET.SubElement(weld, "origin", xyz=_fmt(offset), rpy="0 0 0")
        ET.SubElement(weld, "parent", link=f"{side}_foot")
        ET.SubElement(weld, "child", link=f"{side}_sole")
        foot = links[feet[side]]
        sole_corner_collisions(
            foot,
            side,
            tuple(offset),
            desc.sole_length / 2 - SOLE_SPHERE_RADIUS,
            desc.sole_width / 2 - SOLE_SPHERE_RADIUS,
        )

    leg_joints = {f"{s}_{r}": joints[desc.legs[s][r]] for s in SIDES for r in JOINT_ROLES}
    _align_axes(robot, leg_joints, where)
    _apply_limits(leg_joints, desc)
    add_transmissions(robot, [f"{s}_{r}" for s in SIDES for r in JOINT_ROLES])
    robot.set("name", desc.name)
    text = _to_text(robot)
    _check_soles_level(text, where)
    return text


def _to_text(robot: ET.Element) -> str:
    ET.indent(robot, space="  ")
    return '<?xml version="1.0"?>\n' + ET.tostring(robot, encoding="unicode") + "\n"


def _align_axes(robot: ET.Element, leg_joints: dict[str, ET.Element], where: str) -> None:
    """Flip each leg joint whose axis points against the standard one, so signs mean the same motion."""
    model = pin.buildModelFromXML(_to_text(robot), pin.JointModelFreeFlyer())
    data = model.createData()
    pin.forwardKinematics(model, data, pin.neutral(model))
    cos_tilt = np.cos(np.radians(MAX_AXIS_TILT_DEG))
    for name, joint in leg_joints.items():
        side, role = name.split("_", 1)
        expected = STANDARD_AXES[side][role]
        target = _UNIT[expected[-1]] * (-1.0 if expected.startswith("-") else 1.0)
        world_axis = data.oMi[model.getJointId(name)].rotation @ _axis(joint)
        alignment = float(world_axis @ target)
        if abs(alignment) < cos_tilt:
            raise RobotDescriptionError(
                f"{where}: legs.{side}.{role}: the joint's axis {np.round(world_axis, 3)} is more "
                f"than {MAX_AXIS_TILT_DEG:g} degrees from the standard {expected} axis"
            )
        if alignment < 0:
            axis_el = joint.find("axis")
            if axis_el is None:
                axis_el = ET.SubElement(joint, "axis")
            axis_el.set("xyz", _fmt(-_axis(joint)))
            limit = joint.find("limit")
            if limit is not None and limit.get("lower") is not None:
                lower, upper = float(limit.get("lower")), float(limit.get("upper", "0"))
                limit.set("lower", f"{-upper:.12g}")
                limit.set("upper", f"{-lower:.12g}")


def _apply_limits(leg_joints: dict[str, ET.Element], desc: RobotDescription) -> None:
    """Overrides from the description (in the standard signs (docs/model.md)), then a check that all are usable."""
    attribute = {
        "lower_rad": "lower",
        "upper_rad": "upper",
        "effort_nm": "effort",
        "velocity_rad_s": "velocity",
    }
    for name, joint in leg_joints.items():
        side, role = name.split("_", 1)
        limit = joint.find("limit")
        if limit is None:
            limit = ET.SubElement(joint, "limit")
        for key, value in desc.limits.get(role, {}).items():
            limit.set(attribute[key], f"{value:.12g}")
        try:
            lower, upper = float(limit.get("lower")), float(limit.get("upper"))
            effort, velocity = float(limit.get("effort")), float(limit.get("velocity"))
        except (TypeError, ValueError):
            raise RobotDescriptionError(
                f"{desc.path}: limits.{role}: {desc.legs[side][role]!r} has no complete limits "
                "in the URDF; give lower_rad, upper_rad, effort_nm and velocity_rad_s"
            ) from None
        if not (lower < upper and effort > 0 and velocity > 0):
            raise RobotDescriptionError(
                f"{desc.path}: limits.{role}: need lower < upper and positive effort and velocity"
            )


def _check_soles_level(urdf: str, where: str) -> None:
    model = pin.buildModelFromXML(urdf, pin.JointModelFreeFlyer())
    data = model.createData()
    pin.framesForwardKinematics(model, data, pin.neutral(model))
    for side in SIDES:
        rotation = data.oMf[model.getFrameId(f"{side}_sole")].rotation
        tilt = np.degrees(np.linalg.norm(pin.log3(rotation)))
        if tilt > MAX_SOLE_TILT_DEG:
            raise RobotDescriptionError(
                f"{where}: sole.offset_m: the {side} foot link is turned {tilt:.1f} degrees from "
                "the pelvis at the zero configuration; exotools needs level soles there"
            )
