"""Figures of one gait: joint angles with their Bezier curves, torques against limits, sole
wrenches and centres of pressure inside the sole, and the swing height against its profile."""

from __future__ import annotations

import io
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from exotools.atomic import atomic_write_bytes
from exotools.constants import JOINT_ROLES, SIDES
from exotools.gait.bezier import evaluate
from exotools.gait.check import LibraryChecker
from exotools.gait.gait_types import Gait
from exotools.gait.library import GaitLibrary
from exotools.gait.swing_profile import swing_ceiling, swing_floor


def save_figure(fig, path: Path) -> None:
    """Save a figure atomically, in the format its extension names."""
    buffer = io.BytesIO()
    fig.savefig(buffer, format=path.suffix.lstrip(".") or "png", dpi=120)
    plt.close(fig)
    atomic_write_bytes(path, buffer.getvalue())


def _domain_edges(ax, gait: Gait) -> None:
    t = 0.0
    for d in gait.domains:
        if len(d.stance) == 2:
            ax.axvspan(t, t + d.duration, color="0.92", zorder=0)
        t += d.duration


def plot_gait(library: GaitLibrary, gait: Gait, path: Path) -> None:
    """Write the six-panel figure of `gait` to `path`."""
    checker = LibraryChecker(library)  # the embedded model and its column order
    names = library.joint_names
    effort = checker.model.effortLimit[checker.vi]
    X, Y = library.contact.sole_half_length, library.contact.sole_half_width
    fig, axes = plt.subplots(2, 3, figsize=(16, 8.5), constrained_layout=True)
    fig.suptitle(
        f"Gait at {gait.velocity:.3f} m/s: period {gait.period:.2f} s, "
        f"step {gait.step_length:.3f} m (grey: double support)"
    )
    colors = plt.cm.tab10(np.arange(6))
    for col, side in enumerate(SIDES):
        ax = axes[0, col]
        _domain_edges(ax, gait)
        for j, role in enumerate(JOINT_ROLES):
            idx = names.index(f"{side}_{role}")
            for d in gait.domains:
                t = np.asarray(d.knots["t"])
                tau = np.linspace(0, 1, 50)
                ax.plot(
                    t[0] + tau * d.duration,
                    np.degrees(evaluate(d.bezier, tau)[:, idx]),
                    color=colors[j],
                )
                ax.plot(
                    t, np.degrees(np.asarray(d.knots["q"])[:, 7 + idx]), "o", ms=3, color=colors[j]
                )
            ax.plot([], [], "-o", ms=3, color=colors[j], label=role)
        ax.set(
            title=f"{side} leg: Bezier (lines) and knots (dots)",
            xlabel="t [s]",
            ylabel="angle [deg]",
        )
        ax.legend(fontsize=7, ncol=2)
    ax = axes[0, 2]
    _domain_edges(ax, gait)
    for j in range(len(names)):
        t = np.concatenate([d.knots["t"] for d in gait.domains])
        u = np.concatenate([np.asarray(d.knots["u"])[:, j] for d in gait.domains])
        ax.plot(t, u / effort[j], color=colors[j % 6], ls="-" if j < 6 else "--", lw=1)
    ax.axhline(1, color="k", lw=0.8)
    ax.axhline(-1, color="k", lw=0.8)
    ax.set(title="torque / limit (solid left, dashed right)", xlabel="t [s]", ylim=(-1.1, 1.1))
    ax = axes[1, 0]
    _domain_edges(ax, gait)
    for side, color in (("left", "tab:blue"), ("right", "tab:red")):
        for d in gait.domains:
            if side in d.stance:
                ax.plot(
                    d.knots["t"], np.asarray(d.knots["wrench"][side])[:, 2], "-o", ms=3, color=color
                )
        ax.plot([], [], color=color, label=f"{side} sole")
    ax.axhline(checker.weight, color="k", lw=0.8, ls=":", label="body weight")
    ax.set(title="normal force of each sole", xlabel="t [s]", ylabel="fz [N]")
    ax.legend(fontsize=8)
    ax = axes[1, 1]
    ax.add_patch(plt.Rectangle((-X, -Y), 2 * X, 2 * Y, fill=False, lw=1.5, color="k"))
    for side, color in (("left", "tab:blue"), ("right", "tab:red")):
        cop = []
        for d in gait.domains:
            if side in d.stance:
                w = np.asarray(d.knots["wrench"][side])
                loaded = w[:, 2] > 1e-3 * checker.weight
                cop += list(
                    np.column_stack([-w[loaded, 4] / w[loaded, 2], w[loaded, 3] / w[loaded, 2]])
                )
        cop = np.array(cop)
        if len(cop):
            ax.plot(cop[:, 0], cop[:, 1], "o", ms=3, color=color, label=f"{side} sole")
    ax.set(
        title="centre of pressure in the sole frame", xlabel="x [m]", ylabel="y [m]", aspect="equal"
    )
    ax.set_xlim(-1.2 * X, 1.2 * X)
    ax.legend(fontsize=8)
    ax = axes[1, 2]
    swing = library.options.get("swing", {})
    dense = np.linspace(0.0, 1.0, 121)
    for d in gait.domains:
        if len(d.stance) != 1:
            continue
        side = "right" if d.stance[0] == "left" else "left"
        lowest = _lowest_swing_corner(checker, d, dense)
        tau = (np.asarray(d.knots["t"]) - d.knots["t"][0]) / d.duration
        (line,) = ax.plot(dense, lowest, "-", lw=1.2, label=f"{side} sole ({d.name})")
        ax.plot(tau, _lowest_swing_corner(checker, d, tau), "o", ms=3, color=line.get_color())
    if swing:
        ax.plot(
            dense,
            swing_floor(swing["min_height_peak_m"], dense),
            "k--",
            lw=1,
            label="h_min (corners)",
        )
        ax.plot(
            dense,
            swing_ceiling(swing["max_height_peak_m"], dense),
            "k:",
            lw=1,
            label="h_max (centre)",
        )
    ax.set(
        title="lowest swing-sole corner on the curves (dots: knots)",
        xlabel="phase τ of the single support",
        ylabel="z [m]",
    )
    ax.legend(fontsize=8)
    save_figure(fig, path)


def _lowest_swing_corner(checker: LibraryChecker, domain, tau: np.ndarray) -> np.ndarray:
    """Height of the swing sole's lowest corner along a single support's Bezier curves, in
    the frame of the (flat) stance sole: what the clearance h_min bounds."""
    return np.array([np.min(p[:, 2]) for p in checker.other_sole_on_curves(domain, tau)])


def plot_variant_loads(
    libraries: list[tuple[str, list]], half_length: float, half_width: float, margins, path: Path
) -> None:
    """One row per library (label, its VariantLoads at one speed): the centre of pressure along
    and across the stance sole, and the drives' peak share of their limits, per model, through
    the single supports (solid: left stance, dotted: right). `margins[i]` is library i's CoP
    margin, drawn inside the sole's edge."""
    rows = len(libraries)
    fig, axes = plt.subplots(rows, 3, figsize=(16, 3.6 * rows + 0.6), squeeze=False)
    names = [load.name for load in libraries[0][1]]
    colors = dict(zip(names, plt.cm.tab10(np.arange(len(names))), strict=True))
    for row, ((label, loads), margin) in enumerate(zip(libraries, margins, strict=True)):
        for col, (what, edge, title) in enumerate(
            (
                ("cop_forward", half_length, "CoP along the sole [m]"),
                ("cop_outward", half_width, "CoP across the sole, + outward [m]"),
                ("effort_share", None, "peak |u| / limit over the drives"),
            )
        ):
            ax = axes[row, col]
            for load in loads:
                for side, style in (("left", "-"), ("right", ":")):
                    on = load.stance == side
                    ax.plot(
                        load.phase[on],
                        getattr(load, what)[on],
                        style,
                        color=colors[load.name],
                        lw=1.3,
                        label=load.name if side == "left" else None,
                    )
            if edge is None:
                ax.axhline(1.0, color="k", lw=0.8)
            else:
                for sign in (-1, 1):
                    ax.axhline(sign * edge, color="k", lw=1.2)
                    ax.axhline(sign * (edge - margin), color="k", lw=0.8, ls="--")
            ax.set(title=f"{label}: {title}", xlabel="phase τ of the single support")
        axes[row, 0].legend(fontsize=7, ncol=2)
    fig.suptitle(
        "Each model's single support on the same motion (solid: sole edge, dashed: CoP margin)"
    )
    fig.tight_layout()
    save_figure(fig, path)
