"""What a regulator itself saw: its own error over the last steps and Ψ_x at the end, per run.

A study's results hold the walked speed (the summary's); the regulator's own view is in each
run's log (`regulator`: `controllers.foot_placement.RegulatorInfo`). This table puts both
side by side, so that an error that does not reach zero where the walk does shows:

    python -m exotools.studies.regulator_error out/error_measure --out results/regulator_error
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from exotools.atomic import atomic_write_text
from exotools.errors import ExotoolsError
from exotools.provenance import relative_path
from exotools.safe_read import MAX_RUN_LOG_BYTES, read_regular
from exotools.studies.deficit import mean_and_range
from exotools.studies.running import load_results
from exotools.studies.study_file import case_folder

#: steps of the regulator's own error averaged at the end of a run
LAST_STEPS = 10
#: the largest log read (bytes)


def regulator_view(log_path: Path) -> dict:
    """From a run's log: the mean of the regulator's own forward error e_x over its last
    `LAST_STEPS` measured steps, and Ψ_x and the step count at the log's end."""
    import io

    from controllers.foot_placement import RegulatorInfo

    data = read_regular(log_path, MAX_RUN_LOG_BYTES, "run log", ExotoolsError)
    with np.load(io.BytesIO(data), allow_pickle=False) as log:
        if "regulator" not in log:
            raise ExotoolsError(f"{log_path}: the run has no regulator log")
        info = np.asarray(log["regulator"], dtype=float)
    fields = RegulatorInfo.get_fields()
    if info.ndim != 2 or info.shape[1] != len(fields):
        raise ExotoolsError(f"{log_path}: a regulator log of {len(fields)} columns expected")
    column = {name: info[:, i] for i, name in enumerate(fields)}
    step = column["step"]
    # the error a step was regulated on, once per step: where the step count changes
    firsts = np.nonzero(np.diff(step, prepend=step[0] - 1) != 0)[0]
    per_step = column["e_x"][firsts][-LAST_STEPS:]
    return {
        "own_error_last_steps": float(np.mean(per_step)) if len(per_step) else None,
        "psi_x_end": float(column["psi_x"][-1]),
        "steps": int(step[-1]),
    }


def rows(folder: Path) -> list[dict]:
    """One row per run of the study in `folder` (its results.json and per-run logs)."""
    out = []
    for r in load_results(folder):
        s = r["summary"]
        case_dir = folder / case_folder(r["case"]["name"])
        view = regulator_view(case_dir / "log.npz")
        out.append(
            {
                "case": r["case"].get("group", r["case"]["name"]),
                "seed": r["case"].get("seed"),
                "fell_at_s": s.get("fell_at_s"),
                "walked_error": None if s["fell"] else float(s["steady_state_error"]),
                **view,
            }
        )
    return out


def markdown(tables: dict[str, list[dict]], title: str) -> str:
    """The tables, one per study folder, a row per case over its seeds (means, and the
    range)."""
    lines = [
        f"# {title}",
        "",
        f"Own error: the regulator's v^d_x[k] − v_x[k] over its last {LAST_STEPS} steps (what it "
        "acts on and learns from). Walked error: the target minus the mean velocity over the "
        "last 10 steps (the summary's, what the claims judge). Ψ_x: the network's hip offset at "
        "the run's end (rad; 0 for the heuristic). Means over the seeds that walked, with their "
        "range.",
    ]
    for folder, table in tables.items():
        lines += [
            "",
            f"## `{folder}`",
            "",
            "| case | seeds | falls | own error [m/s] | walked error [m/s] | Ψ_x at the end [rad] |",
            "|---|---|---|---|---|---|",
        ]
        cases: dict[str, list[dict]] = {}
        for row in table:
            cases.setdefault(row["case"], []).append(row)
        for case, runs in cases.items():
            walked = [r for r in runs if r["fell_at_s"] is None]
            own = mean_and_range([r["own_error_last_steps"] for r in walked], "+.4f")
            lines.append(
                f"| {case} | {len(runs)} | {len(runs) - len(walked)} | {own} "
                f"| {mean_and_range([r['walked_error'] for r in walked], '+.4f')} "
                f"| {mean_and_range([r['psi_x_end'] for r in walked], '+.4f')} |"
            )
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    """Write regulator_error.md from study run folders (their logs are not published)."""
    parser = argparse.ArgumentParser(prog="python -m exotools.studies.regulator_error")
    parser.add_argument("folders", nargs="+", type=Path, help="study run folders, with logs")
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--title", default="The regulators' own error beside the walked one")
    args = parser.parse_args(argv)
    try:
        tables = {relative_path(f): rows(f) for f in args.folders}
    except ExotoolsError as e:
        parser.exit(2, f"error: {e}\n")
    args.out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(args.out / "regulator_error.md", markdown(tables, args.title))
    print(f"wrote {args.out / 'regulator_error.md'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
