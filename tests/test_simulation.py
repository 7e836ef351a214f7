"""The closed-loop simulation: it walks, pushes and variants act, runs are reproducible."""

from __future__ import annotations

import json

import numpy as np
import pytest
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from controllers.push import Push, pelvis_push_source
from exotools.constants import GRAVITY
from exotools.errors import ExotoolsError
from exotools.model.loaders import add_to_plant
from exotools.simulation.closed_loop import initial_state, run_simulation
from exotools.simulation.diagram import build_simulation
from exotools.simulation.summary import summarize
from tests.conftest import run_exotools, skin_fraction_in_screenshot, user_run


def test_it_walks_with_the_foot_placement_regulator(library_file, library):
    """A user's run on the defaults (the device, the paper profile, the InEKF), started on
    the orbit to keep it short."""
    result = run_simulation(user_run(library_file, velocity=0.15, start="orbit", duration_s=12.0))
    s = result.summary
    assert not s["fell"], s
    step_time = library.gait(0.15).period / 2
    assert s["steps"] >= int(12.0 / step_time) - 1  # every step the gait takes in 12 s, but one
    assert abs(s["steady_state_error"]) < 0.03, s
    # the regulator ran on the invariant EKF's velocity, which tracked the truth
    assert s["estimator_velocity_rmse"]["forward"] < 0.03
    assert s["estimator_velocity_rmse"]["lateral"] < 0.03
    assert s["estimator_step_velocity_error"] < 0.005
    assert s["estimator_rejected_imu_samples"] == 0
    times, pelvis = result.logs["pelvis"]
    assert pelvis[-1, 0] - pelvis[0, 0] > 1.2  # it went somewhere: ~0.14 m/s for 12 s
    assert np.all(pelvis[:, 2] > 0.85)  # and stayed upright


def test_a_start_from_rest_reaches_the_commanded_speed(library_file):
    """Standing in double support, the command ramps up through the library (here a single
    gait, so it steps straight to 0.15 m/s): the last 10 steps average within 0.02 m/s. The
    lateral regulator and ground truth: the start, not the forward regulator, is under test."""
    resolved = user_run(
        library_file, velocity=0.15, regulator="lateral", duration_s=22.0, estimator="ground-truth"
    )
    result = run_simulation(resolved)
    s = result.summary
    assert not s["fell"], s
    assert abs(s["steady_state_error"]) <= 0.02, s
    times, pelvis = result.logs["pelvis"]
    standing = times < resolved.gains.start.stand_s
    assert np.ptp(pelvis[standing, 0]) < 0.01  # it stood still first
    assert s["start"] == "rest" and s["velocity_schedule"].startswith("0:0,")
    # the regulator's v_x[k] is the summary's step velocity, step for step (ground truth here;
    # what is left is its 10 ms sampling of the step)
    from controllers.foot_placement import RegulatorInfo
    from exotools.simulation.summary import step_velocities

    _, info = result.logs["regulator"]
    fields = RegulatorInfo.get_fields()
    count = info[:, fields.index("step")]
    measured = info[np.nonzero(np.diff(count) != 0)[0] + 1, fields.index("v_x")]
    walked, _ = step_velocities(times, pelvis, result.logs["phase"][1])
    n = min(len(measured), len(walked))
    assert n >= 10
    np.testing.assert_allclose(measured[:n], walked[:n], atol=3e-4)


def test_same_seed_gives_identical_logs(library_file):
    resolved = user_run(library_file, velocity=0.15, start="orbit", duration_s=2.0, seed=7)
    a = run_simulation(resolved)
    b = run_simulation(resolved)
    for name in a.logs:
        np.testing.assert_array_equal(a.logs[name][1], b.logs[name][1])


def test_estimator_contacts_switch_with_the_touchdowns_and_liftoffs(library_file):
    """Logged every tick: the filter's contact set is the sensor's, one tick later."""
    resolved = user_run(library_file, velocity=0.15, start="orbit", duration_s=4.0)
    logs = run_simulation(resolved, log_period_s=1e-3).logs
    sensor, ekf = logs["contact"][1], logs["estimator_contacts"][1]
    n = min(len(sensor), len(ekf))
    assert np.array_equal(ekf[1:n], sensor[: n - 1])
    switches = np.count_nonzero(np.diff(sensor[:n], axis=0))
    assert switches >= 4  # touchdowns and lift-offs of both soles happened


def test_push_delivers_its_impulse_to_the_pelvis(urdf):
    """A floating robot without gravity or ground: its momentum change is the push impulse."""
    builder = DiagramBuilder()
    plant = builder.AddSystem(MultibodyPlant(0.0))
    add_to_plant(plant, urdf)
    plant.mutable_gravity_field().set_gravity_vector([0, 0, 0])
    plant.Finalize()
    push = Push(start=0.05, duration=0.1, force=(400.0, -120.0, 0.0))
    pusher = builder.AddSystem(pelvis_push_source(plant, [push]))
    builder.Connect(pusher.get_output_port(), plant.get_applied_generalized_force_input_port())
    diagram = builder.Build()
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    plant_context = plant.GetMyMutableContextFromRoot(context)
    plant.get_actuation_input_port().FixValue(plant_context, np.zeros(12))
    simulator.AdvanceTo(0.3)
    momentum = plant.CalcSpatialMomentumInWorldAboutPoint(
        plant_context, np.zeros(3)
    ).translational()
    np.testing.assert_allclose(momentum, push.impulse, rtol=1e-3, atol=1e-3)
    assert np.allclose(push.impulse, [40.0, -12.0, 0.0])


def test_push_source_holds_each_force_over_its_own_interval_and_sums_overlaps(urdf):
    from pydrake.multibody.plant import MultibodyPlant

    plant = MultibodyPlant(0.0)
    add_to_plant(plant, urdf)
    plant.Finalize()
    pushes = [Push(1.0, 0.5, (100.0, 0.0, 0.0)), Push(1.2, 0.1, (0.0, -50.0, 0.0))]
    source = pelvis_push_source(plant, pushes)
    context = source.CreateDefaultContext()
    start = plant.GetBodyByName("pelvis").floating_velocities_start_in_v() + 3

    def force(t):
        context.SetTime(t)
        tau = source.get_output_port().Eval(context)
        rest = np.delete(tau, range(start, start + 3))
        assert not rest.any()  # only the floating joint's translational coordinates
        return tau[start : start + 3]

    np.testing.assert_array_equal(force(0.999), [0, 0, 0])
    np.testing.assert_array_equal(force(1.0), [100, 0, 0])  # the start is inside
    np.testing.assert_array_equal(force(1.25), [100, -50, 0])  # overlapping pushes add
    np.testing.assert_array_equal(force(1.3), [100, 0, 0])  # the end is outside
    np.testing.assert_array_equal(force(1.5), [0, 0, 0])
    np.testing.assert_array_equal(force(60.0), [0, 0, 0])


@pytest.mark.parametrize(
    ("option", "value"), [("pelvis_mass_delta_kg", 30.0), ("pelvis_com_offset_m", 0.1)]
)
def test_variant_reaches_the_simulated_plant(library_file, library, option, value):
    keys = {"velocity": 0.15, "start": "orbit"}
    start = initial_state(library, 0.15)
    nominal = build_simulation(user_run(library_file, **keys), start)
    varied = build_simulation(user_run(library_file, **keys, **{option: value}), start)

    def pelvis_inertia(sim):
        body = sim.plant.GetBodyByName("pelvis")
        inertia = body.CalcSpatialInertiaInBodyFrame(sim.plant.CreateDefaultContext())
        return inertia.get_mass(), inertia.get_com()

    m0, c0 = pelvis_inertia(nominal)
    m1, c1 = pelvis_inertia(varied)
    if option == "pelvis_mass_delta_kg":
        assert m1 == pytest.approx(m0 + value)
        np.testing.assert_allclose(c1, c0, atol=1e-9)
    else:
        assert m1 == pytest.approx(m0)
        np.testing.assert_allclose(c1 - c0, [value, 0, 0], atol=1e-9)


def test_summary_of_a_known_motion():
    times = np.arange(0.0, 20.0, 0.01)
    pelvis = np.zeros((len(times), 12))
    pelvis[:, 0] = 0.12 * times
    pelvis[:, 1] = -0.01 * times  # drifting right
    pelvis[:, 5] = 0.2  # yawed
    phase = np.zeros((len(times), 4))
    phase[(times % 1.0) < 0.6, 3] = 1.0  # a lift-off every second
    s = summarize(times, pelvis, phase, 0.15, None, 20.0, 4.0)
    # along the pelvis's heading (yawed 0.2 rad), and along the world x axis
    forward = 0.12 * np.cos(0.2) - 0.01 * np.sin(0.2)
    assert s["mean_velocity_last_10_steps"] == pytest.approx(forward)
    assert s["steady_state_error"] == pytest.approx(0.15 - forward)
    assert s["velocity_rms_error"] == pytest.approx(0.15 - forward)
    assert s["world_x_mean_velocity_last_10_steps"] == pytest.approx(0.12)
    assert s["world_x_steady_state_error"] == pytest.approx(0.03)
    assert s["final_yaw_rad"] == 0.2 and s["lateral_drift_m"] == pytest.approx(-0.01 * times[-1])
    assert (
        s["steps"] == 18
        and not s["fell"]
        and s["real_time_factor"] == pytest.approx(20.0 / 4.0, rel=1e-3)
    )


_exotools = run_exotools


def test_cli_writes_logs_summary_figure_and_recording(library_file, tmp_path):
    out = tmp_path / "run"
    r = _exotools(
        "simulate",
        "--library",
        str(library_file),
        "--velocity",
        "0.15",
        "--duration",
        "3",
        "--push",
        "1.0:0.1:100",
        "--html",
        "--out",
        str(out),
    )
    assert r.returncode == 0, r.stderr
    assert sorted(p.name for p in out.iterdir()) == [
        "log.npz",
        "recording.html",
        "summary.json",
        "velocity.png",
    ]
    summary = json.loads((out / "summary.json").read_text())
    for key in (
        "fell",
        "fell_at_s",
        "duration_s",
        "target_velocity",
        "mean_velocity_last_10_steps",
        "steady_state_error",
        "velocity_rms_error",
        "steps",
        "wall_time_s",
        "real_time_factor",
    ):
        assert key in summary
    with np.load(out / "log.npz", allow_pickle=False) as log:
        assert log["plant_state"].shape[1] == 37 and len(log["pelvis_t"]) > 250
    html = (out / "recording.html").read_text()
    assert len(html) > 200_000 and "animation" in html.lower()
    assert skin_fraction_in_screenshot(out / "recording.html", tmp_path) > 0.003


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--library", "missing.json"], "does not exist"),
        (["--library", "{bad}"], "not valid JSON"),
        (["--library", "{lib}", "--velocity", "0.5"], "outside the library's range"),
        (["--library", "{lib}", "--regulator", "magic"], "invalid choice: 'magic'"),
        (["--library", "{lib}", "--push", "30:0.1"], "malformed push"),
        (["--library", "{lib}", "--push", "30:-1:400"], "malformed push"),
        (["--library", "{lib}", "--seed", "-1"], "seed must be in"),
        (["--library", "{lib}", "--seed", "99999999999"], "seed must be in"),
        (["--library", "{binary}"], "not UTF-8"),
        (["--library", "{lib}", "--time-step", "0.5"], "time_step_s must be in"),
        (["--library", "{lib}", "--time-step", "nan"], "time_step_s must be finite"),
        (["--velocity", "0.15"], "give --library"),
        (["--scenario", "{binary}"], "not valid TOML"),
        (["--library", "{badurdf}"], "URDF is not valid"),
        (["--library", "{lib}", "--gains", "{nangains}"], "kp"),
        (["--library", "{lib}", "--gains", "{binary}"], "not valid TOML"),
        (["--library", "{lib}", "--regulator", "adaptive", "--adaptive-weights", "{nanw}"], "NaN"),
        (
            ["--library", "{lib}", "--regulator", "adaptive", "--adaptive-weights", "{shapew}"],
            "(2, 1000)",
        ),
        (
            ["--library", "{lib}", "--regulator", "adaptive", "--adaptive-weights", "{emptyw}"],
            "not an adaptive-weights file",
        ),
        (
            ["--library", "{lib}", "--regulator", "adaptive", "--adaptive-weights", "{binary}"],
            "not a readable .npz",
        ),
    ],
)
def test_cli_bad_input_is_one_line_and_writes_nothing(library_file, tmp_path, args, message):
    bad = tmp_path / "bad.json"
    bad.write_text(library_file.read_text()[:1000])
    files = {"bad": bad, "binary": tmp_path / "binary.bin", "badurdf": tmp_path / "badurdf.json"}
    files["binary"].write_bytes(b"\x89PNG\r\n\x1a\n\xff\xfe\x00")
    raw = json.loads(library_file.read_text())
    raw["model"]["urdf"] = "<robot name='x'><link name='a'></robot>"
    files["badurdf"].write_text(json.dumps(raw))
    files["nangains"] = tmp_path / "gains.toml"
    files["nangains"].write_text("[pd]\nkp = nan\n")
    for name, weights in (("nanw", np.full((2, 1000), np.nan)), ("shapew", np.zeros((3, 7)))):
        files[name] = tmp_path / f"{name}.npz"
        np.savez(files[name], weights=weights, format_version=1)
    files["emptyw"] = tmp_path / "empty.npz"
    np.savez(files["emptyw"])
    args = [a.replace("{lib}", str(library_file)) for a in args]
    for name, path in files.items():
        args = [a.replace("{" + name + "}", str(path)) for a in args]
    if "--velocity" not in args:
        args += ["--velocity", "0.15"]
    out = tmp_path / "run"
    r = _exotools("simulate", *args, "--duration", "1", "--out", str(out), cwd=tmp_path)
    assert r.returncode == 2, r.stderr
    assert (
        message in r.stderr
        and len(r.stderr.strip().splitlines()) == 1
        and "Traceback" not in r.stderr
    )
    assert not out.exists()


def test_cli_refuses_an_output_it_cannot_write_before_simulating(library_file, tmp_path):
    r = _exotools(
        "simulate", "--library", str(library_file), "--velocity", "0.15", "--duration", "1",
        "--out", "/proc/exotools_run", cwd=tmp_path,
    )  # fmt: skip
    assert r.returncode == 2 and "cannot write" in r.stderr and "Traceback" not in r.stderr


def test_cli_refuses_a_push_after_the_end_and_a_rerun_replaces_the_whole_folder(
    library_file, tmp_path
):
    """A push that cannot act is refused (as in a study); a rerun into the same folder leaves
    none of the old run's files (the adaptive run's weights) beside the new summary, and the
    summary records the resolved scenario, gains, hashes and commit."""
    first = _exotools(
        "simulate", "--library", str(library_file), "--velocity", "0.15", "--duration", "0.2",
        "--start", "orbit", "--regulator", "adaptive", "--estimator", "ground-truth",
        "--out", str(tmp_path / "run"), cwd=tmp_path,
    )  # fmt: skip
    assert first.returncode == 0 and (tmp_path / "run" / "adaptive_weights.npz").exists()
    late = _exotools(
        "simulate", "--library", str(library_file), "--velocity", "0.15", "--duration", "0.2",
        "--push", "5:0.1:100", "--out", str(tmp_path / "run"), cwd=tmp_path,
    )  # fmt: skip
    assert late.returncode == 2 and "starts at or after the run's end" in late.stderr
    assert (tmp_path / "run" / "adaptive_weights.npz").exists()  # the old run, untouched
    r = _exotools(
        "simulate", "--library", str(library_file), "--velocity", "0.15", "--duration", "0.2",
        "--start", "orbit", "--push", "0.1:0.05:100", "--estimator", "ground-truth",
        "--out", str(tmp_path / "run"), cwd=tmp_path,
    )  # fmt: skip
    assert r.returncode == 0, r.stderr
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())  # strict JSON
    assert summary["pushes"][0]["start_s"] == 0.1
    assert not (tmp_path / "run" / "adaptive_weights.npz").exists()
    ran = summary["ran_with"]
    assert ran["scenario"]["pushes"] == ["0.1:0.05:100"]
    assert ran["gains"]["pd"]["kp"]["knee"] > 0 and "heading_gain" in ran["gains"]["foot_placement"]
    assert all(len(ran[k]) == 64 for k in ("library_sha256", "scenario_sha256", "code_sha256"))
    # the library's content hash beside its created_by, and the installed versions
    from exotools.gait.library import GaitLibrary

    built = GaitLibrary.load(library_file)
    assert ran["library_content_sha256"] == built.content_sha256() != ran["library_sha256"]
    assert ran["library_created_by"] == built.created_by and "commit" in built.created_by
    import numpy

    assert ran["versions"]["numpy"] == numpy.__version__
    assert set(ran["versions"]) == {"python", "drake", "pin", "numpy", "scipy", "numba"}
    assert all(isinstance(v, str) and v[0].isdigit() for v in ran["versions"].values())
    assert ran["commit"] == "unknown" or len(ran["commit"].split("+")[0]) == 40


def test_adaptive_regulator_learns_acts_and_reloads(library_file, library, tmp_path):
    """Forward regulator on at 4 s (not the paper's 20 s, to keep the run short): Ŵ learns,
    Ψ really moves the hip, the robot keeps its speed, and the learned weights start a new
    run. Whether it brings the speed to the target is the speeds study's claim
    (docs/reproduction.md). Ground truth: the learning, not the estimator, is under test."""
    keys = {"velocity": 0.15, "start": "orbit", "regulator": "adaptive"}
    adaptive = run_simulation(
        user_run(
            library_file,
            **keys,
            duration_s=14.0,
            estimator="ground-truth",
            gains={"foot_placement": {"forward_on_at_s": 4.0}},
        )
    )
    assert not adaptive.summary["fell"]
    assert abs(adaptive.summary["steady_state_error"]) < 0.02
    assert adaptive.adaptive_weights.shape == (2, 1000)
    assert adaptive.summary["adaptive_weight_norm"][0] > 0
    times, info = adaptive.logs["regulator"]
    psi_x = info[:, 4]
    assert np.all(psi_x[times < 4.0] == 0.0)  # nothing before the switch-on
    assert np.max(np.abs(psi_x)) > 1e-5  # the network's offset really acted
    # a new run starts from the learned weights
    weights = tmp_path / "adaptive_weights.npz"
    np.savez(weights, format_version=np.int64(1), weights=adaptive.adaptive_weights)
    sim = build_simulation(
        user_run(library_file, **keys, adaptive_weights=str(weights)), initial_state(library, 0.15)
    )
    context = sim.diagram.CreateDefaultContext()
    start = sim.regulator.weights(sim.regulator.GetMyContextFromRoot(context))
    np.testing.assert_array_equal(start, adaptive.adaptive_weights)


def test_fixed_joint_offsets_reach_the_controller_and_need_no_regulator(library_file, library):
    keys = {"velocity": 0.15, "start": "orbit"}
    sim = build_simulation(
        user_run(library_file, **keys, regulator="none", joint_offsets={"left_hip_sagittal": 0.05}),
        initial_state(library, 0.15),
    )
    context = sim.diagram.CreateDefaultContext()
    from controllers.offset_plan import plan_offsets

    plan = sim.controller.offset_plan_port.Eval(sim.controller.GetMyContextFromRoot(context))
    assert plan[0] == -1.0  # one plan for every domain
    offsets = plan_offsets(plan, 0.5)
    expected = np.zeros(12)
    expected[library.joint_names.index("left_hip_sagittal")] = 0.05
    np.testing.assert_array_equal(offsets, expected)
    with pytest.raises(ExotoolsError, match="regulator 'none' or 'lateral'"):
        user_run(library_file, **keys, joint_offsets={"left_knee": 0.1})
    with pytest.raises(ExotoolsError, match="unknown joint"):
        user_run(library_file, **keys, regulator="none", joint_offsets={"knee": 0.1})
    with pytest.raises(ExotoolsError, match="end > start"):
        user_run(library_file, **keys, regulator="none", joint_offsets_ramp_s=[5.0, 5.0])


def test_ramped_joint_offsets_add_to_the_lateral_regulators_plan(library_file, library):
    """Offsets ramped in over [2, 4] s, on top of the lateral regulator: nothing at 1 s, half
    at 3 s, all from 4 s on, in the plan of the domain in progress."""
    from controllers.offset_plan import plan_offsets

    sim = build_simulation(
        user_run(
            library_file,
            velocity=0.15,
            start="orbit",
            regulator="lateral",
            joint_offsets={"right_hip_sagittal": -0.04},
            joint_offsets_ramp_s=[2.0, 4.0],
        ),
        initial_state(library, 0.15),
    )
    context = sim.diagram.CreateDefaultContext()
    controller_context = sim.controller.GetMyContextFromRoot(context)
    regulator_plan = sim.regulator.plan_port.Eval(sim.regulator.GetMyContextFromRoot(context))
    k = library.joint_names.index("right_hip_sagittal")
    for t, share in ((1.0, 0.0), (3.0, 0.5), (4.0, 1.0), (30.0, 1.0)):
        context.SetTime(t)
        plan = sim.controller.offset_plan_port.Eval(controller_context)
        np.testing.assert_array_equal(plan[:2], regulator_plan[:2])  # the regulator's domain
        for tau in (0.0, 0.7):
            expected = plan_offsets(regulator_plan, tau)
            expected[k] += -0.04 * share
            np.testing.assert_allclose(plan_offsets(plan, tau), expected, atol=1e-15)


def test_contact_thresholds_come_from_the_nominal_weight_not_the_plants(library_file, library):
    """The controller knows the library's model, not the true plant: a pelvis 30 kg heavier
    must not shift the contact detector's force thresholds."""
    import pinocchio as pin

    from exotools.model.loaders import load_pinocchio

    keys = {"velocity": 0.15, "start": "orbit"}
    thresholds = []
    for variant in ({}, {"pelvis_mass_delta_kg": 30.0}):
        resolved = user_run(library_file, **keys, **variant)
        sim = build_simulation(resolved, initial_state(library, 0.15))
        thresholds.append(sim.diagram.GetSubsystemByName("contact_sensor").thresholds)
    gains = resolved.gains
    weight = pin.computeTotalMass(load_pinocchio(library.model["urdf"])) * GRAVITY
    assert thresholds[0] == thresholds[1]
    assert thresholds[0] == pytest.approx(
        (gains.contact.on_fraction * weight, gains.contact.off_fraction * weight)
    )


def test_the_lateral_regulator_has_no_forward_part(library_file, library):
    """`lateral` is the studies' no-forward-regulator baseline: neither hip-sagittal offsets nor
    the gait-speed term may act, in either profile."""
    for profile in ("paper", "extended"):
        resolved = user_run(
            library_file, velocity=0.15, regulator="lateral", start="orbit", profile=profile
        )
        gains = build_simulation(resolved, initial_state(library, 0.15)).regulator.gains
        assert (gains.kp_x, gains.kd_x, gains.speed_gain) == (0.0, 0.0, 0.0)
        assert gains.kp_y == resolved.gains.foot_placement.kp_y != 0.0
