"""The run's velocity figure: forward and lateral pelvis velocity against the target."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from controllers.push import Push
from exotools.gait_plot import save_figure
from exotools.simulation.summary import step_velocities


def plot_velocity(
    logs: dict, target: float, pushes: list[Push], regulator_on_at: float | None, path: Path
) -> None:
    """Forward and lateral velocity vs time, instantaneous and step-averaged, with marks."""
    times, pelvis = logs["pelvis"]
    v_step, t_step = step_velocities(times, pelvis, logs["phase"][1])
    fig, (ax_x, ax_y) = plt.subplots(2, 1, figsize=(11, 6.5), sharex=True, constrained_layout=True)
    ax_x.plot(times, pelvis[:, 6], color="0.7", lw=0.8, label="truth (instantaneous)")
    if "estimate" in logs:
        est = logs["estimate"][1]
        ax_x.plot(times, est[:, 3], color="tab:orange", lw=0.6, alpha=0.8, label="estimate (InEKF)")
        ax_y.plot(times, est[:, 4], color="tab:orange", lw=0.6, alpha=0.8, label="estimate (InEKF)")
    ax_x.plot(t_step, v_step, "o-", color="tab:blue", ms=3, label="step average")
    ax_x.axhline(target, color="k", ls="--", lw=1, label=f"target {target:g} m/s")
    ax_y.plot(times, pelvis[:, 7], color="0.7", lw=0.8, label="truth (instantaneous)")
    ax_y.axhline(0.0, color="k", ls="--", lw=1)
    for ax in (ax_x, ax_y):
        for push in pushes:
            ax.axvspan(push.start, push.start + push.duration, color="tab:red", alpha=0.3)
        if regulator_on_at is not None and regulator_on_at <= times[-1]:
            ax.axvline(regulator_on_at, color="tab:green", lw=1)
    if pushes:
        ax_x.plot([], [], color="tab:red", alpha=0.3, lw=6, label="push")
    if regulator_on_at is not None:
        ax_x.plot([], [], color="tab:green", lw=1, label="forward regulator on")
    ax_x.set(ylabel="forward velocity [m/s]", title="Pelvis velocity")
    ax_y.set(ylabel="lateral velocity [m/s]", xlabel="t [s]")
    ax_x.legend(fontsize=8, loc="lower right", ncol=2)
    lo = min(np.min(v_step) if len(v_step) else target, target)
    hi = max(np.max(v_step) if len(v_step) else target, target)
    ax_x.set_ylim(min(lo - 0.05, -0.02), hi + 0.08)
    save_figure(fig, path)
