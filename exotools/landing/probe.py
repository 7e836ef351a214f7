"""The device's landing, measured: walks that log at 1 ms, and a drop of the weight on one sole.

`exotools gait landing` runs these on a library and writes what a gait's double support and
margins must allow for (docs/simulation.md, "Landing and weight transfer"):

- per speed, how early the swing sole first touches, how long the landing takes to settle and
  to carry half the weight, the share of double support with a sole unloaded, the share of
  single support on an edge, and each drive's torque beyond its plan;
- the ground alone: one sole-sized block with the robot's whole mass landing on the device's
  contact points, from touch to carrying the weight within 5 %.

Neither looks at a speed error.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from exotools.constants import GRAVITY, SIDES
from exotools.gait.library_model import library_model
from exotools.gait.retiming import Retimer
from exotools.landing.contact_block import block_run
from exotools.landing.measures import (
    clearance_over_stance,
    edge_share,
    landings,
    settle_time,
    sole_tilts,
    sole_up_vectors,
    stance_edges,
    unloaded_share,
)
from exotools.simulation.plant_config import PlantConfig

#: the probe's logging period: a bounce lasts tens of milliseconds
LOG_PERIOD_S = 1e-3
#: the load trace starts this long before the first measured landing's touch
TRACE_BEFORE_S = 0.3
#: the smallest load (N) a centre-of-pressure shift is taken over
TOUCH_FLOOR = 50.0
#: what fells a run is measured up to this long before its fall (the fall itself rocks every
#: sole onto an edge)
BEFORE_FALL_S = 1.0


def planned_torques(gait, phase: np.ndarray) -> np.ndarray:
    """The gait's knot torques (file joint order) at each sample's domain and τ, linear between
    knots."""
    out = np.full((len(phase), len(gait.domains[0].knots["u"][0])), np.nan)
    for i, dom in enumerate(gait.domains):
        t = np.asarray(dom.knots["t"], dtype=float)
        u = np.asarray(dom.knots["u"], dtype=float)
        tau = (t - t[0]) / (t[-1] - t[0])
        rows = phase[:, 0] == i
        for j in range(u.shape[1]):
            out[rows, j] = np.interp(phase[rows, 1], tau, u[:, j])
    return out


def probe_walk(scenario, warmup_steps: int = 2) -> dict:
    """One walk of `scenario` (a Scenario), logged at 1 ms, measured from its `warmup_steps`-th
    landing on (from its second, in a run that falls before that)."""
    from exotools.conventions import StateConverter
    from exotools.model.loaders import load_pinocchio, make_plant
    from exotools.simulation.closed_loop import run_simulation
    from exotools.simulation.scenario import resolve

    resolved = resolve(scenario)
    result = run_simulation(resolved, log_period_s=LOG_PERIOD_S)
    logs = result.logs
    times, phase = logs["phase"]
    force = logs["true_normal_force"][1]  # the ground's force, not the sensors' noisy reading
    weight = library_model(resolved.library).weight_n
    every = landings(times, phase, force, weight)
    # a run that falls sooner is measured from its second landing
    warmup_steps = warmup_steps if len(every) > warmup_steps else min(1, len(every) - 1)
    steps = every[max(warmup_steps, 0) :]
    if not steps:
        raise ValueError(f"{scenario.velocity:g} m/s: no landing to measure")
    start = int(np.searchsorted(times, steps[0].first_touch_time))
    # the simulated model's kinematics, on a stand-alone plant of the same URDF (the same state
    # layout as the run's): no second diagram
    plant = make_plant(resolved.urdf)
    frames = resolved.library.contact.frames
    bodies = {s: plant.GetFrameByName(frames[s]).body() for s in SIDES}
    up = sole_up_vectors(plant, bodies, logs["plant_state"][1][start:])
    tilt = sole_tilts(up)
    order = StateConverter(plant, load_pinocchio(resolved.urdf)).actuation_order
    gait = Retimer(resolved.library).gait_at(scenario.velocity)
    plan = planned_torques(gait, phase[start:])[:, order]
    actuators = [plant.get_joint_actuator(i) for i in plant.GetJointActuatorIndices()]
    limit = np.array([a.effort_limit() for a in actuators])
    excess = np.abs(logs["torque"][1][start:] - plan) / limit
    knots = np.concatenate([np.asarray(d.knots["u"], dtype=float) for d in gait.domains])
    peak = np.max(np.abs(knots[:, order]), axis=0) / limit

    # the stance ankle's torque beyond its plan moves the centre of pressure by that over the
    # sole's load: how far inside the sole's edges the plan must keep it
    names = [a.joint().name() for a in actuators]
    ss = phase[start:, 3] != 0
    shift = {}
    for axis, role in (("sagittal_m", "ankle_sagittal"), ("frontal_m", "ankle_frontal")):
        values = []
        for j, side in enumerate(SIDES):
            stands = ss & (phase[start:, 3] == (-1 if side == "left" else 1))
            k = names.index(f"{side}_{role}")
            load = np.maximum(force[start:][stands, j], TOUCH_FLOOR)
            values.append(np.abs(logs["torque"][1][start:][stands, k] - plan[stands, k]) / load)
        values = np.concatenate(values)
        shift[axis] = float(np.percentile(values, 95)) if len(values) else float("nan")

    # what fells a run, up to BEFORE_FALL_S before its fall: which edge the stance sole rides,
    # how often a drive is at its limit, how far the pelvis rolls
    fell = result.summary.get("fell_at_s")
    upto = times[start:] <= (fell - BEFORE_FALL_S if fell is not None else np.inf)
    edges = stance_edges(phase[start:][upto], up[upto])
    saturated = np.any(np.abs(logs["torque"][1][start:][upto]) >= 0.999 * limit, axis=1)
    pelvis_times, pelvis = logs["pelvis"]
    late = (pelvis_times >= steps[0].first_touch_time) & (
        pelvis_times <= (fell - BEFORE_FALL_S if fell is not None else np.inf)
    )
    roll = np.rad2deg(np.abs(pelvis[late, 3])) if np.any(late) else np.array([np.nan])

    touch = _first_touch_clearance(resolved, logs, steps)

    def stat(values: list[float], q: float) -> float:
        finite = [v for v in values if np.isfinite(v)]
        return float(np.percentile(finite, q)) if finite else float("nan")

    # one stride of both soles' loads from the first measured landing, every 2 ms
    window = (times >= steps[0].first_touch_time - TRACE_BEFORE_S) & (
        times <= steps[0].first_touch_time - TRACE_BEFORE_S + gait.period
    )
    trace = {
        "t": (times[window][::2] - steps[0].first_touch_time).round(4).tolist(),
        "left": (force[window, 0][::2] / weight).round(4).tolist(),
        "right": (force[window, 1][::2] / weight).round(4).tolist(),
        "domain": phase[window, 0][::2].astype(int).tolist(),
    }
    return {
        "velocity": float(scenario.velocity),
        "seed": int(scenario.seed),
        "fell_at_s": result.summary.get("fell_at_s"),
        "landings": len(steps),
        "measured_after_landings": int(warmup_steps),
        "planned_double_support_s": float(gait.domains[1].duration),
        "double_support_s": stat([s.double_support_s for s in steps], 50),
        "first_touch_tau": stat([s.first_touch_tau for s in steps], 50),
        "first_touch_lead_s": stat(
            [(1.0 - s.first_touch_tau) * gait.domains[0].duration for s in steps], 50
        ),
        "first_touch_clearance_mm": {k: stat(v, 50) for k, v in touch.items()},
        "settle_s_median": stat([s.settle_s for s in steps], 50),
        "settle_s_p95": stat([s.settle_s for s in steps], 95),
        "half_weight_s_median": stat([s.half_weight_s for s in steps], 50),
        "never_half_loaded": int(sum(not np.isfinite(s.half_weight_s) for s in steps)),
        "double_support_unloaded_share": unloaded_share(phase[start:], force[start:], weight),
        "single_support_edge_share": edge_share(phase[start:], tilt),
        "cop_shift_p95": shift,
        "stance_edges_before_fall": edges,
        "saturated_share_before_fall": float(np.mean(saturated)) if saturated.size else np.nan,
        "pelvis_roll_peak_deg_before_fall": float(np.max(roll)),
        "torque_excess_p95": {
            a.joint().name(): float(np.nanpercentile(excess[:, k], 95))
            for k, a in enumerate(actuators)
        },
        "planned_peak_share": {a.joint().name(): float(peak[k]) for k, a in enumerate(actuators)},
        "trace": trace,
    }


def _first_touch_clearance(resolved, logs: dict, steps: list) -> dict[str, list[float]]:
    """At each first touch, the swing sole's lowest contact point over the stance sole's
    contact plane (mm): under the controller's joint targets ("target": the plan with its
    offsets), under the joints as they are ("joints"), and over the ground ("world": what the
    stance sole's sinking and tilt add). target − joints is the servo's lag; joints − world is
    the stance sole's pose."""
    from exotools.conventions import StateConverter
    from exotools.model.loaders import load_pinocchio, make_plant
    from exotools.model.urdf import sole_contact_points

    model = load_pinocchio(resolved.urdf)
    data = model.createData()
    converter = StateConverter(make_plant(resolved.urdf), model)
    order = converter.actuation_order
    points = sole_contact_points(resolved.urdf)
    feet = {
        s: (model.getFrameId(points[s][0]["link"]), np.array([p["xyz"] for p in points[s]]))
        for s in SIDES
    }
    state_times, states = logs["plant_state"]
    desired_times, desired = logs["desired_state"]
    _, phase = logs["phase"]
    n = len(order)
    out: dict[str, list[float]] = {"target": [], "joints": [], "world": []}
    for step in steps:
        i = min(int(np.searchsorted(state_times, step.first_touch_time)), len(states) - 1)
        j = min(int(np.searchsorted(desired_times, step.first_touch_time)), len(desired) - 1)
        landing = 0 if phase[max(i - 1, 0), 3] > 0 else 1
        stance, swing = feet[SIDES[1 - landing]], feet[SIDES[landing]]
        q, _ = converter.x_from_drake(states[i])
        target = q.copy()
        joints = np.empty(n)
        joints[order] = desired[j, :n]
        target[7 : 7 + n] = joints
        out["target"].append(1e3 * clearance_over_stance(model, data, target, stance, swing))
        out["joints"].append(1e3 * clearance_over_stance(model, data, q, stance, swing))
        pin.framesForwardKinematics(model, data, q)
        pose = data.oMf[swing[0]]
        out["world"].append(
            1e3 * float((swing[1] @ pose.rotation.T + pose.translation)[:, 2].min())
        )
    return out


def ground_landing(
    config: PlantConfig,
    mass: float,
    half_length: float,
    half_width: float,
    friction: float,
    speed: float,
    time_step: float = 1e-3,
    duration: float = 1.0,
) -> dict:
    """A block of `mass` on four sole-corner spheres lands flat at `speed` (m/s, downward) on
    the device's ground: from touch to the normal force staying within 5 % of the weight."""
    corners = [(sx * half_length, sy * half_width, 0.0) for sx in (1, -1) for sy in (1, -1)]
    run = block_run(
        config,
        mass=mass,
        size=(2 * half_length, 2 * half_width, 0.05),
        corners=corners,
        friction=friction,
        speed=speed,
        duration=duration,
        time_step=time_step,
        clearance=0.5 * speed * time_step,
    )
    settle, peak = settle_time(run["t"], run["load"], mass * GRAVITY)
    return {"settle_s": settle, "peak_over_weight": peak, "mass_kg": mass, "speed_m_s": speed}


def plot_loads(records: list[tuple[str, dict]], velocity: float, path) -> None:
    """Each sole's normal load (share of the weight) through one stride at `velocity`, one
    panel per (label, landing record), seed 0: where the double supports are, shaded."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(
        len(records), 1, figsize=(10, 2.6 * len(records)), sharex=True, constrained_layout=True
    )
    axes = np.atleast_1d(axes)
    for ax, (label, record) in zip(axes, records, strict=True):
        walk = next(
            (w for w in record["walks"] if w["velocity"] == velocity and "trace" in w), None
        )
        if walk is None:
            ax.set_title(f"{label}: no walk at {velocity:g} m/s")
            continue
        tr = walk["trace"]
        t, domain = np.asarray(tr["t"]), np.asarray(tr["domain"])
        ds = (domain == 1) | (domain == 3)
        ax.fill_between(t, 0, 1.6, where=ds, color="0.9", step="mid", label="double support")
        ax.plot(t, tr["left"], color="tab:blue", lw=1, label="left sole")
        ax.plot(t, tr["right"], color="tab:red", lw=1, label="right sole")
        ax.axhline(0.5, color="0.5", lw=0.6, ls=":")
        ax.set(ylim=(-0.05, 1.6), ylabel="load / weight")
        ds_s = walk["planned_double_support_s"]
        ax.set_title(
            f"{label}: {velocity:g} m/s, double support {ds_s:.2f} s, "
            + (f"fell at {walk['fell_at_s']:.1f} s" if walk["fell_at_s"] else "walks"),
            fontsize=10,
        )
        ax.legend(fontsize=8, loc="upper right", ncol=3)
    axes[-1].set_xlabel("time from the first measured landing's touch [s]")
    fig.savefig(path, dpi=110)
    plt.close(fig)
