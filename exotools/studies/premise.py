"""The paper's premise measured: without a forward regulator, does the robot walk slower than
its gait? One row per ground and switching rule, one column per speed, from the runs of
studies/paper_ground_deficit.toml (each case named "V m/s, GROUND, RULE").

    python -m exotools.studies.premise results/paper_ground_deficit --out results/premise

The deficit is the target minus the mean step velocity over the last 10 steps (the summary's
steady-state error): positive when the robot walks slow, the paper's premise; negative when it
walks fast.
"""

from __future__ import annotations

import argparse
import re
from pathlib import Path

import numpy as np

from exotools.atomic import atomic_write_text
from exotools.errors import ExotoolsError
from exotools.provenance import strict_json
from exotools.studies.deficit import mean_and_range
from exotools.studies.running import load_results

_GROUP = re.compile(r"^(?P<v>[0-9.]+) m/s, (?P<setup>.+)$")


def rows(records: list[dict]) -> list[dict]:
    """Per (setup, speed): the seeds, which fell, each walking seed's deficit and walked
    speed, in the study's order."""
    out: dict[tuple[str, float], dict] = {}
    for run in records:
        group = run["case"].get("group") or run["case"]["name"]
        match = _GROUP.match(group)
        if not match:
            raise ExotoolsError(f"case {group!r} is not named 'V m/s, GROUND, RULE'")
        key = (match["setup"], float(match["v"]))
        row = out.setdefault(
            key,
            {
                "setup": key[0],
                "velocity": key[1],
                "seeds": [],
                "fell": [],
                "failed": [],
                "finer_step": [],
                "deficit": [],
                "walked": [],
            },
        )
        summary = run["summary"] if run.get("ok") else None
        # a run that raised (a simulator's error) is neither a fall nor a walk
        fell = summary is not None and bool(summary["fell"])
        row["seeds"].append(run["case"].get("seed"))
        row["fell"].append(fell)
        row["failed"].append(summary is None)
        # a run on an explicit ground that diverged and ran again at a finer plant step
        row["finer_step"].append(summary is not None and bool(summary.get("diverged_plant_steps")))
        walked = summary is not None and not fell
        row["deficit"].append(summary["steady_state_error"] if walked else None)
        row["walked"].append(summary["mean_velocity_last_10_steps"] if walked else None)
    return list(out.values())


def markdown(table: list[dict], source: str) -> str:
    """The premise's page: per setup and speed, the falls and the deficit over the seeds that
    walk (mean, with its range) and the walked speed as a share of the gait's."""
    speeds = sorted({r["velocity"] for r in table})
    setups = list(dict.fromkeys(r["setup"] for r in table))
    by = {(r["setup"], r["velocity"]): r for r in table}
    lines = [
        "# The paper's premise: the deficit without a forward regulator",
        "",
        f"From `{source}`: the lateral regulator alone, from rest, invariant EKF, the paper "
        "profile, 50 s. Deficit: the target minus the mean step velocity over the last 10 "
        "steps (m/s; positive: slower than the gait, the paper's premise). Per cell: falls of "
        "the seeds (and runs the simulator failed: neither a fall nor a walk; and runs that "
        "diverged at the control period's plant step and ran again at a finer one), the deficit's "
        "mean (and range) over the seeds that walked, and the walked speed's share of the "
        "gait's.",
        "",
        "| ground, switching | " + " | ".join(f"{v:g} m/s" for v in speeds) + " |",
        "|---|" + "---|" * len(speeds),
    ]
    for setup in setups:
        cells = []
        for v in speeds:
            row = by.get((setup, v))
            if row is None:
                cells.append("")
                continue
            walked = [w for w in row["walked"] if w is not None]
            share = f", {np.mean(walked) / v:.3f} of it" if walked else ""
            failed = f", {sum(row['failed'])} failed" if any(row["failed"]) else ""
            finer = row.get("finer_step", [])
            finer = f", {sum(finer)} at a finer plant step" if any(finer) else ""
            cells.append(
                f"{sum(row['fell'])}/{len(row['seeds'])} fall{failed}{finer}; "
                f"{mean_and_range(row['deficit'], '+.4f')}{share}"
            )
        lines.append(f"| {setup} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def figure(table: list[dict], path: Path) -> None:
    """The walked speed's share of the gait's against the gait's speed, one line per setup
    (each seed a dot, the falls as crosses at the bottom)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 4.5), constrained_layout=True)
    setups = list(dict.fromkeys(r["setup"] for r in table))
    for k, setup in enumerate(setups):
        rows_ = sorted((r for r in table if r["setup"] == setup), key=lambda r: r["velocity"])
        colour = f"C{k}"
        xs, means = [], []
        for r in rows_:
            walked = [w / r["velocity"] for w in r["walked"] if w is not None]
            ax.plot([r["velocity"]] * len(walked), walked, ".", color=colour, alpha=0.5)
            falls = sum(r["fell"])
            if falls:
                ax.plot(r["velocity"], 0.8 + 0.01 * k, "x", color=colour, ms=4 + falls)
            if walked:
                xs.append(r["velocity"])
                means.append(np.mean(walked))
        ax.plot(xs, means, "-", color=colour, label=setup)
    ax.axhline(1.0, color="0.4", lw=0.8, ls="--")
    ax.set(
        xlabel="gait speed [m/s]",
        ylabel="walked speed / gait speed (last 10 steps)",
        title="Without a forward regulator: the walked speed's share of the gait's "
        "(x: falls, size by count)",
    )
    ax.legend(fontsize=8)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("results", metavar="RESULTS_DIR", help="the study's published folder")
    parser.add_argument("--out", required=True, metavar="DIR")
    args = parser.parse_args(argv)
    try:
        table = rows(load_results(Path(args.results)))
    except ExotoolsError as e:
        raise SystemExit(f"error: {e}") from None
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out / "premise.md", markdown(table, args.results))
    atomic_write_text(out / "premise.json", strict_json(table))
    figure(table, out / "premise.png")
    print(f"wrote {out / 'premise.md'}, premise.json and premise.png")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
