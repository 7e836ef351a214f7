"""The robust library's ensemble (gait_opt/ensemble.py): one coarse gait solved for the nominal
model and the paper's variants at once is, at every single-support knot, within each
variant's drive limits and wrench cone by that variant's own inverse dynamics (a unique
solution there), as the library checker computes it apart from the optimizer."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from exotools.gait.check import LibraryChecker
from exotools.gait.library_model import library_model
from exotools.model.params import nominal_spec
from exotools.model.selection import exoskeleton
from exotools.model.variants import single_support_forces, variant_model, variant_specs
from gait_opt.ensemble import ROBUST_FILE, load_robust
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


def test_every_variant_can_walk_the_shared_single_supports(robust_outcome):
    """The checker (`gait check`) rebuilds each variant and solves its unique single-support
    torques and wrench at every knot: all within its limits and its cone."""
    library, outcome = robust_outcome
    check = LibraryChecker(library).check(outcome.gait)
    assert check.ok, check.line()
    assert {"variant_cone", "variant_torque_limits"} <= set(check.worst)
    report = outcome.gait.solver["robust"]
    assert set(report) == {s.name for s in variant_specs(library.options["robust"])}
    # within its drives' limits, to the solver's constraint tolerance (1e-8 of a scaled row):
    # on today's margins some variant needs a whole drive
    assert max(r["peak_effort_share"] for r in report.values()) <= 1.0 + 1e-6
    # the ensemble binds: some variant's centre of pressure sits on its margin
    margin = library.options["contact"]["zmp_margin_m"]
    assert min(r["cop_to_edge_m"] for r in report.values()) == pytest.approx(margin, abs=1e-4)


def test_the_plain_gait_does_not_carry_every_variant(robust_outcome):
    """The check can fail: the plain build's gait, read as a robust library's, leaves some
    variant's cone at a single-support knot."""
    robust_library, _ = robust_outcome
    options = load_options(overrides=COARSE)
    library = new_library(exoskeleton(nominal_spec()), options)
    outcome = solve_gait(library, library_model(library).model, library.options, 0.15)
    assert outcome.gait is not None, outcome.line()
    library.options["robust"] = robust_library.options["robust"]
    check = LibraryChecker(library).check(outcome.gait)
    assert not check.ok and set(check.failures) <= {"variant_cone", "variant_torque_limits"}


def test_single_support_forces_solve_the_variants_dynamics():
    rng = np.random.default_rng(0)
    for spec in variant_specs(load_robust(ROBUST_FILE)):
        model = variant_model(spec)
        data = model.createData()
        q = pin.randomConfiguration(model, -np.ones(model.nq), np.ones(model.nq))
        v, a = rng.normal(size=model.nv), rng.normal(size=model.nv)
        frame = model.getFrameId("left_sole")
        u, w = single_support_forces(model, data, frame, q, v, a)
        J = pin.getFrameJacobian(model, data, frame, pin.LOCAL)
        tau = pin.rnea(model, model.createData(), q, v, a)
        assert np.allclose(np.concatenate([np.zeros(6), u]) + J.T @ w, tau, atol=1e-8)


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


def test_gait_check_prints_each_variant(robust_outcome, tmp_path):
    """`gait check` of a robust library: the checker's figures, then the plan's per variant;
    a solver record's odd `robust` entry prints as unknown, not as a traceback."""
    import copy

    library, outcome = copy.deepcopy(robust_outcome)
    library.add(outcome.gait)
    path = library.save(tmp_path / "robust.json")
    out = run_exotools("gait", "check", str(path))
    assert out.returncode == 0, out.stderr
    assert "variants: checked: peak torque" in out.stdout and "pelvis +30 kg:" in out.stdout
    library.gaits[0].solver["robust"] = {"pelvis +30 kg": {"peak_effort_share": "high"}}
    library.save(path)
    out = run_exotools("gait", "check", str(path))
    assert out.returncode == 0 and "pelvis +30 kg: ? of a limit" in out.stdout, out.stderr


def test_variant_loads_agree_with_the_plan_and_the_stored_wrenches(robust_outcome):
    """`gait variants`' numbers, from each model's own inverse dynamics, are the optimizer's:
    per variant its least CoP distance to the edge and peak drive share match the solver's
    record, and the nominal model's CoP is the stored wrenches' CoP."""
    from exotools.gait.variant_loads import NOMINAL, single_support_loads

    library, outcome = robust_outcome
    specs = variant_specs(library.options["robust"])
    loads = {load.name: load for load in single_support_loads(library, outcome.gait, specs)}
    X, Y = library.contact.sole_half_length, library.contact.sole_half_width
    report = outcome.gait.solver["robust"]
    for name, planned in report.items():
        # the plan's figures span double supports too: single support is at most as tight
        assert np.min(loads[name].cop_to_edge(X, Y)) >= planned["cop_to_edge_m"] - 1e-5
        assert np.max(loads[name].effort_share) <= planned["peak_effort_share"] + 1e-5
    bound = min(np.min(loads[n].cop_to_edge(X, Y)) for n in report)
    assert bound == pytest.approx(min(r["cop_to_edge_m"] for r in report.values()), abs=1e-4)
    stored = []
    for dom in outcome.gait.domains:
        if len(dom.stance) == 1:
            w = np.asarray(dom.knots["wrench"][dom.stance[0]])
            stored += list(-w[:, 4] / w[:, 2])
    assert np.allclose(loads[NOMINAL].cop_forward, stored, atol=1e-6)


def test_gait_variants_compares_two_libraries(robust_outcome, tmp_path):
    """The command prints every model of each library and draws them; an absent speed is one
    error naming the stored ones, with no figure written."""
    import copy

    library, outcome = copy.deepcopy(robust_outcome)
    library.add(outcome.gait)
    path = library.save(tmp_path / "robust.json")
    figure = tmp_path / "variants.png"
    out = run_exotools("gait", "variants", "results/library.json", str(path),
                       "--velocity", "0.15", "-o", str(figure))  # fmt: skip
    assert out.returncode == 0, out.stderr
    assert out.stdout.count("pelvis COM +0.10 m") == 2 and figure.stat().st_size > 10_000
    missing = tmp_path / "none.png"
    out = run_exotools("gait", "variants", str(path), "--velocity", "0.3", "-o", str(missing))
    assert out.returncode != 0 and "no gait at 0.3 m/s" in out.stderr and not missing.exists()
