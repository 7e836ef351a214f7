"""Bad input to the gait commands: a corrupted library, bad
gait options, oversized requests and unwritable outputs each end in one line
`exotools: error: ...` with exit status 2, before any solve and with nothing written."""

from __future__ import annotations

import copy
import json
from dataclasses import replace
from pathlib import Path

import pytest

import gait_opt.library_build as library_build
from exotools.cli.main import main
from exotools.errors import ExotoolsError
from exotools.gait.library import GaitLibrary
from exotools.gait.library_file import MAX_FILE_BYTES, GaitLibraryError
from exotools.model.selection import exoskeleton
from gait_opt.gait_solve import GaitOutcome, trajectory_of
from gait_opt.library_build import MAX_GAITS, new_library
from gait_opt.options import load_options


def run(capsys, *args: str) -> tuple[int, str]:
    """Run the command line in-process; its exit status and its standard error."""
    rc = main(list(args))
    return rc, capsys.readouterr().err


def assert_one_line_error(rc: int, err: str, *expected: str) -> None:
    """Exit status 2 and one line `exotools: error: ...` holding every `expected` text."""
    lines = err.strip().splitlines()
    assert rc == 2 and len(lines) == 1, err
    assert lines[0].startswith("exotools: error: ") and "Traceback" not in err, err
    for text in expected:
        assert text in lines[0], lines[0]


@pytest.fixture
def no_solve(monkeypatch):
    """Any gait solve fails the test: bad input must be refused before one starts."""

    def refuse(*args, **kwargs):
        raise AssertionError("a gait solve started")

    monkeypatch.setattr(library_build, "solve_gait", refuse)


@pytest.fixture(scope="module")
def raw_library(library_file) -> dict:
    """The conftest's one-gait library (0.15 m/s, default options) as parsed JSON."""
    return json.loads(Path(library_file).read_text())


def _domain(raw: dict, j: int = 0) -> dict:
    return raw["gaits"][0]["domains"][j]


def _set_quaternions(raw: dict, quaternion: list[float]) -> None:
    for q in _domain(raw)["knots"]["q"]:
        q[3:7] = quaternion


def _rename_joint(raw: dict) -> None:
    raw["joint_names"][3] = "left_hip_sideways"


def _swap_joints(raw: dict) -> None:
    names = raw["joint_names"]
    names[0], names[1] = names[1], names[0]


# (name, edit of the valid library, texts the error line must hold)
BAD_LIBRARIES = [
    ("joints_renamed", _rename_joint, ["joint_names[3]", "'left_hip_sideways'"]),
    ("joints_reordered", _swap_joints, ["joint_names[0]", "Pinocchio's order"]),
    ("joints_missing", lambda r: r["joint_names"].pop(), ["joint_names[11] is missing"]),
    (
        "bezier_no_columns",
        lambda r: [row.clear() for row in _domain(r)["bezier"]],
        ["gaits[0].domains[0].bezier", "at least 2"],
    ),
    (
        "bezier_one_column",
        lambda r: _domain(r).__setitem__("bezier", [[0.1]] * 12),
        ["gaits[0].domains[0].bezier", "degree >= 1"],
    ),
    (
        "bezier_ragged",
        lambda r: _domain(r, 2)["bezier"][3].append(0.0),
        ["gaits[0].domains[2].bezier", "rows of 7 to 8 coefficients"],
    ),
    (
        "bezier_rows",
        lambda r: _domain(r)["bezier"].pop(),
        ["gaits[0].domains[0].bezier has 11 rows, expected 12"],
    ),
    (
        "bezier_huge",
        lambda r: _domain(r)["bezier"][0].__setitem__(1, 1e308),
        ["gaits[0].domains[0].bezier", "more than 1000"],
    ),
    (
        "duration_infinite",
        lambda r: _domain(r, 1).__setitem__("duration", float("inf")),
        ["'gaits[0].domains[1].duration'", "at most 30"],
    ),
    (
        "duration_huge",
        lambda r: _domain(r).__setitem__("duration", 1e308),
        ["'gaits[0].domains[0].duration'", "at most 30"],
    ),
    (
        "period_huge",
        lambda r: r["gaits"][0].__setitem__("period", 1e308),
        ["'gaits[0].period'", "at most 120"],
    ),
    (
        "velocity_huge",
        lambda r: r["gaits"][0].__setitem__("velocity", 1e308),
        ["'gaits[0].velocity'", "at most 10"],
    ),
    (
        "friction_huge",
        lambda r: r["contact"].__setitem__("friction", 1e308),
        ["'contact.friction'", "at most 5"],
    ),
    (
        "friction_infinite",
        lambda r: r["contact"].__setitem__("friction", float("inf")),
        ["'contact.friction'"],
    ),
    (
        "sole_huge",
        lambda r: r["contact"].__setitem__("sole_half_length", 1e308),
        ["'contact.sole_half_length'"],
    ),
    (
        "torque_huge",
        lambda r: _domain(r)["knots"]["u"][2].__setitem__(0, 1e308),
        ["gaits[0].domains[0].knots.u", "more than 1e+06"],
    ),
    (
        "quaternion_zero",
        lambda r: _set_quaternions(r, [0.0, 0.0, 0.0, 0.0]),
        ["gaits[0].domains[0].knots.q[0]", "norm 0"],
    ),
    (
        "quaternion_not_unit",
        lambda r: _set_quaternions(r, [0.0, 0.0, 0.0, 2.0]),
        ["gaits[0].domains[0].knots.q[0]", "norm 2"],
    ),
    (
        "solver_list",
        lambda r: r["gaits"][0].__setitem__("solver", [1, 2]),
        ["'gaits[0].solver' must be an object"],
    ),
    (
        "solver_string",
        lambda r: r["gaits"][0].__setitem__("solver", "IPOPT"),
        ["'gaits[0].solver' must be an object"],
    ),
    (
        "solver_iterations",
        lambda r: r["gaits"][0]["solver"].__setitem__("iterations", "many"),
        ["'gaits[0].solver.iterations'"],
    ),
    (
        "sole_frame",
        lambda r: r["contact"]["frames"].__setitem__("left", "left_toe"),
        ["'contact.frames.left'", "'left_toe'"],
    ),
    (
        "contact_unknown_field",
        lambda r: r["contact"].__setitem__("restitution", 0.5),
        ["'contact.restitution' is not a contact field"],
    ),
    (
        "contact_third_sole",
        lambda r: r["contact"]["frames"].__setitem__("middle", "left_sole"),
        ["'contact.frames' must name exactly left, right"],
    ),
    (
        "options_not_object",
        lambda r: r.__setitem__("options", [1]),
        ["'options' must be an object"],
    ),
    (
        "options_too_deep",
        lambda r: r["options"].__setitem__("x", json.loads("[" * 100 + "]" * 100)),
        ["'options' is nested deeper than"],
    ),
]


@pytest.mark.parametrize(
    ("edit", "expected"), [b[1:] for b in BAD_LIBRARIES], ids=[b[0] for b in BAD_LIBRARIES]
)
def test_a_bad_library_is_one_line_naming_file_and_field(
    raw_library, tmp_path, capsys, edit, expected
):
    raw = copy.deepcopy(raw_library)
    edit(raw)
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(raw))
    rc, err = run(capsys, "gait", "check", str(path))
    assert_one_line_error(rc, err, "bad.json", *expected)


def test_the_valid_library_still_loads_and_checks(library_file, capsys):
    """The edits above are what makes each library bad: unedited, it passes."""
    assert main(["gait", "check", str(library_file)]) == 0
    assert "1/1 gaits pass" in capsys.readouterr().out


def test_json_nested_past_the_recursion_limit_is_one_line(tmp_path, capsys):
    path = tmp_path / "deep.json"
    path.write_text('{"format": "exotools.gait_library", "model": ' + "[" * 100_000 + "]" * 100_000)
    rc, err = run(capsys, "gait", "check", str(path))
    assert_one_line_error(rc, err, "deep.json", "nested too deeply")


def test_an_oversized_library_is_refused_before_it_is_read(tmp_path, capsys, monkeypatch):
    path = tmp_path / "huge.json"
    with open(path, "wb") as f:  # sparse: the size without the disk space
        f.truncate(MAX_FILE_BYTES + 1)

    def no_read(self, *args, **kwargs):
        raise AssertionError(f"{self} was read")

    monkeypatch.setattr(Path, "read_text", no_read)
    rc, err = run(capsys, "gait", "check", str(path))
    assert_one_line_error(rc, err, "huge.json", f"({MAX_FILE_BYTES} bytes)")


# ----------------------------------------------------------------------- gait options (item 7)
BAD_OPTIONS = [
    ("[solver]\nmax_iterations = -3\n", "solver.max_iterations must be in [1, "),
    ("[solver]\nmax_iterations = 2.5\n", "solver.max_iterations must be an integer"),
    ("[solver]\ntolerance = 0.0\n", "solver.tolerance must be in (0, 1]"),
    ("[solver]\ntolerance = 1e308\n", "solver.tolerance is out of range"),
    ("[solver]\nname = 'knitro'\n", "solver.name must be ipopt or snopt"),
    ("[solver.ipopt]\nmu_init = true\n", "solver.ipopt.mu_init must be a string or a number"),
    ("[solver.ipopt]\nmu_init = nan\n", "solver.ipopt.mu_init must be finite"),
    ("[bezier]\ndegree = 0\n", "bezier.degree must be in [1, 20]"),
    ("[transcription]\nknots_single_support = 1\n", "transcription.knots_single_support"),
    ("[transcription]\nmethod = 'euler'\n", "transcription.method must be one of"),
    ("[transcription]\nhalf_cycle = 1\n", "transcription.half_cycle must be true or false"),
    (
        "[transcription]\nsingle_support_duration_s = [1.3, 0.35]\n",
        "transcription.single_support_duration_s must satisfy 0 < shortest <= longest",
    ),
    (
        "[transcription]\ndouble_support_duration_s = [0.1, 1e9]\n",
        "transcription.double_support_duration_s",
    ),
    ("[swing]\nmax_height_peak_m = 0.01\n", "swing.max_height_peak_m must be in [0.03, "),
    ("[cost]\ntorque_scale_nm = 0\n", "cost.torque_scale_nm must be in (0, "),
    ("[cost]\nslack_weight = -1\n", "cost.slack_weight must be in [0, "),
    ("[guess]\ndouble_support_fraction = 1.5\n", "guess.double_support_fraction"),
    ("[torso]\nmax_roll_deg = inf\n", "torso.max_roll_deg must be finite"),
    ("[dynamics]\nbackend = 'mujoco'\n", "dynamics.backend must be one of"),
    ("[contact]\nzmp_margin_m = 'wide'\n", "contact.zmp_margin_m must be a number"),
    ("transcription = 3\n", "[transcription] must be a table"),
]


@pytest.mark.parametrize(("toml", "expected"), BAD_OPTIONS)
def test_bad_gait_options_are_refused_before_any_solve(tmp_path, capsys, no_solve, toml, expected):
    options = tmp_path / "opts.toml"
    options.write_text(toml)
    output = tmp_path / "lib.json"
    rc, err = run(
        capsys, "gait", "build", "--velocities", "0.15", "--options", str(options),
        "-o", str(output),
    )  # fmt: skip
    assert_one_line_error(rc, err, "opts.toml", expected)
    assert not output.exists()


def test_options_are_the_defaults_as_plain_tables_and_overrides_are_checked():
    import tomllib

    from gait_opt.options import DEFAULTS_FILE

    with open(DEFAULTS_FILE, "rb") as f:
        assert load_options() == tomllib.load(f)  # the dict interface, unchanged
    with pytest.raises(ExotoolsError, match=r"bezier.degree must be in \[1, 20\], not 0"):
        load_options(overrides={"bezier.degree": 0})
    # IPOPT's own options may be added; the rest of [solver] must be known keys
    extra = load_options(overrides={"solver.ipopt": {"mu_init": 0.01}})["solver"]["ipopt"]
    assert extra["mu_init"] == 0.01 and extra["mu_strategy"] == "adaptive"


def test_a_robot_description_outside_the_library_limits_is_refused_before_a_build(spec):
    model = exoskeleton(spec)
    far = replace(model, contact={**model.contact, "friction": 50.0}, source="robot.toml")
    with pytest.raises(GaitLibraryError, match=r"robot.toml: field 'contact.friction'"):
        new_library(far, load_options())


# ------------------------------------------------------------------ velocity grids (items 7, 8)
@pytest.mark.parametrize(
    ("velocities", "expected"),
    [
        ("0.15:0.15:nan", "every number must be finite"),
        ("0.15:inf:0.05", "every number must be finite"),
        ("nan", "every number must be finite"),
        ("0.001:1000:0.001", f"1000000 gaits, more than one build makes ({MAX_GAITS})"),
        ("0.001:1e300:1e-300", f"more than one build makes ({MAX_GAITS})"),
        ("0.01:2.01:0.01", f"201 gaits, more than one build makes ({MAX_GAITS})"),
        ("25", "at most 10 m/s"),
    ],
)
def test_bad_velocity_grids_are_refused_before_any_solve(
    tmp_path, capsys, no_solve, velocities, expected
):
    output = tmp_path / "lib.json"
    rc, err = run(capsys, "gait", "build", "--velocities", velocities, "-o", str(output))
    assert_one_line_error(rc, err, f"velocities {velocities!r}", expected)
    assert not output.exists()


def test_the_largest_grid_is_accepted():
    assert len(library_build.parse_velocities("0.01:2:0.01")) == MAX_GAITS


# ------------------------------------------------------------------------- outputs (item 11)
def test_an_unwritable_build_output_is_refused_before_any_solve(capsys, no_solve):
    """/proc takes no new files, whatever its permission bits say (root included)."""
    rc, err = run(capsys, "gait", "build", "--velocities", "0.15", "-o", "/proc/library.json")
    assert_one_line_error(rc, err, "/proc")


def test_build_creates_missing_output_folders(library, tmp_path, capsys, monkeypatch):
    """The solve is the stored gait of the conftest's library (same model, same options)."""

    def stored(library_, model, options, velocity, warm=None):
        gait = library.gait(velocity)
        return GaitOutcome(velocity, "solved", "stored", None, trajectory_of(gait), gait, 0.0)

    monkeypatch.setattr(library_build, "solve_gait", stored)
    output = tmp_path / "new" / "folder" / "lib.json"
    rc = main(["gait", "build", "--velocities", "0.15", "-o", str(output)])
    assert rc == 0, capsys.readouterr().err
    assert GaitLibrary.load(output).velocities == [0.15]


def test_a_failed_build_leaves_no_folder_behind(tmp_path, capsys, monkeypatch):
    def failed(library, model, options, velocity, warm=None):
        return GaitOutcome(velocity, "failed", "not solved in this test", None, None, None, 0.0)

    monkeypatch.setattr(library_build, "solve_gait", failed)
    rc = main(["gait", "build", "--velocities", "0.15", "-o", str(tmp_path / "new" / "lib.json")])
    assert rc == 1 and "no library written" in capsys.readouterr().out
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(("command", "name"), [("plot", "gait.png"), ("show", "gait.html")])
def test_plot_and_show_create_missing_output_folders(library_file, tmp_path, capsys, command, name):
    output = tmp_path / "figures" / "0.15" / name
    extra = ["--cycles", "1"] if command == "show" else []
    rc = main(["gait", command, str(library_file), "--velocity", "0.15", *extra, "-o", str(output)])
    assert rc == 0, capsys.readouterr().err
    assert output.stat().st_size > 10_000


@pytest.mark.parametrize("command", ["plot", "show"])
def test_plot_and_show_refuse_an_output_below_a_file(library_file, tmp_path, capsys, command):
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    rc, err = run(
        capsys, "gait", command, str(library_file), "--velocity", "0.15",
        "-o", str(blocker / "gait.png"),
    )  # fmt: skip
    assert_one_line_error(rc, err, "a_file")
