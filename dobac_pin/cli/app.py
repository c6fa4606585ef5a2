"""The ``dobac-pin`` command line.

    dobac-pin simulate --robot NAME_OR_PATH [options]   run controllers on an arm
    dobac-pin robots                                    list the usable example-robot-data arms
    dobac-pin play RESULT.npz [--html FILE | --meshcat] play a saved run in the browser
    dobac-pin sweep --robot R --grid payload=0,1 ...    a resumable grid of runs
    dobac-pin paper simulation|payload [--out DIR]      the paper's Sec. 4.1 and 4.2 studies

Bad input prints one line saying what is wrong and exits with status 2; never a traceback.
"""

from __future__ import annotations

import argparse
import signal
import sys
import threading
import warnings

from ..exceptions import DobacError
from .paper import add_paper_parser
from .play import add_play_parser
from .robots import add_robots_parser
from .simulate import add_simulate_parser
from .sweep import add_sweep_parser

PROG = "dobac-pin"


class UsageError(DobacError):
    """A command-line argument has a bad value."""


class Parser(argparse.ArgumentParser):
    """argparse that reports a usage error in one line (and exit status 2)."""

    def error(self, message: str):  # noqa: D401
        raise UsageError(f"{self.prog}: {message} (see {self.prog} --help)")


def build_parser() -> Parser:
    parser = Parser(prog=PROG, description="DOBAC learning control on any URDF arm (Pinocchio).")
    sub = parser.add_subparsers(dest="command", parser_class=Parser, metavar="COMMAND")
    add_simulate_parser(sub)
    add_robots_parser(sub)
    add_play_parser(sub)
    add_sweep_parser(sub)
    add_paper_parser(sub)
    return parser


def _terminate(signum, frame):
    """SIGTERM ends the command as Ctrl-C does: context managers close (a live viewer's
    server, a sweep's pool) on the way out."""
    raise SystemExit(128 + signum)


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    """A warning on the command line: one line, as the errors are, no source location."""
    print(f"{PROG}: warning: {message}", file=sys.stderr)


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    shown, warnings.showwarning = warnings.showwarning, _show_warning
    if threading.current_thread() is threading.main_thread():
        previous = signal.signal(signal.SIGTERM, _terminate)
    else:  # pragma: no cover - main() called from a thread (a test harness)
        previous = None
    try:
        args = parser.parse_args(argv)
        if args.command is None:
            parser.print_help()
            return 2
        return args.func(args)
    except DobacError as exc:
        print(f"{PROG}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"{PROG}: interrupted", file=sys.stderr)
        return 130
    finally:
        warnings.showwarning = shown
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


if __name__ == "__main__":
    sys.exit(main())
