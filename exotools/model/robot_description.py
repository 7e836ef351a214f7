"""Any biped as an exotools model: reading and checking a robot description file (TOML).

A description names a URDF (a path, or ``example-robot-data:`` and a path inside that package),
the source joint that plays each of the six standard roles on each leg, the sole, the joints to lock
and their angles, limit overrides, the controller gains and gait-option overrides.
:func:`exotools.model.canonical_urdf.canonical_urdf` turns it into the URDF the rest of
exotools expects. Every error names the file and the key.
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated

from exotools import paths
from exotools.constants import JOINT_ROLES, SIDES
from exotools.errors import ModelError
from exotools.safe_read import read_regular
from exotools.typed_config import Range, key_path, load_with_bytes, require

ERD_PREFIX = "example-robot-data:"
#: the largest source URDF a description may name
MAX_URDF_BYTES = 64 << 20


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
    #: the robot's simulated device (a plant file in models/plant.toml's layout); None: its
    #: rigid model
    plant_file: Path | None = None
    gait_options: dict = field(default_factory=dict)
    #: additions to the paper's controller its runs switch on (see RobotTable)
    additions: tuple[str, ...] = ()
    #: the source URDF's bytes, read once with the description
    urdf_source: bytes = b""
    #: SHA-256 of the description file's bytes and its source URDF's: a library built from
    #: it records this, and a run finds the description's gains by comparing it
    sha256: str = ""

    @property
    def contact(self) -> dict:
        """The gait library's "contact" table for this robot."""
        return {
            "frames": {s: f"{s}_sole" for s in SIDES},
            "friction": self.friction,
            "sole_half_length": self.sole_length / 2,
            "sole_half_width": self.sole_width / 2,
        }


#: the bounds of a description's numbers: a robot's sole is within 2 m, its friction within 5,
#: its angles within a turn, its drives within 10 kN·m and 100 rad/s (1e308 is a typo)
SOLE_SIZE_MAX_M = 2.0
SOLE_OFFSET_MAX_M = 1.0
FRICTION_MAX = 5.0
ANGLE_MAX_RAD = 2 * math.pi
EFFORT_MAX_NM = 1e4
VELOCITY_MAX_RAD_S = 100.0

_Angle = Annotated[float, Range(-ANGLE_MAX_RAD, ANGLE_MAX_RAD, unit="rad")]
_SoleSize = Annotated[float, Range(0.0, SOLE_SIZE_MAX_M, open_low=True, unit="m")]
_SoleOffset = Annotated[float, Range(-SOLE_OFFSET_MAX_M, SOLE_OFFSET_MAX_M, unit="m")]


def _named(value: str, where: str) -> None:
    require(bool(value), f"{where} must be a non-empty string")


@dataclass(frozen=True)
class RobotTable:
    """[robot]: the name, the URDF, its floating-base link and the gains file."""

    name: str
    urdf: str
    root_link: str = ""
    gains: str | None = None
    requirements: str | None = None  # a gait options file of its landing requirements
    plant: str | None = None  # its device, a plant file
    #: the project's additions to the paper's controller (controllers.config.ADDITIONS) the
    #: robot's runs switch on beside the paper profile, at its gains file's values
    additions: tuple[str, ...] = ()

    def check(self, where: str) -> None:
        """Names and paths are not empty."""
        _named(self.name, key_path(where, "name"))
        _named(self.urdf, key_path(where, "urdf"))
        for key in ("gains", "requirements", "plant"):
            if getattr(self, key) is not None:
                _named(getattr(self, key), key_path(where, key))


@dataclass(frozen=True)
class Leg:
    """[legs.SIDE]: the source joint of each standard joint role."""

    hip_frontal: str
    hip_transverse: str
    hip_sagittal: str
    knee: str
    ankle_sagittal: str
    ankle_frontal: str

    def check(self, where: str) -> None:
        """Every role is a joint name."""
        for role in JOINT_ROLES:
            _named(getattr(self, role), key_path(where, role))


@dataclass(frozen=True)
class Legs:
    """[legs]."""

    left: Leg
    right: Leg

    def check(self, where: str) -> None:
        """No joint plays two roles."""
        used = [getattr(getattr(self, side), role) for side in SIDES for role in JOINT_ROLES]
        twice = [j for j in used if used.count(j) > 1]
        require(not twice, f"{where}: joint {twice[0] if twice else ''!r} is given two roles")


@dataclass(frozen=True)
class Sole:
    """[sole]: its size, its centre in the left foot link (y mirrored on the right), μ."""

    length_m: _SoleSize
    width_m: _SoleSize
    offset_m: tuple[_SoleOffset, _SoleOffset, _SoleOffset]
    friction: Annotated[float, Range(0.0, FRICTION_MAX, open_low=True)]


@dataclass(frozen=True)
class LimitOverride:
    """[limits.ROLE]: the URDF limits a description replaces, any subset."""

    lower_rad: _Angle | None = None
    upper_rad: _Angle | None = None
    effort_nm: Annotated[float, Range(0.0, EFFORT_MAX_NM, open_low=True, unit="N·m")] | None = None
    velocity_rad_s: (
        Annotated[float, Range(0.0, VELOCITY_MAX_RAD_S, open_low=True, unit="rad/s")] | None
    ) = None


@dataclass(frozen=True)
class RobotFile:
    """A robot description file, typed."""

    robot: RobotTable
    legs: Legs
    sole: Sole
    locked: dict[str, _Angle] = field(default_factory=dict)
    limits: dict[str, LimitOverride] = field(default_factory=dict)
    gait: dict[str, dict] = field(default_factory=dict)

    def check(self, where: str) -> None:
        """Limits are given per joint role."""
        unknown = sorted(set(self.limits) - set(JOINT_ROLES))
        require(not unknown, f"unknown key {key_path(where, 'limits.' + ''.join(unknown[:1]))!r}")


def resolve_path(text: str, base: Path) -> Path:
    """A path in a description: ``example-robot-data:REL`` or a path relative to `base`."""
    if text.startswith(ERD_PREFIX):
        return paths.example_robot_data_dir() / text[len(ERD_PREFIX) :]
    p = Path(text)
    return p if p.is_absolute() else base / p


def _not_a_file(path: Path) -> str:
    """Why `path` is not a file to read: missing, or there but a folder, FIFO or device."""
    if path.exists():
        return f"{str(path)!r} is not a regular file"
    return f"no such file {str(path)!r}"


def load_robot_description(path: str | Path) -> RobotDescription:
    """Read and validate a robot description; errors name the file and the offending key."""
    path = Path(path)
    typed, data = load_with_bytes(RobotFile, path, "robot description", RobotDescriptionError)
    base = path.parent
    urdf_path = resolve_path(typed.robot.urdf, base)
    if not urdf_path.is_file():
        raise _fail(path, "robot.urdf", _not_a_file(urdf_path))
    source = read_regular(urdf_path, MAX_URDF_BYTES, "the URDF", RobotDescriptionError)
    gains_file = None
    if typed.robot.gains is not None:
        gains_file = resolve_path(typed.robot.gains, base)
        if not gains_file.is_file():
            raise _fail(path, "robot.gains", _not_a_file(gains_file))
    plant_file = None
    if typed.robot.plant is not None:
        plant_file = resolve_path(typed.robot.plant, base)
        if not plant_file.is_file():
            raise _fail(path, "robot.plant", _not_a_file(plant_file))
    if typed.robot.additions and typed.robot.gains is None:
        raise _fail(
            path,
            "robot.additions",
            "an addition takes its value from the robot's gains file: name one (robot.gains)",
        )
    gait_options, requirements = typed.gait, b""
    if typed.robot.requirements is not None:
        gait_options, requirements = _with_requirements(
            path, resolve_path(typed.robot.requirements, base), typed.gait
        )
    sole = typed.sole
    return RobotDescription(
        path=path,
        name=typed.robot.name,
        urdf_path=urdf_path,
        root_link=typed.robot.root_link,
        legs={side: dataclasses.asdict(getattr(typed.legs, side)) for side in SIDES},
        sole_offset=sole.offset_m,
        sole_length=sole.length_m,
        sole_width=sole.width_m,
        friction=sole.friction,
        locked_positions=dict(typed.locked),
        limits={
            role: {k: v for k, v in dataclasses.asdict(t).items() if v is not None}
            for role, t in typed.limits.items()
        },
        gains_file=gains_file,
        plant_file=plant_file,
        gait_options=gait_options,
        additions=tuple(typed.robot.additions),
        urdf_source=source,
        sha256=_description_sha256(data, requirements, source),
    )


def _description_sha256(description: bytes, requirements: bytes, source: bytes) -> str:
    """The hash a library records: the description's bytes, its requirements file's (when it
    names one) and its source URDF's."""
    parts = hashlib.sha256(description).digest()
    if requirements:
        parts += hashlib.sha256(requirements).digest()
    return hashlib.sha256(parts + source).hexdigest()


def _with_requirements(path: Path, file: Path, gait: dict) -> tuple[dict, bytes]:
    """The description's gait options with its requirements file's tables laid in, and that
    file's bytes. A key both set is an error: each fact has one home."""
    from exotools.typed_config import read_toml_bytes

    if not file.is_file():
        raise _fail(path, "robot.requirements", _not_a_file(file))
    try:
        table, data = read_toml_bytes(file, "requirements file", RobotDescriptionError)
    except RobotDescriptionError as e:
        raise _fail(path, "robot.requirements", str(e)) from None
    merged = {section: dict(keys) for section, keys in gait.items()}
    for section, keys in table.items():
        if not isinstance(keys, dict):
            raise _fail(path, "robot.requirements", f"{section!r} must be a table")
        both = sorted(set(keys) & set(merged.get(section, {})))
        if both:
            raise _fail(
                path,
                f"gait.{section}.{both[0]}",
                f"also set by the requirements file {str(file)!r}: give it in one of them",
            )
        merged.setdefault(section, {}).update(keys)
    return merged, data


def _fail(path: Path, key: str, message: str) -> RobotDescriptionError:
    return RobotDescriptionError(f"robot description {str(path)!r}: {key}: {message}")
