"""Every input file is read through one function: regular files only, bounded, no hang."""

from __future__ import annotations

import os

import pytest

from exotools.errors import ExotoolsError
from exotools.gait.library import GaitLibrary, GaitLibraryError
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
        with pytest.raises(ExotoolsError, match="not a study's results"):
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
