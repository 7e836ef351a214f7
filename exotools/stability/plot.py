"""The figure of a library's stability records: the largest multiplier against velocity, and
every multiplier's modulus, both on log axes against |λ| = 1."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from exotools.errors import ExotoolsError
from exotools.gait.stability_record import orbit_status, settled

#: where a loop that falls is drawn (above |λ| = 1, on the log axis)
FALLS_AT = 3.0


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
    for k, (label, rows) in enumerate(sorted(loops.items())):
        marker, color = markers[k % len(markers)], f"C{k}"
        periodic = [(v, r) for v, r in rows if settled(r)]
        unsettled = [(v, r) for v, r in rows if orbit_status(r) == "wanders"]
        falls = [v for v, r in rows if r["status"] == "falls"]
        left.plot([], [], marker=marker, color=color, label=label)
        if periodic:
            m = np.array([r["largest_modulus"] for _, r in periodic])
            e = np.array([r.get("accuracy") or 0.0 for _, r in periodic])
            # on a log axis an error bar cannot reach 0: its lower end stops at a tenth
            left.errorbar(
                [v for v, _ in periodic],
                m,
                yerr=[np.minimum(e, 0.9 * m), e],
                marker=marker,
                color=color,
                capsize=3,
            )
            for v, r in periodic:  # every multiplier's modulus, a strip per gait and loop
                moduli = np.hypot(*np.array(r["multipliers"]).T)
                x = np.full(len(moduli), v + 0.002 * (k - 1))
                right.scatter(x, np.maximum(moduli, 1e-8), s=10, marker=marker, color=color)
        if unsettled:
            left.scatter(
                [v for v, _ in unsettled],
                [min(r["largest_modulus"], FALLS_AT) for _, r in unsettled],
                marker=marker,
                s=60,
                facecolors="none",
                edgecolors=color,
            )
        if falls:
            left.scatter(falls, [FALLS_AT] * len(falls), marker="x", s=60, color=color)
    left.axhline(1.0, color="0.3", lw=1, ls="--")
    left.set_yscale("log")
    left.set_ylim(top=3 * FALLS_AT)
    left.text(
        0.01,
        1.0,
        " |λ| = 1",
        va="bottom",
        fontsize=8,
        color="0.3",
        transform=left.get_yaxis_transform(),
    )
    left.text(
        0.01,
        FALLS_AT,
        " falls",
        va="bottom",
        fontsize=8,
        color="0.3",
        transform=left.get_yaxis_transform(),
    )
    left.set_xlabel("gait velocity (m/s)")
    left.set_ylabel("largest |multiplier| per stride")
    left.set_title("Return-map stability (×: falls; hollow: wanders, not settled)", fontsize=10)
    left.legend(fontsize=8)
    right.axhline(1.0, color="0.3", lw=1, ls="--")
    right.set_yscale("log")
    right.set_xlabel("gait velocity (m/s)")
    right.set_ylabel("|multiplier| (below 1e-8 drawn at 1e-8)")
    right.set_title("Every multiplier of the settled gaits", fontsize=10)
    fig.tight_layout()
    save_figure(fig, path)
