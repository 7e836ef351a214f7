"""What both sides of `exotools crosscheck` run: the Jiminy worker's request (plain JSON) and the
Drake side's scenarios, from one library, the terms and the device."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from exotools.constants import GRAVITY
from exotools.crosscheck.jiminy_worker import REQUEST_FORMAT, REQUEST_VERSION
from exotools.crosscheck.terms import CrossCheckTerms
from exotools.model.urdf import sole_contact_points
from exotools.typed_config import as_table

#: the device's plant with one friction coefficient at every point, on both sides
SAME_FRICTION = {"contact": {"friction_spread": 0.0}}


def paper_ground_terms(terms: CrossCheckTerms, friction: float) -> dict:
    """The overrides of the paper's ground ("paper-ground") that give it the Jiminy side's
    terms: the library's friction coefficient, the terms' v_ε and ε."""
    return {
        "contact": {
            "jiminy": {
                "friction": friction,
                "transition_velocity_m_s": terms.contact.transition_velocity_m_s,
                "transition_eps_m": terms.contact.transition_eps_m,
            }
        }
    }


def without_visuals(urdf: str) -> str:
    """The URDF with its visual elements removed: the Jiminy side draws nothing, and the
    mannequin's meshes live in the main environment's packages."""
    root = ET.fromstring(urdf)
    for link in root.iter("link"):
        for visual in link.findall("visual"):
            link.remove(visual)
    return ET.tostring(root, encoding="unicode")


def walk_scenario(
    library_path: str | Path,
    velocity: float,
    terms: CrossCheckTerms,
    duration_s: float,
    own_servo: bool = False,
    paper_ground: float | None = None,
):
    """The Drake side's replay of one gait: from its orbit, the clock alone switching domains,
    no regulator, ground truth, on the device with one friction coefficient, or with
    `paper_ground` (a friction coefficient) on the paper's ground with the terms' v_ε and ε
    (its plant step the terms', `drake_side.walk`'s to apply); the terms' PD, commanded every
    control period as Jiminy's, computed explicitly on the virtual constraints' own rates,
    no feedforward, or with `own_servo` the device's own servo (controllers/gains.toml:
    implicit, in the plant)."""
    from exotools.simulation.scenario import Scenario

    clock = {"scheduling": {"early_touchdown_after_tau": 1.0}}
    pd = {
        "servo": "explicit",
        "kp": terms.servo.kp,
        "kd": terms.servo.kd,
        "rates": "curve",
        "feedforward": False,
    }
    return Scenario(
        library=str(library_path),
        velocity=velocity,
        start="orbit",
        regulator="none",
        estimator="ground-truth",
        duration_s=duration_s,
        time_step_s=terms.stepper.log_period_s,
        plant="device" if paper_ground is None else "paper-ground",
        plant_overrides=SAME_FRICTION
        if paper_ground is None
        else paper_ground_terms(terms, paper_ground),
        gains=clock if own_servo else {"pd": pd, **clock},
    )


def build_request(library, velocities: list[float], terms: CrossCheckTerms, plant) -> dict:
    """The Jiminy worker's request: the library's model and gaits, the device's ground and drive
    losses, the terms."""
    from exotools.gait.library_model import library_model
    from exotools.simulation.closed_loop import initial_state

    urdf = library.model["urdf"]
    names = list(library.joint_names)
    gaits = []
    for v in velocities:
        gait = library.gait(v)
        q0, v0 = initial_state(library, v, "orbit")
        gaits.append(
            {
                "velocity": float(v),
                "q0": np.asarray(q0).tolist(),
                "v0": np.asarray(v0).tolist(),
                "domains": [
                    {"duration": float(d.duration), "bezier": np.asarray(d.bezier).tolist()}
                    for d in gait.domains
                ],
            }
        )
    n = len(names)
    return {
        "format": REQUEST_FORMAT,
        "version": REQUEST_VERSION,
        "gravity": GRAVITY,
        "contact": {
            "models": list(terms.contact.models),
            "stiffness_n_m": plant.contact.stiffness_n_m,
            "damping_n_s_m": plant.contact.damping_n_s_m,
            "friction": float(library.contact.friction),
            "transition_velocity_m_s": terms.contact.transition_velocity_m_s,
            "transition_eps_m": terms.contact.transition_eps_m,
        },
        "control_period_s": terms.stepper.log_period_s,
        "log_period_s": terms.stepper.log_period_s,
        "max_step_s": terms.stepper.jiminy_max_step_s,
        "block": as_table(terms.block),
        "landing": {
            "mass_kg": library_model(library).mass_kg,
            "half_length_m": float(library.contact.sole_half_length),
            "half_width_m": float(library.contact.sole_half_width),
            "speed_m_s": float(library.options["swing"]["max_impact_speed_m_s"]),
            "tilts_deg": list(terms.landing.tilts_deg),
            "duration_s": terms.landing.duration_s,
        },
        "walk": {
            "urdf": without_visuals(urdf),
            "joint_names": names,
            "sole_frames": dict(library.contact.frames),
            "contact_points": sole_contact_points(urdf),
            "drive": {
                "viscous_damping": plant.joints.viscous_damping.for_joints(names).tolist(),
                "coulomb_friction": plant.joints.coulomb_friction.for_joints(names).tolist(),
                "coulomb_velocity_rad_s": plant.joints.coulomb_velocity_rad_s,
            },
            "kp": [terms.servo.kp] * n,
            "kd": [terms.servo.kd] * n,
            "cycles": terms.walk.cycles,
            "gaits": gaits,
        },
    }
