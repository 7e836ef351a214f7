"""Walk the simulated exoskeleton on the committed gait library and plot its forward speed.

.venv/bin/python docs/examples/walk_and_plot.py out/example_walk.png
"""

import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

from exotools.simulation.closed_loop import run_simulation
from exotools.simulation.scenario import Scenario, resolve
from exotools.simulation.summary import step_velocities

# from rest at 0.15 m/s on the device (friction, drive inertia, compliant ground), with the
# invariant EKF and the paper's adaptive regulator; every other setting its default
scenario = Scenario(
    library="results/library.json", velocity=0.15, regulator="adaptive", duration_s=15.0, seed=0
)
result = run_simulation(resolve(scenario))

# the forward speed averaged over each step (lift-off to lift-off), against the target
times, pelvis = result.logs["pelvis"]
v, t = step_velocities(times, pelvis, result.logs["phase"][1])
print(f"fell: {result.summary['fell']}; {len(v)} steps, the last at {v[-1]:.4f} m/s")
fig, ax = plt.subplots(figsize=(7, 3.5), constrained_layout=True)
ax.plot(t, v, "o-", ms=3, label="walked, step average")
ax.axhline(scenario.velocity, color="k", ls="--", lw=0.8, label="target")
ax.set(xlabel="t [s]", ylabel="forward speed [m/s]")
ax.legend()
fig.savefig(sys.argv[1] if len(sys.argv) > 1 else "out/example_walk.png", dpi=120)
