"""Robot descriptions: reading, the canonical URDF they produce, and clear errors."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import tomllib

import numpy as np
import pinocchio as pin
import pytest

from exotools.errors import ExotoolsError
from exotools.gait.check import check_library
from exotools.gait.library import GaitLibrary
from exotools.model.canonical_urdf import canonical_urdf
from exotools.model.loaders import load_pinocchio
from exotools.model.params import joint_names
from exotools.model.robot_description import RobotDescriptionError, load_robot_description
from exotools.model.standing import standing_configuration
from gait_opt.library_build import build_library, new_library
from gait_opt.options import load_options
from tests.conftest import TALOS_FILE, run_exotools
from tests.test_gait_library import SHARED_CHECKER

# the shipped description, with its gains file named absolutely so that copies work elsewhere
TALOS_TEXT = (
    TALOS_FILE.read_text()
    .replace('gains = "talos_gains.toml"', f'gains = "{TALOS_FILE.with_name("talos_gains.toml")}"')
    .replace(
        'requirements = "talos_requirements.toml"',
        f'requirements = "{TALOS_FILE.with_name("talos_requirements.toml")}"',
    )
)


def _source_model(desc) -> pin.Model:
    return pin.buildModelFromUrdf(str(desc.urdf_path), pin.JointModelFreeFlyer())


def test_talos_becomes_twelve_design_joints(talos):
    model = load_pinocchio(talos.urdf)
    assert model.nq == 19 and sorted(model.names[2:]) == sorted(joint_names())
    for side in ("left", "right"):
        assert model.existFrame(f"{side}_sole") and model.existBodyName(f"{side}_foot")
    desc = load_robot_description(TALOS_FILE)
    source = _source_model(desc)
    # the locked upper body is lumped, not lost
    assert pin.computeTotalMass(model) == pytest.approx(pin.computeTotalMass(source), rel=1e-12)


def test_locked_joints_are_welded_at_their_angles(talos):
    """A hand sits where the source model puts it with the arm joints at the locked angles."""
    desc = load_robot_description(TALOS_FILE)
    source, model = _source_model(desc), load_pinocchio(talos.urdf)
    q_src = pin.neutral(source)
    for name, angle in desc.locked_positions.items():
        q_src[source.joints[source.getJointId(name)].idx_q] = angle
    ds, dm = source.createData(), model.createData()
    pin.framesForwardKinematics(source, ds, q_src)
    pin.framesForwardKinematics(model, dm, pin.neutral(model))
    for frame in ("gripper_left_base_link", "gripper_right_base_link", "head_2_link"):
        a = ds.oMf[source.getFrameId(frame)]
        b = dm.oMf[model.getFrameId(frame)]
        np.testing.assert_allclose(b.homogeneous, a.homogeneous, atol=1e-9)


def test_axes_follow_design_signs(talos):
    """Positive hip_frontal abducts and positive knee flexes on both legs, whatever the source."""
    model = load_pinocchio(talos.urdf)
    data = model.createData()
    for side, outward in (("left", 1.0), ("right", -1.0)):
        q = pin.neutral(model)
        q[model.joints[model.getJointId(f"{side}_hip_frontal")].idx_q] = 0.2
        pin.framesForwardKinematics(model, data, q)
        y_abducted = data.oMf[model.getFrameId(f"{side}_sole")].translation[1]
        pin.framesForwardKinematics(model, data, pin.neutral(model))
        y_neutral = data.oMf[model.getFrameId(f"{side}_sole")].translation[1]
        assert outward * (y_abducted - y_neutral) > 0.05
        q = pin.neutral(model)
        q[model.joints[model.getJointId(f"{side}_knee")].idx_q] = 0.5
        pin.framesForwardKinematics(model, data, q)
        assert data.oMf[model.getFrameId(f"{side}_sole")].translation[0] < -0.1  # shin swings back
    # the source's right hip yaw limits [-1.57, 0.35] become [-0.35, 1.57] in the standard sign
    j = model.joints[model.getJointId("right_hip_transverse")]
    assert model.lowerPositionLimit[j.idx_q] == pytest.approx(-0.349065850399)
    assert model.upperPositionLimit[j.idx_q] == pytest.approx(1.57079632679)


def test_talos_stands_with_its_soles_flat(talos):
    model = load_pinocchio(talos.urdf)
    q = standing_configuration(model)
    data = model.createData()
    pin.framesForwardKinematics(model, data, q)
    for side in ("left", "right"):
        sole = data.oMf[model.getFrameId(f"{side}_sole")]
        assert abs(sole.translation[2]) < 1e-9
        np.testing.assert_allclose(sole.rotation, np.eye(3), atol=1e-9)


def _write(tmp_path, text: str):
    path = tmp_path / "robot.toml"
    path.write_text(text)
    return path


BAD_FILES = [
    # (edit of the Talos description, the key the error must name)
    (lambda t: t.replace('knee = "leg_left_4_joint"\n', ""), "legs.left.knee"),
    (lambda t: t.replace('"leg_right_4_joint"', '"leg_right_9_joint"'), "legs.right.knee"),
    (lambda t: t.replace('"leg_right_4_joint"', '"leg_right_3_joint"'), "legs"),
    (lambda t: t.replace("length_m = 0.21", "length_m = -0.21"), "sole.length_m"),
    (lambda t: t.replace("offset_m = [-0.005, 0.0, -0.107]", "offset_m = 3"), "sole.offset_m"),
    (lambda t: t.replace("[sole]", "[sole]\ncolour = 1"), "sole.colour"),
    (lambda t: t.replace("[locked]", "[locked]\nno_such_joint = 0.1"), "locked.no_such_joint"),
    (
        lambda t: t.replace("[locked]", "[locked]\nleg_left_1_joint = 0.1"),
        "locked.leg_left_1_joint",
    ),
    (lambda t: t.replace('urdf = "example-robot-data:', 'urdf = "nowhere:'), "robot.urdf"),
    # a locked angle outside the joint's limits built (6.0 rad, limits about -2.4 to 0)
    (
        lambda t: t.replace("arm_left_4_joint = -0.525366", "arm_left_4_joint = 6.0"),
        "locked.arm_left_4_joint: 6 is outside the joint's limits",
    ),
    (lambda t: t.replace("min_lateral_gap_m = 0.18", "oops = 1"), "[gait.swing]: unknown"),
    (
        lambda t: re.sub(r"gains = .*\n", 'additions = ["reference carry-over"]\n', t, count=1),
        "robot.additions: an addition takes its value from the robot's gains file",
    ),
    # a sagittal (y) joint cast as the hip's frontal (x) joint
    (
        lambda t: (
            t.replace('hip_frontal = "leg_left_2_joint"', 'hip_frontal = "leg_left_X"')
            .replace('hip_sagittal = "leg_left_3_joint"', 'hip_sagittal = "leg_left_2_joint"')
            .replace('"leg_left_X"', '"leg_left_3_joint"')
        ),
        "legs.left.hip_frontal",
    ),
]


@pytest.mark.parametrize("edit,key", BAD_FILES)
def test_bad_description_names_the_key(tmp_path, edit, key):
    text = edit(TALOS_TEXT)
    assert text != TALOS_TEXT
    path = _write(tmp_path, text)
    with pytest.raises(ExotoolsError) as info:
        desc = load_robot_description(path)
        canonical_urdf(desc)
        load_options(base=desc.gait_options, base_source=str(path))
    assert key in str(info.value) and str(path) in str(info.value), str(info.value)
    assert isinstance(info.value, ExotoolsError)


def test_an_unknown_addition_in_a_description_is_one_error_naming_it(tmp_path):
    """A description's additions are checked where a run takes them, naming the file and key."""
    from exotools.simulation.scenario import Scenario, run_additions

    text = TALOS_TEXT.replace("gains = ", 'additions = ["more torque"]\ngains = ', 1)
    path = _write(tmp_path, text)
    with pytest.raises(ExotoolsError, match=r"robot\.additions: unknown addition 'more torque'"):
        run_additions(Scenario(library="x.json", robot=str(path), velocity=0.1))


def test_a_requirements_file_lays_its_options_in_and_enters_the_hash(tmp_path):
    """`robot.requirements` names a gait options file: its keys join the description's own, a
    key set in both is one error naming it, a bad value is the options' error naming the key,
    and editing the file changes the hash a library records."""
    plain = load_robot_description(_write(tmp_path, TALOS_TEXT))
    own = tomllib.loads(TALOS_FILE.with_name("talos_requirements.toml").read_text())
    assert plain.gait_options["contact"] == own["contact"]  # Talos's own file
    text = re.sub(r"requirements = .*\n", 'requirements = "req.toml"\n', TALOS_TEXT)
    (tmp_path / "req.toml").write_text("[contact]\nzmp_margin_m = 0.02\n")
    desc = load_robot_description(_write(tmp_path, text))
    assert desc.gait_options["contact"] == {"zmp_margin_m": 0.02}
    assert desc.gait_options["swing"] == plain.gait_options["swing"]
    options = load_options(base=desc.gait_options, base_source="robot.toml")
    assert options["contact"]["zmp_margin_m"] == 0.02
    (tmp_path / "req.toml").write_text("[contact]\nzmp_margin_m = 0.025\n")
    assert load_robot_description(tmp_path / "robot.toml").sha256 != desc.sha256
    (tmp_path / "req.toml").write_text("[swing]\nmin_height_peak_m = 0.04\n")
    with pytest.raises(RobotDescriptionError, match=r"gait\.swing\.min_height_peak_m: also set"):
        load_robot_description(tmp_path / "robot.toml")
    (tmp_path / "req.toml").write_text("[contact]\nzmp_margin_m = -1\n")
    bad = load_robot_description(tmp_path / "robot.toml")
    with pytest.raises(ExotoolsError, match="zmp_margin_m"):
        load_options(base=bad.gait_options, base_source="robot.toml")
    (tmp_path / "req.toml").unlink()
    with pytest.raises(RobotDescriptionError, match=r"robot\.requirements: no such file"):
        load_robot_description(tmp_path / "robot.toml")


def test_a_robot_runs_on_the_device_its_description_names(tmp_path):
    """`robot.plant` is the robot's "device"; without it a robot runs on its rigid model, and a
    scenario's own plant file goes first; a missing file is one error naming the key."""
    from exotools.paths import REPO_ROOT
    from exotools.simulation.scenario import device_for

    plain = _write(tmp_path, TALOS_TEXT)
    named = tmp_path / "named.toml"
    device = REPO_ROOT / "models" / "plant.toml"
    named.write_text(TALOS_TEXT.replace("[robot]\n", f'[robot]\nplant = "{device}"\n'))
    assert device_for(str(plain), "device") == "rigid"
    assert device_for(str(named), "device") == str(device)
    assert device_for(str(named), "rigid") == "rigid"
    assert device_for(None, "device") == "device"  # the exoskeleton's
    named.write_text(TALOS_TEXT.replace("[robot]\n", '[robot]\nplant = "none.toml"\n'))
    with pytest.raises(RobotDescriptionError, match=r"robot\.plant: no such file"):
        load_robot_description(named)


def test_unreadable_description(tmp_path):
    with pytest.raises(RobotDescriptionError, match="not valid TOML"):
        load_robot_description(_write(tmp_path, "[robot\nname = 1"))
    with pytest.raises(RobotDescriptionError, match="does not exist"):
        load_robot_description(tmp_path / "missing.toml")


def test_cli_refuses_patient_options_with_a_robot(tmp_path):
    out = run_exotools(
        "model", "build", "--robot", str(TALOS_FILE), "--patient-mass", "70",
        "-o", str(tmp_path / "x.urdf"),
    )  # fmt: skip
    assert out.returncode == 2 and "--patient-mass" in out.stderr
    assert not (tmp_path / "x.urdf").exists()


@pytest.fixture(scope="module")
def talos_library(tmp_path_factory, talos):
    """A one-gait Talos library at 0.15 m/s with the description's own options (~40 s)."""
    path = tmp_path_factory.mktemp("talos") / "talos.json"
    options = load_options(base=talos.gait_options)
    results = build_library(new_library(talos, options), [0.15], path)
    assert results[0]["status"] == "solved", results[0]["line"]
    return path


def test_talos_gait_passes_both_checkers(talos_library):
    """exotools' own checker always; the independent shared one when it is beside the repo."""
    library = GaitLibrary.load(talos_library)
    checks = check_library(library)
    assert all(c.ok for c in checks), [c.line() for c in checks]
    if SHARED_CHECKER.exists():
        out = subprocess.run(
            [sys.executable, str(SHARED_CHECKER), str(talos_library)],
            capture_output=True,
            text=True,
        )
        assert out.returncode == 0, out.stdout + out.stderr
    assert library.model["robot"] == "talos"
    # the step respects the description's gait options: at least the hip width apart
    assert library.options["swing"]["min_lateral_gap_m"] == 0.18


def test_talos_walks_with_the_adaptive_regulator(talos_library, tmp_path):
    """A short closed-loop run on the InEKF estimate, the paper's controller (the default
    `paper` profile: Talos's gains file adds no term); the 50 s walks are in docs/robots.md. A
    gains file that adds the torso term is refused under that profile by name."""
    torso = tmp_path / "torso.toml"
    torso.write_text("[balance]\ntorso_gain = 1.5\n")
    paper = run_exotools(
        "simulate", "--robot", str(TALOS_FILE), "--library", str(talos_library),
        "--velocity", "0.15", "--duration", "1", "--gains", str(torso),
        "--out", str(tmp_path / "run"),
    )  # fmt: skip
    assert paper.returncode == 2 and "torso_gain" in paper.stderr and "extended" in paper.stderr
    out = run_exotools(
        "simulate", "--robot", str(TALOS_FILE), "--library", str(talos_library),
        "--velocity", "0.15", "--duration", "5", "--regulator", "adaptive",
        "--out", str(tmp_path / "run"),
    )  # fmt: skip
    assert out.returncode == 0, out.stderr
    assert "did not fall" in out.stdout, out.stdout
    error = float(re.search(r"error ([-+][0-9.]+)", out.stdout).group(1))
    assert abs(error) < 0.05


def test_a_robot_library_needs_its_description(talos_library, tmp_path, urdf):
    out = run_exotools(
        "simulate", "--library", str(talos_library), "--velocity", "0.15", "--duration", "1",
        "--out", str(tmp_path / "run"),
    )  # fmt: skip
    assert out.returncode == 2 and "--robot" in out.stderr
    other = tmp_path / "other.toml"
    other.write_text(TALOS_TEXT.replace("width_m = 0.13", "width_m = 0.12"))
    out = run_exotools(
        "simulate", "--robot", str(other), "--library", str(talos_library),
        "--velocity", "0.15", "--duration", "1", "--out", str(tmp_path / "run"),
    )  # fmt: skip
    assert out.returncode == 2 and "not built from" in out.stderr
    assert not (tmp_path / "run").exists()


def test_the_gains_come_from_the_description_whose_hash_the_library_records(talos_library):
    """Choosing a robot's gains compares the description's hash with the library's record
    (no URDF is rebuilt); a robot library that records no hash is one error that says to
    build it again."""
    from exotools.simulation.scenario import run_gains

    library = GaitLibrary.load(talos_library)
    desc = load_robot_description(TALOS_FILE)
    assert library.model["robot_sha256"] == desc.sha256
    assert run_gains(library, str(TALOS_FILE), None) == desc.gains_file
    del library.model["robot_sha256"]
    with pytest.raises(ExotoolsError, match="build it again"):
        run_gains(library, str(TALOS_FILE), None)


def test_a_study_runs_on_the_robot(talos_library, tmp_path):
    """`study run --library --robot` points any study at a robot's library, with its gains."""
    study = tmp_path / "talos.toml"
    study.write_text(
        '[study]\nname = "talos"\nduration_s = 1.0\nprofile = "extended"\n'
        "[grid]\nvelocity = [0.15]\n"
        'regulator = ["adaptive"]\n'
    )
    out = run_exotools(
        "study", "run", str(study), "--library", str(talos_library), "--robot", str(TALOS_FILE),
        "--out", str(tmp_path / "out"),
    )  # fmt: skip
    assert out.returncode == 0, out.stderr
    records = json.loads((tmp_path / "out" / "results.json").read_text())
    assert [r["ok"] for r in records] == [True], records
    # recorded relative to the working directory, as the study's other paths
    assert records[0]["case"]["robot"] == os.path.relpath(TALOS_FILE)
    assert not records[0]["summary"]["fell"]


def test_a_fifo_urdf_is_named_as_not_a_regular_file(tmp_path):
    """A FIFO given as the robot's URDF was reported as "no such file"."""
    fifo = tmp_path / "robot.urdf"
    os.mkfifo(fifo)
    text = re.sub(r'(?m)^urdf = ".*"$', f'urdf = "{fifo}"', TALOS_TEXT, count=1)
    with pytest.raises(ExotoolsError, match="is not a regular file"):
        load_robot_description(_write(tmp_path, text))


ROMEO_FILE = TALOS_FILE.with_name("romeo.toml")
#: a coarse grid, as the robust library's test solves on
COARSE = {"transcription.knots_single_support": 6, "transcription.knots_double_support": 4}


@pytest.fixture(scope="module")
def romeo_library(tmp_path_factory):
    """A coarse one-gait library of the second biped, Romeo, at 0.1 m/s, on its description's
    own options and requirements."""
    from exotools.model.selection import robot

    romeo = robot(ROMEO_FILE)
    path = tmp_path_factory.mktemp("romeo") / "romeo.json"
    options = load_options(base=romeo.gait_options, overrides=COARSE)
    results = build_library(new_library(romeo, options), [0.1], path)
    assert results[0]["status"] == "solved", results[0]["line"]
    return path


def test_a_second_biped_builds_on_its_own_requirements_and_walks(romeo_library, tmp_path):
    """Romeo, through the same commands as Talos: its gait passes the checker, carries its own
    requirements (not the exoskeleton's), and walks 3 s from its orbit on its rigid model."""
    library = GaitLibrary.load(romeo_library)
    checks = check_library(library)
    assert all(c.ok for c in checks), [c.line() for c in checks]
    own = load_options(ROMEO_FILE.with_name("romeo_requirements.toml"))
    for section, key in (
        ("contact", "zmp_margin_m"),
        ("transcription", "double_support_duration_s"),
    ):
        assert library.options[section][key] == own[section][key]
    assert library.options["contact"]["zmp_margin_m"] != load_options()["contact"]["zmp_margin_m"]
    out = run_exotools(
        "simulate", "--robot", str(ROMEO_FILE), "--library", str(romeo_library),
        "--velocity", "0.1", "--start", "orbit", "--duration", "3", "--regulator", "lateral",
        "--out", str(tmp_path / "run"),
    )  # fmt: skip
    assert out.returncode == 0 and "did not fall" in out.stdout, out.stdout + out.stderr
    # beside the paper's controller, the one addition its description names
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["profile"] == "paper" and summary["additions"] == ["reference carry-over"]
    assert summary["ran_with"]["gains"]["scheduling"]["carry_over_tau"] == 0.6
    assert summary["ran_with"]["gains"]["balance"]["torso_gain"] == 0.0
