"""Do two runs of a study agree? Case by case, on every simulated number, not on timing.

Two sweeps of the same study with the same seeds must give the same results whatever ran them
(a local pool, a Dask cluster, a sweep that was killed and resumed): the same case records and
bit-identical logs. Wall-clock figures are the only thing allowed to differ, and so are the
names of the files a case read (their contents are compared by hash).

When they differ, `difference_cause` says first which of what decides a run differs: the
library (its content hash), the code, the installed versions or the scenario.
"""

from __future__ import annotations

from pathlib import Path
from typing import NamedTuple

import numpy as np

from exotools.errors import ExotoolsError
from exotools.simulation.scenario import FILE_KEYS, IDENTITY_HASHES, OUTPUT_KEYS

TIMING_KEYS = {"wall_time_s", "real_time_factor"}
#: the file hashes two runs must share (the scenario's identity ones, and its own hash)
COMPARED_HASHES = {*IDENTITY_HASHES, "scenario_sha256"}
#: what a run records of where it ran, not what it simulated: named as a cause, not compared
PROVENANCE_KEYS = {"commit", "versions", "library_created_by", "machine"}
RECORD_KEYS = ("case", "ok", "t_step", "v_step")


def _load(folder: Path) -> dict[str, dict]:
    from exotools.studies.running import load_results

    return {r["case"]["name"]: r for r in load_results(folder)}


def _summary(record: dict) -> dict:
    """The simulated figures and what they ran with, less timing, the commit, the code's hash
    and the hashes of files whose resolved values are compared instead (an edit that changes
    no number must not make two runs differ)."""
    summary = {k: v for k, v in record.get("summary", {}).items() if k not in TIMING_KEYS}
    if isinstance(summary.get("ran_with"), dict):
        summary["ran_with"] = {
            k: _without_file_names(v) if k == "scenario" else v
            for k, v in summary["ran_with"].items()
            if k not in PROVENANCE_KEYS and (not k.endswith("_sha256") or k in COMPARED_HASHES)
        }
    return summary


def _without_file_names(table):
    """A case or scenario table less the names of the files it reads (their hashes decide)."""
    if not isinstance(table, dict):
        return table
    return {k: v for k, v in table.items() if k not in FILE_KEYS}


def _record_part(record: dict, key: str):
    return _without_file_names(record.get(key)) if key == "case" else record.get(key)


def _same_logs(a: Path, b: Path) -> bool:
    """Whether two log.npz files hold the same arrays, bit for bit; False when either is
    truncated or unreadable."""
    from exotools.safe_read import MAX_RUN_LOG_BYTES, load_npz

    try:
        la, lb = (load_npz(p, MAX_RUN_LOG_BYTES, "run log") for p in (a, b))
    except ExotoolsError:
        return False
    return set(la) == set(lb) and all(np.array_equal(la[k], lb[k]) for k in la)


class Comparison(NamedTuple):
    """What `compare_sweeps` found."""

    cases: int  #: cases in both folders, compared
    differences: list[str]  #: one line per difference
    logs: int  #: of those cases, how many had a log.npz in both folders to compare bit by bit


def compare_sweeps(
    folder_a: str | Path, folder_b: str | Path, common_only: bool = False
) -> Comparison:
    """Compare two study output folders case by case: records, summaries and, where both hold
    one, the logs.

    A case in only one folder is a difference, unless `common_only` (a partial rerun: some
    cases of a study run again, compared with the full run)."""
    from exotools.studies.study_file import case_folder

    a, b = _load(folder_a), _load(folder_b)
    differences = []
    if not common_only:
        differences += [f"only in {folder_a}: {n}" for n in sorted(set(a) - set(b))]
        differences += [f"only in {folder_b}: {n}" for n in sorted(set(b) - set(a))]
    common = sorted(set(a) & set(b))
    logs_compared = 0
    for name in common:
        ra, rb = a[name], b[name]
        for key in RECORD_KEYS:
            if _record_part(ra, key) != _record_part(rb, key):
                differences.append(f"{name}: {key} differs")
        sa, sb = _summary(ra), _summary(rb)
        if sa != sb:
            keys = sorted(k for k in sa.keys() | sb.keys() if sa.get(k) != sb.get(k))
            largest = _largest_difference({k: (sa.get(k), sb.get(k)) for k in keys})
            differences.append(f"{name}: summary differs ({', '.join(keys)}){largest}")
        logs = [Path(f) / case_folder(name) / "log.npz" for f in (folder_a, folder_b)]
        if all(p.exists() for p in logs):
            logs_compared += 1
            if not _same_logs(*logs):
                differences.append(f"{name}: log.npz differs (or is unreadable)")
    return Comparison(len(common), differences, logs_compared)


def _numbers(value) -> list[float] | None:
    """A summary value's numbers, flattened, or None when it holds anything else."""
    if isinstance(value, bool) or value is None:
        return None
    if isinstance(value, int | float):
        return [float(value)]
    if isinstance(value, list):
        flat = [_numbers(v) for v in value]
        return None if any(f is None for f in flat) else [x for f in flat for x in f]
    return None


def _largest_difference(pairs: dict[str, tuple]) -> str:
    """ "; largest: KEY ABS abs, REL rel" over the differing numeric figures of one case, the
    size a reader needs to tell rounding from a different run; "" when none is numeric."""
    worst = None
    for key, (a, b) in pairs.items():
        na, nb = _numbers(a), _numbers(b)
        if na is None or nb is None or len(na) != len(nb):
            continue
        for x, y in zip(na, nb, strict=True):
            absolute = abs(x - y)
            relative = absolute / max(abs(x), abs(y)) if absolute else 0.0
            if worst is None or relative > worst[2]:
                worst = (key, absolute, relative)
    if worst is None:
        return ""
    return f"; largest: {worst[0]} {worst[1]:.2g} abs, {worst[2]:.2g} rel"


def _ran_with(record: dict) -> dict:
    ran = record.get("summary", {}).get("ran_with") if isinstance(record, dict) else None
    return ran if isinstance(ran, dict) else {}


def library_of(ran: dict) -> str:
    """The library a run records, for a message: its content hash (12 digits), or for an older
    run that records none, its file's hash."""
    if ran.get("library_content_sha256"):
        return f"content {ran['library_content_sha256'][:12]}"
    if ran.get("library_sha256"):
        return f"file {ran['library_sha256'][:12]} (no content hash recorded)"
    return "not recorded"


def _scenario_of(ran: dict) -> dict:
    """What a run's resolved scenario decides, less the library (named apart) and file names."""
    scenario = ran.get("scenario")
    if isinstance(scenario, dict):
        scenario = {
            k: v for k, v in scenario.items() if k not in FILE_KEYS and k not in OUTPUT_KEYS
        }
    return {
        "scenario": scenario,
        **{k: ran.get(k) for k in ("gains", "estimator_settings", "plant")},
        **{k: ran.get(k) for k in IDENTITY_HASHES if k != "library_content_sha256"},
    }


def _commit(ran: dict) -> str:
    """A run's commit, short, with its "+dirty" mark."""
    commit = str(ran.get("commit", "not recorded"))
    return commit[:12] + ("+dirty" if commit.endswith("+dirty") else "")


def _versions_text(a: dict | None, b: dict | None) -> str:
    if not isinstance(a, dict) or not isinstance(b, dict):
        return "not recorded" if a is None else "not recorded by the other"
    names = [k for k in a.keys() | b.keys() if a.get(k) != b.get(k)]
    return ", ".join(f"{k} {a.get(k)} against {b.get(k)}" for k in sorted(names))


def difference_cause(folder_a: str | Path, folder_b: str | Path) -> str:
    """One line: which of what decides a run differs between the common cases of two study
    folders, in the order library, code, versions, scenario (each with its first instance),
    or that they record the same of all four."""
    a, b = _load(folder_a), _load(folder_b)
    common = sorted(set(a) & set(b))
    found: dict[str, tuple[int, str]] = {}

    def note(cause: str, text: str) -> None:
        count, first = found.get(cause, (0, text))
        found[cause] = (count + 1, first)

    for name in common:
        ra, rb = _ran_with(a[name]), _ran_with(b[name])
        if library_of(ra) != library_of(rb):
            note("library", f"{library_of(ra)} against {library_of(rb)}")
        if ra.get("code_sha256") != rb.get("code_sha256"):
            note("code", f"commit {_commit(ra)} against {_commit(rb)}")
        if ra.get("versions") != rb.get("versions"):
            note("versions", _versions_text(ra.get("versions"), rb.get("versions")))
        if ra.get("machine") != rb.get("machine"):
            note("machine", _versions_text(ra.get("machine"), rb.get("machine")))
        sa, sb = _scenario_of(ra), _scenario_of(rb)
        if sa != sb:
            keys = sorted(k for k in sa if sa[k] != sb[k])
            note("scenario", f"{name}: {', '.join(keys)}")
    if not found:
        return "cause: none recorded (the same library, code, versions and scenario in both)"
    parts = []
    for cause in ("library", "code", "versions", "machine", "scenario"):
        if cause in found:
            count, first = found[cause]
            parts.append(f"the {cause} differs ({first}; {count} of {len(common)} cases)")
    return "cause: " + "; ".join(parts) + f" ({folder_a} against {folder_b})"


def library_mismatch(folder: str | Path, library: str | Path) -> str | None:
    """One line when the runs of a study folder record another library than `library` (its
    content hash, or for older runs its file hash); None when every run ran on it."""
    from exotools.gait.library import GaitLibrary
    from exotools.provenance import file_sha256

    lib = GaitLibrary.load(library)
    content, file_hash = lib.content_sha256(), file_sha256(library)
    records = list(_load(folder).values())
    other = [
        r
        for r in records
        if _ran_with(r).get("library_content_sha256", None) not in (None, content)
        or (
            not _ran_with(r).get("library_content_sha256")
            and _ran_with(r).get("library_sha256") != file_hash
        )
    ]
    if not other:
        return None
    return (
        f"{folder} ran on another library than {library}: {len(other)} of {len(records)} runs "
        f"record {library_of(_ran_with(other[0]))}, {library} has content {content[:12]}"
    )
