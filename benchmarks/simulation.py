"""Closed-loop simulation performance, measured in one run on this machine.

    .venv/bin/python benchmarks/simulation.py [--library results/library.json] [--duration 20]
                                              [--baseline DIR]

Every run is what a user runs: the Scenario's defaults (the device, the `paper` profile), from
rest at 0.15 m/s on the committed library, which walks. Prints the real-time factor
(`--duration` s, plant at 1 kHz) of:

1. the plant, its servo and its drive losses alone: Drake's PD-controlled actuators replaying,
   from a Drake TrajectorySource, the desired states the controller sent in run 2 (the same
   trajectory, state for state, checked against the closed loop's: the ceiling any controller
   in the loop can reach);
2. ground truth + the heuristic foot-placement regulator;
3. the invariant EKF + the adaptive regulator (the paper's setup);

then the time per tick of each Python system in run 3's diagram: its periodic update called on
a context taken from the middle of that run (so the filter has contacts, the regulator a
phase); and the floor a Python system sets: run 1 again with 1 and with 3 Python systems whose
periodic update at every tick reads the plant's state and does nothing else (run 3 has three
such systems: the sole sensors, the controller and the EKF; the regulator samples every
`sample_period_s`, 10 ms).

Last, every Python call a tick makes, counted under cProfile on a short InEKF + adaptive run:
for each of the project's functions and each Drake binding, its calls per tick and its time per
call (inflated by the profiler; the counts are exact), and the C++ time AdvanceTo spends
outside every Python callback (the plant, Drake's primitives, the dispatch into Python).

With `--baseline DIR` (a checkout of an earlier commit, e.g. `git archive REV | tar -x -C DIR`)
that tree's own benchmark runs first, on the same library, so that both sets of figures come
from one run on one machine state.

Targets (docs/simulation.md, "Performance"): the closed loop at most 1.3x the plant alone on
ground truth and 1.6x with the InEKF and the adaptive regulator; a real-time factor >= 3 with
the InEKF; the EKF update <= 60 us, the controller <= 30 us.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
from pydrake.common import RandomDistribution, RandomGenerator
from pydrake.common.value import AbstractValue
from pydrake.multibody.plant import ContactResults
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder, EventStatus, LeafSystem
from pydrake.systems.primitives import ConstantVectorSource, RandomSource, TrajectorySource
from pydrake.trajectories import PiecewisePolynomial

from controllers.imu import add_pelvis_imu
from controllers.sensing import JointEncoders
from exotools.conventions import StateConverter
from exotools.model.loaders import load_pinocchio
from exotools.simulation.closed_loop import initial_state, run_simulation
from exotools.simulation.device import add_joint_friction
from exotools.simulation.diagram import add_plant, build_simulation
from exotools.simulation.scenario import ResolvedScenario, resolve, scenario_from_table

VELOCITY = 0.15


class ContactResultsReader(LeafSystem):
    """A Python system that reads the plant's contact results at every tick, as the sole
    sensors do, and keeps only how many contacts there are."""

    def __init__(self, period: float):
        """One abstract input (the contact results), one discrete state, one periodic update."""
        super().__init__()
        self.results_port = self.DeclareAbstractInputPort(
            "contact_results", AbstractValue.Make(ContactResults())
        )
        self._kept = self.DeclareDiscreteState(1)
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)

    def _update(self, context, discrete_state) -> EventStatus:
        count = self.results_port.Eval(context).num_point_pair_contacts()
        discrete_state.get_mutable_vector(self._kept).SetAtIndex(0, count)
        return EventStatus.Succeeded()


class IdlePythonSystem(LeafSystem):
    """A Python system that reads the plant's state at every tick and does nothing with it:
    what a Python system in the loop costs before it computes anything."""

    def __init__(self, size: int, period: float):
        """One input (the plant's state), one discrete state, one periodic update."""
        super().__init__()
        self.state_port = self.DeclareVectorInputPort("plant_state", size)
        self._kept = self.DeclareDiscreteState(1)
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)

    def _update(self, context, discrete_state) -> EventStatus:
        value = self.state_port.Eval(context)[0]
        discrete_state.get_mutable_vector(self._kept).SetAtIndex(0, value)
        return EventStatus.Succeeded()


def user_run(library: str, **keys) -> ResolvedScenario:
    """The Scenario's defaults from rest at VELOCITY, with `keys` laid over them."""
    return resolve(scenario_from_table({"library": library, "velocity": VELOCITY, **keys}, ""))


def plant_alone(
    resolved: ResolvedScenario,
    times: np.ndarray,
    desired: np.ndarray,
    duration: float,
    idle_python_systems: int = 0,
    sensors: bool = False,
):
    """Real-time factor of the run's plant, servo and drive losses replaying `desired` (a
    zero-order hold), with `idle_python_systems` IdlePythonSystems beside it, and the final
    Drake state it reaches. With `sensors`, the closed loop's sensors that are Drake systems
    (the encoders, the IMU and their seeded noise) are there too, each read at every tick by an
    idle Python system as the controller and the EKF read them, and the contact results are
    read at every tick by a Python system, as the sole sensors read them: three Python systems,
    as in the closed loop with the InEKF, doing no work of their own."""
    s, library, urdf = resolved.scenario, resolved.library, resolved.urdf
    builder = DiagramBuilder()
    plant, _, instance = add_plant(
        builder, urdf, library, resolved.gains, resolved.plant, s.time_step_s, s.seed
    )
    losses = add_joint_friction(builder, plant, resolved.plant)
    if losses is not None:
        builder.Connect(losses, plant.get_applied_generalized_force_input_port())
    converter = StateConverter(plant, load_pinocchio(urdf))
    breaks = np.append(times, times[-1] + s.time_step_s)
    hold = PiecewisePolynomial.ZeroOrderHold(breaks, np.vstack([desired, desired[-1]]).T)
    source = builder.AddSystem(TrajectorySource(hold))
    builder.Connect(source.get_output_port(), plant.get_desired_state_input_port(instance))
    zero = builder.AddSystem(ConstantVectorSource(np.zeros(plant.num_actuators())))
    builder.Connect(zero.get_output_port(), plant.get_actuation_input_port())
    for _ in range(idle_python_systems):
        idle = builder.AddSystem(IdlePythonSystem(plant.num_multibody_states(), s.time_step_s))
        builder.Connect(plant.get_state_output_port(), idle.state_port)
    if sensors:
        settings, dt = resolved.estimator_settings, s.time_step_s
        enc = settings.encoders
        encoders = builder.AddSystem(
            JointEncoders(converter, enc.angle_std_rad, enc.resolution_rad, enc.rate_std_rad_s)
        )
        builder.Connect(plant.get_state_output_port(), encoders.plant_state_port)
        white = RandomSource(RandomDistribution.kGaussian, encoders.white_port.size(), dt)
        builder.Connect(builder.AddSystem(white).get_output_port(), encoders.white_port)
        imu = add_pelvis_imu(builder, plant, settings.imu, dt, np.zeros(6))
        for port in (encoders.joint_state_port, imu.imu_port):
            reader = builder.AddSystem(IdlePythonSystem(port.size(), dt))
            builder.Connect(port, reader.state_port)
        contact = builder.AddSystem(ContactResultsReader(dt))
        builder.Connect(plant.get_contact_results_output_port(), contact.results_port)
    diagram = builder.Build()
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    diagram.SetRandomContext(context, RandomGenerator(s.seed))
    plant_context = plant.GetMyMutableContextFromRoot(context)
    q0, v0 = initial_state(library, VELOCITY, "rest")
    plant.SetPositionsAndVelocities(plant_context, converter.x_to_drake(q0, v0))
    simulator.Initialize()
    start = time.perf_counter()
    simulator.AdvanceTo(duration)
    return duration / (time.perf_counter() - start), plant.GetPositionsAndVelocities(plant_context)


def per_tick(resolved: ResolvedScenario, duration: float, repeat: int = 2000) -> dict[str, float]:
    """Mean seconds per call of each Python system's per-tick work, on a context taken from
    `duration` s into the run of `resolved` (inputs cached, as after the first reader)."""
    q0, v0 = initial_state(resolved.library, VELOCITY, "rest")
    sim = build_simulation(resolved, (q0, v0))
    simulator = Simulator(sim.diagram)
    context = simulator.get_mutable_context()
    sim.diagram.SetRandomContext(context, RandomGenerator(resolved.scenario.seed))
    plant_context = sim.plant.GetMyMutableContextFromRoot(context)
    sim.plant.SetPositionsAndVelocities(plant_context, sim.converter.x_to_drake(q0, v0))
    simulator.AdvanceTo(duration)

    def update(system, callback):
        sub = system.GetMyContextFromRoot(context)
        state = system.AllocateDiscreteVariables()
        return lambda: callback(sub, state)

    contact = sim.diagram.GetSubsystemByName("contact_sensor")
    calls = {
        "invariant EKF update": update(sim.estimator, sim.estimator._update),
        "controller tick": update(sim.controller, sim.controller._schedule),
        "adaptive regulator tick": update(sim.regulator, sim.regulator._update),
        "sole force sensor tick": update(contact, contact._update),
    }
    timings = {}
    for name, fn in calls.items():
        fn()
        start = time.perf_counter()
        for _ in range(repeat):
            fn()
        timings[name] = (time.perf_counter() - start) / repeat
    return timings


def call_table(resolved: ResolvedScenario, duration: float, top: int = 18) -> None:
    """Print every Python call per tick of a `duration` s run of `resolved`, under cProfile."""
    import cProfile
    import dataclasses
    import pstats

    short = dataclasses.replace(
        resolved, scenario=dataclasses.replace(resolved.scenario, duration_s=duration)
    )
    run_simulation(short)  # warm: every gait re-timed, every cache filled
    profile = cProfile.Profile()
    profile.enable()
    result = run_simulation(short)
    profile.disable()
    simulated = result.summary["fell_at_s"] or duration
    ticks = round(simulated / short.scenario.time_step_s)
    stats = pstats.Stats(profile).stats
    ours, bindings, cxx = [], [], 0.0
    for (file, _line, name), (_, calls, own, total, _) in stats.items():
        per_tick = calls / ticks
        if file == "~" and name.startswith("<built-in method pydrake"):
            if name.endswith("AdvanceTo>"):
                cxx = own / ticks
            elif per_tick >= 0.05:
                bindings.append((own / ticks, per_tick, own / calls, name.split(".")[-1][:-1]))
        elif "site-packages" not in file and file != "~" and per_tick >= 0.05:
            where = f"{Path(file).parent.name}/{Path(file).name}:{name}"
            ours.append((own / ticks, per_tick, total / calls, where))
    print(
        f"every Python call of a tick ({duration:g} s InEKF + adaptive, {ticks} ticks, profiled):"
    )
    print(f"  C++ inside AdvanceTo, outside every Python callback: {cxx * 1e6:6.1f} us per tick")
    print(
        "  the project's functions (own time per tick; calls per tick; us per call, with callees):"
    )
    for own, per_tick, per_call, where in sorted(ours, reverse=True)[:top]:
        print(f"    {own * 1e6:6.1f} us  {per_tick:5.2f}  {per_call * 1e6:7.1f} us  {where}")
    print("  Drake's bindings (own time per tick, C++ below them included; calls per tick):")
    for own, per_tick, per_call, name in sorted(bindings, reverse=True)[: top // 2]:
        print(f"    {own * 1e6:6.1f} us  {per_tick:5.2f}  {per_call * 1e6:7.1f} us  {name}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--library", default="results/library.json")
    parser.add_argument("--duration", type=float, default=20.0)
    parser.add_argument("--baseline", help="an earlier tree whose own benchmark runs first")
    args = parser.parse_args()
    if args.baseline:
        library = str(Path(args.library).resolve())
        print(f"=== baseline: {args.baseline} ===", flush=True)
        subprocess.run(
            [sys.executable, "benchmarks/simulation.py", "--library", library,
             "--duration", str(args.duration)],
            cwd=args.baseline,
            env={**os.environ, "PYTHONPATH": str(Path(args.baseline).resolve())},
            check=False,
        )  # fmt: skip
        print("=== this tree ===", flush=True)
    runs, resolved = {}, {}
    for label, regulator, estimator in (
        ("ground truth + foot-placement", "foot-placement", "ground-truth"),
        ("InEKF + adaptive", "adaptive", "inekf"),
    ):
        resolved[label] = user_run(
            args.library, regulator=regulator, estimator=estimator, duration_s=args.duration
        )
        runs[label] = run_simulation(resolved[label])
    # the ground-truth run again, logged at every tick (untimed), for the replay
    truth_run = resolved["ground truth + foot-placement"]
    truth = run_simulation(truth_run, log_period_s=1e-3)
    times, desired = truth.logs["desired_state"]
    factor, final = plant_alone(truth_run, times, desired, args.duration)
    replayed = np.max(np.abs(final - truth.logs["plant_state"][1][-1]))
    idle = {k: plant_alone(truth_run, times, desired, args.duration, k)[0] for k in (1, 3)}
    sensed = plant_alone(truth_run, times, desired, args.duration, sensors=True)[0]
    print(f"walk from rest at {VELOCITY} m/s, {args.duration:g} s, plant at 1 kHz:")
    print(
        f"  plant and servo alone (replay)    real-time factor {factor:5.2f}"
        f"  (state off the closed loop's by {replayed:.1e} at the end)"
    )
    for label, ratio, rtf in (
        ("ground truth + foot-placement", 1.3, None),
        ("InEKF + adaptive", 1.6, 3),
    ):
        s = runs[label].summary
        target = f"target <= {ratio}x" + (f", real-time factor >= {rtf}" if rtf else "")
        print(
            f"  {label:<33} real-time factor {s['real_time_factor']:5.2f}"
            f"  ({factor / s['real_time_factor']:.2f}x slower than the plant alone; "
            f"{target}; fell: {s['fell']})"
        )
    for k, rtf in idle.items():
        print(
            f"  the replay + {k} idle Python system{'s' if k > 1 else ' '}  real-time factor "
            f"{rtf:5.2f}  ({factor / rtf:.2f}x the plant alone; "
            f"{(1 / rtf - 1 / factor) / k * 1e6 / 1e3:.1f} us per system per tick)"
        )
    timings = per_tick(resolved["InEKF + adaptive"], min(args.duration, 10.0))
    print("each Python system's own work per update, warm (the regulator's every 10 ms):")
    targets = {"invariant EKF update": 60, "controller tick": 30}
    for name, seconds in timings.items():
        target = f"  target <= {targets[name]} us" if name in targets else ""
        print(f"  {name:<26} {seconds * 1e6:6.1f} us{target}")
    loop = 1e3 / runs["InEKF + adaptive"].summary["real_time_factor"]
    plant_tick = 1e3 / factor
    idle_tick = (1e3 / idle[3] - plant_tick) / 3
    ticks_per_sample = truth_run.gains.foot_placement.sample_period_s / 1e-3
    own = sum(timings.values()) - timings["adaptive regulator tick"] * (1 - 1 / ticks_per_sample)
    floor = (plant_tick + 3 * idle_tick + own * 1e6) / plant_tick
    print(
        f"  per tick {own * 1e6:.0f} us of the {loop:.0f} us a closed-loop tick "
        f"takes with the InEKF (the plant alone: {plant_tick:.0f} us)"
    )
    print(
        f"floor with the InEKF: the plant, three idle Python systems and the systems' own work "
        f"per tick = {floor:.2f}x the plant alone (target 1.6x)"
    )
    sensed_tick = 1e3 / sensed
    print(
        f"the replay + the closed loop's Drake sensors (encoders, IMU, noise) and contact "
        f"results, read by three idle Python systems: {sensed_tick:.0f} us per tick = "
        f"{factor / sensed:.2f}x the plant alone; with the controller's own dispatch and the "
        f"systems' own work: {(sensed_tick + idle_tick + own * 1e6) / plant_tick:.2f}x"
    )
    call_table(resolved["InEKF + adaptive"], min(args.duration, 3.0))


if __name__ == "__main__":
    main()
