"""Bad input from the command line is one line `exotools: error: ...`, exit status 2,
no traceback and nothing written; `-o` makes missing folders; bare `exotools` shows the usage."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from exotools import paths
from exotools.cli.main import main


def _refused(capsys, argv: list[str], *needles: str) -> str:
    """Run `exotools ARGV`; check one error line holding every needle and exit status 2."""
    status = main(argv)
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert status == 2, err
    assert len(lines) == 1 and lines[0].startswith("exotools: error: "), err
    assert "Traceback" not in err
    for needle in needles:
        assert needle in lines[0], err
    return lines[0]


@pytest.mark.parametrize(
    ("options", "needles"),
    [
        (["--patient-mass", "1e308", "--allow-overweight"], ["--patient-mass", "20-300 kg"]),
        (["--patient-mass", "nan"], ["--patient-mass", "20-300 kg"]),
        (["--patient-height", "1e300"], ["--patient-height", "1.4-2.1 m"]),
        (["--pelvis-mass-delta", "1e308"], ["--pelvis-mass-delta", "at most 300 kg"]),
        (["--pelvis-mass-delta", "-60"], ["--pelvis-mass-delta", "no mass"]),
        (["--pelvis-com-offset", "1e308"], ["--pelvis-com-offset", "±0.5 m"]),
    ],
)
@pytest.mark.parametrize("command", ["build", "show"])
def test_model_options_out_of_bounds(capsys, tmp_path, command, options, needles):
    target = tmp_path / "new" / f"model.{'urdf' if command == 'build' else 'html'}"
    _refused(capsys, ["model", command, *options, "-o", str(target)], *needles)
    assert list(tmp_path.iterdir()) == []  # neither the file nor its folder


def _edited(tmp_path: Path, source: Path, old: str, new: str) -> Path:
    text = source.read_text()
    assert old in text, old
    target = tmp_path / f"edited_{source.name}"
    target.write_text(text.replace(old, new, 1))
    return target


@pytest.mark.parametrize(
    ("option", "source", "old", "new", "key"),
    [
        ("--patient-file", paths.PATIENT_FILE, "mass_kg = 60.0", "mass_kg = nan", "mass_kg"),
        ("--patient-file", paths.PATIENT_FILE, "com_fraction = 0.626", "com_fraction = nan", "com"),
        (
            "--patient-file",
            paths.PATIENT_FILE,
            "gyration_fraction = 0.496",
            "gyration_fraction = 1e308",
            "segments.hat.gyration_fraction",
        ),
        (
            "--patient-file",
            paths.PATIENT_FILE,
            "height_range_m = [1.4, 2.1]",
            "height_range_m = [1.4, 1e308]",
            "height_range_m[1]",
        ),
        ("--device-file", paths.DEVICE_FILE, "mass_kg = 75.0", "mass_kg = 1e308", "device.mass_kg"),
        (
            "--device-file",
            paths.DEVICE_FILE,
            "box = [0.14, 0.40, 0.30]",
            "box = [0.14, nan, 0.30]",
            "links.pelvis.box[1]",
        ),
        (
            "--device-file",
            paths.DEVICE_FILE,
            "center = [-0.10, 0.0, 0.12]",
            "center = [1e308, 0.0, 0.12]",
            "links.pelvis.center[0]",
        ),
        (
            "--device-file",
            paths.DEVICE_FILE,
            "sole_forward_offset_m = 0.06",
            "sole_forward_offset_m = nan",
            "sole_forward_offset_m",
        ),
        (
            "--device-file",
            paths.DEVICE_FILE,
            "thigh_length_m = 0.38",
            "thigh_length_m = 1e308",
            "thigh_length_m",
        ),
    ],
)
def test_nan_or_huge_numbers_in_parameter_files(capsys, tmp_path, option, source, old, new, key):
    edited = _edited(tmp_path, source, old, new)
    target = tmp_path / "out" / "model.urdf"
    extra = ["--patient-height", "1e300"] if "height_range_m" in new else []
    _refused(capsys, ["model", "build", option, str(edited), *extra, "-o", str(target)], key)
    assert sorted(p.name for p in tmp_path.iterdir()) == [edited.name]


def test_gait_build_with_a_huge_pelvis_delta_is_one_line_not_a_crash(tmp_path):
    # A segmentation fault in the optimizer kills the interpreter: run it in a subprocess.
    r = subprocess.run(
        [sys.executable, "-m", "exotools.cli.main", "gait", "build", "--velocities",
         "0.15:0.15:0.05", "--pelvis-mass-delta", "1e308", "-o", "lib.json"],
        capture_output=True, text=True, timeout=300, cwd=tmp_path,
    )  # fmt: skip
    assert r.returncode == 2, (r.returncode, r.stderr[-2000:])
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "--pelvis-mass-delta" in lines[0], r.stderr
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    ("push", "needle"),
    [("0.5:0.1:1e308", "force"), ("0.5:0.1:nan", "force"), ("1e308:0.1:100", "start T")],
)
def test_simulate_push_out_of_bounds(capsys, tmp_path, push, needle):
    out = tmp_path / "run"
    line = _refused(
        capsys,
        ["simulate", "--library", str(tmp_path / "missing.json"), "--velocity", "0.15",
         "--push", push, "--out", str(out)],
        "malformed push", needle,
    )  # fmt: skip
    assert "does not exist" not in line  # the push is checked before the library is read
    assert list(tmp_path.iterdir()) == []


def test_study_run_refuses_a_bad_scheduler_address_first(capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # the study's library (results/library.json) is missing here too
    study = Path(paths.REPO_ROOT) / "studies" / "speeds.toml"
    argv = ["study", "run", str(study), "--scheduler", "nonsense://", "--out", "runs"]
    _refused(capsys, argv, "--scheduler 'nonsense://' is not a Dask scheduler address")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    "flags",
    [
        ["--jobs", "2", "--dask-local", "2"],
        ["--scheduler", "tcp://127.0.0.1:8786", "--dask-local", "2"],
        ["--jobs", "2", "--scheduler", "tcp://127.0.0.1:8786"],
    ],
)
def test_two_places_to_run_are_refused_not_one_dropped(capsys, tmp_path, monkeypatch, flags):
    """`--jobs` beside `--dask-local`, and `--dask-local` beside `--scheduler`, were silently
    ignored."""
    monkeypatch.chdir(tmp_path)
    study = Path(paths.REPO_ROOT) / "studies" / "speeds.toml"
    argv = ["study", "run", str(study), *flags, "--out", "runs"]
    _refused(capsys, argv, f"{flags[0]} and {flags[2]} choose two places to run")
    assert list(tmp_path.iterdir()) == []


def test_model_build_makes_the_missing_output_folders(capsys, tmp_path):
    # the README tour's first command, into a folder that does not exist yet
    target = tmp_path / "out" / "patient80.urdf"
    status = main(
        ["model", "build", "--patient-mass", "80", "--patient-height", "1.82", "-o", str(target)]
    )
    assert status == 0, capsys.readouterr().err
    assert target.read_text().startswith("<?xml")
    assert sorted(p.name for p in target.parent.iterdir()) == ["patient80.urdf"]


def test_model_output_under_an_unwritable_ancestor_fails_before_any_work(capsys):
    # /proc takes no new folder even for root (permission bits would not stop root)
    _refused(
        capsys,
        ["model", "show", "-o", "/proc/exotools_missing/model.html"],
        "'/proc' is not writable",
    )
    assert not Path("/proc/exotools_missing").exists()


def test_bare_exotools_prints_the_usage_to_stderr(capsys):
    assert main([]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    assert captured.err.startswith("usage: exotools")
    for command in ("model", "gait", "simulate", "study"):
        assert command in captured.err


def test_an_output_past_the_file_size_limit_names_its_file(tmp_path):
    """A write that hit the file-size limit said "File too large" and named no file."""
    import resource
    import subprocess
    import sys

    out = tmp_path / "model.urdf"

    def limit():
        resource.setrlimit(resource.RLIMIT_FSIZE, (1024, 1024))

    done = subprocess.run(
        [sys.executable, "-m", "exotools.cli.main", "model", "build", "-o", str(out)],
        capture_output=True, text=True, preexec_fn=limit, timeout=300,
    )  # fmt: skip
    assert done.returncode == 2 and f"{out}: File too large" in done.stderr, done.stderr
    assert not out.exists()


def test_a_report_of_a_file_says_it_is_not_a_folder(capsys, tmp_path):
    """`study report afile` said "no study folder given"."""
    afile = tmp_path / "afile"
    afile.write_text("x")
    _refused(capsys, ["study", "report", str(afile), "-o", str(tmp_path / "r.html")],
             "afile is not a folder")  # fmt: skip
