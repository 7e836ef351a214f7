"""The crosscheck's page and figures: the sliding block, the sole landings and the gaits'
replays, each simulator beside the others."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

SIMULATORS = {
    "jiminy_spring_damper": "Jiminy spring_damper (the paper's)",
    "jiminy_constraint": "Jiminy constraint (Coulomb)",
    "drake_sap": "Drake SAP (the device)",
    "drake_sap_own_servo": "Drake SAP, the device's own servo",
    "drake_paper_ground": "Drake, the paper's ground (Jiminy's law)",
}
COLOURS = {
    "jiminy_spring_damper": "tab:orange",
    "jiminy_constraint": "tab:green",
    "drake_sap": "tab:blue",
    "drake_sap_own_servo": "tab:purple",
    "drake_paper_ground": "tab:red",
}
#: what the paper's ground is held to against Jiminy's spring_damper: (run kind, measure,
#: the largest relative difference)
AGREEMENT = (
    ("slide", "slip_m_s", 0.05),
    ("land", "peak_over_weight", 0.10),
    ("land", "rebounds", 0.10),
    ("land", "settle_s", 0.10),
    ("walk", "speed_m_s", 0.02),
    ("walk", "slip_per_stance_mm", 0.20),
)


def _cell(x, fmt: str = "{:.3f}") -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "—"
    return fmt.format(x)


def _runs(record: dict, kind: str) -> dict[str, list[dict]]:
    out: dict[str, list[dict]] = {}
    for r in record["runs"]:
        if r["kind"] == kind:
            out.setdefault(r["simulator"], []).append(r)
    return {s: sorted(rs, key=lambda r: r["value"]) for s, rs in out.items()}


def paper_ground_agreement(record: dict) -> list[dict]:
    """Each measure of the paper's ground beside Jiminy's spring_damper on the same run (kind
    and value): both figures, their relative difference and whether it is within `AGREEMENT`'s
    bound. A fall on either side is a miss."""
    runs = {
        (r["simulator"], r["kind"], r["value"]): r
        for r in record["runs"]
        if r["simulator"] in ("jiminy_spring_damper", "drake_paper_ground")
    }
    rows = []
    for kind, measure, bound in AGREEMENT:
        for (sim, k, value), jiminy in sorted(runs.items(), key=lambda kv: kv[0][2]):
            drake = runs.get(("drake_paper_ground", k, value))
            if sim != "jiminy_spring_damper" or k != kind or drake is None:
                continue
            a, b = jiminy.get(measure), drake.get(measure)
            fell = kind == "walk" and (
                jiminy["fell_at_s"] is not None or drake["fell_at_s"] is not None
            )
            difference = (
                math.nan if fell or a is None or b is None else abs(b - a) / max(abs(a), 1e-12)
            )
            rows.append(
                {
                    "kind": kind,
                    "value": value,
                    "measure": measure,
                    "jiminy": a,
                    "drake": b,
                    "difference": difference,
                    "bound": bound,
                    "within": bool(difference <= bound),
                }
            )
    return rows


def page(record: dict) -> str:
    """The results as Markdown."""
    terms = record["terms"]
    lines = [
        f"# Jiminy beside Drake on library `{record['library']}`",
        "",
        "The same model, the same four contact points per sole (each a spring of "
        f"{record['contact']['stiffness_n_m']:g} N/m and a damper of "
        f"{record['contact']['damping_n_s_m']:g} N·s/m, models/plant.toml; one friction "
        f"coefficient {record['friction']:g} everywhere), the same drive losses, "
        f"the same clock PD (Kp {terms['servo']['kp']:g}, Kd {terms['servo']['kd']:g} on every "
        "joint, computed every 1 ms, no feedforward, no regulator). Jiminy: "
        f"{record['ran_with']['jiminy']}; Drake {record['ran_with']['versions'].get('drake')}. "
        "The rows \"the device's own servo\" run Drake with the device's servo instead "
        "(controllers/gains.toml: implicit in the plant, which Jiminy's explicit PD cannot "
        "hold), the same clock switching.",
        "",
        "## The sliding block",
        "",
        f"A {terms['block']['mass_kg']:g} kg box on its four bottom corners, pushed sideways at "
        "a share of its weight from 0.5 s: its slip speed over the last 1.5 s (m/s). Coulomb "
        f"friction holds it below μ = {record['friction']:g}.",
        "",
    ]
    slides = _runs(record, "slide")
    ratios = sorted({r["value"] for rs in slides.values() for r in rs})
    lines += [
        "| simulator | " + " | ".join(f"push {r:g} W" for r in ratios) + " |",
        "|---|" + "---|" * len(ratios),
    ]
    for sim, rs in slides.items():
        by = {r["value"]: r for r in rs}
        lines.append(
            f"| {SIMULATORS.get(sim, sim)} | "
            + " | ".join(_cell(by[x]["slip_m_s"], "{:.3g}") if x in by else "—" for x in ratios)
            + " |"
        )
    land = record["landing"]
    lines += [
        "",
        "## A sole's landing",
        "",
        f"One sole-sized block of the robot's {land['mass_kg']:.1f} kg lands on the sole's four "
        f"contact points at {land['speed_m_s']:g} m/s (the gaits' touchdown-speed bound), flat "
        "and tilted about its long axis: from the first touch to half the weight, the peak, the "
        "rebounds (the load back under 2 % of the weight after first carrying half) and the "
        "time until it stays within 5 % of the weight (landing.png).",
        "",
        "| simulator | tilt (°) | half weight (s) | peak / W | rebounds | settled (s) |",
        "|---|---|---|---|---|---|",
    ]
    for sim, rs in _runs(record, "land").items():
        for r in rs:
            lines.append(
                f"| {SIMULATORS.get(sim, sim)} | {r['value']:g} | {_cell(r['half_weight_s'])} | "
                f"{_cell(r['peak_over_weight'], '{:.2f}')} | {r['rebounds']} | "
                f"{_cell(r['settle_s'])} |"
            )
    lines += [
        "",
        "## The gaits under the clock PD",
        "",
        f"Each gait from its orbit for {terms['walk']['cycles']} cycles: the mean speed of its "
        "cycles after the first, the fall (the closed loop's rule), each stance's sole slip "
        "(travel while carrying over 20 % of the weight, the median) and the sole's mean speed "
        "then, and the double supports' weight transfer (the leading sole's share at the end, "
        "the time until it carries half, the share of the double support with a sole under 2 %).",
        "",
        "| v (m/s) | simulator | speed (m/s) | fell at (s) | slip per stance (mm) | "
        "slip speed (mm/s) | lead share at DS end | half weight (s) | DS unloaded |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    walks = _runs(record, "walk")
    speeds = sorted({r["value"] for rs in walks.values() for r in rs})
    for v in speeds:
        for sim in SIMULATORS:
            r = next((r for r in walks.get(sim, []) if r["value"] == v), None)
            if r is None:
                continue
            lines.append(
                f"| {v:g} | {SIMULATORS[sim]} | {_cell(r['speed_m_s'], '{:.4f}')} | "
                f"{_cell(r['fell_at_s'], '{:.2f}')} | {_cell(r['slip_per_stance_mm'], '{:.1f}')} | "
                f"{_cell(r['slip_speed_loaded_mm_s'], '{:.1f}')} | "
                f"{_cell(r['leading_share_at_double_support_end'], '{:.2f}')} | "
                f"{_cell(r['half_weight_s'])} | "
                f"{_cell(r['double_support_unloaded_share'], '{:.0%}')} |"
            )
    lines += ["", "Per simulator, over the gaits replayed:", ""]
    for sim, rs in walks.items():
        walked = [r for r in rs if r["fell_at_s"] is None]
        ratio = [r["speed_m_s"] / r["value"] for r in walked]
        slip = [r["slip_speed_loaded_mm_s"] for r in walked]
        lines.append(
            f"- {SIMULATORS.get(sim, sim)}: walks {len(walked)} of {len(rs)}"
            + (
                f", at {min(ratio):.2f}–{max(ratio):.2f} of the gait's speed, the loaded soles "
                f"sliding at {min(slip):.1f}–{max(slip):.1f} mm/s"
                if walked
                else ""
            )
            + "."
        )
    lines += ["", "![each sole's load through a stride, every simulator](stride.png)", ""]
    rows = paper_ground_agreement(record)
    if rows:
        lines += [
            "## The paper's ground against Jiminy",
            "",
            "Drake on the paper's ground (exotools/simulation/paper_ground.py) beside Jiminy's "
            "spring_damper on each run above, and the largest relative difference it is held to.",
            "",
            "| run | measure | Jiminy | Drake, the paper's ground | difference | bound | within |",
            "|---|---|---|---|---|---|---|",
        ]
        for r in rows:
            lines.append(
                f"| {r['kind']} {r['value']:g} | {r['measure']} | {_cell(r['jiminy'], '{:.4g}')} "
                f"| {_cell(r['drake'], '{:.4g}')} | {_cell(r['difference'], '{:.1%}')} | "
                f"{r['bound']:.0%} | {'yes' if r['within'] else '**no**'} |"
            )
        lines += [
            "",
            f"{sum(r['within'] for r in rows)} of {len(rows)} within their bound.",
            "",
        ]
    return "\n".join(lines) + "\n"


def figures(record: dict, raw: Path, out: Path) -> None:
    """landing.png (each sole landing's load, every simulator), walks.png (speed per gait, slip
    per stance) and stride.png (each sole's load through one stride near 0.15 m/s)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    weight = record["weight_n"]
    lands = _runs(record, "land")
    tilts = sorted({r["value"] for rs in lands.values() for r in rs})
    fig, axes = plt.subplots(
        1, len(tilts), figsize=(5.5 * len(tilts), 3.6), sharey=True, constrained_layout=True
    )
    for ax, tilt in zip(np.atleast_1d(axes), tilts, strict=True):
        for sim, rs in lands.items():
            r = next(r for r in rs if r["value"] == tilt)
            with np.load(raw / r["file"], allow_pickle=False) as data:
                ax.plot(
                    1000 * data["t"],
                    data["load"] / weight,
                    lw=1.2,
                    color=COLOURS.get(sim),
                    label=SIMULATORS.get(sim, sim),
                )
        ax.axhline(1.0, color="0.5", lw=0.6, ls=":")
        ax.set(title=f"sole landing, tilt {tilt:g}°", xlabel="time [ms]")
    np.atleast_1d(axes)[0].set_ylabel("normal load / weight")
    np.atleast_1d(axes)[0].legend(fontsize=8)
    fig.savefig(out / "landing.png", dpi=110)
    plt.close(fig)

    walks = _runs(record, "walk")
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 3.8), constrained_layout=True)
    for sim, rs in walks.items():
        walked = [r for r in rs if r["fell_at_s"] is None]
        a1.plot(
            [r["value"] for r in walked],
            [r["speed_m_s"] for r in walked],
            "o-",
            color=COLOURS.get(sim),
            label=SIMULATORS.get(sim, sim),
        )
        # each fall on a strip below the speeds, one row per simulator
        fell = [r["value"] for r in rs if r["fell_at_s"] is not None]
        row = 0.03 - 0.008 * list(SIMULATORS).index(sim) if sim in SIMULATORS else 0.0
        a1.plot(fell, [row] * len(fell), "x", ms=8, mew=2, color=COLOURS.get(sim))
        walked = [r for r in rs if r["fell_at_s"] is None]
        a2.plot(
            [r["value"] for r in walked],
            [r["slip_per_stance_mm"] for r in walked],
            "o-",
            color=COLOURS.get(sim),
        )
    lo, hi = (
        min(r["value"] for rs in walks.values() for r in rs),
        max(r["value"] for rs in walks.values() for r in rs),
    )
    a1.plot([lo, hi], [lo, hi], color="0.5", lw=0.8, ls=":", label="the gait's speed")
    a1.set(
        xlabel="gait speed [m/s]",
        ylabel="walked speed [m/s]",
        title="speed under the clock PD (x below: fell)",
    )
    a1.legend(fontsize=8)
    a2.set(
        xlabel="gait speed [m/s]",
        ylabel="slip per stance [mm]",
        title="sole travel while loaded (the runs that walk)",
    )
    fig.savefig(out / "walks.png", dpi=110)
    plt.close(fig)

    # one stride of the gait nearest 0.15 m/s (the paper's speed): the third cycle, or the last
    # one before a fall
    speeds = sorted({r["value"] for rs in walks.values() for r in rs})
    v = min(speeds, key=lambda x: abs(x - 0.15))
    sims = [s for s in SIMULATORS if any(r["value"] == v for r in walks.get(s, []))]
    fig, axes = plt.subplots(
        len(sims), 1, figsize=(10, 2.3 * len(sims)), sharex=True, constrained_layout=True
    )
    for ax, sim in zip(np.atleast_1d(axes), sims, strict=True):
        r = next(r for r in walks[sim] if r["value"] == v)
        with np.load(raw / r["file"], allow_pickle=False) as data:
            t, load, period = data["t"], data["load"], float(data["period"])
        cycle = min(2, max(len(r["cycle_speeds_m_s"]) - 1, 0))
        window = (t >= cycle * period) & (t < (cycle + 1) * period)
        ax.plot(
            t[window] - cycle * period,
            load[window, 0] / weight,
            color="tab:blue",
            lw=1,
            label="left sole",
        )
        ax.plot(
            t[window] - cycle * period,
            load[window, 1] / weight,
            color="tab:red",
            lw=1,
            label="right sole",
        )
        fell = r["fell_at_s"]
        ax.set(ylim=(-0.05, 1.8), ylabel="load / weight")
        ax.set_title(
            f"{SIMULATORS[sim]}: {v:g} m/s, cycle {cycle + 1}"
            + (f" (fell at {fell:.1f} s)" if fell is not None else ""),
            fontsize=9,
        )
    np.atleast_1d(axes)[0].legend(fontsize=8, loc="upper right", ncol=2)
    np.atleast_1d(axes)[-1].set_xlabel("time in the stride [s]")
    fig.savefig(out / "stride.png", dpi=110)
    plt.close(fig)
