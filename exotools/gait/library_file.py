"""The gait library file (docs/gait_optimization.md, "The gait library file"): its format, the
limits of what it may hold, and its validator.

A file is JSON, version 1. Everything in it is checked on read, before any of it reaches
Pinocchio or Drake: a value past a limit is a corrupted or hand-edited file, not a gait.
"""

from __future__ import annotations

import itertools
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from exotools.constants import SIDES
from exotools.errors import ExotoolsError
from exotools.gait.gait_types import DOMAIN_NAMES, DOMAIN_STANCE, Domain, Gait

FORMAT = "exotools.gait_library"  # the file format's name, not a module path
VERSION = 1

# Limits of what a library may hold (docs/gait_optimization.md, "Limits"). A value past them is
# a corrupted or hand-edited file, not a gait: refused at load, before it reaches Drake.
#: the largest library file read (a 200-gait library of the default grid is about 10 MB)
MAX_FILE_BYTES = 64 << 20
#: the deepest nesting of the free-form records (model, contact, options, solver); a library
#: needs 3, a deeper one is refused before anything recurses into it
MAX_RECORD_DEPTH = 16
#: the fastest gait (m/s)
MAX_VELOCITY_M_S = 10.0
#: the longest domain (s); the period is at most four of them
MAX_DOMAIN_DURATION_S = 30.0
#: the longest step (m)
MAX_STEP_LENGTH_M = 5.0
#: the largest friction coefficient (rubber on concrete is about 1)
MAX_FRICTION = 5.0
#: the largest sole half length or half width (m)
MAX_SOLE_HALF_SIZE_M = 1.0
#: the largest Bezier coefficient (rad)
MAX_ABS_COEFFICIENT = 1e3
#: the largest knot value (m, rad, their rates, N·m, N)
MAX_ABS_KNOT = 1e6
#: how far from 1 the norm of a knot's base quaternion may be
QUATERNION_NORM_TOLERANCE = 1e-6
#: the numeric fields of a gait's `solver` record (each a number or null)
SOLVER_NUMBERS = (
    "time_s",
    "cost",
    "max_constraint_violation",
    "dual_infeasibility",
    "complementarity",
    "bezier_between_rad",
    "tracked_rate_gap_rad_s",
    "liftoff_rate_jump_rad_s",
)


class GaitLibraryError(ExotoolsError):
    """A gait library file that cannot be used: unreadable, wrong format or version, bad field."""


def read_json(path: str | Path) -> Any:
    """The parsed JSON of the library file at `path`; a file above MAX_FILE_BYTES is refused
    before it is read, and an unreadable or malformed one is a GaitLibraryError naming it."""
    from exotools.safe_read import read_regular

    path = Path(path)
    data = read_regular(path, MAX_FILE_BYTES, "gait library", GaitLibraryError)
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        raise GaitLibraryError(f"{path.name} is not a gait library (not UTF-8 text)") from None
    try:
        return json.loads(text)
    except json.JSONDecodeError as e:
        raise GaitLibraryError(
            f"{path.name} is not valid JSON (truncated or corrupted?): {e.msg} at line {e.lineno}"
        ) from None
    except RecursionError:
        raise GaitLibraryError(
            f"{path.name} is not a gait library (JSON nested too deeply to read)"
        ) from None


def read_fields(path: str | Path) -> tuple[dict, str | None]:
    """:func:`library_fields` of the library file at `path`; an error names the file."""
    raw = read_json(path)
    try:
        return library_fields(raw)
    except GaitLibraryError as e:
        raise GaitLibraryError(f"{Path(path).name}: {e}") from None


def library_fields(raw: Any) -> tuple[dict, str | None]:
    """The checked fields of a parsed library (GaitLibrary's constructor arguments), and the
    content hash it records (None in older files).

    Besides the format: every number must be finite and within the limits above, the joint
    names must be the embedded URDF's actuated joints (in Pinocchio's order), the sole frames
    must be frames of that URDF and every knot's base quaternion a unit quaternion.
    """
    if not isinstance(raw, dict) or raw.get("format") != FORMAT:
        raise GaitLibraryError(f"not a gait library (field 'format' must be {FORMAT!r})")
    if raw.get("version") != VERSION:
        raise GaitLibraryError(
            f"unsupported gait library version {raw.get('version')!r} "
            f"(this exotools reads {VERSION})"
        )
    model = _record(raw, "model")
    urdf = _field(model, "urdf", str, "model")
    joint_names = _field(raw, "joint_names", list)
    if not all(isinstance(n, str) for n in joint_names) or len(set(joint_names)) != len(
        joint_names
    ):
        raise GaitLibraryError("joint_names must be distinct strings")
    robot = _embedded_model(urdf)
    actuated = list(robot.names[2:])  # after the universe and the free-flyer root
    if joint_names != actuated:
        i = next(
            (i for i, (a, b) in enumerate(zip(joint_names, actuated, strict=False)) if a != b),
            min(len(joint_names), len(actuated)),
        )
        found = repr(joint_names[i]) if i < len(joint_names) else "missing"
        expected = repr(actuated[i]) if i < len(actuated) else "none"
        raise GaitLibraryError(
            f"joint_names must be the embedded URDF's {len(actuated)} actuated joints in "
            f"Pinocchio's order: joint_names[{i}] is {found}, the URDF's is {expected}"
        )
    nj = len(joint_names)
    if (robot.nq, robot.nv) != (nj + 7, nj + 6):
        raise GaitLibraryError(
            "the embedded URDF has joints of more than one coordinate (only revolute and "
            "prismatic joints are supported)"
        )
    contact = check_contact(_record(raw, "contact"))
    for side in SIDES:
        if not robot.existFrame(contact.frames[side]):
            raise GaitLibraryError(
                f"field 'contact.frames.{side}': the embedded URDF has no frame "
                f"{contact.frames[side]!r}"
            )
    options = _record(raw, "options", required=False)
    for name, record in (("model", model), ("options", options)):
        where = _non_finite_at(record, name)
        if where is not None:  # free-form records: their values are checked by their users
            raise GaitLibraryError(f"field {where!r} must be a finite number")
    gaits = [gait_from_json(g, i, nj) for i, g in enumerate(_field(raw, "gaits", list))]
    vs = [g.velocity for g in gaits]
    if any(b <= a for a, b in itertools.pairwise(vs)):
        raise GaitLibraryError("gaits must be sorted by velocity, each velocity once")
    fields = {
        "model": model,
        "joint_names": list(joint_names),
        "contact": contact,
        "options": options,
        "gaits": gaits,
        "created_by": str(raw.get("created_by", "")),
    }
    return fields, raw.get("content_sha256")


def _non_finite_at(value, where: str) -> str | None:
    """The path of the first NaN or infinity in nested dicts and lists, or None."""
    stack = [(value, where)]
    while stack:
        item, at = stack.pop()
        if isinstance(item, float) and not math.isfinite(item):
            return at
        if isinstance(item, dict):
            stack.extend((v, f"{at}.{k}") for k, v in item.items())
        elif isinstance(item, list):
            stack.extend((v, f"{at}[{i}]") for i, v in enumerate(item))
    return None


@dataclass(frozen=True)
class SoleContact:
    """A library's `contact` record: each side's sole frame, the friction coefficient of the
    gaits' wrench cone, and the flat sole's half length and half width (m)."""

    frames: dict[str, str]  # side -> frame of the embedded URDF
    friction: float
    sole_half_length: float
    sole_half_width: float

    def to_json(self) -> dict:
        """The record as the file holds it."""
        return {
            "frames": dict(self.frames),
            "friction": self.friction,
            "sole_half_length": self.sole_half_length,
            "sole_half_width": self.sole_half_width,
        }


def check_contact(contact: dict) -> SoleContact:
    """A library's `contact` record, checked: the sole frames and bounded positive sizes, and no
    other field. Also used before a build, so that a library is never built that would not
    load."""
    unknown = sorted(set(contact) - {"frames", "friction", "sole_half_length", "sole_half_width"})
    if unknown:
        raise GaitLibraryError(f"field 'contact.{unknown[0]}' is not a contact field")
    friction = _bounded(contact, "friction", 0.0, MAX_FRICTION, "contact")
    half_length, half_width = (
        _bounded(contact, key, 0.0, MAX_SOLE_HALF_SIZE_M, "contact")
        for key in ("sole_half_length", "sole_half_width")
    )
    frames = _field(contact, "frames", dict, "contact")
    names = {side: _field(frames, side, str, "contact.frames") for side in SIDES}
    if set(frames) != set(SIDES):
        raise GaitLibraryError(f"field 'contact.frames' must name exactly {', '.join(SIDES)}")
    return SoleContact(names, friction, half_length, half_width)


#: what a URDF's mesh may be
MESH_EXTENSIONS = (".stl", ".obj", ".dae", ".ply", ".glb", ".gltf")


def _embedded_model(urdf: str):
    """The Pinocchio model of the embedded URDF; an invalid one is a GaitLibraryError. Its
    meshes must be mesh files (a library is shared: one naming `/etc/hostname` as a mesh has
    its reader open a file of its own machine)."""
    import xml.etree.ElementTree as ET

    from exotools.model.loaders import load_pinocchio

    try:
        model = load_pinocchio(urdf)  # Pinocchio reads no mesh: the check below comes first
    except ExotoolsError as e:
        raise GaitLibraryError(f"field 'model.urdf': {e}") from None
    try:
        root = ET.fromstring(urdf)
    except ET.ParseError as e:
        raise GaitLibraryError(f"field 'model.urdf': URDF is not valid XML ({e})") from None
    for mesh in root.iter("mesh"):
        _check_mesh(mesh.get("filename", ""))
    return model


def _check_mesh(name: str) -> None:
    """A library's mesh is a mesh file of the installed example-robot-data, named by its
    package URI: a path of the writer's machine is a file of the reader's (Drake refuses it in
    an embedded URDF, after the checks would have passed)."""
    from exotools import paths
    from exotools.model.loaders import ROBOT_DATA_PACKAGE

    prefix = f"package://{ROBOT_DATA_PACKAGE}/"
    if not name.lower().endswith(MESH_EXTENSIONS):
        raise GaitLibraryError(
            f"field 'model.urdf': mesh {name!r} is not a mesh file ({', '.join(MESH_EXTENSIONS)})"
        )
    parts = name[len(prefix) :].split("/")
    if not name.startswith(prefix) or any(part in ("", ".", "..") for part in parts):
        raise GaitLibraryError(
            f"field 'model.urdf': mesh {name!r} is not {prefix}<path inside it>: a library "
            "names its meshes by package, never by a path of the machine that wrote it"
        )
    if not paths.example_robot_data_dir().joinpath(*parts).is_file():
        raise GaitLibraryError(
            f"field 'model.urdf': mesh {name!r} is not in the installed {ROBOT_DATA_PACKAGE} "
            f"({paths.example_robot_data_dir()})"
        )


def _bounded(table: dict, key: str, low: float, high: float, where: str = "") -> float:
    """A field that must be a finite number in (low, high]."""
    value = float(_field(table, key, (int, float), where))
    if not (math.isfinite(value) and low < value <= high):
        name = f"{where}.{key}" if where else key
        most = f" and at most {high:g}" if math.isfinite(high) else ""
        raise GaitLibraryError(
            f"field {name!r} must be a finite number > {low:g}{most}, got {value!r}"
        )
    return value


def _field(table: dict, key: str, kind, where: str = ""):
    name = f"{where}.{key}" if where else key
    if key not in table:
        raise GaitLibraryError(f"missing field {name!r}")
    value = table[key]
    if not isinstance(value, kind) or isinstance(value, bool):
        raise GaitLibraryError(f"field {name!r} has the wrong type")
    return value


def _record(table: dict, key: str, where: str = "", required: bool = True) -> dict:
    """A free-form JSON object field, nested at most MAX_RECORD_DEPTH deep (absent: {})."""
    if not required and key not in table:
        return {}
    name = f"{where}.{key}" if where else key
    if key not in table:
        raise GaitLibraryError(f"missing field {name!r}")
    value = table[key]
    if not isinstance(value, dict):
        raise GaitLibraryError(f"field {name!r} must be an object, not {type(value).__name__}")
    stack = [(value, 1)]
    while stack:  # iterative: a recursive walk is what a deep record would break
        item, depth = stack.pop()
        children = item.values() if isinstance(item, dict) else item
        for child in children:
            if isinstance(child, dict | list):
                if depth + 1 > MAX_RECORD_DEPTH:
                    raise GaitLibraryError(
                        f"field {name!r} is nested deeper than {MAX_RECORD_DEPTH} levels"
                    )
                stack.append((child, depth + 1))
    return value


def _array(
    value, shape_tail: tuple[int, ...], name: str, bound: float = MAX_ABS_KNOT
) -> np.ndarray:
    """A numeric array of shape (*, *shape_tail) whose entries are finite and |x| <= bound."""
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise GaitLibraryError(
            f"{name} is not a numeric array (or its rows differ in length)"
        ) from None
    if a.ndim != 1 + len(shape_tail) or a.shape[1:] != shape_tail:
        raise GaitLibraryError(
            f"{name} has shape {a.shape}, expected (*, {', '.join(map(str, shape_tail))})"
        )
    if not np.all(np.isfinite(a)):
        raise GaitLibraryError(f"{name} contains NaN or infinity")
    if a.size and np.max(np.abs(a)) > bound:
        raise GaitLibraryError(
            f"{name} holds {np.max(np.abs(a)):.3g}, more than {bound:g} in magnitude"
        )
    return a


def _bezier(raw: Any, nj: int, where: str) -> np.ndarray:
    """A domain's Bezier coefficients: nj rows of one length M+1 >= 2 (degree >= 1)."""
    name = f"{where}.bezier"
    if not isinstance(raw, list) or not all(isinstance(row, list) for row in raw):
        raise GaitLibraryError(f"field {name!r} must be a list of rows (one per joint)")
    if len(raw) != nj:
        raise GaitLibraryError(f"{name} has {len(raw)} rows, expected {nj} (one per joint)")
    widths = sorted({len(row) for row in raw})
    if len(widths) > 1:
        raise GaitLibraryError(
            f"{name}: rows of {widths[0]} to {widths[-1]} coefficients; all must have as many"
        )
    if widths and widths[0] < 2:
        raise GaitLibraryError(
            f"{name}: rows of {widths[0]} coefficients; a Bezier curve of degree >= 1 has "
            "at least 2"
        )
    return _array(raw, (widths[0],), name, bound=MAX_ABS_COEFFICIENT)


def _solver_record(raw: dict, where: str) -> dict:
    """A gait's `solver` record: an object whose known fields have their types."""
    record = _record(raw, "solver", where, required=False)
    w = f"{where}.solver"
    for key in ("name", "status"):
        if key in record:
            _field(record, key, str, w)
    if "iterations" in record:
        iterations = _field(record, "iterations", int, w)
        if iterations < 0:
            raise GaitLibraryError(f"field '{w}.iterations' must be >= 0, got {iterations}")
    for key in SOLVER_NUMBERS:
        if record.get(key) is not None:
            _field(record, key, (int, float), w)
    return record


def gait_from_json(raw: Any, index: int, nj: int) -> Gait:
    """Validate and convert one gait record (`index` names it in errors)."""
    where = f"gaits[{index}]"
    if not isinstance(raw, dict):
        raise GaitLibraryError(f"{where} is not an object")
    velocity = _bounded(raw, "velocity", 0.0, MAX_VELOCITY_M_S, where)
    period = _bounded(raw, "period", 0.0, 4 * MAX_DOMAIN_DURATION_S, where)
    step_length = _bounded(raw, "step_length", 0.0, MAX_STEP_LENGTH_M, where)
    solver = _solver_record(raw, where)
    domains_raw = _field(raw, "domains", list, where)
    if [d.get("name") if isinstance(d, dict) else None for d in domains_raw] != list(DOMAIN_NAMES):
        raise GaitLibraryError(f"{where}: domains must be {list(DOMAIN_NAMES)}")
    domains = []
    for j, (d, stance) in enumerate(zip(domains_raw, DOMAIN_STANCE, strict=True)):
        w = f"{where}.domains[{j}]"
        sides = _field(d, "stance", list, w)
        if not all(isinstance(s, str) for s in sides) or tuple(sorted(sides)) != stance:
            raise GaitLibraryError(f"{w}: stance must be {list(stance)}")
        k = _field(d, "knots", dict, w)
        knots = {
            "t": _array(_field(k, "t", list, w + ".knots"), (), w + ".knots.t"),
            "q": _array(_field(k, "q", list, w + ".knots"), (nj + 7,), w + ".knots.q"),
            "v": _array(_field(k, "v", list, w + ".knots"), (nj + 6,), w + ".knots.v"),
            "a": _array(_field(k, "a", list, w + ".knots"), (nj + 6,), w + ".knots.a"),
            "u": _array(_field(k, "u", list, w + ".knots"), (nj,), w + ".knots.u"),
        }
        wrench = _field(k, "wrench", dict, w + ".knots")
        knots["wrench"] = {
            s: _array(_field(wrench, s, list, w + ".knots.wrench"), (6,), f"{w}.knots.wrench.{s}")
            for s in stance
        }
        n = len(knots["t"])
        if (
            n < 2
            or any(len(knots[x]) != n for x in ("q", "v", "a", "u"))
            or any(len(x) != n for x in knots["wrench"].values())
        ):
            raise GaitLibraryError(f"{w}: knot arrays must share one length")
        bezier = _bezier(_field(d, "bezier", list, w), nj, w)
        duration = _bounded(d, "duration", 0.0, MAX_DOMAIN_DURATION_S, w)
        if not np.all(np.diff(knots["t"]) > 0):
            raise GaitLibraryError(f"{w}.knots.t must increase")
        norms = np.linalg.norm(knots["q"][:, 3:7], axis=1)
        bad = np.flatnonzero(np.abs(norms - 1.0) > QUATERNION_NORM_TOLERANCE)
        if len(bad):
            raise GaitLibraryError(
                f"{w}.knots.q[{bad[0]}]: the base quaternion (columns 3 to 6) has norm "
                f"{norms[bad[0]]:.6g}, not 1 (to {QUATERNION_NORM_TOLERANCE:g})"
            )
        domains.append(Domain(DOMAIN_NAMES[j], stance, duration, bezier, knots))
    stability = raw.get("stability", [])
    if not isinstance(stability, list):
        raise GaitLibraryError(f"field '{where}.stability' must be a list")
    from exotools.gait.stability_record import check_record

    for k, record in enumerate(stability):
        try:
            check_record(record)
        except ExotoolsError as e:
            raise GaitLibraryError(f"{where}.stability[{k}]: {e}") from None
    return Gait(
        velocity=velocity,
        period=period,
        step_length=step_length,
        solver=solver,
        domains=domains,
        stability=stability,
    )
