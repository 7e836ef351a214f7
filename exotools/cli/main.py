"""Entry point of the `exotools` command."""

from __future__ import annotations

import signal
import sys

from exotools import __version__
from exotools.cli import crosscheck_cmd, gait_cmd, model_cmd, simulate_cmd, study_cmd
from exotools.cli.common import Parser, UsageError, fail
from exotools.errors import ExotoolsError


def build_parser() -> Parser:
    """The full argument parser with every sub-command."""
    parser = Parser(
        prog="exotools",
        description="Model-based walking control of powered lower-limb exoskeletons.",
    )
    parser.add_argument("--version", action="version", version=f"exotools {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    model_cmd.register(sub)
    gait_cmd.register(sub)
    simulate_cmd.register(sub)
    study_cmd.register(sub)
    crosscheck_cmd.register(sub)
    return parser


class _TerminatedError(BaseException):
    """SIGTERM, raised where the command is, so that its locks and staging are undone (a
    BaseException, as KeyboardInterrupt: no `except Exception` of a case swallows it)."""


def _terminated(signum, frame) -> None:
    raise _TerminatedError


def main(argv: list[str] | None = None) -> int:
    """Run one command; bad input ends with a one-line message and exit status 2, and no
    command at all with the usage and the list of commands on stderr, also status 2."""
    argv = sys.argv[1:] if argv is None else argv
    parser = build_parser()
    if not argv:
        parser.print_help(sys.stderr)
        return 2
    try:
        args = parser.parse_args(argv)
        from exotools.provenance import commit_id

        commit_id()  # the checkout as it is before this command writes anything into it
        try:
            previous = signal.signal(signal.SIGTERM, _terminated)
        except ValueError:  # not the main thread: the caller's signals are its own
            return args.run(args)
        try:
            return args.run(args)
        finally:
            signal.signal(signal.SIGTERM, previous)
    except UsageError as e:
        return fail(str(e))
    except ExotoolsError as e:
        return fail(str(e))
    except KeyboardInterrupt:
        return fail("interrupted")
    except _TerminatedError:
        fail("terminated")
        return 128 + signal.SIGTERM
    except OSError as e:  # an output that cannot be written (full disk, read-only, /proc)
        where = f"{e.filename}: " if e.filename else ""
        return fail(f"{where}{e.strerror or e}")


if __name__ == "__main__":
    sys.exit(main())
