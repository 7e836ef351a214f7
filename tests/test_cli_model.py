"""`exotools model build|show` from the command line: outputs, and bad input in one line."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

EXOTOOLS = [sys.executable, "-m", "exotools.cli.main"]


def run(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([*EXOTOOLS, *args], capture_output=True, text=True, cwd=cwd, timeout=300)


def test_help_lists_commands():
    out = run("--help")
    assert out.returncode == 0
    assert "model" in out.stdout


def test_model_build_writes_a_loadable_urdf(tmp_path):
    target = tmp_path / "heavy.urdf"
    out = run(
        "model", "build", "--patient-mass", "80", "--pelvis-mass-delta", "5", "-o", str(target)
    )
    assert out.returncode == 0, out.stderr
    model = pin.buildModelFromXML(target.read_text(), pin.JointModelFreeFlyer())
    assert pin.computeTotalMass(model) == pytest.approx(75 + 80 + 5, abs=1e-6)
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no temporary left


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--patient-mass", "0"], "patient mass must be a positive"),
        (["--patient-mass", "-3"], "patient mass must be a positive"),
        (["--patient-height", "1.2"], "patient height must be within 1.4-2.1 m"),
        (["--patient-height", "2.5"], "patient height must be within 1.4-2.1 m"),
        (["--patient-mass", "95"], "exceeds the device limit of 90 kg"),
        (["--no-such-option", "1"], "unrecognized arguments: --no-such-option"),
        (["--patient-mass", "heavy"], "invalid float value: 'heavy'"),
    ],
)
def test_bad_input_is_one_line_exit_2_no_file(tmp_path, args, message):
    target = tmp_path / "model.urdf"
    out = run("model", "build", *args, "-o", str(target))
    assert out.returncode == 2
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0], out.stderr
    assert "Traceback" not in out.stderr
    assert list(tmp_path.iterdir()) == []


def test_unwritable_output_is_refused(tmp_path):
    out = run("model", "show", "-o", str(tmp_path / "missing" / "model.html"))
    assert out.returncode == 2
    assert "does not exist" in out.stderr and len(out.stderr.strip().splitlines()) == 1
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o500)
    try:
        # root ignores permissions; a directory as target still has to fail
        target = locked if os.access(locked, os.W_OK) else locked / "m.urdf"
        out = run("model", "build", "-o", str(target))
        assert out.returncode == 2 and len(out.stderr.strip().splitlines()) == 1
    finally:
        locked.chmod(0o700)


def test_overweight_override(tmp_path):
    target = tmp_path / "m.urdf"
    out = run("model", "build", "--patient-mass", "95", "--allow-overweight", "-o", str(target))
    assert out.returncode == 0 and target.exists()


def test_model_show_html_renders_the_robot(tmp_path):
    target = tmp_path / "model.html"
    out = run("model", "show", "-o", str(target))
    assert out.returncode == 0, out.stderr
    html = target.read_text()
    assert "<html" in html.lower() and len(html) > 100_000
    assert "http://" not in html.split("<script", 1)[0]  # no remote stylesheet in the head
    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    if chromium is None:
        pytest.skip("headless Chromium is not installed (apt install chromium)")
    shot = tmp_path / "shot.png"
    subprocess.run(
        [
            chromium,
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--no-first-run",
            "--disable-quic",
            f"--user-data-dir={tmp_path / 'profile'}",
            "--window-size=800,600",
            "--virtual-time-budget=8000",
            f"--screenshot={shot}",
            target.as_uri(),
        ],
        capture_output=True,
        timeout=120,
        check=False,
    )
    import matplotlib.image

    img = matplotlib.image.imread(shot)[..., :3]
    # the mannequin's skin colour (0.93, 0.76, 0.62), shaded: reddish pixels that the grey
    # background and floor never have
    skin = (img[..., 0] - img[..., 2] > 0.15) & (img[..., 0] > 0.4)
    assert skin.mean() > 0.005, f"only {skin.mean():.4f} of the picture shows the mannequin"
    _, cols = np.nonzero(skin)
    assert 0.2 * img.shape[1] < cols.mean() < 0.8 * img.shape[1]
