"""The ``ahrs-viz`` command line: the entry point; each command lives in ``ahrs_viz/commands/``.

Every user error (missing file, unknown format or filter, bad option) ends with one line on stderr
and a non-zero exit status (2: bad command line, 1: anything else), never a traceback.
``ahrs-viz`` alone is ``ahrs-viz demo``.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import os
import sys
from typing import NoReturn

from . import __version__
from .commands import PROG
from .errors import UsageError, UserError

# The commands in the order --help lists them; each is ahrs_viz/commands/<name>.py with add_parser().
COMMANDS = (
    "demo",
    "replay",
    "process",
    "export",
    "eval",
    "filters",
    "simulate",
    "track",
    "calibrate",
    "live",
    "devices",
    "fake-device",
)
EXIT_USAGE = 2
EXIT_ERROR = 1


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors."""

    def error(self, message: str) -> NoReturn:
        raise UsageError(f"{message} (see '{self.prog} --help')")


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog=PROG, description="Attitude and heading from IMU data, live in the browser.")
    p.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    p.add_argument("-v", "--verbose", action="store_true", help="log more")
    sub = p.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for name in COMMANDS:
        importlib.import_module(f".commands.{name.replace('-', '_')}", __package__).add_parser(sub)
    return p


def main(argv: list[str] | None = None) -> int:
    as_program = argv is None  # (a test calls main with its arguments, in its own process)
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or (argv[0].startswith("-") and argv[0] not in ("-h", "--help", "--version", "-v", "--verbose")):
        argv.insert(0, "demo")
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
        if args.command is None:  # only global flags were given
            args = parser.parse_args(argv + ["demo"])
        logging.basicConfig(
            level=logging.INFO if args.verbose else logging.WARNING, format=f"{PROG}: %(levelname)s: %(message)s"
        )
        status = int(args.func(args) or 0)
        if as_program and getattr(args, "done_exit", False):
            # a batch command whose files are written and closed: skip the interpreter's teardown
            # (0.15-0.2 s once numba's compiled code is loaded; issue 22)
            sys.stdout.flush()
            sys.stderr.flush()
            os._exit(status)
        return status
    except UsageError as e:
        print(f"{PROG}: error: {e}", file=sys.stderr)
        return EXIT_USAGE
    except UserError as e:
        print(f"{PROG}: error: {e}", file=sys.stderr)
        return EXIT_ERROR
    except KeyboardInterrupt:
        return 130
    except BrokenPipeError:
        return 0


if __name__ == "__main__":
    raise SystemExit(main())
