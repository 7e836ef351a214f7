"""`exotools gait landing`: how the simulated device lands each gait's steps, and the ground's
time to take the weight. The flags become a checked exotools.landing.study.LandingStudy."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import NamedTuple

from exotools.errors import ExotoolsError, shown


def register(sub) -> None:
    """Add `gait landing` to the `gait` sub-commands."""
    landing = sub.add_parser(
        "landing",
        help="the device's landings on a library's gaits (touch, settle, load, edges, torques)",
    )
    landing.add_argument("library", metavar="LIBRARY.json")
    landing.add_argument(
        "--velocities", metavar="V[,V...]", help="the stored gaits to walk (default: every gait)"
    )
    landing.add_argument("--seeds", default="0", metavar="S[,S...]")
    landing.add_argument("--duration", type=float, default=16.0, metavar="S")
    landing.add_argument("--start", choices=("orbit", "rest"), default="orbit")
    landing.add_argument("--plant", default="device", metavar="PLANT")
    landing.add_argument("--jobs", type=int, default=1, metavar="N")
    variant = landing.add_argument_group(
        "the simulated model and disturbances (exotools simulate's; the gaits stay the library's)"
    )
    variant.add_argument("--patient-mass", type=float, metavar="KG")
    variant.add_argument("--pelvis-mass-delta", type=float, metavar="KG")
    variant.add_argument("--pelvis-com-offset", type=float, metavar="M")
    variant.add_argument(
        "--push", action="append", default=[], metavar="T:DURATION:FX[,FY]", help="repeatable"
    )
    variant.add_argument(
        "--robot",
        metavar="ROBOT.toml",
        help="the robot description a robot's library was built from",
    )
    variant.add_argument(
        "--profile",
        metavar="NAME",
        help="the controller profile (exotools simulate's; default paper)",
    )
    variant.add_argument(
        "--gains",
        metavar="TOML",
        help="controller gains over the robot's own (exotools simulate's --gains)",
    )
    landing.add_argument(
        "--beside",
        metavar="RESULTS.json",
        help="another library's landing results, drawn beside these in loads.png",
    )
    landing.add_argument(
        "--figure-velocity",
        type=float,
        metavar="V",
        help="loads.png's gait, one of those probed (default 0.15 when probed, else the first)",
    )
    landing.add_argument("--out", required=True, metavar="DIR")
    landing.set_defaults(run=run_landing)


def _numbers(text: str, kind, what: str) -> list:
    try:
        values = [kind(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise ExotoolsError(f"{what}: comma-separated numbers, not {text!r}") from None
    if not values:
        raise ExotoolsError(f"{what}: give at least one")
    return values


def register_requirements(sub) -> None:
    """Add `gait requirements` to the `gait` sub-commands."""
    requirements = sub.add_parser(
        "requirements",
        help="a robot's double-support bound, CoP margin and weight transfer from its own "
        "landings (a gait landing record from the orbit), as a gait options file",
    )
    requirements.add_argument("record", metavar="RESULTS.json", help="a gait landing results.json")
    requirements.add_argument(
        "--library",
        metavar="LIBRARY.json",
        help="the library the record walked, where it is no longer at the path the record names "
        "(its content hash must be the record's)",
    )
    requirements.add_argument("-o", "--output", required=True, metavar="REQUIREMENTS.toml")
    requirements.set_defaults(run=run_requirements)


def run_requirements(args: argparse.Namespace) -> int:
    """Derive the requirements from the record's walks that walked; the double support's upper
    bound is the record's library's."""
    from exotools.atomic import atomic_write_text, check_writable
    from exotools.gait.library import GaitLibrary
    from exotools.landing.requirements import derive_requirements, requirements_toml, unmet
    from exotools.landing.study import read_landing_record

    output = check_writable(args.output)
    record = read_landing_record(args.record, shown(args.record))
    path = args.library or record["library"]
    library = GaitLibrary.load(path)
    recorded = record.get("library_content_sha256")
    if recorded is not None and recorded != library.content_sha256():
        raise ExotoolsError(
            f"{path} is not the library {shown(args.record)} walked (its content hash "
            "differs): give that library with --library, or run gait landing again"
        )
    upper = library.options["transcription"]["double_support_duration_s"][1]
    try:
        found = derive_requirements(record, upper)
    except ExotoolsError as e:
        raise ExotoolsError(f"{shown(args.record)}: {e}") from None
    atomic_write_text(output, requirements_toml(found, args.record, record))
    for r in found:
        print(f"[{r.section}] {r.key} = {r.value}: {r.reason}")
    print(f"wrote {output}")
    missing = unmet(found, library.options)
    if missing:
        print(f"{path} does not meet them: it lacks {'; '.join(missing)}")
    else:
        print(f"{path} meets them: its own landings ask nothing it was built without")
    return 0


def run_landing(args: argparse.Namespace) -> int:
    """Walk each gait, measure its landings, drop the weight on one sole; write the folder (one
    writer at a time)."""
    from exotools.atomic_folder import locked

    with locked(args.out):
        return _run_landing(args)


class _Inputs(NamedTuple):
    """A landing run's inputs, every one checked before any walk."""

    study: object  # LandingStudy
    beside: dict | None
    out: Path


def checked_inputs(args: argparse.Namespace) -> _Inputs:
    """The run's inputs from its flags, or one ExotoolsError naming the flag; nothing is walked
    or written. Fills in `args.figure_velocity` when it was not given."""
    from exotools.atomic import check_own_folder, check_writable_folder
    from exotools.gait.library import GaitLibrary
    from exotools.landing.study import (
        LandingStudy,
        checked_variant,
        read_landing_record,
        written_by_landing,
    )
    from exotools.simulation.plant_config import load_plant

    library = GaitLibrary.load(args.library)
    velocities = (
        _numbers(args.velocities, float, "--velocities") if args.velocities else library.velocities
    )
    for v in velocities:
        library.gait(v)
    seeds = _numbers(args.seeds, int, "--seeds")
    if not all(0 <= seed < 2**32 for seed in seeds):
        raise ExotoolsError(f"--seeds must be integers in [0, 2^32), not {args.seeds!r}")
    if not 0 < args.duration <= 600:  # NaN fails too
        raise ExotoolsError(f"--duration must be in (0, 600] s, not {args.duration!r}")
    if not 1 <= args.jobs <= 64:
        raise ExotoolsError(f"--jobs must be in [1, 64], not {args.jobs!r}")
    if args.figure_velocity is None:
        args.figure_velocity = (
            0.15 if any(abs(v - 0.15) < 1e-9 for v in velocities) else (velocities[0])
        )
    if not any(abs(args.figure_velocity - v) < 1e-9 for v in velocities):
        raise ExotoolsError(
            f"--figure-velocity {args.figure_velocity!r} is not one of the gaits probed "
            f"({', '.join(f'{v:g}' for v in velocities)} m/s)"
        )
    from exotools.simulation.scenario import device_for

    args.plant = device_for(args.robot, args.plant)  # a robot's "device" is its own
    plant = load_plant(args.plant)
    variant = {
        key: value
        for key, value in (
            ("patient_mass_kg", args.patient_mass),
            ("pelvis_mass_delta_kg", args.pelvis_mass_delta),
            ("pelvis_com_offset_m", args.pelvis_com_offset),
            ("pushes", tuple(args.push) if args.push else None),
            ("robot", args.robot),
            ("profile", args.profile),
            ("gains_file", args.gains),
        )
        if value is not None
    }
    checked_variant(args.library, velocities[0], args.duration, variant)
    beside = None
    if args.beside:
        beside = read_landing_record(args.beside, f"--beside {shown(args.beside)}")
    out = Path(args.out)
    check_writable_folder(out)
    check_own_folder(out, written_by_landing)
    study = LandingStudy(
        args.library, library, velocities, seeds, args.duration, args.start, args.plant, plant,
        variant,
    )  # fmt: skip
    return _Inputs(study, beside, out)


def _run_landing(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from exotools.executor import ExecutorChoice
    from exotools.landing.study import landing_table, run_landing_study, write_landing_folder

    try:
        study, beside, out = checked_inputs(args)
    except ExotoolsError as e:
        print(f"exotools gait landing: {e}", file=sys.stderr)
        return 2
    record = run_landing_study(
        study,
        ExecutorChoice(jobs=args.jobs),
        progress=lambda walks, n: tqdm(walks, total=n, desc="walks", unit="walk"),
    )
    write_landing_folder(record, out, args.figure_velocity, beside)
    print(landing_table(record))
    return 0
