"""Shared fixtures: the nominal model, built once per test session."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from exotools.gait.library import GaitLibrary
from exotools.model.loaders import load_pinocchio, make_plant
from exotools.model.params import nominal_spec
from exotools.model.selection import exoskeleton
from exotools.model.urdf import build_urdf
from gait_opt.library_build import build_library, new_library
from gait_opt.options import load_options


@pytest.fixture(scope="session")
def spec():
    """The paper's nominal model parameters (60 kg, 1.75 m patient)."""
    return nominal_spec()


@pytest.fixture(scope="session")
def urdf(spec):
    """URDF text of the nominal model."""
    return build_urdf(spec)


TALOS_FILE = Path(__file__).resolve().parents[1] / "models" / "talos.toml"


@pytest.fixture(scope="session")
def talos():
    """The shipped Talos robot description as a ModelSelection (canonical URDF and all)."""
    from exotools.model.selection import robot

    return robot(TALOS_FILE)


@pytest.fixture(scope="session")
def pin_model(urdf):
    """Pinocchio model of the nominal URDF."""
    return load_pinocchio(urdf)


@pytest.fixture(scope="session")
def drake_plant(urdf):
    """Finalized continuous Drake plant of the nominal URDF."""
    return make_plant(urdf)


def random_configuration(model: pin.Model, rng: np.random.Generator) -> np.ndarray:
    """A configuration with a random base pose and joints drawn within their limits."""
    q = np.empty(model.nq)
    q[:3] = rng.uniform(-1.0, 1.0, 3)
    quat = rng.normal(size=4)
    q[3:7] = quat / np.linalg.norm(quat)
    q[7:] = rng.uniform(model.lowerPositionLimit[7:], model.upperPositionLimit[7:])
    return q


@pytest.fixture(scope="session")
def library_file(tmp_path_factory, spec) -> Path:
    """A one-gait library at 0.15 m/s, built with the default options (~20 s)."""
    path = tmp_path_factory.mktemp("library") / "library.json"
    results = build_library(new_library(exoskeleton(spec), load_options()), [0.15], path)
    assert results[0]["status"] == "solved", results[0]["line"]
    return path


@pytest.fixture(scope="session")
def library(library_file) -> GaitLibrary:
    """The loaded one-gait library."""
    return GaitLibrary.load(library_file)


def user_run(library_file: Path, **keys):
    """A run as a user describes it: the Scenario's defaults (the device, the `paper` profile,
    the InEKF, the foot-placement regulator), with `keys` laid over them, checked and resolved
    like a scenario file."""
    from exotools.simulation.scenario import resolve, scenario_from_table

    return resolve(scenario_from_table({"library": str(library_file), **keys}, "test"))


def run_exotools(*args: str, cwd=None, timeout: float = 900) -> subprocess.CompletedProcess:
    """Run the `exotools` command line in a subprocess, capturing its output."""
    return subprocess.run(
        [sys.executable, "-m", "exotools.cli.main", *args],
        capture_output=True,
        text=True,
        timeout=timeout,
        cwd=cwd,
    )


def skin_fraction_in_screenshot(html: Path, workdir: Path, budget_ms: int = 3000) -> float:
    """Render an HTML file in headless Chromium and return the share of mannequin-coloured
    pixels. Without Chromium the test is skipped, except under CI (CI=true), where it fails:
    CI installs it (`make test`) so that every HTML export is opened in a real browser."""
    import os

    import matplotlib.image

    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    if chromium is None:
        message = "headless Chromium is not installed (apt install chromium)"
        if os.environ.get("CI", "").lower() == "true":
            pytest.fail(message + "; CI=true requires it")
        pytest.skip(message)
    shot = workdir / "shot.png"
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
            f"--user-data-dir={workdir / 'profile'}",
            "--window-size=800,600",
            f"--virtual-time-budget={budget_ms}",
            f"--screenshot={shot}",
            html.as_uri(),
        ],
        capture_output=True,
        timeout=300,
        check=False,
    )
    img = matplotlib.image.imread(shot)[..., :3]
    # the mannequin's skin colour (0.93, 0.76, 0.62), shaded: reddish pixels that the grey
    # background and floor never have
    skin = (img[..., 0] - img[..., 2] > 0.15) & (img[..., 0] > 0.4)
    return float(skin.mean())
