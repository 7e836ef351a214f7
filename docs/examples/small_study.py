"""A small study: two regulators over two seeds, run two at a time, then their table.

.venv/bin/python docs/examples/small_study.py out/example_study
"""

import sys
from pathlib import Path

from exotools.studies.running import run_study
from exotools.studies.study_file import load_study

# a study file: its [study] table sets what every case shares, [grid] crosses the rest
STUDY = """
[study]
name = "example"
title = "No forward regulator against the adaptive one, 0.15 m/s"
duration_s = 10
seeds = [0, 1]
# short: start on the gait's orbit, not from rest, and the forward regulator on at 4 s
start = "orbit"
gains = { foot_placement = { forward_on_at_s = 4.0 } }

[grid]
velocity = [0.15]
regulator = ["lateral", "adaptive"]
"""

if __name__ == "__main__":  # the workers import this file: only the parent runs the study
    out = Path(sys.argv[1] if len(sys.argv) > 1 else "out/example_study")
    path = out.with_suffix(".toml")  # beside its output: the table names it
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(STUDY)
    # finished cases are kept: run it again and only what is missing runs
    records = run_study(load_study(path), out, jobs=2)
    for r in records:
        print(r["case"]["name"], "fell" if r["summary"]["fell"] else "walked")
    print((out / "results.md").read_text().split("## Over seeds")[0])
