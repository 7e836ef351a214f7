"""The deficit test bed's table: what each forward regulator removes of a real speed deficit.

A scenario with a deficit is one whose run without a forward regulator ("lateral") walks
slower than the target: the 1.75 m patient's gaits walked by a shorter patient's model. Per
seed, the deficit is that run's error over a window that ends 20 s after the forward
regulator's switch-on; a forward regulator's share removed is 1 − its own error over the same
window and seed / the deficit. The criteria are read from a file written before the runs
(studies/deficit_claims.toml).

    python -m exotools.studies.deficit --criteria studies/deficit_claims.toml \
        --nominal results/speeds --out results/deficit results/deficit_paper results/deficit_extended
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from exotools.atomic import atomic_write_text
from exotools.errors import ExotoolsError
from exotools.provenance import strict_json
from exotools.studies.running import load_results
from exotools.typed_config import build, read_toml

#: the run without a forward regulator every share is taken against
BASELINE = "lateral"
FORWARD_REGULATORS = ("foot-placement", "adaptive")


@dataclass(frozen=True)
class Window:
    """The steps that end in (end_s − length_s, end_s]."""

    end_s: float
    length_s: float


@dataclass(frozen=True)
class PaperCriteria:
    """No new falls; on the nominal model no |error| worse than the baseline's by more."""

    worse_by_at_most_m_s: float


@dataclass(frozen=True)
class ExtendedCriteria:
    """Each forward regulator removes at least this share and does not fall."""

    removes_at_least: float


@dataclass(frozen=True)
class DeficitCriteria:
    """Everything in the criteria file."""

    window: Window
    paper: PaperCriteria
    extended: ExtendedCriteria


def load_criteria(path: str | Path) -> DeficitCriteria:
    """The criteria file, typed and checked."""
    try:
        return build(DeficitCriteria, read_toml(path, "deficit criteria"))
    except ExotoolsError as e:
        raise ExotoolsError(f"deficit criteria {path}: {e}") from None


def window_error(run: dict, window: Window) -> float | None:
    """The target minus the mean step velocity over the steps ending in the window (the
    stride averages' mean, an even number of steps apart); None if it fell before its end or
    has no step there."""
    if run["summary"]["fell"]:
        return None
    t, v = np.asarray(run["t_step"], float), np.asarray(run["v_step"], float)
    inside = (t > window.end_s - window.length_s) & (t <= window.end_s)
    if not np.any(inside):
        return None
    return float(run["case"]["velocity"] - np.mean(v[inside]))


def _key(run: dict) -> tuple:
    case = run["case"]
    return (case.get("profile", "paper"), case.get("patient_height_m"), case["seed"])


def rows(records: list[dict], window: Window) -> list[dict]:
    """One row per profile, scenario and forward regulator over its seeds."""
    baselines = {_key(r): r for r in records if r["case"]["regulator"] == BASELINE}
    table: dict[tuple, dict] = {}
    for r in records:
        regulator = r["case"]["regulator"]
        if regulator not in FORWARD_REGULATORS:
            continue
        profile, height, seed = _key(r)
        base = baselines.get((profile, height, seed))
        if base is None:
            raise ExotoolsError(f"{r['case']['name']}: no {BASELINE!r} run on the same seed")
        row = table.setdefault(
            (profile, height, regulator),
            {
                "profile": profile,
                "patient_height_m": height,
                "regulator": regulator,
                "seeds": [],
                "deficit": [],
                "error": [],
                "share_removed": [],
                "baseline_fell": [],
                "fell": [],
                "last_10_error": [],
            },
        )
        deficit, error = window_error(base, window), window_error(r, window)
        row["seeds"].append(seed)
        row["deficit"].append(deficit)
        row["error"].append(error)
        row["baseline_fell"].append(base["summary"]["fell"])
        row["fell"].append(r["summary"]["fell"])
        row["last_10_error"].append(None if r["summary"]["fell"] else _last_error(r))
        share = None
        if deficit is not None and error is not None and deficit != 0.0:
            share = 1.0 - error / deficit
        row["share_removed"].append(share)
    return [table[k] for k in sorted(table, key=lambda k: (k[0], k[1] or 0.0, k[2]))]


def _last_error(run: dict) -> float:
    return float(run["summary"]["steady_state_error"])


def nominal_check(records: list[dict], criteria: DeficitCriteria) -> list[dict]:
    """Per forward regulator of the nominal speeds study at 0.15 m/s: the largest, over the
    seeds, of |its error| − |the baseline's| (last 10 steps), and the criterion's verdict."""

    def of(regulator):
        return {
            r["case"]["seed"]: r
            for r in records
            if r["case"]["regulator"] == regulator and r["case"]["velocity"] == 0.15
        }

    base = of(BASELINE)
    out = []
    for regulator in FORWARD_REGULATORS:
        worse = []
        for seed, r in sorted(of(regulator).items()):
            b = base.get(seed)
            if b is None or r["summary"]["fell"] or b["summary"]["fell"]:
                worse.append(None)
                continue
            worse.append(abs(_last_error(r)) - abs(_last_error(b)))
        known = [w for w in worse if w is not None]
        out.append(
            {
                "regulator": regulator,
                "worse_by": worse,
                "holds": bool(known)
                and len(known) == len(worse)
                and max(known) <= criteria.paper.worse_by_at_most_m_s,
            }
        )
    return out


def verdict(row: dict, criteria: DeficitCriteria) -> str:
    """The criterion of the row's profile, judged."""
    new_falls = sum(f and not b for f, b in zip(row["fell"], row["baseline_fell"], strict=True))
    if row["profile"] == "paper":
        return "holds" if new_falls == 0 else f"fails: {new_falls} new fall(s)"
    shares = row["share_removed"]
    if any(row["fell"]):
        return f"fails: {sum(row['fell'])} fall(s)"
    if any(s is None or s < criteria.extended.removes_at_least for s in shares):
        return f"fails: removes less than {criteria.extended.removes_at_least:.0%} on some seed"
    return "holds"


def mean_and_range(values: list, fmt: str) -> str:
    """The known values as their mean and range, "mean (min to max)", each formatted with
    `fmt`; a dash with none."""
    known = [v for v in values if v is not None]
    if not known:
        return "–"
    mean = format(float(np.mean(known)), fmt)
    lo, hi = format(min(known), fmt), format(max(known), fmt)
    return mean if len(known) == 1 else f"{mean} ({lo} to {hi})"


def markdown(table: list[dict], nominal: list[dict], criteria: DeficitCriteria) -> str:
    """The test bed's page."""
    w = criteria.window
    lines = [
        "# Deficit test bed: what each forward regulator removes of a real speed error",
        "",
        "Baseline error: the target minus the mean step velocity over the steps ending in "
        f"({w.end_s - w.length_s:g}, {w.end_s:g}] s of the run with no forward regulator "
        f"(`{BASELINE}`), per seed: positive a deficit (too slow), negative an excess (too "
        "fast). Share removed: 1 − the regulator's error over the same window and seed / the "
        "baseline error, of either sign. Means over the seeds that walked, with their range; "
        "falls count every seed. Criteria (`studies/deficit_claims.toml`, written before the "
        "runs): paper profile, no forward regulator falls where the baseline walks; extended "
        f"profile, each removes at least {criteria.extended.removes_at_least:.0%} and does not "
        "fall.",
        "",
        "| profile | patient height [m] | regulator | seeds | falls (baseline) | baseline error [m/s] "
        "| error [m/s] | share removed | error, last 10 steps at 50 s [m/s] | criterion |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for row in table:
        lines.append(
            f"| {row['profile']} | {row['patient_height_m']:g} | {row['regulator']} | "
            f"{len(row['seeds'])} | {sum(row['fell'])} ({sum(row['baseline_fell'])}) | "
            f"{mean_and_range(row['deficit'], '+.4f')} | {mean_and_range(row['error'], '+.4f')} | "
            f"{mean_and_range(row['share_removed'], '.0%')} | {mean_and_range(row['last_10_error'], '+.4f')} "
            f"| {verdict(row, criteria)} |"
        )
    if nominal:
        lines += [
            "",
            "On the nominal model (the speeds study, 0.15 m/s, last 10 steps): |error| minus the "
            f"baseline's, per seed; the paper profile's criterion is at most "
            f"{criteria.paper.worse_by_at_most_m_s:g} m/s.",
            "",
            "| regulator | worse by [m/s], per seed | criterion |",
            "|---|---|---|",
        ]
        for n in nominal:
            worse = ", ".join("fell" if w is None else f"{w:+.4f}" for w in n["worse_by"])
            lines.append(f"| {n['regulator']} | {worse} | {'holds' if n['holds'] else 'fails'} |")
    return "\n".join(lines) + "\n"


def figure(table: list[dict], path: Path) -> None:
    """Share removed per scenario, one panel per profile (the paper's first), a bar per
    regulator (the mean over the seeds that walk, each seed a dot), the falls written in."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    profiles = sorted({r["profile"] for r in table}, key=lambda p: (p != "paper", p))
    fig, axes = plt.subplots(1, len(profiles), figsize=(5 * len(profiles), 3.6), squeeze=False)
    for ax, profile in zip(axes[0], profiles, strict=True):
        rows_ = [r for r in table if r["profile"] == profile]
        heights = sorted({r["patient_height_m"] for r in rows_})
        for j, regulator in enumerate(FORWARD_REGULATORS):
            for i, h in enumerate(heights):
                row = next(
                    (
                        r
                        for r in rows_
                        if r["patient_height_m"] == h and r["regulator"] == regulator
                    ),
                    None,
                )
                if row is None:
                    continue
                shares = [s for s in row["share_removed"] if s is not None]
                x = i + (j - 0.5) * 0.35
                ax.bar(
                    x,
                    np.mean(shares) if shares else 0.0,
                    0.35,
                    color=f"C{j}",
                    label=regulator if i == 0 else None,
                )
                ax.plot([x] * len(shares), shares, "k.", ms=4)
                if sum(row["fell"]):
                    ax.annotate(
                        f"{sum(row['fell'])}/{len(row['fell'])}\nfell",
                        (x, 0.02),
                        xycoords=("data", "axes fraction"),
                        ha="center",
                        va="bottom",
                        fontsize=7,
                    )
        ax.axhline(0.0, color="k", lw=0.8)
        ax.set_xticks(range(len(heights)), [f"{h:g} m" for h in heights])
        ax.set_xlabel("simulated patient's height (gaits of the 1.75 m patient)")
        ax.set_ylabel("share of the baseline's error removed (35-40 s)")
        ax.set_title(f"{profile} profile")
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    """Write deficit.md, deficit.json and deficit.png from the test bed's study folders."""
    parser = argparse.ArgumentParser(prog="python -m exotools.studies.deficit")
    parser.add_argument("folders", nargs="+", type=Path, help="the test bed's study folders")
    parser.add_argument("--criteria", type=Path, required=True)
    parser.add_argument("--nominal", type=Path, help="the speeds study's folder")
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args(argv)
    try:
        criteria = load_criteria(args.criteria)
        records = [r for folder in args.folders for r in load_results(folder)]
        table = rows(records, criteria.window)
        nominal = nominal_check(load_results(args.nominal), criteria) if args.nominal else []
    except ExotoolsError as e:
        parser.exit(2, f"error: {e}\n")
    args.out.mkdir(parents=True, exist_ok=True)
    for row in table:
        row["criterion"] = verdict(row, criteria)
    atomic_write_text(args.out / "deficit.md", markdown(table, nominal, criteria))
    atomic_write_text(
        args.out / "deficit.json", strict_json({"rows": table, "nominal": nominal}) + "\n"
    )
    figure(table, args.out / "deficit.png")
    print(f"wrote {args.out / 'deficit.md'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
