"""Write one run's folder: log.npz, summary.json, velocity.png, and optional extras."""

from __future__ import annotations

import shutil
import tempfile
from pathlib import Path

import numpy as np

from controllers.push import Push
from exotools.provenance import strict_json
from exotools.simulation.plots import plot_velocity
from exotools.simulation.run import RunResult

#: every file a run folder can hold
RUN_FILES = {"log.npz", "summary.json", "velocity.png", "adaptive_weights.npz", "recording.html"}


def write_run(
    out: Path, result: RunResult, target: float, pushes: list[Push], summary: dict
) -> None:
    """Stage every file beside `out`, then move them in: a failure leaves nothing half-written."""
    out = Path(out)
    parent = out.parent if str(out.parent) else Path(".")
    parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=".exotools_run_", dir=parent))
    try:
        arrays = {}
        for name, (times, data) in result.logs.items():
            arrays[f"{name}_t"] = times
            arrays[name] = data
        np.savez_compressed(staging / "log.npz", **arrays)
        (staging / "summary.json").write_text(strict_json(summary))
        plot_velocity(
            result.logs, target, pushes, summary.get("regulator_on_at_s"), staging / "velocity.png"
        )
        if result.adaptive_weights is not None:
            np.savez(
                staging / "adaptive_weights.npz", weights=result.adaptive_weights, format_version=1
            )
        if result.recording_html is not None:
            (staging / "recording.html").write_text(result.recording_html)
        out.mkdir(exist_ok=True)
        for name in RUN_FILES - {f.name for f in staging.iterdir()}:  # a stale file of an older run
            (out / name).unlink(missing_ok=True)
        # summary.json last: a folder with a summary is complete (a resumed sweep skips it)
        for f in sorted(staging.iterdir(), key=lambda f: f.name == "summary.json"):
            f.replace(out / f.name)
    finally:
        shutil.rmtree(staging, ignore_errors=True)


def push_records(pushes: list[Push]) -> list[dict]:
    """Pushes as summary.json records."""
    return [
        {"start_s": p.start, "duration_s": p.duration, "force_n": list(p.force)} for p in pushes
    ]
