"""Running a study: its cases in parallel, resumed where finished, into one folder."""

from __future__ import annotations

import json
import traceback
from pathlib import Path

import numpy as np

from exotools.atomic import atomic_write_text
from exotools.errors import ExotoolsError
from exotools.provenance import strict_json
from exotools.studies.envelope import write_envelope
from exotools.studies.figures import write_figures
from exotools.studies.study_file import Study, case_folder, case_scenario
from exotools.studies.tables import write_results_table

#: what `study publish` writes beside a published study's files: where they came from and each
#: one's SHA-256 (a folder holding one is a copy, not a run)
MANIFEST = "manifest.json"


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


def _step_series(logs: dict) -> tuple[np.ndarray, np.ndarray]:
    """A run's step-averaged forward velocities and their times, from its logs."""
    from exotools.simulation.summary import step_velocities

    times, pelvis = logs["pelvis"]
    v_step, t_step = step_velocities(times, pelvis, logs["phase"][1])
    return t_step, v_step


def lost_case(case: dict, out_dir: str) -> dict:
    """The record of a case whose worker process died, alone, while running it."""
    return {
        "case": case,
        "ok": False,
        "error": "its worker process died while running it (killed, out of memory or crashed), "
        "twice: the second time alone",
    }


def run_case(case: dict, out_dir: str) -> dict:
    """Worker: run one case's scenario into out_dir/<case>/ and return its result record.

    Pure: configuration in, files and a result record out. Failures come back as records.
    """
    from exotools.simulation.runner import run

    folder = Path(out_dir) / case_folder(case["name"])
    try:
        outcome = run(case_scenario(case), folder, label={"case": case["name"]})
        return _record(case, outcome.summary, *_step_series(outcome.result.logs))
    except Exception as e:  # one failed case must not sink the study
        return {
            "case": case,
            "ok": False,
            "error": f"{type(e).__name__}: {e}",
            "trace": traceback.format_exc(),
        }


#: the largest results.json read (the biggest committed one is a few MB)
MAX_RESULTS_BYTES = 256 << 20


def load_results(folder: str | Path) -> list[dict]:
    """A study folder's results.json, checked to be a list of run records."""
    from exotools.safe_read import read_regular

    path = Path(folder) / "results.json"
    try:
        records = json.loads(read_regular(path, MAX_RESULTS_BYTES, "study results"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise ExotoolsError(f"cannot read {path}: {e}") from None
    except RecursionError:
        raise ExotoolsError(f"cannot read {path}: nested too deeply") from None
    if not isinstance(records, list):
        raise ExotoolsError(f"{path}: not a study's results (a list of run records)")
    for k, record in enumerate(records):
        problem = record_problem(record)
        if problem:
            raise ExotoolsError(f"{path}: record {k} is not a run record: {problem}")
    return records


def record_problem(record) -> str | None:
    """What makes `record` not a run record (a case with a name, `ok`; a finished run's
    summary with its `fell` and `fell_at_s`, and step times and velocities, numbers of one
    length; a failed run's error), or None."""
    if not isinstance(record, dict) or not isinstance(record.get("case"), dict):
        return "no case table"
    if not isinstance(record["case"].get("name"), str):
        return "its case has no name"
    if not isinstance(record.get("ok"), bool):
        return "no ok flag"
    if not record["ok"]:
        return None if isinstance(record.get("error"), str) else "a failed run without its error"
    summary = record.get("summary")
    if not isinstance(summary, dict) or not isinstance(summary.get("fell"), bool):
        return "no summary with its fell flag"
    fell_at = summary.get("fell_at_s")
    if summary["fell"] != (fell_at is not None) or not (
        fell_at is None or (isinstance(fell_at, int | float) and not isinstance(fell_at, bool))
    ):
        return "fell and fell_at_s disagree"
    series = [record.get("t_step"), record.get("v_step")]
    if not all(
        isinstance(s, list)
        and all(isinstance(x, int | float) and not isinstance(x, bool) for x in s)
        for s in series
    ) or len(series[0]) != len(series[1]):
        return "t_step and v_step must be lists of numbers of one length"
    return None


def case_identity(case: dict) -> tuple[str, str, dict]:
    """What decides a case's result: its resolved scenario's hash (the library's content hash
    among its inputs), the code's hash and the installed versions."""
    from exotools.provenance import code_sha256, versions
    from exotools.simulation.scenario import ran_with, resolve

    return ran_with(resolve(case_scenario(case)))["scenario_sha256"], code_sha256(), versions()


def _log_is_whole(series: dict) -> bool:
    """A run's logged pelvis and phase: rows of the shape a run writes, one per sample time, at
    least one (a log of 0 rows, or of 1-D arrays, is not a finished run)."""
    pelvis_t, pelvis, phase_t, phase = (
        series[k] for k in ("pelvis_t", "pelvis", "phase_t", "phase")
    )
    return (
        pelvis_t.ndim == 1
        and phase_t.ndim == 1
        and pelvis.ndim == 2
        and phase.ndim == 2
        and len(pelvis_t) > 0
        and pelvis.shape[0] == len(pelvis_t)
        and phase.shape[0] == len(phase_t) > 0
        and pelvis.shape[1] >= 6
        and phase.shape[1] >= 4
        and bool(np.all(np.isfinite(pelvis_t)))
    )


def finished_case(case: dict, out_dir: Path) -> dict | None:
    """The result record of a case whose folder is complete and whose resolved scenario, code
    and installed versions are the case's (a resumed sweep skips it); None when it must run:
    missing, unreadable, truncated or run with anything else."""
    import zipfile

    from exotools.atomic_folder import recover
    from exotools.safe_read import MAX_RUN_LOG_BYTES, load_npz, read_regular
    from exotools.simulation.summary import step_velocities

    folder = Path(out_dir) / case_folder(case["name"])
    recover(folder)
    summary_file, log_file = folder / "summary.json", folder / "log.npz"
    if not (summary_file.exists() and log_file.exists()):
        return None
    if case.get("record_html") and not (folder / "recording.html").is_file():
        return None  # a recording asked for since: the run is done again to make it
    try:
        summary = json.loads(read_regular(summary_file, MAX_RUN_LOG_BYTES, "run summary"))
        ran = summary["ran_with"]
        if (ran["scenario_sha256"], ran["code_sha256"], ran.get("versions")) != case_identity(case):
            return None
        log = load_npz(log_file, MAX_RUN_LOG_BYTES, "run log")
        series = {k: log[k] for k in ("pelvis_t", "pelvis", "phase_t", "phase")}
        if not _log_is_whole(series) or abs(
            float(series["pelvis_t"][-1]) - float(summary["duration_s"])
        ) > 1e-9:  # fmt: skip
            return None  # a log cut short of the run its summary describes
        v_step, t_step = step_velocities(series["pelvis_t"], series["pelvis"], series["phase"])
    except (
        OSError, ValueError, KeyError, TypeError, IndexError, EOFError, RecursionError,
        zipfile.BadZipFile, ExotoolsError,
    ):  # fmt: skip
        return None  # unreadable, truncated, not a regular file: run it again
    return _record(case, summary, t_step, v_step, resumed=True)


#: the files a run writes into its folder (exotools.simulation.runner.run)
RUN_FILES = frozenset(
    {"log.npz", "summary.json", "velocity.png", "recording.html", "adaptive_weights.npz"}
)


def owned_by_study(study: Study, entry: Path) -> bool:
    """Whether `entry`, in a study's output folder, is one `run_study` writes: a run's folder
    (of any case: a resumed study may have dropped some), the study's results, table and
    figures."""
    if entry.is_symlink():
        return False
    if entry.is_dir():
        return all(p.name in RUN_FILES or p.name.startswith(".") for p in entry.iterdir())
    if entry.name == "results.json":
        try:
            load_results(entry.parent)
        except ExotoolsError:
            return False
        return True
    if entry.name == "results.md":
        from exotools.safe_read import read_regular

        try:
            head = read_regular(entry, 1 << 20, "results table", follow_symlinks=False)
        except ExotoolsError:
            return False
        return head.startswith(b"# ") and b"Study file: `" in head
    if study.envelope and (
        entry.name == "envelope.md"
        or (entry.suffix in (".png", ".svg") and entry.stem in study.figure_stems)
    ):
        return True  # write_envelope's table and figures
    return entry.suffix in (".png", ".svg") and entry.stem.startswith(study.name)


def run_study(
    study: Study, out_dir: Path, jobs: int = 1, on_result=None, executor=None
) -> list[dict]:
    """Run every case not already finished in `out_dir` (local processes, or the given
    ExecutorChoice), then write figures and results.md."""
    from exotools.atomic_folder import locked

    with locked(out_dir):
        return _run_study_locked(study, out_dir, jobs, on_result, executor)


def _run_study_locked(study: Study, out_dir: Path, jobs: int, on_result, executor) -> list[dict]:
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
            todo.append((case, str(out_dir)))
    for r in run_all(choice, run_case, todo, on_lost=lost_case):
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
    from exotools.studies.criteria import paper_criteria

    criteria = paper_criteria()
    if study.envelope:
        stems = write_envelope(results, out_dir, study.title)
    else:
        stems = write_figures(study, results, out_dir, criteria)
    write_results_table(study, results, out_dir, criteria, stems)


def render_study(study: Study, out_dir: Path) -> list[dict]:
    """Rewrite a finished study folder's figures and results.md from its results.json, with
    no simulation: a figure or table changed after the run, drawn on the same runs.

    A published folder (results/<study>/, with a manifest) is refused: its files are copies
    of a run's; render the run's folder and publish it again."""
    if (out_dir / MANIFEST).exists():
        raise ExotoolsError(
            f"{out_dir} is a published folder: its files are copies of a run's ({MANIFEST}); "
            "render the run's folder (exotools study run --out DIR), then publish it again"
        )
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
