"""The Jiminy side of `exotools crosscheck`, run in the Jiminy environment (`make jiminy`):

    python -m exotools.crosscheck.jiminy_worker REQUEST.json OUT_DIR

It reads the request `exotools.crosscheck.request` writes and, for each of its contact models,
runs the sliding block, the sole landings and the gaits' clock-PD replays, writing one `.npz` of
plain arrays per run (the same arrays `drake_side` writes) and `jiminy.json`, the index. It
imports only numpy, jiminy_py and the pure-numpy Bezier evaluator: jiminy_py bundles its own
Pinocchio, so the main environment's is never loaded beside it.
"""

from __future__ import annotations

import json
import math
import os
import sys
import tempfile
from pathlib import Path

import numpy as np

from exotools.atomic import atomic_write_bytes, atomic_write_text
from exotools.gait.bezier import BezierEvaluator

REQUEST_FORMAT = "exotools.crosscheck.request"
REQUEST_VERSION = 2


def _engine(robot, contact: dict, model: str, max_step: float):
    """A Jiminy engine holding `robot`, on the request's ground with contact law `model`."""
    import jiminy_py.core as jiminy

    engine = jiminy.Engine()
    engine.add_robot(robot)
    options = engine.get_options()
    options["contacts"].update(
        model=model,
        stiffness=contact["stiffness_n_m"],
        damping=contact["damping_n_s_m"],
        friction=contact["friction"],
        transitionVelocity=contact["transition_velocity_m_s"],
        transitionEps=contact["transition_eps_m"],
    )
    options["stepper"].update(dtMax=max_step)
    engine.set_options(options)
    return engine


def _block_robot(mass: float, size, corners, urdf_dir: str):
    """A free box of `mass` and `size` with one contact point at each of `corners` (box frame)."""
    import jiminy_py.core as jiminy
    from jiminy_py.core import pinocchio as pin

    a, b, c = size
    inertia = (
        mass * (b * b + c * c) / 12,
        mass * (a * a + c * c) / 12,
        mass * (a * a + b * b) / 12,
    )
    path = os.path.join(urdf_dir, "block.urdf")
    Path(path).write_text(
        '<robot name="block"><link name="block"><inertial><origin xyz="0 0 0"/>'
        f'<mass value="{mass!r}"/><inertia ixx="{inertia[0]!r}" iyy="{inertia[1]!r}" '
        f'izz="{inertia[2]!r}" ixy="0" ixz="0" iyz="0"/></inertial></link></robot>'
    )
    robot = jiminy.Robot()
    robot.initialize(path, has_freeflyer=True)
    names = []
    for i, xyz in enumerate(corners):
        robot.add_frame(f"corner_{i}", "block", pin.SE3(np.eye(3), np.asarray(xyz, float)))
        names.append(f"corner_{i}")
    robot.add_contact_points(names)
    return robot


def _normal_load(robot) -> float:
    """The sum of the contact points' normal forces (N)."""
    return float(sum(f.linear[2] for f in robot.contact_forces))


def slide(request: dict, model: str, ratio: float, tmp: str) -> dict:
    """The block on its four corners, pushed sideways at `ratio` of its weight from 0.5 s."""
    block = request["block"]
    a, b, c = block["size_m"]
    corners = [(sx * a / 2, sy * b / 2, -c / 2) for sx in (1, -1) for sy in (1, -1)]
    robot = _block_robot(block["mass_kg"], block["size_m"], corners, tmp)
    engine = _engine(robot, request["contact"], model, request["max_step_s"])
    weight = block["mass_kg"] * request["gravity"]

    def push(t, q, v, force):
        force[:] = 0.0
        force[1] = ratio * weight if t >= 0.5 else 0.0

    engine.register_profile_force("", "block", push)
    q0 = np.array([0, 0, c / 2, 0, 0, 0, 1], float)
    return _step(engine, robot, q0, np.zeros(6), block["duration_s"], request["log_period_s"])


def land(request: dict, model: str, tilt_deg: float, tmp: str) -> dict:
    """A sole-sized block of the robot's mass on the sole's four contact points lands at the
    request's speed, tilted by `tilt_deg` about its long axis (one edge first)."""
    sole = request["landing"]
    hl, hw = sole["half_length_m"], sole["half_width_m"]
    corners = [(sx * hl, sy * hw, -0.025) for sx in (1, -1) for sy in (1, -1)]
    size = (2 * hl, 2 * hw, 0.05)
    robot = _block_robot(sole["mass_kg"], size, corners, tmp)
    engine = _engine(robot, request["contact"], model, request["max_step_s"])
    tilt = math.radians(tilt_deg)
    # the lowest corner just clear of the ground; the quaternion (x, y, z, w) of the tilt
    lowest = min(y * math.sin(tilt) + z * math.cos(tilt) for _, y, z in corners)
    q0 = np.array([0, 0, -lowest + 1e-6, math.sin(tilt / 2), 0, 0, math.cos(tilt / 2)])
    v0 = np.zeros(6)
    v0[2] = -sole["speed_m_s"]
    return _step(engine, robot, q0, v0, sole["duration_s"], request["log_period_s"])


def _step(engine, robot, q0, v0, duration: float, period: float, controller=None) -> dict:
    """Step `engine` from (q0, v0) for `duration`, logging every `period`: the base pose and
    velocity, and the normal load of each group of contact points (one group: all of them)."""
    engine.start(q0, v0)
    steps = round(duration / period)
    t = np.zeros(steps + 1)
    base = np.zeros((steps + 1, 7))
    base_velocity = np.zeros((steps + 1, 6))
    load = np.zeros(steps + 1)
    state = engine.robot_states[0]
    base[0], base_velocity[0] = state.q[:7], state.v[:6]
    for k in range(1, steps + 1):
        try:
            engine.step(period)
        except RuntimeError:  # Jiminy gives up on a state it cannot integrate
            t, base, base_velocity, load = t[:k], base[:k], base_velocity[:k], load[:k]
            break
        t[k] = k * period
        base[k], base_velocity[k] = state.q[:7], state.v[:6]
        load[k] = _normal_load(robot)
    engine.stop()
    return {"t": t, "base": base, "base_velocity": base_velocity, "load": load}


class _ClockPD:
    """u = −Kp (q − q_d(τ)) − Kd (q̇ − q̇_d(τ)), τ from the clock alone, saturated at the
    motors' limits (Jiminy saturates too); q_d the gait's Bezier virtual constraints."""

    def __init__(self, gait: dict, kp: np.ndarray, kd: np.ndarray, n_joints: int):
        self.domains = [
            (float(d["duration"]), BezierEvaluator(np.asarray(d["bezier"], float)))
            for d in gait["domains"]
        ]
        self.starts = np.cumsum([0.0] + [d for d, _ in self.domains])
        self.period = self.starts[-1]
        self.kp, self.kd, self.n = kp, kd, n_joints

    def reference(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        s = math.fmod(t, self.period)
        i = min(int(np.searchsorted(self.starts, s, side="right")) - 1, len(self.domains) - 1)
        duration, curve = self.domains[i]
        tau = min(max((s - self.starts[i]) / duration, 0.0), 1.0)
        return curve.value(tau), curve.derivative(tau) / duration

    def __call__(self, t, q, v, sensor_measurements, command) -> None:
        q_d, v_d = self.reference(t)
        command[:] = -self.kp * (q[7:] - q_d) - self.kd * (v[6:] - v_d)


def walk(request: dict, gait: dict, model: str, tmp: str) -> dict:
    """One gait from its orbit's first knot under the clock PD, on the library's model."""
    import jiminy_py.core as jiminy
    from jiminy_py.core import pinocchio as pin

    spec = request["walk"]
    path = os.path.join(tmp, "robot.urdf")
    Path(path).write_text(spec["urdf"])
    robot = jiminy.Robot()
    robot.initialize(path, has_freeflyer=True)
    names = list(spec["joint_names"])
    model_names = [robot.pinocchio_model.names[j] for j in range(2, robot.pinocchio_model.njoints)]
    if model_names != names:
        raise ValueError(f"the URDF's joints {model_names} are not the library's {names}")
    drive = spec["drive"]
    for j, name in enumerate(names):
        motor = jiminy.SimpleMotor(name)
        robot.attach_motor(motor)
        motor.initialize(name)
        options = motor.get_options()
        options.update(
            enableFriction=True,
            frictionViscousPositive=-drive["viscous_damping"][j],
            frictionViscousNegative=-drive["viscous_damping"][j],
            frictionDryPositive=-drive["coulomb_friction"][j],
            frictionDryNegative=-drive["coulomb_friction"][j],
            frictionDrySlope=1.0 / drive["coulomb_velocity_rad_s"],
        )
        motor.set_options(options)
    groups = {}
    for side, points in spec["contact_points"].items():
        groups[side] = []
        for i, point in enumerate(points):
            frame = f"{side}_contact_{i}"
            robot.add_frame(frame, point["link"], pin.SE3(np.eye(3), np.asarray(point["xyz"])))
            groups[side].append(frame)
    every = [f for side in ("left", "right") for f in groups[side]]
    robot.add_contact_points(every)
    pd = _ClockPD(gait, np.asarray(spec["kp"], float), np.asarray(spec["kd"], float), len(names))
    robot.controller = jiminy.FunctionalController(pd)
    engine = _engine(robot, request["contact"], model, request["max_step_s"])
    options = engine.get_options()
    options["stepper"].update(controllerUpdatePeriod=request["control_period_s"])
    engine.set_options(options)

    pin_model, pin_data = robot.pinocchio_model, robot.pinocchio_model.createData()
    soles = [pin_model.getFrameId(spec["sole_frames"][s]) for s in ("left", "right")]
    count = len(groups["left"])
    duration = spec["cycles"] * pd.period + 1.0  # as the Drake side: the last cycle whole
    period = request["log_period_s"]
    steps = round(duration / period)
    rows = {k: [] for k in ("t", "base", "base_velocity", "load", "sole_position", "sole_velocity")}
    state = engine.robot_states[0]
    q0 = np.asarray(gait["q0"], float)
    low, high = pin_model.lowerPositionLimit[7:], pin_model.upperPositionLimit[7:]
    # the optimizer holds its bounds to its tolerance; Jiminy refuses a start a hair outside
    if np.any(q0[7:] < low - 1e-6) or np.any(q0[7:] > high + 1e-6):
        raise ValueError(
            f"{gait['velocity']:g} m/s: the orbit's first knot is outside the joint limits"
        )
    q0[7:] = np.clip(q0[7:], low, high)
    engine.start(q0, np.asarray(gait["v0"], float))
    for k in range(steps + 1):
        if k:
            try:
                engine.step(period)
            except RuntimeError:
                break
        q, v = state.q.copy(), state.v.copy()
        pin.forwardKinematics(pin_model, pin_data, q, v)
        pin.updateFramePlacements(pin_model, pin_data)
        forces = [f.linear[2] for f in robot.contact_forces]
        rows["t"].append(k * period)
        rows["base"].append(q[:7])
        rows["base_velocity"].append(v[:6])
        rows["load"].append([sum(forces[:count]), sum(forces[count:])])
        rows["sole_position"].append([pin_data.oMf[f].translation.copy() for f in soles])
        rows["sole_velocity"].append(
            [
                pin.getFrameVelocity(
                    pin_model, pin_data, f, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
                ).linear.copy()
                for f in soles
            ]
        )
        if q[2] < 0.3:  # far below any stance: the fall is long past the metrics' own rule
            break
    engine.stop()
    out = {k: np.asarray(v, float) for k, v in rows.items()}
    out["period"] = np.array(pd.period)
    return out


def save_arrays(path: Path, arrays: dict) -> None:
    """The arrays as an `.npz` (no object arrays: it loads without pickle), atomically."""
    import io

    buffer = io.BytesIO()
    np.savez_compressed(buffer, **{k: np.asarray(v, float) for k, v in arrays.items()})
    atomic_write_bytes(path, buffer.getvalue())


def run(request_path: str, out_dir: str) -> dict:
    """Every Jiminy run of the request, into `out_dir`; returns the index it writes."""
    request = json.loads(Path(request_path).read_text())
    if request.get("format") != REQUEST_FORMAT or request.get("version") != REQUEST_VERSION:
        raise ValueError(
            f"{request_path}: not a version-{REQUEST_VERSION} {REQUEST_FORMAT} file "
            f"(format {request.get('format')!r}, version {request.get('version')!r})"
        )
    import jiminy_py

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    index = {"simulator": f"jiminy_py {jiminy_py.__version__}", "runs": []}
    with tempfile.TemporaryDirectory() as tmp:
        for model in request["contact"]["models"]:
            jobs = [("slide", r) for r in request["block"]["push_ratios"]]
            jobs += [("land", a) for a in request["landing"]["tilts_deg"]]
            jobs += [("walk", g["velocity"]) for g in request["walk"]["gaits"]]
            gaits = {g["velocity"]: g for g in request["walk"]["gaits"]}
            for kind, value in jobs:
                if kind == "slide":
                    arrays = slide(request, model, value, tmp)
                elif kind == "land":
                    arrays = land(request, model, value, tmp)
                else:
                    arrays = walk(request, gaits[value], model, tmp)
                name = f"jiminy_{model}_{kind}_{value:g}.npz"
                save_arrays(out / name, arrays)
                index["runs"].append({"model": model, "kind": kind, "value": value, "file": name})
                print(f"jiminy {model}: {kind} {value:g} done", flush=True)
    atomic_write_text(out / "jiminy.json", json.dumps(index, indent=1))
    return index


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit("usage: python -m exotools.crosscheck.jiminy_worker REQUEST.json OUT_DIR")
    run(sys.argv[1], sys.argv[2])
