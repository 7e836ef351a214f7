"""`exotools gait stability`: each gait's return-map multipliers, stored in its library."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from exotools.cli.common import add_executor_options, executor_choice_from
from exotools.errors import ExotoolsError

#: the largest number of perturbation sizes a convergence check may take (each costs 2n strides)
MAX_PERTURBATIONS = 8


def register(sub) -> None:
    """Add `gait stability` to the `gait` sub-commands."""
    stability = sub.add_parser(
        "stability",
        help="Poincaré return-map multipliers of each gait's closed loop, stored in the library",
    )
    stability.add_argument("library", metavar="LIBRARY.json")
    stability.add_argument(
        "--velocities",
        metavar="V[,V...]",
        help="the stored gaits to compute (default: every gait)",
    )
    stability.add_argument(
        "--plant",
        default="device",
        metavar="PLANT",
        help='"device" (models/plant.toml), "rigid" (the optimizer\'s model) or a plant file',
    )
    stability.add_argument(
        "--plant-overrides",
        metavar="TOML",
        help="the plant file's layout laid over it, inline, e.g. 'contact = { model = \"rigid\" }'",
    )
    stability.add_argument("--regulator", choices=("none", "lateral"), default="none")
    stability.add_argument(
        "--time-step", type=float, default=1e-3, metavar="S", help="simulation and control step"
    )
    stability.add_argument(
        "--perturbations",
        default="1e-2,3e-3,1e-3",
        metavar="H[,H...]",
        help="finite-difference sizes, largest first; the convergence check keeps one",
    )
    stability.add_argument(
        "--warmup-strides", type=int, default=4, metavar="N", help="strides from the orbit"
    )
    stability.add_argument(
        "--newton-iterations",
        type=int,
        default=1,
        metavar="N",
        help="Newton steps toward the fixed point when the warm-up has not reached it",
    )
    add_executor_options(stability, "parallel worker processes for the strides")
    stability.add_argument(
        "-o", "--output", metavar="LIBRARY.json", help="write here (default: the library itself)"
    )
    stability.set_defaults(run=run_stability)


#: the smallest finite-difference perturbation: √ε of double precision, where a central
#: difference's rounding error meets its truncation error
MIN_PERTURBATION = 1e-8


def _perturbations(text: str) -> tuple[float, ...]:
    try:
        sizes = tuple(float(x) for x in text.split(","))
    except ValueError:
        raise ExotoolsError(
            f"--perturbations must be numbers, e.g. 3e-3,1e-3; got {text!r}"
        ) from None
    if not 1 <= len(sizes) <= MAX_PERTURBATIONS:
        raise ExotoolsError(f"--perturbations takes 1 to {MAX_PERTURBATIONS} sizes")
    if any(not (MIN_PERTURBATION <= h < 1.0) for h in sizes):
        raise ExotoolsError(
            f"--perturbations must be in [{MIN_PERTURBATION:g}, 1): below it the finite "
            "differences are rounding error (a state's 1e-16 relative precision)"
        )
    if list(sizes) != sorted(set(sizes), reverse=True):
        raise ExotoolsError("--perturbations must be distinct and largest first")
    return sizes


def _store(library, output: Path, velocity: float, record: dict) -> None:
    """Add `record` to the gait at `velocity` of the library file `output`, under its lock and
    re-read there: a second `gait stability` on the same file keeps its records too. After
    every gait, so an interruption loses one gait at most."""
    from exotools.atomic_folder import locked
    from exotools.gait.library import GaitLibrary
    from exotools.gait.stability_record import same_loop

    with locked(output, "the library", wait=True):
        current = GaitLibrary.load(output) if output.exists() else library
        if current.content_sha256() != library.content_sha256():
            raise ExotoolsError(
                f"{output} changed while its stability was computed (another library was "
                "written there): its records are not stored"
            )
        gait = current.gait(velocity)
        gait.stability = [r for r in gait.stability if not same_loop(r, record)] + [record]
        current.save(output)


def _overrides(text: str | None) -> dict:
    if text is None:
        return {}
    from exotools.typed_config import parse_toml

    return parse_toml(text, "--plant-overrides")


def _velocities(text: str | None, library) -> list[float]:
    if text is None:
        return list(library.velocities)
    try:
        wanted = [float(x) for x in text.split(",")]
    except ValueError:
        raise ExotoolsError(f"--velocities must be numbers, e.g. 0.1,0.15; got {text!r}") from None
    chosen = []
    for v in wanted:
        match = [g.velocity for g in library.gaits if abs(g.velocity - v) < 1e-9]
        if not match:
            listing = ", ".join(f"{u:g}" for u in library.velocities)
            raise ExotoolsError(f"no stored gait at {v:g} m/s; the library has {listing}")
        chosen.append(match[0])
    return chosen


def record_line(velocity: float, record: dict) -> str:
    """One line of a stability record."""
    from exotools.stability.plot import loop_label

    head = f"{velocity:.3f} m/s  {loop_label(record['loop'])}"
    if record["status"] == "falls":
        return f"{head}: fallen by {record['fell_at_s']:.2f} s from the orbit (no multipliers)"
    accuracy = record.get("accuracy")
    pm = "" if accuracy is None else f" ± {accuracy:.1e}"
    from exotools.gait.stability_record import settled

    stable = "stable" if record["largest_modulus"] < 1.0 else "UNSTABLE"
    if not settled(record):
        wander = f", wander {record['wander']:.1e}" if "wander" in record else ""
        stable = f"WANDERS, not settled on a fixed point{wander}"
    dropped = record["dropped_perturbations"]
    fell = f", strides fell at h = {', '.join(f'{h:g}' for h in dropped)}" if dropped else ""
    return (
        f"{head}: largest |multiplier| {record['largest_modulus']:.4f}{pm} ({stable}), "
        f"h = {record['perturbation']:g}, residual {record['residual']:.1e}, "
        f"{record['coordinates']} coordinates{fell}"
    )


def run_stability(args: argparse.Namespace) -> int:
    """Compute, print and store the records (a gait that falls is a record, not an error)."""
    from tqdm import tqdm

    from exotools.atomic import check_writable
    from exotools.gait.library import GaitLibrary
    from exotools.gait.stability_record import check_record
    from exotools.stability.analysis import StabilityOptions, linearize_gait

    output = check_writable(args.output or args.library)
    library = GaitLibrary.load(args.library)
    if not library.gaits:
        raise ExotoolsError(f"{args.library}: the library holds no gaits")
    if not 1e-4 <= args.time_step <= 1e-2:
        raise ExotoolsError("--time-step must be in [1e-4, 1e-2] s")
    if not 0 <= args.warmup_strides <= 100:
        raise ExotoolsError("--warmup-strides must be in [0, 100]")
    if not 0 <= args.newton_iterations <= 10:
        raise ExotoolsError("--newton-iterations must be in [0, 10]")
    options = StabilityOptions(
        plant=args.plant,
        plant_overrides=_overrides(args.plant_overrides),
        regulator=args.regulator,
        time_step_s=args.time_step,
        perturbations=_perturbations(args.perturbations),
        warmup_strides=args.warmup_strides,
        newton_iterations=args.newton_iterations,
    )
    from exotools.simulation.plant_config import load_plant

    load_plant(args.plant, options.plant_overrides)  # a bad plant: one line before any work
    choice = executor_choice_from(args)
    velocities = _velocities(args.velocities, library)
    falls = 0
    bar = tqdm(total=len(velocities), unit="gait", desc="gaits", file=sys.stderr)
    try:
        for v in velocities:
            record, result = linearize_gait(args.library, v, options, choice)
            check_record(record)
            _store(library, output, v, record)
            bar.write(record_line(v, record))
            if result is not None:
                for c in result.checks:
                    change = "" if c.change is None else f", change {c.change:.1e}"
                    kept = "  <- kept" if c.perturbation == result.perturbation else ""
                    bar.write(
                        f"    h = {c.perturbation:g}: largest |multiplier| "
                        f"{c.largest_modulus:.5f}{change}{kept}"
                    )
            falls += record["status"] == "falls"
            bar.update(1)
    finally:
        bar.close()
    print(f"{output}: stability records of {len(velocities)} gaits ({falls} fall)")
    return 0
