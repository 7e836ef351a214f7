"""`exotools simulate`: walk the model in Drake and write logs, summary, figure, recording.

The flags are a Scenario's keys (exotools.simulation.scenario): a flag not given takes the
scenario file's value (`--scenario`), else the Scenario's default.
"""

from __future__ import annotations

import argparse
import sys
import typing

from exotools.errors import ExotoolsError

#: flag destination -> Scenario key, for the flags whose names differ from their keys
FLAG_KEYS = {
    "duration": "duration_s",
    "time_step": "time_step_s",
    "push": "pushes",
    "addition": "additions",
    "gains": "gains_file",
    "html": "record_html",
    "patient_mass": "patient_mass_kg",
    "patient_height": "patient_height_m",
    "pelvis_mass_delta": "pelvis_mass_delta_kg",
    "pelvis_com_offset": "pelvis_com_offset_m",
}


def _choices(key: str) -> tuple[str, ...]:
    from exotools.simulation.scenario import Scenario

    return typing.get_args(typing.get_type_hints(Scenario)[key])


def register(subparsers) -> None:
    """Add the `simulate` command."""
    p = subparsers.add_parser(
        "simulate",
        help="closed-loop walking simulation in Drake",
        description="Walk the model in Drake. Every flag is a key of a scenario; flags override "
        "--scenario FILE's [scenario] table, and keys given nowhere take their defaults.",
    )
    p.add_argument("--scenario", metavar="TOML", help="a scenario file ([scenario] table)")
    p.add_argument("--library", metavar="LIBRARY.json")
    speed = p.add_mutually_exclusive_group()
    speed.add_argument("--velocity", type=float, metavar="V", help="commanded m/s")
    speed.add_argument(
        "--velocity-schedule",
        metavar="T:V,...",
        help="commanded m/s over time, linear between points (e.g. 0:0,2:0.05,8:0.15); the robot "
        "stands while the command is below the library's slowest gait",
    )
    p.add_argument(
        "--start",
        choices=_choices("start"),
        help="rest (default): stand in double support, then ramp the command up through the "
        "library, as in the paper; orbit: start on the gait's periodic orbit",
    )
    p.add_argument(
        "--regulator",
        choices=_choices("regulator"),
        help="default foot-placement; lateral: only the lateral part of the foot-placement "
        "regulator",
    )
    p.add_argument(
        "--profile",
        choices=_choices("profile"),
        help="paper (default): the paper's controller, every addition of the project off; "
        "extended: the gains files' additions (heading, gait-speed, balance, feedforward, leakage)",
    )
    p.add_argument(
        "--addition",
        action="append",
        metavar="NAME",
        help="with the paper profile, switch this one addition of the project on, at the gains' "
        "value (e.g. 'reference carry-over'); repeatable",
    )
    p.add_argument(
        "--estimator",
        choices=_choices("estimator"),
        help="pelvis velocity for the regulators: invariant EKF (default) or ground truth",
    )
    p.add_argument("--duration", type=float, metavar="S", help="seconds (default 60, at most 3600)")
    p.add_argument("--time-step", type=float, metavar="S", help="plant and control step (1e-3)")
    p.add_argument(
        "--push",
        action="append",
        metavar="T:DURATION:FX[,FY]",
        help="pelvis push: start s, duration s, force N (forward[,left]); repeatable",
    )
    p.add_argument(
        "--plant",
        metavar="device|rigid|paper-ground|TOML",
        help="the simulated device: device (default, models/plant.toml: drive friction and "
        "damping, compliant ground, varied friction), rigid (the gait optimizer's own model), "
        "paper-ground (the device on the paper's simulator's ground, models/paper_ground.toml) "
        "or a file in plant.toml's layout",
    )
    p.add_argument("--seed", type=int)
    p.add_argument("--gains", metavar="TOML", help="controller gains (see controllers/gains.toml)")
    p.add_argument(
        "--estimator-file",
        metavar="TOML",
        help="sensor and filter settings (controllers/estimator.toml)",
    )
    p.add_argument(
        "--robot",
        metavar="TOML",
        help="the robot description the library was built from (gives its gains)",
    )
    p.add_argument(
        "--adaptive-weights",
        metavar="NPZ",
        help="start the adaptive regulator from weights saved by an earlier run",
    )
    p.add_argument(
        "--html", action="store_true", default=None, help="also write recording.html (Meshcat)"
    )
    p.add_argument("--out", required=True, metavar="DIR")
    g = p.add_argument_group("simulated model (default: the library's own model)")
    g.add_argument("--patient-mass", type=float, metavar="KG")
    g.add_argument("--patient-height", type=float, metavar="M")
    g.add_argument("--pelvis-mass-delta", type=float, metavar="KG")
    g.add_argument("--pelvis-com-offset", type=float, metavar="M")
    g.add_argument("--allow-overweight", action="store_true", default=None)
    p.set_defaults(run=run)


def scenario_from_args(args: argparse.Namespace):
    """The Scenario the flags describe, over `--scenario`'s file when one is given."""
    from exotools.simulation.scenario import Scenario, load_scenario, scenario_from_table

    keys = {f for f in Scenario.__dataclass_fields__}
    flags = {}
    for dest, value in vars(args).items():
        key = FLAG_KEYS.get(dest, dest)
        if key in keys and value is not None:
            flags[key] = value
    if flags.keys() & {"velocity", "velocity_schedule"}:  # a flag replaces the file's command
        flags.setdefault("velocity", None)
        flags.setdefault("velocity_schedule", None)
    if args.scenario:
        return load_scenario(args.scenario, flags)
    if "library" not in flags:
        raise ExotoolsError("simulate: give --library (or a --scenario file that names one)")
    return scenario_from_table(flags, "simulate")


def _progress_bar(duration: float):
    from tqdm import tqdm

    return tqdm(
        total=round(duration, 2),
        unit="sim s",
        file=sys.stderr,
        dynamic_ncols=True,
        bar_format="{l_bar}{bar}| {n:.1f}/{total:.1f} s [{elapsed}<{remaining}]",
    )


def run(args: argparse.Namespace) -> int:
    """Validate everything, simulate, then swap the finished run folder into DIR."""
    from exotools.simulation.runner import check_run_folder
    from exotools.simulation.runner import run as run_scenario
    from exotools.simulation.scenario import resolve

    try:
        check_run_folder(args.out)
    except ExotoolsError as e:
        raise ExotoolsError(f"--out: {e}") from None
    scenario = scenario_from_args(args)
    resolved = resolve(scenario)
    bar = _progress_bar(scenario.duration_s)

    def progress(t: float) -> None:
        bar.update(round(t - bar.n, 3))

    try:
        outcome = run_scenario(resolved, args.out, progress)
    finally:
        bar.close()
    s = outcome.summary
    fell = f"fell at {s['fell_at_s']:.2f} s" if s["fell"] else "did not fall"
    target = resolved.schedule.final
    if s["steps"]:
        speed = (
            f"mean velocity over the last {min(s['steps'], 10)} steps "
            f"{s['mean_velocity_last_10_steps']:.4f} m/s (target {target:g}, error "
            f"{s['steady_state_error']:+.4f})"
        )
    else:
        speed = "no complete step to average the velocity over (the run is shorter than a step)"
    print(f"{args.out}: {fell}; {speed}; real-time factor {s['real_time_factor']:.2f}")
    return 0
