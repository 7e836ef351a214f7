"""The paper's ground: its cost against the device's, and the plant steps its explicit law
holds, measured in one run on this machine.

    .venv/bin/python benchmarks/paper_ground.py [--library results/library.json]
                                                [--duration 20] [--repeats 2]

1. Cost. The paper's setup (the Scenario's defaults: the paper profile, the invariant EKF and
   the adaptive regulator, from rest at 0.15 m/s on the committed library) on the device and
   on the paper's ground at 1 ms and at 0.5 ms, interleaved `--repeats` times: each one's wall
   time per simulated second and its ratio to the device's of the same repeat. Target
   (docs/simulation.md, "The paper's simulator"): at most 1.5x the device at the step used.
2. The ground's own time per call: `PaperGround.foot_wrenches` on a double-support state.
3. Stability. The law acts explicitly over a plant step, so a light body on a stiff spring
   sets the largest step it holds: a block on four contact points (a foot of 3 kg and the
   robot's 135 kg on one sole) dropped from 1 mm at rest, and whether it settles on its
   weight (within 2 % over its last 0.2 s) at each step.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from exotools.constants import GRAVITY
from exotools.landing.contact_block import block_run
from exotools.simulation.closed_loop import initial_state, run_simulation
from exotools.simulation.diagram import build_simulation
from exotools.simulation.plant_config import load_plant
from exotools.simulation.scenario import Scenario, resolve

STEPS_S = (2.5e-4, 5e-4, 1e-3, 2e-3, 4e-3)
#: (label, mass kg, half length, half width m): a foot and the robot on one sole
BLOCKS = (("foot, 3 kg", 3.0, 0.1375, 0.0595), ("robot on one sole, 135 kg", 135.0, 0.1375, 0.0595))


def wall_per_second(library: str, plant: str, step: float, duration: float) -> tuple[float, dict]:
    """Wall time per simulated second of the paper's setup on `plant` at `step`."""
    resolved = resolve(
        Scenario(library=library, velocity=0.15, duration_s=duration, time_step_s=step, plant=plant)
    )
    start = time.perf_counter()
    result = run_simulation(resolved)
    return (time.perf_counter() - start) / duration, result.summary


def ground_call_us(library: str, repeat: int = 3000) -> float:
    """`PaperGround.foot_wrenches` on the orbit's first state (double support), in µs."""
    resolved = resolve(Scenario(library=library, velocity=0.15, plant="paper-ground"))
    q, v = initial_state(resolved.library, 0.15, "orbit")
    sim = build_simulation(resolved, (q, v))
    ground = sim.diagram.GetSubsystemByName("paper_ground")
    x = sim.converter.x_to_drake(q, v)
    ground.foot_wrenches(x)
    start = time.perf_counter()
    for _ in range(repeat):
        ground.foot_wrenches(x)
    return (time.perf_counter() - start) / repeat * 1e6


def settles(mass: float, half_length: float, half_width: float, step: float) -> bool:
    """Whether the block dropped from 1 mm settles on its weight at `step`."""
    corners = [(sx * half_length, sy * half_width, 0.0) for sx in (1, -1) for sy in (1, -1)]
    with np.errstate(all="ignore"):
        run = block_run(
            load_plant("paper-ground"),
            mass=mass,
            size=(2 * half_length, 2 * half_width, 0.05),
            corners=corners,
            friction=0.7,
            duration=1.0,
            time_step=step,
            clearance=1e-3,
        )
    late = run["t"] > run["t"][-1] - 0.2
    load = run["load"][late]
    return bool(np.all(np.isfinite(load)) and np.all(np.abs(load / (mass * GRAVITY) - 1) < 0.02))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--library", default="results/library.json")
    parser.add_argument("--duration", type=float, default=20.0)
    parser.add_argument("--repeats", type=int, default=2)
    args = parser.parse_args()

    cases = (("device", 1e-3), ("paper-ground", 1e-3), ("paper-ground", 5e-4))
    print(f"1. the paper's setup, {args.duration:g} s, wall time per simulated second (s)")
    print("| repeat | device 1 ms | paper's ground 1 ms | ratio | paper's ground 0.5 ms | ratio |")
    print("|---|---|---|---|---|---|")
    ratios: dict[float, list[float]] = {1e-3: [], 5e-4: []}
    for k in range(args.repeats):
        walls = {}
        for plant, step in cases:
            walls[(plant, step)], summary = wall_per_second(
                args.library, plant, step, args.duration
            )
            if summary["fell_at_s"] is not None:
                print(f"   ({plant} at {step * 1e3:g} ms fell at {summary['fell_at_s']:.1f} s)")
        base = walls[("device", 1e-3)]
        for step in ratios:
            ratios[step].append(walls[("paper-ground", step)] / base)
        print(
            f"| {k + 1} | {base:.3f} | {walls[('paper-ground', 1e-3)]:.3f} | "
            f"{ratios[1e-3][-1]:.2f}x | {walls[('paper-ground', 5e-4)]:.3f} | "
            f"{ratios[5e-4][-1]:.2f}x |"
        )
    print(
        f"ratio at 1 ms: {min(ratios[1e-3]):.2f}-{max(ratios[1e-3]):.2f}x "
        f"(target <= 1.5x); at 0.5 ms: {min(ratios[5e-4]):.2f}-{max(ratios[5e-4]):.2f}x"
    )
    print(f"\n2. PaperGround.foot_wrenches: {ground_call_us(args.library):.0f} us per call")
    print("\n3. a block dropped from 1 mm: settles on its weight at each plant step")
    print("| block | " + " | ".join(f"{s * 1e3:g} ms" for s in STEPS_S) + " |")
    print("|---|" + "---|" * len(STEPS_S))
    for label, mass, hl, hw in BLOCKS:
        cells = ["yes" if settles(mass, hl, hw, s) else "**no**" for s in STEPS_S]
        print(f"| {label} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
