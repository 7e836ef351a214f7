"""`exotools crosscheck`: the paper's simulator (Jiminy, its own environment) beside Drake on
the same block, the same sole landing and a library's gaits under the same clock PD."""

from __future__ import annotations

import argparse
import math
import sys
import tempfile
from pathlib import Path

from exotools.errors import ExotoolsError

#: where `make jiminy` puts the Jiminy environment's interpreter
DEFAULT_JIMINY_PYTHON = ".venv-jiminy/bin/python"


#: the indexes `crosscheck` writes into its --raw folder beside the runs' arrays (.npz)
RAW_INDEXES = frozenset({"request.json", "jiminy.json"})


def register(sub) -> None:
    """Add `crosscheck` to the commands."""
    cc = sub.add_parser(
        "crosscheck",
        help="Jiminy (the paper's simulator) beside Drake: sliding block, sole landing, and a "
        "library's gaits under the same clock PD",
    )
    cc.add_argument("library", metavar="LIBRARY.json")
    cc.add_argument(
        "--velocities",
        metavar="V[,V...]",
        help="the stored gaits to replay (default: the terms' list, or every gait)",
    )
    cc.add_argument(
        "--terms", metavar="TOML", help="the terms (default exotools/crosscheck/terms.toml)"
    )
    cc.add_argument(
        "--jiminy-python",
        default=DEFAULT_JIMINY_PYTHON,
        metavar="PATH",
        help=f"the Jiminy environment's interpreter (default {DEFAULT_JIMINY_PYTHON}: make jiminy)",
    )
    cc.add_argument("--jobs", type=int, default=1, metavar="N", help="Drake walks at once")
    cc.add_argument("--out", required=True, metavar="DIR")
    cc.add_argument(
        "--raw",
        metavar="DIR",
        help="keep every run's arrays (.npz, a few MB a walk) here; default: a temporary folder",
    )
    cc.set_defaults(run=run_crosscheck_cmd)


def _velocities(text: str) -> list[float]:
    try:
        values = [float(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise ExotoolsError(f"--velocities: comma-separated numbers, not {text!r}") from None
    if not values or not all(math.isfinite(v) for v in values):
        raise ExotoolsError("--velocities: give at least one finite speed")
    return values


def run_crosscheck_cmd(args: argparse.Namespace) -> int:
    """Check everything, run both sides, write results.json, results.md and the figures."""
    from exotools.atomic import atomic_write_text, check_own_folder, check_writable_folder
    from exotools.crosscheck.report import figures, page
    from exotools.crosscheck.study import run_crosscheck
    from exotools.crosscheck.terms import TERMS_FILE, load_terms
    from exotools.gait.library import GaitLibrary

    try:
        terms = load_terms(args.terms or TERMS_FILE)
        library = GaitLibrary.load(args.library)
        if args.velocities:
            velocities = _velocities(args.velocities)
        else:
            velocities = list(terms.walk.velocities) or library.velocities
        for v in velocities:
            library.gait(v)
        if not 1 <= args.jobs <= 64:
            raise ExotoolsError("--jobs must be in [1, 64]")
        if not Path(args.jiminy_python).is_file():
            raise ExotoolsError(
                f"no Jiminy environment at {args.jiminy_python}: `make jiminy` creates it"
            )
        out = Path(args.out)
        check_writable_folder(out)
        if args.raw:
            check_writable_folder(Path(args.raw), "--raw")
            check_own_folder(
                args.raw,
                lambda e: e.is_file() and (e.suffix == ".npz" or e.name in RAW_INDEXES),
                "--raw",
            )
    except ExotoolsError as e:
        print(f"exotools crosscheck: {e}", file=sys.stderr)
        return 2
    from exotools.atomic_folder import locked

    with locked(out), tempfile.TemporaryDirectory() as scratch:
        raw = Path(args.raw) if args.raw else Path(scratch)
        record = run_crosscheck(
            args.library, out, raw, terms, velocities, args.jiminy_python, args.jobs
        )
        text = page(record)
        atomic_write_text(out / "results.md", text)
        figures(record, raw, out)
    print(text)
    return 0
