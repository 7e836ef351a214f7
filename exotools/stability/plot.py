"""The figure of a library's stability records: the largest multiplier against velocity, and
every multiplier in the complex plane against the unit circle."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from exotools.errors import ExotoolsError


def loop_label(loop: dict) -> str:
    """A legend entry for one closed loop."""
    regulator = "no regulator" if loop["regulator"] == "none" else f"{loop['regulator']} regulator"
    plant = loop["plant"]
    for section, table in sorted(loop["plant_overrides"].items()):
        plant += "".join(f", {section}.{k} = {v}" for k, v in sorted(table.items()))
    return f"{plant}, {regulator}, {loop['time_step_s'] * 1e3:g} ms"


def plot_stability(library, path: Path) -> None:
    """Write the figure of every stability record of `library` to `path` (atomically)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from exotools.gait.plot import save_figure

    loops: dict[str, list[tuple[float, dict]]] = {}
    for gait in library.gaits:
        for record in gait.stability:
            loops.setdefault(loop_label(record["loop"]), []).append((gait.velocity, record))
    if not loops:
        raise ExotoolsError(
            "the library holds no stability records (compute them with `exotools gait stability`)"
        )
    fig, (left, right) = plt.subplots(1, 2, figsize=(12, 4.8))
    markers = "osD^v<>"
    top = 1.05
    for k, (label, rows) in enumerate(sorted(loops.items())):
        marker = markers[k % len(markers)]
        periodic = [(v, r) for v, r in rows if r["status"] == "periodic"]
        falls = [v for v, r in rows if r["status"] == "falls"]
        if periodic:
            v = [x for x, _ in periodic]
            m = [r["largest_modulus"] for _, r in periodic]
            e = [r.get("accuracy") or 0.0 for _, r in periodic]
            top = max(top, 1.1 * max(m))
            line = left.errorbar(v, m, yerr=e, marker=marker, capsize=3, label=label)
            color = line[0].get_color()
            for _, r in periodic:
                z = np.array(r["multipliers"])
                right.scatter(z[:, 0], z[:, 1], s=12, marker=marker, color=color, alpha=0.6)
        else:
            color = f"C{k}"
            left.plot([], [], marker=marker, color=color, label=label)
        if falls:
            left.scatter(falls, [top * 0.97] * len(falls), marker="x", s=60, color=color)
    left.axhline(1.0, color="0.3", lw=1, ls="--")
    left.text(left.get_xlim()[0], 1.0, " |λ| = 1", va="bottom", fontsize=8, color="0.3")
    left.set_ylim(0.0, top)
    left.set_xlabel("gait velocity (m/s)")
    left.set_ylabel("largest |multiplier| per stride")
    left.set_title("Return-map stability (× at the top: falls, no orbit)")
    left.legend(fontsize=8)
    circle = np.linspace(0.0, 2 * np.pi, 200)
    right.plot(np.cos(circle), np.sin(circle), color="0.3", lw=1, ls="--")
    right.set_aspect("equal")
    right.set_xlabel("Re λ")
    right.set_ylabel("Im λ")
    right.set_title("Every multiplier, every gait")
    fig.tight_layout()
    save_figure(fig, path)
