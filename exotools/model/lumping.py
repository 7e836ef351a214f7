"""Lumped link inertias: the exoskeleton link plus the patient segment strapped to it."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from exotools.errors import ModelError
from exotools.model.params import LINK_ROLES, ModelSpec


@dataclass(frozen=True)
class LinkInertia:
    """Mass (kg), COM (m, link frame) and rotational inertia about the COM (kg·m², link frame)."""

    mass: float
    com: np.ndarray
    inertia: np.ndarray

    @classmethod
    def from_pin(cls, inertia: pin.Inertia) -> LinkInertia:
        """Copy out of a Pinocchio spatial inertia."""
        return cls(float(inertia.mass), np.array(inertia.lever), np.array(inertia.inertia))


def _box(mass: float, size, center) -> pin.Inertia:
    sx, sy, sz = size
    diag = mass / 12.0 * np.array([sy**2 + sz**2, sx**2 + sz**2, sx**2 + sy**2])
    return pin.Inertia(mass, np.asarray(center, dtype=float), np.diag(diag))


def _segment(mass: float, com, transverse: float, axial: float, axis: int) -> pin.Inertia:
    diag = np.full(3, mass * transverse**2)
    diag[axis] = mass * axial**2
    return pin.Inertia(mass, np.asarray(com, dtype=float), np.diag(diag))


def link_lengths(spec: ModelSpec) -> dict[str, float]:
    """Thigh and shin lengths after adjustment to the patient."""
    g = spec.device.geometry
    return {
        "thigh": g.thigh_length_m * spec.length_scale,
        "shin": g.shin_length_m * spec.length_scale,
    }


def frame_inertias(spec: ModelSpec) -> dict[str, pin.Inertia]:
    """Inertia of each empty-frame link (left-leg frames; the right leg mirrors y)."""
    dev = spec.device
    lengths = link_lengths(spec)
    out = {}
    for role in LINK_ROLES:
        link = dev.links[role]
        if role in lengths:
            size = (*link.box[:2], lengths[role])
            center = (0.0, 0.0, -0.5 * lengths[role])
        else:
            size, center = link.box, link.center
        out[role] = _box(dev.link_mass(role), size, center)
    return out


def patient_inertias(spec: ModelSpec) -> dict[str, pin.Inertia]:
    """Inertia of the patient segments, keyed by the link each one is lumped into."""
    g = spec.device.geometry
    lengths = link_lengths(spec)
    mass, height = spec.patient.mass_kg, spec.patient.height_m
    out = {}
    for name, seg in spec.segments.items():
        m = seg.mass_fraction * mass
        if seg.link == "pelvis":
            length = seg.length_fraction * height
            com, axis = (0.0, 0.0, seg.com_fraction * length), 2
        elif seg.link in lengths:  # along the device link, which the limb is strapped to
            length = lengths[seg.link]
            com, axis = (0.0, 0.0, -seg.com_fraction * length), 2
        elif seg.link == "foot":  # along the sole, from heel to toe, halfway down to it
            length = seg.length_fraction * height
            heel = g.sole_forward_offset_m - 0.5 * g.sole_length_m
            com = (heel + seg.com_fraction * g.sole_length_m, 0.0, -0.5 * g.ankle_height_m)
            axis = 0
        else:
            raise ValueError(f"segment {name!r}: cannot lump into link {seg.link!r}")
        inertia = _segment(
            m, com, seg.gyration_fraction * length, seg.axial_gyration_fraction * length, axis
        )
        out[seg.link] = out[seg.link] + inertia if seg.link in out else inertia
    return out


def lumped_inertias(spec: ModelSpec) -> dict[str, LinkInertia]:
    """Frame + patient per link, with the pelvis variant applied (left-leg frames)."""
    frame, patient = frame_inertias(spec), patient_inertias(spec)
    out = {}
    for role in LINK_ROLES:
        total = frame[role] + patient[role] if role in patient else frame[role]
        out[role] = LinkInertia.from_pin(total)
    pelvis = out["pelvis"]
    variant = spec.variant
    mass = pelvis.mass + variant.pelvis_mass_delta_kg  # positive: ModelSpec.validate checks it
    # A heavier or lighter pelvis of the same shape: its inertia scales with its mass.
    out["pelvis"] = LinkInertia(
        mass,
        pelvis.com + np.array([variant.pelvis_com_offset_m, 0.0, 0.0]),
        pelvis.inertia * (mass / pelvis.mass),
    )
    return out


def check_physical(inertias: dict[str, LinkInertia]) -> None:
    """Raise ModelError unless every link is a physical rigid body: a finite positive mass, a
    finite COM, and a finite symmetric rotational inertia whose principal moments are positive
    and obey the triangle inequality (no moment exceeds the sum of the other two).

    The parameter files and the options are bounded one by one; this is the last check on what
    they add up to, before any URDF is written.
    """
    for role, link in inertias.items():
        i = link.inertia
        if not (math.isfinite(link.mass) and link.mass > 0.0):
            reason = f"mass {link.mass:g} kg is not a positive number"
        elif not (np.all(np.isfinite(link.com)) and np.all(np.isfinite(i))):
            reason = "its COM or rotational inertia is not finite"
        elif not np.allclose(i, i.T, rtol=1e-9, atol=0.0):
            reason = "its rotational inertia is not symmetric"
        else:
            moments = np.linalg.eigvalsh(i)  # ascending
            tolerance = 1e-9 * moments[-1]  # rounding of the lumped sums
            if moments[0] <= 0.0:
                reason = f"its principal moments {_fmt(moments)} kg·m² are not all positive"
            elif moments[2] > moments[0] + moments[1] + tolerance:
                reason = (
                    f"its principal moments {_fmt(moments)} kg·m² break the triangle inequality"
                )
            else:
                continue
        raise ModelError(
            f"link {role!r} is not a physical rigid body: {reason} "
            "(check the device and patient parameter files)"
        )


def _fmt(values: np.ndarray) -> str:
    return ", ".join(f"{v:.4g}" for v in values)


def mirror(inertia: LinkInertia) -> LinkInertia:
    """The same link on the right leg: reflect y."""
    reflect = np.diag([1.0, -1.0, 1.0])
    return LinkInertia(inertia.mass, reflect @ inertia.com, reflect @ inertia.inertia @ reflect)
