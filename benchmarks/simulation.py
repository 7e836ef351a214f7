"""Closed-loop simulation performance.

    .venv/bin/python benchmarks/simulation.py [--library out/library.json] [--duration 20]

Prints, measured in this run: the real-time factor of a closed-loop run (plant at 1 kHz,
controller, foot-placement regulator) without and with Meshcat recording, and the mean time of
one controller tick (PD torque + regulator update), evaluated on the diagram's own context.
Target (DESIGN.md): real-time factor >= 3 without recording; one tick <= 150 us.
"""

from __future__ import annotations

import argparse
import time

from exotools.gait_library import GaitLibrary
from exotools.simulation.diagram import SimulationConfig, build_simulation
from exotools.simulation.run import initial_state, run_simulation


def controller_tick(library: GaitLibrary, repeat: int = 2000) -> tuple[float, float, float]:
    """Mean seconds of: the PD torque output, the regulator's discrete update, and both."""
    sim = build_simulation(library, library.model["urdf"], SimulationConfig(velocity=0.15))
    context = sim.diagram.CreateDefaultContext()
    plant_context = sim.plant.GetMyMutableContextFromRoot(context)
    q, v = initial_state(library, 0.15)
    sim.plant.SetPositionsAndVelocities(plant_context, sim.converter.x_to_drake(q, v))
    controller_context = sim.controller.GetMyMutableContextFromRoot(context)
    regulator_context = sim.regulator.GetMyMutableContextFromRoot(context)
    torque = sim.controller.torque_port
    events = sim.regulator.AllocateDiscreteVariables()

    def pd():
        controller_context.SetTime(controller_context.get_time() + 1e-3)  # invalidates the cache
        torque.Eval(controller_context)

    def reg():
        sim.regulator.CalcForcedDiscreteVariableUpdate(regulator_context, events)

    out = []
    for fn in (pd, reg):
        fn()
        start = time.perf_counter()
        for _ in range(repeat):
            fn()
        out.append((time.perf_counter() - start) / repeat)
    return out[0], out[1], out[0] + out[1]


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
    pd, reg, both = controller_tick(library)
    print(
        f"controller tick: PD torque {pd * 1e6:.0f} us + regulator update {reg * 1e6:.0f} us"
        f" = {both * 1e6:.0f} us"
        "  (target <= 150 us, estimator not yet in)"
    )


if __name__ == "__main__":
    main()
