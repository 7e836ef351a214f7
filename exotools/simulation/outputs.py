"""Write one run's folder: log.npz, summary.json, velocity.png, and optional extras."""

from __future__ import annotations

import shutil
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from exotools.atomic_folder import check_replaceable, staging_folder, swap_in
from exotools.provenance import strict_json

if TYPE_CHECKING:  # types only: checking a run folder (RUN_FILES) imports no Drake
    from controllers.push import Push
    from exotools.simulation.closed_loop import RunResult

#: every file a run folder can hold
RUN_FILES = {"log.npz", "summary.json", "velocity.png", "adaptive_weights.npz", "recording.html"}


def write_run(
    out: Path, result: RunResult, target: float, pushes: list[Push], summary: dict
) -> None:
    """Build the run folder beside `out`, then swap it in whole: a crash or a kill leaves the
    old complete run or the new one, never a mix (exotools.atomic_folder)."""
    from exotools.simulation.plots import plot_velocity

    out = Path(out).absolute()
    check_replaceable(out, RUN_FILES)
    staging = staging_folder(out)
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
        swap_in(staging, out)
    finally:
        shutil.rmtree(staging, ignore_errors=True)


def push_records(pushes: list[Push]) -> list[dict]:
    """Pushes as summary.json records."""
    return [
        {"start_s": p.start, "duration_s": p.duration, "force_n": list(p.force)} for p in pushes
    ]
