"""`exotools gait build|check|show|plot`: make, check and look at gait libraries."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from exotools.atomic import check_writable
from exotools.cli.common import (
    add_executor_options,
    add_model_options,
    executor_choice_from,
    model_selection_from,
)
from exotools.errors import ExotoolsError


def register(subparsers) -> None:
    """Add the `gait` command and its sub-commands."""
    gait = subparsers.add_parser("gait", help="gait optimization and gait libraries")
    sub = gait.add_subparsers(dest="gait_command", required=True)

    build = sub.add_parser("build", help="optimize gaits over a range of velocities into a library")
    add_model_options(build)
    build.add_argument(
        "--velocities",
        required=True,
        metavar="START:STOP:STEP",
        help="forward velocities in m/s, STOP included (or one number)",
    )
    add_executor_options(build, "parallel worker processes")
    build.add_argument(
        "--options", metavar="TOML", help="optimization options (see gait_opt/defaults.toml)"
    )
    build.add_argument(
        "--robust",
        nargs="?",
        const="gait_opt/robust.toml",
        metavar="TOML",
        help="keep every gait feasible for each model variant of the file too (default "
        "gait_opt/robust.toml: the paper's variants)",
    )
    build.add_argument("-o", "--output", required=True, metavar="LIBRARY.json")
    build.set_defaults(run=run_build)

    compare = sub.add_parser(
        "compare",
        help="how far apart two libraries are: content hashes, then each gait's largest "
        "differences (exit 0 when their content is the same)",
    )
    compare.add_argument("libraries", nargs=2, metavar="LIBRARY.json")
    compare.set_defaults(run=run_compare)

    check = sub.add_parser("check", help="physical check of every gait in a library")
    check.add_argument("library", metavar="LIBRARY.json")
    check.set_defaults(run=run_check)

    show = sub.add_parser("show", help="Meshcat animation of one gait, as self-contained HTML")
    show.add_argument("library", metavar="LIBRARY.json")
    show.add_argument("--velocity", type=float, required=True, metavar="V")
    show.add_argument("--cycles", type=int, default=3, metavar="N")
    show.add_argument("-o", "--output", required=True, metavar="GAIT.html")
    show.set_defaults(run=run_show)

    plot = sub.add_parser(
        "plot",
        help="joint angles, torques, wrenches and swing height of one gait, or (--stability) "
        "the largest return-map multiplier against velocity",
    )
    plot.add_argument("library", metavar="LIBRARY.json")
    what = plot.add_mutually_exclusive_group(required=True)
    what.add_argument("--velocity", type=float, metavar="V")
    what.add_argument(
        "--stability", action="store_true", help="the library's stability records, every gait"
    )
    plot.add_argument("-o", "--output", required=True, metavar="GAIT.png")
    plot.set_defaults(run=run_plot)

    variants = sub.add_parser(
        "variants",
        help="what one gait asks of each model variant in single support: CoP and drive "
        "shares, printed at the worst knot and drawn, for one or more libraries",
    )
    variants.add_argument("libraries", nargs="+", metavar="LIBRARY.json")
    variants.add_argument("--velocity", type=float, required=True, metavar="V")
    variants.add_argument(
        "--variants",
        metavar="TOML",
        help="the models' [robust] file (default gait_opt/robust.toml: the paper's variants)",
    )
    variants.add_argument("-o", "--output", metavar="FIGURE.png", help="the figure (optional)")
    variants.set_defaults(run=run_variants)

    changes = sub.add_parser(
        "changes",
        help="how far the joint reference jumps at a domain switch into a neighbouring gait, "
        "per pair of gaits: how smoothly a library varies with speed",
    )
    changes.add_argument("libraries", nargs="+", metavar="LIBRARY.json")
    changes.set_defaults(run=run_changes)

    from exotools.cli import gait_landing_cmd, gait_stability_cmd

    gait_stability_cmd.register(sub)
    gait_landing_cmd.register(sub)
    gait_landing_cmd.register_requirements(sub)


def run_build(args: argparse.Namespace) -> int:
    """Build (or resume) a library; one status line per gait and a progress bar. One builder at
    a time per output: a second is refused (each would resume from the file the other writes)."""
    from exotools.atomic_folder import locked

    with locked(check_writable(args.output), "-o"):
        return _run_build(args)


def _run_build(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from exotools.gait.library import GaitLibrary
    from gait_opt.library_build import build_library, compatible, new_library, parse_velocities
    from gait_opt.options import load_options

    output = check_writable(args.output)
    velocities = parse_velocities(args.velocities)
    choice = executor_choice_from(args)
    model = model_selection_from(args)
    options = load_options(args.options, base=model.gait_options, base_source=model.source)
    if args.robust is not None:
        from gait_opt.ensemble import ROBUST_FILE, load_robust

        default = args.robust == "gait_opt/robust.toml"
        options["robust"] = load_robust(ROBUST_FILE if default else args.robust)
    library = new_library(model, options)
    if args.robust is not None:
        from gait_opt.gait_solve import check_robust_model

        check_robust_model(library)
    if output.exists():
        existing = GaitLibrary.load(output)
        reason = compatible(existing, library)
        if reason:
            raise ExotoolsError(f"{output} exists and {reason}; choose another output or remove it")
        library = existing
        done = [v for v in velocities if v in library.velocities]
        if done:
            print(f"resuming {output}: {len(done)} of {len(velocities)} gaits already there")
    todo = [v for v in velocities if v not in library.velocities]
    bar = tqdm(total=len(todo), unit="gait", desc="gaits", file=sys.stderr, dynamic_ncols=True)

    def report(message: dict) -> None:
        bar.write(message["line"])
        bar.update(1)

    try:
        results = build_library(library, velocities, output, choice, on_result=report)
    finally:
        bar.close()
    failed = [r for r in results if r["gait"] is None]
    stored = len(library.gaits)
    if failed:
        listing = ", ".join(f"{r['velocity']:g} m/s ({r['status']})" for r in failed)
        print(f"{len(failed)} of {len(results)} gaits not stored: {listing}")
    if stored:
        print(
            f"{output}: {stored} gaits, {library.velocities[0]:g} to {library.velocities[-1]:g} m/s"
        )
    else:
        print("no gait stored; no library written")
    return 1 if failed else 0


def run_compare(args: argparse.Namespace) -> int:
    """Print how two libraries differ; exit 0 when their content hashes are equal, 1 if not."""
    from exotools.gait.compare import compare_libraries
    from exotools.gait.library import GaitLibrary

    first, second = (GaitLibrary.load(path) for path in args.libraries)
    lines, same = compare_libraries(first, second)
    print(f"{args.libraries[0]} against {args.libraries[1]}")
    for line in lines:
        print(line)
    return 0 if same else 1


def run_check(args: argparse.Namespace) -> int:
    """Check a library; exit 0 when every gait passes, 1 otherwise."""
    from exotools.gait.check import check_library
    from exotools.gait.library import GaitLibrary

    library = GaitLibrary.load(args.library)
    if not library.gaits:
        raise ExotoolsError(f"{args.library}: the library holds no gaits")
    checks = check_library(library)
    from exotools.cli.gait_stability_cmd import record_line

    for gait, c in zip(library.gaits, checks, strict=True):
        print(c.line())
        print(f"     solver: {_solver_record(gait.solver)}")
        if "variant_cone" in c.worst:
            print(f"     variants: {_variants_line(gait.solver.get('robust'), c.worst)}")
        for record in gait.stability:
            print(f"     stability: {record_line(gait.velocity, record)}")
    passed = sum(c.ok for c in checks)
    vs = library.velocities
    print(
        f"{passed}/{len(checks)} gaits pass the physical check "
        f"(velocities {vs[0]:.3f}..{vs[-1]:.3f} m/s)"
    )
    return 0 if passed == len(checks) else 1


def _variants_line(report, worst: dict) -> str:
    """A robust gait's variants: the checker's worst single-support figures, then the
    optimizer's record per variant (peak share of a drive's limit, CoP to the sole's edge)."""

    def number(value, fmt: str) -> str:
        ok = isinstance(value, int | float) and not isinstance(value, bool)
        return format(value, fmt) if ok else "?"

    torque = worst.get("variant_torque_limits")
    peak = 1.0 + torque if isinstance(torque, int | float) else None
    line = (
        f"checked: peak torque {number(peak, '.0%')} of a limit, cone "
        f"{number(worst.get('variant_cone'), '.1e')} (at most 0: inside with the CoP margin)"
    )
    if isinstance(report, dict):
        parts = [
            f"{name}: {number(r.get('peak_effort_share'), '.0%')} of a limit, CoP "
            f"{number(r.get('cop_to_edge_m'), '.4f')} m in"
            for name, r in report.items()
            if isinstance(r, dict)
        ]
        line += "; planned, " + "; ".join(parts)
    return line


def _solver_record(record: dict) -> str:
    """One line of a gait's solver record: how it ended and how optimal the answer is."""

    def number(key: str, fmt: str) -> str:
        value = record.get(key)
        return "–" if value is None else format(value, fmt)

    return (
        f"{record.get('name', '?')} {record.get('status', '?')}, "
        f"{number('iterations', 'd')} it, {number('time_s', '.1f')} s, "
        f"cost {number('cost', '.4g')}, primal {number('max_constraint_violation', '.1e')}, "
        f"dual {number('dual_infeasibility', '.1e')}, "
        f"complementarity {number('complementarity', '.1e')}"
    )


#: `gait show --cycles` bounds: a recording of more cycles than this is not worth its size
MAX_CYCLES = 100


def _stored_gait(library, velocity: float):
    if not library.gaits:
        raise ExotoolsError("the library holds no gaits (build some with `exotools gait build`)")
    try:
        return library.gait(velocity)
    except ExotoolsError:
        listing = ", ".join(f"{v:g}" for v in library.velocities)
        raise ExotoolsError(f"no gait at {velocity:g} m/s; the library has {listing}") from None


def run_show(args: argparse.Namespace) -> int:
    """Export a Meshcat animation of one stored gait."""
    from exotools.atomic import atomic_write_text
    from exotools.gait.library import GaitLibrary
    from exotools.gait.playback import sample_gait
    from exotools.model.loaders import load_pinocchio
    from exotools.simulation.meshcat_html import animation_html

    if not 1 <= args.cycles <= MAX_CYCLES:
        raise ExotoolsError(f"--cycles must be in [1, {MAX_CYCLES}], got {args.cycles}")
    check_writable(args.output)
    library = GaitLibrary.load(args.library)
    gait = _stored_gait(library, args.velocity)
    urdf = library.model["urdf"]
    times, configs = sample_gait(load_pinocchio(urdf), gait, cycles=args.cycles)
    atomic_write_text(args.output, animation_html(urdf, times, configs))
    print(f"wrote {args.output}")
    return 0


def run_changes(args: argparse.Namespace) -> int:
    """Per library and pair of neighbouring gaits, the largest jump over its domain switches."""
    import numpy as np

    from exotools.gait.gait_changes import gait_changes
    from exotools.gait.library import GaitLibrary

    for path in args.libraries:
        library = GaitLibrary.load(path)
        changes = gait_changes(library)
        print(f"{path}: the largest joint-reference jump at a switch into the next gait")
        for slower in sorted({c.slower for c in changes}):
            pair = [c for c in changes if c.slower == slower]
            worst = max(pair, key=lambda c: c.largest)
            joint = library.joint_names[int(np.argmax(np.abs(worst.jump)))]
            print(
                f"  {worst.slower:.3f} -> {worst.faster:.3f} m/s: {worst.largest:.4f} rad "
                f"({joint}, {worst.domain} -> {worst.next_domain})"
            )
        worst = max(changes, key=lambda c: c.largest)
        print(f"  largest: {worst.largest:.4f} rad, at {worst.slower:g} -> {worst.faster:g} m/s")
    return 0


def run_variants(args: argparse.Namespace) -> int:
    """Each model's single-support CoP and drive shares on the same gait of each library."""
    import numpy as np

    from exotools.gait.library import GaitLibrary
    from exotools.gait.plot import plot_variant_loads
    from exotools.gait.variant_loads import single_support_loads
    from exotools.model.variants import variant_specs
    from gait_opt.ensemble import ROBUST_FILE, load_robust

    if args.output is not None:
        check_writable(args.output)
        _check_figure_format(args.output)
    specs = variant_specs(load_robust(args.variants or ROBUST_FILE))
    rows, margins, sole = [], [], None
    for path in args.libraries:
        library = GaitLibrary.load(path)
        size = (library.contact.sole_half_length, library.contact.sole_half_width)
        if sole is not None and size != sole:
            raise ExotoolsError(f"{path}: its sole is not the first library's; nothing to compare")
        sole = size
        loads = single_support_loads(library, _stored_gait(library, args.velocity), specs)
        margin = float(library.options["contact"]["zmp_margin_m"])
        print(f"{path}, {args.velocity:g} m/s (its CoP margin {margin:.4f} m):")
        for load in loads:
            edge = load.cop_to_edge(*size)
            worst = int(np.argmin(edge))
            print(
                f"  {load.name:<20} CoP {edge[worst]:+.4f} m from the edge at τ "
                f"{load.phase[worst]:.2f}; drives at most {np.max(load.effort_share):.0%} "
                "of a limit"
            )
        rows.append((Path(path).stem, loads))
        margins.append(margin)
    if args.output is not None:
        plot_variant_loads(rows, *sole, margins, Path(args.output))
        print(f"wrote {args.output}")
    return 0


def _check_figure_format(output: str) -> None:
    """Refuse, before any work, an output whose extension matplotlib cannot write."""
    import shutil

    from matplotlib.figure import Figure

    formats = Figure().canvas.get_supported_filetypes()
    if shutil.which("xelatex") is None:  # matplotlib's pgf backend runs it
        formats.pop("pgf", None)
    extension = Path(output).suffix.lstrip(".").lower()
    if extension not in formats:
        raise ExotoolsError(
            f"-o {output}: matplotlib writes {', '.join(sorted(formats))}, not {extension!r}"
        )


def run_plot(args: argparse.Namespace) -> int:
    """Plot one stored gait into a PNG (or any format matplotlib knows by the extension)."""
    from exotools.gait.library import GaitLibrary
    from exotools.gait.plot import plot_gait

    check_writable(args.output)
    _check_figure_format(args.output)
    library = GaitLibrary.load(args.library)
    if args.stability:
        from exotools.stability.plot import plot_stability

        plot_stability(library, Path(args.output))
        print(f"wrote {args.output}")
        return 0
    gait = _stored_gait(library, args.velocity)
    plot_gait(library, gait, Path(args.output))
    print(f"wrote {args.output}")
    return 0
