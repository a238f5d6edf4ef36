"""Entry point of the ``premonitor`` command.

Each subcommand lives in its own module under :mod:`premonitor.cli` exposing
``register(subparsers)``, which adds its parser and sets ``func`` (a callable
taking the parsed arguments and returning an exit code).  Bad input raises
:class:`~premonitor.io.errors.InputError` (or ``ValueError``), printed here as one
line with exit code 2.  A closed output pipe (``| head``) ends the command
quietly with exit code 141 (128 + SIGPIPE).  Negative numbers in scientific
notation (``--turn-rate -1e-12``) are values, not options.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from premonitor.cli.common import ArgumentParser, silence_stdout
from premonitor.io.errors import InputError

#: Exit code after a closed output pipe (128 + SIGPIPE, what a tool killed by SIGPIPE reports).
EXIT_BROKEN_PIPE = 141

SUBCOMMANDS = ("demo", "replay", "example", "reach", "precompute", "convert", "evaluate", "live",
               "report", "calibrate")


def build_parser() -> argparse.ArgumentParser:
    """Build the argument parser with every subcommand registered."""
    parser = ArgumentParser(
        prog="premonitor",
        description="Predictive runtime monitoring of vehicles: Bayesian input estimation "
                    "plus sound reachability, warning seconds ahead of a collision.")
    from premonitor import __version__
    parser.add_argument("--version", action="version", version=f"premonitor {__version__}")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in SUBCOMMANDS:
        try:
            module = importlib.import_module(f"premonitor.cli.{name}")
        except ModuleNotFoundError as exc:
            if exc.name != f"premonitor.cli.{name}":
                raise
            continue  # subcommand not built yet
        module.register(subparsers)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except BrokenPipeError:  # the reader went away (``| head``): stop quietly, as Unix tools do
        silence_stdout()
        return EXIT_BROKEN_PIPE
    except InputError as exc:
        print(f"premonitor {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except (ValueError, OSError) as exc:
        print(f"premonitor {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"premonitor {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
