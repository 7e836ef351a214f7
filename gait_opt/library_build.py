"""Build a velocity-indexed gait library: warm starts between neighbours, parallel chunks,
a save after every finished gait, and resumption of an interrupted run."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import replace

import numpy as np
import pinocchio as pin

from exotools import __version__
from exotools.executor import ExecutorChoice, run_all
from exotools.gait.library import GaitLibrary
from exotools.gait.library_file import (
    MAX_VELOCITY_M_S,
    GaitLibraryError,
    check_contact,
    gait_from_json,
)
from exotools.gait.library_model import library_model
from exotools.model.loaders import load_pinocchio
from exotools.model.selection import ModelSelection
from exotools.provenance import commit_id
from gait_opt.gait_solve import GaitOutcome, solve_gait, trajectory_of

#: the most gaits one `gait build` solves (a default gait takes about 10 s)
MAX_GAITS = 200
#: one worker, in this process
IN_PROCESS = ExecutorChoice()


def new_library(model: ModelSelection, options: dict) -> GaitLibrary:
    """An empty library for `model`, recording the options it will be built with and the
    commit of the code that builds it (`created_by`).

    Its contact record is checked against the library's limits here, before any solve, so
    that no build ends in a file that would not load.
    """
    try:
        contact = check_contact(model.contact)
    except GaitLibraryError as e:
        raise GaitLibraryError(f"{model.source or 'the model'}: {e}") from None
    return GaitLibrary(
        model=model.library_model,
        joint_names=list(load_pinocchio(model.urdf).names[2:]),
        contact=contact,
        options=options,
        created_by=f"exotools {__version__}, commit {commit_id()}",
    )


def compatible(existing: GaitLibrary, fresh: GaitLibrary) -> str | None:
    """Why `existing` cannot be resumed into `fresh` (None if it can)."""
    if existing.model.get("urdf") != fresh.model["urdf"]:
        return "it was built for another model"
    if existing.options != fresh.options:
        return "it was built with other options"
    return None


def parse_velocities(text: str) -> list[float]:
    """'START:STOP:STEP' (STOP included) or one number -> velocities in m/s.

    Every velocity must be in (0, MAX_VELOCITY_M_S], and a grid at most MAX_GAITS long.
    """
    try:
        parts = [float(p) for p in text.split(":")]
    except ValueError:
        raise GaitLibraryError(
            f"velocities {text!r}: expected START:STOP:STEP or a number"
        ) from None
    if len(parts) not in (1, 3):
        raise GaitLibraryError(f"velocities {text!r}: expected START:STOP:STEP or a number")
    if not all(math.isfinite(p) for p in parts):
        raise GaitLibraryError(f"velocities {text!r}: every number must be finite")
    if len(parts) == 1:
        values = parts
    else:
        start, stop, step = parts
        if step <= 0 or stop < start:
            raise GaitLibraryError(f"velocities {text!r}: need STEP > 0 and STOP >= START")
        intervals = (stop - start) / step + 1e-9  # may overflow to infinity
        if not intervals < MAX_GAITS:
            count = f"{math.floor(intervals) + 1}" if math.isfinite(intervals) else "too many"
            raise GaitLibraryError(
                f"velocities {text!r}: {count} gaits, more than one build makes ({MAX_GAITS})"
            )
        count = math.floor(intervals) + 1
        values = [round(start + i * step, 10) for i in range(count)]
    if any(not 0 < v <= MAX_VELOCITY_M_S for v in values):
        raise GaitLibraryError(
            f"velocities {text!r}: velocities must be positive and at most {MAX_VELOCITY_M_S:g} m/s"
        )
    return values


def _chunks(values: Sequence[float], jobs: int) -> list[list[float]]:
    jobs = max(1, min(jobs, len(values)))
    return [list(c) for c in np.array_split(np.asarray(values), jobs) if len(c)]


def _solve_chunk(
    library_json: dict, velocities: list[float], seeds: dict, emit: Callable[[dict], None]
) -> None:
    """Worker: solve `velocities` from the middle outwards, each warm-started from the last
    solved neighbour (the middle one from the nearest stored gait, if any: a middle speed
    converges from the kinematic guess in fewer iterations than the slowest one)."""
    library = GaitLibrary.from_json(library_json)
    model = library_model(library).model
    seeds = {float(v): gait_from_json(g, 0, len(library.joint_names)) for v, g in seeds.items()}
    middle = len(velocities) // 2
    start = None
    for branch in (velocities[middle:], velocities[:middle][::-1]):
        warm = start
        for v in branch:
            if warm is None and seeds:
                nearest = min(seeds, key=lambda s: abs(s - v))
                warm = trajectory_of(seeds[nearest], v)
            outcome = _solve_with_fallback(library, model, v, warm)
            if outcome.gait is not None:
                warm = outcome.trajectory  # carries the impulses as well
                start = start or warm
            emit(_outcome_message(outcome))


def _solve_with_fallback(library: GaitLibrary, model: pin.Model, v: float, warm) -> GaitOutcome:
    """Warm start first; if that fails, try again from the default kinematic guess."""
    if warm is not None:
        outcome = solve_gait(library, model, library.options, v, replace(warm, velocity=v))
        if outcome.gait is not None:
            return outcome
    return solve_gait(library, model, library.options, v, None)


def _outcome_message(outcome: GaitOutcome) -> dict:
    return {
        "velocity": outcome.velocity,
        "status": outcome.status,
        "line": outcome.line(),
        "gait": outcome.gait.to_json() if outcome.gait is not None else None,
    }


def worker_payload(library: GaitLibrary) -> dict:
    """The library a worker solves in, as JSON: its model and options, no gaits (the stored
    ones go as seeds) and so no content hash, which a worker would read as an edited file's."""
    payload = library.to_json()
    payload["gaits"] = []
    del payload["content_sha256"]
    return payload


def build_library(
    library: GaitLibrary,
    velocities: Sequence[float],
    path,
    executor: ExecutorChoice = IN_PROCESS,
    on_result: Callable[[dict], None] | None = None,
) -> list[dict]:
    """Solve every velocity not yet in `library`, saving it to `path` after each new gait.

    With more than one worker (`executor`) the velocities are split into contiguous chunks
    solved in parallel, each warm-starting along its own chunk. On local processes each gait
    is saved as it is solved; on Dask, as its chunk finishes. Returns one result record per
    attempted velocity.
    """
    todo = [
        v
        for v in velocities
        if not any(math.isclose(v, g, abs_tol=1e-9) for g in library.velocities)
    ]
    seeds = {g.velocity: g.to_json() for g in library.gaits}
    results: list[dict] = []
    payload = worker_payload(library)

    def handle(message: dict) -> None:
        if any(math.isclose(r["velocity"], message["velocity"]) for r in results):
            return  # a chunk run again after its worker died
        if message["gait"] is not None:
            library.add(gait_from_json(message["gait"], 0, len(library.joint_names)))
            library.save(path)
        results.append(message)
        if on_result is not None:
            on_result(message)

    workers = executor.dask_local or executor.jobs
    calls = [(payload, chunk, seeds) for chunk in _chunks(todo, workers)] if todo else []
    for _ in run_all(executor, _solve_chunk, calls, on_message=handle):
        pass
    return results
