"""The crosscheck's Drake side, its request and its measures (the Jiminy side needs its own
environment, `make jiminy`, which the suite does not install)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from exotools.constants import GRAVITY
from exotools.crosscheck import metrics
from exotools.crosscheck.jiminy_worker import run as run_worker
from exotools.crosscheck.request import SAME_FRICTION, build_request
from exotools.crosscheck.terms import load_terms
from exotools.errors import ExotoolsError
from exotools.model.urdf import sole_contact_points
from exotools.simulation.plant_config import load_plant
from tests.conftest import run_exotools

MU = 0.7


def _slide(ratio: float) -> float:
    terms = load_terms()
    plant = load_plant("device", SAME_FRICTION)
    from exotools.crosscheck.drake_side import slide

    return metrics.slip_speed(slide(plant, terms.block, MU, ratio, GRAVITY))


def test_the_device_ground_holds_a_block_below_coulomb_and_lets_it_go_above():
    """Coulomb's law on the device's ground: pushed at 0.3 of its weight (μ = 0.7) the block
    stays put; at 0.9 it accelerates at (0.9 − μ) g, so over the last 1.5 s it moves fast."""
    assert abs(_slide(0.3)) < 1e-4
    sliding = _slide(0.9)
    # from 0.5 s to the window's middle (2.25 s) at (0.9 - 0.7) g: about 3.4 m/s
    assert sliding == pytest.approx((0.9 - MU) * GRAVITY * 1.75, rel=0.1)


def test_a_tilted_sole_lands_on_its_edge_first_and_still_takes_the_weight():
    """The robot's weight on one sole at the touchdown bound: tilted 2 degrees it touches on one
    edge, rocks flat and ends carrying its weight, like the flat landing, a little later."""
    from exotools.crosscheck.drake_side import land

    plant = load_plant("device", SAME_FRICTION)
    sole = {"half_length_m": 0.1375, "half_width_m": 0.0595, "mass_kg": 135.0, "speed_m_s": 0.15}
    weight = sole["mass_kg"] * GRAVITY
    out = {}
    for tilt in (0.0, 2.0):
        run = land(plant, sole, MU, tilt, 0.6)
        out[tilt] = metrics.landing(run, weight)
        assert run["load"][-1] == pytest.approx(weight, rel=0.01)
        roll = 2 * math.degrees(math.asin(run["base"][-1, 3]))  # the quaternion's x
        assert abs(roll) < 0.05  # flat at the end
    assert out[2.0]["settle_s"] > out[0.0]["settle_s"]
    assert 1.1 < out[0.0]["peak_over_weight"] < 5.0


def test_the_request_carries_the_device_contact_points_and_drive_losses(library):
    """Each sole's four points are its corner spheres' lowest points (the sole's bottom face);
    the ground and the drives are the device's, with one friction coefficient."""
    plant = load_plant("device", SAME_FRICTION)
    request = build_request(library, [0.15], load_terms(), plant)
    points = request["walk"]["contact_points"]
    for side in ("left", "right"):
        xyz = np.array([p["xyz"] for p in points[side]])
        assert xyz.shape == (4, 3)
        # one plane, the sole's bottom face, and the four corners of its rectangle: x and y each
        # take two values, y symmetric about the sole's centre line
        assert np.allclose(xyz[:, 2], xyz[0, 2])
        assert len(set(np.round(xyz[:, 0], 6))) == 2
        assert sorted(np.round(xyz[:, 1], 6)) == sorted(np.round(-xyz[:, 1], 6))
        width = 2 * library.contact.sole_half_width
        assert 0.8 * width < np.ptp(xyz[:, 1]) <= width  # inside the sole, inset by the spheres
    assert request["contact"]["stiffness_n_m"] == plant.contact.stiffness_n_m
    assert request["contact"]["friction"] == library.contact.friction
    assert request["walk"]["drive"]["viscous_damping"] == [5.0] * 12
    assert "<visual" not in request["walk"]["urdf"]  # Jiminy draws nothing: no meshes
    assert len(request["walk"]["gaits"][0]["domains"]) == 4


def test_a_model_without_sole_corner_spheres_is_refused():
    with pytest.raises(ExotoolsError, match="sole corner spheres"):
        sole_contact_points('<robot name="r"><link name="pelvis"/></robot>')


def test_the_worker_refuses_a_request_of_another_version(tmp_path):
    path = tmp_path / "request.json"
    path.write_text(json.dumps({"format": "exotools.crosscheck.request", "version": 99}))
    with pytest.raises(ValueError, match="not a version-2"):
        run_worker(str(path), str(tmp_path / "out"))


def test_the_walk_measures_on_a_log_of_known_motion():
    """A synthetic log: the pelvis at 0.1 m/s, each sole loaded in turn, the left one sliding
    2 cm over each of its stances; the double supports hand the weight over linearly."""
    weight = 1000.0
    durations = [1.0, 0.5, 1.0, 0.5]
    period = sum(durations)
    t = np.arange(0.0, 4 * period + 5e-4, 1e-3)
    phase = np.mod(t, period)
    base = np.zeros((len(t), 7))
    base[:, 0] = 0.1 * t
    base[:, 2] = 0.9
    base[:, 6] = 1.0
    left = np.where(phase < 1.0, 1.0, 0.0)
    left = np.where((phase >= 1.0) & (phase < 1.5), 1.0 - (phase - 1.0) / 0.5, left)
    left = np.where(phase >= 2.5, (phase - 2.5) / 0.5, left)
    load = np.column_stack([left, 1.0 - left]) * weight
    position = np.zeros((len(t), 2, 3))
    velocity = np.zeros((len(t), 2, 3))
    stance = left > metrics.LOADED_SHARE
    # the left sole slides at 0.02 m per its loaded stretch (1.8 s of the 3 s cycle)
    velocity[stance, 0, 0] = 0.02 / 1.8
    position[:, 0, 0] = np.cumsum(velocity[:, 0, 0]) * 1e-3
    run = {"t": t, "base": base, "load": load, "sole_position": position, "sole_velocity": velocity}
    m = metrics.walk(run, durations, weight)
    assert m["fell_at_s"] is None
    assert m["cycles"] == 4  # complete: the log ends at the fourth cycle's end
    assert m["speed_m_s"] == pytest.approx(0.1, abs=1e-3)
    # the median over both soles' stances: the left slides 20 mm, the right not at all
    assert 0.0 <= m["slip_per_stance_mm"] <= 20.5
    assert m["leading_share_at_double_support_end"] == pytest.approx(1.0, abs=0.01)
    assert m["half_weight_s"] == pytest.approx(0.25, abs=2e-3)
    fallen = dict(run, base=base.copy())
    fallen["base"][t > 5.0, 2] = 0.3
    assert metrics.fell_at(fallen) == pytest.approx(5.001, abs=2e-3)


def test_crosscheck_command_refuses_bad_input_in_one_line(tmp_path, library_file):
    out = tmp_path / "cc"
    for flags, says in (
        (["--jiminy-python", str(tmp_path / "none")], "make jiminy"),
        (["--velocities", "0.3", "--jiminy-python", "/bin/sh"], "0.3"),
        (["--velocities", "nan", "--jiminy-python", "/bin/sh"], "finite"),
    ):
        bad = run_exotools("crosscheck", str(library_file), *flags, "--out", str(out))
        assert bad.returncode == 2 and says in bad.stderr, bad.stderr
        assert bad.stderr.count("\n") == 1
        assert not out.exists()


JIMINY_PYTHON = Path(__file__).resolve().parents[1] / ".venv-jiminy" / "bin" / "python"


@pytest.mark.skipif(not JIMINY_PYTHON.is_file(), reason="no Jiminy environment (make jiminy)")
def test_jiminy_spring_damper_lets_a_block_skate_where_its_constraint_model_holds(tmp_path):
    """Jiminy's spring_damper friction is μ F_n v_t (v_t unnormalized, m/s): a block pushed at
    a share r of its weight slides steadily at r / μ m/s; its constraint model holds it."""
    from exotools.crosscheck.study import _load_npz, run_jiminy

    request = {
        "format": "exotools.crosscheck.request",
        "version": 2,
        "gravity": GRAVITY,
        "contact": {
            "models": ["spring_damper", "constraint"],
            "stiffness_n_m": 1e6,
            "damping_n_s_m": 2e3,
            "friction": MU,
            "transition_velocity_m_s": 1e-2,
            "transition_eps_m": 1e-3,
        },
        "control_period_s": 1e-3,
        "log_period_s": 1e-3,
        "max_step_s": 1e-3,
        "block": {
            "mass_kg": 10.0,
            "size_m": [0.2, 0.1, 0.05],
            "push_ratios": [0.1],
            "duration_s": 3.0,
        },
        "landing": {
            "mass_kg": 135.0,
            "half_length_m": 0.1375,
            "half_width_m": 0.0595,
            "speed_m_s": 0.15,
            "tilts_deg": [],
            "duration_s": 0.6,
        },
        "walk": {"gaits": []},
    }
    path = tmp_path / "request.json"
    path.write_text(json.dumps(request))
    index = run_jiminy(str(JIMINY_PYTHON), path, tmp_path)
    slips = {r["model"]: metrics.slip_speed(_load_npz(tmp_path / r["file"])) for r in index["runs"]}
    assert slips["spring_damper"] == pytest.approx(0.1 / MU, rel=0.01)
    assert abs(slips["constraint"]) < 1e-4
    # Drake on the paper's ground, on the same terms, within 1 % of Jiminy's law
    paper = load_plant("paper-ground", {"contact": {"jiminy": {"friction": MU}}})
    from exotools.crosscheck.drake_side import slide

    drake = metrics.slip_speed(slide(paper, load_terms().block, MU, 0.1, GRAVITY))
    assert drake == pytest.approx(slips["spring_damper"], rel=0.01)
