"""The README's tour runs as written on a fresh checkout: every `exotools` command of its shell
blocks, in a folder with no out/ yet, with small sizes (one gait, runs of a fraction of a
second, a two-case study)."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

#: the README's sizes -> small ones; each must match, so a changed tour fails here, not later
SMALL = (
    (r"--velocities \S+", "--velocities 0.15:0.15:0.05"),
    (r"--duration \d+", "--duration 0.4"),
    (r"--push 30:0\.1:-200", "--push 0.2:0.1:-200"),
    (r"studies/speeds\.toml", "tiny_study.toml"),
    # one finite-difference size, straight from the orbit, at a 2 ms step: the command's own
    # test covers the warm-up, Newton and the convergence check
    (
        r"(gait stability out/library\.json --jobs 2)",
        r"\1 --warmup-strides 0 --newton-iterations 0 --perturbations 3e-3 --time-step 0.002",
    ),
)

TINY_STUDY = """
[study]
name = "tiny"
library = "out/library.json"
duration_s = 0.3
start = "orbit"

[grid]
velocity = [0.15]
regulator = ["none", "adaptive"]
"""


def tour_commands(readme: str) -> list[str]:
    """The `.venv/bin/exotools ...` commands of the README's sh blocks, continuations joined."""
    commands = []
    for block in re.findall(r"```sh\n(.*?)```", readme, re.S):
        for command in block.replace("\\\n", " ").splitlines():
            command = command.split("#")[0].strip()
            if command.startswith(".venv/bin/exotools"):
                commands.append(re.sub(r"\s+", " ", command))
    return commands


def test_the_readme_tour_runs_as_written_with_small_sizes(tmp_path):
    commands = tour_commands((ROOT / "README.md").read_text(encoding="utf-8"))
    assert len(commands) >= 10 and any("study report" in c for c in commands)
    text = "\n".join(commands)
    for pattern, small in SMALL:
        assert re.search(pattern, text), f"the tour no longer has {pattern!r}"
        text = re.sub(pattern, small, text)
    text = text.replace(".venv/bin/exotools", "exotools")
    report = [c for c in text.splitlines() if "study report" in c]
    script = "\n".join(
        [
            "set -e",
            f'exotools() {{ "{sys.executable}" -m exotools.cli.main "$@"; }}',
            text,
            *report,  # a second report: the glob now also holds the first report
        ]
    )
    (tmp_path / "tiny_study.toml").write_text(TINY_STUDY)
    assert not (tmp_path / "out").exists()
    done = subprocess.run(
        ["bash", "-c", script], cwd=tmp_path, capture_output=True, text=True, timeout=900
    )
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    # no noise: Drake's half-space warning and Meshcat's "listening" line are muted
    assert "half spaces" not in done.stderr and "Meshcat listening" not in done.stderr
    for made in (
        "patient80.urdf",
        "model.html",
        "library.json",
        "gait.png",
        "gait.html",
        "variants.png",
        "stability_library.json",
        "stability.png",
        "run/summary.json",
        "run/recording.html",
        "studies/speeds/results.md",
        "studies/report.html",
    ):
        assert (tmp_path / "out" / made).exists(), made
