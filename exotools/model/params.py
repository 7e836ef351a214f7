"""Model parameters: the device frame, the patient, the anthropometric table and the variant.

Everything the URDF builder needs is read from TOML into frozen dataclasses and validated here,
so that a bad value is reported once, by name, before anything is built.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field, replace
from pathlib import Path

from exotools import paths
from exotools.errors import ModelError

SIDES = ("left", "right")
JOINT_ROLES = (
    "hip_frontal",
    "hip_transverse",
    "hip_sagittal",
    "knee",
    "ankle_sagittal",
    "ankle_frontal",
)
LINK_ROLES = ("pelvis", "hip_frontal", "hip_transverse", "thigh", "shin", "ankle", "foot")


def joint_names() -> list[str]:
    """The 12 actuated joints in the standard joint order (docs/model.md, "Structure"): left leg then right leg, hip to ankle."""
    return [f"{side}_{role}" for side in SIDES for role in JOINT_ROLES]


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
        """A copy with the given fields replaced, validated."""
        patient = Patient(
            self.patient.mass_kg if patient_mass_kg is None else float(patient_mass_kg),
            self.patient.height_m if patient_height_m is None else float(patient_height_m),
        )
        variant = Variant(
            self.variant.pelvis_mass_delta_kg
            if pelvis_mass_delta_kg is None
            else float(pelvis_mass_delta_kg),
            self.variant.pelvis_com_offset_m
            if pelvis_com_offset_m is None
            else float(pelvis_com_offset_m),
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

    def validate(self) -> None:
        """Raise ModelError naming the first value that is not acceptable."""
        m, h = self.patient.mass_kg, self.patient.height_m
        if not math.isfinite(m) or m <= 0.0:
            raise ModelError(f"patient mass must be a positive number of kg, got {m:g}")
        lo, hi = self.height_range_m
        if not math.isfinite(h) or not lo <= h <= hi:
            raise ModelError(f"patient height must be within {lo:g}-{hi:g} m, got {h:g}")
        limit = self.device.max_patient_mass_kg
        if m > limit and not self.allow_overweight:
            raise ModelError(
                f"patient mass {m:g} kg exceeds the device limit of {limit:g} kg "
                "(pass --allow-overweight to build it anyway)"
            )
        for name in ("pelvis_mass_delta_kg", "pelvis_com_offset_m"):
            if not math.isfinite(getattr(self.variant, name)):
                raise ModelError(f"{name} must be a finite number")
        if abs(self.variant.pelvis_com_offset_m) > 0.5:
            raise ModelError(
                f"pelvis COM offset {self.variant.pelvis_com_offset_m:g} m is beyond ±0.5 m"
            )


def _load_toml(path: Path) -> dict:
    try:
        with open(path, "rb") as f:
            return tomllib.load(f)
    except OSError as e:
        raise ModelError(f"cannot read parameter file {str(path)!r}: {e.strerror}") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as e:
        raise ModelError(f"parameter file {str(path)!r} is not valid TOML: {e}") from None


def _get(table: dict, key: str, where: str):
    try:
        return table[key]
    except (KeyError, TypeError):
        raise ModelError(f"{where}: missing key {key!r}") from None


def _positive(value, where: str) -> float:
    value = float(value)
    if not math.isfinite(value) or value <= 0.0:
        raise ModelError(f"{where} must be positive, got {value:g}")
    return value


def load_device(path: str | Path = paths.DEVICE_FILE) -> DeviceParams:
    """Read the device frame parameters (models/atalante.toml)."""
    path = Path(path)
    raw = _load_toml(path)
    where = path.name
    dev = _get(raw, "device", where)
    geo = _get(raw, "geometry", where)
    geometry = Geometry(
        **{
            k.removesuffix("_m"): _positive(_get(geo, k, f"{where} [geometry]"), f"geometry.{k}")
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
        sole_forward_offset=float(_get(geo, "sole_forward_offset_m", f"{where} [geometry]")),
    )
    links_raw = _get(raw, "links", where)
    links = {}
    for role in LINK_ROLES:
        entry = _get(links_raw, role, f"{where} [links]")
        box = tuple(float(x) for x in _get(entry, "box", f"{where} [links.{role}]"))
        center = entry.get("center")
        links[role] = LinkSpec(
            role,
            _positive(_get(entry, "mass", f"{where} [links.{role}]"), f"links.{role}.mass"),
            box,
            None if center is None else tuple(float(x) for x in center),
        )
    joints_raw = _get(raw, "joints", where)
    joints = {}
    for role in JOINT_ROLES:
        entry = _get(joints_raw, role, f"{where} [joints]")
        w = f"{where} [joints.{role}]"
        axis = _get(entry, "axis", w)
        if axis not in ("x", "y", "z"):
            raise ModelError(f"{w}: axis must be 'x', 'y' or 'z', got {axis!r}")
        lower = math.radians(float(_get(entry, "lower_deg", w)))
        upper = math.radians(float(_get(entry, "upper_deg", w)))
        if not lower < upper:
            raise ModelError(f"{w}: lower_deg must be below upper_deg")
        joints[role] = JointSpec(
            role,
            axis,
            lower,
            upper,
            _positive(_get(entry, "effort_nm", w), f"joints.{role}.effort_nm"),
            _positive(_get(entry, "velocity_rad_s", w), f"joints.{role}.velocity_rad_s"),
        )
    return DeviceParams(
        name=str(_get(dev, "name", f"{where} [device]")),
        mass_kg=_positive(_get(dev, "mass_kg", f"{where} [device]"), "device.mass_kg"),
        max_patient_mass_kg=_positive(
            _get(dev, "max_patient_mass_kg", f"{where} [device]"), "device.max_patient_mass_kg"
        ),
        reference_patient_height_m=_positive(
            _get(dev, "reference_patient_height_m", f"{where} [device]"),
            "device.reference_patient_height_m",
        ),
        adjust_lengths_with_height=bool(dev.get("adjust_lengths_with_height", True)),
        geometry=geometry,
        friction=_positive(_get(_get(raw, "contact", where), "friction", where), "friction"),
        links=links,
        joints=joints,
    )


def load_patient(
    path: str | Path = paths.PATIENT_FILE,
) -> tuple[Patient, dict[str, SegmentSpec], tuple[float, float]]:
    """Read the patient, the segment table and the supported height range (models/patient.toml)."""
    path = Path(path)
    raw = _load_toml(path)
    where = path.name
    p = _get(raw, "patient", where)
    patient = Patient(float(_get(p, "mass_kg", where)), float(_get(p, "height_m", where)))
    lo, hi = (float(x) for x in _get(_get(raw, "limits", where), "height_range_m", where))
    segments = {}
    for name, entry in _get(raw, "segments", where).items():
        w = f"{where} [segments.{name}]"
        segments[name] = SegmentSpec(
            name=name,
            link=str(_get(entry, "link", w)),
            **{
                k: float(_get(entry, k, w))
                for k in (
                    "mass_fraction",
                    "com_fraction",
                    "gyration_fraction",
                    "axial_gyration_fraction",
                    "length_fraction",
                )
            },
        )
        if segments[name].link not in LINK_ROLES:
            raise ModelError(f"{w}: link must be one of {', '.join(LINK_ROLES)}")
    total = sum(s.mass_fraction for s in segments.values() if s.link == "pelvis") + 2 * sum(
        s.mass_fraction for s in segments.values() if s.link != "pelvis"
    )
    if abs(total - 1.0) > 1e-6:
        raise ModelError(f"{where}: segment mass fractions sum to {total:g}, not 1")
    return patient, segments, (lo, hi)


def nominal_spec(
    device_file: str | Path = paths.DEVICE_FILE, patient_file: str | Path = paths.PATIENT_FILE
) -> ModelSpec:
    """The paper's nominal model: a 60 kg, 1.75 m patient in the 75 kg device."""
    patient, segments, height_range = load_patient(patient_file)
    spec = ModelSpec(load_device(device_file), patient, segments, height_range)
    spec.validate()
    return spec
