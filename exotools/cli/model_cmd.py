"""`exotools model build|show`: write the URDF or a Meshcat preview of the standing model."""

from __future__ import annotations

import argparse

from exotools.atomic import atomic_write_text, check_writable
from exotools.cli.common import add_model_options, model_selection_from

_OUTPUT_HELP = "the file to write; missing folders on its path are created"


def register(subparsers) -> None:
    """Add the `model` command and its sub-commands."""
    model = subparsers.add_parser("model", help="build the lumped human + exoskeleton model")
    sub = model.add_subparsers(dest="model_command", required=True)
    build = sub.add_parser("build", help="write the model's URDF")
    add_model_options(build)
    build.add_argument("-o", "--output", required=True, metavar="FILE.urdf", help=_OUTPUT_HELP)
    build.set_defaults(run=run_build)
    show = sub.add_parser("show", help="write a self-contained Meshcat HTML of the standing model")
    add_model_options(show)
    show.add_argument("-o", "--output", required=True, metavar="FILE.html", help=_OUTPUT_HELP)
    show.set_defaults(run=run_show)


def run_build(args: argparse.Namespace) -> int:
    """Build the URDF and write it atomically (the output is checked before the build)."""
    check_writable(args.output)
    atomic_write_text(args.output, model_selection_from(args).urdf)
    print(f"wrote {args.output}")
    return 0


def run_show(args: argparse.Namespace) -> int:
    """Stand the model up and export the Meshcat scene as one HTML file."""
    from exotools.model.loaders import load_pinocchio
    from exotools.model.standing import standing_configuration
    from exotools.simulation.meshcat_html import standing_html

    check_writable(args.output)
    urdf = model_selection_from(args).urdf
    q = standing_configuration(load_pinocchio(urdf))
    atomic_write_text(args.output, standing_html(urdf, q))
    print(f"wrote {args.output}")
    return 0
