"""The robust library's ensemble (gait_opt/ensemble.py): one coarse gait solved for the nominal
model and the paper's variants at once is, at every single-support knot, within each
variant's drive limits and wrench cone by that variant's own inverse dynamics (a unique
solution there), computed here independently of the optimizer."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from exotools.gait.cone import cone_violation
from exotools.gait.library_model import library_model
from exotools.model.params import nominal_spec
from exotools.model.selection import exoskeleton
from gait_opt.ensemble import ROBUST_FILE, load_robust, variant_model, variant_specs
from gait_opt.gait_solve import solve_gait
from gait_opt.library_build import new_library
from gait_opt.options import load_options
from tests.conftest import TALOS_FILE, run_exotools

#: the coarsest grid on which the robust gait converges (4 and 3 knots reach 1000 iterations)
COARSE = {"transcription.knots_single_support": 6, "transcription.knots_double_support": 4}


@pytest.fixture(scope="module")
def robust_outcome():
    """One coarse robust gait at 0.15 m/s, with its library."""
    options = load_options(overrides=COARSE)
    options["robust"] = load_robust(ROBUST_FILE)
    library = new_library(exoskeleton(nominal_spec()), options)
    outcome = solve_gait(library, library_model(library).model, library.options, 0.15)
    assert outcome.gait is not None, outcome.line()
    return library, outcome


def _single_support_forces(model: pin.Model, frame: str, q, v, a):
    """The unique joint torques and stance wrench (sole frame) that give `model` the
    acceleration `a` at (q, v) in single support on `frame`."""
    data = model.createData()
    tau = pin.rnea(model, data, q, v, a)
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    J = pin.getFrameJacobian(model, data, model.getFrameId(frame), pin.LOCAL)
    S = np.vstack([np.zeros((6, model.nv - 6)), np.eye(model.nv - 6)])
    x = np.linalg.solve(np.hstack([S, J.T]), tau)
    return x[: model.nv - 6], x[model.nv - 6 :]


def test_every_variant_can_walk_the_shared_single_supports(robust_outcome):
    library, outcome = robust_outcome
    specs = variant_specs(library.options["robust"])
    margin = library.options["contact"]["zmp_margin_m"]
    X, Y, mu = (
        library.contact.sole_half_length - margin,
        library.contact.sole_half_width - margin,
        library.contact.friction / np.sqrt(2.0),
    )
    worst = {}
    for spec in specs:
        model = variant_model(spec)
        weight = sum(i.mass for i in model.inertias) * 9.81
        effort = model.effortLimit[6:]
        shares, cone = [], []
        for domain in outcome.gait.domains:
            if len(domain.stance) != 1:
                continue
            frame = library.contact.frames[domain.stance[0]]
            k = domain.knots
            for q, v, a in zip(k["q"], k["v"], k["a"], strict=True):
                u, w = _single_support_forces(model, frame, q, v, a)
                shares.append(np.max(np.abs(u) / effort))
                cone.append(cone_violation(w / weight, mu, X, Y))
        worst[spec.name] = (max(shares), max(cone))
    assert len(worst) == 5
    for name, (share, violation) in worst.items():
        assert share <= 1.0 + 1e-6, (name, share)
        assert violation <= 1e-6, (name, violation)
    # and the ensemble binds: some variant's centre of pressure sits on its margin
    report = outcome.gait.solver["robust"]
    assert set(report) == set(worst)
    assert min(r["cop_to_edge_m"] for r in report.values()) == pytest.approx(margin, abs=1e-4)


def test_the_nominal_single_supports_alone_do_not_carry_every_variant():
    """The test above can fail: on the nominal build's own gait some variant leaves its cone
    or its limits at a single-support knot (the constraint is not slack by construction)."""
    options = load_options(overrides=COARSE)
    library = new_library(exoskeleton(nominal_spec()), options)
    outcome = solve_gait(library, library_model(library).model, library.options, 0.15)
    assert outcome.gait is not None, outcome.line()
    margin = options["contact"]["zmp_margin_m"]
    X, Y = (library.contact.sole_half_length - margin, library.contact.sole_half_width - margin)
    mu = library.contact.friction / np.sqrt(2.0)
    violations = []
    for spec in variant_specs(load_robust(ROBUST_FILE)):
        model = variant_model(spec)
        weight = sum(i.mass for i in model.inertias) * 9.81
        for domain in outcome.gait.domains:
            if len(domain.stance) != 1:
                continue
            frame = library.contact.frames[domain.stance[0]]
            k = domain.knots
            for q, v, a in zip(k["q"], k["v"], k["a"], strict=True):
                _, w = _single_support_forces(model, frame, q, v, a)
                violations.append(cone_violation(w / weight, mu, X, Y))
    assert max(violations) > 1e-4


@pytest.mark.parametrize(
    "text, message",
    [
        ("[robust]\nvariants = []\n", "non-empty list"),
        ('[robust]\nvariants = [{ name = "x" }]\n', "sets none of"),
        ('[robust]\nvariants = [{ name = "x", pelvis_mass_delta_kg = nan }]\n', "finite"),
        ('[robust]\nvariants = [{ name = "x", patient_height_m = 1.8 }]\n', "unknown key"),
        (
            '[robust]\nvariants = [{ name = "x", pelvis_mass_delta_kg = 1.0 },'
            ' { name = "x", pelvis_mass_delta_kg = 2.0 }]\n',
            "each name once",
        ),
        ('[robust]\nvariants = [{ name = "x", pelvis_mass_delta_kg = -500.0 }]\n', "pelvis"),
        ("[other]\n", "one table, [robust]"),
    ],
)
def test_a_bad_robust_file_is_one_error_before_any_solve(tmp_path, text, message):
    path = tmp_path / "robust.toml"
    path.write_text(text)
    out = run_exotools(
        "gait", "build", "--velocities", "0.15", "--robust", str(path), "-o",
        str(tmp_path / "lib.json"),
    )  # fmt: skip
    assert out.returncode == 2, out.stderr
    assert message in out.stderr and "Traceback" not in out.stderr
    assert not (tmp_path / "lib.json").exists()


def test_a_robust_build_of_another_model_is_refused(tmp_path):
    for extra in (["--robot", str(TALOS_FILE)], ["--patient-mass", "70"]):
        out = run_exotools(
            "gait", "build", "--velocities", "0.15", "--robust", *extra, "-o",
            str(tmp_path / "lib.json"),
        )  # fmt: skip
        assert out.returncode == 2 and "default patient" in out.stderr, out.stderr


def test_the_variants_are_the_simulations_models():
    """Each variant is the model `exotools simulate` builds for the same keys."""
    from exotools.model.urdf import build_urdf
    from exotools.simulation.scenario import Scenario, resolve

    for spec in variant_specs(load_robust(ROBUST_FILE)):
        resolved = resolve(Scenario(library="results/library.json", velocity=0.15, **spec.keys))
        assert resolved.urdf == build_urdf(nominal_spec().with_options(**spec.keys))
