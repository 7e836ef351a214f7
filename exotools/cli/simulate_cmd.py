"""`exotools simulate`: walk the model in Drake and write logs, summary, figure, recording."""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np

from exotools.cli.common import model_spec_from, refuse_patient_options_with_robot
from exotools.errors import ExotoolsError


def register(subparsers) -> None:
    """Add the `simulate` command."""
    from exotools import paths
    from exotools.simulation.diagram import ESTIMATORS, REGULATORS, STARTS

    p = subparsers.add_parser("simulate", help="closed-loop walking simulation in Drake")
    p.add_argument("--library", required=True, metavar="LIBRARY.json")
    speed = p.add_mutually_exclusive_group(required=True)
    speed.add_argument("--velocity", type=float, metavar="V", help="commanded m/s")
    speed.add_argument(
        "--velocity-schedule",
        metavar="T:V,...",
        help="commanded m/s over time, linear between points (e.g. 0:0,2:0.05,8:0.15); the robot "
        "stands while the command is below the library's slowest gait",
    )
    p.add_argument(
        "--start",
        choices=STARTS,
        default="rest",
        help="rest: stand in double support, then ramp the command up through the library "
        "(as in the paper); orbit: start on the gait's periodic orbit",
    )
    p.add_argument(
        "--regulator",
        choices=REGULATORS,
        default="foot-placement",
        help="lateral: only the lateral part of the foot-placement regulator",
    )
    p.add_argument(
        "--estimator",
        choices=ESTIMATORS,
        default="inekf",
        help="pelvis velocity for the regulators: invariant EKF or ground truth",
    )
    p.add_argument("--duration", type=float, default=60.0, metavar="S")
    p.add_argument(
        "--push",
        action="append",
        default=[],
        metavar="T:DURATION:FX[,FY]",
        help="pelvis push: start s, duration s, force N (forward[,left]); repeatable",
    )
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--gains", metavar="TOML", help="controller gains (see controllers/gains.toml)")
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
    p.add_argument("--html", action="store_true", help="also write recording.html (Meshcat)")
    p.add_argument("--out", required=True, metavar="DIR")
    g = p.add_argument_group("simulated model (default: the library's own model)")
    g.add_argument("--patient-mass", type=float, metavar="KG")
    g.add_argument("--patient-height", type=float, metavar="M")
    g.add_argument("--pelvis-mass-delta", type=float, metavar="KG")
    g.add_argument("--pelvis-com-offset", type=float, metavar="M")
    g.add_argument("--allow-overweight", action="store_true")
    p.set_defaults(
        run=run, device_file=str(paths.DEVICE_FILE), patient_file=str(paths.PATIENT_FILE)
    )


def _simulated_urdf(args, library) -> tuple[str, dict]:
    options = (
        args.patient_mass,
        args.patient_height,
        args.pelvis_mass_delta,
        args.pelvis_com_offset,
    )
    if all(o is None for o in options):
        return library.model["urdf"], {"source": "library"}
    from exotools.model.urdf import build_urdf

    spec = model_spec_from(args)
    return build_urdf(spec), {
        "source": "options",
        "patient": {"mass_kg": spec.patient.mass_kg, "height_m": spec.patient.height_m},
        "variant": spec.variant.as_dict(),
    }


def _load_weights(path: str, neurons: int) -> np.ndarray:
    """Weights saved by an earlier run (adaptive_weights.npz), checked against the gains."""
    import zipfile

    what = f"--adaptive-weights {path}"
    try:
        with np.load(path, allow_pickle=False) as data:
            if not hasattr(data, "files") or not {"format_version", "weights"} <= set(data.files):
                raise ExotoolsError(
                    f"{what}: not an adaptive-weights file (need the arrays 'weights' and "
                    "'format_version' that exotools simulate writes)"
                )
            version = data["format_version"]
            if version.shape != () or int(version) != 1:
                raise ExotoolsError(f"{what}: unsupported adaptive-weights version")
            weights = np.asarray(data["weights"])
    except FileNotFoundError:
        raise ExotoolsError(f"{what}: no such file") from None
    except (OSError, ValueError, EOFError, zipfile.BadZipFile):
        raise ExotoolsError(f"{what}: not a readable .npz file (corrupt or truncated?)") from None
    if weights.dtype.kind not in "fiu" or weights.shape != (2, neurons):
        raise ExotoolsError(
            f"{what}: weights must be a ({2}, {neurons}) array of numbers, got "
            f"{weights.shape} {weights.dtype}"
        )
    if not np.all(np.isfinite(weights)):
        raise ExotoolsError(f"{what}: weights contain NaN or infinity")
    return weights.astype(float)


def _schedule(args, library):
    """The commanded velocity over time, checked against the library's range."""
    from controllers.velocity_command import VelocitySchedule

    if args.velocity_schedule is None:
        if not math.isfinite(args.velocity):
            raise ExotoolsError("--velocity must be a finite number")
        library.at(args.velocity)  # raises a clear error outside the library's range
        return VelocitySchedule.constant(args.velocity)
    schedule = VelocitySchedule.parse(args.velocity_schedule)
    schedule.check_within(library.velocities[0], library.velocities[-1], args.start)
    return schedule


def ran_with(args: argparse.Namespace) -> dict:
    """What this run ran with: its options and the hashes of its library, gains and code."""
    from exotools.provenance import code_sha256, file_sha256

    options = {k: v for k, v in vars(args).items() if k != "run" and not callable(v)}
    files = {
        "library": args.library,
        "gains": args.gains,
        "adaptive_weights": args.adaptive_weights,
    }
    return {
        "options": options,
        **{f"{name}_sha256": file_sha256(path) for name, path in files.items() if path},
        "code_sha256": code_sha256(),
    }


def run(args: argparse.Namespace) -> int:
    """Validate everything, simulate, then move the finished outputs into DIR."""
    from tqdm import tqdm

    from controllers.config import load_gains
    from controllers.push import Push
    from exotools.atomic import check_writable_folder
    from exotools.gait.library import GaitLibrary
    from exotools.model.loaders import load_pinocchio
    from exotools.model.selection import run_gains
    from exotools.simulation.diagram import SimulationConfig
    from exotools.simulation.outputs import push_records, write_run
    from exotools.simulation.run import run_simulation

    out = Path(args.out)
    try:
        check_writable_folder(out)
    except ExotoolsError as e:
        raise ExotoolsError(f"--out: {e}") from None
    if not args.duration > 0 or not math.isfinite(args.duration):
        raise ExotoolsError("--duration must be a positive number of seconds")
    if not 0 <= args.seed < 2**32:
        raise ExotoolsError(f"--seed must be in [0, 2^32), got {args.seed}")
    pushes = [Push.parse(p) for p in args.push]
    for push, text in zip(pushes, args.push, strict=True):
        if push.start >= args.duration:
            print(
                f"warning: --push {text} starts at or after the run's end ({args.duration:g} s) "
                "and will not act",
                file=sys.stderr,
            )
    library = GaitLibrary.load(args.library)
    schedule = _schedule(args, library)
    refuse_patient_options_with_robot(args)
    gains_file = run_gains(library, args.robot, args.gains)
    urdf, model_info = _simulated_urdf(args, library)
    load_pinocchio(urdf)  # an invalid model is one error before the run starts
    neurons = load_gains(gains_file).adaptive.neurons
    weights = _load_weights(args.adaptive_weights, neurons) if args.adaptive_weights else None
    config = SimulationConfig(
        velocity=schedule.final,
        velocity_schedule=schedule if args.velocity_schedule else None,
        start=args.start,
        regulator=args.regulator,
        duration=args.duration,
        pushes=pushes,
        seed=args.seed,
        record=args.html,
        gains_file=gains_file,
        estimator=args.estimator,
        adaptive_weights=weights,
    )
    bar = tqdm(
        total=round(args.duration, 2),
        unit="sim s",
        file=sys.stderr,
        dynamic_ncols=True,
        bar_format="{l_bar}{bar}| {n:.1f}/{total:.1f} s [{elapsed}<{remaining}]",
    )

    def progress(t: float) -> None:
        bar.update(round(t - bar.n, 3))

    try:
        result = run_simulation(library, urdf, config, progress)
    finally:
        bar.close()
    summary = dict(result.summary)
    summary.update(
        regulator=args.regulator,
        estimator=args.estimator,
        seed=args.seed,
        model=model_info,
        pushes=push_records(pushes),
        ran_with=ran_with(args),
    )
    write_run(out, result, schedule.final, pushes, summary)
    fell = f"fell at {summary['fell_at_s']:.2f} s" if summary["fell"] else "did not fall"
    print(
        f"{out}: {fell}; mean velocity over the last 10 steps "
        f"{summary['mean_velocity_last_10_steps']:.4f} m/s "
        f"(target {schedule.final:g}, error {summary['steady_state_error']:+.4f}); "
        f"real-time factor {summary['real_time_factor']:.2f}"
    )
    return 0
