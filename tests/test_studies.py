"""Studies: parse, run in parallel, one failing case does not sink the rest, figures and report."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from exotools.errors import ExotoolsError
from exotools.studies import load_study, run_study, settle_time


def test_settle_time():
    t = [1, 2, 3, 4, 5, 6]
    v = [0.10, 0.12, 0.145, 0.13, 0.142, 0.148]
    assert settle_time(t, v, 0.15, after=2.0) == pytest.approx(3.0)  # inside from t = 5 on
    assert settle_time(t, [0.1] * 6, 0.15, after=0.0) is None


def test_bad_study_files_name_the_problem(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[study]\nname='x'\n[[case]]\nvelocity=0.1\nregulator='none'\nwobble=1\n")
    with pytest.raises(ExotoolsError, match="unknown key 'wobble'"):
        load_study(bad)
    bad.write_text("[study]\nname='x'\n[[case]]\nregulator='none'\n")
    with pytest.raises(ExotoolsError, match="missing key 'velocity'"):
        load_study(bad)


def test_study_runs_cases_in_parallel_and_reports(library_file, tmp_path):
    study_file = tmp_path / "mini.toml"
    study_file.write_text(
        f"""
[study]
name = "mini"
title = "mini study"
library = "{library_file}"
duration_s = 2.0
estimator = "ground-truth"

[grid]
velocity = [0.15, 0.5]
regulator = ["foot-placement"]
"""
    )
    study = load_study(study_file)
    results = run_study(study, tmp_path / "out", jobs=2)
    assert [r["ok"] for r in results] == [True, False]  # 0.5 m/s is outside the library
    assert "outside the library's range" in results[1]["error"]
    out = tmp_path / "out"
    for name in ("mini.png", "mini.svg", "results.md", "results.json"):
        assert (out / name).exists()
    table = (out / "results.md").read_text()
    assert "| 0.15 m/s, foot-placement | no |" in table and "run failed" in table
    report = tmp_path / "report.html"
    r = subprocess.run(
        [sys.executable, "-m", "exotools.cli.main", "study", "report", str(out), "-o", str(report)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 0, r.stderr
    assert "data:image/png;base64" in report.read_text()


def test_local_pool_and_dask_give_identical_results_and_a_rerun_resumes(library_file, tmp_path):
    from exotools.executor import ExecutorChoice

    study_file = tmp_path / "pair.toml"
    study_file.write_text(
        f"""
[study]
name = "pair"
library = "{library_file}"
duration_s = 3.0
estimator = "inekf"

[grid]
velocity = [0.15]
regulator = ["none", "foot-placement"]
"""
    )
    study = load_study(study_file)
    local = run_study(study, tmp_path / "local", executor=ExecutorChoice(jobs=2))
    dask = run_study(study, tmp_path / "dask", executor=ExecutorChoice(dask_local=2))
    for a, b in zip(local, dask, strict=True):
        assert a["ok"] and b["ok"]
        assert a["v_step"] == b["v_step"]
        for key in ("steady_state_error", "velocity_rms_error", "estimator_velocity_rmse"):
            np.testing.assert_equal(a["summary"][key], b["summary"][key])
    # a rerun finds every finished case and runs none of them again
    stamp = {p: p.stat().st_mtime_ns for p in (tmp_path / "local").rglob("log.npz")}
    again = run_study(study, tmp_path / "local", executor=ExecutorChoice(jobs=2))
    assert all(r.get("resumed") for r in again)
    assert {p: p.stat().st_mtime_ns for p in (tmp_path / "local").rglob("log.npz")} == stamp
