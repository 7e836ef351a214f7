"""Where the divergence check runs: with the fall check every 10 ms, or after every plant step
in Drake's own per-step hook (`Simulator.set_monitor`), measured in one run.

    .venv/bin/python benchmarks/divergence_check.py [--library results/library.json]
                                                    [--duration 4] [--pairs 6]

A walk on the device (the paper's setup from the orbit at 0.15 m/s) runs as it ships, and with
an empty monitor added after every step, in alternated pairs: the median ratio of their
simulation wall times (the summary's `wall_time_s`) is what a per-step check would cost before
it checks anything. docs/simulation.md, "A free block is not the worst case", cites it.
"""

from __future__ import annotations

import argparse
import statistics

from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import EventStatus

from exotools.simulation.closed_loop import run_simulation
from exotools.simulation.scenario import Scenario, resolve


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--library", default="results/library.json")
    parser.add_argument("--duration", type=float, default=4.0)
    parser.add_argument("--pairs", type=int, default=6)
    args = parser.parse_args()
    resolved = resolve(
        Scenario(
            library=args.library,
            velocity=0.15,
            regulator="adaptive",
            duration_s=args.duration,
            start="orbit",
        )
    )
    shipped = Simulator.Initialize

    def with_monitor(simulator, *a, **k):
        simulator.set_monitor(lambda context: EventStatus.Succeeded())
        return shipped(simulator, *a, **k)

    ratios = []
    for k in range(args.pairs):
        Simulator.Initialize = with_monitor
        monitored = run_simulation(resolved).summary["wall_time_s"]
        Simulator.Initialize = shipped
        plain = run_simulation(resolved).summary["wall_time_s"]
        ratios.append(monitored / plain)
        print(f"pair {k}: per-step monitor {monitored:.2f} s, shipped {plain:.2f} s")
    print(f"median ratio, empty per-step monitor / shipped: {statistics.median(ratios):.3f}")


if __name__ == "__main__":
    main()
