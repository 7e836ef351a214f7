"""Pieces shared by the sub-commands: argument parsing that fails in one line, model options."""

from __future__ import annotations

import argparse
import sys
from typing import NoReturn

from exotools import paths
from exotools.model.params import ModelSpec, ModelValueError, nominal_spec


class UsageError(Exception):
    """Bad command-line usage (reported in one line, exit status 2)."""


class Parser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are exceptions, not usage dumps and exits."""

    def error(self, message: str) -> NoReturn:
        """Raise instead of printing the usage text."""
        raise UsageError(f"{self.prog}: {message}")


def add_model_options(parser: argparse.ArgumentParser) -> None:
    """The options that select the model: patient, variant and parameter files."""
    g = parser.add_argument_group("model")
    g.add_argument("--patient-mass", type=float, metavar="KG", help="patient mass (default 60)")
    g.add_argument(
        "--patient-height", type=float, metavar="M", help="patient height (default 1.75)"
    )
    g.add_argument("--pelvis-mass-delta", type=float, metavar="KG", help="mass added to the pelvis")
    g.add_argument(
        "--pelvis-com-offset", type=float, metavar="M", help="forward shift of the pelvis COM"
    )
    g.add_argument(
        "--allow-overweight", action="store_true", help="build patients above the device limit"
    )
    g.add_argument(
        "--device-file", default=str(paths.DEVICE_FILE), metavar="TOML", help="device parameters"
    )
    g.add_argument(
        "--patient-file", default=str(paths.PATIENT_FILE), metavar="TOML", help="patient parameters"
    )
    g.add_argument(
        "--robot",
        metavar="TOML",
        help="a robot description (any biped, e.g. models/talos.toml) instead of the exoskeleton",
    )


def model_spec_from(args: argparse.Namespace) -> ModelSpec:
    """The validated model selected by the options of :func:`add_model_options`; a value out
    of bounds is reported under its option's name."""
    spec = nominal_spec(args.device_file, args.patient_file, args.allow_overweight)
    try:
        return spec.with_options(
            patient_mass_kg=args.patient_mass,
            patient_height_m=args.patient_height,
            pelvis_mass_delta_kg=args.pelvis_mass_delta,
            pelvis_com_offset_m=args.pelvis_com_offset,
        )
    except ModelValueError as e:
        option = e.field.removesuffix("_kg").removesuffix("_m")  # patient_mass_kg: --patient-mass
        if getattr(args, option, None) is None:  # the value came from --patient-file
            raise
        raise ModelValueError(e.field, f"--{option.replace('_', '-')}: {e}") from None


PATIENT_OPTIONS = ("patient_mass", "patient_height", "pelvis_mass_delta", "pelvis_com_offset")


def refuse_patient_options_with_robot(args: argparse.Namespace) -> None:
    """The patient and variant options build the exoskeleton; with `--robot` they are an error."""
    from exotools.errors import ExotoolsError

    given = [o for o in PATIENT_OPTIONS if getattr(args, o, None) is not None]
    if getattr(args, "robot", None) and given:
        flag = "--" + given[0].replace("_", "-")
        raise ExotoolsError(f"{flag} applies to the exoskeleton model, not to --robot")


def model_selection_from(args: argparse.Namespace):
    """The ModelSelection of :func:`add_model_options`: the exoskeleton, or `--robot`."""
    from exotools.model import selection

    refuse_patient_options_with_robot(args)
    if getattr(args, "robot", None):
        return selection.robot(args.robot)
    return selection.exoskeleton(model_spec_from(args))


def fail(message: str) -> int:
    """Print a one-line error and return the exit status for bad input."""
    print(f"exotools: error: {message}", file=sys.stderr)
    return 2


def add_executor_options(parser: argparse.ArgumentParser, jobs_help: str) -> None:
    """Where independent work runs: local processes, a Dask scheduler or a loopback cluster."""
    parser.add_argument("--jobs", type=int, metavar="N", help=f"{jobs_help} (default 1)")
    parser.add_argument("--scheduler", metavar="ADDRESS", help="run on this Dask scheduler")
    parser.add_argument(
        "--dask-local",
        type=int,
        metavar="N",
        help="start a loopback Dask LocalCluster of N workers (bound to 127.0.0.1, no "
        "dashboard: the HTTP port every Dask scheduler opens serves nothing)",
    )


def executor_choice_from(args: argparse.Namespace):
    """The validated ExecutorChoice of :func:`add_executor_options`."""
    from exotools.errors import ExotoolsError
    from exotools.executor import MAX_LOCAL_WORKERS, ExecutorChoice

    given = [
        flag
        for flag, value in (("--jobs", args.jobs), ("--scheduler", args.scheduler),
                            ("--dask-local", args.dask_local))
        if value is not None
    ]  # fmt: skip
    if len(given) > 1:
        raise ExotoolsError(
            f"{given[0]} and {given[1]} choose two places to run: give one of --jobs, "
            "--scheduler and --dask-local"
        )
    args.jobs = 1 if args.jobs is None else args.jobs  # what the commands read after this
    if not 1 <= args.jobs <= MAX_LOCAL_WORKERS:
        raise ExotoolsError(f"--jobs must be in [1, {MAX_LOCAL_WORKERS}]")
    if args.dask_local is not None and not 1 <= args.dask_local <= MAX_LOCAL_WORKERS:
        raise ExotoolsError(f"--dask-local must be in [1, {MAX_LOCAL_WORKERS}]")
    return ExecutorChoice(jobs=args.jobs, scheduler=args.scheduler, dask_local=args.dask_local)
