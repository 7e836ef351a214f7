"""Study files: TOML descriptions of many runs, each case a Scenario.

A study file has a `[study]` table and cases. `[study]` holds the study's own keys (name,
title, seeds: every case once per seed, figure, recordings) and any Scenario key
(exotools.simulation.scenario), which every case takes unless it gives its own; `gains` tables
are laid over each other (study, then case). Cases are listed as `[[case]]` tables, produced by
a `[grid]` of lists (their product), or drawn by a `[random]` table (an envelope study). A case
holds Scenario keys plus `name`, `group` and `push_magnitude_n`. Every case is checked as a
Scenario at load, naming the file, the case and the key.

Paths in a study (`library`, `robot`, `gains_file`, `estimator_file`) are taken from the working
directory, not from the study file's folder. A study that names no library walks
DEFAULT_LIBRARY, the committed one the published results ran on, from the checkout's root
(`exotools study run --library` replaces it).
"""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
import math
from collections import Counter
from dataclasses import dataclass, fields
from pathlib import Path

from exotools import paths
from exotools.errors import ExotoolsError, shown
from exotools.simulation.scenario import (
    Scenario,
    as_table,
    scenario_from_table,
)
from exotools.studies.envelope import check_random, random_cases
from exotools.typed_config import read_toml

#: every key of a Scenario, which a case or the [study] table may give
SCENARIO_KEYS = frozenset(f.name for f in fields(Scenario))
DEFAULT_TIME_STEP_S = next(f.default for f in fields(Scenario) if f.name == "time_step_s")
#: a case's keys besides its scenario's
CASE_ONLY_KEYS = frozenset({"name", "group", "push_magnitude_n", "signs"})
#: the [study] table's keys besides the Scenario keys every case takes
STUDY_ONLY_KEYS = frozenset({"name", "title", "seeds", "figure", "recordings"})
#: the tables a study file can hold
FILE_TABLES = {"study", "case", "grid", "random"}
#: the most cases one study may hold (seeds included)
MAX_CASES = 10_000
#: the library a study runs on when it names none
DEFAULT_LIBRARY = "results/library.json"
#: the figures a study can draw: step-averaged forward velocity, its running RMS error, the
#: estimator's errors per case, or each case's outcome per seed (error, settle time, falls)
FIGURES = {"velocity", "rms", "estimator", "outcome"}


@dataclass(frozen=True)
class Study:
    """A parsed study file."""

    name: str
    title: str
    figures: tuple[str, ...]
    recordings: tuple[str, ...]
    cases: tuple[dict, ...]
    source: Path
    envelope: bool = False

    @property
    def figure_stems(self) -> tuple[str, ...]:
        """The file names, without .png or .svg, of the figures the study draws."""
        if self.envelope:
            return ("envelope_push", "envelope_patient")
        return tuple(
            self.name if i == 0 else f"{self.name}_{kind}" for i, kind in enumerate(self.figures)
        )


def _case_name(case: dict, own_seed: bool = False) -> str:
    speed = (
        case["velocity_schedule"] if case.get("velocity") is None else f"{case['velocity']:g} m/s"
    )
    parts = [speed, case["regulator"]]
    for key, label, unit in (
        ("pelvis_mass_delta_kg", "pelvis mass", "kg"),
        ("pelvis_com_offset_m", "pelvis COM", "m"),
        ("patient_mass_kg", "patient", "kg"),
        ("patient_height_m", "patient", "m"),
    ):
        if case.get(key):
            sign = "+" if key.startswith("pelvis") else ""
            parts.append(f"{label} {case[key]:{sign}g} {unit}")
    if case.get("pushes"):
        parts.append("push " + ",".join(case["pushes"]))
    for key, label in (("imu_noise_scale", "IMU noise"), ("imu_bias_scale", "IMU bias")):
        if case.get(key, 1.0) != 1.0:
            parts.append(f"{label} x{case[key]:g}")
    if case.get("time_step_s", DEFAULT_TIME_STEP_S) != DEFAULT_TIME_STEP_S:
        parts.append(f"step {case['time_step_s'] * 1e3:g} ms")
    if own_seed:
        parts.append(f"seed {case['seed']}")
    return ", ".join(parts)


#: the files a study's folder holds beside its cases' folders
OUTPUT_NAMES = frozenset({"results.json", "results.md", "manifest.json", ".lock"})

#: characters a name or title may not hold: they end a Markdown table's cell ("|"), open
#: HTML ("<", ">"), start matplotlib's mathtext ("$") or escape it ("\\")
MARKUP = frozenset("|<>$\\")


def _check_text(path: Path, what: str, text: str) -> None:
    """A name or title that reaches the terminal, results.md, HTML and the figures: printable
    text of 1-200 characters, none of them MARKUP."""
    if not (
        text.strip()
        and len(text) <= 200
        and all(ch.isprintable() and ch not in MARKUP for ch in text)
    ):
        _fail(
            path,
            f"{what} {text!r} must be 1-200 printable characters without any of "
            f"{' '.join(sorted(MARKUP))} (it is a row of results.md, HTML and a figure's text)",
        )


def _fail(path: Path, message: str):
    raise ExotoolsError(f"{path.name}: {message}")


def _cases(raw: dict, path: Path, seeds: list[int] | None) -> list[dict]:
    """The file's cases, listed, from its grid and from its [random] table, before defaults;
    refused before they are built when there would be more than MAX_CASES."""
    listed = raw.get("case", [])
    if not isinstance(listed, list) or not all(isinstance(c, dict) for c in listed):
        _fail(path, "cases must be [[case]] tables")
    grid = raw.get("grid", {})
    if not isinstance(grid, dict) or not all(isinstance(v, list) and v for v in grid.values()):
        _fail(path, "every [grid] key needs a non-empty list of values")
    count = len(listed) + (math.prod(len(v) for v in grid.values()) if grid else 0)
    if "random" in raw:
        check_random(raw["random"], path.name)
        count += raw["random"].get("cases", 0)
    count *= len(seeds) if seeds else 1
    if count > MAX_CASES:
        _fail(path, f"{count} cases; a study holds at most {MAX_CASES}")
    cases = [dict(c) for c in listed]
    if grid:
        keys = list(grid)
        cases += [dict(zip(keys, v, strict=True)) for v in itertools.product(*grid.values())]
    if "random" in raw:
        cases += random_cases(raw["random"], path.name)
    if not cases:
        _fail(path, "no cases ([[case]] tables, a [grid] or [random])")
    if seeds is not None:
        if any("seed" in c for c in cases):
            _fail(path, "give seeds in [study] or per case, not both")
        cases = [{**c, "seed": seed} for c in cases for seed in seeds]
    return cases


def load_study(path: str | Path) -> Study:
    """Read and check a study file: every case a valid Scenario; errors name the file, the
    case and the key."""
    path = Path(path)
    raw = read_toml(path, "study")
    unknown = set(raw) - FILE_TABLES
    if unknown:
        _fail(path, f"unknown table {sorted(unknown)[0]!r} (a study has {sorted(FILE_TABLES)})")
    study = raw.get("study")
    if not isinstance(study, dict):
        _fail(path, "missing [study] table")
    unknown = set(study) - STUDY_ONLY_KEYS - SCENARIO_KEYS
    if unknown:
        _fail(path, f"unknown [study] key {sorted(unknown)[0]!r}")
    seeds = study.get("seeds")
    if seeds is not None and not (
        isinstance(seeds, list)
        and seeds
        and all(isinstance(x, int) and not isinstance(x, bool) and 0 <= x < 2**32 for x in seeds)
    ):
        _fail(path, "seeds must be a list of integers in [0, 2^32)")
    defaults = {"library": DEFAULT_LIBRARY} | {k: v for k, v in study.items() if k in SCENARIO_KEYS}
    if not isinstance(defaults.get("gains", {}), dict):
        _fail(path, "[study] gains must be a table")
    recordings = study.get("recordings", [])
    if not isinstance(recordings, list) or not all(isinstance(r, str) for r in recordings):
        _fail(path, "recordings must be a list of case names")
    out, flips_of = [], {}
    for i, case in enumerate(_cases(raw, path, seeds)):
        where = f"case {i + 1}"
        unknown = set(case) - SCENARIO_KEYS - CASE_ONLY_KEYS
        if unknown:
            _fail(path, f"{where}: unknown key {sorted(unknown)[0]!r}")
        for key in ("velocity", "regulator"):
            if key not in case and key not in defaults:
                _fail(path, f"{where}: missing key {key!r}")
        for key in ("name", "group"):
            if key in case and not isinstance(case[key], str):
                _fail(path, f"{where}: {key} must be a string, not {case[key]!r}")
        table = {**defaults, **{k: v for k, v in case.items() if k in SCENARIO_KEYS}}
        if "gains" in case:
            if not isinstance(case["gains"], dict):
                _fail(path, f"{where}: gains must be a table in the gains file's layout")
            table["gains"] = _overlay(defaults.get("gains", {}), case["gains"])
        if "signs" in case:  # the regulators' signs measured on that setup (SIGNS_FILE)
            if not isinstance(case["signs"], str):
                _fail(path, f"{where}: signs must name a setup of {SIGNS_FILE.name}")
            plant = str(table.get("plant", "device")).replace("-", "_")
            if not case["signs"].startswith(plant):
                _fail(path, f"{where}: signs {case['signs']!r} are not measured on plant {plant!r}")
            if case["signs"] not in flips_of:  # each setup's two files read once per study
                flips_of[case["signs"]] = setup_flips(case["signs"])
            table["gains"] = signed_gains(
                table, case["signs"], flips_of[case["signs"]], f"{path.name}: {where}"
            )
        scenario = scenario_from_table(table, f"{path.name}: {where}")
        full = {k: case[k] for k in CASE_ONLY_KEYS if k in case} | as_table(scenario)
        full["name"] = case.get("name") or _case_name(full, own_seed="seed" in case)
        if seeds is not None:  # the case over several seeds: the name of its row in the table
            full.setdefault("group", case["name"] if "name" in case else _case_name(full))
            if "name" in case:
                full["name"] = f"{case['name']}, seed {full['seed']}"
        out.append(full)
    names = [c["name"] for c in out]
    for case in out:
        _check_text(path, "case name", case["name"])
        if "group" in case:
            _check_text(path, "case group", case["group"])
        if case["name"] in OUTPUT_NAMES or case_folder(case["name"]) in OUTPUT_NAMES:
            _fail(path, f"case name {case['name']!r} is the name of a file the study writes")
    if len(set(names)) != len(names):
        _fail(path, f"two cases have the same name {_first_repeat(names)!r}")
    # folders compared without case: "Case" and "case" collide on macOS and Windows
    folders = [case_folder(n).casefold() for n in names]
    if len(set(folders)) != len(folders):
        _fail(path, f"two case names give the same folder {_first_repeat(folders)!r}")
    for name in recordings:
        if name not in names:
            _fail(path, f"recordings: no case is named {name!r}")
    for case in out:
        case["record_html"] = case["record_html"] or case["name"] in recordings
    figure = study.get("figure", "velocity")
    figures = tuple(figure) if isinstance(figure, list) else (figure,)
    if not figures or any(f not in FIGURES for f in figures):
        _fail(path, f"figure must be one of, or a list of, {sorted(FIGURES)}")
    name = study.get("name", path.stem)
    if not isinstance(name, str) or not is_path_name(name):
        _fail(
            path,
            f"name {name!r} must be a plain file name (letters, digits, '-', '_' and "
            "'.', 1-120 of them, not starting or ending with '.' or '_'): the study's figures "
            "are named after it",
        )
    title = study.get("title", path.stem)
    if not isinstance(title, str):
        _fail(path, f"title must be a string, not {title!r}")
    _check_text(path, "title", title)
    parsed = Study(
        name=name,
        title=title,
        figures=figures,
        recordings=tuple(recordings),
        cases=tuple(out),
        source=path,
        envelope="random" in raw,
    )
    for stem in parsed.figure_stems:
        for case in out:
            if case_folder(case["name"]) in (stem + ".png", stem + ".svg"):
                _fail(path, f"case name {case['name']!r} is the name of the study's figure")
    return parsed


#: the plants a whole study can be moved to (`study run --plant`), and the suffix of its name
#: there: its results are another study's, beside the device's
PLANT_SUFFIX = {"paper-ground": "_paper_ground"}


def on_plant(study: Study, plant: str) -> Study:
    """`study` with every case on `plant` (a key of `PLANT_SUFFIX`), its name and title
    saying so."""
    if plant not in PLANT_SUFFIX:
        raise ExotoolsError(f"--plant must be one of {sorted(PLANT_SUFFIX)}, not {plant!r}")
    moved = [c for c in study.cases if c.get("plant", "device") != "device"]
    if moved:
        raise ExotoolsError(
            f"{study.source.name}: case {moved[0]['name']!r} already runs on plant "
            f"{moved[0]['plant']!r}; --plant moves a study of the device's cases"
        )
    return dataclasses.replace(
        study,
        name=study.name + PLANT_SUFFIX[plant],
        title=f"{study.title} (on the {plant.replace('-', ' ')})",
        cases=tuple({**c, "plant": plant} for c in study.cases),
    )


#: the gait libraries a whole study can be moved to (`study run --gaits`): the library and the
#: suffix of the study's name there. "robust" is the project's addition to the paper: the gaits
#: that carry the paper's model variants (make robust), walked by the paper's controller as it is
GAITS = {"robust": ("results/library_robust.json", "_robust")}


def on_gaits(study: Study, gaits: str) -> Study:
    """`study` with every case on the library `gaits` names (a key of `GAITS`), its name and
    title saying so; a study of the default library's cases only."""
    if gaits not in GAITS:
        raise ExotoolsError(f"--gaits must be one of {sorted(GAITS)}, not {gaits!r}")
    library, suffix = GAITS[gaits]
    own = [c for c in study.cases if c["library"] != DEFAULT_LIBRARY]
    if own:
        raise ExotoolsError(
            f"{study.source.name}: case {own[0]['name']!r} already walks {own[0]['library']}; "
            "--gaits moves a study of the default library's cases"
        )
    return dataclasses.replace(
        study,
        name=study.name + suffix,
        title=f"{study.title} (on the {gaits} gaits)",
        cases=tuple({**c, "library": library} for c in study.cases),
    )


#: the switching rules a whole study can be run under (`study run --switching`): the gains
#: laid over each case, and the suffix of the study's name. "clock" ends each single support
#: at tau = 1 whatever the contact, against the default touchdown rule
SWITCHING = {"clock": ({"scheduling": {"early_touchdown_after_tau": 1.0}}, "_clock")}


def on_switching(study: Study, switching: str) -> Study:
    """`study` with every case under the switching rule `switching` (a key of `SWITCHING`),
    its name and title saying so."""
    if switching not in SWITCHING:
        raise ExotoolsError(f"--switching must be one of {sorted(SWITCHING)}, not {switching!r}")
    gains, suffix = SWITCHING[switching]
    set_already = [c for c in study.cases if "scheduling" in c.get("gains", {})]
    if set_already:
        raise ExotoolsError(
            f"{study.source.name}: case {set_already[0]['name']!r} already sets its scheduling "
            "gains; --switching moves a study of the default switching rule's cases"
        )
    return dataclasses.replace(
        study,
        name=study.name + suffix,
        title=f"{study.title} (switched by the {switching})",
        cases=tuple({**c, "gains": _overlay(c.get("gains", {}), gains)} for c in study.cases),
    )


#: the regulators' gain signs re-taken on each setup other than the device
SIGNS_FILE = paths.REPO_ROOT / "controllers" / "signs.toml"


def setup_of(plant: str | None, switching: str | None, gaits: str | None = None) -> str | None:
    """The setup a study moved by `--plant`, `--switching` and `--gaits` runs on, as SIGNS_FILE
    names it (None: the device under the touchdown rule on the default library, the gains
    file's own signs; the device on other gaits is "device_<gaits>")."""
    if plant is None and switching is None and gaits is None:
        return None
    if plant is None and switching is not None:
        raise ExotoolsError(
            f"--switching {switching} runs on a plant whose signs were measured under it: give "
            "--plant paper-ground (the device's regulator signs are not measured under it)"
        )
    name = (plant or "device").replace("-", "_")
    return (
        name
        + ("" if switching is None else f"_{switching}")
        + ("" if gaits is None else f"_{gaits}")
    )


def setup_flips(setup: str) -> dict:
    """The gains SIGNS_FILE lists for `setup`, each at the gains file's magnitude and the
    opposite sign, as a table in the gains file's layout."""
    from controllers.config import GAINS_FILE

    signs = read_toml(SIGNS_FILE, "the setups' signs")
    entry = signs.get(setup) if isinstance(signs, dict) else None
    if not isinstance(entry, dict) or set(entry) != {"flip"} or not isinstance(entry["flip"], list):
        raise ExotoolsError(
            f"{SIGNS_FILE.name}: no [{shown(str(setup))}] table holding only a `flip` list (setups: "
            f"{', '.join(sorted(signs)) if isinstance(signs, dict) else 'none'})"
        )
    gains, flips = read_toml(GAINS_FILE, "gains"), {}
    for name in entry["flip"]:
        table, _, key = str(name).partition(".")
        value = gains.get(table, {}).get(key) if isinstance(gains.get(table), dict) else None
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ExotoolsError(
                f"{SIGNS_FILE.name} [{setup}]: {name!r} is no gain of {GAINS_FILE.name}"
            )
        flips.setdefault(table, {})[key] = -float(value)
    return flips


def signed_gains(case: dict, setup: str, flips: dict, source: str) -> dict:
    """The gains of `case` (its own table) with `setup`'s `flips` (setup_flips) laid over them.
    A case that sets one of the flipped gains itself, names its own gains file or a robot is
    refused: its sign there was not measured."""
    own = case.get("gains", {})
    clash = [f"{t}.{k}" for t, keys in flips.items() for k in keys if k in own.get(t, {})]
    if clash or case.get("gains_file") or case.get("robot"):
        what = f"sets {clash[0]}" if clash else "names its own gains file or robot"
        raise ExotoolsError(
            f"{source}: case {case.get('name', '')!r} {what}, whose sign on the {setup} setup "
            f"was not measured; {SIGNS_FILE.name} flips the gains file's"
        )
    return _overlay(own, flips)


def with_setup_signs(study: Study, setup: str) -> Study:
    """`study` with `setup`'s signs (SIGNS_FILE) in every case's gains, and `signs` naming it."""
    signed = [c for c in study.cases if "signs" in c]
    if signed:
        raise ExotoolsError(
            f"{study.source.name}: case {signed[0]['name']!r} already runs the signs of "
            f"{signed[0]['signs']!r}; --plant, --switching and --gaits move a study of the "
            "device's cases"
        )
    flips = setup_flips(setup)  # the two files read once for the study
    return dataclasses.replace(
        study,
        cases=tuple(
            {**c, "gains": signed_gains(c, setup, flips, study.source.name), "signs": setup}
            for c in study.cases
        ),
    )


def _first_repeat(values: list[str]) -> str:
    """A value that occurs more than once."""
    return next(v for v, n in Counter(values).items() if n > 1)


def case_scenario(case: dict) -> Scenario:
    """The Scenario of a study case record."""
    return scenario_from_table({k: v for k, v in case.items() if k in SCENARIO_KEYS}, case["name"])


def _overlay(base: dict, top: dict) -> dict:
    """`top`'s keys laid over `base`, recursively through tables."""
    out = dict(base)
    for key, value in top.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            value = _overlay(out[key], value)
        out[key] = value
    return out


def is_path_name(name: str) -> bool:
    """Whether `name` is a file name as it stands, the one rule of every name that becomes a
    path: the names `case_folder` leaves unchanged (no separator, no leading dot, nothing
    outside letters, digits, "-", "_" and ".")."""
    return bool(name) and case_folder(name) == name


def case_folder(name: str) -> str:
    """The folder of a case inside its study's folder: the name with every character but
    letters, digits, "-", "_" and "." replaced by "_", never starting with a dot (no name
    leaves the study's folder); a hash of the name when nothing is left. load_study refuses
    two names that give the same folder."""
    safe = "".join(ch if ch.isalnum() or ch in "-_." else "_" for ch in name).strip("._")
    return safe[:120] or "case-" + hashlib.sha256(name.encode()).hexdigest()[:12]
