"""The gait library file: format, validation, interpolation, and the CLI around it."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from exotools.gait.check import check_library
from exotools.gait.gait_types import Domain, Gait
from exotools.gait.library import GaitLibrary, VelocityClampedWarning
from exotools.gait.library_file import GaitLibraryError
from exotools.gait.retiming import Retimer
from exotools.model.selection import exoskeleton
from gait_opt.library_build import new_library, parse_velocities
from gait_opt.options import load_options
from tests.conftest import COMMITTED_LIBRARY, run_exotools

SHARED_CHECKER = Path(__file__).resolve().parents[2] / "shared" / "tools" / "check_gait_library.py"
COARSE_TOML = """
[transcription]
knots_single_support = 5
knots_double_support = 3
"""


def _synthetic_gait(velocity: float, scale: float) -> Gait:
    domains = []
    for name, stance in (
        ("left_single_support", ("left",)),
        ("double_support", ("left", "right")),
        ("right_single_support", ("right",)),
        ("double_support", ("left", "right")),
    ):
        knots = {
            "t": np.linspace(0, 1, 3),
            "q": np.tile(np.r_[np.zeros(6), 1.0, np.zeros(12)], (3, 1)),  # unit quaternions
            "v": np.zeros((3, 18)),
            "a": np.zeros((3, 18)),
            "u": np.zeros((3, 12)),
            "wrench": {s: np.zeros((3, 6)) for s in stance},
        }
        domains.append(Domain(name, stance, 0.5 * scale, np.full((12, 4), scale), knots))
    return Gait(velocity, 2.0 * scale, 0.1, {}, domains)


@pytest.fixture(scope="module")
def library(spec):
    lib = new_library(exoskeleton(spec), load_options())
    lib.add(_synthetic_gait(0.2, 2.0))
    lib.add(_synthetic_gait(0.1, 1.0))
    return lib


def test_at_gives_stored_gaits_and_refuses_or_clamps_outside(library):
    assert library.velocities == [0.1, 0.2]
    gaits = Retimer(library)
    assert gaits.gait_at(0.2) is library.gaits[1]
    assert gaits.at(0.1).domains[0].duration == pytest.approx(0.5)
    with pytest.raises(GaitLibraryError, match="outside the library's range"):
        gaits.at(0.3)
    with pytest.raises(GaitLibraryError, match="not a finite number"):
        gaits.at(float("nan"))
    with pytest.warns(VelocityClampedWarning, match="walking at 0.2 m/s"):
        assert gaits.at(0.3, clamp=True).domains[0].duration == pytest.approx(1.0)
    with pytest.raises(GaitLibraryError, match="does not step forward"):
        gaits.gait_at(0.125)  # the synthetic gaits stand still


@pytest.mark.parametrize("velocity", [0.1375, 0.1625, 0.16])
def test_a_retimed_gait_passes_both_checkers_and_walks_at_its_speed(
    library_file, velocity, tmp_path
):
    """Off the grid: the nearest gait re-timed; what the file format stores, checked as such."""
    solved = GaitLibrary.load(library_file)
    gait = solved.gaits[0]
    retimed = Retimer(solved).retime(gait, velocity)
    first, last = retimed.domains[0].knots["q"][0], retimed.domains[-1].knots["q"][-1]
    assert (last[0] - first[0]) / retimed.period == pytest.approx(velocity, abs=1e-9)
    for stored, new in zip(gait.domains, retimed.domains, strict=True):
        np.testing.assert_array_equal(new.bezier, stored.bezier)  # the same path, re-timed
        assert new.duration / stored.duration == pytest.approx(gait.velocity / velocity, rel=1e-3)
    off_grid = GaitLibrary(
        solved.model, solved.joint_names, solved.contact, solved.options, [retimed]
    )
    (check,) = check_library(off_grid)
    assert check.ok, check.line()
    if SHARED_CHECKER.exists():
        path = off_grid.save(tmp_path / "off_grid.json")
        shared = subprocess.run(
            [sys.executable, str(SHARED_CHECKER), str(path)], capture_output=True, text=True
        )
        assert shared.returncode == 0, shared.stdout


def test_round_trip_and_atomic_write(library, tmp_path):
    path = tmp_path / "lib.json"
    library.save(path)
    again = GaitLibrary.load(path)
    assert again.velocities == library.velocities
    assert again.model["urdf"] == library.model["urdf"]
    np.testing.assert_array_equal(
        again.gaits[1].domains[0].bezier, library.gaits[1].domains[0].bezier
    )
    assert [p.name for p in tmp_path.iterdir()] == ["lib.json"]


@pytest.mark.parametrize(
    ("mutate", "message"),
    [
        (lambda t: t[: len(t) // 2], "not valid JSON"),
        (lambda t: "{" + t[40:], "not valid JSON"),
        (lambda t: t.replace('"version":1', '"version":2'), "unsupported gait library version 2"),
        (
            lambda t: t.replace('"format":"exotools.gait_library"', '"format":"x"'),
            "not a gait library",
        ),
        (lambda t: t.replace('"joint_names"', '"joints"'), "missing field 'joint_names'"),
        (lambda t: t.replace('"duration":0.5', '"duration":"x"', 1), "wrong type"),
    ],
)
def test_bad_files_give_clear_errors(library, tmp_path, mutate, message):
    path = tmp_path / "lib.json"
    library.save(path)
    path.write_text(mutate(path.read_text()))
    with pytest.raises(GaitLibraryError, match=message):
        GaitLibrary.load(path)


def test_nan_and_shape_errors_name_the_field(library, tmp_path):
    raw = library.to_json()
    raw["gaits"][0]["domains"][1]["knots"]["q"][1][3] = float("nan")
    with pytest.raises(GaitLibraryError, match=r"gaits\[0\].domains\[1\].knots.q contains NaN"):
        GaitLibrary.from_json(json.loads(json.dumps(raw)))
    raw = library.to_json()
    raw["gaits"][1]["domains"][0]["knots"]["u"] = [[0.0] * 11] * 3
    with pytest.raises(GaitLibraryError, match=r"knots.u has shape"):
        GaitLibrary.from_json(raw)


def test_parse_velocities():
    assert parse_velocities("0.05:0.25:0.025") == pytest.approx(np.arange(0.05, 0.2501, 0.025))
    assert parse_velocities("0.15") == [0.15]
    for bad in ("0.1:0.05:0.01", "a:b:c", "0.1:0.2", "-0.1", "0.1:0.2:0"):
        with pytest.raises(GaitLibraryError):
            parse_velocities(bad)


def test_checker_rejects_a_non_solution(library):
    checks = check_library(library)
    assert not any(c.ok for c in checks)
    assert "dynamics" in checks[0].failures  # zero torques and wrenches cannot hold the robot


_exotools = run_exotools


def test_cli_builds_a_coarse_gait_that_passes_both_checkers(tmp_path):
    """The whole `gait build` path on a small problem, at a speed off the default library's
    grid: solve, store, check, resume, plot, show."""
    options = tmp_path / "coarse.toml"
    options.write_text(COARSE_TOML)
    lib = tmp_path / "library.json"
    out = _exotools(
        "gait", "build", "--velocities", "0.1625", "--options", str(options), "-o", str(lib)
    )
    assert out.returncode == 0, out.stdout + out.stderr
    assert "v=0.163 m/s  solved" in out.stderr + out.stdout
    check = _exotools("gait", "check", str(lib))
    assert check.returncode == 0 and "1/1 gaits pass" in check.stdout, check.stdout
    assert "solver: IPOPT" in check.stdout and "dual" in check.stdout  # the solver record
    if SHARED_CHECKER.exists():
        shared = subprocess.run(
            [sys.executable, str(SHARED_CHECKER), str(lib)], capture_output=True, text=True
        )
        assert shared.returncode == 0, shared.stdout
    library = GaitLibrary.load(lib)
    gait = library.gaits[0]
    assert gait.solver["bezier_between_rad"] <= 1e-2
    # converged: IPOPT's own success at the stated tolerances, and the record says so
    assert gait.solver["status"] in ("Success", "Solved To Acceptable Level")
    assert gait.solver["dual_infeasibility"] <= 1e-3
    assert gait.solver["complementarity"] <= 1e-5
    assert gait.solver["max_constraint_violation"] < 1e-5
    # the same build on a loopback Dask cluster gives the same gait
    lib_dask = tmp_path / "library_dask.json"
    out = _exotools(
        "gait",
        "build",
        "--velocities",
        "0.1625",
        "--options",
        str(options),
        "--dask-local",
        "1",
        "-o",
        str(lib_dask),
    )
    assert out.returncode == 0, out.stdout + out.stderr
    dask_gait = GaitLibrary.load(lib_dask).gaits[0]
    for d_local, d_dask in zip(gait.domains, dask_gait.domains, strict=True):
        np.testing.assert_array_equal(d_local.knots["q"], d_dask.knots["q"])
        np.testing.assert_array_equal(d_local.bezier, d_dask.bezier)
    # a rerun finds the gait and solves nothing
    again = _exotools(
        "gait", "build", "--velocities", "0.1625", "--options", str(options), "-o", str(lib)
    )
    assert again.returncode == 0 and "resuming" in again.stdout
    # figures and the animation
    png = tmp_path / "gait.png"
    assert (
        _exotools("gait", "plot", str(lib), "--velocity", "0.1625", "-o", str(png)).returncode == 0
    )
    assert png.stat().st_size > 50_000
    html = tmp_path / "gait.html"
    shown = _exotools(
        "gait", "show", str(lib), "--velocity", "0.1625", "--cycles", "1", "-o", str(html)
    )
    assert shown.returncode == 0 and html.stat().st_size > 100_000
    bad = _exotools("gait", "show", str(lib), "--velocity", "0.2", "-o", str(tmp_path / "x.html"))
    assert bad.returncode == 2 and "no gait at 0.2 m/s" in bad.stderr


def test_cli_reports_an_infeasible_speed_and_stores_nothing(tmp_path):
    lib = tmp_path / "library.json"
    out = _exotools("gait", "build", "--velocities", "2.0", "-o", str(lib))
    assert out.returncode == 1
    assert "infeasible" in out.stdout + out.stderr and "Traceback" not in out.stderr
    assert not lib.exists()


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["gait", "check", "missing.json"], "does not exist"),
        (["gait", "build", "--velocities", "x", "-o", "l.json"], "expected START:STOP:STEP"),
        (["gait", "build", "--velocities", "0.1", "--jobs", "0", "-o", "l.json"], "--jobs"),
    ],
)
def test_cli_bad_input(tmp_path, args, message):
    out = _exotools(*args, cwd=tmp_path)
    assert (
        out.returncode == 2 and message in out.stderr and len(out.stderr.strip().splitlines()) == 1
    )
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    ("where", "key", "value", "message"),
    [
        ("gait", "velocity", float("nan"), r"gaits\[0\].velocity' must be a finite number > 0"),
        ("gait", "period", float("inf"), r"gaits\[0\].period' must be a finite number > 0"),
        ("gait", "step_length", -0.1, r"gaits\[0\].step_length' must be a finite number > 0"),
        ("contact", "friction", float("nan"), r"contact.friction' must be a finite number > 0"),
        ("contact", "sole_half_width", 0.0, r"contact.sole_half_width' must be a finite"),
    ],
)
def test_nan_or_non_positive_scalars_do_not_load(library, tmp_path, where, key, value, message):
    """Python's json reads NaN and Infinity: the loader must refuse them, from a file too."""
    raw = json.loads(json.dumps(library.to_json()))  # a copy: to_json shares the contact table
    (raw["gaits"][0] if where == "gait" else raw["contact"])[key] = value
    path = tmp_path / "lib.json"
    path.write_text(json.dumps(raw))
    with pytest.raises(GaitLibraryError, match=message):
        GaitLibrary.load(path)


def test_two_gaits_at_one_velocity_do_not_load(library):
    raw = library.to_json()
    raw["gaits"][1]["velocity"] = raw["gaits"][0]["velocity"]
    with pytest.raises(GaitLibraryError, match="each velocity once"):
        GaitLibrary.from_json(raw)


def test_a_binary_library_is_one_error(tmp_path):
    path = tmp_path / "lib.json"
    path.write_bytes(b"\x89PNG\r\n\x1a\n\xff\xfe")
    with pytest.raises(GaitLibraryError, match="not UTF-8"):
        GaitLibrary.load(path)


@pytest.mark.parametrize(
    ("cycles", "message"),
    [("0", "--cycles must be in"), ("-3", "--cycles"), ("100000000", "--cycles")],
)
def test_gait_show_bounds_its_cycles(library, tmp_path, cycles, message):
    path = tmp_path / "lib.json"
    library.save(path)
    out = _exotools(
        "gait",
        "show",
        str(path),
        "--velocity",
        "0.1",
        "--cycles",
        cycles,
        "-o",
        "g.html",
        cwd=tmp_path,
    )
    assert out.returncode == 2 and message in out.stderr and "Traceback" not in out.stderr
    assert not (tmp_path / "g.html").exists()


@pytest.mark.parametrize("command", ["plot", "show"])
def test_gait_plot_and_show_on_an_empty_library_say_so(library, tmp_path, command):
    raw = library.to_json()
    raw["gaits"] = []
    path = tmp_path / "empty.json"
    path.write_text(json.dumps(raw))
    out = _exotools("gait", command, str(path), "--velocity", "0.1", "-o", "g.png", cwd=tmp_path)
    assert out.returncode == 2 and "holds no gaits" in out.stderr


def test_the_file_format_name_and_version_stay_what_files_on_disk_carry():
    """Renaming the format (e.g. along with a module move) would orphan every saved library."""
    from exotools.gait.library_file import FORMAT, VERSION

    assert (FORMAT, VERSION) == ("exotools.gait_library", 1)


def test_content_hash_covers_what_a_run_reads_and_not_wall_times(library, tmp_path):
    """Wall times, created_by and stability records leave the content hash alone; a knot, an
    option or the contact change it; an older file without the field gets it on read, and a
    file edited after it was written loads with a warning."""
    import copy
    import warnings

    from exotools.gait.library import EditedLibraryWarning

    base = library.content_sha256()
    raw = library.to_json()
    assert raw["content_sha256"] == base and len(base) == 64
    same = copy.deepcopy(raw)
    same["created_by"] = "exotools 9.9, commit elsewhere"
    same["gaits"][0]["solver"]["time_s"] = 1234.5
    del same["content_sha256"]  # an older file
    assert GaitLibrary.from_json(same).content_sha256() == base
    for edit in (
        lambda r: r["gaits"][0]["domains"][1]["knots"]["u"][0].__setitem__(0, 1.0 + 1e-9),
        lambda r: r["options"].__setitem__("extra", 1),
        lambda r: r["contact"].__setitem__("friction", 0.69),
        lambda r: r["gaits"][0]["solver"].__setitem__("iterations", 1),
    ):
        changed = copy.deepcopy(raw)
        edit(changed)
        with pytest.warns(EditedLibraryWarning, match="edited after it was written"):
            assert GaitLibrary.from_json(changed).content_sha256() != base
    path = library.save(tmp_path / "saved.json")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert GaitLibrary.load(path).content_sha256() == base


def test_the_library_model_maps_the_files_joints_and_weighs_the_embedded_model():
    """One loader gives every caller the embedded model: each library column lands on its own
    joint in q and v, the sole frames are the contact's, and the weight is the model's."""
    import pinocchio as pin

    from exotools.constants import GRAVITY
    from exotools.gait.library_model import library_model

    root = Path(__file__).resolve().parents[1]
    library = GaitLibrary.load(root / "results" / "library.json")
    own = library_model(library)
    m = own.model
    for column, name in enumerate(library.joint_names):
        joint = m.joints[m.getJointId(name)]
        assert (own.q_index[column], own.v_index[column]) == (joint.idx_q, joint.idx_v)
    assert sorted(own.q_index) == list(range(7, m.nq)) and sorted(own.v_index) == list(
        range(6, m.nv)
    )
    for side, frame in own.sole_frames.items():
        assert m.frames[frame].name == library.contact.frames[side]
    assert own.weight_n == pin.computeTotalMass(m) * GRAVITY and 1000 < own.weight_n < 2000
    corners = own.sole_corners
    assert np.allclose(np.abs(corners[:, :2]), [own.sole_half_length, own.sole_half_width])


def test_a_resumed_build_hands_its_workers_a_library_without_a_stale_hash():
    """A build that resumes sends its workers the library without its gaits: it carries no
    content hash of the gaits left out, which the worker's read would call an edited file."""
    import warnings

    from gait_opt.library_build import worker_payload

    library = GaitLibrary.load(COMMITTED_LIBRARY)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        empty = GaitLibrary.from_json(worker_payload(library))
    assert empty.gaits == [] and empty.options == library.options
