"""The paper's ground: Jiminy's spring_damper law, pure and as a Drake system under a block,
a landing sole and a walk, against the figures Jiminy gives on the same terms."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from exotools.constants import GRAVITY
from exotools.crosscheck import metrics
from exotools.crosscheck.drake_side import land, slide
from exotools.crosscheck.terms import load_terms
from exotools.errors import ExotoolsError
from exotools.model.loaders import load_pinocchio
from exotools.simulation.closed_loop import SimulationDivergedError, run_simulation
from exotools.simulation.paper_ground_law import SpringDamperLaw, point_forces
from exotools.simulation.plant_config import load_plant
from tests.conftest import user_run

MU = 0.7
LAW = SpringDamperLaw(1e6, 2e3, MU, 1e-2, 1e-3)
#: Jiminy 1.8.13's spring_damper on the crosscheck's terms (results/crosscheck/library,
#: results.json: the flat landing of the robot's mass at 0.15 m/s on the sole's four points)
JIMINY_FLAT_LANDING = {"peak_over_weight": 3.523, "rebounds": 1, "settle_s": 0.191}


def _paper(mu: float = MU):
    return load_plant("paper-ground", {"contact": {"jiminy": {"friction": mu}}})


def test_the_law_pushes_only_in_contact_and_only_outward():
    """Above the ground no force; below it the spring and damper push, and a point leaving fast
    enough to pull is not pulled back (the min(·, 0) of Jiminy's normal force)."""
    positions = np.array([[0, 0, 0.001], [0, 0, -0.002], [0, 0, -0.002]])
    velocities = np.array([[0, 0, 0.0], [0, 0, -0.1], [0, 0, 2.0]])
    f = point_forces(LAW, positions, velocities)
    assert np.all(f[0] == 0.0)
    blend = np.tanh(2 * 0.002 / 1e-3)
    assert f[1, 2] == pytest.approx((1e6 * 0.002 + 2e3 * 0.1) * blend)
    assert np.all(f[2] == 0.0)  # k d + c v = -2000 + 4000 > 0: no pull


def test_the_friction_is_viscous_above_its_ramp_and_quadratic_below():
    """−μ min(|v_t| / v_ε, 1) F_n v_t: a slope μ F_n above v_ε, μ F_n |v|² / v_ε below; against
    the slip, in its direction, whatever the vertical speed."""
    depth = 0.01  # deep: the blending is 1 to 1e-15
    normal = 1e6 * depth
    for slip in ([0.3, -0.4, 0.0], [0.003, 0.004, 0.0]):
        v = np.array([slip])
        f = point_forces(LAW, np.array([[0.0, 0.0, -depth]]), v)[0]
        speed = np.linalg.norm(slip)
        expected = -MU * min(speed / 1e-2, 1.0) * normal * np.array(slip)
        np.testing.assert_allclose(f[:2], expected[:2], rtol=1e-12)
        assert f[2] == pytest.approx(normal)


def test_on_the_paper_ground_a_pushed_block_slides_at_push_over_weight_over_mu():
    """Jiminy's law never sticks: pushed at F, the block slides at (F / W) / μ m/s (its slip
    speed over the last 1.5 s) above v_ε, and at √((F / W) v_ε / μ) below it, while the
    device's Coulomb ground holds it."""
    terms = load_terms()
    for mu in (MU, 5.0):
        for ratio in (0.02, 0.3):
            run = slide(_paper(mu), terms.block, mu, ratio, GRAVITY)
            viscous = ratio / mu
            expected = viscous if viscous >= 1e-2 else np.sqrt(ratio * 1e-2 / mu)
            assert metrics.slip_speed(run) == pytest.approx(expected, rel=1e-3)
    held = slide(
        load_plant("device", {"contact": {"friction_spread": 0.0}}), terms.block, MU, 0.3, 9.81
    )
    assert abs(metrics.slip_speed(held)) < 1e-4


def test_a_sole_dropped_on_the_paper_ground_settles_as_in_jiminy():
    """The robot's mass on one sole's four points at the touchdown bound: the peak, the rebound
    and the settling time within 10 % of Jiminy's on the same terms."""
    sole = {"half_length_m": 0.1375, "half_width_m": 0.0595, "mass_kg": 135.0, "speed_m_s": 0.15}
    weight = sole["mass_kg"] * GRAVITY
    run = land(_paper(), sole, MU, 0.0, 0.6)
    measured = metrics.landing(run, weight)
    assert measured["rebounds"] == JIMINY_FLAT_LANDING["rebounds"]
    for key in ("peak_over_weight", "settle_s"):
        assert measured[key] == pytest.approx(JIMINY_FLAT_LANDING[key], rel=0.1)
    assert run["load"][-1] == pytest.approx(weight, rel=0.01)


def _walk(library_file, time_step_s: float, duration_s: float = 0.5):
    """From the orbit at 0.15 m/s on the paper's ground, lateral regulator, ground truth."""
    return user_run(
        library_file,
        velocity=0.15,
        plant="paper-ground",
        start="orbit",
        regulator="lateral",
        estimator="ground-truth",
        duration_s=duration_s,
        time_step_s=time_step_s,
    )


def test_the_closed_loop_walks_on_the_paper_ground(library, library_file):
    """2 s from the orbit with the lateral regulator on the ground truth: no fall, and the sole
    sensors read the ground's own normal forces (the weight, in sum, through the stride)."""
    result = run_simulation(_walk(library_file, 1e-3, duration_s=2.0))
    assert result.summary["fell_at_s"] is None
    times, force = result.logs["normal_force"]
    weight = pin.computeTotalMass(load_pinocchio(library.model["urdf"])) * GRAVITY
    total = force.sum(axis=1)[times > 0.5]
    assert np.median(total) == pytest.approx(weight, rel=0.15)
    _, x = result.logs["plant_state"]
    assert np.all(np.isfinite(x))


def test_a_diverging_explicit_ground_runs_again_at_a_finer_plant_step(library_file):
    """At a 4 ms control period the explicit law diverges within 0.1 s (its friction slope
    mu F_n dt beyond the foot's mass): the run restarts at 2 ms, diverges again, and walks at
    1 ms; the summary says which steps diverged, and when."""
    result = run_simulation(_walk(library_file, 4e-3))
    s = result.summary
    assert s["fell_at_s"] is None
    assert s["plant_time_step_s"] == pytest.approx(1e-3)
    steps = [r["plant_time_step_s"] for r in s["diverged_plant_steps"]]
    assert steps == pytest.approx([4e-3, 2e-3])
    assert all(0.0 < r["diverged_at_s"] < 0.5 for r in s["diverged_plant_steps"])
    assert np.all(np.isfinite(result.logs["plant_state"][1]))


def test_a_divergence_at_the_finest_step_is_an_error_not_a_fall(library_file):
    """At a 10 ms control period even the finest plant step (2.5 ms) diverges: the run raises
    SimulationDivergedError, dated, instead of reporting a fall of a state gone to infinity."""
    with pytest.raises(SimulationDivergedError, match=r"diverged at .* plant step of 2\.5 ms"):
        run_simulation(_walk(library_file, 1e-2))


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        ({"contact": {"jiminy": {"friction": float("nan")}}}, "friction"),
        ({"contact": {"jiminy": {"transition_velocity_m_s": 0.0}}}, "transition_velocity"),
        ({"contact": {"friction_spread": 0.1}}, "friction_spread must be 0"),
        ({"contact": {"model": "spring_damper"}}, "jiminy"),
    ],
)
def test_a_bad_paper_ground_value_is_one_error_naming_the_key(overrides, message):
    with pytest.raises(ExotoolsError, match=message):
        load_plant("paper-ground", overrides)


def test_the_device_has_no_jiminy_terms_to_override():
    with pytest.raises(ExotoolsError, match=r"unknown key 'contact\.jiminy'"):
        load_plant("device", {"contact": {"jiminy": {"friction": 1.0}}})


def test_a_foot_light_body_rests_on_the_paper_ground_at_the_default_step():
    """The law acts explicitly over a plant step: a 3 kg block on four points (a foot) dropped
    from 1 mm settles on its weight at 1 ms (benchmarks/paper_ground.py measures the steps it
    holds: up to 2 ms)."""
    from exotools.landing.contact_block import block_run

    corners = [(sx * 0.1375, sy * 0.0595, 0.0) for sx in (1, -1) for sy in (1, -1)]
    run = block_run(
        _paper(),
        mass=3.0,
        size=(0.275, 0.119, 0.05),
        corners=corners,
        friction=MU,
        duration=1.0,
        time_step=1e-3,
        clearance=1e-3,
    )
    late = run["t"] > 0.8
    np.testing.assert_allclose(run["load"][late], 3.0 * GRAVITY, rtol=0.02)


def test_the_plant_can_step_finer_than_the_control_and_a_bad_count_is_refused(library_file):
    """Four plant steps per 1 ms control period on the paper's ground: the summary gives the
    plant's 0.25 ms; a count that is not a positive integer is one error, before any run."""
    run = _walk(library_file, 1e-3, duration_s=0.2)
    result = run_simulation(run, plant_steps_per_control=4)
    assert result.summary["plant_time_step_s"] == pytest.approx(2.5e-4)
    assert result.summary["diverged_plant_steps"] == []
    for bad in (0, 2.5, "4"):
        with pytest.raises(ExotoolsError, match="plant_steps_per_control"):
            run_simulation(run, plant_steps_per_control=bad)
