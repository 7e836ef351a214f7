"""Any biped as an exotools model: reading and checking a robot description file (TOML).

A description names a URDF (a path, or ``example-robot-data:`` and a path inside that package),
the source joint that plays each of the six standard roles on each leg, the sole, the joints to lock
and their angles, limit overrides, the controller gains and gait-option overrides.
:func:`exotools.model.canonical_urdf.canonical_urdf` turns it into the URDF the rest of
exotools expects. Every error names the file and the key.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

from exotools import paths
from exotools.constants import JOINT_ROLES, SIDES
from exotools.errors import ModelError
from exotools.typed_config import read_toml

ERD_PREFIX = "example-robot-data:"
LIMIT_KEYS = ("lower_rad", "upper_rad", "effort_nm", "velocity_rad_s")
_TOP_KEYS = {"robot", "legs", "sole", "locked", "limits", "gait"}


class RobotDescriptionError(ModelError):
    """A robot description file is unreadable, incomplete or does not fit its URDF."""


@dataclass(frozen=True)
class RobotDescription:
    """A validated robot description; paths are resolved against the file's folder."""

    path: Path
    name: str
    urdf_path: Path
    root_link: str
    legs: dict[str, dict[str, str]]  # side -> role -> source joint name
    sole_offset: tuple[float, float, float]  # left sole centre in the left foot link frame
    sole_length: float
    sole_width: float
    friction: float
    locked_positions: dict[str, float] = field(default_factory=dict)
    limits: dict[str, dict[str, float]] = field(default_factory=dict)
    gains_file: Path | None = None
    gait_options: dict = field(default_factory=dict)

    @property
    def contact(self) -> dict:
        """The gait library's "contact" table for this robot."""
        return {
            "frames": {s: f"{s}_sole" for s in SIDES},
            "friction": self.friction,
            "sole_half_length": self.sole_length / 2,
            "sole_half_width": self.sole_width / 2,
        }


def _fail(path: Path, key: str, message: str) -> RobotDescriptionError:
    return RobotDescriptionError(f"{path}: {key}: {message}")


def _table(raw: dict, key: str, path: Path, required: bool = True) -> dict:
    value = raw.get(key.rsplit(".", 1)[-1])
    if value is None and not required:
        return {}
    if value is None:
        raise _fail(path, key, "missing")
    if not isinstance(value, dict):
        raise _fail(path, key, "must be a table")
    return value


def _string(table: dict, key: str, where: str, path: Path) -> str:
    value = table.get(key)
    if not isinstance(value, str) or not value:
        reason = "missing" if value is None else "must be a non-empty string"
        raise _fail(path, f"{where}.{key}", reason)
    return value


#: the bounds of a description's numbers: a robot's sole is within 2 m, its friction within 5,
#: its angles within a turn, its drives within 10 kN·m and 100 rad/s (1e308 is a typo)
SOLE_SIZE_MAX_M = 2.0
SOLE_OFFSET_MAX_M = 1.0
FRICTION_MAX = 5.0
ANGLE_MAX_RAD = 2 * math.pi
EFFORT_MAX_NM = 1e4
VELOCITY_MAX_RAD_S = 100.0


def _number(
    table: dict, key: str, where: str, path: Path, positive: bool = False, high: float = math.inf
) -> float:
    """A finite number, positive when asked, at most `high` in magnitude."""
    value = table.get(key)
    if value is None:
        raise _fail(path, f"{where}.{key}", "missing")
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise _fail(path, f"{where}.{key}", f"must be a finite number, got {value!r}")
    if positive and value <= 0:
        raise _fail(path, f"{where}.{key}", f"must be positive, got {value!r}")
    if abs(value) > high:
        raise _fail(path, f"{where}.{key}", f"must be at most {high:g} in magnitude, got {value!r}")
    return float(value)


def _no_unknown(table: dict, allowed, where: str, path: Path) -> None:
    unknown = sorted(set(table) - set(allowed))
    if unknown:
        raise _fail(path, f"{where}.{unknown[0]}" if where else unknown[0], "unknown key")


def resolve_path(text: str, base: Path) -> Path:
    """A path in a description: ``example-robot-data:REL`` or a path relative to `base`."""
    if text.startswith(ERD_PREFIX):
        return paths.example_robot_data_dir() / text[len(ERD_PREFIX) :]
    p = Path(text)
    return p if p.is_absolute() else base / p


def load_robot_description(path: str | Path) -> RobotDescription:
    """Read and validate a robot description; errors name the file and the offending key."""
    path = Path(path)
    raw = read_toml(path, "robot description", RobotDescriptionError)
    _no_unknown(raw, _TOP_KEYS, "", path)
    base = path.parent
    robot = _table(raw, "robot", path)
    _no_unknown(robot, {"name", "urdf", "root_link", "gains"}, "robot", path)
    name = _string(robot, "name", "robot", path)
    urdf_path = resolve_path(_string(robot, "urdf", "robot", path), base)
    if not urdf_path.is_file():
        raise _fail(path, "robot.urdf", f"no such file {str(urdf_path)!r}")
    gains_file = None
    if "gains" in robot:
        gains_file = resolve_path(_string(robot, "gains", "robot", path), base)
        if not gains_file.is_file():
            raise _fail(path, "robot.gains", f"no such file {str(gains_file)!r}")

    legs_raw = _table(raw, "legs", path)
    _no_unknown(legs_raw, SIDES, "legs", path)
    legs = {}
    for side in SIDES:
        leg = _table(legs_raw, f"legs.{side}", path)
        _no_unknown(leg, JOINT_ROLES, f"legs.{side}", path)
        legs[side] = {role: _string(leg, role, f"legs.{side}", path) for role in JOINT_ROLES}
    used = [j for leg in legs.values() for j in leg.values()]
    if len(set(used)) != len(used):
        twice = next(j for j in used if used.count(j) > 1)
        raise _fail(path, "legs", f"joint {twice!r} is given two roles")

    sole = _table(raw, "sole", path)
    _no_unknown(sole, {"length_m", "width_m", "offset_m", "friction"}, "sole", path)
    offset = sole.get("offset_m")
    if (
        not isinstance(offset, list)
        or len(offset) != 3
        or not all(
            isinstance(x, int | float)
            and not isinstance(x, bool)
            and math.isfinite(x)
            and abs(x) <= SOLE_OFFSET_MAX_M
            for x in offset
        )
    ):
        raise _fail(
            path,
            "sole.offset_m",
            f"must be three finite numbers [x, y, z] in metres, each within ±{SOLE_OFFSET_MAX_M:g}",
        )

    locked = _table(raw, "locked", path, required=False)
    for joint in locked:
        _number(locked, joint, "locked", path, high=ANGLE_MAX_RAD)
    limits = _table(raw, "limits", path, required=False)
    _no_unknown(limits, JOINT_ROLES, "limits", path)
    for role, table in limits.items():
        if not isinstance(table, dict):
            raise _fail(path, f"limits.{role}", "must be a table")
        _no_unknown(table, LIMIT_KEYS, f"limits.{role}", path)
        for key in table:
            high = {"effort_nm": EFFORT_MAX_NM, "velocity_rad_s": VELOCITY_MAX_RAD_S}
            _number(
                table, key, f"limits.{role}", path, positive=key in LIMIT_KEYS[2:],
                high=high.get(key, ANGLE_MAX_RAD),
            )  # fmt: skip
    gait = _table(raw, "gait", path, required=False)
    if any(not isinstance(t, dict) for t in gait.values()):
        raise _fail(path, "gait", "each entry must be a table of gait options")

    return RobotDescription(
        path=path,
        name=name,
        urdf_path=urdf_path,
        root_link=robot.get("root_link") or "",
        legs=legs,
        sole_offset=tuple(float(x) for x in offset),
        sole_length=_number(sole, "length_m", "sole", path, positive=True, high=SOLE_SIZE_MAX_M),
        sole_width=_number(sole, "width_m", "sole", path, positive=True, high=SOLE_SIZE_MAX_M),
        friction=_number(sole, "friction", "sole", path, positive=True, high=FRICTION_MAX),
        locked_positions={k: float(v) for k, v in locked.items()},
        limits={role: {k: float(v) for k, v in t.items()} for role, t in limits.items()},
        gains_file=gains_file,
        gait_options=gait,
    )
