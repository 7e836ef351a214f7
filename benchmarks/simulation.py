"""Closed-loop simulation performance, measured in one run on this machine.

    .venv/bin/python benchmarks/simulation.py [--library out/library.json] [--duration 20]

Prints the real-time factor of a walk from rest at 0.15 m/s (`--duration` s, plant at 1 kHz):

1. the plant and its servo alone: Drake's PD-controlled actuators replaying, from a Drake
   TrajectorySource, the desired states the controller sent in run 2 (the same trajectory,
   state for state: the ceiling any controller in the loop can reach);
2. ground truth + the heuristic foot-placement regulator;
3. the invariant EKF + the adaptive regulator (the paper's setup);

then the time per tick of each Python system in run 3's diagram: its periodic update called on
a context taken from the middle of that run (so the filter has contacts, the regulator a
phase); and the floor a Python system sets: run 1 again with 1 and with 3 Python systems whose
periodic update at every tick reads the plant's state and does nothing else (run 3 has three
such systems: the sole sensors, the controller and the EKF; the regulator samples every
`sample_period_s`, 10 ms).

Targets (issue 25; docs/simulation.md, "Performance"): the closed loop at most 1.15x the plant
alone on ground truth and 1.3x with the InEKF and the adaptive regulator; a real-time factor
>= 5 with the InEKF; the EKF update <= 60 us, the controller <= 30 us.
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder, EventStatus, LeafSystem
from pydrake.systems.primitives import ConstantVectorSource, TrajectorySource
from pydrake.trajectories import PiecewisePolynomial

from controllers.config import load_gains
from exotools.conventions import StateConverter
from exotools.gait.library import GaitLibrary
from exotools.model.loaders import load_pinocchio
from exotools.simulation.diagram import SimulationConfig, _add_plant, build_simulation
from exotools.simulation.run import initial_state, run_simulation

VELOCITY = 0.15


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


def plant_alone(
    library: GaitLibrary,
    times: np.ndarray,
    desired: np.ndarray,
    duration: float,
    idle_python_systems: int = 0,
):
    """Real-time factor of the plant and servo replaying `desired` (a zero-order hold), with
    `idle_python_systems` IdlePythonSystems beside it, and the final Drake state it reaches."""
    urdf = library.model["urdf"]
    builder = DiagramBuilder()
    run = SimulationConfig(velocity=VELOCITY, start="orbit")
    plant, _, instance = _add_plant(builder, urdf, library, run.controller_gains(), run)
    converter = StateConverter(plant, load_pinocchio(urdf))
    breaks = np.append(times, times[-1] + run.time_step)
    hold = PiecewisePolynomial.ZeroOrderHold(breaks, np.vstack([desired, desired[-1]]).T)
    source = builder.AddSystem(TrajectorySource(hold))
    builder.Connect(source.get_output_port(), plant.get_desired_state_input_port(instance))
    zero = builder.AddSystem(ConstantVectorSource(np.zeros(plant.num_actuators())))
    builder.Connect(zero.get_output_port(), plant.get_actuation_input_port())
    for _ in range(idle_python_systems):
        idle = builder.AddSystem(IdlePythonSystem(plant.num_multibody_states(), run.time_step))
        builder.Connect(plant.get_state_output_port(), idle.state_port)
    diagram = builder.Build()
    simulator = Simulator(diagram)
    plant_context = plant.GetMyMutableContextFromRoot(simulator.get_mutable_context())
    q0, v0 = initial_state(library, VELOCITY, "rest")
    plant.SetPositionsAndVelocities(plant_context, converter.x_to_drake(q0, v0))
    simulator.Initialize()
    start = time.perf_counter()
    simulator.AdvanceTo(duration)
    return duration / (time.perf_counter() - start), plant.GetPositionsAndVelocities(plant_context)


def per_tick(library: GaitLibrary, duration: float, repeat: int = 2000) -> dict[str, float]:
    """Mean seconds per call of each Python system's per-tick work, on a context taken from
    `duration` s into an InEKF + adaptive walk (inputs cached, as after the first reader)."""
    config = SimulationConfig(
        velocity=VELOCITY,
        regulator="adaptive",
        estimator="inekf",
        start="rest",
        duration=duration,
    )
    q0, v0 = initial_state(library, VELOCITY, "rest")
    config = dataclasses.replace(config, initial_state=(q0, v0))
    sim = build_simulation(library, library.model["urdf"], config)
    simulator = Simulator(sim.diagram)
    context = simulator.get_mutable_context()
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


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--library", default="out/library.json")
    parser.add_argument("--duration", type=float, default=20.0)
    args = parser.parse_args()
    library = GaitLibrary.load(args.library)
    urdf = library.model["urdf"]
    runs = {}
    for label, regulator, estimator in (
        ("ground truth + foot-placement", "foot-placement", "ground-truth"),
        ("InEKF + adaptive", "adaptive", "inekf"),
    ):
        config = SimulationConfig(
            velocity=VELOCITY,
            regulator=regulator,
            estimator=estimator,
            start="rest",
            duration=args.duration,
        )
        runs[label] = run_simulation(library, urdf, config)
    # the same ground-truth run again, logged at every tick (untimed), for the replay
    config = dataclasses.replace(config, regulator="foot-placement", estimator="ground-truth")
    truth = run_simulation(library, urdf, dataclasses.replace(config, log_period=1e-3))
    times, desired = truth.logs["desired_state"]
    factor, final = plant_alone(library, times, desired, args.duration)
    replayed = np.max(np.abs(final - truth.logs["plant_state"][1][-1]))
    idle = {k: plant_alone(library, times, desired, args.duration, k)[0] for k in (1, 3)}
    print(f"walk from rest at {VELOCITY} m/s, {args.duration:g} s, plant at 1 kHz:")
    print(
        f"  plant and servo alone (replay)    real-time factor {factor:5.2f}"
        f"  (state off the closed loop's by {replayed:.1e} at the end)"
    )
    for label, ratio, rtf in (
        ("ground truth + foot-placement", 1.15, None),
        ("InEKF + adaptive", 1.3, 5),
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
    timings = per_tick(library, min(args.duration, 10.0))
    print("each Python system's own work per update, warm (the regulator's every 10 ms):")
    targets = {"invariant EKF update": 60, "controller tick": 30}
    for name, seconds in timings.items():
        target = f"  target <= {targets[name]} us" if name in targets else ""
        print(f"  {name:<26} {seconds * 1e6:6.1f} us{target}")
    loop = 1e3 / runs["InEKF + adaptive"].summary["real_time_factor"]
    plant_tick = 1e3 / factor
    idle_tick = (1e3 / idle[3] - plant_tick) / 3
    ticks_per_sample = load_gains().foot_placement.sample_period_s / 1e-3
    own = sum(timings.values()) - timings["adaptive regulator tick"] * (1 - 1 / ticks_per_sample)
    floor = (plant_tick + 3 * idle_tick + own * 1e6) / plant_tick
    print(
        f"  per tick {own * 1e6:.0f} us of the {loop:.0f} us a closed-loop tick "
        f"takes with the InEKF (the plant alone: {plant_tick:.0f} us)"
    )
    print(
        f"floor with the InEKF: the plant, three idle Python systems and the systems' own work "
        f"per tick = {floor:.2f}x the plant alone (target 1.3x)"
    )


if __name__ == "__main__":
    main()
