"""`exotools gait landing`: how the simulated device lands each gait's steps, and the ground's
time to take the weight (exotools.simulation.landing_probe)."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import NamedTuple

from exotools.errors import ExotoolsError, shown

#: the files `gait landing` writes into its --out folder
LANDING_FILES = frozenset({"results.json", "results.md", "loads.png"})


def _written_by_landing(entry: Path) -> bool:
    """Whether `entry` of an --out folder is one an earlier `gait landing` wrote."""
    from exotools.safe_read import read_regular

    if entry.is_symlink() or not entry.is_file() or entry.name not in LANDING_FILES:
        return False
    try:
        head = read_regular(entry, 64 << 20, "landing file", follow_symlinks=False)
    except ExotoolsError:
        return False
    if entry.name == "results.json":
        return b'"format": "exotools.landing"' in head
    if entry.name == "results.md":
        return head.startswith(b"# ")
    return head.startswith(b"\x89PNG")


def _is_landing_record(record) -> bool:
    """Whether `record` is a `gait landing` results.json as loads.png reads it."""

    def numbers(values) -> bool:
        return isinstance(values, list) and all(
            isinstance(x, int | float) and not isinstance(x, bool) for x in values
        )

    if not (
        isinstance(record, dict)
        and record.get("format") == "exotools.landing"
        and isinstance(record.get("library"), str)
        and isinstance(record.get("walks"), list)
    ):
        return False
    for walk in record["walks"]:
        if not isinstance(walk, dict) or not numbers([walk.get("velocity")]):
            return False
        trace = walk.get("trace")
        if trace is None:
            continue
        if not (
            isinstance(trace, dict)
            and all(numbers(trace.get(k)) for k in ("t", "domain", "left", "right"))
            and len({len(trace[k]) for k in ("t", "domain", "left", "right")}) == 1
            and numbers([walk.get("planned_double_support_s")])
            and (walk.get("fell_at_s") is None or numbers([walk.get("fell_at_s")]))
        ):
            return False
    return True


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


def _walk(task: tuple) -> dict:
    from exotools.simulation.landing_probe import probe_walk
    from exotools.simulation.scenario import Scenario

    library, velocity, seed, duration, start, plant, variant = task
    scenario = Scenario(
        library=library,
        velocity=velocity,
        start=start,
        regulator="lateral",
        estimator="ground-truth",
        duration_s=duration,
        seed=seed,
        plant=plant,
        **variant,
    )
    try:
        return probe_walk(scenario, warmup_steps=1 if start == "orbit" else 6)
    except ValueError as e:
        return {"velocity": velocity, "seed": seed, "error": str(e)}


def _lost_walk(task: tuple) -> dict:
    """The record of a walk whose worker process died (killed, out of memory)."""
    return {"velocity": task[1], "seed": task[2], "error": "its worker process died"}


def _variant(args: argparse.Namespace, velocity: float) -> dict:
    """The scenario keys of the model and push flags given, checked as `exotools simulate`
    checks them: a scenario of the first walk, resolved (its model built)."""
    from exotools.simulation.scenario import resolve, scenario_from_table

    variant = {
        key: value
        for key, value in (
            ("patient_mass_kg", args.patient_mass),
            ("pelvis_mass_delta_kg", args.pelvis_mass_delta),
            ("pelvis_com_offset_m", args.pelvis_com_offset),
            ("pushes", tuple(args.push) if args.push else None),
        )
        if value is not None
    }
    table = {"library": args.library, "velocity": velocity, "duration_s": args.duration}
    resolve(scenario_from_table({**table, **variant}, "the variant"))
    return variant


def run_landing(args: argparse.Namespace) -> int:
    """Walk each gait, measure its landings, drop the weight on one sole; write the folder (one
    writer at a time)."""
    from exotools.atomic_folder import locked

    with locked(args.out):
        return _run_landing(args)


class _Inputs(NamedTuple):
    """A landing run's inputs, every one checked before any walk."""

    library: object  # GaitLibrary
    velocities: list[float]
    seeds: list[int]
    plant: object  # PlantConfig
    variant: dict
    beside: dict | None
    out: Path


def checked_inputs(args: argparse.Namespace) -> _Inputs:
    """The run's inputs from its flags, or one ExotoolsError naming the flag; nothing is walked
    or written. Fills in `args.figure_velocity` when it was not given."""
    from exotools.atomic import check_own_folder, check_writable_folder
    from exotools.gait.library import GaitLibrary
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
    plant = load_plant(args.plant)
    variant = _variant(args, velocities[0])
    beside = None
    if args.beside:
        from exotools.safe_read import read_regular

        try:
            beside = json.loads(read_regular(args.beside, 64 << 20, "--beside"))
        except (ValueError, RecursionError):
            beside = None
        if not _is_landing_record(beside):
            raise ExotoolsError(f"--beside {shown(args.beside)}: not a landing results file")
    out = Path(args.out)
    check_writable_folder(out)
    check_own_folder(out, _written_by_landing)
    return _Inputs(library, velocities, seeds, plant, variant, beside, out)


def _run_landing(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from exotools.atomic import atomic_write_text
    from exotools.gait.library_model import library_model
    from exotools.provenance import commit_id, relative_path, strict_json, versions
    from exotools.simulation.landing_probe import ground_landing, plot_loads

    try:
        library, velocities, seeds, plant, variant, beside, out = checked_inputs(args)
    except ExotoolsError as e:
        print(f"exotools gait landing: {e}", file=sys.stderr)
        return 2
    own = library_model(library)
    speed = float(library.options["swing"]["max_impact_speed_m_s"])
    ground = ground_landing(
        plant, own.mass_kg, own.sole_half_length, own.sole_half_width, own.friction, speed
    )
    tasks = [
        (args.library, v, s, args.duration, args.start, args.plant, variant)
        for v in velocities
        for s in seeds
    ]
    from exotools.executor import ExecutorChoice, run_all

    done = run_all(ExecutorChoice(jobs=args.jobs), _walk, [(t,) for t in tasks], on_lost=_lost_walk)
    order = {(t[1], t[2]): i for i, t in enumerate(tasks)}  # as they complete, then in order
    walks = sorted(
        tqdm(done, total=len(tasks), desc="walks", unit="walk"),
        key=lambda w: order[(w["velocity"], w["seed"])],
    )
    for walk in walks:  # one stride's loads per speed is enough for the figure
        if walk.get("seed") != seeds[0]:
            walk.pop("trace", None)
    record = {
        "format": "exotools.landing",
        "version": 1,
        "ran_with": {"commit": commit_id(), "versions": versions()},
        "library": relative_path(args.library),
        "library_content_sha256": library.content_sha256(),
        "plant": args.plant,
        "start": args.start,
        "duration_s": args.duration,
        "variant": {k: list(v) if isinstance(v, tuple) else v for k, v in variant.items()},
        "weight_n": own.weight_n,
        "ground": ground,
        "walks": walks,
    }
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out / "results.json", strict_json(record))
    atomic_write_text(out / "results.md", landing_table(record))
    panels = [(f"this library ({args.library})", record)]
    if beside is not None:
        panels.insert(0, (f"beside ({beside['library']})", beside))
    plot_loads(panels, args.figure_velocity, out / "loads.png")
    print(landing_table(record))
    return 0


def landing_table(record: dict) -> str:
    """The results as a Markdown page."""
    from exotools.simulation.landing_probe import BEFORE_FALL_S

    def cell(x, fmt="{:.3f}") -> str:
        return "—" if x is None or (isinstance(x, float) and x != x) else fmt.format(x)

    g = record["ground"]
    variant = ", ".join(f"{k} {v}" for k, v in record.get("variant", {}).items())
    lines = [
        f"# Landings on the device ({record['plant']}, from the {record['start']}, "
        f"lateral regulator, ground truth, {record['duration_s']:g} s"
        f"{', ' + variant if variant else ''})",
        "",
        f"Library `{record['library']}`. The ground alone: {g['mass_kg']:.1f} kg on one sole at "
        f"{g['speed_m_s']:g} m/s takes the weight (within 5 %) {cell(g['settle_s'])} s after "
        f"the touch (peak {cell(g['peak_over_weight'], '{:.2f}')} W).",
        "",
        "| v (m/s) | seed | fell at (s) | double support (s) | first-touch τ | settle median / p95 (s) "
        "| half weight (s) | never half | DS unloaded | SS on edge | CoP shift p95 x / y (m) "
        "| swing sole at the touch: target / joints / world (mm) |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for w in record["walks"]:
        if "error" in w:
            lines.append(f"| {w['velocity']:g} | {w['seed']} | {w['error']} ||||||||||")
            continue
        cop = w["cop_shift_p95"]
        touch = w.get("first_touch_clearance_mm", {})
        lines.append(
            f"| {w['velocity']:g} | {w['seed']} | {cell(w['fell_at_s'], '{:.2f}')} "
            f"| {cell(w['planned_double_support_s'])} | {cell(w['first_touch_tau'], '{:.2f}')} "
            f"| {cell(w['settle_s_median'])} / {cell(w['settle_s_p95'])} "
            f"| {cell(w['half_weight_s_median'])} | {w['never_half_loaded']}/{w['landings']} "
            f"| {cell(w['double_support_unloaded_share'], '{:.0%}')} "
            f"| {cell(w['single_support_edge_share'], '{:.0%}')} "
            f"| {cell(cop['sagittal_m'])} / {cell(cop['frontal_m'])} "
            f"| {' / '.join(cell(touch.get(k), '{:.1f}') for k in ('target', 'joints', 'world'))} |"
        )
    lines += [
        "",
        "The swing sole at its first touch: its lowest contact point over the stance sole's "
        "contact plane under the controller's joint targets (the plan and its offsets) and "
        "under the joints as they are, and over the ground (medians over the landings). "
        "Target minus joints is the servo's lag; joints minus world is what the stance "
        "sole's sinking and tilt take off.",
        "",
        f"What fells a run, measured from the first measured landing to {BEFORE_FALL_S:g} s "
        "before its fall (or its end): the share of single support with the stance sole on "
        "each edge, the share of samples with a drive at its effort limit, the pelvis roll's "
        "peak.",
        "",
        "| v (m/s) | seed | fell at (s) | outer | inner | toe | heel | at the limit "
        "| roll peak (°) |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for w in record["walks"]:
        if "error" in w:
            continue
        e = w["stance_edges_before_fall"]
        lines.append(
            f"| {w['velocity']:g} | {w['seed']} | {cell(w['fell_at_s'], '{:.2f}')} "
            + "".join(f"| {cell(e[k], '{:.0%}')} " for k in ("outer", "inner", "toe", "heel"))
            + f"| {cell(w['saturated_share_before_fall'], '{:.1%}')} "
            f"| {cell(w['pelvis_roll_peak_deg_before_fall'], '{:.1f}')} |"
        )
    return "\n".join(lines) + "\n"
