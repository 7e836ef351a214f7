"""One front door: a Scenario from flags, a study case or a file runs through one `run`, and the
run and study folders stay whole and inside where they were asked for."""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import numpy as np
import pytest

from exotools.atomic_folder import recover, staging_folder, swap_in
from exotools.cli.main import main
from exotools.errors import ExotoolsError
from exotools.simulation.scenario import Scenario, load_scenario, scenario_from_table
from exotools.studies.study_file import MAX_CASES, case_folder, load_study
from tests.conftest import run_exotools

ROOT = Path(__file__).resolve().parents[1]

ONE_CASE = """
[study]
name = "one"
library = "{library}"
duration_s = {duration}
start = "orbit"

[[case]]
name = "{name}"
velocity = 0.15
regulator = "foot-placement"
seed = 3
"""


def _study(tmp_path, library_file, name="one case", duration=0.6):
    path = tmp_path / "one.toml"
    path.write_text(ONE_CASE.format(library=library_file, duration=duration, name=name))
    return path


def _one_line_error(capsys) -> str:
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err, err
    return err


def test_simulate_and_a_one_case_study_write_identical_logs(library_file, tmp_path):
    sim = run_exotools(
        "simulate", "--library", str(library_file), "--velocity", "0.15", "--duration", "0.6",
        "--start", "orbit", "--seed", "3", "--out", str(tmp_path / "sim"),
    )  # fmt: skip
    assert sim.returncode == 0, sim.stderr
    assert "half spaces" not in sim.stderr and "nan m/s" not in sim.stdout
    assert "no complete step" in sim.stdout  # a run shorter than a step says so
    study = run_exotools(
        "study", "run", str(_study(tmp_path, library_file)), "--out", str(tmp_path / "study")
    )
    assert study.returncode == 0, study.stderr
    a = np.load(tmp_path / "sim" / "log.npz")
    b = np.load(tmp_path / "study" / "one_case" / "log.npz")
    assert sorted(a.files) == sorted(b.files)
    assert all(np.array_equal(a[k], b[k]) for k in a.files)
    ran = [
        json.loads((folder / "summary.json").read_text())["ran_with"]
        for folder in (tmp_path / "sim", tmp_path / "study" / "one_case")
    ]
    assert ran[0]["scenario_sha256"] == ran[1]["scenario_sha256"]
    assert ran[0]["gains"] == ran[1]["gains"] and ran[0]["gains"]["pd"]["kp"]["knee"] > 0
    # a rerun resumes, and says so
    again = run_exotools(
        "study", "run", str(_study(tmp_path, library_file)), "--out", str(tmp_path / "study")
    )
    assert again.returncode == 0 and "0 cases ran, 1 were already done" in again.stdout


def test_a_scenario_file_is_checked_at_load_and_flags_override_it(tmp_path, library_file):
    path = tmp_path / "walk.toml"
    path.write_text(f'[scenario]\nlibrary = "{library_file}"\nvelocity = 0.15\nseed = 4\n')
    assert load_scenario(path, {"seed": 5}) == Scenario(
        library=str(library_file), velocity=0.15, seed=5
    )
    path.write_text(f'[scenario]\nlibrary = "{library_file}"\nvelocity = 0.15\nkp = 1\n')
    with pytest.raises(ExotoolsError, match=r"walk.toml.*unknown key 'kp'"):
        load_scenario(path)
    for table, message in (
        ({"velocity": 0.15, "duration_s": 1e9}, "duration_s must be in"),
        ({"velocity": float("nan")}, "velocity must be finite"),
        ({"velocity": 0.15, "velocity_schedule": "0:0.1"}, "exactly one of"),
        ({"velocity": 0.15, "gains": {"pd": {"kp": "stiff"}}}, "pd.kp"),
        ({"velocity": 0.15, "pushes": ["1:0.1:1e308"]}, "push"),
        ({"velocity": 0.15, "robot": "r.toml", "patient_mass_kg": 70.0}, "not to a robot"),
    ):
        with pytest.raises(ExotoolsError, match=message):
            scenario_from_table({"library": "x.json", **table}, "here")


def test_simulate_refuses_an_absurd_duration_in_one_line(library_file, tmp_path, capsys):
    rc = main(
        ["simulate", "--library", str(library_file), "--velocity", "0.15", "--duration", "1e9",
         "--out", str(tmp_path / "run")]
    )  # fmt: skip
    assert rc == 2 and "duration_s must be in" in _one_line_error(capsys)
    assert not (tmp_path / "run").exists()


def test_a_case_named_dotdot_stays_inside_the_study_folder(library_file, tmp_path):
    """Defect 1: '..' wrote the case's files into the folder above --out and deleted its
    recording.html there."""
    assert case_folder("..") not in ("", ".", "..") and "/" not in case_folder("../x")
    out = tmp_path / "out"
    out.mkdir()
    (tmp_path / "recording.html").write_text("keep me")
    r = run_exotools(
        "study", "run", str(_study(tmp_path, library_file, name="..", duration=0.05)),
        "--out", str(out),
    )  # fmt: skip
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "recording.html").read_text() == "keep me"
    assert not (tmp_path / "log.npz").exists() and not (tmp_path / "summary.json").exists()
    (folder,) = [p for p in out.iterdir() if p.is_dir()]
    assert (folder / "summary.json").exists()


def test_case_names_that_share_a_folder_are_refused(tmp_path):
    """Defect 4: "a b" and "a_b" overwrote each other and a resume flip-flopped."""
    path = tmp_path / "twins.toml"
    case = "[[case]]\nname = '{}'\nvelocity = 0.15\nregulator = 'none'\n"
    path.write_text("[study]\n" + case.format("a b") + case.format("a_b"))
    with pytest.raises(ExotoolsError, match="same folder 'a_b'"):
        load_study(path)


def test_a_huge_grid_is_refused_before_it_is_built(tmp_path):
    path = tmp_path / "huge.toml"
    values = ", ".join(str(0.1 + i * 1e-4) for i in range(1000))
    path.write_text(
        f"[study]\nseeds = [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10]\n[grid]\nvelocity = [{values}]\n"
        "regulator = ['none']\n"
    )
    with pytest.raises(ExotoolsError, match=f"11000 cases; a study holds at most {MAX_CASES}"):
        load_study(path)


def test_a_truncated_log_reruns_its_case_and_compare_reports_it(library_file, tmp_path):
    """Defect 5: a truncated log.npz beside a valid summary.json gave a BadZipFile traceback
    in the resume and in `study compare`."""
    study = _study(tmp_path, library_file, duration=0.05)
    for out in ("a", "b"):
        r = run_exotools("study", "run", str(study), "--out", str(tmp_path / out))
        assert r.returncode == 0, r.stderr
    log = tmp_path / "b" / "one_case" / "log.npz"
    log.write_bytes(log.read_bytes()[:200])
    compared = run_exotools("study", "compare", str(tmp_path / "a"), str(tmp_path / "b"))
    assert compared.returncode == 1 and "log.npz differs (or is unreadable)" in compared.stdout
    assert "Traceback" not in compared.stderr
    again = run_exotools("study", "run", str(study), "--out", str(tmp_path / "b"))
    assert again.returncode == 0 and "1 cases ran, 0 were already done" in again.stdout
    assert np.load(log)["pelvis"].size > 0


def test_publishing_a_published_folder_onto_itself_keeps_it(tmp_path, monkeypatch, capsys):
    """Defect 2: `study publish results/X` onto the default --results deleted X's files."""
    monkeypatch.chdir(tmp_path)
    published = tmp_path / "results" / "speeds"
    published.mkdir(parents=True)
    (published / "results.json").write_text(
        '[{"case": {"name": "a"}, "ok": false, "error": "E"}]\n'
    )
    (published / "results.md").write_text("# speeds\n")
    (published / "speeds.png").write_bytes(b"png")
    before = {p.name: p.read_bytes() for p in published.iterdir()}
    assert main(["study", "publish", "results/speeds"]) == 2
    assert "already the published folder" in _one_line_error(capsys)
    assert {p.name: p.read_bytes() for p in published.iterdir()} == before


def test_publish_and_report_refuse_a_target_that_overlaps_their_source(
    tmp_path, monkeypatch, capsys
):
    """A run folder inside the folder it would be published as (the swap deleted it, logs and
    all), and a report written over a study's own results.json: one line, nothing touched."""
    monkeypatch.chdir(tmp_path)
    run = tmp_path / "pub" / "results.md" / "results.md"
    run.mkdir(parents=True)
    (run / "results.json").write_text('[{"case": {"name": "a"}, "ok": false, "error": "E"}]\n')
    (run / "results.md").write_text("# s\n| a |\n|---|\n| 1 |\n")
    (run / "a").mkdir()
    (run / "a" / "log.npz").write_bytes(b"log")
    before = sorted(str(p.relative_to(tmp_path)) for p in (tmp_path / "pub").rglob("*"))
    assert main(["study", "publish", "pub/results.md/results.md", "--results", "pub"]) == 2
    assert "overlaps its source" in _one_line_error(capsys)
    assert main(["study", "report", str(run), "-o", str(run / "results.json")]) == 2
    assert "overlaps its source" in _one_line_error(capsys)
    assert sorted(str(p.relative_to(tmp_path)) for p in (tmp_path / "pub").rglob("*")) == before
    assert (run / "results.json").read_text().startswith("[{")


def test_a_publish_never_mixes_old_and_new_files(tmp_path):
    from exotools.studies.publishing import publish

    run_folder = tmp_path / "out" / "speeds"
    run_folder.mkdir(parents=True)
    (run_folder / "results.json").write_text(
        '[{"case": {"name": "a"}, "ok": false, "error": "E"}]\n'
    )
    (run_folder / "results.md").write_text("# new\n")
    old = tmp_path / "results" / "speeds"
    old.mkdir(parents=True)
    (old / "old_figure.png").write_bytes(b"old")
    (old / "notes.txt").write_text("mine")
    with pytest.raises(ExotoolsError, match=r"notes\.txt"):  # a file publish did not write
        publish(run_folder, tmp_path / "results")
    (old / "notes.txt").unlink()
    publish(run_folder, tmp_path / "results")
    assert sorted(p.name for p in old.iterdir()) == ["manifest.json", "results.json", "results.md"]
    assert not [p for p in old.parent.iterdir() if p.name.startswith(".")]


def test_report_on_a_corrupt_results_file_is_one_line_and_a_glob_may_hold_the_report(
    tmp_path, capsys
):
    study = tmp_path / "studies" / "s"
    study.mkdir(parents=True)
    (study / "results.md").write_text("# s\n| a | b |\n|---|---|\n| 1 | 2 |\n")
    (study / "results.json").write_text("[" * 100_000)
    report = tmp_path / "studies" / "report.html"
    assert main(["study", "report", str(study), "-o", str(report)]) == 2
    assert "results.json" in _one_line_error(capsys) and not report.exists()
    (study / "results.json").write_text("[]")
    for _ in range(2):  # the second time, `studies/*` also matches the report itself
        folders = sorted(str(p) for p in (tmp_path / "studies").iterdir())
        assert main(["study", "report", *folders, "-o", str(report)]) == 0
    assert "<h2>s</h2>" in report.read_text()


def test_a_second_writer_into_one_out_is_refused_in_one_line(library_file, tmp_path):
    """Two `study run` (or `simulate`) into one --out lost a case and shared one staging
    folder: while one holds the folder's lock the other is refused before any work."""
    from exotools.atomic_folder import locked

    out = tmp_path / "mix"
    with locked(out):
        study = run_exotools("study", "run", str(_study(tmp_path, library_file)), "--out", str(out))
        sim = run_exotools(
            "simulate", "--library", str(library_file), "--velocity", "0.15", "--duration",
            "0.05", "--out", str(out / "one_case"),
        )  # fmt: skip
    assert study.returncode == 2 and "being written by another exotools process" in study.stderr
    assert "Traceback" not in study.stderr
    # the run folder inside it has its own lock: a simulate there is not blocked by the study's;
    # the refused study wrote nothing
    assert sim.returncode == 0, sim.stderr
    assert sorted(p.name for p in out.iterdir()) == ["one_case"]  # its lock is gone


def test_a_symlinked_out_is_refused_before_any_work(library_file, tmp_path):
    """`--out sl/link` (link -> real) replaced the link by a folder, left `.link.exotools_old`,
    and every later run failed after simulating."""
    (tmp_path / "real").mkdir()
    (tmp_path / "link").symlink_to(tmp_path / "real")
    r = run_exotools(
        "simulate", "--library", str(library_file), "--velocity", "0.15", "--duration", "0.05",
        "--out", str(tmp_path / "link"),
    )  # fmt: skip
    assert r.returncode == 2 and "is a symlink" in r.stderr and "Traceback" not in r.stderr
    assert (tmp_path / "link").is_symlink() and not any((tmp_path / "real").iterdir())
    assert sorted(p.name for p in tmp_path.iterdir()) == ["link", "real"]


def test_staging_folders_are_per_process_and_a_dead_writers_are_cleared(tmp_path):
    import os
    import subprocess
    import sys

    target = tmp_path / "run"
    ours = staging_folder(target)
    assert ours.name.endswith(f".{os.getpid()}")
    other = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(30)"])
    try:
        living = tmp_path / f".run.exotools_new.{other.pid}"
        dead = tmp_path / ".run.exotools_new.999999999"
        living.mkdir()
        dead.mkdir()
        recover(target)
        assert living.exists() and not dead.exists() and not ours.exists()
    finally:
        other.kill()


@pytest.mark.parametrize("killed_after", ["staging", "old_aside", "new_in"])
def test_a_swap_killed_at_any_point_leaves_one_complete_folder(tmp_path, killed_after):
    """Defect 12: SIGKILL during a run's final moves left a new log.npz beside the old
    summary.json, and staging folders nothing removed. Each state a kill can leave on disk
    recovers to the old complete folder or the new one."""
    target = tmp_path / "run"
    target.mkdir()
    for name in ("log.npz", "summary.json"):
        (target / name).write_text("old")
    staging = staging_folder(target)
    for name in ("log.npz", "summary.json"):
        (staging / name).write_text("new")
    old = tmp_path / ".run.exotools_old"
    if killed_after in ("old_aside", "new_in"):
        target.rename(old)
    if killed_after == "new_in":
        staging.rename(target)
    recover(target)
    contents = {(target / n).read_text() for n in ("log.npz", "summary.json")}
    assert contents == ({"new"} if killed_after == "new_in" else {"old"})
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]
    staging = staging_folder(target)
    (staging / "summary.json").write_text("newer")
    swap_in(staging, target)
    assert [p.name for p in target.iterdir()] == ["summary.json"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]


def test_a_run_never_replaces_a_folder_holding_other_files(library_file, tmp_path, capsys):
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "thesis.tex").write_text("months of work")
    rc = main(
        ["simulate", "--library", str(library_file), "--velocity", "0.15", "--duration", "0.1",
         "--out", str(mine)]
    )  # fmt: skip
    assert rc == 2 and "thesis.tex" in _one_line_error(capsys)
    assert [p.name for p in mine.iterdir()] == ["thesis.tex"]
    shutil.rmtree(mine)


def _mini_study(tmp_path) -> Path:
    path = tmp_path / "mini.toml"
    path.write_text(
        f"[study]\nname = 'mini'\nlibrary = '{ROOT / 'results' / 'library.json'}'\n"
        "duration_s = 0.05\nstart = 'orbit'\nestimator = 'ground-truth'\n"
        "[[case]]\nname = 'a'\nvelocity = 0.15\nregulator = 'none'\n"
    )
    return path


@pytest.mark.parametrize(
    ("out", "message"),
    [
        ("", "not an empty string"),
        (".", "the working folder or holds it"),
        ("..", "the working folder or holds it"),
        ("x*", "without any of"),
        ("a" * 238, "at most 200 bytes"),
    ],
)
def test_an_output_folder_name_is_refused_before_any_run(tmp_path, monkeypatch, out, message):
    """`--out ''` wrote into the working folder, `--out .` swapped it away from under the
    shell, `--out 'x*'` deleted another writer's staging folder (a glob), and a 238-character
    name failed only after the simulation."""
    work = tmp_path / "work"
    work.mkdir()
    study = _mini_study(tmp_path)
    result = run_exotools("study", "run", str(study), "--out", out, cwd=work)
    assert result.returncode == 2 and message in result.stderr, result.stderr
    assert sorted(p.name for p in work.iterdir()) == []


def test_study_run_refuses_a_folder_holding_the_users_own_files(tmp_path):
    """`study run --out u` replaced the user's own u/results.md and u/results.json."""
    study = _mini_study(tmp_path)
    out = tmp_path / "u"
    out.mkdir()
    (out / "results.md").write_text("my notes\n")
    (out / "results.json").write_text('{"mine": 1}\n')
    result = run_exotools("study", "run", str(study), "--out", str(out))
    assert result.returncode == 2 and "holds 'results.json'" in result.stderr, result.stderr
    assert (out / "results.md").read_text() == "my notes\n"
    (out / "results.json").unlink()
    result = run_exotools("study", "run", str(study), "--out", str(out))
    assert result.returncode == 2 and "holds 'results.md'" in result.stderr
    (out / "results.md").unlink()
    # its own earlier run is resumed, not refused
    assert run_exotools("study", "run", str(study), "--out", str(out)).returncode == 0
    again = run_exotools("study", "run", str(study), "--out", str(out))
    assert again.returncode == 0 and "already done" in again.stdout + again.stderr


def test_a_glob_named_folder_keeps_another_writers_staging(tmp_path):
    """recover() globbed `.x*.exotools_new.*`, which matched the live staging folder of `xyz`."""
    live = tmp_path / f".xyz.exotools_new.{os.getppid()}"
    live.mkdir()
    recover(tmp_path / "x*")
    assert live.exists()


def test_a_symlink_to_a_locked_folder_is_the_same_lock(tmp_path):
    """`--out a/real` and `--out a/link` (a link to it) both ran, each failing a case."""
    from exotools.atomic_folder import locked

    real = tmp_path / "real"
    real.mkdir()
    (tmp_path / "link").symlink_to(real)
    with (
        locked(real),
        pytest.raises(ExotoolsError, match="being written by another"),
        locked(tmp_path / "link"),
    ):
        pass


def test_a_recording_asked_for_after_the_run_is_made_on_resume(tmp_path):
    """Adding `recordings` to a finished study said "already done" and wrote no recording."""
    study = _mini_study(tmp_path)
    out = tmp_path / "out"
    assert run_exotools("study", "run", str(study), "--out", str(out)).returncode == 0
    assert not (out / "a" / "recording.html").exists()
    study.write_text(study.read_text().replace("[study]\n", "[study]\nrecordings = ['a']\n"))
    again = run_exotools("study", "run", str(study), "--out", str(out))
    assert again.returncode == 0 and "(resumed)" not in again.stdout + again.stderr
    assert (out / "a" / "recording.html").stat().st_size > 1000


def test_a_terminated_study_leaves_no_lock_behind(tmp_path):
    """A lock file stayed after SIGTERM: the command now unwinds, removing it, and exits 143."""
    import signal
    import subprocess
    import sys
    import time

    study = _mini_study(tmp_path)
    study.write_text(study.read_text().replace("duration_s = 0.05", "duration_s = 30.0"))
    out = tmp_path / "out"
    process = subprocess.Popen(
        [sys.executable, "-m", "exotools.cli.main", "study", "run", str(study), "--out", str(out)],
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    lock = tmp_path / ".out.exotools_lock"
    deadline = time.monotonic() + 120
    while not lock.exists() and time.monotonic() < deadline:
        time.sleep(0.2)
    assert lock.exists()
    time.sleep(1.0)
    process.send_signal(signal.SIGTERM)
    _, err = process.communicate(timeout=120)
    assert process.returncode == 143 and "terminated" in err, err
    assert not lock.exists()


def test_an_envelope_studys_own_outputs_are_its_own(tmp_path):
    """The resume check knows what write_envelope writes, so an envelope study resumes."""
    from exotools.studies.running import owned_by_study

    path = tmp_path / "env.toml"
    path.write_text("[study]\nname = 'env'\nduration_s = 5.0\n[random]\ncases = 3\n")
    study = load_study(path)
    for name in ("envelope.md", "envelope_push.png", "envelope_patient.svg", "env.png"):
        (tmp_path / name).write_bytes(b"x")
        assert owned_by_study(study, tmp_path / name)
    (tmp_path / "notes.png").write_bytes(b"x")
    assert not owned_by_study(study, tmp_path / "notes.png")
