"""`exotools crosscheck`: both simulators on the same terms, measured by the same lines.

The Jiminy side runs in its own environment (a subprocess of `jiminy_python`); the Drake side
runs here. Every run's arrays land in a raw folder (a few MB a walk), the measures in `results.json`.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

from exotools.crosscheck import metrics
from exotools.crosscheck.request import SAME_FRICTION, build_request, walk_scenario
from exotools.crosscheck.terms import CrossCheckTerms
from exotools.errors import ExotoolsError
from exotools.executor import ExecutorChoice, run_all

FORMAT = "exotools.crosscheck"
VERSION = 1
#: Drake's rows in the tables
DRAKE = "drake_sap"
#: the Drake rows with the device's own servo
DRAKE_OWN = "drake_sap_own_servo"
#: the Drake rows on the paper's ground (Jiminy's spring_damper law as a Drake system)
DRAKE_PAPER = "drake_paper_ground"
REPO = Path(__file__).resolve().parents[2]


def _load_npz(path: Path) -> dict:
    """A run's arrays (plain floats: no pickle)."""
    with np.load(path, allow_pickle=False) as data:
        return {k: data[k] for k in data.files}


def run_jiminy(jiminy_python: str, request_path: Path, raw: Path) -> dict:
    """The Jiminy worker on `request_path`, its progress lines passed through; its index."""
    if not Path(jiminy_python).is_file():
        raise ExotoolsError(
            f"no Jiminy environment at {jiminy_python}: `make jiminy` creates it "
            "(or give --jiminy-python)"
        )
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    command = [
        jiminy_python,
        "-m",
        "exotools.crosscheck.jiminy_worker",
        str(request_path),
        str(raw),
    ]
    done = subprocess.run(command, env=env, stdout=sys.stderr, check=False)
    if done.returncode != 0:
        raise ExotoolsError(f"the Jiminy side failed (exit {done.returncode}): {' '.join(command)}")
    return json.loads((raw / "jiminy.json").read_text())


def _drake_walk(task: tuple) -> tuple[float, dict]:
    from exotools.crosscheck.drake_side import walk

    library_path, velocity, terms, duration, simulator, friction = task
    scenario = walk_scenario(
        library_path,
        velocity,
        terms,
        duration,
        own_servo=simulator == DRAKE_OWN,
        paper_ground=friction if simulator == DRAKE_PAPER else None,
    )
    steps = terms.paper_ground_plant_steps if simulator == DRAKE_PAPER else 1
    return velocity, simulator, walk(scenario, terms.stepper.log_period_s, steps)


def run_crosscheck(
    library_path: str,
    out: Path,
    raw: Path,
    terms: CrossCheckTerms,
    velocities: list[float],
    jiminy_python: str,
    jobs: int = 1,
) -> dict:
    """Both sides on `velocities` of the library, each run's arrays into `raw`; returns the
    record it writes to `out`/results.json."""
    from tqdm import tqdm

    from exotools.atomic import atomic_write_bytes, atomic_write_text
    from exotools.constants import GRAVITY
    from exotools.crosscheck import drake_side
    from exotools.crosscheck.jiminy_worker import save_arrays
    from exotools.crosscheck.request import paper_ground_terms
    from exotools.gait.library import GaitLibrary
    from exotools.gait.library_model import library_model
    from exotools.provenance import commit_id, relative_path, strict_json, versions
    from exotools.simulation.plant_config import load_plant
    from exotools.typed_config import as_table

    library = GaitLibrary.load(library_path)
    for v in velocities:
        library.gait(v)
    plant = load_plant("device", SAME_FRICTION)
    raw.mkdir(parents=True, exist_ok=True)
    out.mkdir(parents=True, exist_ok=True)
    request = build_request(library, velocities, terms, plant)
    atomic_write_bytes(raw / "request.json", json.dumps(request).encode())
    index = run_jiminy(jiminy_python, raw / "request.json", raw)

    # the Drake side: the same block, the same sole, the same gaits
    runs = [dict(r, simulator=f"jiminy_{r['model']}") for r in index["runs"]]
    friction = float(library.contact.friction)
    paper = load_plant("paper-ground", paper_ground_terms(terms, friction))
    for simulator, ground in ((DRAKE, plant), (DRAKE_PAPER, paper)):
        for ratio in terms.block.push_ratios:
            name = f"{simulator}_slide_{ratio:g}.npz"
            arrays = drake_side.slide(ground, terms.block, friction, ratio, GRAVITY)
            save_arrays(raw / name, arrays)
            runs.append({"simulator": simulator, "kind": "slide", "value": ratio, "file": name})
        for tilt in terms.landing.tilts_deg:
            name = f"{simulator}_land_{tilt:g}.npz"
            arrays = drake_side.land(
                ground, request["landing"], friction, tilt, terms.landing.duration_s
            )
            save_arrays(raw / name, arrays)
            runs.append({"simulator": simulator, "kind": "land", "value": tilt, "file": name})
    simulators = [DRAKE, DRAKE_PAPER] + ([DRAKE_OWN] if terms.drake.also_own_servo else [])
    tasks = [
        (library_path, v, terms, terms.walk.cycles * library.gait(v).period + 1.0, sim, friction)
        for sim in simulators
        for v in velocities
    ]
    # through the one worker pool, as they complete; recorded in the tasks' order
    done = run_all(ExecutorChoice(jobs=jobs), _drake_walk, [(t,) for t in tasks])
    walked = {}
    for v, simulator, arrays in tqdm(done, total=len(tasks), desc="drake walks", unit="walk"):
        walked[(simulator, v)] = f"{simulator}_walk_{v:g}.npz"
        save_arrays(raw / walked[(simulator, v)], arrays)
    for _, v, _, _, simulator, _ in tasks:
        runs.append(
            {"simulator": simulator, "kind": "walk", "value": v, "file": walked[(simulator, v)]}
        )

    # one set of measures for both
    weight = library_model(library).weight_n
    block_weight = terms.block.mass_kg * GRAVITY
    for r in runs:
        arrays = _load_npz(raw / r["file"])
        if r["kind"] == "slide":
            r["slip_m_s"] = metrics.slip_speed(arrays)
            r["load_over_weight"] = float(arrays["load"][-1] / block_weight)
        elif r["kind"] == "land":
            r.update(metrics.landing(arrays, weight))
        else:
            durations = [d.duration for d in library.gait(r["value"]).domains]
            r.update(metrics.walk(arrays, durations, weight))
        r.pop("model", None)
    record = {
        "format": FORMAT,
        "version": VERSION,
        "ran_with": {
            "commit": commit_id(),
            "versions": versions(),
            "jiminy": index["simulator"],
        },
        "library": relative_path(library_path),
        "library_content_sha256": library.content_sha256(),
        "terms": as_table(terms),
        "plant_overrides": SAME_FRICTION,
        "paper_ground_overrides": paper_ground_terms(terms, friction),
        "weight_n": weight,
        "friction": friction,
        "contact": {k: request["contact"][k] for k in ("stiffness_n_m", "damping_n_s_m")},
        "landing": {k: v for k, v in request["landing"].items() if k != "tilts_deg"},
        "runs": runs,
    }
    atomic_write_text(out / "results.json", strict_json(record))
    return record
