"""Closed-loop simulation performance.

    .venv/bin/python benchmarks/simulation.py [--library out/library.json] [--duration 20]

Prints, measured in this run: the real-time factor of a closed-loop run (plant at 1 kHz,
controller, foot-placement regulator) without and with Meshcat recording, and the mean time of
one controller tick (PD torque + regulator update), evaluated on the diagram's own context.
Target (docs/simulation.md, "Performance"): real-time factor >= 3 without recording; one tick <= 150 us.
"""

from __future__ import annotations

import argparse
import time

from exotools.gait.library import GaitLibrary
from exotools.simulation.diagram import SimulationConfig, build_simulation
from exotools.simulation.run import initial_state, run_simulation


def controller_tick(library: GaitLibrary, repeat: int = 2000) -> dict[str, float]:
    """Mean seconds of one tick of each controller system, on the diagram's own context."""
    q, v = initial_state(library, 0.15)
    sim = build_simulation(
        library, library.model["urdf"], SimulationConfig(velocity=0.15, initial_state=(q, v))
    )
    context = sim.diagram.CreateDefaultContext()
    plant_context = sim.plant.GetMyMutableContextFromRoot(context)
    sim.plant.SetPositionsAndVelocities(plant_context, sim.converter.x_to_drake(q, v))
    sensor = sim.diagram.GetSubsystemByName("contact_sensor")
    sensor.GetMyMutableContextFromRoot(context).SetDiscreteState([1.0, 0.0])  # left stance
    torque = sim.controller.torque_port

    def pd():
        context.SetTime(context.get_time() + 1e-3)  # invalidates the cached torque
        torque.Eval(sim.controller.GetMyContextFromRoot(context))

    def periodic(system):
        sub = system.GetMyContextFromRoot(context)
        state = system.AllocateDiscreteVariables()
        return lambda: system._update(sub, state)  # the periodic discrete update itself

    timings = {}
    for name, fn in (
        ("PD torque", pd),
        ("regulator update", periodic(sim.regulator)),
        ("InEKF update", periodic(sim.estimator)),
    ):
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
    v = 0.15 if any(abs(g - 0.15) < 1e-9 for g in library.velocities) else library.velocities[0]
    results = {}
    for record in (False, True):
        config = SimulationConfig(velocity=v, duration=args.duration, record=record)
        r = run_simulation(library, library.model["urdf"], config).summary
        results[record] = r
        label = "with recording   " if record else "without recording"
        print(
            f"closed loop {args.duration:g} s at {v:g} m/s {label}: "
            f"real-time factor {r['real_time_factor']:.2f}"
            f"  (wall {r['wall_time_s']:.1f} s, fell: {r['fell']})  target >= 3"
        )
    print(
        "recording costs "
        f"{results[False]['real_time_factor'] / results[True]['real_time_factor']:.2f}x"
    )
    timings = controller_tick(library)
    total = sum(timings.values())
    parts = " + ".join(f"{k} {t * 1e6:.0f} us" for k, t in timings.items())
    print(f"controller tick: {parts} = {total * 1e6:.0f} us  (target <= 150 us)")
    print(f"  estimator share of the tick: {timings['InEKF update'] / total:.0%}")


if __name__ == "__main__":
    main()
