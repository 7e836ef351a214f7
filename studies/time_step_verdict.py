"""The time-step study's criterion (studies/time_step.toml), applied to its results.

    .venv/bin/python studies/time_step_verdict.py results/time_step

Against the 0.5 ms run of the same scenario and seed, a step is acceptable when every run falls
or walks alike with a fall within 1 s, a walking run's mean speed over its last 10 steps is
within 0.005 m/s, and the InEKF's velocity RMS error (forward and lateral) within 0.005 m/s.
Writes verdict.md beside results.json and prints it.
"""

from __future__ import annotations

import argparse
import json
from collections import defaultdict
from pathlib import Path

REFERENCE_S = 0.0005
CANDIDATES_S = (0.001, 0.002)
MAX_FALL_GAP_S = 1.0
MAX_SPEED_GAP_M_S = 0.005
MAX_ESTIMATOR_GAP_M_S = 0.005


def gaps(run: dict, reference: dict) -> tuple[bool, float, float, float]:
    """(same outcome, fall-time gap, speed gap, estimator gap) of one run against the reference."""
    alike = run["fell"] == reference["fell"]
    both_fell = run["fell"] and reference["fell"]
    both_walked = not run["fell"] and not reference["fell"]
    fall = abs(run["fell_at_s"] - reference["fell_at_s"]) if both_fell else 0.0
    key = "mean_velocity_last_10_steps"
    speed = abs(run[key] - reference[key]) if both_walked else 0.0
    rmse, ref_rmse = run["estimator_velocity_rmse"], reference["estimator_velocity_rmse"]
    estimator = max(abs(rmse[k] - ref_rmse[k]) for k in ("forward", "lateral"))
    return alike, fall, speed, estimator


def verdict(results: list[dict]) -> str:
    """The per-run gaps and each candidate step's verdict, as Markdown."""
    runs: dict[tuple, dict[float, dict]] = defaultdict(dict)
    for case in results:
        s = case["summary"]
        step = s["ran_with"]["scenario"]["time_step_s"]
        runs[(s["target_velocity"], s["regulator"], s["seed"])][step] = s
    lines = [
        "| scenario | seed | step | outcome (step / 0.5 ms) | fall-time gap [s] | speed gap "
        "[m/s] | estimator gap [m/s] | real-time factor (step / 0.5 ms) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    worst = {step: [True, 0.0, 0.0, 0.0] for step in CANDIDATES_S}
    for (velocity, regulator, seed), by_step in sorted(runs.items()):
        reference = by_step[REFERENCE_S]
        for step in CANDIDATES_S:
            run = by_step[step]
            alike, fall, speed, estimator = gaps(run, reference)
            w = worst[step]
            w[0] &= alike
            w[1], w[2], w[3] = max(w[1], fall), max(w[2], speed), max(w[3], estimator)
            outcome = "/".join("fell" if r["fell"] else "walked" for r in (run, reference))
            lines.append(
                f"| {velocity:g} m/s, {regulator} | {seed} | {step * 1e3:g} ms | {outcome} | "
                f"{fall:.2f} | {speed:.4f} | {estimator:.4f} | "
                f"{run['real_time_factor']:.2f} / {reference['real_time_factor']:.2f} |"
            )
    lines += [
        "",
        "| step | outcomes alike | worst fall-time gap | worst speed gap | "
        "worst estimator gap | verdict |",
        "|---|---|---|---|---|---|",
    ]
    for step, (alike, fall, speed, estimator) in worst.items():
        ok = (
            alike
            and fall <= MAX_FALL_GAP_S
            and speed <= MAX_SPEED_GAP_M_S
            and estimator <= MAX_ESTIMATOR_GAP_M_S
        )
        lines.append(
            f"| {step * 1e3:g} ms | {'yes' if alike else 'no'} | {fall:.2f} s (≤ 1) | "
            f"{speed:.4f} m/s (≤ 0.005) | {estimator:.4f} m/s (≤ 0.005) | "
            f"{'acceptable' if ok else 'not acceptable'} |"
        )
    return "\n".join(lines) + "\n"


def main() -> None:
    """Read FOLDER/results.json, write FOLDER/verdict.md."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("folder", type=Path)
    folder = parser.parse_args().folder
    text = verdict(json.loads((folder / "results.json").read_text(encoding="utf-8")))
    title = "# Time-step study: each step against 0.5 ms (studies/time_step_verdict.py)\n\n"
    (folder / "verdict.md").write_text(title + text, encoding="utf-8")
    print(text, end="")


if __name__ == "__main__":
    main()
