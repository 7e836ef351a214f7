"""The bare controller and regulators in a Simulator, with fixed inputs; their typed gains."""

from __future__ import annotations

import copy
import dataclasses

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from controllers.adaptive import AdaptiveRegulator
from controllers.config import load_gains
from controllers.foot_placement import FootPlacementRegulator, RegulatorInfo
from controllers.offset_plan import constant_plan
from controllers.velocity_command import VelocitySchedule
from controllers.virtual_constraint import Phase, VirtualConstraintController
from exotools.errors import ExotoolsError

DT = 1e-3


def make_controller(library, start="orbit", velocity=0.15, carry_over_tau=0.0, **servo):
    gains = load_gains()
    if servo:
        gains = gains.replace("pd", **servo)
    gains = gains.replace("scheduling", carry_over_tau=carry_over_tau)
    n = len(library.joint_names)
    return VirtualConstraintController(
        library=library,
        joint_names=library.joint_names,
        actuation_order=np.arange(n),
        effort_limit=np.full(n, 500.0),
        servo=gains.pd,
        balance=gains.balance,
        scheduling=gains.scheduling,
        control_period=DT,
        initial_velocity=velocity,
        start=start,
    )


def fixed_inputs(controller, context, contact=(1.0, 0.0), command=0.15, offsets=None):
    n = controller.joint_state_port.size() // 2
    controller.joint_state_port.FixValue(context, np.zeros(2 * n))
    controller.contact_port.FixValue(context, list(contact))
    controller.offset_plan_port.FixValue(
        context, constant_plan(np.zeros(n) if offsets is None else offsets)
    )
    controller.pelvis_orientation_port.FixValue(context, np.zeros(2))
    controller.command_port.FixValue(context, [command])


def test_domains_switch_on_the_clock_without_touchdown(library):
    """Only the stance soles touch, the swing sole never does: each domain lasts its duration."""
    controller = make_controller(library)
    simulator = Simulator(controller)
    context = simulator.get_mutable_context()
    fixed_inputs(controller, context)
    domains = library.gait(0.15).reference().domains
    switches, last = [], 0
    t = 0.0
    while t < sum(d.duration for d in domains) + 0.01:
        stance = domains[last].stance
        controller.contact_port.FixValue(context, [side in stance for side in ("left", "right")])
        t += DT
        simulator.AdvanceTo(t)
        domain = int(Phase(controller.phase_port.Eval(context)).domain)
        if domain != last:
            switches.append(context.get_time())
            last = domain
    # each domain starts at the first control tick after τ reaches 1
    lasted = np.diff([0.0, *switches[:4]])
    np.testing.assert_allclose(lasted, [d.duration for d in domains], atol=2 * DT)
    assert Phase(controller.phase_port.Eval(context)).steps == 2  # two single supports done


def test_early_touchdown_ends_the_single_support(library):
    """The swing (right) sole touches at once: the switch waits for τ = 0.6, then happens."""
    controller = make_controller(library)
    simulator = Simulator(controller)
    context = simulator.get_mutable_context()
    fixed_inputs(controller, context, contact=(1.0, 1.0))
    duration = library.gait(0.15).reference().domains[0].duration
    early = load_gains().scheduling.early_touchdown_after_tau
    simulator.AdvanceTo(early * duration - 0.01)
    assert Phase(controller.phase_port.Eval(context)).domain == 0
    simulator.AdvanceTo(early * duration + 0.01)
    assert Phase(controller.phase_port.Eval(context)).domain == 1


def test_desired_state_carries_the_offset_on_its_joint_only(library):
    """The gait's q_d(τ) with δq added on the joint it names (here the right hip sagittal) and
    no other, q̇_d(τ) untouched, in the actuation order; with the plant's servo the torque port
    carries only the (disabled) feedforward."""
    names = library.joint_names
    n = len(names)
    gains = load_gains()
    order = np.arange(n)[::-1]  # a non-trivial actuation order
    controller = VirtualConstraintController(
        library=library,
        joint_names=names,
        actuation_order=order,
        effort_limit=np.full(n, 500.0),
        servo=gains.pd,
        balance=gains.balance,
        scheduling=gains.scheduling,
        control_period=DT,
        initial_velocity=0.15,
    )
    simulator = Simulator(controller)
    context = simulator.get_mutable_context()
    offsets = np.zeros(n)
    target = names.index("right_hip_sagittal")
    offsets[target] = 0.05
    fixed_inputs(controller, context, offsets=offsets)
    simulator.AdvanceTo(0.3)  # the outputs hold what the last tick computed for this time
    q_d, qd_d = controller.desired(context)
    desired = controller.desired_state_port.Eval(context)
    q_out, qd_out = np.empty(n), np.empty(n)
    q_out[order], qd_out[order] = desired[:n], desired[n:]
    difference = q_out - q_d
    assert difference[target] == pytest.approx(0.05)
    assert np.all(np.delete(difference, target) == 0.0)
    np.testing.assert_array_equal(qd_out, qd_d)
    # q_d is the gait's Bezier curve at τ = 0.3 s / T
    gait = library.gait(0.15).reference().domains[0]
    from exotools.gait.bezier import evaluate

    np.testing.assert_allclose(q_d, evaluate(gait.bezier, 0.3 / gait.duration)[0], atol=1e-12)
    np.testing.assert_array_equal(controller.torque_port.Eval(context), np.zeros(n))


@pytest.mark.parametrize("rates", ["curve", "knots"])
def test_the_rate_reference_is_the_curve_s_or_the_optimized_knots(library, rates):
    """At a knot of the first domain, q̇_d is the Bezier curve's rate y'(τ)/T ("curve") or
    the optimizer's joint rate there ("knots"); halfway to the next knot, "knots" is the mean
    of the two."""
    from exotools.gait.bezier import derivative_coefficients, evaluate

    controller = make_controller(library, rates=rates)
    simulator = Simulator(controller)
    context = simulator.get_mutable_context()
    fixed_inputs(controller, context)
    gait = library.gait(0.15).domains[0]
    t = np.asarray(gait.knots["t"]) - gait.knots["t"][0]
    knot_rates = np.asarray(gait.knots["v"])[:, 6:]
    simulator.AdvanceTo(t[1])
    _, qd_d = controller.desired(context)
    curve = evaluate(derivative_coefficients(np.asarray(gait.bezier)), t[1] / gait.duration)[0]
    expected = knot_rates[1] if rates == "knots" else curve / gait.duration
    np.testing.assert_allclose(qd_d, expected, atol=1e-9)
    assert np.max(np.abs(curve / gait.duration - knot_rates[1])) > 1e-4  # the two differ
    simulator.AdvanceTo(0.5 * (t[1] + t[2]))
    if rates == "knots":
        np.testing.assert_allclose(
            controller.desired(context)[1], 0.5 * (knot_rates[1] + knot_rates[2]), atol=1e-9
        )


def test_the_optimized_joint_rates_are_continuous_at_lift_off(library):
    """What "knots" tracks has no jump where the physical velocity has none: the last knot of
    a double support and the first of the next single support hold the same joint rates."""
    gait = library.gait(0.15)
    for d, dom in enumerate(gait.domains):
        after = gait.domains[(d + 1) % len(gait.domains)]
        if len(dom.stance) == 2 and len(after.stance) == 1:
            np.testing.assert_allclose(
                np.asarray(dom.knots["v"])[-1, 6:], np.asarray(after.knots["v"])[0, 6:], atol=1e-6
            )


def test_an_offset_plan_is_blended_in_its_domain_and_held_until_the_next_one(library):
    """A plan for domain 0 moves one joint's δq from 0 to 0.1 along the smooth step; in the
    next domain, with no plan for it yet, the controller holds where it got to; a plan for that
    domain (after one single support) then applies at once."""
    from controllers.offset_plan import offset_plan

    names = library.joint_names
    n, joint = len(names), names.index("left_hip_sagittal")
    end = np.zeros(n)
    end[joint] = 0.1
    controller = make_controller(library)
    simulator = Simulator(controller)
    context = simulator.get_mutable_context()
    fixed_inputs(controller, context)
    controller.offset_plan_port.FixValue(context, offset_plan(0, 0, np.zeros(n), end))
    duration, double = (d.duration for d in library.gait(0.15).reference().domains[:2])
    simulator.AdvanceTo(0.5 * duration)
    applied = controller.joint_offsets_port.Eval(context)
    # the last tick computed the outputs for its next tick, τ = 0.5 (the smooth step's middle)
    assert applied[joint] == pytest.approx(0.05, abs=0.1 * 3 * DT / duration)
    assert np.count_nonzero(applied) == 1
    simulator.AdvanceTo(duration + 0.3 * double)
    phase = Phase(controller.phase_port.Eval(context))
    assert phase.domain == 1 and phase.end_tau == pytest.approx(1.0, abs=2 * DT / duration)
    assert controller.joint_offsets_port.Eval(context)[joint] == pytest.approx(0.1, abs=1e-4)
    held = np.full(n, 0.02)
    controller.offset_plan_port.FixValue(context, offset_plan(1, 1, held, held))
    simulator.AdvanceTo(duration + 0.6 * double)
    np.testing.assert_allclose(controller.joint_offsets_port.Eval(context), held)


def test_a_start_from_rest_stands_until_the_command_reaches_the_library(library):
    controller = make_controller(library, start="rest", velocity=0.0)
    simulator = Simulator(controller)
    context = simulator.get_mutable_context()
    fixed_inputs(controller, context, command=0.0)
    simulator.AdvanceTo(0.5)
    mode = controller.mode(context)
    assert not mode.walking and mode.domain == 3
    q_d, qd_d = controller.desired(context)
    np.testing.assert_array_equal(qd_d, 0.0)  # standing still
    slowest = library.velocities[0]
    controller.command_port.FixValue(context, [slowest])
    simulator.AdvanceTo(0.6)
    mode = controller.mode(context)
    assert mode.walking and mode.gait_velocity == pytest.approx(slowest)
    assert mode.start_time == pytest.approx(0.5, abs=2 * DT)


def test_a_new_command_takes_effect_at_the_next_domain(library):
    library = copy.deepcopy(library)  # a second gait (the same one) at 0.20 m/s
    library.add(dataclasses.replace(library.gaits[0], velocity=0.20))
    controller = make_controller(library, velocity=0.15)
    simulator = Simulator(controller)
    context = simulator.get_mutable_context()
    fixed_inputs(controller, context, contact=(1.0, 0.0), command=0.20)
    first = library.gait(0.15).reference().domains[0].duration
    simulator.AdvanceTo(first - 0.01)
    assert controller.mode(context).gait_velocity == pytest.approx(0.15)
    simulator.AdvanceTo(first + 0.01)
    assert controller.mode(context).gait_velocity == pytest.approx(0.20)


@pytest.mark.parametrize("carry_over_tau", [0.0, 0.6])
def test_a_gait_change_jumps_the_reference_unless_it_is_carried_over(library, carry_over_tau):
    """A second gait whose curves sit 0.05 rad higher on every joint: at the switch into it
    the reference jumps by 0.05 rad, or, carried over, moves on continuously and meets the new
    gait's own curves by τ = carry_over_tau."""
    shift = 0.05
    library = copy.deepcopy(library)
    first = library.gaits[0]
    library.add(
        dataclasses.replace(
            first,
            velocity=0.20,
            domains=[dataclasses.replace(d, bezier=d.bezier + shift) for d in first.domains],
        )
    )
    controller = make_controller(library, velocity=0.15, carry_over_tau=carry_over_tau)
    simulator = Simulator(controller)
    context = simulator.get_mutable_context()
    fixed_inputs(controller, context, contact=(1.0, 0.0), command=0.20)
    n = len(library.joint_names)
    samples = []
    while controller.mode(context).gait_velocity < 0.2 or len(samples) < 3:
        simulator.AdvanceTo(context.get_time() + DT)
        samples.append(controller.desired_state_port.Eval(context)[:n].copy())
    jump = np.abs(samples[-1] - samples[-2]).max()
    if carry_over_tau == 0.0:
        assert jump == pytest.approx(shift, abs=0.01)
    else:
        assert jump < 0.01
        domain = library.gait(0.20).reference().domains[1]
        simulator.AdvanceTo(context.get_time() + carry_over_tau * domain.duration + 2 * DT)
        q_d, _ = controller.desired(context)
        np.testing.assert_allclose(  # none of the 0.05 rad left (the output is a tick ahead)
            controller.desired_state_port.Eval(context)[:n], q_d, atol=1e-6
        )


def test_gait_changes_measure_the_jump_the_controller_makes(library):
    """`exotools gait changes`' numbers: a copy of the gait 0.05 rad higher jumps 0.05 rad at
    every switch into it, and an identical copy not at all."""
    from exotools.gait.gait_changes import gait_changes

    library = copy.deepcopy(library)
    first = library.gaits[0]
    library.add(dataclasses.replace(first, velocity=0.20))
    assert max(c.largest for c in gait_changes(library)) < 1e-9
    library.add(
        dataclasses.replace(
            first,
            velocity=0.25,
            domains=[dataclasses.replace(d, bezier=d.bezier + 0.05) for d in first.domains],
        )
    )
    changes = [c for c in gait_changes(library) if c.faster == 0.25]
    assert len(changes) == 4 and all(c.own_gap < 1e-9 for c in changes)
    np.testing.assert_allclose([c.largest for c in changes], 0.05, atol=1e-9)


def test_the_controller_needs_the_libraries_joint_names(library):
    with pytest.raises(ValueError, match="joint_names"):
        gains = load_gains()
        VirtualConstraintController(
            library=library,
            joint_names=list(reversed(library.joint_names)),
            actuation_order=np.arange(12),
            effort_limit=np.full(12, 500.0),
            servo=gains.pd,
            balance=gains.balance,
            scheduling=gains.scheduling,
            control_period=DT,
            initial_velocity=0.15,
        )
    with pytest.raises(TypeError):  # keyword-only
        VirtualConstraintController(library, library.joint_names)


# ---------------------------------------------------------------------- the regulators
def make_regulator(library, kind=FootPlacementRegulator, **foot):
    gains = load_gains()
    # the paper's regulator unless a test asks for an option (the tuned defaults may change)
    # the window measure unless a test asks for the step's: most of these tests pin the
    # window's arithmetic (kept as an option); the step measure has its own below
    paper = {"stance_offset": "hold", "heading_gain": 0.0, "speed_gain": 0.0}
    paper["velocity_measure"] = "window"
    foot = {"forward_on_at_s": 0.0, "lateral_on_at_s": 0.0, **paper, **foot}
    gains = gains.replace("foot_placement", **foot)
    if kind is AdaptiveRegulator:
        return kind(
            joint_names=library.joint_names,
            gains=gains.foot_placement,
            network=gains.adaptive,
            sample_period=DT,
        ), gains
    return kind(
        joint_names=library.joint_names, gains=gains.foot_placement, sample_period=DT
    ), gains


def walk_steps(regulator, steps, velocity_at, reference=0.15, lateral=0.0, yaw=0.0):
    """Feed the regulator a phase sequence of `steps` single supports (swing right, left, ...)
    with double supports between, the heading-frame velocity given by velocity_at(tau, swing)
    (forward) and `lateral`, on a robot turned by `yaw` (its world-frame velocity rotated)."""
    simulator = Simulator(regulator)
    context = simulator.get_mutable_context()
    regulator.torso_port.FixValue(context, [0.0, 0.0])
    regulator.yaw_port.FixValue(context, [yaw])
    c, s = np.cos(yaw), np.sin(yaw)
    regulator.reference_port.FixValue(context, [reference, 0.0, 0.0])
    regulator.command_port.FixValue(context, [reference])
    t = 0.0
    for k in range(steps):
        swing = -1.0 if k % 2 == 0 else 1.0
        domain = 0.0 if swing < 0 else 2.0
        for tau in np.linspace(0.0, 1.0, 101):
            regulator.phase_port.FixValue(context, [domain, tau, k, swing, 1.0])
            forward = velocity_at(tau, swing)
            world = [c * forward - s * lateral, s * forward + c * lateral, 0.0]
            regulator.velocity_port.FixValue(context, world)
            t += DT
            simulator.AdvanceTo(t)
        for _ in range(20):  # double support
            regulator.phase_port.FixValue(context, [domain + 1.0, 0.5, k + 1, 0.0, 1.0])
            t += DT
            simulator.AdvanceTo(t)
    return simulator, context


def test_heuristic_offset_from_the_mid_step_velocity_on_the_swing_hip(library):
    """Too slow by 0.03 m/s around mid-step (and far off outside the window, which must not
    count): after the lift-off of the left leg the left hip sagittal gets Kpx · 0.03."""
    regulator, gains = make_regulator(library, kd_x=0.0, kd_y=0.0)

    def velocity(tau, swing):
        return 0.12 if 0.2 <= tau <= 0.8 else 1.0

    # one single support (swing right) done; the next one (swing left) has just begun
    simulator, context = walk_steps(regulator, 1, velocity)
    regulator.phase_port.FixValue(context, [2.0, 0.0, 1, 1.0, 1.0])
    simulator.AdvanceTo(context.get_time() + DT)
    info = RegulatorInfo(regulator.regulator_port.Eval(context))
    assert info.v_x == pytest.approx(0.12)
    assert info.dq_x == pytest.approx(gains.foot_placement.kp_x * 0.03)
    # at the end of that single support the swing hip holds the whole offset, others none
    # (the output holds what the last tick computed)
    regulator.phase_port.FixValue(context, [2.0, 1.0, 1, 1.0, 1.0])
    simulator.AdvanceTo(context.get_time() + DT)
    offsets = regulator.offsets_port.Eval(context)
    names = library.joint_names
    left = names.index("left_hip_sagittal")
    assert offsets[left] == pytest.approx(info.dq_x)
    assert np.count_nonzero(offsets) == 1
    # and the blend starts where the hip was: no jump at lift-off
    regulator.phase_port.FixValue(context, [2.0, 0.0, 1, 1.0, 1.0])
    simulator.AdvanceTo(context.get_time() + DT)
    assert regulator.offsets_port.Eval(context)[left] == pytest.approx(0.0)


def test_lateral_offset_goes_on_the_swing_hip_frontal_joint(library):
    """Drifting right (v_y < 0): the swing sole steps to the right, i.e. a left swing hip
    adducts; the sign convention of SideOffsets is +y = to the left."""
    regulator, gains = make_regulator(library, kp_x=0.0, kd_x=0.0, kd_y=0.0)
    simulator = Simulator(regulator)
    context = simulator.get_mutable_context()
    regulator.torso_port.FixValue(context, [0.0, 0.0])
    regulator.yaw_port.FixValue(context, [0.0])
    regulator.reference_port.FixValue(context, [0.15, 0.0, 0.0])
    regulator.velocity_port.FixValue(context, [0.15, -0.02, 0.0])
    t = 0.0
    for domain, tau, swing in ((0, 0.5, -1.0), (1, 0.5, 0.0), (2, 0.0, 1.0), (2, 1.0, 1.0)):
        regulator.phase_port.FixValue(context, [domain, tau, 0, swing, 1.0])
        for _ in range(10):
            t += DT
            simulator.AdvanceTo(t)
    hips = regulator.hip_offsets(context)
    assert hips.left_y == pytest.approx(gains.foot_placement.kp_y * 0.02)
    offsets = regulator.offsets_port.Eval(context)
    frontal = library.joint_names.index("left_hip_frontal")
    assert offsets[frontal] == pytest.approx(hips.left_y)
    assert np.count_nonzero(offsets) == 1


def test_forward_regulator_waits_for_its_switch_on_time(library):
    regulator, _ = make_regulator(library, forward_on_at_s=100.0, kd_x=0.0)
    simulator, context = walk_steps(regulator, 4, lambda tau, swing: 0.12)
    hips = regulator.hip_offsets(context)
    assert hips.left_x == 0.0 and hips.right_x == 0.0


def test_adaptive_delta_rule(library):
    """After one measured step the weights moved by −γ E h and Ψ = k Ŵᵀ h."""
    regulator, gains = make_regulator(library, AdaptiveRegulator)
    simulator, context = walk_steps(regulator, 1, lambda tau, swing: 0.14)
    before = regulator.weights(context)
    assert np.all(before == 0.0)
    regulator.phase_port.FixValue(context, [2.0, 0.0, 1, 1.0, 1.0])
    simulator.AdvanceTo(context.get_time() + DT)
    after = regulator.weights(context)
    info = RegulatorInfo(regulator.regulator_port.Eval(context))
    net = gains.adaptive
    for i, (v, error) in enumerate(((0.14, 0.01), (0.0, 0.0))):
        h = regulator.hidden(i, v, 0.0, error)
        np.testing.assert_allclose(after[i] - before[i], -net.learning_rate * error * h)
        psi = (info.psi_x, info.psi_y)[i]
        assert psi == pytest.approx((net.k_x, net.k_y)[i] * after[i] @ h)
    assert info.psi_x != 0.0 and info.w_x > 0.0


def test_adaptive_leakage_pulls_the_weights_back(library):
    """With leakage σ the step's update is −γ (E h + σ Ŵ): saved weights shrink by γσ of
    themselves even where there is no error (the lateral network here), the paper's rule aside."""
    gains = load_gains().replace(
        "foot_placement",
        forward_on_at_s=0.0,
        lateral_on_at_s=0.0,
        stance_offset="hold",
        heading_gain=0.0,
        speed_gain=0.0,
        velocity_measure="window",
    )
    network = dataclasses.replace(gains.adaptive, leakage=50.0)
    start = np.random.default_rng(0).normal(scale=1e-3, size=(2, network.neurons))
    regulator = AdaptiveRegulator(
        joint_names=library.joint_names,
        gains=gains.foot_placement,
        network=network,
        sample_period=DT,
        initial_weights=start,
    )
    simulator, context = walk_steps(regulator, 1, lambda tau, swing: 0.14)
    before = regulator.weights(context)
    regulator.phase_port.FixValue(context, [2.0, 0.0, 1, 1.0, 1.0])
    simulator.AdvanceTo(context.get_time() + DT)
    after = regulator.weights(context)
    gamma = network.learning_rate
    for i, (v, error) in enumerate(((0.14, 0.01), (0.0, 0.0))):
        h = regulator.hidden(i, v, 0.0, error)
        np.testing.assert_allclose(after[i] - before[i], -gamma * (error * h + 50.0 * before[i]))
    np.testing.assert_allclose(after[1], (1.0 - gamma * 50.0) * before[1])


# ---------------------------------------------------------------------- gains and commands
@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("[pd]\nkp = { knee = nan }\n", "pd.kp.knee must be finite"),
        ("[gird]\n", "unknown key 'gird'"),
        ("[pd]\nservo = 'magic'\n", "pd.servo must be one of"),
        ("[adaptive]\nneurons = 1.5\n", "adaptive.neurons must be an integer"),
        ("[pd]\nfeedforward = 1\n", "pd.feedforward must be true or false"),
        ("[foot_placement]\nkp_x = '0.3'\n", "foot_placement.kp_x must be a number"),
        ("[contact]\non_fraction = 0.01\n", "off_fraction < on_fraction"),
        ("[contact]\nmin_on_deviations = -1.0\n", "min_on_deviations must be in"),
        ("[contact]\nmin_on_deviations = inf\n", "contact.min_on_deviations must be finite"),
        ("[adaptive]\nleakage = -1.0\n", "adaptive.leakage must be >= 0"),
        ("[adaptive]\nleakage = 1e5\n", "learning_rate \\* leakage must be < 1"),
    ],
)
def test_bad_gains_fail_at_load_naming_the_key(tmp_path, text, message):
    path = tmp_path / "gains.toml"
    path.write_text(text)
    with pytest.raises(ExotoolsError, match=message):
        load_gains(path)


def test_the_touch_threshold_clears_the_force_noise_on_a_light_robot():
    """The on threshold is the weight's share, raised to min_on_deviations of the sensor noise
    where that share is smaller: a 40 kg robot's 5 % (19.6 N) sits 4 deviations of 5 N above
    zero, and noise alone would pass it about once in 30 000 samples."""
    contact = load_gains().contact
    assert contact.min_on_deviations == 6.0
    heavy = contact.thresholds(1300.0, 5.0)
    assert heavy == pytest.approx((0.05 * 1300.0, 0.02 * 1300.0))
    on, off = contact.thresholds(40.0 * 9.81, 5.0)
    assert on == pytest.approx(30.0) and off == pytest.approx(0.02 * 40.0 * 9.81)
    assert contact.thresholds(40.0 * 9.81, 0.0)[0] == pytest.approx(0.05 * 40.0 * 9.81)


def test_one_number_sets_a_gain_on_every_joint(tmp_path):
    path = tmp_path / "gains.toml"
    path.write_text("[pd]\nkp = 3000.0\n")
    gains = load_gains(path)
    assert gains.pd.kp.of_joint("left_knee") == gains.pd.kp.of_joint("right_hip_frontal") == 3000
    assert gains.pd.kd == load_gains().pd.kd  # the rest stays the default


def test_velocity_schedule_from_rest_and_parsed():
    gains = load_gains()
    schedule = VelocitySchedule.from_rest(0.15, 0.05, gains.start)
    assert schedule.at(0.0) == 0.0 and schedule.at(gains.start.stand_s) == pytest.approx(0.05)
    assert schedule.at(100.0) == pytest.approx(0.15) and schedule.final == 0.15
    parsed = VelocitySchedule.parse("0:0,2:0.05,8:0.15")
    assert parsed.at(5.0) == pytest.approx(0.10)
    assert VelocitySchedule.parse(str(parsed)) == parsed
    for bad in ("0:0,0:0.1", "1:nan", "a:b", "0:-0.1"):
        with pytest.raises(ExotoolsError):
            VelocitySchedule.parse(bad)


def test_reference_velocity_integrates_to_the_gaits_progress(library):
    """The gait's pelvis velocity over one cycle integrates to velocity × period."""
    controller = make_controller(library)
    context = controller.CreateDefaultContext()
    gait = library.gait(0.15).reference()
    distance, start = 0.0, 0.0
    mode = controller.mode(context)
    for d, dom in enumerate(gait.domains):
        mode.domain, mode.start_time = d, start
        times = start + np.linspace(0.0, dom.duration, 401)
        speeds = []
        for t in times:
            outputs = controller.outputs(mode, t, np.zeros(12), np.zeros(2))
            speeds.append(outputs["reference_velocity"][0])
        distance += np.trapezoid(speeds, times)
        start += dom.duration
    # the reference is in the pelvis's heading frame, and the pelvis yaws (within the 6° bound)
    # with its lateral sway: 3.3 % short of the world-x progress on the default gait
    assert distance == pytest.approx(0.15 * gait.period, rel=0.05)


def test_a_robot_on_its_gait_reads_no_error(library):
    """Measured velocity equal to the gait's own (slow at mid-step): no offset at all."""
    regulator, _ = make_regulator(library)
    simulator = Simulator(regulator)
    context = simulator.get_mutable_context()
    regulator.torso_port.FixValue(context, [0.0, 0.0])
    regulator.yaw_port.FixValue(context, [0.0])
    t = 0.0
    for domain, swing in ((0, -1.0), (1, 0.0), (2, 1.0), (3, 0.0), (0, -1.0)):
        for tau in np.linspace(0.0, 1.0, 51):
            gait_speed = [0.15 - 0.05 * np.sin(np.pi * tau), 0.02 * swing, 0.0]
            regulator.phase_port.FixValue(context, [domain, tau, 0, swing, 1.0])
            regulator.reference_port.FixValue(context, gait_speed)
            regulator.velocity_port.FixValue(context, gait_speed)
            t += DT
            simulator.AdvanceTo(t)
    info = RegulatorInfo(regulator.regulator_port.Eval(context))
    assert info.step == 2 and info.v_x < 0.12  # it did measure the slow mid-step speed
    np.testing.assert_allclose(regulator.offsets_port.Eval(context), 0.0, atol=1e-12)


@pytest.mark.parametrize(("average_steps", "offset_expected"), [(1, True), (2, False)])
def test_a_stride_average_cancels_a_left_right_alternation(library, average_steps, offset_expected):
    """Steps alternately 0.01 m/s fast and slow around a 0.15 m/s gait: one step's average
    reads an error, a stride's reads none."""
    regulator, _ = make_regulator(library, average_steps=average_steps, kd_x=0.0, kd_y=0.0)
    simulator, context = walk_steps(
        regulator, 3, lambda tau, swing: 0.15 + 0.01 * swing, reference=0.15
    )
    regulator.phase_port.FixValue(context, [0.0, 0.0, 3, -1.0, 1.0])  # the fourth lift-off
    simulator.AdvanceTo(context.get_time() + DT)
    info = RegulatorInfo(regulator.regulator_port.Eval(context))
    assert (abs(info.dq_x) > 1e-6) == offset_expected


def test_both_hips_get_the_same_sagittal_offset_when_asked(library):
    regulator, gains = make_regulator(library, stance_offset="both", kd_x=0.0, kd_y=0.0)
    simulator, context = walk_steps(regulator, 1, lambda tau, swing: 0.12)
    regulator.phase_port.FixValue(context, [2.0, 1.0, 1, 1.0, 1.0])
    simulator.AdvanceTo(context.get_time() + DT)  # the lift-off of the left leg
    hips = regulator.hip_offsets(context)
    assert hips.left_x == hips.right_x == pytest.approx(gains.foot_placement.kp_x * 0.03)


def test_both_keeps_the_stance_hips_frontal_offset_as_hold_does(library):
    """ "both" changes only the sagittal offsets: the lateral ones are held through stance
    exactly as with "hold" (a version that released them fell on the COM +0.10 m case)."""
    frontal = {}
    for option in ("hold", "both"):
        regulator, _ = make_regulator(library, stance_offset=option, kd_x=0.0, kd_y=0.0)
        _, context = walk_steps(regulator, 3, lambda tau, swing: 0.15, lateral=0.02)
        hips = regulator.hip_offsets(context)
        frontal[option] = (hips.left_y, hips.right_y)
    assert frontal["both"] == pytest.approx(frontal["hold"])
    assert all(abs(y) > 1e-4 for y in frontal["hold"])  # both hips do hold an offset


def test_heading_term_turns_the_landing_foot_back_and_returns_over_its_stance(library):
    """Yawed +0.1 rad at the lift-off of the left leg: its hip turns the foot by −K·0.1 over
    the swing, holds through the double support, and returns to zero over its stance."""
    regulator, gains = make_regulator(library, heading_gain=0.5)
    simulator, context = walk_steps(regulator, 1, lambda tau, swing: 0.15)
    regulator.yaw_port.FixValue(context, [0.1])
    left = library.joint_names.index("left_hip_transverse")
    right = library.joint_names.index("right_hip_transverse")
    t = context.get_time()
    for phase in ([2.0, 0.0, 1, 1.0, 1.0], [2.0, 1.0, 1, 1.0, 1.0], [3.0, 0.5, 2, 0.0, 1.0]):
        regulator.phase_port.FixValue(context, phase)
        t += DT
        simulator.AdvanceTo(t)
    turn = -0.5 * 0.1  # the left hip's axis is +z
    assert regulator.offsets_port.Eval(context)[left] == pytest.approx(turn)  # held in DS
    regulator.phase_port.FixValue(context, [0.0, 0.5, 2, -1.0, 1.0])  # the right leg swings
    t += DT
    simulator.AdvanceTo(t)
    assert regulator.offsets_port.Eval(context)[left] == pytest.approx(turn * 0.5)  # returning
    regulator.phase_port.FixValue(context, [0.0, 1.0, 2, -1.0, 1.0])
    simulator.AdvanceTo(t + DT)
    offsets = regulator.offsets_port.Eval(context)
    assert offsets[left] == pytest.approx(0.0, abs=1e-12)
    # the right hip turned too at its own lift-off, with its axis' sign (−z): +K·0.1
    assert offsets[right] == pytest.approx(0.5 * 0.1)


def feed_steps(regulator, steps, forward, lateral, yaw, command=0.15, ss=100, ds=20):
    """Start in a double support, then `steps` steps (a single support of `ss` samples, a
    double support of `ds`), swing right first; at sample i of step k the pelvis moves at
    forward(k, i), lateral(k, i) in its heading frame, turned by yaw(k, i) in the world."""
    simulator = Simulator(regulator)
    context = simulator.get_mutable_context()
    regulator.torso_port.FixValue(context, [0.0, 0.0])
    regulator.reference_port.FixValue(context, [0.13, 0.0, 0.0])  # not what "step" reads
    regulator.command_port.FixValue(context, [command])
    t = 0.0

    def sample(phase, v, w, psi):
        nonlocal t
        regulator.phase_port.FixValue(context, phase)
        c, s_ = np.cos(psi), np.sin(psi)
        regulator.velocity_port.FixValue(context, [c * v - s_ * w, s_ * v + c * w, 0.0])
        regulator.yaw_port.FixValue(context, [psi])
        t += DT
        simulator.AdvanceTo(t)

    for _ in range(5):
        sample([3.0, 0.5, 0, 0.0, 1.0], 0.0, 0.0, yaw(0, 0))
    for k in range(steps):
        swing = -1.0 if k % 2 == 0 else 1.0
        domain = 0.0 if swing < 0 else 2.0
        for i in range(ss + ds):
            phase = [domain, i / ss, k, swing, 1.0] if i < ss else [domain + 1, 0.5, k + 1, 0, 1]
            sample(phase, forward(k, i), lateral(k, i), yaw(k, i))
    return simulator, context


def lift_off(simulator, context, regulator, steps):
    """The next lift-off (a left swing after an odd number of steps, else a right one)."""
    swing = 1.0 if steps % 2 else -1.0
    regulator.phase_port.FixValue(context, [2.0 if swing > 0 else 0.0, 0.0, steps, swing, 1.0])
    simulator.AdvanceTo(context.get_time() + DT)
    return RegulatorInfo(regulator.regulator_port.Eval(context))


def test_a_robot_walking_the_command_reads_no_error_whatever_its_steps_shape(library):
    """Step measure: a pelvis fast in mid-step and slow at the ends, swaying with the stance
    side, on a yaw that wobbles about 0.4 rad, averaging the commanded 0.15 m/s along each
    step's mean heading with no drift, reads zero error and gets no offset; the window
    measure reads the hump as an error."""
    n = 120

    def forward(k, i):
        return 0.15 + 0.05 * np.cos(2 * np.pi * (i + 0.5) / n - np.pi)

    def lateral(k, i):
        return (-1) ** k * 0.05 * np.sin(np.pi * (i + 0.5) / n)

    def yaw(k, i):
        return 0.4

    for measure, error_expected in (("step", False), ("window", True)):
        regulator, _ = make_regulator(library, velocity_measure=measure)
        simulator, context = feed_steps(regulator, 5, forward, lateral, yaw)
        # the fifth lift-off: steps 3 and 4 are whole steps of this walk (the first one
        # counted one sample twice in this harness, where the simulator starts)
        info = lift_off(simulator, context, regulator, 5)
        assert info.step >= 4
        if error_expected:
            assert abs(info.e_x) > 0.01
        else:
            assert info.v_x == pytest.approx(0.15, abs=1e-12)
            assert info.e_x == pytest.approx(0.0, abs=1e-12)
            assert info.e_y == pytest.approx(0.0, abs=1e-12)
            assert info.dq_x == pytest.approx(0.0, abs=1e-12)
            assert info.dq_y == pytest.approx(0.0, abs=1e-12)


def test_the_step_measure_regulates_drift_and_the_shortfall_against_the_command(library):
    """Step measure: 0.14 m/s for a 0.15 command, drifting left at 0.02 m/s: the swing hip
    gets Kp_x · 0.01 and Kp_y · (−0.02); the adaptive network learns from those errors."""
    regulator, gains = make_regulator(library, velocity_measure="step", kd_x=0.0, kd_y=0.0)
    simulator, context = feed_steps(
        regulator, 4, lambda k, i: 0.14, lambda k, i: 0.02 + (-1) ** k * 0.03, lambda k, i: -0.2
    )
    info = lift_off(simulator, context, regulator, 4)
    assert info.e_x == pytest.approx(0.01) and info.e_y == pytest.approx(-0.02)
    assert info.dq_x == pytest.approx(gains.foot_placement.kp_x * 0.01)
    assert info.dq_y == pytest.approx(gains.foot_placement.kp_y * -0.02)

    adaptive, gains = make_regulator(library, AdaptiveRegulator, velocity_measure="step")
    simulator, context = feed_steps(
        adaptive, 2, lambda k, i: 0.14, lambda k, i: 0.0, lambda k, i: 0
    )
    before = adaptive.weights(context)
    info = lift_off(simulator, context, adaptive, 2)
    h = adaptive.hidden(0, 0.14, 0.0, 0.01)
    np.testing.assert_allclose(
        adaptive.weights(context)[0] - before[0], -gains.adaptive.learning_rate * 0.01 * h
    )
    assert info.psi_x == pytest.approx(gains.adaptive.k_x * adaptive.weights(context)[0] @ h)


def test_the_lateral_network_can_wait_for_the_end_of_the_start_up(library):
    """`lateral_learning_on_at_s` (not the paper's): no lateral learning before it."""
    gains = load_gains().replace(
        "foot_placement", forward_on_at_s=0.0, velocity_measure="step", speed_gain=0.0
    )
    network = dataclasses.replace(gains.adaptive, lateral_learning_on_at_s=100.0)
    regulator = AdaptiveRegulator(
        joint_names=library.joint_names,
        gains=gains.foot_placement,
        network=network,
        sample_period=DT,
    )
    simulator, context = feed_steps(
        regulator, 4, lambda k, i: 0.14, lambda k, i: 0.02, lambda k, i: 0.0
    )
    lift_off(simulator, context, regulator, 4)
    weights = regulator.weights(context)
    assert np.all(weights[1] == 0.0) and np.any(weights[0] != 0.0)


def test_gait_speed_offset_integrates_the_step_averaged_error(library):
    """Walking a steady 0.14 m/s for a 0.15 command: each lift-off after the second step adds
    speed_gain · 0.01 to the command offset, clipped at max_speed_offset; 0 turns it off."""
    regulator, gains = make_regulator(library, kp_x=0.0, kd_x=0.0, speed_gain=0.5)
    _, context = walk_steps(regulator, 6, lambda tau, swing: 0.14, reference=0.15)
    # lift-offs after steps 2..5 of the 6 walked update c (step >= 2 at the update)
    offset = regulator.command_offset_port.Eval(context)[0]
    assert offset == pytest.approx(4 * 0.5 * 0.01, rel=1e-6)
    assert RegulatorInfo(regulator.regulator_port.Eval(context)).speed_offset == offset

    clipped, _ = make_regulator(library, kp_x=0.0, speed_gain=50.0, max_speed_offset=0.02)
    _, context = walk_steps(clipped, 6, lambda tau, swing: 0.14, reference=0.15)
    assert clipped.command_offset_port.Eval(context)[0] == pytest.approx(0.02)

    off, _ = make_regulator(library, speed_gain=0.0)
    _, context = walk_steps(off, 6, lambda tau, swing: 0.14, reference=0.15)
    assert off.command_offset_port.Eval(context)[0] == 0.0
