"""Shared fixtures: the nominal model, built once per test session."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from exotools.gait_library import GaitLibrary
from exotools.model.loaders import load_pinocchio, make_plant
from exotools.model.params import nominal_spec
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
    results = build_library(new_library(spec, load_options()), [0.15], path)
    assert results[0]["status"] == "solved", results[0]["line"]
    return path


@pytest.fixture(scope="session")
def library(library_file) -> GaitLibrary:
    """The loaded one-gait library."""
    return GaitLibrary.load(library_file)
