"""Every file loader, fuzzed: a valid file with random edits (values replaced by numbers of any
size, NaN, infinities, strings, lists and tables; keys deleted; keys added) gives a valid object
or one ExotoolsError of one line. Never another exception, a hang or a write.

Hypothesis draws the edits from a fixed seed (`derandomize`), so a run is reproducible; each
loader gets EXAMPLES examples.
"""

from __future__ import annotations

import copy
import json
import math
import re
import tomllib
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from exotools.errors import ExotoolsError
from tests.conftest import run_exotools

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = 40
FUZZ = settings(
    max_examples=EXAMPLES,
    deadline=None,
    derandomize=True,
    database=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
)

TEXT = st.text(st.characters(blacklist_categories=("Cs",)), max_size=12)
#: the numbers that break bounds: zero, signs, the extremes of a float, NaN and infinities
EDGES = st.sampled_from([0, -1, 1, 0.0, -0.0, 1e-300, 1e308, -1e308, 2**62, -(2**62)])
SCALARS = st.one_of(
    EDGES,
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(min_value=-(2**63) + 1, max_value=2**63 - 1),
    st.booleans(),
    TEXT,
)
VALUES = st.one_of(
    SCALARS,
    st.lists(SCALARS, max_size=4),
    st.dictionaries(st.text(min_size=1, max_size=6), SCALARS, max_size=3),
)


def _paths(value, prefix=()):
    """Every place in a nested table a value sits (dict keys and list indices)."""
    yield prefix
    if isinstance(value, dict):
        for k, v in value.items():
            yield from _paths(v, (*prefix, k))
    elif isinstance(value, list):
        for i, v in enumerate(value):
            yield from _paths(v, (*prefix, i))


def _at(table, path):
    for p in path:
        table = table[p]
    return table


@st.composite
def edited(draw, base):
    """`base` with one to three random edits, most of them to one value deep inside (a whole
    table replaced only tests the first check)."""
    table = copy.deepcopy(base)
    for _ in range(draw(st.integers(1, 3))):
        places = [p for p in _paths(table) if p]
        leaves = [p for p in places if not isinstance(_at(table, p), dict | list)]
        if not places:
            break
        action = draw(st.sampled_from(["leaf"] * 6 + ["replace", "delete", "add"]))
        path = draw(st.sampled_from(leaves if action == "leaf" and leaves else places))
        parent = _at(table, path[:-1])
        if action in ("leaf", "replace"):
            parent[path[-1]] = draw(SCALARS if action == "leaf" else VALUES)
        elif action == "delete":
            del parent[path[-1]]
        elif isinstance(parent, dict):
            parent[draw(st.text(min_size=1, max_size=8))] = draw(VALUES)
        else:
            parent.append(draw(VALUES))
    return table


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return (
            "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf") if math.isinf(v) else repr(v)
        )
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    return (
        "{"
        + ", ".join(f"{json.dumps(k, ensure_ascii=False)} = {_toml_value(x)}" for k, x in v.items())
        + "}"
    )


def to_toml(table: dict) -> str:
    """A table as TOML text, every value inline."""
    return (
        "\n".join(
            f"{json.dumps(k, ensure_ascii=False)} = {_toml_value(v)}" for k, v in table.items()
        )
        + "\n"
    )


def _outcome(load, *args) -> None:
    """A valid object, or one one-line ExotoolsError."""
    try:
        load(*args)
    except ExotoolsError as e:
        assert "\n" not in str(e).strip(), str(e)


def _toml_case(tmp_path, name: str, text: str) -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8", errors="surrogatepass")
    return path


def _base(path: str) -> dict:
    return tomllib.loads((ROOT / path).read_text())


# ---------------------------------------------------------------- TOML configuration files
def _plant(path):
    from exotools.simulation.plant_config import load_plant

    load_plant(str(path))


def _gains(path):
    from controllers.config import load_gains

    load_gains(path)


def _estimator(path):
    from controllers.config import load_estimator_config

    load_estimator_config(path)


def _device(path):
    from exotools.model.params import load_device

    load_device(path)


def _patient(path):
    from exotools.model.params import load_patient

    load_patient(path)


def _robot(path):
    from exotools.model.robot_description import load_robot_description

    load_robot_description(path)


def _robot_base() -> dict:
    base = _base("models/talos.toml")
    base["robot"]["gains"] = str(ROOT / "models" / "talos_gains.toml")
    base["robot"]["requirements"] = str(ROOT / "models" / "talos_requirements.toml")
    return base


def _scenario(path):
    from exotools.simulation.scenario import load_scenario

    load_scenario(path)


SCENARIO = {
    "scenario": {
        "library": str(ROOT / "results" / "library.json"),
        "velocity": 0.15,
        "duration_s": 5.0,
        "pushes": ["1:0.1:100"],
        "regulator": "lateral",
    }
}


def _study(path):
    from exotools.studies.study_file import load_study

    load_study(path)


STUDY = {
    "study": {"name": "fuzz", "library": str(ROOT / "results" / "library.json"), "duration_s": 5.0},
    "case": [{"name": "a", "velocity": 0.15, "regulator": "none"}],
}


#: an envelope study: its [random] table, as studies/envelope_quick.toml writes one
ENVELOPE = {
    "study": {"name": "fuzz", "library": str(ROOT / "results" / "library.json"), "duration_s": 5.0},
    "random": {
        "cases": 4,
        "seed": 7,
        "regulators": ["none", "adaptive"],
        "velocity": 0.15,
        "patient_mass_kg": [50.0, 90.0],
        "push_force_n": [0.0, 300.0],
        "push_start_s": [1.0, 2.0],
        "push_duration_s": 0.1,
    },
}


@pytest.mark.parametrize(
    "name, load, base",
    [
        ("plant.toml", _plant, lambda: _base("models/plant.toml")),
        ("gains.toml", _gains, lambda: _base("controllers/gains.toml")),
        ("estimator.toml", _estimator, lambda: _base("controllers/estimator.toml")),
        ("atalante.toml", _device, lambda: _base("models/atalante.toml")),
        ("patient.toml", _patient, lambda: _base("models/patient.toml")),
        ("talos.toml", _robot, _robot_base),
        ("scenario.toml", _scenario, lambda: SCENARIO),
        ("study.toml", _study, lambda: STUDY),
        ("envelope.toml", _study, lambda: ENVELOPE),
    ],
    ids=lambda x: x if isinstance(x, str) else "",
)
def test_a_toml_loader_gives_an_object_or_one_line(tmp_path, name, load, base):
    valid = base()
    load(_toml_case(tmp_path, name, to_toml(valid)))  # the base itself loads

    @FUZZ
    @given(edited(valid))
    def check(table):
        _outcome(load, _toml_case(tmp_path, name, to_toml(table)))

    check()


@pytest.mark.parametrize(
    "text",
    ["a = " + "[" * 5000 + "]" * 5000, "a = " + "{b = " * 5000 + "1" + "}" * 5000,
     "[" + ".".join(["x"] * 5000) + "]\ny = 1"],
    ids=["arrays", "inline tables", "tables"],
)  # fmt: skip
def test_a_toml_file_nested_5000_deep_is_one_line(tmp_path, text):
    """A RecursionError traceback from tomllib, or a table that deep for the code after it:
    either is now one error, for every TOML file the project reads."""
    from exotools.typed_config import read_toml

    path = tmp_path / "deep.toml"
    path.write_text(text)
    with pytest.raises(ExotoolsError, match="nests its tables or arrays more than 32 deep"):
        read_toml(path, "scenario")
    result = run_exotools("simulate", "--scenario", str(path), "--out", str(tmp_path / "o"))
    assert result.returncode == 2 and "Traceback" not in result.stderr
    assert "more than 32 deep" in result.stderr


@pytest.mark.parametrize(
    ("body", "message"),
    [
        ("[random]\nregulators = []\ncases = 3", "regulators must be distinct names"),
        ("[random]\nregulators = ['none', 'none']\ncases = 2", "regulators must be distinct"),
        ("[random]\ncases = inf", "cases must be an integer"),
        ("[random]\ncases = nan", "cases must be an integer"),
        ("[random]\ncases = 1e12", "cases must be an integer in \\[1, 10000\\]"),
        ("[random]\ncases = 3\nseed = -1", "seed must be an integer"),
        ("[random]\ncases = 3\nseed = 1.5", "seed must be an integer"),
        ("[random]\ncases = 3\nvelocity = [0.1, 'x']", "velocity must be a number"),
        ("[random]\ncases = 3\nvelocity = [0.1, 0.2, 0.3]", "a number or \\[low, high\\]"),
        ("[random]\ncases = 3\nvelocity = [0.2, 0.1]", "low must not exceed high"),
        ("[[random]]\ncases = 3", "must be one table"),
    ],
)
def test_a_bad_random_table_is_one_error_before_any_case(tmp_path, body, message):
    """Each of these gave a traceback, or (1e12 written as a float) skipped the case limit
    and filled the memory, or (seed 1.5) was truncated."""
    from exotools.studies.study_file import load_study

    path = tmp_path / "envelope.toml"
    path.write_text("[study]\nname = 'e'\nduration_s = 5.0\n" + body + "\n")
    with pytest.raises(ExotoolsError, match=message):
        load_study(path)


# ---------------------------------------------------------------- JSON files
@pytest.fixture(scope="module")
def small_library() -> dict:
    """The committed library with one gait: the fuzz edits a file of the real layout."""
    raw = json.loads((ROOT / "results" / "library.json").read_text())
    raw["gaits"] = raw["gaits"][4:5]
    return raw


def test_the_library_loader_gives_an_object_or_one_line(tmp_path, small_library):
    from exotools.gait.library import GaitLibrary

    path = tmp_path / "library.json"

    @FUZZ
    @given(edited(small_library))
    def check(raw):
        path.write_text(json.dumps(raw, allow_nan=True))
        _outcome(GaitLibrary.load, path)

    check()


@pytest.mark.parametrize("where", ["options", "patient"])
def test_a_library_holding_nan_is_one_error_for_check_and_compare(tmp_path, small_library, where):
    """A NaN in a library's options or model.patient gave `gait check` and `gait compare` a
    JSON ValueError traceback (at the content hash); now the file is refused when read."""
    raw = copy.deepcopy(small_library)
    if where == "options":
        raw["options"]["torso"][next(iter(raw["options"]["torso"]))] = math.nan
    else:
        raw["model"]["patient"]["mass_kg"] = math.nan
    path = tmp_path / "nan.json"
    path.write_text(json.dumps(raw))
    for command in (["gait", "check", str(path)], ["gait", "compare", str(path), str(path)]):
        result = run_exotools(*command)
        assert result.returncode == 2 and "Traceback" not in result.stderr
        assert "must be a finite number" in result.stderr


def test_a_stability_record_gives_an_object_or_one_line():
    from exotools.gait.stability_record import check_record
    from tests.test_stability import _record

    @FUZZ
    @given(edited(_record()))
    def check(record):
        _outcome(check_record, record)

    check()


def test_a_results_file_gives_records_or_one_line(tmp_path):
    from exotools.studies.running import load_results

    base = [
        {
            "case": {"name": "a", "velocity": 0.15},
            "ok": True,
            "summary": {"fell": False, "fell_at_s": None},
            "t_step": [1.0, 2.0],
            "v_step": [0.15, 0.15],
        }
    ]
    assert load_results_of(tmp_path, base) == base

    @FUZZ
    @given(edited({"records": base}))
    def check(wrapper):
        (tmp_path / "results.json").write_text(json.dumps(wrapper.get("records"), allow_nan=True))
        _outcome(load_results, tmp_path)

    check()


def load_results_of(folder, records):
    from exotools.studies.running import load_results

    (folder / "results.json").write_text(json.dumps(records, allow_nan=True))
    return load_results(folder)


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda r: r.pop("summary"), "no summary"),
        (lambda r: r.pop("ok"), "no ok flag"),
        (lambda r: r.update(t_step="x"), "t_step and v_step"),
        (lambda r: r.update(v_step=[0.1]), "t_step and v_step"),
        (lambda r: r["summary"].update(fell=True), "fell and fell_at_s disagree"),
    ],
)
def test_study_render_of_a_damaged_record_is_one_line(tmp_path, edit, message):
    """`study render` gave a KeyError or TypeError traceback on a record without `summary`
    or `ok`, or with `t_step = "x"`; the records are now checked when read."""
    study = tmp_path / "s.toml"
    study.write_text(to_toml(STUDY))
    record = {
        "case": {"name": "a, seed 0", "group": "a", "velocity": 0.15, "regulator": "none"},
        "ok": True,
        "summary": {"fell": False, "fell_at_s": None},
        "t_step": [1.0, 2.0],
        "v_step": [0.15, 0.15],
    }
    edit(record)
    out = tmp_path / "out"
    out.mkdir()
    (out / "results.json").write_text(json.dumps([record]))
    result = run_exotools("study", "render", str(study), "--out", str(out))
    assert result.returncode == 2 and "Traceback" not in result.stderr
    assert "record 0 is not a run record" in result.stderr and message in result.stderr


# ---------------------------------------------------------------- npz files
ARRAYS = st.one_of(
    st.just(np.zeros(0)),
    st.builds(lambda r, c, v: np.full((r, c), v), st.integers(0, 4), st.integers(0, 6),
              st.floats(allow_nan=True, allow_infinity=True)),
    st.builds(lambda n, v: np.full(n, v), st.integers(0, 5), st.floats(allow_nan=True)),
    st.builds(lambda s: np.array(s), TEXT),
    st.builds(lambda n: np.arange(n, dtype=np.int64), st.integers(0, 5)),
)  # fmt: skip


def test_adaptive_weights_give_an_array_or_one_line(tmp_path):
    from exotools.simulation.scenario import load_adaptive_weights

    path = tmp_path / "weights.npz"

    @FUZZ
    @given(st.dictionaries(st.sampled_from(["weights", "format_version", "other"]), ARRAYS))
    def check(arrays):
        np.savez(path, **arrays)
        _outcome(load_adaptive_weights, str(path), 4)

    check()


def test_a_damaged_run_log_is_run_again_or_one_line(tmp_path, library_file):
    """A finished case whose log.npz is replaced by random arrays: the resume either reads it
    or runs the case again (None); it never raises."""
    from exotools.studies.running import finished_case
    from tests.test_studies import finished_one_case_study

    case, log = finished_one_case_study(library_file, tmp_path, duration_s=0.2)
    keys = st.sampled_from(["pelvis_t", "pelvis", "phase_t", "phase", "other"])

    @FUZZ
    @given(st.dictionaries(keys, ARRAYS))
    def check(arrays):
        np.savez(log, **arrays)
        finished_case(case, tmp_path / "out")

    check()


def test_a_log_cut_short_runs_its_case_again(tmp_path, library_file):
    """A log cut to 3 of its rows still counted as done: its last time must be the run's end."""
    from exotools.studies.running import finished_case
    from tests.test_studies import finished_one_case_study

    case, log = finished_one_case_study(library_file, tmp_path, duration_s=0.2)
    assert finished_case(case, tmp_path / "out") is not None
    with np.load(log) as whole:
        arrays = {k: whole[k] for k in whole.files}
    cut = {k: (v[:3] if k in ("pelvis_t", "pelvis", "phase_t", "phase") else v)
           for k, v in arrays.items()}  # fmt: skip
    np.savez(log, **cut)
    assert finished_case(case, tmp_path / "out") is None


# ---------------------------------------------------------------- what a fuzz cannot see
def _set(table: dict, path: tuple, value) -> dict:
    table = copy.deepcopy(table)
    _at(table, path[:-1])[path[-1]] = value
    return table


@pytest.mark.parametrize(
    "name, load, base, path, value, says",
    [
        # a robot file's NaN sole offset gave urdfdom errors and a traceback; 1e308 built
        ("talos.toml", _robot, _robot_base, ("sole", "offset_m"), [math.nan, 0, -0.107],
         "sole.offset_m"),
        ("talos.toml", _robot, _robot_base, ("sole", "offset_m"), [1e308, 0, -0.107],
         "sole.offset_m"),
        ("talos.toml", _robot, _robot_base, ("sole", "length_m"), 1e308, "sole.length_m"),
        ("talos.toml", _robot, _robot_base, ("sole", "friction"), 1e308, "sole.friction"),
        ("talos.toml", _robot, _robot_base, ("locked", "torso_2_joint"), 1e308, "locked"),
        ("talos.toml", _robot, _robot_base, ("limits",), {"knee": {"effort_nm": 1e308}},
         "limits.knee.effort_nm"),
        # unknown keys of the device and patient files were dropped and the defaults built
        ("patient.toml", _patient, lambda: _base("models/patient.toml"), ("patient", "mas_kg"),
         70.0, "unknown key 'patient.mas_kg'"),
        ("patient.toml", _patient, lambda: _base("models/patient.toml"), ("bogus",), 1,
         "unknown key 'bogus'"),
        ("atalante.toml", _device, lambda: _base("models/atalante.toml"), ("device", "heigth_m"),
         1.7, "unknown key 'device.heigth_m'"),
    ],
)  # fmt: skip
def test_a_value_out_of_any_bound_or_an_unknown_key_is_refused(
    tmp_path, name, load, base, path, value, says
):
    with pytest.raises(ExotoolsError, match=re.escape(says)):
        load(_toml_case(tmp_path, name, to_toml(_set(base(), path, value))))


#: `gait landing`'s flags and values that break them: junk, signs, extremes, NaN, lists
LANDING_FLAGS = {
    "--velocities": st.one_of(st.sampled_from(["0.15", "0.15,0.15", "", ",", "0.33", "nan"]), TEXT),
    "--seeds": st.one_of(st.sampled_from(["0", "-1", "0,1", "4294967296", "1e3", " "]), TEXT),
    "--duration": st.sampled_from(["1", "0", "-1", "nan", "inf", "601", "1e-300"]),
    "--jobs": st.sampled_from(["1", "0", "-3", "65", "2"]),
    "--figure-velocity": st.sampled_from(["0.15", "0.33", "nan", "-inf"]),
    "--plant": st.one_of(st.sampled_from(["device", "rigid", "paper-ground", "/dev/zero"]), TEXT),
    "--patient-mass": st.sampled_from(["70", "0", "-5", "nan", "1e308"]),
    "--pelvis-com-offset": st.sampled_from(["0.01", "0.5", "nan"]),
    "--push": st.one_of(st.sampled_from(["1:0.1:100", "1:0.1:nan", "x", "1:0:1e308"]), TEXT),
    "--beside": st.sampled_from(["/dev/zero", "/nonexistent.json", str(ROOT / "pyproject.toml")]),
}


def test_the_landing_flags_give_inputs_or_one_line(tmp_path, small_library):
    """Every `gait landing` flag, fuzzed, ends in its checked inputs or one line, before any
    walk: argparse's usage error for a flag's type, else one ExotoolsError."""
    from exotools.cli.gait_landing_cmd import checked_inputs
    from exotools.cli.main import build_parser

    library = tmp_path / "library.json"
    library.write_text(json.dumps(small_library))
    parser = build_parser()

    @FUZZ
    @given(
        st.dictionaries(st.sampled_from(sorted(LANDING_FLAGS)), st.just(None), max_size=4).flatmap(
            lambda flags: st.fixed_dictionaries({f: LANDING_FLAGS[f] for f in flags})
        )
    )
    def check(flags):
        argv = ["gait", "landing", str(library), "--out", str(tmp_path / "out")]
        for flag, value in flags.items():
            argv += [f"{flag}={value}"]
        try:
            args = parser.parse_args(argv)
        except SystemExit as e:
            assert e.code == 2
            return
        _outcome(checked_inputs, args)
        assert not (tmp_path / "out").exists()

    check()
