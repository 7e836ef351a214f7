"""Run one closed-loop simulation and collect its logs, summary and recording."""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from pydrake.common import RandomGenerator
from pydrake.systems.analysis import Simulator

from exotools.conventions import StateConverter
from exotools.drake_logging import quiet_drake
from exotools.gait.bezier import derivative_coefficients, evaluate
from exotools.gait.library import GaitLibrary
from exotools.gait.retiming import Retimer
from exotools.simulation.diagram import LOG_PERIOD_S, build_simulation
from exotools.simulation.scenario import ResolvedScenario
from exotools.simulation.summary import estimator_summary, servo_summary, summarize
from exotools.typed_config import require

FALL_HEIGHT_FRACTION = 0.6  # of the starting pelvis height
FALL_TILT_RAD = 0.8
FALL_CHECK_PERIOD_S = 0.01  # a fall is dated to this resolution


def has_fallen(q: np.ndarray, start_height: float) -> bool:
    """The fall rule of every run (Pinocchio q): the pelvis below FALL_HEIGHT_FRACTION of its
    starting height, or tilted more than FALL_TILT_RAD from upright."""
    tilt = np.arccos(np.clip(StateConverter.base_rotation(q)[2, 2], -1.0, 1.0))
    return bool(q[2] < FALL_HEIGHT_FRACTION * start_height or tilt > FALL_TILT_RAD)


@dataclass
class RunResult:
    """Logs (name -> (times, samples)), summary and optional recording of one run."""

    logs: dict[str, tuple[np.ndarray, np.ndarray]]
    summary: dict
    recording_html: str | None
    adaptive_weights: np.ndarray | None = None


def initial_state(
    library: GaitLibrary, velocity: float, start: str = "orbit"
) -> tuple[np.ndarray, np.ndarray]:
    """Where a run starts (Pinocchio q, v).

    "orbit": the gait's first knot, base from the nearest stored gait, joints from the
    (interpolated) virtual constraints at τ = 0 of the left single support. "rest": standing
    still in the initial pose of the slowest gait's last double support, where a start from
    rest begins to walk.
    """
    if start == "rest":
        slowest = library.gaits[0]
        q = np.array(slowest.domains[-1].knots["q"][0], dtype=float)
        q[7:] = evaluate(slowest.reference().domains[-1].bezier, 0.0)[0]
        return q, np.zeros(len(slowest.domains[-1].knots["v"][0]))
    nearest = min(library.gaits, key=lambda g: abs(g.velocity - velocity))
    q = np.array(nearest.domains[0].knots["q"][0], dtype=float)
    v = np.array(nearest.domains[0].knots["v"][0], dtype=float)
    first = Retimer(library).at(velocity).domains[0]
    q[7:] = evaluate(first.bezier, 0.0)[0]
    v[6:] = evaluate(derivative_coefficients(first.bezier), 0.0)[0] / first.duration
    return q, v


class SimulationDivergedError(RuntimeError):
    """The simulated state became non-finite or faster than any walk or fall
    (DIVERGED_SPEED): a numerical failure of the simulator, not a fall."""

    def __init__(self, time_s: float, plant_time_step_s: float, detail: str):
        super().__init__(
            f"the simulation diverged at {time_s:.3f} s at a plant step of "
            f"{plant_time_step_s * 1e3:g} ms ({detail}): a numerical failure, not a fall"
        )
        self.time_s = time_s


#: a generalized velocity above this (m/s or rad/s) is a diverging simulator: a free fall from
#: the pelvis's height reaches 4.4 m/s and the walks stay below 1.5. An assumption, far from
#: both; a diverging state grows ten-fold a millisecond, so its value hardly moves the date
DIVERGED_SPEED = 50.0

#: the plant steps, as divisions of the control period, at which a run on an explicit ground
#: (the paper's, whose force the plant step holds) is tried in turn when it diverges: the
#: largest step at which the state stays finite, as an error-controlled integrator such as the
#: paper's simulator's would choose. A numerical rule: it never looks at a run's outcome
EXPLICIT_GROUND_STEP_DIVISORS = (1, 2, 4)


def run_simulation(
    resolved: ResolvedScenario,
    on_progress: Callable[[float], None] | None = None,
    log_period_s: float = LOG_PERIOD_S,
    plant_steps_per_control: int = 1,
) -> RunResult:
    """Simulate the scenario's `duration_s` (or until a fall) and summarize; the plant steps
    `plant_steps_per_control` times per control period (the scenario's `time_step_s`).

    On the paper's ground a run that diverges runs again from the start at the next finer
    plant step of EXPLICIT_GROUND_STEP_DIVISORS (the control period kept); the summary lists
    the steps that diverged. On a Drake ground, or at the finest step, a divergence raises
    SimulationDivergedError.
    """
    require(
        isinstance(plant_steps_per_control, int) and 1 <= plant_steps_per_control <= 100,
        f"plant_steps_per_control must be an integer in [1, 100], not {plant_steps_per_control!r}",
    )
    divisors = (1,) if resolved.plant.contact.in_drake else EXPLICIT_GROUND_STEP_DIVISORS
    divisors = tuple(plant_steps_per_control * d for d in divisors)
    refinements = []
    for divisor in divisors:
        try:
            return _simulate(resolved, divisor, refinements, on_progress, log_period_s)
        except SimulationDivergedError as e:
            if divisor == divisors[-1]:
                raise
            step = resolved.scenario.time_step_s / divisor
            refinements.append({"plant_time_step_s": step, "diverged_at_s": e.time_s})
    raise AssertionError("unreachable")


def _simulate(
    resolved: ResolvedScenario,
    divisor: int,
    refinements: list[dict],
    on_progress: Callable[[float], None] | None,
    log_period_s: float,
) -> RunResult:
    """One attempt of `run_simulation` at the plant step time_step_s / `divisor`."""
    scenario = resolved.scenario
    plant_step = scenario.time_step_s / divisor
    q0, v0 = initial_state(resolved.library, resolved.schedule.final, scenario.start)
    sim = build_simulation(resolved, (q0, v0), log_period_s, plant_step_divisor=divisor)
    with quiet_drake():  # the ground's warning about deformable bodies, of which there are none
        simulator = Simulator(sim.diagram)
    context = simulator.get_mutable_context()
    sim.diagram.SetRandomContext(context, RandomGenerator(scenario.seed))
    plant_context = sim.plant.GetMyMutableContextFromRoot(context)
    sim.plant.SetPositionsAndVelocities(plant_context, sim.converter.x_to_drake(q0, v0))
    z0 = q0[2]
    fell_at: list[float] = []

    def fallen() -> bool:
        return has_fallen(sim.converter.q_from_drake(sim.plant.GetPositions(plant_context)), z0)

    def diverged() -> str | None:
        """A state gone non-finite or faster than any walk or fall: checked with the fall,
        it dates a divergence to FALL_CHECK_PERIOD_S (it grows ten-fold a millisecond, so
        it is past the bound, or SAP has stopped on its NaN, by the next check)."""
        x = sim.plant.GetPositionsAndVelocities(plant_context)
        if not np.all(np.isfinite(x)):
            return "a non-finite state"
        speed = np.max(np.abs(x[sim.plant.num_positions() :]))
        return f"|v| {speed:.3g}" if speed > DIVERGED_SPEED else None

    if sim.visualizer is not None:
        sim.visualizer.StartRecording(set_transforms_while_recording=False)
    simulator.Initialize()
    start = time.perf_counter()
    # the fall check runs between short advances (FALL_CHECK_PERIOD_S), not after every step
    ticks = math.ceil(scenario.duration_s / FALL_CHECK_PERIOD_S - 1e-9)
    reported = 0.0
    for k in range(1, ticks + 1):
        t = min(k * FALL_CHECK_PERIOD_S, scenario.duration_s)
        try:
            simulator.AdvanceTo(t)
            why = diverged()
        except RuntimeError as e:  # SAP's solver fails on a state gone non-finite
            if "NaN" not in str(e):
                raise
            why = "SAP: NaN"
        if why:
            raise SimulationDivergedError(context.get_time(), plant_step, why)
        if fallen():
            fell_at.append(t)
            break
        if on_progress is not None and (t - reported >= 0.25 or k == ticks):
            on_progress(t)
            reported = t
    wall = time.perf_counter() - start
    logs = sim.logs.read(context)
    recording = None
    if sim.visualizer is not None:
        sim.visualizer.StopRecording()
        sim.visualizer.PublishRecording()
        recording = sim.meshcat.StaticHtml()
    times, pelvis = logs["pelvis"]
    regulator_on = None
    if scenario.regulator in ("foot-placement", "adaptive"):
        regulator_on = sim.gains.foot_placement.forward_on_at_s
    summary = summarize(
        times,
        pelvis,
        logs["phase"][1],
        sim.schedule.final,
        fell_at[0] if fell_at else None,
        scenario.duration_s,
        wall,
        regulator_on,
    )
    actuators = [sim.plant.get_joint_actuator(i) for i in sim.plant.GetJointActuatorIndices()]
    summary.update(
        servo_summary(
            times,
            logs["plant_state"][1][:, [a.joint().position_start() for a in actuators]],
            logs["desired_state"][1][:, : len(actuators)],
            logs["torque"][1],
            np.array([a.effort_limit() for a in actuators]),
        )
    )
    if "estimate" in logs:
        summary.update(
            estimator_summary(
                times, pelvis, logs["phase"][1], logs["estimate"][1], logs["rejected"][1]
            )
        )
    summary.update(start=scenario.start, velocity_schedule=str(sim.schedule))
    if refinements or divisor > 1:  # present only when the plant steps finer than the control
        summary["plant_time_step_s"] = plant_step
        summary["diverged_plant_steps"] = refinements
    weights = None
    if sim.regulator is not None and hasattr(sim.regulator, "weights"):
        weights = sim.regulator.weights(sim.regulator.GetMyContextFromRoot(context))
        summary["adaptive_weight_norm"] = [float(x) for x in np.linalg.norm(weights, axis=1)]
    return RunResult(logs, summary, recording, weights)
