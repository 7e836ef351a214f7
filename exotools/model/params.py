"""Model parameters: the device frame, the patient, the anthropometric table and the variant.

Everything the URDF builder needs is read from TOML into frozen dataclasses and validated here,
so that a bad value is reported once, by name, before anything is built.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, field, replace
from pathlib import Path

from exotools import paths
from exotools.constants import JOINT_ROLES, SIDES
from exotools.errors import ModelError
from exotools.typed_config import read_toml

LINK_ROLES = ("pelvis", "hip_frontal", "hip_transverse", "thigh", "shin", "ankle", "foot")
# The frame links whose box runs along the link: their z-size is the (adjusted) link length.
_LENGTH_LINKS = ("thigh", "shin")

# Physical bounds. They hold whatever the device allows (`--allow-overweight` lifts only the
# device's own limit): a value outside them is no person and no load on one, and the largest
# floats overflow the inertias (a 1e308 kg patient gave `ixx="inf" ixy="nan"` in the URDF).
#: Patient mass, kg: a body-mass index of 10 at 1.4 m is 20 kg; 300 kg is over three times
#: the device's 90 kg limit.
PATIENT_MASS_BOUNDS_KG = (20.0, 300.0)
#: Patient height, m: the shortest and tallest adults on record were 0.55 m and 2.72 m. A
#: patient file's own `height_range_m` must lie within these.
PATIENT_HEIGHT_BOUNDS_M = (0.5, 2.75)
#: Largest mass added to the pelvis, kg: no load heavier than the heaviest patient. Removing
#: mass is bounded by the pelvis itself, which must keep a positive mass.
PELVIS_MASS_DELTA_MAX_KG = 300.0
#: Largest shift of the pelvis COM, m: half a metre from the pelvis is outside body and frame.
PELVIS_COM_OFFSET_MAX_M = 0.5
# Device-file bounds, generous for any person-sized frame: lengths and offsets in metres,
# frame mass in kg, joint limits in degrees, efforts in N·m, speeds in rad/s; link masses are
# proportions, so only their ratios matter.
_LENGTH_MAX_M = 2.0
_DEVICE_MASS_MAX_KG = 1000.0
#: an exoskeleton's frame weighs kilograms (ATALANTE's 75): below 1 kg a mass is a typo, and a
#: 1e-300 kg frame gives links no inertia
_DEVICE_MASS_MIN_KG = 1.0
_MASS_PROPORTION_MAX = 1e6
_JOINT_LIMIT_MAX_DEG = 360.0
_EFFORT_MAX_NM = 1e5
_VELOCITY_MAX_RAD_S = 1e3
_FRICTION_MAX = 10.0


def joint_names() -> list[str]:
    """The 12 actuated joints in the standard joint order (docs/model.md, "Structure"): left leg then right leg, hip to ankle."""
    return [f"{side}_{role}" for side in SIDES for role in JOINT_ROLES]


class ModelValueError(ModelError):
    """A patient or variant value of a :class:`ModelSpec` that is not acceptable; `field` is
    its :meth:`ModelSpec.with_options` keyword, so that a caller can name its own option."""

    def __init__(self, field: str, message: str) -> None:
        super().__init__(message)
        self.field = field


@dataclass(frozen=True)
class JointSpec:
    """One joint role of a leg: axis (left leg), limits in rad, effort in N·m, speed in rad/s."""

    role: str
    axis: str
    lower: float
    upper: float
    effort: float
    velocity: float


@dataclass(frozen=True)
class LinkSpec:
    """Empty-frame mass of a link (proportion, before scaling) and the box it is spread over."""

    role: str
    mass: float
    box: tuple[float, ...]
    center: tuple[float, float, float] | None


@dataclass(frozen=True)
class Geometry:
    """Lengths of the frame, in metres, before any adjustment to the patient's height."""

    hip_lateral_offset: float
    thigh_length: float
    shin_length: float
    sole_length: float
    sole_width: float
    sole_forward_offset: float
    ankle_height: float
    sole_thickness: float


@dataclass(frozen=True)
class DeviceParams:
    """The exoskeleton frame."""

    name: str
    mass_kg: float
    max_patient_mass_kg: float
    reference_patient_height_m: float
    adjust_lengths_with_height: bool
    geometry: Geometry
    friction: float
    links: dict[str, LinkSpec]
    joints: dict[str, JointSpec]

    @property
    def raw_mass(self) -> float:
        """Sum of the link mass proportions over the whole frame (pelvis once, legs twice)."""
        legs = sum(self.links[r].mass for r in LINK_ROLES if r != "pelvis")
        return self.links["pelvis"].mass + 2.0 * legs

    def link_mass(self, role: str) -> float:
        """Mass in kg of one frame link, scaled so the whole frame weighs `mass_kg`."""
        return self.links[role].mass * self.mass_kg / self.raw_mass


@dataclass(frozen=True)
class SegmentSpec:
    """One row of the anthropometric table (see models/patient.toml)."""

    name: str
    link: str
    mass_fraction: float
    com_fraction: float
    gyration_fraction: float
    axial_gyration_fraction: float
    length_fraction: float


@dataclass(frozen=True)
class Patient:
    """The person in the device."""

    mass_kg: float
    height_m: float


@dataclass(frozen=True)
class Variant:
    """A perturbation of the pelvis link (the paper's model-uncertainty cases)."""

    pelvis_mass_delta_kg: float = 0.0
    pelvis_com_offset_m: float = 0.0

    def as_dict(self) -> dict[str, float]:
        """The non-zero fields, as stored in a gait library's `model.variant`."""
        out = {}
        if self.pelvis_mass_delta_kg:
            out["pelvis_mass_delta_kg"] = self.pelvis_mass_delta_kg
        if self.pelvis_com_offset_m:
            out["pelvis_com_offset_m"] = self.pelvis_com_offset_m
        return out


@dataclass(frozen=True)
class ModelSpec:
    """Everything that determines one lumped human + exoskeleton model."""

    device: DeviceParams
    patient: Patient
    segments: dict[str, SegmentSpec]
    height_range_m: tuple[float, float]
    variant: Variant = field(default_factory=Variant)
    allow_overweight: bool = False

    @property
    def length_scale(self) -> float:
        """Factor applied to thigh and shin lengths to fit the patient."""
        if not self.device.adjust_lengths_with_height:
            return 1.0
        return self.patient.height_m / self.device.reference_patient_height_m

    def with_options(
        self,
        patient_mass_kg: float | None = None,
        patient_height_m: float | None = None,
        pelvis_mass_delta_kg: float | None = None,
        pelvis_com_offset_m: float | None = None,
        allow_overweight: bool | None = None,
    ) -> ModelSpec:
        """A copy with the given fields replaced (None keeps the current value), validated."""
        patient = Patient(
            _option(patient_mass_kg, "patient_mass_kg", self.patient.mass_kg),
            _option(patient_height_m, "patient_height_m", self.patient.height_m),
        )
        variant = Variant(
            _option(
                pelvis_mass_delta_kg, "pelvis_mass_delta_kg", self.variant.pelvis_mass_delta_kg
            ),
            _option(pelvis_com_offset_m, "pelvis_com_offset_m", self.variant.pelvis_com_offset_m),
        )
        spec = replace(
            self,
            patient=patient,
            variant=variant,
            allow_overweight=self.allow_overweight
            if allow_overweight is None
            else allow_overweight,
        )
        spec.validate()
        return spec

    @property
    def pelvis_mass_kg(self) -> float:
        """Lumped pelvis mass in kg before the variant: its frame link and the patient segments
        strapped to it."""
        fraction = sum(s.mass_fraction for s in self.segments.values() if s.link == "pelvis")
        return self.device.link_mass("pelvis") + fraction * self.patient.mass_kg

    def validate(self) -> None:
        """Raise ModelValueError naming the first patient or variant value that is not
        acceptable: outside its physical bounds, the file's height range or the device limit.
        The device and segment values were checked when their files were read."""
        m, h = self.patient.mass_kg, self.patient.height_m
        lo, hi = PATIENT_MASS_BOUNDS_KG
        if not (math.isfinite(m) and lo <= m <= hi):
            raise ModelValueError(
                "patient_mass_kg",
                f"patient mass must be a positive number of kg within the physical bounds "
                f"{lo:g}-{hi:g} kg, got {m:g}",
            )
        lo = max(self.height_range_m[0], PATIENT_HEIGHT_BOUNDS_M[0])
        hi = min(self.height_range_m[1], PATIENT_HEIGHT_BOUNDS_M[1])
        if not (math.isfinite(h) and lo <= h <= hi):
            raise ModelValueError(
                "patient_height_m", f"patient height must be within {lo:g}-{hi:g} m, got {h:g}"
            )
        limit = self.device.max_patient_mass_kg
        if m > limit and not self.allow_overweight:
            raise ModelValueError(
                "patient_mass_kg",
                f"patient mass {m:g} kg exceeds the device limit of {limit:g} kg "
                "(pass --allow-overweight to build it anyway)",
            )
        delta, pelvis = self.variant.pelvis_mass_delta_kg, self.pelvis_mass_kg
        if not (math.isfinite(delta) and delta <= PELVIS_MASS_DELTA_MAX_KG):
            raise ModelValueError(
                "pelvis_mass_delta_kg",
                f"pelvis mass delta must be a number of kg, at most "
                f"{PELVIS_MASS_DELTA_MAX_KG:g} kg, got {delta:g}",
            )
        if pelvis + delta <= 0.0:
            raise ModelValueError(
                "pelvis_mass_delta_kg",
                f"pelvis mass delta {delta:g} kg leaves the pelvis ({pelvis:.1f} kg) with no mass",
            )
        offset = self.variant.pelvis_com_offset_m
        if not (math.isfinite(offset) and abs(offset) <= PELVIS_COM_OFFSET_MAX_M):
            raise ModelValueError(
                "pelvis_com_offset_m",
                f"pelvis COM offset must be within ±{PELVIS_COM_OFFSET_MAX_M:g} m, got {offset:g}",
            )


def _option(value: float | None, field: str, current: float) -> float:
    """A :meth:`ModelSpec.with_options` value as a float, `current` when it is None."""
    if value is None:
        return current
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ModelValueError(field, f"{field} must be a number, got {value!r}")
    return float(value)


_DEVICE_KEYS = (
    "name", "mass_kg", "max_patient_mass_kg", "reference_patient_height_m",
    "adjust_lengths_with_height",
)  # fmt: skip
_GEOMETRY_KEYS = (
    "hip_lateral_offset_m", "thigh_length_m", "shin_length_m", "sole_length_m", "sole_width_m",
    "ankle_height_m", "sole_thickness_m", "sole_forward_offset_m",
)  # fmt: skip
_JOINT_KEYS = ("axis", "lower_deg", "upper_deg", "effort_nm", "velocity_rad_s")
_SEGMENT_KEYS = (
    "link", "mass_fraction", "com_fraction", "gyration_fraction", "axial_gyration_fraction",
    "length_fraction",
)  # fmt: skip


def _load_toml(path: Path) -> dict:
    return read_toml(path, "parameter file", ModelError)


def _get(table: dict, key: str, where: str):
    try:
        return table[key]
    except (KeyError, TypeError):
        raise ModelError(f"{where}: missing key {key!r}") from None


def _table(table: dict, key: str, where: str, keys=None) -> dict:
    """table[key], which must be a TOML table; with `keys`, holding no key but those."""
    value = _get(table, key, where)
    if not isinstance(value, dict):
        raise ModelError(f"{where}: {key} must be a table")
    if keys is not None:
        _only(value, keys, f"{where} [{key}]" if "[" not in where else f"{where[:-1]}.{key}]")
    return value


def _only(table: dict, keys, where: str) -> None:
    """Refuse a key the file's layout does not have (a typo such as `mas_kg` would otherwise
    be dropped, and the default built)."""
    unknown = sorted(set(table) - set(keys))
    if unknown:
        raise ModelError(f"{where}: unknown key {unknown[0]!r} (the keys are {sorted(keys)})")


def _interval(lo: float, hi: float, open_lo: bool, unit: str) -> str:
    return f"{'(' if open_lo else '['}{lo:g}, {hi:g}]{' ' + unit if unit else ''}"


def _in_bounds(value, what: str, lo: float, hi: float, open_lo: bool, unit: str) -> float:
    """`value` as a float in [lo, hi] ((lo, hi] with `open_lo`), else a ModelError naming
    `what`. Booleans and strings are not numbers; NaN and infinities are outside any bounds."""
    number = isinstance(value, int | float) and not isinstance(value, bool)
    if number and math.isfinite(value):
        above_lo = lo < value if open_lo else lo <= value
        if above_lo and value <= hi:
            return float(value)
    bounds = _interval(lo, hi, open_lo, unit)
    raise ModelError(f"{what} must be a number in {bounds}, got {value!r}")


def _number(
    table: dict, key: str, where: str, lo: float, hi: float, open_lo: bool = False, unit: str = ""
) -> float:
    """table[key] as a float within the bounds (see :func:`_in_bounds`)."""
    return _in_bounds(_get(table, key, where), f"{where}: {key}", lo, hi, open_lo, unit)


def _numbers(
    table: dict,
    key: str,
    where: str,
    count: int,
    lo: float,
    hi: float,
    open_lo: bool = False,
    unit: str = "",
) -> tuple[float, ...]:
    """table[key] as `count` floats, each within the bounds."""
    values = _get(table, key, where)
    if not isinstance(values, list) or len(values) != count:
        raise ModelError(f"{where}: {key} must be a list of {count} numbers, got {values!r}")
    return tuple(
        _in_bounds(v, f"{where}: {key}[{i}]", lo, hi, open_lo, unit) for i, v in enumerate(values)
    )


def load_device(path: str | Path = paths.DEVICE_FILE) -> DeviceParams:
    """Read the device frame parameters (models/atalante.toml); every number is checked
    against physical bounds, and an error names the file, the table and the key."""
    path = Path(path)
    raw = _load_toml(path)
    where = str(path)
    _only(raw, ("device", "geometry", "links", "joints", "contact"), where)
    dev = _table(raw, "device", where, _DEVICE_KEYS)
    w = f"{where} [geometry]"
    geo = _table(raw, "geometry", where, _GEOMETRY_KEYS)
    geometry = Geometry(
        **{
            k.removesuffix("_m"): _number(geo, k, w, 0.0, _LENGTH_MAX_M, open_lo=True, unit="m")
            for k in (
                "hip_lateral_offset_m",
                "thigh_length_m",
                "shin_length_m",
                "sole_length_m",
                "sole_width_m",
                "ankle_height_m",
                "sole_thickness_m",
            )
        },
        sole_forward_offset=_number(
            geo, "sole_forward_offset_m", w, -_LENGTH_MAX_M, _LENGTH_MAX_M, unit="m"
        ),
    )
    links_raw = _table(raw, "links", where, LINK_ROLES)
    links = {}
    for role in LINK_ROLES:
        entry = _table(links_raw, role, f"{where} [links]", ("mass", "box", "center"))
        w = f"{where} [links.{role}]"
        length_link = role in _LENGTH_LINKS  # its box's z-size is the link length
        links[role] = LinkSpec(
            role,
            _number(entry, "mass", w, 0.0, _MASS_PROPORTION_MAX, open_lo=True),
            _numbers(entry, "box", w, 2 if length_link else 3, 0.0, _LENGTH_MAX_M, True, "m"),
            None
            if length_link
            else _numbers(entry, "center", w, 3, -_LENGTH_MAX_M, _LENGTH_MAX_M, unit="m"),
        )
    joints_raw = _table(raw, "joints", where, JOINT_ROLES)
    joints = {}
    for role in JOINT_ROLES:
        entry = _table(joints_raw, role, f"{where} [joints]", _JOINT_KEYS)
        w = f"{where} [joints.{role}]"
        axis = _get(entry, "axis", w)
        if axis not in ("x", "y", "z"):
            raise ModelError(f"{w}: axis must be 'x', 'y' or 'z', got {axis!r}")
        limit = _JOINT_LIMIT_MAX_DEG
        lower = _number(entry, "lower_deg", w, -limit, limit, unit="deg")
        upper = _number(entry, "upper_deg", w, -limit, limit, unit="deg")
        if not lower < upper:
            raise ModelError(f"{w}: lower_deg must be below upper_deg")
        joints[role] = JointSpec(
            role,
            axis,
            math.radians(lower),
            math.radians(upper),
            _number(entry, "effort_nm", w, 0.0, _EFFORT_MAX_NM, open_lo=True, unit="N·m"),
            _number(entry, "velocity_rad_s", w, 0.0, _VELOCITY_MAX_RAD_S, True, "rad/s"),
        )
    w = f"{where} [device]"
    adjust = dev.get("adjust_lengths_with_height", True)
    if not isinstance(adjust, bool):
        raise ModelError(f"{w}: adjust_lengths_with_height must be true or false")
    return DeviceParams(
        name=str(_get(dev, "name", w)),
        mass_kg=_number(dev, "mass_kg", w, _DEVICE_MASS_MIN_KG, _DEVICE_MASS_MAX_KG, unit="kg"),
        max_patient_mass_kg=_number(
            dev, "max_patient_mass_kg", w, 0.0, PATIENT_MASS_BOUNDS_KG[1], True, "kg"
        ),
        reference_patient_height_m=_number(
            dev, "reference_patient_height_m", w, *PATIENT_HEIGHT_BOUNDS_M, unit="m"
        ),
        adjust_lengths_with_height=adjust,
        geometry=geometry,
        friction=_number(
            _table(raw, "contact", where, ("friction",)),
            "friction",
            f"{where} [contact]",
            0.0,
            _FRICTION_MAX,
            True,
        ),
        links=links,
        joints=joints,
    )


def load_patient(
    path: str | Path = paths.PATIENT_FILE,
) -> tuple[Patient, dict[str, SegmentSpec], tuple[float, float]]:
    """Read the patient, the segment table and the supported height range (models/patient.toml);
    every number is checked against physical bounds, and an error names the file and the key."""
    path = Path(path)
    raw = _load_toml(path)
    where = str(path)
    _only(raw, ("limits", "patient", "segments"), where)
    w = f"{where} [limits]"
    lo, hi = _numbers(
        _table(raw, "limits", where, ("height_range_m",)),
        "height_range_m",
        w,
        2,
        *PATIENT_HEIGHT_BOUNDS_M,
    )
    if not lo < hi:
        raise ModelError(f"{w}: height_range_m must be [lowest, highest], got [{lo:g}, {hi:g}]")
    w = f"{where} [patient]"
    p = _table(raw, "patient", where, ("mass_kg", "height_m"))
    patient = Patient(
        _number(p, "mass_kg", w, *PATIENT_MASS_BOUNDS_KG, unit="kg"),
        _number(p, "height_m", w, lo, hi, unit="m (the file's height_range_m)"),
    )
    segments = {}
    for name, entry in _table(raw, "segments", where).items():
        w = f"{where} [segments.{name}]"
        if not isinstance(entry, dict):
            raise ModelError(f"{w}: must be a table")
        _only(entry, _SEGMENT_KEYS, w)
        link = _get(entry, "link", w)
        if link not in LINK_ROLES:
            raise ModelError(f"{w}: link must be one of {', '.join(LINK_ROLES)}")
        # Winter's fractions of body mass and segment length: a COM lies on its segment,
        # no segment outweighs the body or outgrows it, and a radius of gyration is positive.
        segments[name] = SegmentSpec(
            name=name,
            link=link,
            mass_fraction=_number(entry, "mass_fraction", w, 0.0, 1.0, open_lo=True),
            com_fraction=_number(entry, "com_fraction", w, 0.0, 1.0),
            gyration_fraction=_number(entry, "gyration_fraction", w, 0.0, 1.0, open_lo=True),
            axial_gyration_fraction=_number(
                entry, "axial_gyration_fraction", w, 0.0, 1.0, open_lo=True
            ),
            length_fraction=_number(entry, "length_fraction", w, 0.0, 1.0, open_lo=True),
        )
    total = sum(s.mass_fraction for s in segments.values() if s.link == "pelvis") + 2 * sum(
        s.mass_fraction for s in segments.values() if s.link != "pelvis"
    )
    if abs(total - 1.0) > 1e-6:
        raise ModelError(f"{where}: segment mass fractions sum to {total:g}, not 1")
    return patient, segments, (lo, hi)


def nominal_spec(
    device_file: str | Path = paths.DEVICE_FILE,
    patient_file: str | Path = paths.PATIENT_FILE,
    allow_overweight: bool = False,
) -> ModelSpec:
    """The model of the parameter files, validated: by default the paper's nominal model, a
    60 kg, 1.75 m patient in the 75 kg device. `allow_overweight` admits a patient file above
    the device's limit."""
    patient, segments, height_range = load_patient(patient_file)
    spec = ModelSpec(
        load_device(device_file), patient, segments, height_range, allow_overweight=allow_overweight
    )
    spec.validate()
    return spec
