"""Every input file is read through one function: regular files only, bounded, no hang."""

from __future__ import annotations

import os
import re
import shutil

import pytest

from exotools.errors import ExotoolsError
from exotools.gait.library import GaitLibrary
from exotools.gait.library_file import GaitLibraryError
from exotools.safe_read import read_regular
from exotools.studies.report import write_report
from exotools.typed_config import read_toml


def test_fifos_devices_and_folders_are_refused_without_reading(tmp_path):
    """A FIFO hung `open`, and /dev/zero (st_size 0) read until MemoryError."""
    fifo = tmp_path / "scenario.toml"
    os.mkfifo(fifo)
    with pytest.raises(ExotoolsError, match="not a regular file"):
        read_toml(fifo, "scenario")
    with pytest.raises(GaitLibraryError, match="not a regular file"):
        GaitLibrary.load("/dev/zero")
    with pytest.raises(ExotoolsError, match="not a regular file"):
        read_toml("/dev/zero", "plant")
    with pytest.raises(ExotoolsError, match="not a regular file"):
        read_toml(tmp_path, "plant")


def test_a_file_over_the_limit_is_refused_and_one_at_it_is_read(tmp_path):
    path = tmp_path / "big.toml"
    path.write_bytes(b"a" * 101)
    with pytest.raises(ExotoolsError, match="101 bytes, more than it may be \\(100 bytes\\)"):
        read_regular(path, 100, "file")
    path.write_bytes(b"a" * 100)
    assert read_regular(path, 100, "file") == b"a" * 100


def test_a_report_embeds_no_symlink_and_no_fifo(tmp_path):
    """`ln -s /etc/hostname leak.png` in a study folder put that file, base64, into a report
    meant to be shared; a FIFO named *.png hung it."""
    study = tmp_path / "study"
    study.mkdir()
    (study / "results.md").write_text("# s\n| a |\n|---|\n| 1 |\n")
    (study / "leak.png").symlink_to("/etc/hostname")
    with pytest.raises(ExotoolsError, match="a symlink"):
        write_report([study], tmp_path / "report.html")
    (study / "leak.png").unlink()
    os.mkfifo(study / "pipe.png")
    with pytest.raises(ExotoolsError, match="not a regular file"):
        write_report([study], tmp_path / "report.html")
    assert not (tmp_path / "report.html").exists()


def test_a_recording_link_in_a_report_is_a_path_never_a_script(tmp_path):
    """A study folder named `javascript:...` became `<a href='javascript:...'>`, which ran on a
    click; the link is now "./" and percent-encoded, so no name is read as a URL scheme."""
    study = tmp_path / "javascript:document.body.setAttribute('data-pwned','yes')"
    (study / "case").mkdir(parents=True)
    (study / "results.md").write_text("# s\n| a |\n|---|\n| 1 |\n")
    (study / "case" / "recording.html").write_text("<html></html>")
    write_report([study], tmp_path / "report.html")
    page = (tmp_path / "report.html").read_text()
    assert re.findall(r"href='([^']*)'", page) == [
        "./javascript%3Adocument.body.setAttribute%28%27data-pwned%27%2C%27yes%27%29/case/"
        "recording.html"
    ]


def _sleep_and_report(folder: str) -> None:
    import time
    from pathlib import Path

    (Path(folder) / str(os.getpid())).write_text("")
    time.sleep(60)


def test_a_killed_run_takes_its_workers_with_it(tmp_path):
    """`kill -9` of `study run --jobs 2` left its two workers alive under PID 1."""
    import signal
    import subprocess
    import sys
    import time

    code = (
        "from exotools.executor import ExecutorChoice, run_all\n"
        "from tests.test_safe_read import _sleep_and_report\n"
        f"list(run_all(ExecutorChoice(jobs=2), _sleep_and_report, [({str(tmp_path)!r},)] * 2))\n"
    )
    parent = subprocess.Popen([sys.executable, "-c", code])
    deadline = time.monotonic() + 60
    while len(list(tmp_path.iterdir())) < 2 and time.monotonic() < deadline:
        time.sleep(0.1)
    workers = [int(p.name) for p in tmp_path.iterdir()]
    assert len(workers) == 2
    parent.send_signal(signal.SIGKILL)
    parent.wait()

    def alive(pid: int) -> bool:
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return False
        # a zombie is dead: it only waits for its reaper
        with open(f"/proc/{pid}/stat") as f:
            return f.read().split(") ")[-1][0] != "Z"

    deadline = time.monotonic() + 10
    while any(alive(w) for w in workers) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not any(alive(w) for w in workers)


def test_a_results_file_whose_case_names_are_not_text_is_one_error(tmp_path):
    """`study compare` on a results.json whose case name is an int or a list: a TypeError."""
    from exotools.studies.running import load_results

    for name in ("3", "[1, 2]", "null"):
        (tmp_path / "results.json").write_text(f'[{{"case": {{"name": {name}}}, "ok": true}}]')
        with pytest.raises(ExotoolsError, match="is not a run record: its case has no name"):
            load_results(tmp_path)


def test_pushes_are_bounded_together_and_in_number():
    """20 000 pushes of 100 N at one instant were accepted: 2 MN in all."""
    from exotools.simulation.scenario import scenario_from_table

    base = {"library": "results/library.json", "velocity": 0.15, "duration_s": 5.0}
    with pytest.raises(ExotoolsError, match="at most 100"):
        scenario_from_table({**base, "pushes": ["1:0.1:100"] * 101}, "run")
    with pytest.raises(ExotoolsError, match="add up to 12000 N"):
        scenario_from_table({**base, "pushes": ["1:0.1:6000", "1.05:0.1:6000"]}, "run")
    scenario_from_table({**base, "pushes": ["1:0.1:6000", "2:0.1:6000"]}, "run")  # apart: fine


def test_adaptive_weights_beyond_any_network_are_refused(tmp_path):
    """Weights of 1e308 were accepted and put inf into the regulator's log."""
    import numpy as np

    from exotools.simulation.scenario import load_adaptive_weights

    path = tmp_path / "w.npz"
    np.savez(path, weights=np.full((2, 4), 1e308), format_version=1)
    with pytest.raises(ExotoolsError, match="beyond"):
        load_adaptive_weights(str(path), 4)
    np.savez(path, weights=np.full((2, 4), 0.5), format_version=1)
    assert load_adaptive_weights(str(path), 4).shape == (2, 4)


def test_a_plot_format_matplotlib_cannot_write_is_refused_before_the_work(tmp_path, library_file):
    from tests.conftest import run_exotools

    r = run_exotools("gait", "plot", str(library_file), "--velocity", "0.15", "-o",
                     str(tmp_path / "plot.xyz"))  # fmt: skip
    assert r.returncode == 2 and "matplotlib writes" in r.stderr and "Traceback" not in r.stderr
    assert not (tmp_path / "plot.xyz").exists()
    # pgf was offered, and failed after the work, where xelatex is missing
    if shutil.which("xelatex") is None:
        r = run_exotools("gait", "plot", str(library_file), "--velocity", "0.15", "-o",
                         str(tmp_path / "plot.pgf"))  # fmt: skip
        assert r.returncode == 2 and "not 'pgf'" in r.stderr


def test_a_table_shows_a_dash_not_nan_for_a_run_shorter_than_a_step():
    from exotools.studies.tables import _number, _spread

    assert _number(float("nan"), "+.4f") == "–" and _number(None, ".1f") == "–"
    assert _spread([float("nan")], "+.4f") == "–"
    assert _spread([0.001, float("nan"), 0.003], "+.4f") == "+0.0020 ± 0.0010"


def test_schedules_past_the_run_and_a_featherweight_device_are_refused(tmp_path):
    import tomllib

    from exotools.model.params import load_device
    from exotools.simulation.scenario import scenario_from_table
    from tests.test_fuzz_loaders import ROOT, to_toml

    base = {"library": "results/library.json", "duration_s": 5.0}
    with pytest.raises(ExotoolsError, match="after the run's end"):
        scenario_from_table({**base, "velocity_schedule": "0:0,8:0.15"}, "run")
    scenario_from_table({**base, "velocity_schedule": "0:0,4:0.15"}, "run")
    device = tomllib.loads((ROOT / "models" / "atalante.toml").read_text())
    device["device"]["mass_kg"] = 1e-300
    (tmp_path / "device.toml").write_text(to_toml(device))
    with pytest.raises(ExotoolsError, match=r"mass_kg must be in \[1"):
        load_device(tmp_path / "device.toml")


def test_a_library_naming_a_file_as_a_mesh_is_refused(tmp_path):
    import json

    from tests.test_fuzz_loaders import ROOT

    raw = json.loads((ROOT / "results" / "library.json").read_text())
    raw["gaits"] = raw["gaits"][:1]
    urdf = raw["model"]["urdf"]
    start = urdf.index('filename="') + len('filename="')
    raw["model"]["urdf"] = urdf[:start] + "/etc/hostname" + urdf[urdf.index('"', start) :]
    path = tmp_path / "library.json"
    path.write_text(json.dumps(raw))
    with pytest.raises(GaitLibraryError, match="'/etc/hostname' is not a mesh file"):
        GaitLibrary.load(path)


@pytest.mark.parametrize(
    ("mesh", "message"),
    [
        ("/tmp/elsewhere.stl", "is not package://example-robot-data/<path inside it>"),
        ("file:///tmp/elsewhere.stl", "is not package://example-robot-data/<path inside it>"),
        ("package://other/robots/x.stl", "is not package://example-robot-data/<path inside it>"),
        ("package://example-robot-data/../../x.stl", "is not package://example-robot-data/"),
        ("package://example-robot-data/robots/none.stl", "is not in the installed"),
    ],
)
def test_a_library_mesh_outside_its_package_fails_the_check_not_the_simulation(
    tmp_path, mesh, message
):
    """An absolute .stl path passed `gait check`, and Drake then refused the embedded URDF at
    the simulation's start; every mesh is now its package's own file, checked on load."""
    import json

    from tests.test_fuzz_loaders import ROOT

    raw = json.loads((ROOT / "results" / "library.json").read_text())
    raw["gaits"] = raw["gaits"][:1]
    urdf = raw["model"]["urdf"]
    start = urdf.index('filename="') + len('filename="')
    raw["model"]["urdf"] = urdf[:start] + mesh + urdf[urdf.index('"', start) :]
    path = tmp_path / "library.json"
    path.write_text(json.dumps(raw))
    with pytest.raises(GaitLibraryError, match=re.escape(message)):
        GaitLibrary.load(path)


def test_compare_names_the_cases_of_two_different_studies(tmp_path, capsys):
    from exotools.cli.main import main

    for folder, name in (("a", "fast"), ("b", "slow")):
        (tmp_path / folder).mkdir()
        (tmp_path / folder / "results.json").write_text(
            f'[{{"case": {{"name": "{name}"}}, "ok": false, "error": "E"}}]'
        )
    assert main(["study", "compare", str(tmp_path / "a"), str(tmp_path / "b")]) == 1
    out = capsys.readouterr().out
    assert "'fast'" in out and "'slow'" in out and "two different studies" in out


def test_a_stopped_study_without_its_table_is_told_how_to_draw_it(tmp_path):
    (tmp_path / "s").mkdir()
    (tmp_path / "s" / "results.json").write_text(
        '[{"case": {"name": "a"}, "ok": false, "error": "E"}]'
    )
    with pytest.raises(ExotoolsError, match="exotools study render"):
        write_report([tmp_path / "s"], tmp_path / "report.html")


def test_worker_counts_are_bounded(capsys):
    from exotools.cli.main import main

    assert main(["study", "run", "studies/speeds.toml", "--jobs", "100000", "--out", "x"]) == 2
    assert "--jobs must be in [1, 64]" in capsys.readouterr().err


def test_a_study_whose_runs_all_failed_draws_its_figure_without_warnings(tmp_path):
    import warnings

    from exotools.studies.criteria import paper_criteria
    from exotools.studies.figures import write_figures
    from exotools.studies.study_file import load_study

    (tmp_path / "s.toml").write_text(
        '[study]\nname = "s"\nlibrary = "results/library.json"\n'
        '[[case]]\nname = "a"\nvelocity = 0.15\nregulator = "none"\n'
    )
    study = load_study(tmp_path / "s.toml")
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # "No artists with labels found to put in legend"
        write_figures(study, [{"case": study.cases[0], "ok": False}], tmp_path, paper_criteria())
    assert (tmp_path / "s.png").is_file()


def test_an_atomic_write_keeps_the_files_mode_and_the_umask(tmp_path):
    """Every atomic write forced 0644: a group-writable file lost its bit, and a umask of 077
    still gave a world-readable file."""
    from exotools.atomic import atomic_write_text

    shared = tmp_path / "shared.txt"
    shared.write_text("old")
    shared.chmod(0o664)
    atomic_write_text(shared, "new")
    assert shared.stat().st_mode & 0o777 == 0o664 and shared.read_text() == "new"
    old = os.umask(0o077)
    try:
        atomic_write_text(tmp_path / "private.txt", "x")
    finally:
        os.umask(old)
    assert (tmp_path / "private.txt").stat().st_mode & 0o777 == 0o600


def _die_on(marker: str, value: int) -> int:
    """A case that kills its own worker: once when `marker` names a missing file (it makes
    it), always for a negative value."""
    import os
    import signal
    from pathlib import Path

    if value < 0 or (value == 3 and not Path(marker).exists()):
        Path(marker).touch()
        os.kill(os.getpid(), signal.SIGKILL)
    return value


def test_a_killed_worker_loses_no_other_case_and_its_own_only_if_it_dies_alone(tmp_path):
    """One `--jobs 2` worker killed with kill -9 aborted the study with BrokenProcessPool:
    now the cases it may have held run again, alone, and only a case that kills its lone
    worker too comes back lost."""
    from exotools.executor import ExecutorChoice, run_all

    marker = str(tmp_path / "killed_once")
    calls = [(marker, v) for v in (1, 2, 3, 4, 5, -1, 6)]
    results = list(
        run_all(ExecutorChoice(jobs=2), _die_on, calls, on_lost=lambda m, v: ("lost", v))
    )
    assert sorted(r for r in results if isinstance(r, int)) == [1, 2, 3, 4, 5, 6]
    assert [r for r in results if not isinstance(r, int)] == [("lost", -1)]
    with pytest.raises(ExotoolsError, match="a worker process died"):
        list(run_all(ExecutorChoice(jobs=2), _die_on, [(marker, -1)]))


def _count_to(n: int, emit) -> int:
    """A call that sends its partial results (n, 0) ... (n, n - 1), then returns n."""
    import time

    for i in range(n):
        emit((n, i))
        time.sleep(0.05)
    return n


@pytest.mark.parametrize(
    "choice", [{"jobs": 1}, {"jobs": 2}, {"dask_local": 1}], ids=["in-process", "pool", "dask"]
)
def test_a_calls_messages_all_arrive_and_before_its_result(choice):
    """What a gait build saves as each gait is solved: every message a call emits reaches the
    parent, in the order sent, and none after the call's own result."""
    from exotools.executor import ExecutorChoice, run_all

    log: list = []
    for result in run_all(
        ExecutorChoice(**choice), _count_to, [(n,) for n in (3, 1, 4)], on_message=log.append
    ):
        log.append(("done", result))
    for n in (3, 1, 4):
        sent = [m for m in log if m[0] == n]
        assert sent == [(n, i) for i in range(n)]
        assert log.index(("done", n)) > log.index((n, n - 1))
    assert len(log) == 3 + 3 + 1 + 4


@pytest.mark.parametrize(
    "command",
    ["simulate --adaptive-weights", "study compare", "study page --page", "gait landing --beside",
     "study run over a FIFO log"],
)  # fmt: skip
def test_no_command_hangs_on_a_fifo(tmp_path, command):
    """Each of these hung on a FIFO (or /dev/zero) where a file was expected."""
    from pathlib import Path

    from tests.conftest import run_exotools

    root = Path(__file__).resolve().parents[1]
    library = str(root / "results" / "library.json")
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    if command == "simulate --adaptive-weights":
        args = [
            "simulate",
            "--library",
            library,
            "--velocity",
            "0.15",
            "--regulator",
            "adaptive",
            "--duration",
            "0.1",
            "--adaptive-weights",
            str(fifo),
            "--out",
            str(tmp_path / "o"),
        ]
    elif command == "study compare":
        for name in ("a", "b"):
            (tmp_path / name).mkdir()
            os.mkfifo(tmp_path / name / "results.json")
        args = ["study", "compare", str(tmp_path / "a"), str(tmp_path / "b")]
    elif command == "study page --page":
        args = [
            "study",
            "page",
            str(root / "studies" / "claims.toml"),
            "--results",
            str(root / "results"),
            "--page",
            str(fifo),
        ]
    elif command == "gait landing --beside":
        args = ["gait", "landing", library, "--beside", str(fifo), "--out", str(tmp_path / "o")]
    else:
        study = tmp_path / "s.toml"
        study.write_text(
            f"[study]\nname = 's'\nlibrary = '{library}'\nduration_s = 0.05\nstart = 'orbit'\n"
            "estimator = 'ground-truth'\n[[case]]\nname = 'a'\nvelocity = 0.15\n"
            "regulator = 'none'\n"
        )
        out = tmp_path / "out"
        assert run_exotools("study", "run", str(study), "--out", str(out)).returncode == 0
        (out / "a" / "log.npz").unlink()  # a FIFO as the log: the case is run again
        os.mkfifo(out / "a" / "log.npz")
        args = ["study", "run", str(study), "--out", str(out)]
    result = run_exotools(*args, timeout=120)  # a hang fails here, on the timeout
    assert "Traceback" not in result.stderr, result.stderr
    if command != "study run over a FIFO log":
        assert result.returncode == 2 and "not a regular file" in result.stderr, result.stderr


def test_a_small_npz_declaring_a_huge_array_is_refused_before_allocation(tmp_path):
    """A 3 MB .npz that declares a (2, 2e8) weights array was allocated in full (3 GB)
    before its shape was checked; the header is read first now."""
    import zipfile

    import numpy as np

    from exotools.simulation.scenario import load_adaptive_weights

    path = tmp_path / "w.npz"
    header = np.lib.format.header_data_from_array_1_0(np.zeros((2, 4)))
    header["shape"] = (2, 200_000_000)
    with zipfile.ZipFile(path, "w") as archive:
        with archive.open("weights.npy", "w") as f:
            np.lib.format.write_array_header_1_0(f, header)
            f.write(np.zeros(1000).tobytes())
        with archive.open("format_version.npy", "w") as f:
            np.lib.format.write_array(f, np.array(1))
    with pytest.raises(ExotoolsError, match="declares 3200000000 bytes"):
        load_adaptive_weights(str(path), 4)


def test_compare_says_how_large_a_difference_is_and_names_the_machine(tmp_path):
    """A rerun on another CPU agreed to 12 digits, and compare said only "30 differences"
    and "the code differs"; it now gives the largest difference and names the machine."""
    import json

    from exotools.studies.compare import compare_sweeps, difference_cause

    def record(error, cpu):
        ran = {"code_sha256": "c", "versions": {"numpy": "2"}, "machine": {"cpu": cpu}}
        return {
            "case": {"name": "a"}, "ok": True, "t_step": [1.0], "v_step": [0.15],
            "summary": {"fell": False, "fell_at_s": None, "steady_state_error": error,
                        "ran_with": ran},
        }  # fmt: skip

    for folder, error, cpu in (("a", -0.004010841812332883, "Intel"),
                               ("b", -0.004010841812329802, "AMD EPYC")):  # fmt: skip
        (tmp_path / folder).mkdir()
        (tmp_path / folder / "results.json").write_text(json.dumps([record(error, cpu)]))
    _, differences, _ = compare_sweeps(tmp_path / "a", tmp_path / "b")
    assert differences == [
        "a: summary differs (steady_state_error); largest: steady_state_error 3.1e-15 abs, "
        "7.7e-13 rel"
    ]
    cause = difference_cause(tmp_path / "a", tmp_path / "b")
    assert "the machine differs (cpu Intel against AMD EPYC" in cause
    assert "the code differs" not in cause
