"""Studies: parse, run in parallel, one failing case does not sink the rest, figures and report."""

from __future__ import annotations

import base64
import dataclasses
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from exotools.errors import ExotoolsError
from exotools.studies.criteria import paper_criteria
from exotools.studies.running import run_study
from exotools.studies.study_file import load_study
from exotools.studies.tables import settle_time
from tests.conftest import run_exotools


def test_settle_time():
    t = [1, 2, 3, 4, 5, 6]
    v = [0.10, 0.12, 0.145, 0.13, 0.142, 0.148]
    assert settle_time(t, v, 0.15, after=2.0, band=0.01) == pytest.approx(
        3.0
    )  # inside from t = 5 on
    assert settle_time(t, [0.1] * 6, 0.15, after=0.0, band=0.01) is None


def test_bad_study_files_name_the_problem(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[study]\nname='x'\n[[case]]\nvelocity=0.1\nregulator='none'\nwobble=1\n")
    with pytest.raises(ExotoolsError, match="unknown key 'wobble'"):
        load_study(bad)
    bad.write_text("[study]\nname='x'\n[[case]]\nregulator='none'\n")
    with pytest.raises(ExotoolsError, match="missing key 'velocity'"):
        load_study(bad)
    bad.write_text(
        "[study]\nname='x'\nrobot='models/talos.toml'\n"
        "[[case]]\nvelocity=0.1\nregulator='none'\npatient_mass_kg=70\n"
    )
    with pytest.raises(
        ExotoolsError, match="case 1: patient_mass_kg applies to the exoskeleton model"
    ):
        load_study(bad)


CASE = "[[case]]\nvelocity = 0.15\nregulator = 'none'\n"


@pytest.mark.parametrize(
    "text, message",
    [
        ("[study]\nduration_s = -2\n" + CASE, "duration_s must be in"),
        ("[study]\nduration_s = nan\n" + CASE, "duration_s must be finite"),
        ("[study]\nduration_s = 'long'\n" + CASE, "duration_s must be a number"),
        ("[study]\n[gird]\nvelocity = [0.1]\n" + CASE, "unknown table 'gird'"),
        ("[study]\nrecordings = ['nope']\n" + CASE, "no case is named 'nope'"),
        ("[study]\n[[case]]\nvelocity = 0.15\nregulator = 'adaptve'\n", "regulator must be one of"),
        ("[study]\nestimator = 'kalman'\n" + CASE, "estimator must be one of"),
        ("[study]\n[[case]]\nvelocity = 'fast'\nregulator = 'none'\n", "velocity must be a number"),
        ("[study]\nseed = -1\n" + CASE, "seed must be in"),
        ("[study]\nseed = 99999999999\n" + CASE, "seed must be in"),
        ("[study]\nduration_s = 20\n" + CASE + "pushes = ['30:0.1:400']\n", "after the run's end"),
        ("[study]\n" + CASE + "pushes = '30:0.1:400'\n", "pushes must be a list"),
        ("[study]\n[grid]\nvelocity = 0.15\nregulator = ['none']\n", "non-empty list"),
        ("[study]\n" + CASE + "joint_offsets = { left_knee = inf }\n", "joint_offsets.left_knee"),
        ("[study]\n" + CASE + "imu_noise_scale = -1.0\n", "imu_noise_scale must be in"),
        ("[study]\n" + CASE + "imu_bias_scale = nan\n", "imu_bias_scale must be finite"),
        # names that become paths: a study's figures are named after it, a case's folder
        ("[study]\nname = '../../escaped_figure'\n" + CASE, "must be a plain file name"),
        ("[study]\nname = '/tmp/absolute'\n" + CASE, "must be a plain file name"),
        ("[study]\nname = ''\n" + CASE, "must be a plain file name"),
        ("[study]\nname = 3\n" + CASE, "must be a plain file name"),
        ("[study]\n" + CASE + "name = 'a | b'\n", "without any of"),
        ("[study]\n" + CASE + 'name = "bell\\u0007"\n', "must be 1-200 printable"),
        # text that reaches results.md, HTML and the figures' mathtext
        ("[study]\n" + CASE + "group = 'a | b'\n", "case group 'a | b'"),
        ("[study]\ntitle = 'x | y\\n| --- |'\n" + CASE, "title"),
        ("[study]\ntitle = '<script>alert(1)</script>'\n" + CASE, "title"),
        ("[study]\ntitle = '$\\\\undefinedcmd$'\n" + CASE, "title"),
        ("[study]\n" + CASE + "name = '$x^$'\n", "case name"),
        ("[study]\ntitle = 3\n" + CASE, "title must be a string"),
        # names of files the study writes beside its cases
        ("[study]\n" + CASE + "name = 'results.json'\n", "name of a file the study writes"),
        ("[study]\n" + CASE + "name = 'results.md'\n", "name of a file the study writes"),
        ("[study]\nname = 's'\n" + CASE + "name = 's.png'\n", "the study's figure"),
        ("[study]\n" + CASE + "name = 'Case'\n" + CASE + "name = 'case'\n", "the same folder"),
    ],
)
def test_every_bad_study_value_is_one_error_before_anything_runs(tmp_path, text, message):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ExotoolsError, match=message):
        load_study(path)


def test_a_binary_study_file_is_one_error(tmp_path):
    path = tmp_path / "bin.toml"
    path.write_bytes(b"\xff\xfe\x00[study]")
    with pytest.raises(ExotoolsError, match="not valid TOML"):
        load_study(path)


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
    from exotools.studies.compare import compare_sweeps

    study_file = tmp_path / "pair.toml"
    study_file.write_text(
        f"""
[study]
name = "pair"
library = "{library_file}"
duration_s = 4.0
estimator = "inekf"

[grid]
velocity = [0.15]
regulator = ["none", "foot-placement"]
"""
    )
    study = load_study(study_file)
    local = run_study(study, tmp_path / "local", executor=ExecutorChoice(jobs=2))
    dask = run_study(study, tmp_path / "dask", executor=ExecutorChoice(dask_local=2))
    assert all(r["ok"] for r in local + dask)
    assert compare_sweeps(tmp_path / "local", tmp_path / "dask") == (2, [], 2)
    # the comparison does see a changed result
    records = json.loads((tmp_path / "dask" / "results.json").read_text())
    assert records[0]["v_step"], "the run ended before its first step"
    records[0]["v_step"][-1] += 1e-12
    (tmp_path / "dask" / "results.json").write_text(json.dumps(records))
    count, differences, _ = compare_sweeps(tmp_path / "local", tmp_path / "dask")
    assert count == 2 and len(differences) == 1 and "v_step differs" in differences[0]
    # a partial rerun (one case) against the full run: the missing case is a difference,
    # unless only the common cases are compared
    records = json.loads((tmp_path / "local" / "results.json").read_text())
    (tmp_path / "partial").mkdir()
    (tmp_path / "partial" / "results.json").write_text(json.dumps(records[:1]))
    count, differences, _ = compare_sweeps(tmp_path / "partial", tmp_path / "local")
    assert count == 1 and differences == [
        f"only in {tmp_path / 'local'}: {records[1]['case']['name']}"
    ]
    assert compare_sweeps(tmp_path / "partial", tmp_path / "local", common_only=True) == (1, [], 0)
    # a rerun finds every finished case and runs none of them again
    stamp = {p: p.stat().st_mtime_ns for p in (tmp_path / "local").rglob("log.npz")}
    again = run_study(study, tmp_path / "local", executor=ExecutorChoice(jobs=2))
    assert all(r.get("resumed") for r in again)
    assert {p: p.stat().st_mtime_ns for p in (tmp_path / "local").rglob("log.npz")} == stamp
    # a case whose parameters changed is run again, not reused; the other one is kept
    changed = dataclasses.replace(
        study,
        cases=(study.cases[0], {**study.cases[1], "gains": {"foot_placement": {"kp_x": 0.1}}}),
    )
    third = run_study(changed, tmp_path / "local", executor=ExecutorChoice(jobs=2))
    assert [bool(r.get("resumed")) for r in third] == [True, False]
    summary = json.loads(
        (tmp_path / "local" / "0.15_m_s__foot-placement" / "summary.json").read_text()
    )
    assert summary["ran_with"]["scenario"]["gains"] == {"foot_placement": {"kp_x": 0.1}}
    assert summary["ran_with"]["gains"]["foot_placement"]["kp_x"] == 0.1


def test_killing_a_dask_worker_mid_sweep_loses_no_finished_case(library_file, tmp_path):
    """A worker killed with SIGKILL after the first case: every case still comes back, none runs
    twice, and the results equal a local pool's."""
    import os
    import signal

    import psutil

    from exotools.executor import ExecutorChoice
    from exotools.studies.compare import compare_sweeps

    study_file = tmp_path / "kill.toml"
    study_file.write_text(
        f"""
[study]
name = "kill"
library = "{library_file}"
duration_s = 1.0
estimator = "inekf"

[grid]
velocity = [0.15]
seed = [0, 1]
regulator = ["none", "foot-placement"]
"""
    )
    study = load_study(study_file)
    killed: list[str] = []  # names of the cases, as they come back

    def kill_a_worker_after_one(record: dict) -> None:
        killed.append(record["case"]["name"])
        if len(killed) == 1:
            workers = [
                p
                for p in psutil.Process().children(recursive=True)
                if "spawn_main" in " ".join(p.cmdline())
            ]
            os.kill(workers[0].pid, signal.SIGKILL)

    dask = run_study(
        study, tmp_path / "dask", on_result=kill_a_worker_after_one,
        executor=ExecutorChoice(dask_local=2),
    )  # fmt: skip
    assert sorted(killed) == sorted(c["name"] for c in study.cases)  # each case once
    assert all(r["ok"] for r in dask), [r.get("error") for r in dask if not r["ok"]]
    run_study(study, tmp_path / "local", executor=ExecutorChoice(jobs=2))
    assert compare_sweeps(tmp_path / "local", tmp_path / "dask") == (4, [], 4)


def test_envelope_cases_are_seeded_and_aggregated(tmp_path):
    from exotools.studies.envelope import aggregate, random_cases, write_envelope

    table = {
        "cases": 6,
        "seed": 3,
        "regulators": ["none", "adaptive"],
        "velocity": 0.15,
        "patient_mass_kg": [50.0, 90.0],
        "push_force_n": [0.0, 300.0],
        "push_direction_deg": [0.0, 360.0],
    }
    a, b = random_cases(table, "t"), random_cases(table, "t")
    assert a == b and len(a) == 6
    assert {c["regulator"] for c in a} == {"none", "adaptive"}
    assert a[0]["patient_mass_kg"] == a[1]["patient_mass_kg"]  # one scenario, every regulator
    assert all(50 <= c["patient_mass_kg"] <= 90 for c in a)
    with pytest.raises(ExotoolsError, match="unknown \\[random\\] key 'wind'"):
        random_cases({**table, "wind": 3}, "t")
    with pytest.raises(ExotoolsError, match="multiple"):
        random_cases({**table, "cases": 5}, "t")
    results = []
    for i, case in enumerate(a):
        fell = case["regulator"] == "none" and i < 4
        summary = {"fell": fell, "steady_state_error": 0.01 * (i + 1)}
        results.append({"case": case, "ok": True, "summary": summary})
    stats = aggregate(results)
    assert stats["none"]["survival_rate"] == pytest.approx(1 / 3)
    assert stats["adaptive"]["survival_rate"] == 1.0
    assert stats["adaptive"]["mean_abs_error"] == pytest.approx(np.mean([0.02, 0.04, 0.06]))
    write_envelope(results, tmp_path, "t")
    for name in ("envelope.md", "envelope_push.png", "envelope_push.svg", "envelope_patient.png"):
        assert (tmp_path / name).exists()
    assert "| adaptive | 3 | 3 | 100% |" in (tmp_path / "envelope.md").read_text()


def _seeded_record(group: str, seed: int, fell: bool, error: float, **summary_extra) -> dict:
    """A finished run's record as run_case returns it: one seed of `group`, forward regulator on
    at 20 s, steady step averages `error` below the target."""
    summary = {
        "fell": fell,
        "fell_at_s": 12.0 if fell else None,
        "steady_state_error": error,
        "regulator_on_at_s": 20.0,
        "velocity_rms_error_after_regulator_on": abs(error),
        **summary_extra,
    }
    case = {"name": f"{group}, seed {seed}", "group": group, "velocity": 0.15}
    t = np.arange(21.0, 40.0)
    return {
        "case": case,
        "ok": True,
        "summary": summary,
        "t_step": t,
        "v_step": 0.15 - error + 0 * t,
    }


def test_seeds_table_counts_falls_and_reports_only_walking_runs(tmp_path):
    """Falls count, and report no error; figures are mean ± half range over the walkers."""
    from exotools.studies.study_file import Study
    from exotools.studies.tables import write_results_table

    results = [
        _seeded_record("x", 0, False, 0.002),
        _seeded_record("x", 1, True, 0.5),
        _seeded_record("x", 2, False, 0.004),
    ]
    study = Study("s", "t", ("velocity",), (), tuple(r["case"] for r in results), tmp_path / "s")
    write_results_table(study, results, tmp_path, paper_criteria())
    row = [x for x in (tmp_path / "results.md").read_text().splitlines() if x.startswith("| x |")]
    # settled at the first stride average, dated at its second step (22 s)
    assert row == ["| x | 3 | 1 | +0.0030 ± 0.0010 | 0.0030 ± 0.0010 | 2.0 ± 0.0 (2/2) |"]
    fell_row = next(x for x in (tmp_path / "results.md").read_text().splitlines() if "seed 1" in x)
    assert "0.5" not in fell_row  # a fall shows no steady-state error


def test_the_tables_band_and_settling_are_the_claims_files(tmp_path):
    """The band a results table settles in is studies/claims.toml's, passed in (it was a
    literal in the table, the figures and the verdicts): a wider band settles a run the
    claims' band does not, and the table says which band it used."""
    import tomllib

    from exotools.studies.study_file import Study
    from exotools.studies.tables import write_results_table

    raw = tomllib.loads((Path(__file__).resolve().parents[1] / "studies/claims.toml").read_text())
    assert dataclasses.asdict(paper_criteria()) == raw["criteria"]
    results = [_seeded_record("x", 0, False, 0.015)]  # 0.015 m/s slow from 21 s on
    study = Study("s", "t", ("velocity",), (), tuple(r["case"] for r in results), tmp_path / "s")
    rows = {}
    for band in (paper_criteria().band_m_s, 0.02):
        criteria = dataclasses.replace(paper_criteria(), band_m_s=band)
        write_results_table(study, results, tmp_path, criteria)
        text = (tmp_path / "results.md").read_text()
        assert f"stays within {band:g} m/s" in text
        rows[band] = next(x for x in text.splitlines() if x.startswith("| x |"))
    assert rows[0.01].endswith("| – (0/1) |") and rows[0.02].endswith("(1/1) |")


def test_the_estimator_table_and_figure_report_each_case_over_its_seeds(tmp_path):
    """The IMU sweep's view: per case, the estimator's errors and the regulated error over the
    seeds; a fall counts and adds no error."""
    from exotools.studies.figures import write_figures
    from exotools.studies.study_file import Study
    from exotools.studies.tables import write_results_table

    def record(group, seed, step, rmse, error, fell=False):
        return _seeded_record(
            group,
            seed,
            fell,
            error,
            estimator_step_velocity_error=step,
            estimator_velocity_rmse={"forward": rmse, "lateral": rmse},
        )

    results = [
        record("nominal", 0, 0.001, 0.005, -0.002),
        record("nominal", 1, -0.003, 0.007, 0.004),
        record("noisy", 0, 0.02, 0.05, 0.3, fell=True),
        record("noisy", 1, 0.04, 0.09, 0.02),
    ]
    study = Study(
        "sweep", "t", ("estimator", "velocity"), (), tuple(r["case"] for r in results), tmp_path
    )
    write_results_table(study, results, tmp_path, paper_criteria())
    lines = (tmp_path / "results.md").read_text().splitlines()
    assert "| nominal | 0.0020 ± 0.0010 | 0.0060 ± 0.0010 | 0.0030 ± 0.0010 |" in lines
    assert "| noisy | 0.0300 ± 0.0100 | 0.0700 ± 0.0200 | 0.0200 |" in lines
    write_figures(study, results, tmp_path, paper_criteria())
    for name in ("sweep.png", "sweep.svg", "sweep_velocity.png"):
        assert (tmp_path / name).stat().st_size > 1000


def test_render_redraws_a_finished_folder_and_refuses_another_study(tmp_path):
    """`study render` draws the outcome figure and the table from results.json alone; a folder
    that holds other cases is one clear error that writes nothing."""
    from exotools.provenance import strict_json
    from exotools.studies.running import render_study
    from exotools.studies.study_file import Study

    results = [
        _seeded_record("walks", 0, False, 0.002),
        _seeded_record("walks", 1, False, -0.004),
        _seeded_record("falls", 0, True, 0.0),
        _seeded_record("falls", 1, False, 0.03),
    ]
    for r in results:
        r["t_step"], r["v_step"] = r["t_step"].tolist(), r["v_step"].tolist()
    (tmp_path / "results.json").write_text(strict_json(results))
    cases = tuple(r["case"] for r in results)
    study = Study("abl", "t", ("outcome", "velocity"), (), cases, tmp_path / "abl.toml")
    assert len(render_study(study, tmp_path)) == 4
    for name in ("abl.png", "abl.svg", "abl_velocity.png", "results.md"):
        assert (tmp_path / name).stat().st_size > 500
    assert "| falls | 2 | 1 | +0.0300 |" in (tmp_path / "results.md").read_text()
    other = dataclasses.replace(study, cases=cases[:3])
    before = (tmp_path / "results.md").read_text()
    with pytest.raises(ExotoolsError, match="not in the study"):
        render_study(other, tmp_path)
    assert (tmp_path / "results.md").read_text() == before


def test_a_renamed_study_embeds_and_publishes_only_its_own_figures(tmp_path):
    """After a study's name changed, its folder kept the old name's figures, and `study
    report`, `study publish` and the page embedded both; results.md now lists its figures,
    and they are all the three take. A listed figure that is gone is one clear error."""
    from exotools.provenance import strict_json
    from exotools.studies.publishing import publish
    from exotools.studies.report import write_report
    from exotools.studies.running import render_study
    from exotools.studies.study_file import Study

    folder = tmp_path / "out" / "s"
    folder.mkdir(parents=True)
    results = [_seeded_record("walks", 0, False, 0.002), _seeded_record("walks", 1, False, 0.004)]
    for r in results:
        r["t_step"], r["v_step"] = r["t_step"].tolist(), r["v_step"].tolist()
    (folder / "results.json").write_text(strict_json(results))
    cases = tuple(r["case"] for r in results)
    old = Study("old", "t", ("velocity", "rms"), (), cases, tmp_path / "s.toml")
    render_study(old, folder)
    render_study(dataclasses.replace(old, name="new", title="t, renamed"), folder)
    assert {"old.png", "old_rms.png", "new.png", "new_rms.png"} <= {
        p.name for p in folder.iterdir()
    }
    table = (folder / "results.md").read_text()
    assert "Figures: ![new](new.png) ![new_rms](new_rms.png)" in table.splitlines()
    write_report([folder], tmp_path / "report.html")
    report = (tmp_path / "report.html").read_text()
    new_png = base64.b64encode((folder / "new.png").read_bytes()).decode()
    old_png = base64.b64encode((folder / "old.png").read_bytes()).decode()
    assert report.count("<img ") == 2 and new_png in report and old_png not in report
    target = publish(folder, tmp_path / "results")
    assert sorted(p.name for p in target.iterdir()) == [
        "manifest.json", "new.png", "new.svg", "new_rms.png", "new_rms.svg", "results.json",
        "results.md",
    ]  # fmt: skip
    (folder / "new_rms.png").unlink()
    for act in (
        lambda: write_report([folder], tmp_path / "r2.html"),
        lambda: publish(folder, tmp_path / "results"),
    ):
        with pytest.raises(ExotoolsError, match=r"lists the figure new_rms\.png"):
            act()
    assert not (tmp_path / "r2.html").exists() and (target / "new_rms.png").exists()


@pytest.mark.parametrize(
    ("line", "stems"),
    [
        ("Figures: ![a](a.png) ![a_rms](a_rms.png)", ["a", "a_rms"]),
        ("Figures: none.", []),
        ("no such line", None),
        ("Figures: ![a](b.png)", ValueError),
        ("Figures: ![../x](../x.png)", ValueError),
        ("Figures: ![a](a.png) <script>", ValueError),
    ],
)
def test_a_results_table_lists_its_figures_or_is_refused(line, stems):
    """The figures line is image links to the folder's own PNGs, or none; anything else (a
    path out of the folder, markup) is refused; a table without the line predates it."""
    from exotools.studies.tables import listed_figures

    text = f"# t\n\n{line}\n\n| a |\n"
    if stems is ValueError:
        with pytest.raises(ValueError, match="not image links"):
            listed_figures(text)
    else:
        assert listed_figures(text) == stems


def test_every_committed_study_file_loads():
    """A study file that no longer parses is found here, not when a user runs it."""
    from pathlib import Path

    root = Path(__file__).resolve().parents[1] / "studies"
    files = [f for f in sorted(root.rglob("*.toml")) if not f.name.endswith("claims.toml")]
    assert len(files) >= 10
    for f in files:
        assert load_study(f).cases, f


def _provenance_record(name: str, library: str = "out/library.json", **ran) -> dict:
    """A finished case's record whose ran_with holds the given provenance keys."""
    ran_with = {
        "scenario": {"library": library, "velocity": 0.15, "seed": 0},
        "gains": {"pd": {"kp": 1.0}},
        "estimator_settings": {},
        "plant": {"name": "device"},
        "library_sha256": "f" * 64,
        "library_content_sha256": "c" * 64,
        "library_created_by": "exotools 0.1.0, commit aaaa",
        "model_sha256": "m" * 64,
        "scenario_sha256": "s" * 64,
        "code_sha256": "k" * 64,
        "commit": "a" * 40,
        "versions": {"python": "3.11.7", "numpy": "2.4.6"},
        **ran,
    }
    return {
        "case": {"name": name, "library": library, "velocity": 0.15},
        "ok": True,
        "summary": {"fell": False, "steady_state_error": 0.001, "ran_with": ran_with},
        "t_step": [1.0, 2.0],
        "v_step": [0.15, 0.151],
    }


def _write_folder(folder, records) -> None:
    folder.mkdir()
    (folder / "results.json").write_text(json.dumps(records))


def test_compare_names_the_cause_first_library_code_versions_scenario(tmp_path):
    from exotools.studies.compare import compare_sweeps, difference_cause

    _write_folder(tmp_path / "a", [_provenance_record("one"), _provenance_record("two")])
    # another library file name, created_by, file hash and commit: the same run
    same = dict(library_sha256="e" * 64, library_created_by="elsewhere", commit="b" * 40)
    _write_folder(
        tmp_path / "b",
        [_provenance_record(n, "results/library.json", **same) for n in ("one", "two")],
    )
    assert compare_sweeps(tmp_path / "a", tmp_path / "b") == (2, [], 0)
    assert difference_cause(tmp_path / "a", tmp_path / "b").startswith("cause: none recorded")
    rerun = dict(
        library_content_sha256="d" * 64,
        scenario_sha256="t" * 64,
        code_sha256="j" * 64,
        versions={"python": "3.11.7", "numpy": "2.3.0"},
    )
    record = _provenance_record("one", **rerun)
    record["v_step"][-1] += 1e-4
    _write_folder(tmp_path / "c", [record, _provenance_record("two", **rerun)])
    count, differences, _ = compare_sweeps(tmp_path / "a", tmp_path / "c")
    assert count == 2 and any("v_step differs" in d for d in differences)
    cause = difference_cause(tmp_path / "a", tmp_path / "c")
    assert cause.startswith("cause: the library differs (content cccccccccccc against content d")
    assert "; 2 of 2 cases)" in cause
    assert cause.index("library") < cause.index("code") < cause.index("versions")
    assert "numpy 2.4.6 against 2.3.0" in cause and "scenario" not in cause
    assert "\n" not in cause
    # a scenario difference, named as such; an older run without a content hash: its file's
    gains = _provenance_record("one", gains={"pd": {"kp": 2.0}})
    old = _provenance_record("two")
    del old["summary"]["ran_with"]["library_content_sha256"]
    _write_folder(tmp_path / "d", [gains, old])
    cause = difference_cause(tmp_path / "a", tmp_path / "d")
    assert "file ffffffffffff (no content hash recorded)" in cause
    assert "the scenario differs (one: gains; 1 of 2 cases)" in cause and "code" not in cause


def test_compare_with_a_library_says_first_that_a_folder_ran_on_another(
    library_file, tmp_path, capsys
):
    from exotools.cli.main import main
    from exotools.gait.library import GaitLibrary

    content = GaitLibrary.load(library_file).content_sha256()
    ours = [_provenance_record("one", library_content_sha256=content)]
    _write_folder(tmp_path / "ours", ours)
    _write_folder(tmp_path / "theirs", [_provenance_record("one")])
    code = main(["study", "compare", str(tmp_path / "theirs"), str(tmp_path / "ours"),
                 "--library", str(library_file)])  # fmt: skip
    lines = capsys.readouterr().out.splitlines()
    assert code == 1
    assert lines[0].startswith(f"{tmp_path / 'theirs'} ran on another library than")
    assert "record content cccccccccccc" in lines[0] and content[:12] in lines[0]
    assert lines[1].startswith("cause: the library")
    assert main(["study", "compare", str(tmp_path / "ours"), str(tmp_path / "ours"),
                 "--library", str(library_file)]) == 0  # fmt: skip
    assert "ran on another library" not in capsys.readouterr().out


def finished_one_case_study(library_file, tmp_path, duration_s: float = 0.3):
    """A one-case study run to its end into tmp_path/out: its case and the case's log.npz."""
    study_file = tmp_path / "one.toml"
    study_file.write_text(
        f'[study]\nname = "one"\nlibrary = "{library_file}"\nduration_s = {duration_s}\n'
        'start = "orbit"\n[[case]]\nname = "a"\nvelocity = 0.15\nregulator = "none"\n'
    )
    study = load_study(study_file)
    run_study(study, tmp_path / "out")
    (case,) = study.cases
    return case, tmp_path / "out" / "a" / "log.npz"


@pytest.mark.parametrize("damage", ["one_d", "no_rows"])
def test_a_damaged_log_is_run_again_not_counted_as_done(library_file, tmp_path, damage):
    """A log.npz with 1-D arrays crashed a resume (IndexError); one with 0 rows counted as
    done and recorded empty step series."""
    import numpy as np

    from exotools.studies.running import finished_case

    case, log = finished_one_case_study(library_file, tmp_path)
    assert finished_case(case, tmp_path / "out") is not None
    with np.load(log) as data:
        arrays = {k: data[k] for k in data.files}
    if damage == "one_d":
        arrays = {k: v.ravel() for k, v in arrays.items()}
    else:
        arrays = {k: v[:0] for k, v in arrays.items()}
    np.savez(log, **arrays)
    assert finished_case(case, tmp_path / "out") is None


def _deficit_run(regulator, seed, speeds, fell=False, height=1.55, profile="paper"):
    """A results record of the deficit test bed: step velocities ending at 31, 32, ... s."""
    t = 31.0 + np.arange(len(speeds))
    return {
        "case": {
            "name": f"{regulator} {seed}",
            "regulator": regulator,
            "seed": seed,
            "velocity": 0.15,
            "patient_height_m": height,
            "profile": profile,
        },
        "summary": {"fell": fell, "steady_state_error": 0.15 - float(np.mean(speeds))},
        "t_step": t.tolist(),
        "v_step": list(speeds),
    }


def test_the_deficit_table_takes_each_share_against_the_same_seeds_baseline(tmp_path):
    from exotools.studies.deficit import load_criteria, rows, verdict

    criteria_file = Path(__file__).resolve().parents[1] / "studies" / "deficit_claims.toml"
    criteria = load_criteria(criteria_file)
    records = [
        _deficit_run("lateral", 0, [0.14] * 10),  # a deficit of 0.01 over (35, 40] s
        _deficit_run("lateral", 1, [0.13] * 10),
        _deficit_run("foot-placement", 0, [0.148] * 10),
        _deficit_run("foot-placement", 1, [0.14] * 10),
        _deficit_run("adaptive", 0, [0.15] * 10, fell=True),
        _deficit_run("adaptive", 1, [0.149] * 10),
    ]
    table = {r["regulator"]: r for r in rows(records, criteria.window)}
    heuristic = table["foot-placement"]
    assert heuristic["deficit"] == pytest.approx([0.01, 0.02])
    assert heuristic["share_removed"] == pytest.approx([0.8, 0.5])
    assert verdict(heuristic, criteria) == "holds"  # the paper profile: no new fall
    assert table["adaptive"]["share_removed"][0] is None
    assert verdict(table["adaptive"], criteria).startswith("fails: 1 new fall")
    extended = [dict(r, case=dict(r["case"], profile="extended")) for r in records]
    heuristic = next(r for r in rows(extended, criteria.window) if r["regulator"] != "adaptive")
    assert verdict(heuristic, criteria).startswith("fails: removes less than 80%")
    with pytest.raises(ExotoolsError, match="no 'lateral' run on the same seed"):
        rows(records[2:], criteria.window)
    bad = tmp_path / "claims.toml"
    bad.write_text("[window]\nend_s = 40.0\n")
    with pytest.raises(ExotoolsError, match="deficit criteria"):
        load_criteria(bad)


#: a study of one gait, the baseline and the adaptive regulator, on two seeds
TWO_REGULATORS = (
    "[study]\nname='speeds'\ntitle='Speeds'\nseeds=[0, 1]\n[grid]\nvelocity=[0.1]\n"
    "regulator=['lateral', 'adaptive']\n"
)


def _check_moved(moved, study, suffix: str, title_words: str) -> None:
    """A moved study keeps its cases under their names, its own name and title saying where."""
    assert moved.name == study.name + suffix and title_words in moved.title
    assert [c["name"] for c in moved.cases] == [c["name"] for c in study.cases]


def test_a_study_moved_to_the_paper_ground_runs_every_case_there_under_its_own_name(tmp_path):
    from exotools.studies.study_file import on_plant

    path = tmp_path / "s.toml"
    path.write_text(TWO_REGULATORS)
    moved = on_plant(load_study(path), "paper-ground")
    _check_moved(moved, load_study(path), "_paper_ground", "paper ground")
    assert {c["plant"] for c in moved.cases} == {"paper-ground"}
    with pytest.raises(ExotoolsError, match="--plant must be one of"):
        on_plant(load_study(path), "rigid")
    path.write_text(
        "[study]\nname='r'\nplant='rigid'\n[[case]]\nvelocity=0.1\nregulator='lateral'\n"
    )
    with pytest.raises(ExotoolsError, match="already runs on plant 'rigid'"):
        on_plant(load_study(path), "paper-ground")


def test_a_study_moved_to_the_robust_gaits_walks_them_under_its_own_name(tmp_path):
    """--gaits robust runs every case on the robust library, the study named so; a study of
    another library's cases, or an unknown name, is refused; the CLI takes one library."""
    from controllers.config import load_gains
    from exotools.studies.study_file import on_gaits, setup_of, with_setup_signs

    path = tmp_path / "s.toml"
    path.write_text(TWO_REGULATORS)
    moved = on_gaits(load_study(path), "robust")
    _check_moved(moved, load_study(path), "_robust", "robust gaits")
    # the regulators' signs measured on those gaits: the forward ones flipped, as signs.toml says
    assert setup_of(None, None, "robust") == "device_robust"
    assert setup_of("paper-ground", None, "robust") == "paper_ground_robust"
    signed = with_setup_signs(moved, "device_robust")
    gains = signed.cases[0]["gains"]
    assert gains["foot_placement"]["kp_x"] == -load_gains().foot_placement.kp_x != 0.0
    assert "kp_y" not in gains["foot_placement"] and signed.cases[0]["signs"] == "device_robust"
    assert {c["library"] for c in moved.cases} == {"results/library_robust.json"}
    with pytest.raises(ExotoolsError, match="--gaits must be one of"):
        on_gaits(load_study(path), "fast")
    path.write_text(
        "[study]\nname='r'\nlibrary='results/library_talos.json'\n[[case]]\nvelocity=0.1\n"
        "regulator='lateral'\nrobot='models/talos.toml'\n"
    )
    with pytest.raises(ExotoolsError, match=r"already walks results/library_talos\.json"):
        on_gaits(load_study(path), "robust")
    out = tmp_path / "out"
    both = run_exotools(
        "study", "run", str(path), "--gaits", "robust", "--library", "results/library.json",
        "--out", str(out),
    )  # fmt: skip
    assert both.returncode != 0 and "not both" in both.stderr and not out.exists()


def test_a_study_under_the_clock_keeps_each_case_and_its_other_gains(tmp_path):
    from exotools.studies.study_file import case_scenario, on_plant, on_switching

    path = tmp_path / "s.toml"
    path.write_text(
        "[study]\nname='speeds'\ntitle='Speeds'\nseeds=[0]\n[[case]]\nvelocity=0.1\n"
        "regulator='adaptive'\ngains={adaptive={k_x=4.0}}\n"
    )
    clocked = on_switching(on_plant(load_study(path), "paper-ground"), "clock")
    assert clocked.name == "speeds_paper_ground_clock" and "clock" in clocked.title
    (case,) = clocked.cases
    assert case["gains"] == {
        "adaptive": {"k_x": 4.0},
        "scheduling": {"early_touchdown_after_tau": 1.0},
    }
    scenario = case_scenario(case)
    assert scenario.plant == "paper-ground"
    assert scenario.gains["scheduling"] == {"early_touchdown_after_tau": 1.0}
    with pytest.raises(ExotoolsError, match="--switching must be one of"):
        on_switching(load_study(path), "touchdown")
    with pytest.raises(ExotoolsError, match="already sets its scheduling"):
        on_switching(clocked, "clock")


def test_a_study_moved_to_a_setup_runs_the_signs_measured_there(tmp_path, monkeypatch):
    """The regulators' signs were measured on the device; a setup where an offset's effect
    reverses lists the gains to flip (signs.toml). A moved study carries the gains file's
    magnitudes with those signs; a case whose own gain or gains file would be flipped unmeasured
    is refused, and so is the clock on the device. The signs file here is the committed one with
    the clock's forward gains flipped, as a sweep may measure them, so the checks bite whatever
    today's measurement is."""
    import tomllib

    from exotools.simulation.scenario import resolve
    from exotools.studies import study_file
    from exotools.studies.study_file import (
        case_scenario,
        on_plant,
        on_switching,
        setup_of,
        with_setup_signs,
    )

    gains = tomllib.loads(
        (Path(__file__).resolve().parents[1] / "controllers/gains.toml").read_text()
    )
    committed = tomllib.loads(study_file.SIGNS_FILE.read_text())
    committed["paper_ground_clock"]["flip"] = [
        "foot_placement.kp_x",
        "foot_placement.kd_x",
        "adaptive.k_x",
    ]
    signs_file = tmp_path / "signs.toml"
    signs_file.write_text(
        "".join(f"[{name}]\nflip = {table['flip']!r}\n" for name, table in committed.items())
    )
    monkeypatch.setattr(study_file, "SIGNS_FILE", signs_file)
    path = tmp_path / "s.toml"
    path.write_text("[study]\nname='s'\nseeds=[0]\n[[case]]\nvelocity=0.15\nregulator='adaptive'\n")
    study = load_study(path)
    moved = with_setup_signs(on_plant(study, "paper-ground"), setup_of("paper-ground", None))
    clocked = with_setup_signs(
        on_switching(on_plant(study, "paper-ground"), "clock"), setup_of("paper-ground", "clock")
    )
    signs = tomllib.loads(signs_file.read_text())
    for s, setup in ((moved, "paper_ground"), (clocked, "paper_ground_clock")):
        resolved = resolve(case_scenario(s.cases[0]))
        for table in ("foot_placement", "adaptive"):
            for key in (
                ("kp_x", "kd_x", "kp_y", "kd_y") if table == "foot_placement" else ("k_x", "k_y")
            ):
                sign = -1.0 if f"{table}.{key}" in signs[setup]["flip"] else 1.0
                got = getattr(getattr(resolved.gains, table), key)
                assert got == sign * gains[table][key] != 0.0, (setup, table, key)
    assert setup_of(None, None) is None
    with pytest.raises(ExotoolsError, match="give --plant paper-ground"):
        setup_of(None, "clock")
    path.write_text(
        "[study]\nname='s'\nseeds=[0]\n[[case]]\nvelocity=0.15\nregulator='adaptive'\n"
        "gains={adaptive={k_x=2.0}}\n"
    )
    with pytest.raises(
        ExotoolsError, match=r"sets adaptive\.k_x, whose sign on the paper_ground_c"
    ):
        with_setup_signs(on_plant(load_study(path), "paper-ground"), "paper_ground_clock")
    # a study file's own paper-ground case names its setup's signs
    path.write_text(
        "[study]\nname='s'\nseeds=[0]\n[[case]]\nvelocity=0.15\nregulator='lateral'\n"
        "plant='paper-ground'\nsigns='paper_ground_clock'\n"
        "gains={scheduling={early_touchdown_after_tau=1.0}}\n"
    )
    (case,) = load_study(path).cases
    assert case["signs"] == "paper_ground_clock"
    assert case["gains"]["foot_placement"]["kp_x"] == -gains["foot_placement"]["kp_x"]
    assert case["gains"]["scheduling"] == {"early_touchdown_after_tau": 1.0}
    with pytest.raises(ExotoolsError, match="already runs the signs"):
        with_setup_signs(load_study(path), "paper_ground")
    path.write_text(path.read_text().replace("plant='paper-ground'\n", ""))
    with pytest.raises(ExotoolsError, match="not measured on plant 'device'"):
        load_study(path)


def test_the_premise_table_reads_each_setup_and_speed_from_the_case_names():
    from exotools.studies.premise import markdown, rows

    def run(name, seed, error, fell=False):
        summary = {
            "fell": fell,
            "steady_state_error": error,
            "mean_velocity_last_10_steps": None if error is None else 0.1 - error,
        }
        return {"ok": True, "case": {"group": name, "seed": seed}, "summary": summary}

    records = [
        run("0.1 m/s, device, clock", 0, -0.002),
        run("0.1 m/s, device, clock", 1, -0.004),
        run("0.1 m/s, paper ground mu 5, touchdown", 0, 0.01),
        run("0.1 m/s, paper ground mu 5, touchdown", 1, None, fell=True),
        {"ok": False, "case": {"group": "0.1 m/s, paper ground mu 5, touchdown", "seed": 2}},
    ]
    records[2]["summary"]["diverged_plant_steps"] = [{"plant_time_step_s": 1e-3}]
    table = rows(records)
    assert [(r["setup"], r["velocity"]) for r in table] == [
        ("device, clock", 0.1),
        ("paper ground mu 5, touchdown", 0.1),
    ]
    assert table[0]["deficit"] == [-0.002, -0.004] and table[1]["fell"] == [False, True, False]
    assert table[1]["failed"] == [False, False, True]
    page = markdown(table, "results/x")
    assert "| device, clock | 0/2 fall; -0.0030 (-0.0040 to -0.0020), 1.030 of it |" in page
    assert "1/3 fall, 1 failed, 1 at a finer plant step; +0.0100, 0.900 of it" in page
    with pytest.raises(ExotoolsError, match="is not named"):
        rows([run("no speed here", 0, 0.0)])


def test_a_dask_local_cluster_serves_nothing_over_http():
    """`--dask-local` answered /health and /metrics on 127.0.0.1:8787 while its help said "no
    dashboard"; the scheduler's HTTP server now has no routes."""
    import urllib.error
    import urllib.request

    from exotools.executor import ExecutorChoice, run_all

    codes = {}
    for _ in run_all(ExecutorChoice(jobs=1, dask_local=1), abs, [(-1,)]):  # the cluster is up
        for path in ("/status", "/health", "/metrics", "/"):
            try:
                urllib.request.urlopen(f"http://127.0.0.1:8787{path}", timeout=5)
                codes[path] = 200
            except urllib.error.HTTPError as e:
                codes[path] = e.code
            except OSError:
                codes[path] = "closed"
    assert set(codes.values()) <= {404, "closed"}, codes
