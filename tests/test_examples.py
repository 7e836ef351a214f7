"""The three scripts of docs/examples run as a user would run them, from the checkout's root,
and do what they say: a gait that passes the physical check, a walk that keeps its speed, a
study whose table holds every run."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "docs" / "examples"


def _run(script: str, output: Path) -> str:
    result = subprocess.run(
        [sys.executable, str(EXAMPLES / script), str(output)],
        capture_output=True,
        text=True,
        timeout=900,
        cwd=ROOT,
    )
    assert result.returncode == 0, result.stderr[-3000:]
    return result.stdout


@pytest.mark.parametrize("script", sorted(p.name for p in EXAMPLES.glob("*.py")))
def test_an_example_is_short_enough_to_copy(script):
    assert len((EXAMPLES / script).read_text().splitlines()) <= 40


def test_the_gait_example_solves_a_gait_that_passes_the_check(tmp_path):
    out = _run("gait_for_a_patient.py", tmp_path / "library.json")
    assert "ok   v=0.150 m/s  all checks hold" in out
    library = json.loads((tmp_path / "library.json").read_text())
    assert library["model"]["patient"] == {"mass_kg": 70.0, "height_m": 1.7}
    assert [g["velocity"] for g in library["gaits"]] == [0.15]


def test_the_walk_example_walks_at_its_speed_and_plots_it(tmp_path):
    out = _run("walk_and_plot.py", tmp_path / "walk.png")
    fell, steps, last = re.search(
        r"fell: (\w+); (\d+) steps, the last at ([\d.]+) m/s", out
    ).groups()
    assert fell == "False" and int(steps) >= 6 and abs(float(last) - 0.15) < 0.03
    assert (tmp_path / "walk.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_the_study_example_tables_every_run(tmp_path):
    out = _run("small_study.py", tmp_path / "study")
    assert out.count("walked") == 4
    table = (tmp_path / "study" / "results.md").read_text()
    rows = [
        line
        for line in table.splitlines()
        if re.match(r"\| 0\.15 m/s, \w+, seed \d \| no \|", line)
    ]
    assert len(rows) == 4 and (tmp_path / "study" / "example.png").is_file()
