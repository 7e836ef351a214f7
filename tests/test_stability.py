"""exotools.stability: return-map multipliers against answers known in closed form."""

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest
from scipy.linalg import expm

from controllers.foot_placement import SECTION_MEMORY
from exotools.errors import ExotoolsError
from exotools.stability.reference_maps import LinearFlowMap, RimlessWheelMap
from exotools.stability.return_map import ReturnFellError, linearize
from tests.conftest import run_exotools

REPO = Path(__file__).resolve().parents[1]


def test_rimless_wheel_multiplier_is_cos2_2alpha_to_the_claimed_accuracy():
    wheel = RimlessWheelMap()
    # start off the fixed point: the Newton step must find it
    result = linearize(
        wheel,
        np.array([1.1 * wheel.fixed_point]),
        (3e-2, 1e-2, 3e-3, 1e-3, 3e-4),
        newton_iterations=5,
    )
    assert result.fixed_point[0] == pytest.approx(wheel.fixed_point, rel=1e-6)
    assert result.residual < 1e-8
    assert result.accuracy is not None and result.accuracy < 1e-4
    assert abs(result.largest_modulus - wheel.multiplier) <= result.accuracy
    assert wheel.multiplier == pytest.approx(0.5)  # α = π/8: a value to check the formula by


def test_linear_flow_multipliers_are_the_monodromy_eigenvalues():
    A = np.array([[-0.3, 2.0, 0.0], [-2.0, -0.3, 0.0], [0.0, 0.0, 0.4]])
    period = 1.3
    flow = LinearFlowMap(A, period)
    result = linearize(flow, np.zeros(3), (1e-1, 1e-2), newton_iterations=0)
    np.testing.assert_allclose(result.jacobian, expm(A * period), atol=1e-7)
    expected = np.linalg.eigvals(expm(A * period))
    expected = expected[np.argsort(-np.abs(expected))]
    np.testing.assert_allclose(result.multipliers, expected, atol=1e-7)
    assert result.largest_modulus == pytest.approx(np.exp(0.4 * period), rel=1e-7)  # unstable


def test_linearize_refuses_bad_perturbations_and_failed_returns():
    flow = LinearFlowMap(-np.eye(2), 1.0)
    with pytest.raises(ExotoolsError, match="largest first"):
        linearize(flow, np.zeros(2), (1e-3, 1e-2))
    with pytest.raises(ExotoolsError, match="positive"):
        linearize(flow, np.zeros(2), (float("nan"),))
    # a failed return from the starting point, with or without Newton steps: the loop has no
    # orbit there, which `exotools gait stability` records as a fall
    for newton in (0, 1):
        with pytest.raises(ReturnFellError, match="NaN"):
            linearize(
                lambda s: np.full_like(s, np.nan), np.zeros(2), (1e-3,), newton_iterations=newton
            )


def test_a_size_whose_returns_fail_leaves_the_check():
    flow = LinearFlowMap(np.diag([-0.5, -1.0]), 1.0)

    def falls_when_far(states):  # returns beyond 0.05 from the fixed point "fall"
        images = flow(states)
        images[np.max(np.abs(states), axis=1) > 0.05] = np.nan
        return images

    result = linearize(falls_when_far, np.zeros(2), (1e-1, 1e-2, 1e-3), newton_iterations=0)
    assert result.dropped == (1e-1,)
    assert [c.perturbation for c in result.checks] == [1e-2, 1e-3]
    assert result.largest_modulus == pytest.approx(np.exp(-0.5), rel=1e-7)


# ---------------------------------------------------------------- the walking loop's section
@pytest.fixture(scope="module")
def walking_map(library_file):
    """The test library's gait on the rigid plant with the lateral regulator, one stride
    after its first section (rigid: the device does not walk the paper's 0.15 m/s gait)."""
    from exotools.stability.walking_map import WalkingMap, WalkingMapSpec

    spec = WalkingMapSpec(
        str(library_file), 0.15, plant="rigid", regulator="lateral", warmup_strides=1
    )
    return WalkingMap(spec)


def test_a_stride_from_the_stored_section_continues_the_simulation(walking_map, library_file):
    from exotools.stability.walking_map import WalkingMap

    z0 = walking_map.reduced()
    z1 = walking_map.stride(z0)
    continued = WalkingMap(dataclasses.replace(walking_map.spec, warmup_strides=2))
    np.testing.assert_allclose(z1, continued.reduced(), atol=1e-9)
    # the regulator's memory is part of the state: moving it moves the next stride
    names = walking_map.coordinate_names
    memory = SECTION_MEMORY["step"]  # the default velocity measure's
    assert names[-len(memory) :] == [f"regulator_{m}" for m in memory]
    k = names.index("regulator_held_left_y")
    nudged = z0.copy()
    nudged[k] += 0.01
    assert np.max(np.abs(walking_map.stride(nudged) - z1)) > 1e-4


def test_the_reduced_state_ignores_where_the_robot_stands_on_the_floor(walking_map):
    z0 = walking_map.reduced()
    here = walking_map.stride(z0)
    elsewhere = walking_map.stride(z0, floor=(1.3, -0.4, 0.5))
    np.testing.assert_allclose(elsewhere, here, atol=1e-6)


# ---------------------------------------------------------------- records, CLI, figure
def _record(**changes) -> dict:
    record = {
        "loop": {
            "plant": "device",
            "plant_overrides": {},
            "profile": "paper",
            "regulator": "none",
            "estimator": "ground-truth",
            "time_step_s": 0.001,
        },
        "section": "mid double support after left touchdown",
        "commit": "abc1234",
        "status": "periodic",
        "coordinates": 2,
        "multipliers": [[0.3, 0.4], [0.1, 0.0]],
        "largest_modulus": 0.5,
        "accuracy": 0.01,
        "perturbation": 0.003,
        "residual": 1e-9,
        "dropped_perturbations": [],
        "decay": {"coordinate": "pelvis_vx", "kick": 0.05, "deviations": [0.05, 0.02]},
    }
    record.update(changes)
    return record


def test_stability_records_are_checked_on_read(library_file, tmp_path):
    from exotools.gait.library import GaitLibrary
    from exotools.gait.library_file import GaitLibraryError
    from exotools.gait.stability_record import check_record

    check_record(_record())
    check_record({**_record(), "status": "falls", "fell_at_s": 3.6})
    check_record(_record(status="wanders", residual=0.12, wander=0.3))
    for bad, message in (
        (_record(status="wanders", residual=0.12), "'wander'"),
        (_record(status="wanders", residual=1e-9, wander=0.3), "else it settled"),
        (_record(largest_modulus=0.4), "largest multiplier"),
        (_record(multipliers=[[float("nan"), 0.0], [0.1, 0.0]]), "finite"),
        (_record(coordinates=3), "one \\[re, im\\] per coordinate"),
        (_record(status="maybe"), "status"),
        (_record(loop={"plant": "device"}), "loop"),
        (_record(decay={"kick": 0.05}), "decay"),
        # what gait plot --stability and stability.publish divided by, or iterated over
        (
            _record(decay={"coordinate": "pelvis_vx", "kick": 0.05, "deviations": [0.0, 0.02]}),
            "kick's size",
        ),
        (_record(loop={**_record()["loop"], "plant_overrides": {"contact": 5}}), "plant_overrides"),
        (
            _record(loop={**_record()["loop"], "plant_overrides": {"contact": None}}),
            "plant_overrides",
        ),
        (_record(plant_sha256="device"), "SHA-256"),
    ):
        with pytest.raises(ExotoolsError, match=message):
            check_record(bad)
    library = GaitLibrary.load(library_file)
    library.gaits[0].stability = [_record()]
    path = library.save(tmp_path / "with_record.json")
    assert GaitLibrary.load(path).gaits[0].stability == [_record()]
    library.gaits[0].stability = [_record(largest_modulus=2.0)]
    library.save(path)
    with pytest.raises(GaitLibraryError, match=r"gaits\[0\]\.stability\[0\]"):
        GaitLibrary.load(path)


def test_gait_stability_command_stores_check_prints_and_plots(tmp_path):
    from exotools.gait.library import GaitLibrary
    from exotools.gait.stability_record import SETTLED_RESIDUAL
    from exotools.stability.publish import write_stability_folder

    out = tmp_path / "library.json"
    # the device does not walk the 0.15 m/s gait of the library before the gaits that carry its
    # landing (a 0.16 s double support, results/landing_before): it falls while warming up
    before = json.loads((REPO / "results" / "landing_before" / "library.json").read_text())
    before["gaits"] = [g for g in before["gaits"] if g["velocity"] == 0.15]
    short_double_support = tmp_path / "before.json"
    short_double_support.write_text(json.dumps(before))
    done = run_exotools(
        "gait", "stability", str(short_double_support), "--plant", "device", "-o", str(out)
    )
    assert done.returncode == 0, done.stderr
    assert "fallen by" in done.stdout + done.stderr
    # the rigid plant walks it: a periodic record beside the device's, in the same file (one
    # size, no warm-up and a 2 ms step, to keep the test short)
    short = ["--warmup-strides", "0", "--newton-iterations", "0", "--perturbations", "3e-3"]
    short += ["--time-step", "0.002"]
    done = run_exotools("gait", "stability", str(out), "--plant", "rigid", *short, "--jobs", "2")
    assert done.returncode == 0, done.stderr
    assert "<- kept" in done.stdout  # the convergence check, printed
    records = GaitLibrary.load(out).gaits[0].stability
    assert [r["loop"]["plant"] for r in records] == ["device", "rigid"]
    periodic = records[1]
    assert records[0]["status"] == "falls"
    # "periodic" only when it settled; else "wanders", with the spread of its iterates
    wanders = periodic["residual"] > SETTLED_RESIDUAL
    assert periodic["status"] == ("wanders" if wanders else "periodic")
    assert ("wander" in periodic) == wanders
    # each record names its plant by content too: the device's and the rigid plant's differ
    from exotools.stability.analysis import plant_sha256

    assert [r["plant_sha256"] for r in records] == [
        plant_sha256(p, {}) for p in ("device", "rigid")
    ]
    assert periodic["coordinates"] == 3 + 12 + 6 + 12 == len(periodic["multipliers"])
    assert periodic["perturbation"] == 3e-3
    assert len(periodic["decay"]["deviations"]) == 6  # the kick, then five strides
    # without a warm-up the loop is not yet on its orbit: the record and the line say which
    line = next(x for x in done.stdout.splitlines() if "rigid" in x)
    assert ("WANDERS" in line) == wanders
    check = run_exotools("gait", "check", str(out))
    assert check.stdout.count("stability:") == 2
    plot = run_exotools("gait", "plot", str(out), "--stability", "-o", str(tmp_path / "s.png"))
    assert plot.returncode == 0 and (tmp_path / "s.png").stat().st_size > 10_000
    folder = write_stability_folder(str(out), tmp_path / "published")
    page = (folder / "stability.md").read_text()
    assert "fallen by" in page and "Not swept: the library has no gait at 0.1 m/s" in page
    assert abs(json.loads((folder / "stability.json").read_text())["validation"]["error"]) < 1e-4
    # the published library is the records' own: checked, it prints the same two records
    assert (
        run_exotools("gait", "check", str(folder / "library.json")).stdout.count("stability:") == 2
    )
    # a bad request is one line, and nothing is written
    bad = run_exotools("gait", "stability", str(out), "--regulator", "adaptive")
    assert bad.returncode == 2 and "invalid choice" in bad.stderr
    bad = run_exotools("gait", "stability", str(out), "--perturbations", "1e-3,1e-2")
    assert bad.returncode != 0 and "largest first" in bad.stderr
    bad = run_exotools("gait", "stability", str(out), "--perturbations", "1e-300")
    assert bad.returncode == 2 and "--perturbations must be in [1e-08, 1)" in bad.stderr


def _store_records(library_file: str, regulator: str, count: int) -> None:
    """A `gait stability` process's stores: `count` records of one loop, one per gait."""
    from exotools.cli.gait_stability_cmd import _store
    from exotools.gait.library import GaitLibrary

    library = GaitLibrary.load(library_file)
    for k in range(count):
        velocity = library.velocities[k % len(library.velocities)]
        loop = {**_record()["loop"], "regulator": regulator}
        _store(library, Path(library_file), velocity, _record(loop=loop, commit=f"c{k}"))


def test_an_older_unsettled_periodic_record_reads_as_wandering():
    """Files written before the "wanders" status call an unsettled loop "periodic": its
    residual decides how it is shown."""
    from exotools.gait.stability_record import check_record, orbit_status

    old = _record(residual=0.12)
    check_record(old)  # still loads
    assert orbit_status(old) == "wanders"
    assert orbit_status(_record()) == "periodic"
    assert orbit_status({**_record(), "status": "falls", "fell_at_s": 3.6}) == "falls"


def test_two_stability_runs_on_one_library_keep_both_records(library_file, tmp_path):
    """Two `gait stability` runs on one library (regulators none and lateral): each saved the
    copy it read at its start, so the second's records were lost. A store now re-reads the
    file under its lock."""
    import multiprocessing as mp
    import shutil

    from exotools.gait.library import GaitLibrary

    path = tmp_path / "lib.json"
    shutil.copy(library_file, path)
    context = mp.get_context("spawn")
    workers = [
        context.Process(target=_store_records, args=(str(path), regulator, 6))
        for regulator in ("none", "lateral")
    ]
    for w in workers:
        w.start()
    for w in workers:
        w.join(120)
        assert w.exitcode == 0
    library = GaitLibrary.load(path)
    stored = {(g.velocity, r["loop"]["regulator"]) for g in library.gaits for r in g.stability}
    expected = {
        (library.velocities[k % len(library.velocities)], regulator)
        for k in range(6)
        for regulator in ("none", "lateral")
    }
    assert stored == expected


def test_the_stability_publish_step_fails_in_one_line(tmp_path):
    """`python -m exotools.stability.publish`, the last step of `make stability`, printed a
    traceback ending in the one-line error; it is now the line alone, exit status 2."""
    import subprocess
    import sys

    result = subprocess.run(
        [sys.executable, "-m", "exotools.stability.publish", str(tmp_path / "none.json"),
         str(tmp_path / "out")],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert result.returncode == 2 and "Traceback" not in result.stderr, result.stderr
    assert result.stderr.strip().count("\n") == 0 and "does not exist" in result.stderr
