"""The paper's perturbed models as variants of the default patient's exoskeleton: how a robust
library names them, and each one's Pinocchio model, built as `exotools simulate` builds it.

A variant changes inertias only (the pelvis's mass or centre of mass, the patient's mass), so a
motion of the nominal model is a motion of the variant too; `single_support_forces` gives the
unique joint torques and stance wrench that a single support on a flat sole asks of it.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from exotools.errors import ExotoolsError
from exotools.typed_config import require

#: the scenario keys a variant may set, as `exotools simulate` and the studies name them
VARIANT_KEYS = ("patient_mass_kg", "pelvis_mass_delta_kg", "pelvis_com_offset_m")
#: how far two models' joint placements may differ and still share one motion (m, rad)
SAME_KINEMATICS_TOLERANCE = 1e-12


@dataclass(frozen=True)
class VariantSpec:
    """One member of the ensemble, as an options file names it."""

    name: str
    keys: dict[str, float]  # VARIANT_KEYS -> value
    zmp_margin_m: float | None = None  # None: the options' own [contact] zmp_margin_m


def variant_specs(table: object) -> list[VariantSpec]:
    """The `[robust]` table of a library's options, checked: a non-empty list `variants` of
    {name, one or more VARIANT_KEYS, optional zmp_margin_m}, names distinct."""
    where = "gait option [robust]"
    require(isinstance(table, dict), f"{where} must be a table")
    unknown = sorted(set(table) - {"variants"})
    require(not unknown, f"{where}: unknown key {unknown[0] if unknown else ''!r}")
    variants = table.get("variants")
    require(
        isinstance(variants, list) and variants and all(isinstance(v, dict) for v in variants),
        f"{where}.variants must be a non-empty list of tables",
    )
    specs = []
    for i, entry in enumerate(variants):
        at = f"{where}.variants[{i}]"
        name = entry.get("name")
        require(isinstance(name, str) and name.strip(), f"{at}.name must be a non-empty string")
        extra = sorted(set(entry) - {"name", "zmp_margin_m", *VARIANT_KEYS})
        require(not extra, f"{at}: unknown key {extra[0] if extra else ''!r}")
        keys = {k: entry[k] for k in VARIANT_KEYS if k in entry}
        require(keys, f"{at} sets none of {', '.join(VARIANT_KEYS)}")
        for key, value in [*keys.items(), ("zmp_margin_m", entry.get("zmp_margin_m", 0.0))]:
            require(
                isinstance(value, int | float)
                and not isinstance(value, bool)
                and np.isfinite(value),
                f"{at}.{key} must be a finite number, not {value!r}",
            )
        margin = entry.get("zmp_margin_m")
        require(margin is None or 0.0 <= margin <= 0.1, f"{at}.zmp_margin_m must be in [0, 0.1]")
        specs.append(VariantSpec(name, {k: float(v) for k, v in keys.items()}, margin))
    names = [s.name for s in specs]
    require(len(set(names)) == len(names), f"{where}.variants: each name once")
    return specs


def variant_model(spec: VariantSpec) -> pin.Model:
    """The variant's lumped exoskeleton, from the builder `exotools model build` and the
    simulation use (the default patient with the variant's keys). Built once per process:
    every gait of a build and its check ask for the same five (callers keep their own data)."""
    try:
        return _built_model(tuple(sorted(spec.keys.items())))
    except ExotoolsError as e:
        raise ExotoolsError(f"robust variant {spec.name!r}: {e}") from None


@functools.lru_cache(maxsize=32)
def _built_model(keys: tuple[tuple[str, float], ...]) -> pin.Model:
    from exotools.model.loaders import load_pinocchio
    from exotools.model.params import nominal_spec
    from exotools.model.urdf import build_urdf

    return load_pinocchio(build_urdf(nominal_spec().with_options(**dict(keys))))


def check_same_kinematics(nominal: pin.Model, model: pin.Model, name: str) -> None:
    """Refuse a variant whose joints or frames differ from the nominal model's: one motion
    must put both models' soles at the same places."""
    same = (
        nominal.njoints == model.njoints
        and list(nominal.names) == list(model.names)
        and all(
            np.allclose(a.homogeneous, b.homogeneous, atol=SAME_KINEMATICS_TOLERANCE)
            for a, b in zip(nominal.jointPlacements, model.jointPlacements, strict=True)
        )
        and nominal.nframes == model.nframes
        and all(
            fa.name == fb.name
            and np.allclose(
                fa.placement.homogeneous, fb.placement.homogeneous, atol=SAME_KINEMATICS_TOLERANCE
            )
            for fa, fb in zip(nominal.frames, model.frames, strict=True)
        )
    )
    if not same:
        raise ExotoolsError(
            f"robust variant {name!r} moves a joint or a frame of the model: its gaits cannot "
            "share one motion with the nominal model's (only inertial changes can)"
        )


def single_support_forces(
    model: pin.Model, data: pin.Data, frame: int, q: np.ndarray, v: np.ndarray, a: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The joint torques and the stance wrench (the sole frame's LOCAL) that give `model` the
    acceleration `a` at (q, v) in single support on `frame`: 18 equations in 18 unknowns,
    rnea(q, v, a) = S u + Jᵀ w."""
    tau = pin.rnea(model, data, q, v, a)
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    J = pin.getFrameJacobian(model, data, frame, pin.LOCAL)
    nu = model.nv - 6
    S = np.vstack([np.zeros((6, nu)), np.eye(nu)])
    x = np.linalg.solve(np.hstack([S, J.T]), tau)
    return x[:nu], x[nu:]
