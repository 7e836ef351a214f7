"""Model parameters: the device frame, the patient, the anthropometric table and the variant.

Everything the URDF builder needs is read from TOML into frozen dataclasses and validated here,
so that a bad value is reported once, by name, before anything is built.
"""

from __future__ import annotations

import math
import numbers
import typing
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Annotated, Literal

from exotools import paths
from exotools.constants import JOINT_ROLES, SIDES
from exotools.errors import ModelError
from exotools.typed_config import Range, load, require

LinkRole = Literal["pelvis", "hip_frontal", "hip_transverse", "thigh", "shin", "ankle", "foot"]
LINK_ROLES: tuple[str, ...] = typing.get_args(LinkRole)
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


#: a positive length within 2 m, a signed one within ±2 m: the sizes of a person-sized frame
PositiveLength = Annotated[float, Range(0.0, _LENGTH_MAX_M, open_low=True, unit="m")]
SignedLength = Annotated[float, Range(-_LENGTH_MAX_M, _LENGTH_MAX_M, unit="m")]
#: a share of a whole, in (0, 1]
Fraction = Annotated[float, Range(0.0, 1.0, open_low=True)]
#: a link's mass proportion (only the ratios matter), an angle in degrees, an effort, a speed
_Proportion = Annotated[float, Range(0.0, _MASS_PROPORTION_MAX, open_low=True)]
_Degrees = Annotated[float, Range(-_JOINT_LIMIT_MAX_DEG, _JOINT_LIMIT_MAX_DEG, unit="deg")]
_Effort = Annotated[float, Range(0.0, _EFFORT_MAX_NM, open_low=True, unit="N·m")]
_Speed = Annotated[float, Range(0.0, _VELOCITY_MAX_RAD_S, open_low=True, unit="rad/s")]


@dataclass(frozen=True)
class JointSpec:
    """One joint role of a leg ([joints.ROLE]): its axis (left leg), limits in degrees, effort
    in N·m and speed in rad/s."""

    axis: Literal["x", "y", "z"]
    lower_deg: _Degrees
    upper_deg: _Degrees
    effort_nm: _Effort
    velocity_rad_s: _Speed

    def check(self, where: str) -> None:
        """The range is not empty."""
        require(self.lower_deg < self.upper_deg, f"{where}.lower_deg must be below upper_deg")

    @property
    def lower(self) -> float:
        """Lower limit, rad."""
        return math.radians(self.lower_deg)

    @property
    def upper(self) -> float:
        """Upper limit, rad."""
        return math.radians(self.upper_deg)


@dataclass(frozen=True)
class LinkSpec:
    """Empty-frame mass of a link (a proportion, before scaling) and the box it is spread over:
    three sizes and a centre, or, for the thigh and shin, whose length is the link's, the two
    cross-section sizes and no centre."""

    mass: _Proportion
    box: tuple[PositiveLength, ...]
    center: tuple[SignedLength, SignedLength, SignedLength] | None = None


@dataclass(frozen=True)
class Geometry:
    """Lengths of the frame ([geometry]), in metres, before any adjustment to the patient's
    height."""

    hip_lateral_offset_m: PositiveLength
    thigh_length_m: PositiveLength
    shin_length_m: PositiveLength
    sole_length_m: PositiveLength
    sole_width_m: PositiveLength
    sole_forward_offset_m: SignedLength
    ankle_height_m: PositiveLength
    sole_thickness_m: PositiveLength


@dataclass(frozen=True)
class Frame:
    """The frame as a whole ([device])."""

    name: str
    mass_kg: Annotated[float, Range(_DEVICE_MASS_MIN_KG, _DEVICE_MASS_MAX_KG, unit="kg")]
    max_patient_mass_kg: Annotated[
        float, Range(0.0, PATIENT_MASS_BOUNDS_KG[1], open_low=True, unit="kg")
    ]
    reference_patient_height_m: Annotated[float, Range(*PATIENT_HEIGHT_BOUNDS_M, unit="m")]
    adjust_lengths_with_height: bool = True


@dataclass(frozen=True)
class SoleContact:
    """The soles' friction with the ground ([contact])."""

    friction: Annotated[float, Range(0.0, _FRICTION_MAX, open_low=True)]


@dataclass(frozen=True)
class DeviceParams:
    """The exoskeleton frame: models/atalante.toml, typed."""

    device: Frame
    geometry: Geometry
    contact: SoleContact
    links: dict[str, LinkSpec]
    joints: dict[str, JointSpec]

    def check(self, where: str) -> None:
        """Every link and joint role once; the length links' boxes have two sizes, the others
        three and a centre."""
        for table, roles in (("links", LINK_ROLES), ("joints", JOINT_ROLES)):
            given = getattr(self, table)
            unknown = sorted(set(given) - set(roles))
            require(not unknown, f"unknown key {table}.{unknown[0] if unknown else ''!r}")
            missing = [r for r in roles if r not in given]
            require(not missing, f"missing key {table}.{missing[0] if missing else ''}")
        for role, link in self.links.items():
            at = f"links.{role}"
            if role in _LENGTH_LINKS:
                require(len(link.box) == 2, f"{at}.box must be a list of 2 (the cross-section)")
                require(link.center is None, f"{at}.center: the link's length places it")
            else:
                require(len(link.box) == 3, f"{at}.box must be a list of 3")
                require(link.center is not None, f"missing key {at}.center")

    @property
    def name(self) -> str:
        """The frame's name, the URDF's robot name."""
        return self.device.name

    @property
    def friction(self) -> float:
        """The soles' friction coefficient."""
        return self.contact.friction

    @property
    def raw_mass(self) -> float:
        """Sum of the link mass proportions over the whole frame (pelvis once, legs twice)."""
        legs = sum(self.links[r].mass for r in LINK_ROLES if r != "pelvis")
        return self.links["pelvis"].mass + 2.0 * legs

    def link_mass(self, role: str) -> float:
        """Mass in kg of one frame link, scaled so the whole frame weighs `mass_kg`."""
        return self.links[role].mass * self.device.mass_kg / self.raw_mass


@dataclass(frozen=True)
class SegmentSpec:
    """One row of the anthropometric table ([segments.NAME], see models/patient.toml): Winter's
    fractions of body mass and segment length. A COM lies on its segment, no segment outweighs
    the body or outgrows it, and a radius of gyration is positive."""

    link: LinkRole
    mass_fraction: Fraction
    com_fraction: Annotated[float, Range(0.0, 1.0)]
    gyration_fraction: Fraction
    axial_gyration_fraction: Fraction
    length_fraction: Fraction


@dataclass(frozen=True)
class Patient:
    """The person in the device ([patient])."""

    mass_kg: Annotated[float, Range(*PATIENT_MASS_BOUNDS_KG, unit="kg")]
    height_m: Annotated[float, Range(*PATIENT_HEIGHT_BOUNDS_M, unit="m")]


@dataclass(frozen=True)
class HeightLimits:
    """The heights the segment table is valid for ([limits])."""

    height_range_m: tuple[
        Annotated[float, Range(*PATIENT_HEIGHT_BOUNDS_M, unit="m")],
        Annotated[float, Range(*PATIENT_HEIGHT_BOUNDS_M, unit="m")],
    ]

    def check(self, where: str) -> None:
        """[lowest, highest]."""
        lo, hi = self.height_range_m
        require(lo < hi, f"{where}.height_range_m must be [lowest, highest], not [{lo}, {hi}]")


@dataclass(frozen=True)
class PatientFile:
    """models/patient.toml, typed: the patient, the segment table and its height range."""

    limits: HeightLimits
    patient: Patient
    segments: dict[str, SegmentSpec]

    def check(self, where: str) -> None:
        """The patient's height within the file's range; the mass fractions sum to 1 (the
        pelvis's segments once, the legs' twice)."""
        lo, hi = self.limits.height_range_m
        h = self.patient.height_m
        require(lo <= h <= hi, f"patient.height_m must be in the file's limits.height_range_m "
                f"[{lo:g}, {hi:g}], not {h!r}")  # fmt: skip
        segs = self.segments.values()
        total = sum(s.mass_fraction for s in segs if s.link == "pelvis") + 2 * sum(
            s.mass_fraction for s in segs if s.link != "pelvis"
        )
        require(abs(total - 1.0) <= 1e-6, f"segment mass fractions sum to {total:g}, not 1")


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
        if not self.device.device.adjust_lengths_with_height:
            return 1.0
        return self.patient.height_m / self.device.device.reference_patient_height_m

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
        limit = self.device.device.max_patient_mass_kg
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


def load_device(path: str | Path = paths.DEVICE_FILE) -> DeviceParams:
    """Read the device frame parameters (models/atalante.toml); every number is checked
    against physical bounds, and an error names the file, the table and the key."""
    return load(DeviceParams, path, "device file", ModelError)


def load_patient(
    path: str | Path = paths.PATIENT_FILE,
) -> tuple[Patient, dict[str, SegmentSpec], tuple[float, float]]:
    """Read the patient, the segment table and the supported height range (models/patient.toml);
    every number is checked against physical bounds, and an error names the file and the key."""
    typed = load(PatientFile, path, "patient file", ModelError)
    return typed.patient, typed.segments, typed.limits.height_range_m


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
