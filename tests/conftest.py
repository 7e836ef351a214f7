"""Shared fixtures: the nominal model, built once per test session."""

from __future__ import annotations

import dataclasses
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
from exotools.model.urdf import build_urdf

#: the files whose tests take longest (pytest --durations, 2-core machine), in that order.
#: `make test` hands each worker whole files (pytest-xdist, --dist loadfile), in collection
#: order; a long file handed out last leaves the other core idle while it runs, so these go
#: first. A wrong or stale list costs only time.
LONGEST_FILES = (
    "test_readme_tour.py",
    "test_simulation.py",
    "test_build_sources.py",
    "test_gait_library.py",
    "test_stability.py",
    "test_studies.py",
    "test_robot_description.py",
    "test_front_door.py",
)


def pytest_collection_modifyitems(config, items) -> None:
    """The longest files first (LONGEST_FILES), every other file after them in its usual
    order; the tests inside a file keep theirs."""
    rank = {name: i for i, name in enumerate(LONGEST_FILES)}
    items.sort(key=lambda item: rank.get(item.path.name, len(rank)))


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


#: the committed nominal library: what the studies, the benchmarks and the README walk
COMMITTED_LIBRARY = Path(__file__).resolve().parents[1] / "results" / "library.json"


@pytest.fixture(scope="session")
def library_file(tmp_path_factory) -> Path:
    """The committed library's 0.15 m/s gait alone in a library file: the tests walk the gait
    users walk, and the suite does not solve it again (the builds themselves are tested in
    tests/test_build_sources.py, tests/test_gait_library.py and the README tour)."""
    committed = GaitLibrary.load(COMMITTED_LIBRARY)
    one = dataclasses.replace(committed, gaits=[committed.gait(0.15)])
    return one.save(tmp_path_factory.mktemp("library") / "library.json")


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
