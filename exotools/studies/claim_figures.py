"""One figure per claim, in the paper's own layout: the forward speed against time, one curve
per regulator, one panel per condition the claim names (docs/reproduction.md)."""

from __future__ import annotations

import re
from pathlib import Path

from exotools.figure_files import save_figure
from exotools.studies.figures import draw_velocity_groups
from exotools.studies.running import load_results
from exotools.studies.tables import groups

#: the regulators in the order of the paper's legends, and how the figures name them
REGULATORS = {
    "none": "no regulator",
    "lateral": "lateral only (no forward regulator)",
    "foot-placement": "heuristic",
    "adaptive": "adaptive",
}


def condition(group: str, regulator: str) -> str:
    """A case group's name without its regulator: what the regulators are compared under
    ("0.15 m/s, adaptive, pelvis COM +0.1 m" -> "0.15 m/s, pelvis COM +0.1 m")."""
    return ", ".join(part for part in group.split(", ") if part != regulator)


def _group(record: dict) -> str:
    return record["case"].get("group", record["case"]["name"])


def slug(text: str) -> str:
    """A file stem from a claim's text: lower-case words joined by dashes."""
    return re.sub(r"[^a-z0-9]+", "-", text.lower()).strip("-")[:60]


def claim_figure(title: str, case_groups: list[str], records: list[dict]):
    """The figure of a claim whose cases (and baselines) are `case_groups`, from its study's
    result records: a panel per condition, every regulator the study ran under it."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ran = [r for r in records if r["ok"]]
    regulator_of = {_group(r): r["case"]["regulator"] for r in records}
    conditions = list(dict.fromkeys(condition(g, regulator_of.get(g, "")) for g in case_groups))
    fig, axes = plt.subplots(
        len(conditions), 1, figsize=(9, 3.2 * len(conditions)), squeeze=False, sharex=True,
        constrained_layout=True,
    )  # fmt: skip
    for ax, wanted in zip(axes[:, 0], conditions, strict=True):
        grouped = groups([r for r in ran if condition(_group(r), r["case"]["regulator"]) == wanted])
        order = list(REGULATORS)
        grouped = dict(
            sorted(grouped.items(), key=lambda kv: order.index(kv[1][0]["case"]["regulator"]))
        )
        renamed = {REGULATORS[runs[0]["case"]["regulator"]]: runs for runs in grouped.values()}
        draw_velocity_groups(ax, renamed)
        ax.set(ylabel="forward velocity [m/s]", title=wanted)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7, loc="lower right")
    axes[-1, 0].set_xlabel("t [s]")
    fig.suptitle(title, fontsize=10)
    return fig


def write_claim_figures(claims: list, results_dir: Path, suffix: str) -> dict[str, Path]:
    """Each claim's figure on the studies named with `suffix`, as PNG and SVG under
    results/claim_figures/<ground>/; the claims whose study has no results are left out.
    Returns the PNG of each claim's text."""
    ground = suffix.lstrip("_") or "device"
    out_dir = results_dir / "claim_figures" / ground
    out_dir.mkdir(parents=True, exist_ok=True)
    cache: dict[str, list[dict]] = {}
    written = {}
    import matplotlib.pyplot as plt

    for claim in claims:
        study = claim.study + suffix
        if not (results_dir / study / "results.json").exists():
            continue
        if study not in cache:
            cache[study] = load_results(results_dir / study)
        cases = list(claim.cases) + list(claim.baseline_cases)
        fig = claim_figure(f"{claim.text} — {study}", cases, cache[study])
        stem = slug(claim.text)
        save_figure(fig, out_dir, stem)
        plt.close(fig)
        written[claim.text] = out_dir / f"{stem}.png"
    return written
