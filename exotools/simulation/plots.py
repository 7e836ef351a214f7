"""The run's velocity figure: forward and lateral pelvis velocity against the target."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from controllers.push import Push
from exotools.gait.plot import save_figure
from exotools.simulation.summary import step_velocities


def plot_velocity(
    logs: dict, target: float, pushes: list[Push], regulator_on_at: float | None, path: Path
) -> None:
    """Forward and lateral velocity vs time, instantaneous and step-averaged, with marks."""
    times, pelvis = logs["pelvis"]
    v_step, t_step = step_velocities(times, pelvis, logs["phase"][1])
    regulator = logs.get("regulator")
    adaptive = regulator is not None and np.any(regulator[1][:, 7:9] != 0)
    rows = 3 if adaptive else 2
    fig, axes = plt.subplots(
        rows, 1, figsize=(11, 3.2 * rows), sharex=True, constrained_layout=True
    )
    ax_x, ax_y = axes[0], axes[1]
    if adaptive:
        ax_n = axes[2]
        t_reg, reg = regulator
        ax_n.plot(t_reg, reg[:, 4], label="Ψ_x [rad]")
        ax_n.plot(t_reg, reg[:, 5], label="Ψ_y [rad]")
        ax_n.set(ylabel="Ψ [rad]", xlabel="t [s]", title="adaptive regulator")
        twin = ax_n.twinx()
        twin.plot(t_reg, reg[:, 7], color="tab:gray", ls="--", label="|Ŵ_x|")
        twin.plot(t_reg, reg[:, 8], color="tab:olive", ls="--", label="|Ŵ_y|")
        twin.set(ylabel="weight norm")
        ax_n.legend(fontsize=8, loc="upper left")
        twin.legend(fontsize=8, loc="lower left")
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
    ax_y.set(ylabel="lateral velocity [m/s]", xlabel="" if adaptive else "t [s]")
    ax_x.legend(fontsize=8, loc="lower right", ncol=2)
    lo = min(np.min(v_step) if len(v_step) else target, target)
    hi = max(np.max(v_step) if len(v_step) else target, target)
    ax_x.set_ylim(min(lo - 0.05, -0.02), hi + 0.08)
    save_figure(fig, path)
