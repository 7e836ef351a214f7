"""Studies: TOML files of simulation cases, run in parallel, gathered into figures and tables.

A study file has a `[study]` table (name, title, library, robot, duration_s, estimator, seed or
seeds (every case once per seed), start, gains, figure, recordings) and cases, either listed as `[[case]]` tables or produced by a
`[grid]` of lists (their product). Case keys: name, velocity, regulator, library, robot (the
description a robot's library was built from), pushes ("T:DURATION:FX[,FY]"),
pelvis_mass_delta_kg, pelvis_com_offset_m, patient_mass_kg, patient_height_m, seed, start
("rest", the paper's start and the default, or "orbit"), gains (overrides of the gains file, in
its layout, laid over the study's own `gains`), joint_offsets (constant joint-target offsets in
rad, by joint name, with regulator "none": a sensitivity study).
"""

from __future__ import annotations

import itertools
import json
import math
import tomllib
import traceback
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from exotools.atomic import atomic_write_text
from exotools.errors import ExotoolsError
from exotools.provenance import code_sha256, file_sha256, finite_or_none, strict_json
from exotools.studies.envelope import random_cases, write_envelope

CASE_KEYS = {
    "name",
    "velocity",
    "regulator",
    "library",
    "pushes",
    "pelvis_mass_delta_kg",
    "pelvis_com_offset_m",
    "patient_mass_kg",
    "patient_height_m",
    "seed",
    "push_magnitude_n",
    "robot",
    "start",
    "gains",
    "duration_s",
    "estimator",
    "joint_offsets",
    "group",
    "imu_noise_scale",
    "imu_bias_scale",
}
PATIENT_KEYS = (
    "patient_mass_kg",
    "patient_height_m",
    "pelvis_mass_delta_kg",
    "pelvis_com_offset_m",
)
STUDY_KEYS = {
    "name",
    "title",
    "library",
    "robot",
    "duration_s",
    "estimator",
    "seed",
    "figure",
    "recordings",
    "seeds",
    "start",
    "gains",
}
#: the tables a study file can hold
FILE_KEYS = {"study", "case", "grid", "random"}
#: the longest run a study case may ask for (s)
MAX_DURATION_S = 3600.0
#: the figures a study can draw: step-averaged forward velocity, its running RMS error, the
#: estimator's errors per case, or each case's outcome per seed (error, settle time, falls)
FIGURES = {"velocity", "rms", "estimator", "outcome"}
# a [random] table (exotools.studies.envelope) adds seeded Monte-Carlo scenarios, each run with every
# regulator, and makes the study an envelope study


@dataclass(frozen=True)
class Study:
    """A parsed study file."""

    name: str
    title: str
    figures: tuple[str, ...]
    recordings: tuple[str, ...]
    cases: tuple[dict, ...]
    source: Path
    envelope: bool = False


def _case_name(case: dict, own_seed: bool = False) -> str:
    parts = [f"{case['velocity']:g} m/s", case["regulator"]]
    for key, label, unit in (
        ("pelvis_mass_delta_kg", "pelvis mass", "kg"),
        ("pelvis_com_offset_m", "pelvis COM", "m"),
        ("patient_mass_kg", "patient", "kg"),
        ("patient_height_m", "patient", "m"),
    ):
        if case.get(key):
            sign = "+" if key.startswith("pelvis") else ""
            parts.append(f"{label} {case[key]:{sign}g} {unit}")
    if case.get("pushes"):
        parts.append("push " + ",".join(case["pushes"]))
    for key, label in (("imu_noise_scale", "IMU noise"), ("imu_bias_scale", "IMU bias")):
        if case.get(key, 1.0) != 1.0:
            parts.append(f"{label} x{case[key]:g}")
    if own_seed:
        parts.append(f"seed {case['seed']}")
    return ", ".join(parts)


def load_study(path: str | Path) -> Study:
    """Read and validate a study file; errors name the file and the key."""
    path = Path(path)
    try:
        raw = tomllib.loads(path.read_text(encoding="utf-8"))
    except OSError as e:
        raise ExotoolsError(f"cannot read study {str(path)!r}: {e.strerror}") from None
    except UnicodeDecodeError:
        raise ExotoolsError(f"study {path.name} is not UTF-8 text") from None
    except tomllib.TOMLDecodeError as e:
        raise ExotoolsError(f"study {path.name} is not valid TOML: {e}") from None
    unknown = set(raw) - FILE_KEYS
    if unknown:
        raise ExotoolsError(
            f"{path.name}: unknown table {sorted(unknown)[0]!r} (a study has {sorted(FILE_KEYS)})"
        )
    study = raw.get("study")
    if not isinstance(study, dict):
        raise ExotoolsError(f"{path.name}: missing [study] table")
    unknown = set(study) - STUDY_KEYS
    if unknown:
        raise ExotoolsError(f"{path.name}: unknown [study] key {sorted(unknown)[0]!r}")
    defaults = {
        "library": study.get("library", "out/library.json"),
        "robot": study.get("robot"),
        "duration_s": study.get("duration_s", 60.0),
        "estimator": study.get("estimator", "inekf"),
        "seed": study.get("seed", 0),
        "start": study.get("start", "rest"),
    }
    listed = raw.get("case", [])
    if not isinstance(listed, list) or not all(isinstance(c, dict) for c in listed):
        raise ExotoolsError(f"{path.name}: cases must be [[case]] tables")
    if not isinstance(study.get("gains", {}), dict):
        raise ExotoolsError(f"{path.name}: [study] gains must be a table")
    cases = [dict(c) for c in listed]
    grid = raw.get("grid", {})
    if not isinstance(grid, dict) or not all(isinstance(v, list) and v for v in grid.values()):
        raise ExotoolsError(f"{path.name}: every [grid] key needs a non-empty list of values")
    if grid:
        keys = list(grid)
        for values in itertools.product(*(grid[k] for k in keys)):
            cases.append(dict(zip(keys, values, strict=True)))
    if "random" in raw:
        cases += random_cases(raw["random"], path.name)
    if not cases:
        raise ExotoolsError(f"{path.name}: no cases ([[case]] tables, a [grid] or [random])")
    seeds = study.get("seeds")
    if seeds is not None:  # every case once per seed
        if not (
            isinstance(seeds, list)
            and seeds
            and all(isinstance(x, int) and not isinstance(x, bool) and x >= 0 for x in seeds)
        ):
            raise ExotoolsError(f"{path.name}: seeds must be a list of non-negative integers")
        if any("seed" in c for c in cases):
            raise ExotoolsError(f"{path.name}: give seeds in [study] or per case, not both")
        cases = [{**c, "seed": seed} for c in cases for seed in seeds]
    out = []
    for i, case in enumerate(cases):
        unknown = set(case) - CASE_KEYS
        if unknown:
            raise ExotoolsError(f"{path.name}: case {i + 1}: unknown key {sorted(unknown)[0]!r}")
        for key in ("velocity", "regulator"):
            if key not in case:
                raise ExotoolsError(f"{path.name}: case {i + 1}: missing key {key!r}")
        full = {**defaults, "seed": defaults["seed"], **case}
        _check_case(full, f"{path.name}: case {i + 1}")
        if full.get("robot") and any(case.get(k) is not None for k in PATIENT_KEYS):
            raise ExotoolsError(
                f"{path.name}: case {i + 1}: patient and variant keys apply to the exoskeleton "
                "model, not to a robot"
            )
        full["pushes"] = list(case.get("pushes", []))
        full["gains"] = _case_gains(study.get("gains", {}), case.get("gains", {}), path, i)
        if full["start"] not in ("rest", "orbit"):
            raise ExotoolsError(f"{path.name}: case {i + 1}: start must be 'rest' or 'orbit'")
        seeded = seeds is not None
        full.setdefault("name", _case_name(full, own_seed="seed" in case))
        if seeded:  # the case over several seeds: the name of its row in the seeds table
            full.setdefault("group", _case_name(full) if "name" not in case else case["name"])
            if "name" in case:
                full["name"] = f"{case['name']}, seed {full['seed']}"
        out.append(full)
    names = [c["name"] for c in out]
    if len(set(names)) != len(names):
        raise ExotoolsError(f"{path.name}: two cases have the same name")
    figure = study.get("figure", "velocity")
    figures = tuple(figure) if isinstance(figure, list) else (figure,)
    if not figures or any(f not in FIGURES for f in figures):
        raise ExotoolsError(f"{path.name}: figure must be one of, or a list of, {sorted(FIGURES)}")
    recordings = study.get("recordings", [])
    if not isinstance(recordings, list) or not all(isinstance(r, str) for r in recordings):
        raise ExotoolsError(f"{path.name}: recordings must be a list of case names")
    for name in recordings:
        if name not in names:
            raise ExotoolsError(f"{path.name}: recordings: no case is named {name!r}")
    return Study(
        name=str(study.get("name", path.stem)),
        title=str(study.get("title", path.stem)),
        figures=figures,
        recordings=recordings,
        cases=tuple(out),
        source=path,
        envelope="random" in raw,
    )


def _number(value, where: str, low: float | None = None, high: float | None = None) -> float:
    """A finite number within [low, high]; anything else is an error naming `where`."""
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ExotoolsError(f"{where} must be a finite number, got {value!r}")
    if (low is not None and value < low) or (high is not None and value > high):
        raise ExotoolsError(f"{where} must be in [{low}, {high}], got {value!r}")
    return float(value)


def _check_case(case: dict, where: str) -> None:
    """Every key of a case has the right type and range, before anything runs."""
    from controllers.push import Push
    from exotools.simulation.diagram import ESTIMATORS, REGULATORS

    _number(case["velocity"], f"{where}: velocity", 1e-3, 5.0)
    duration = _number(case["duration_s"], f"{where}: duration_s", 1e-3, MAX_DURATION_S)
    if duration <= 0.0:
        raise ExotoolsError(f"{where}: duration_s must be > 0")
    for key, choices in (("regulator", REGULATORS), ("estimator", ESTIMATORS)):
        if case[key] not in choices:
            raise ExotoolsError(
                f"{where}: {key} must be one of {', '.join(choices)}, got {case[key]!r}"
            )
    seed = case["seed"]
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed < 2**32:
        raise ExotoolsError(f"{where}: seed must be an integer in [0, 2^32), got {seed!r}")
    for key in ("name", "group", "library", "robot"):
        if case.get(key) is not None and not isinstance(case[key], str):
            raise ExotoolsError(f"{where}: {key} must be a string, got {case[key]!r}")
    for key in PATIENT_KEYS:
        if case.get(key) is not None:
            _number(case[key], f"{where}: {key}")
    pushes = case.get("pushes", [])
    if not isinstance(pushes, list) or not all(isinstance(p, str) for p in pushes):
        raise ExotoolsError(f"{where}: pushes must be a list of 'T:DURATION:FX[,FY]' strings")
    for text in pushes:
        try:
            push = Push.parse(text)
        except ExotoolsError as e:
            raise ExotoolsError(f"{where}: {e}") from None
        if push.start >= duration:
            raise ExotoolsError(
                f"{where}: push {text!r} starts at or after the run's end ({duration:g} s)"
            )
    for key in ("imu_noise_scale", "imu_bias_scale"):
        if key in case:
            _number(case[key], f"{where}: {key}", 0.0, 100.0)
    offsets = case.get("joint_offsets", {})
    if not isinstance(offsets, dict):
        raise ExotoolsError(f"{where}: joint_offsets must be a table of joint = rad")
    for joint, value in offsets.items():
        _number(value, f"{where}: joint_offsets.{joint}", -1.0, 1.0)
    if not isinstance(case.get("gains", {}), dict):
        raise ExotoolsError(f"{where}: gains must be a table in the gains file's layout")


def _overlay(base: dict, top: dict) -> dict:
    """`top`'s keys laid over `base`, recursively through tables."""
    out = dict(base)
    for key, value in top.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            value = _overlay(out[key], value)
        out[key] = value
    return out


def _case_gains(study_gains: dict, case_gains: dict, path: Path, i: int) -> dict:
    """The case's gain overrides (study's, then the case's), checked against the gains file."""
    from controllers.config import load_gains

    merged = _overlay(study_gains, case_gains)
    try:
        load_gains(overrides=merged)
    except ExotoolsError as e:
        raise ExotoolsError(f"{path.name}: case {i + 1}: {e}") from None
    return merged


def case_folder(name: str) -> str:
    """A file-system-safe folder name for a case."""
    return "".join(ch if ch.isalnum() or ch in "-_." else "_" for ch in name).strip("_")


def _record(case: dict, summary: dict, t_step, v_step, **extra) -> dict:
    """A finished case's result record (JSON types)."""
    return {
        "case": case,
        "ok": True,
        "summary": summary,
        "t_step": np.asarray(t_step).tolist(),
        "v_step": np.asarray(v_step).tolist(),
        **extra,
    }


def run_case(case: dict, out_dir: str, record: bool) -> dict:
    """Worker: simulate one case into out_dir/<case>/ and return its summary and step series.

    Pure: configuration in, files and a result record out. Failures come back as records.
    """
    from controllers.config import load_gains
    from controllers.push import Push
    from exotools.gait.library import GaitLibrary
    from exotools.model.params import nominal_spec
    from exotools.model.selection import run_gains
    from exotools.model.urdf import build_urdf
    from exotools.simulation.diagram import SimulationConfig
    from exotools.simulation.outputs import push_records, write_run
    from exotools.simulation.run import run_simulation
    from exotools.simulation.summary import step_velocities

    folder = Path(out_dir) / case_folder(case["name"])
    try:
        library = GaitLibrary.load(case["library"])
        pushes = [Push.parse(p) for p in case["pushes"]]
        gains_file = run_gains(library, case.get("robot"), None)
        if any(case.get(k) is not None for k in PATIENT_KEYS):
            spec = nominal_spec().with_options(**{k: case.get(k) for k in PATIENT_KEYS})
            urdf = build_urdf(spec)
        else:
            urdf = library.model["urdf"]
        config = SimulationConfig(
            velocity=float(case["velocity"]),
            regulator=case["regulator"],
            duration=float(case["duration_s"]),
            pushes=pushes,
            seed=int(case["seed"]),
            record=record,
            estimator=case["estimator"],
            gains=load_gains(gains_file, overrides=case.get("gains") or None),
            start=case.get("start", "rest"),
            joint_offsets=dict(case.get("joint_offsets", {})),
            imu_noise_scale=float(case.get("imu_noise_scale", 1.0)),
            imu_bias_scale=float(case.get("imu_bias_scale", 1.0)),
        )
        result = run_simulation(library, urdf, config)
        summary = dict(result.summary)
        summary.update(case=case["name"], regulator=case["regulator"], pushes=push_records(pushes))
        summary["ran_with"] = run_identity(case)
        write_run(folder, result, config.velocity, pushes, summary)
        times, pelvis = result.logs["pelvis"]
        v_step, t_step = step_velocities(times, pelvis, result.logs["phase"][1])
        return _record(case, summary, t_step, v_step)
    except Exception as e:  # one failed case must not sink the study
        return {
            "case": case,
            "ok": False,
            "error": f"{type(e).__name__}: {e}",
            "trace": traceback.format_exc(),
        }


def load_results(folder: str | Path) -> list[dict]:
    """A study folder's results.json, checked to be a list of run records."""
    path = Path(folder) / "results.json"
    try:
        records = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise ExotoolsError(f"cannot read {path}: {e}") from None
    if not isinstance(records, list) or not all(
        isinstance(r, dict) and isinstance(r.get("case"), dict) and "name" in r["case"]
        for r in records
    ):
        raise ExotoolsError(f"{path}: not a study's results (a list of run records)")
    return records


def settle_time(
    t_step: np.ndarray, v_step: np.ndarray, target: float, after: float, band: float = 0.01
) -> float | None:
    """Seconds after `after` until every later step velocity stays within `band` of target."""
    t_step, v_step = np.asarray(t_step), np.asarray(v_step)
    mask = t_step >= after
    if not np.any(mask):
        return None
    inside = np.abs(v_step[mask] - target) <= band
    if not inside[-1]:
        return None
    last_out = np.nonzero(~inside)[0]
    first = 0 if len(last_out) == 0 else last_out[-1] + 1
    return float(t_step[mask][first] - after)


def run_identity(case: dict) -> dict:
    """What decides a case's result: its parameters, its library's and the code's hashes."""
    return {
        "parameters": finite_or_none(case),
        "library_sha256": file_sha256(case["library"]),
        "code_sha256": code_sha256(),
    }


def finished_case(case: dict, out_dir: Path) -> dict | None:
    """The result record of a case whose folder is complete and was run with the same
    parameters, library and code (a resumed sweep skips it); None when it must run."""
    from exotools.simulation.summary import step_velocities

    folder = Path(out_dir) / case_folder(case["name"])
    summary_file, log_file = folder / "summary.json", folder / "log.npz"
    if not (summary_file.exists() and log_file.exists()):
        return None
    try:
        summary = json.loads(summary_file.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError):
        return None  # unreadable: run it again
    if not isinstance(summary, dict) or summary.get("ran_with") != run_identity(case):
        return None
    with np.load(log_file, allow_pickle=False) as log:
        v_step, t_step = step_velocities(log["pelvis_t"], log["pelvis"], log["phase"])
    return _record(case, summary, t_step, v_step, resumed=True)


def run_study(
    study: Study, out_dir: Path, jobs: int = 1, on_result=None, executor=None
) -> list[dict]:
    """Run every case not already finished in `out_dir` (local processes, or the given
    ExecutorChoice), then write figures and results.md."""
    from exotools.executor import ExecutorChoice, run_all

    out_dir.mkdir(parents=True, exist_ok=True)
    choice = executor or ExecutorChoice(jobs=jobs)
    results, todo = [], []
    for case in study.cases:
        done = finished_case(case, out_dir)
        if done is not None:
            results.append(done)
            if on_result:
                on_result(done)
        else:
            todo.append((case, str(out_dir), case["name"] in study.recordings))
    for r in run_all(choice, run_case, todo):
        results.append(r)
        if on_result:
            on_result(r)
    order = {c["name"]: i for i, c in enumerate(study.cases)}
    results.sort(key=lambda r: order[r["case"]["name"]])
    atomic_write_text(out_dir / "results.json", strict_json(results))
    write_outputs(study, results, out_dir)
    return results


def write_outputs(study: Study, results: list[dict], out_dir: Path) -> None:
    """A study folder's figures (or envelope) and results.md, from its run records."""
    if study.envelope:
        write_envelope(results, out_dir, study.title)
    else:
        write_figures(study, results, out_dir)
    write_results_table(study, results, out_dir)


def render_study(study: Study, out_dir: Path) -> list[dict]:
    """Rewrite a finished study folder's figures and results.md from its results.json, with
    no simulation: a figure or table changed after the run, drawn on the same runs."""
    results = load_results(out_dir)
    expected = {c["name"] for c in study.cases}
    held = {r["case"]["name"] for r in results}
    if held != expected:
        missing, extra = sorted(expected - held), sorted(held - expected)
        raise ExotoolsError(
            f"{out_dir} does not hold exactly the cases of {study.source}"
            f" (missing: {missing[:3]}, not in the study: {extra[:3]}); run the study first"
        )
    write_outputs(study, results, out_dir)
    return results


def _groups(results: list[dict]) -> dict[str, list[dict]]:
    """Runs by case over seeds (the case's own name when it has no seeds)."""
    groups: dict[str, list[dict]] = {}
    for r in results:
        groups.setdefault(r["case"].get("group", r["case"]["name"]), []).append(r)
    return groups


def _running_rms(target: float, v: np.ndarray) -> np.ndarray:
    errors = target - v
    return np.sqrt(np.cumsum(errors**2) / np.arange(1, len(errors) + 1))


def write_figures(study: Study, results: list[dict], out_dir: Path) -> None:
    """The study's figures, PNG and SVG, with the paper's axes: per case, the mean over its
    seeds (a line) and their range (a band), each fall marked where it happened."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    for kind in study.figures:
        if kind in ("estimator", "outcome"):
            draw = _estimator_figure if kind == "estimator" else _outcome_figure
            fig = draw(study, results, plt)
            stem = study.name if kind == study.figures[0] else f"{study.name}_{kind}"
            for ext in ("png", "svg"):
                fig.savefig(out_dir / f"{stem}.{ext}", dpi=120)
            plt.close(fig)
            continue
        fig, ax = plt.subplots(figsize=(10, 5.5), constrained_layout=True)
        marked_on, marked_push = set(), set()
        for group, runs in _groups([r for r in results if r["ok"]]).items():
            target = runs[0]["case"]["velocity"]
            series = []
            for r in runs:
                t, v = np.asarray(r["t_step"]), np.asarray(r["v_step"])
                series.append((t, _running_rms(target, v) if kind == "rms" else v))
            falls = [r["summary"]["fell_at_s"] for r in runs if r["summary"]["fell"]]
            label = group + (f" ({len(runs)} seeds)" if len(runs) > 1 else "")
            if falls:
                label += f", fell {len(falls)}×"
            end = max((t[-1] for t, _ in series if len(t)), default=0.0)
            grid = np.arange(0.0, end, 0.25)
            stacked = np.array(
                [np.interp(grid, t, y, left=np.nan, right=np.nan) for t, y in series if len(t)]
            )
            if stacked.size:
                with warnings.catch_warnings():  # columns where every seed had fallen
                    warnings.simplefilter("ignore", RuntimeWarning)
                    mean = np.nanmean(stacked, axis=0)
                    low, high = np.nanmin(stacked, axis=0), np.nanmax(stacked, axis=0)
                (line,) = ax.plot(grid, mean, "-", lw=1.5, label=label)
                if len(series) > 1:
                    ax.fill_between(grid, low, high, color=line.get_color(), alpha=0.2, lw=0)
                if kind != "rms":
                    ax.axhline(target, color=line.get_color(), ls="--", lw=0.8)
                for at in falls:
                    y = np.interp(at, grid, mean) if np.isfinite(mean).any() else target
                    ax.plot([at], [y], "x", color=line.get_color(), ms=9, mew=2)
            for r in runs:
                on = r["summary"].get("regulator_on_at_s")
                if on is not None and on not in marked_on:
                    ax.axvline(on, color="tab:green", lw=1)
                    marked_on.add(on)
                for push in r["summary"].get("pushes", []):
                    span = (push["start_s"], push["start_s"] + push["duration_s"])
                    if span not in marked_push:
                        ax.axvspan(*span, color="tab:red", alpha=0.15)
                        marked_push.add(span)
        if marked_on:
            ax.plot([], [], color="tab:green", lw=1, label="forward regulator on")
        if any(r["ok"] and r["summary"]["fell"] for r in results):
            ax.plot([], [], "kx", ms=9, mew=2, label="a fall")
        ylabel = (
            "running RMS forward-velocity error [m/s]"
            if kind == "rms"
            else "forward velocity, step average [m/s]"
        )
        ax.set(xlabel="t [s]", ylabel=ylabel, title=study.title)
        ax.legend(fontsize=8)
        stem = study.name if kind == study.figures[0] else f"{study.name}_{kind}"
        for ext in ("png", "svg"):
            fig.savefig(out_dir / f"{stem}.{ext}", dpi=120)
        plt.close(fig)


def _estimator_figures(runs: list[dict]) -> dict[str, list[float]]:
    """Per run of a case: the estimator's step-averaged and instantaneous forward-velocity
    errors, and the |steady-state error| of the runs that walked."""
    out: dict[str, list[float]] = {"step": [], "rmse": [], "error": []}
    for r in runs:
        s = r["summary"]
        if s.get("estimator_step_velocity_error") is not None:
            out["step"].append(abs(s["estimator_step_velocity_error"]))
        if s.get("estimator_velocity_rmse"):
            out["rmse"].append(s["estimator_velocity_rmse"]["forward"])
        if not s["fell"]:
            out["error"].append(abs(s["steady_state_error"]))
    return out


def _estimator_figure(study: Study, results: list[dict], plt):
    """Per case (x axis): the estimator's forward-velocity errors and the regulated speed's
    |steady-state error|, each seed a point, falls counted: where estimation stops being good
    enough for the regulators."""
    groups = _groups([r for r in results if r["ok"]])
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(10, 7), sharex=True, constrained_layout=True)
    for x, runs in enumerate(groups.values()):
        f = _estimator_figures(runs)
        for values, marker, color, label in (
            (f["step"], "o", "tab:blue", "step-averaged"),
            (f["rmse"], "s", "tab:orange", "instantaneous RMSE"),
        ):
            top.plot(
                [x] * len(values),
                values,
                marker,
                color=color,
                ms=5,
                alpha=0.8,
                label=label if x == 0 else None,
            )
        bottom.plot(
            [x] * len(f["error"]),
            f["error"],
            "o",
            color="tab:green",
            ms=5,
            label="|steady-state error|" if x == 0 else None,
        )
        fell = sum(r["summary"]["fell"] for r in runs)
        if fell:
            bottom.annotate(
                f"fell {fell}/{len(runs)}",
                (x, 1e-4),
                textcoords="offset points",
                xytext=(0, 6),
                ha="center",
                color="tab:red",
                fontsize=8,
            )
    for ax, band, text in (
        (top, 0.005, "0.005 (step-averaged bound)"),
        (bottom, 0.01, "0.01 band"),
    ):
        ax.axhline(band, color="k", ls="--", lw=0.8, label=text)
        ax.set_yscale("log")  # errors are magnitudes; a zero would sit at the axis' floor
        ax.set_ylim(bottom=1e-4)
        ax.legend(fontsize=8)
    top.set(ylabel="estimator forward-velocity error [m/s]", title=study.title)
    bottom.set(ylabel="regulated speed: |steady-state error| [m/s]")
    bottom.set_xticks(range(len(groups)), list(groups), rotation=20, ha="right", fontsize=8)
    return fig


def _spread_rows(y: float, n: int) -> np.ndarray:
    """n points' heights about row y, a little apart, so that equal values stay countable."""
    return y + 0.09 * (np.arange(n) - (n - 1) / 2)


def _row_note(ax, y: float, text: str, color: str) -> None:
    """A note at the right end of row y."""
    ax.annotate(
        text,
        (0.99, y),
        xycoords=("axes fraction", "data"),
        ha="right",
        va="center",
        color=color,
        fontsize=8,
    )


def _outcome_figure(study: Study, results: list[dict], plt):
    """Per case (a row): each seed's steady-state error and settle time against the 0.01 m/s
    band and the 20 s of the paper's claims, and its falls: many cases over seeds at a glance,
    where their velocity traces would overlap."""
    groups = _groups([r for r in results if r["ok"]])
    fig, (left, right) = plt.subplots(
        1,
        2,
        figsize=(11, 1.6 + 0.42 * len(groups)),
        sharey=True,
        constrained_layout=True,
        gridspec_kw={"width_ratios": (3, 2)},
    )
    widest = 0.012
    for y, runs in enumerate(groups.values()):
        figures = [_case_figures(r) for r in runs]
        walked = [f for f in figures if not f["fell"]]
        errors = [f["error"] for f in walked]
        widest = max([widest, *(abs(e) for e in errors)])
        left.plot(errors, _spread_rows(y, len(errors)), "o", color="tab:blue", ms=5, alpha=0.7)
        falls = sorted(f["fell_at"] for f in figures if f["fell"])
        if falls:
            times = ", ".join(f"{t:.1f}" for t in falls)
            _row_note(left, y, f"fell {len(falls)}/{len(runs)} at {times} s", "tab:red")
        if runs[0]["summary"].get("regulator_on_at_s") is None:
            continue  # no forward regulator: nothing settles
        settles = [f["settle"] for f in walked if f["settle"] is not None]
        right.plot(settles, _spread_rows(y, len(settles)), "o", color="tab:green", ms=5, alpha=0.7)
        never = len(walked) - len(settles)
        if never:
            _row_note(right, y, f"{never} never settled", "tab:orange")
    left.axvspan(-0.01, 0.01, color="tab:green", alpha=0.1, lw=0)
    left.annotate(
        "±0.01 m/s", (-0.01, 0.99), xycoords=("data", "axes fraction"), va="top", fontsize=8
    )
    left.axvline(0.0, color="k", lw=0.6)
    left.set_xlim(-2.2 * widest, 2.2 * widest)  # room on the right for the falls' text
    left.set_ylim(len(groups) - 0.5, -0.7)  # top to bottom in the study's order
    left.set(xlabel="steady-state error, each seed that walked [m/s]", title=study.title)
    right.axvline(20.0, color="k", ls="--", lw=0.8)
    right.annotate(" 20 s", (20.0, 0.99), xycoords=("data", "axes fraction"), va="top", fontsize=8)
    right.set(xlabel="settle time after switch-on, each seed [s]")
    right.set_xlim(left=0.0)
    left.set_yticks(range(len(groups)), list(groups), fontsize=8)
    return fig


def _case_figures(r: dict) -> dict:
    """What a results row shows for one run; None where the figure does not apply."""
    s = r["summary"]
    on = s.get("regulator_on_at_s")  # None: no forward regulator in this case
    out = {"fell": s["fell"], "fell_at": s.get("fell_at_s"), "error": None, "rms": None}
    out["settle"] = None
    if s["fell"]:
        return out
    out["error"] = s["steady_state_error"]
    if on is not None:
        value = s.get("velocity_rms_error_after_regulator_on")
        out["rms"] = value if value is not None and math.isfinite(value) else None
        out["settle"] = settle_time(r["t_step"], r["v_step"], r["case"]["velocity"], on)
    return out


def _spread(values: list[float], fmt: str) -> str:
    """mean ± half the range over seeds ("–" when there is none)."""
    if not values:
        return "–"
    mean, half = float(np.mean(values)), (max(values) - min(values)) / 2
    return f"{mean:{fmt}} ± {half:{fmt.lstrip('+')}}" if len(values) > 1 else f"{mean:{fmt}}"


def _seeds_table(results: list[dict]) -> list[str]:
    """One row per case over its seeds: falls, and mean ± half-range of each figure over the
    runs that walked (never settled counts as a miss)."""
    groups: dict[str, list[dict]] = {}
    for r in results:
        if "group" in r["case"]:
            groups.setdefault(r["case"]["group"], []).append(r)
    if not groups:
        return []
    lines = [
        "",
        "## Over seeds",
        "",
        "Mean ± half the range over the seeds that walked; settle counts the seeds that settled.",
        "",
        "| case | seeds | fell | steady-state error [m/s] | RMS error after on [m/s] | "
        "settle [s] (settled/walked) |",
        "|---|---|---|---|---|---|",
    ]
    for name, runs in groups.items():
        done = [_case_figures(r) for r in runs if r["ok"]]
        failed = len(runs) - len(done)
        walked = [f for f in done if not f["fell"]]
        fell = sum(f["fell"] for f in done)
        fell_text = f"{fell}" + (f" (+{failed} failed to run)" if failed else "")
        settles = [f["settle"] for f in walked if f["settle"] is not None]
        has_on = any(f["rms"] is not None for f in walked)
        settle_text = "–"
        if has_on:
            settle_text = f"{_spread(settles, '.1f')} ({len(settles)}/{len(walked)})"
        lines.append(
            f"| {name} | {len(runs)} | {fell_text} | "
            f"{_spread([f['error'] for f in walked], '+.4f')} | "
            f"{_spread([f['rms'] for f in walked if f['rms'] is not None], '.4f')} | "
            f"{settle_text} |"
        )
    return lines


def write_results_table(study: Study, results: list[dict], out_dir: Path) -> None:
    """results.md: one row per run, and one per case over its seeds."""
    lines = [
        f"# {study.title}",
        "",
        f"Study file: `{study.source}`. Steady-state error: target minus the mean velocity over the "
        "last 10 steps. RMS error: over the steps after the forward regulator switches on. "
        "Settle: seconds after it switches on until every later step average stays within 0.01 m/s. "
        "Runs that fell, and runs without a forward regulator, show no such figures (–).",
        "",
        "| case | fell | fell at [s] | steady-state error [m/s] | RMS error after on [m/s] | settle [s] |",
        "|---|---|---|---|---|---|",
    ]
    for r in results:
        name = r["case"]["name"]
        if not r["ok"]:
            lines.append(f"| {name} | run failed: {r['error']} | | | | |")
            continue
        f = _case_figures(r)
        lines.append(
            f"| {name} | {'yes' if f['fell'] else 'no'} | "
            f"{'–' if f['fell_at'] is None else format(f['fell_at'], '.1f')} | "
            f"{'–' if f['error'] is None else format(f['error'], '+.4f')} | "
            f"{'–' if f['rms'] is None else format(f['rms'], '.4f')} | "
            f"{'–' if f['settle'] is None else format(f['settle'], '.1f')} |"
        )
    lines += _seeds_table(results)
    if "estimator" in study.figures:
        lines += [
            "",
            "## Estimator",
            "",
            "Mean ± half the range over the seeds of the estimator's forward-velocity error "
            "(step-averaged, and instantaneous RMSE) and of the regulated |steady-state error|.",
            "",
            "| case | step-averaged [m/s] | RMSE [m/s] | abs. steady-state error [m/s] |",
            "|---|---|---|---|",
        ]
        for name, runs in _groups([r for r in results if r["ok"]]).items():
            f = _estimator_figures(runs)
            lines.append(
                f"| {name} | {_spread(f['step'], '.4f')} | {_spread(f['rmse'], '.4f')} | "
                f"{_spread(f['error'], '.4f')} |"
            )
    atomic_write_text(out_dir / "results.md", "\n".join(lines) + "\n")
