"""`run(scenario)`: the one place a run is assembled, simulated and written.

`exotools simulate`, every study case and Python code call it, so the same scenario gives the
same logs whichever door it came through.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from exotools.simulation.scenario import ResolvedScenario, Scenario, ran_with, resolve

if TYPE_CHECKING:  # a type only: checking a run folder imports no Drake
    from exotools.simulation.closed_loop import RunResult


@dataclass(frozen=True)
class RunOutcome:
    """A finished run: its folder, summary (as written to summary.json) and in-memory result."""

    folder: Path
    summary: dict
    result: RunResult


def check_run_folder(out: str | Path) -> None:
    """Fail before any work when `out` cannot hold a run: unwritable, or holding files that a
    run did not write (a run replaces its folder whole)."""
    from exotools.atomic import check_writable_folder
    from exotools.atomic_folder import check_replaceable
    from exotools.simulation.outputs import RUN_FILES

    check_writable_folder(out)
    check_replaceable(out, RUN_FILES)


def run(
    scenario: Scenario | ResolvedScenario,
    out: str | Path,
    on_progress: Callable[[float], None] | None = None,
    label: dict | None = None,
) -> RunOutcome:
    """Resolve `scenario` (every input checked before the simulation starts), simulate it, and
    write its folder `out` whole: log.npz, summary.json, velocity.png and, when asked for,
    recording.html and adaptive_weights.npz. `label` adds keys to the summary (a study's case
    name)."""
    from exotools.atomic_folder import locked

    out = Path(out)
    check_run_folder(out)
    resolved = scenario if isinstance(scenario, ResolvedScenario) else resolve(scenario)
    with locked(out):
        return _run_locked(resolved, out, on_progress, label)


def _run_locked(resolved, out: Path, on_progress, label) -> RunOutcome:
    from exotools.simulation.closed_loop import run_simulation
    from exotools.simulation.outputs import push_records, write_run

    s = resolved.scenario
    result = run_simulation(resolved, on_progress)
    summary = {
        **result.summary,
        **(label or {}),
        "regulator": s.regulator,
        "profile": s.profile,
        "additions": list(resolved.additions),
        "estimator": s.estimator,
        "seed": s.seed,
        "model": resolved.model_info,
        "pushes": push_records(list(resolved.pushes)),
        "ran_with": ran_with(resolved),
    }
    write_run(out, result, resolved.schedule.final, list(resolved.pushes), summary)
    return RunOutcome(out, summary, result)
