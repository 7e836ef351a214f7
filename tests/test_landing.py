"""The device's landing measured (exotools.landing.measures, exotools.landing.probe), and the gait's
weight transfer planned (gait_opt's even transfer)."""

from __future__ import annotations

import numpy as np
import pytest

from exotools.landing.measures import (
    EDGE_TILT_RAD,
    edge_share,
    landings,
    settle_time,
    sole_tilts,
    sole_up_vectors,
    stance_edges,
    unloaded_share,
)
from exotools.landing.probe import ground_landing
from exotools.simulation.plant_config import load_plant
from gait_opt.options import load_options
from tests.conftest import run_exotools

W = 1000.0


def _synthetic_step(bounce: bool):
    """1 ms samples of a left single support (right swinging) 0-1 s, a double support 1-1.5 s
    and a right single support after: the right sole touches at 0.9 s, bounces off 0.92-0.97 s
    when asked, and carries half the weight from 1.2 s."""
    t = np.round(np.arange(0.0, 2.0, 1e-3), 6)
    phase = np.zeros((len(t), 5))
    ss1, ds = t < 1.0, (t >= 1.0) & (t < 1.5)
    phase[ss1, 0], phase[ds, 0], phase[t >= 1.5, 0] = 0, 1, 2
    phase[ss1, 1] = t[ss1] / 1.0
    phase[ds, 1] = (t[ds] - 1.0) / 0.5
    phase[ss1, 3], phase[t >= 1.5, 3] = -1, 1  # right swings, then left swings
    phase[:, 4] = 1.0
    right = np.where(t >= 0.9, 0.1 * W, 0.0)
    right = np.where(t >= 1.2, 0.6 * W, right)
    right = np.where(t >= 1.5, W, right)
    if bounce:
        right[(t >= 0.92) & (t < 0.97)] = 0.0
    left = W - right
    return t, phase, np.column_stack([left, right])


@pytest.mark.parametrize("bounce", [False, True])
def test_landing_times_from_first_touch(bounce):
    t, phase, force = _synthetic_step(bounce)
    (step,) = landings(t, phase, force, W)
    assert step.first_touch_time == pytest.approx(0.9)
    assert step.first_touch_tau == pytest.approx(0.9)
    # settled: the last time the sole came back onto the ground
    assert step.settle_s == pytest.approx(0.07 if bounce else 0.0, abs=1.5e-3)
    assert step.half_weight_s == pytest.approx(0.3, abs=1.5e-3)
    assert step.double_support_s == pytest.approx(0.5, abs=2e-3)


def test_a_sole_that_never_carries_half_the_weight_is_reported():
    t, phase, force = _synthetic_step(False)
    force[:, 1] = np.minimum(force[:, 1], 0.3 * W)
    (step,) = landings(t, phase, force, W)
    assert np.isnan(step.half_weight_s)


def test_unloaded_and_edge_shares():
    t, phase, force = _synthetic_step(False)
    # the double support's 1-1.2 s has the right sole at 10 %, above the 2 % floor
    assert unloaded_share(phase, force, W) == 0.0
    force[(t >= 1.0) & (t < 1.1), 1] = 0.0
    assert unloaded_share(phase, force, W) == pytest.approx(0.2, abs=0.01)
    tilt = np.zeros((len(t), 2))
    ss = phase[:, 3] != 0
    # the stance sole (left in the first single support) tilted for its first 0.25 s
    tilt[t < 0.25, 0] = 2 * EDGE_TILT_RAD
    tilt[:, 1] = 2 * EDGE_TILT_RAD * (t < 1.0)  # the swinging right sole: does not count
    assert edge_share(phase, tilt) == pytest.approx(0.25 / np.mean(ss) / len(t) * 1000, rel=0.02)


def test_stance_edges_name_the_edge_each_stance_sole_rocks_on():
    """Two free soles on a Drake plant, posed by rotations: the left stance sole rolled by
    +1 degree (its +y, outer side up) rests on its inner edge, then pitched toe-down; the right
    stance sole rolled by +1 degree (its inner side up) rests on its outer edge."""
    from pydrake.math import RigidTransform, RotationMatrix
    from pydrake.multibody.plant import MultibodyPlant
    from pydrake.multibody.tree import SpatialInertia

    plant = MultibodyPlant(0.0)
    bodies = {
        side: plant.AddRigidBody(side, SpatialInertia.SolidBoxWithMass(1.0, 0.2, 0.1, 0.05))
        for side in ("left", "right")
    }
    plant.Finalize()
    context = plant.CreateDefaultContext()
    t, phase, _ = _synthetic_step(False)
    roll, pitch = (
        RotationMatrix.MakeXRotation(np.deg2rad(1)),
        RotationMatrix.MakeYRotation(np.deg2rad(1)),
    )
    states = []
    for time in t:
        left = roll if time < 0.5 else pitch if time < 1.0 else RotationMatrix()
        right = roll if time >= 1.5 else RotationMatrix()
        plant.SetFreeBodyPose(context, bodies["left"], RigidTransform(left))
        plant.SetFreeBodyPose(context, bodies["right"], RigidTransform(right))
        states.append(plant.GetPositions(context).copy())
    up = sole_up_vectors(plant, bodies, np.array(states))
    assert sole_tilts(up)[0] == pytest.approx([np.deg2rad(1), 0.0], abs=1e-9)
    edges = stance_edges(phase, up)
    ss = np.sum(phase[:, 3] != 0)
    assert edges["inner"] == pytest.approx(500 / ss, abs=1e-9)
    assert edges["toe"] == pytest.approx(500 / ss, abs=1e-9)
    assert edges["outer"] == pytest.approx(500 / ss, abs=1e-9)  # the right stance, 1.5-2 s
    assert edges["heel"] == 0.0


def test_settle_time_is_the_last_exit_from_the_band():
    t = np.arange(0.0, 1.0, 1e-3)
    force = np.where(t < 0.1, 0.0, 1.0)
    force[(t >= 0.1) & (t < 0.3)] = 1.5  # overshoot until 0.3 s
    settle, peak = settle_time(t, force, 1.0)
    assert settle == pytest.approx(0.2, abs=1.5e-3)
    assert peak == pytest.approx(1.5)
    # still outside the band at the end: not settled
    assert np.isnan(settle_time(t, np.where(t < 0.1, 0.0, 2.0), 1.0)[0])


def test_ground_takes_a_landing_weight_like_its_spring_damper():
    """A block on four corner points of the device's ground: it ends carrying its weight, and
    takes it in about the 5 % settling time of its damped vertical mode (4 points in
    parallel: k = 4 k_point, c = 4 c_point)."""
    plant = load_plant("device")
    mass = 135.0
    result = ground_landing(plant, mass, 0.1375, 0.0595, 0.7, 0.05)
    k = 4 * plant.contact.stiffness_n_m
    c = 4 * plant.contact.damping_n_s_m
    omega = np.sqrt(k / mass)
    zeta = c / (2 * np.sqrt(k * mass))
    predicted = -np.log(0.05) / (zeta * omega)  # the envelope's time to 5 %
    assert 0.5 * predicted < result["settle_s"] < 1.5 * predicted
    # it bounces (an underdamped ground), but it never pulls: the peak is above the weight
    assert result["peak_over_weight"] > 1.1
    rigid = ground_landing(
        load_plant("device", {"contact": {"damping_n_s_m": 2.0e4}}), mass, 0.1375, 0.0595, 0.7, 0.05
    )
    assert rigid["settle_s"] < result["settle_s"]  # more damping settles sooner


def test_the_double_support_hands_the_weight_over_evenly(library):
    """Each double-support knot's leading-sole share is within the band of the even ramp, and
    the double support is at least the options' lower bound."""
    options = load_options()
    lo = options["transcription"]["double_support_duration_s"][0]
    gait = library.gaits[0]
    for d, lifting in ((1, "left"), (3, "right")):
        dom = gait.domains[d]
        assert dom.duration >= lo - 1e-6
        leading = "right" if lifting == "left" else "left"
        lead = np.asarray(dom.knots["wrench"][leading])[:, 2]
        trail = np.asarray(dom.knots["wrench"][lifting])[:, 2]
        n = len(lead)
        band = options["contact"]["transfer_band_intervals"] / (n - 1)
        share = lead / (lead + trail)
        ramp = np.arange(n) / (n - 1)
        assert np.all(np.abs(share - ramp) <= band + 1e-5), share


def test_landing_command_rejects_bad_input_before_any_walk(tmp_path, library_file):
    """A speed the library lacks, a NaN duration, a file that is no landing record, a bad model
    variant or push: one line, exit 2, nothing written."""
    out = tmp_path / "landing"
    not_landing = tmp_path / "other.json"
    not_landing.write_text('{"format": "exotools.gait_library"}')
    landing_lookalike = tmp_path / "lookalike.json"
    landing_lookalike.write_text(
        '{"format": "exotools.landing", "library": "x", "walks": [{"velocity": 0.15, '
        '"trace": {"t": [0, 1], "domain": [0]}}]}'
    )
    for flags, says in (
        (["--velocities", "0.3"], "0.3"),
        (["--duration", "nan"], "--duration"),
        (["--beside", str(not_landing)], "not a landing results file"),
        (["--pelvis-mass-delta", "nan"], "pelvis_mass_delta_kg must be finite"),
        (["--push", "30:0.1"], "malformed push"),
        (["--push", "99:0.1:400"], "starts at or after the run's end"),
        # the inputs a careless user gave: each exited 0, or with a traceback, or named
        # another flag
        (["--seeds", "-1"], "--seeds must be integers in [0, 2^32)"),
        (["--seeds", str(2**40)], "--seeds must be integers in [0, 2^32)"),
        (["--jobs", "0"], "--jobs must be in [1, 64]"),
        (["--velocities", "0.15", "--figure-velocity", "0.33"], "--figure-velocity 0.33"),
        (["--beside", str(landing_lookalike)], "not a landing results file"),
    ):
        bad = run_exotools("gait", "landing", str(library_file), *flags, "--out", str(out))
        assert bad.returncode == 2 and says in bad.stderr, bad.stderr
        assert not out.exists()


def test_an_impact_spike_is_not_carrying_the_weight():
    """The damper's force at the touchdown speed can exceed half the weight for a few
    milliseconds; half the weight counts once it is held."""
    t, phase, force = _synthetic_step(False)
    spike = (t >= 0.9) & (t < 0.905)
    force[spike, 1] = 0.9 * W
    (step,) = landings(t, phase, force, W)
    assert step.half_weight_s == pytest.approx(0.3, abs=1.5e-3)


def _walks(*rows, start="orbit") -> dict:
    """A landing record of walks (fell_at_s, settle_s_p95, frontal CoP shift p95)."""
    walks = [
        {"velocity": 0.1, "seed": i, "fell_at_s": fell, "settle_s_p95": settle,
         "cop_shift_p95": {"sagittal_m": 0.0, "frontal_m": shift}}
        for i, (fell, settle, shift) in enumerate(rows)
    ]  # fmt: skip
    return {"format": "exotools.landing", "library": "x", "start": start, "walks": walks}


def test_requirements_follow_their_rules_on_the_walks_that_walked():
    """Twice the longest settle rounded up to 0.05 s, the median sideways CoP shift rounded to
    5 mm, even transfer when a sole bounces; a fallen walk does not count."""
    from exotools.landing.requirements import derive_requirements

    record = _walks((None, 0.201, 0.0412), (None, 0.12, 0.0448), (None, 0.05, 0.049),
                    (7.0, 0.9, 0.2))  # fmt: skip
    got = {r.key: r.value for r in derive_requirements(record, 0.6)}
    assert got == {"double_support_duration_s": (0.45, 0.6), "zmp_margin_m": 0.045,
                   "even_transfer": True}  # fmt: skip
    # exactly on a step stays there; an upper bound below the derived lower one is raised
    got = {r.key: r.value for r in derive_requirements(_walks((None, 0.25, 0.0)), 0.4)}
    assert got == {"double_support_duration_s": (0.5, 0.5), "zmp_margin_m": 0.0,
                   "even_transfer": True}  # fmt: skip
    got = {r.key: r.value for r in derive_requirements(_walks((None, 0.0, 0.0)), 0.4)}
    assert got["even_transfer"] is False


def test_a_library_meets_the_requirements_its_options_already_hold():
    """Lower bounds and margins at or under the library's own are met; above them, or an even
    transfer it lacks, each is named."""
    from exotools.landing.requirements import derive_requirements, unmet

    found = derive_requirements(_walks((None, 0.201, 0.0412), (None, 0.12, 0.0448)), 0.6)
    built = {
        "transcription": {"double_support_duration_s": [0.45, 0.6]},
        "contact": {"zmp_margin_m": 0.05, "even_transfer": True},
    }
    assert unmet(found, built) == []
    built["transcription"]["double_support_duration_s"] = [0.4, 0.6]
    built["contact"] = {"zmp_margin_m": 0.04, "even_transfer": False}
    assert unmet(found, built) == [
        "a double support of at least 0.45 s (built with 0.4)",
        "a CoP margin of 0.045 m (built with 0.04)",
        "the even weight transfer (built without it)",
    ]


@pytest.mark.parametrize(
    "record,says",
    [
        (_walks((None, 0.2, 0.04), start="rest"), "from the orbit"),
        (_walks((3.0, 0.2, 0.04)), "no walk of the landing record walked"),
        (_walks((None, float("nan"), 0.04)), "settle_s_p95 must be a finite number"),
        (_walks((None, 0.2, None)), "cop_shift_p95.frontal_m must be a finite number"),
    ],
)
def test_requirements_refuse_what_the_rules_cannot_read(record, says):
    from exotools.errors import ExotoolsError
    from exotools.landing.requirements import derive_requirements

    with pytest.raises(ExotoolsError, match=says):
        derive_requirements(record, 0.6)


def test_the_requirements_command_writes_an_options_file_the_build_reads(tmp_path, library_file):
    """From a landing record of a library to a gait options file that load_options takes; a
    record whose library has changed, or no record at all, is one error and writes nothing."""
    import json

    from exotools.gait.library import GaitLibrary

    library = GaitLibrary.load(library_file)
    record = _walks((None, 0.201, 0.0612), (None, 0.12, 0.0648))
    record |= {"library": str(library_file), "library_content_sha256": library.content_sha256()}
    path = tmp_path / "landing.json"
    path.write_text(json.dumps(record))
    out = tmp_path / "req.toml"
    done = run_exotools("gait", "requirements", str(path), "-o", str(out))
    assert done.returncode == 0, done.stderr
    options = load_options(out)
    upper = library.options["transcription"]["double_support_duration_s"][1]
    assert options["transcription"]["double_support_duration_s"] == [0.45, max(upper, 0.45)]
    assert options["contact"]["zmp_margin_m"] == 0.065 and "0.201 s" in out.read_text()
    # the library was built with a margin below 0.065 m and a double support of 0.45 s or more
    built = library.options["contact"]["zmp_margin_m"]
    assert f"does not meet them: it lacks a CoP margin of 0.065 m (built with {built:g})" in (
        done.stdout
    )
    out.unlink()
    path.write_text(json.dumps(record | {"library_content_sha256": "0" * 64}))
    bad = run_exotools("gait", "requirements", str(path), "-o", str(out))
    assert bad.returncode != 0 and "run gait landing again" in bad.stderr and not out.exists()
    # the library the record walked, moved: given by --library, its hash checked
    moved = tmp_path / "moved.json"
    moved.write_bytes(library_file.read_bytes())
    path.write_text(json.dumps(record | {"library": str(tmp_path / "gone.json")}))
    again = run_exotools("gait", "requirements", str(path), "--library", str(moved), "-o", str(out))
    assert again.returncode == 0 and f"{moved} does not meet them" in again.stdout, again.stderr
    path.write_text('{"format": "exotools.gait_library"}')
    bad = run_exotools("gait", "requirements", str(path), "-o", str(out))
    assert bad.returncode != 0 and "not a landing results file" in bad.stderr
