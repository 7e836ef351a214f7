"""The `paper` profile is the paper's controller and nothing else; the regulators measure the
pelvis velocity in its heading frame, which the IMU-based estimator can observe."""

from __future__ import annotations

import numpy as np
import pytest

from controllers.config import ADDITIONS, load_gains, with_profile
from exotools.errors import ExotoolsError
from exotools.simulation.scenario import Scenario, ran_with, resolve


def test_the_paper_profile_has_every_addition_off(library_file):
    extended = load_gains()
    assert any(
        getattr(getattr(extended, s), k) != off for s, k, off in ADDITIONS.values()
    )  # the shipped file has additions on: the profile, not the file, turns them off
    resolved = resolve(Scenario(library=str(library_file), velocity=0.15))
    assert resolved.scenario.profile == "paper"
    for section, key, off in ADDITIONS.values():
        assert getattr(getattr(resolved.gains, section), key) == off, (section, key)
    recorded = ran_with(resolved)
    assert recorded["scenario"]["profile"] == "paper"
    assert recorded["gains"]["foot_placement"]["heading_gain"] == 0.0
    kept = resolve(Scenario(library=str(library_file), velocity=0.15, profile="extended")).gains
    assert kept == extended


@pytest.mark.parametrize("section, key, off", list(ADDITIONS.values()))
def test_an_addition_switched_on_under_the_paper_profile_is_refused(section, key, off):
    on = {bool: True, str: "knots"}.get(type(off), 0.5)
    with pytest.raises(ExotoolsError, match=f"{section}.{key}.*profile 'extended'"):
        with_profile(load_gains(), "paper", {section: {key: on}})
    with pytest.raises(ExotoolsError, match="profile 'extended'"):
        Scenario(library="x.json", velocity=0.15, gains={section: {key: on}}).check("")
    switched = with_profile(load_gains(overrides={section: {key: on}}), "extended")
    assert getattr(getattr(switched, section), key) == on


def test_a_named_addition_is_the_only_one_switched_on_beside_the_paper_profile():
    """`additions` switches on the named ones at the gains' values and no other; an unknown
    name, or additions beside the extended profile (which has them all), is one clear error."""
    table = {"scheduling": {"carry_over_tau": 0.6}, "balance": {"torso_gain": 1.5}}
    with pytest.raises(ExotoolsError, match="torso_gain"):  # not named: refused
        with_profile(
            load_gains(overrides=table), "paper", table, additions=("reference carry-over",)
        )
    del table["balance"]
    gains = with_profile(
        load_gains(overrides=table), "paper", table, additions=("reference carry-over",)
    )
    assert gains.scheduling.carry_over_tau == 0.6
    assert gains.pd.rates == "curve" and gains.foot_placement.heading_gain == 0.0
    with pytest.raises(ExotoolsError, match="unknown addition 'nope'"):
        Scenario(library="x.json", velocity=0.15, additions=("nope",)).check("")
    with pytest.raises(ExotoolsError, match="extended profile has every one"):
        Scenario(library="x.json", velocity=0.15, profile="extended", additions=("leakage",)).check(
            ""
        )


@pytest.mark.parametrize("kind", ["heuristic", "adaptive"])
def test_the_regulators_velocity_does_not_change_when_the_robot_is_turned(library, kind):
    """The whole robot yawed by ψ (its world velocity rotated with it, as an estimator's
    drifting yaw rotates its velocity estimate): the same v[k], Ψ and offsets."""
    from controllers.adaptive import AdaptiveRegulator
    from controllers.foot_placement import FootPlacementRegulator, RegulatorInfo
    from tests.test_controller import make_regulator, walk_steps

    cls = AdaptiveRegulator if kind == "adaptive" else FootPlacementRegulator

    def run(yaw: float):
        regulator, _ = make_regulator(library, cls)
        _, context = walk_steps(
            regulator, 4, lambda tau, swing: 0.12 + 0.01 * swing, lateral=-0.02, yaw=yaw
        )
        return (
            np.asarray(regulator.regulator_port.Eval(context)),
            np.asarray(regulator.offsets_port.Eval(context)),
        )

    info, offsets = run(0.0)
    # a step's mid-step forward speed, 0.12 ± 0.01 by its swing side
    assert min(abs(RegulatorInfo(info).v_x - v) for v in (0.11, 0.13)) < 1e-12
    assert RegulatorInfo(info).v_y == pytest.approx(-0.02)
    assert np.any(offsets != 0.0)
    for yaw in (0.7, -2.0, 3.0):
        turned_info, turned_offsets = run(yaw)
        np.testing.assert_allclose(turned_info, info, atol=1e-12)
        np.testing.assert_allclose(turned_offsets, offsets, atol=1e-12)
