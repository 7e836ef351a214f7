"""The Drake side of `exotools crosscheck`: the sliding block and the sole landings on the
device's ground, and each gait's clock-PD replay through the project's own closed loop. Each run
gives the same arrays as the Jiminy side (`jiminy_worker`)."""

from __future__ import annotations

import numpy as np

from exotools.constants import SIDES
from exotools.landing.contact_block import block_run
from exotools.simulation.plant_config import PlantConfig


def slide(config: PlantConfig, block, friction: float, ratio: float, gravity: float) -> dict:
    """The block on its four bottom corners, pushed sideways at `ratio` of its weight."""
    a, b, c = block.size_m
    corners = [(sx * a / 2, sy * b / 2, -c / 2) for sx in (1, -1) for sy in (1, -1)]
    return block_run(
        config,
        mass=block.mass_kg,
        size=block.size_m,
        corners=corners,
        friction=friction,
        push=ratio * block.mass_kg * gravity,
        duration=block.duration_s,
    )


def land(
    config: PlantConfig, sole: dict, friction: float, tilt_deg: float, duration: float
) -> dict:
    """The sole-sized block of the robot's mass lands at the sole's contact points."""
    hl, hw = sole["half_length_m"], sole["half_width_m"]
    corners = [(sx * hl, sy * hw, -0.025) for sx in (1, -1) for sy in (1, -1)]
    return block_run(
        config,
        mass=sole["mass_kg"],
        size=(2 * hl, 2 * hw, 0.05),
        corners=corners,
        friction=friction,
        tilt_deg=tilt_deg,
        speed=sole["speed_m_s"],
        duration=duration,
    )


def walk(scenario, log_period: float, plant_steps_per_control: int = 1) -> dict:
    """One gait's replay: `scenario` (a Scenario, the clock PD of the terms, as long as the
    cycles asked for and a second more) run through the project's closed loop, its plant
    stepping `plant_steps_per_control` times per control period, logged every `log_period`."""
    import pinocchio as pin

    from exotools.conventions import StateConverter
    from exotools.gait.retiming import Retimer
    from exotools.model.loaders import load_pinocchio, make_plant
    from exotools.simulation.closed_loop import run_simulation
    from exotools.simulation.scenario import resolve

    resolved = resolve(scenario)
    period = Retimer(resolved.library).gait_at(scenario.velocity).period
    # the scenario's length (the cycles and a second more, as the Jiminy side) logged finely
    result = run_simulation(
        resolved, log_period_s=log_period, plant_steps_per_control=plant_steps_per_control
    )
    times, x = result.logs["plant_state"]
    model = load_pinocchio(resolved.urdf)
    converter = StateConverter(make_plant(resolved.urdf), model)
    data = model.createData()
    frames = [model.getFrameId(resolved.library.contact.frames[s]) for s in SIDES]
    base, base_velocity, sole_position, sole_velocity = [], [], [], []
    for row in x:
        q, v = converter.x_from_drake(row)
        pin.forwardKinematics(model, data, q, v)
        pin.updateFramePlacements(model, data)
        base.append(q[:7])
        base_velocity.append(v[:6])
        sole_position.append([data.oMf[f].translation.copy() for f in frames])
        sole_velocity.append(
            [
                pin.getFrameVelocity(
                    model, data, f, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
                ).linear.copy()
                for f in frames
            ]
        )
    # the ground's force on each sole, as Jiminy's side reports it (not the sensors' reading)
    force_times, force = result.logs["true_normal_force"]
    load = np.column_stack([np.interp(times, force_times, force[:, k]) for k in range(2)])
    return {
        "t": np.asarray(times),
        "base": np.asarray(base),
        "base_velocity": np.asarray(base_velocity),
        "load": load,
        "sole_position": np.asarray(sole_position),
        "sole_velocity": np.asarray(sole_velocity),
        "period": np.array(period),
        "fell_at_s": np.array(
            np.nan if result.summary["fell_at_s"] is None else result.summary["fell_at_s"]
        ),
    }
