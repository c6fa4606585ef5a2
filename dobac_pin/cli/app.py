"""The ``dobac-pin`` command line.

    dobac-pin simulate --robot NAME_OR_PATH [options]   run controllers on an arm
    dobac-pin robots                                    list the usable example-robot-data arms
    dobac-pin play RESULT.npz [--html FILE | --meshcat] play a saved run in the browser
    dobac-pin sweep --robot R --grid payload=0,1 ...    a resumable grid of runs
    dobac-pin paper simulation|payload [--out DIR]      the paper's Sec. 4.1 and 4.2 studies
    dobac-pin arena [--duration S] [--out DIR] ...      the controller arena (docs/arena.md)
    dobac-pin tune --robot R [--budget 3] ...           each controller tuned (docs/tuning.md)
    dobac-pin learn --robot R [--episodes 10] ...       the learning study (docs/learning.md)
    dobac-pin compile [--workers N]                     compile the kernels ahead (set-up)

Bad input prints one line saying what is wrong and exits with status 2; never a traceback.
A closed standard output (``dobac-pin ... | head``) does not stop a command: what it
prints goes nowhere from then on, every file is still written, and the exit status is the
command's own. A warning is one line, ``dobac-pin: warning: ...``.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import signal
import sys
import threading
import warnings

from ..exceptions import DobacError, one_line
from .arena import add_arena_parser
from .arg_types import refuse_repeats
from .common import PROG
from .compile import add_compile_parser
from .learn import add_learn_parser
from .paper import add_paper_parser
from .play import add_play_parser
from .robots import add_robots_parser
from .simulate import add_simulate_parser
from .sweep import add_sweep_parser
from .tune import add_tune_parser


class UsageError(DobacError):
    """A command-line argument has a bad value."""


class Parser(argparse.ArgumentParser):
    """argparse that reports a usage error in one line (and exit status 2) and refuses a
    single-value option given twice (:class:`~dobac_pin.cli.arg_types.StoreOnce`): every
    command's parser is one (``parser_class``)."""

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        refuse_repeats(self)

    def error(self, message: str):  # noqa: D401
        # argparse's "argument --duration: " before a message that names the option
        # itself says it twice; main() prefixes the program's name once.
        head, sep, rest = message.partition(": ")
        if (
            sep
            and head.startswith("argument ")
            and any(rest.startswith(option) for option in head.removeprefix("argument ").split("/"))
        ):
            message = rest
        raise UsageError(f"{message} (see {self.prog} --help)")


def build_parser() -> Parser:
    parser = Parser(prog=PROG, description="DOBAC learning control on any URDF arm (Pinocchio).")
    sub = parser.add_subparsers(dest="command", parser_class=Parser, metavar="COMMAND")
    add_simulate_parser(sub)
    add_robots_parser(sub)
    add_play_parser(sub)
    add_sweep_parser(sub)
    add_paper_parser(sub)
    add_arena_parser(sub)
    add_tune_parser(sub)
    add_learn_parser(sub)
    add_compile_parser(sub)
    return parser


def _terminate(signum, frame):
    """SIGTERM ends the command as Ctrl-C does: context managers close (a live viewer's
    server, a sweep's pool) on the way out, and it says so in one line."""
    with contextlib.suppress(OSError, ValueError):
        print(f"{PROG}: terminated", file=sys.stderr)
    raise SystemExit(128 + signum)


class PipeGuard:
    """A text stream that outlives its reader (``dobac-pin ... | head``): on a broken pipe,
    its file descriptor is pointed at os.devnull, and the command goes on."""

    def __init__(self, stream) -> None:
        self.stream = stream

    def write(self, text: str) -> int:
        try:
            return self.stream.write(text)
        except BrokenPipeError:
            self._to_devnull()
            return len(text)

    def flush(self) -> None:
        try:
            self.stream.flush()
        except BrokenPipeError:
            self._to_devnull()

    def _to_devnull(self) -> None:
        try:
            fd = self.stream.fileno()
        except (AttributeError, OSError, ValueError):  # not a file (a test's capture)
            return
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, fd)  # (also what Python's final flush writes to)
        os.close(devnull)
        with contextlib.suppress(OSError):
            self.stream.flush()  # what was buffered goes to devnull now

    def __getattr__(self, name):  # isatty, fileno, encoding...
        return getattr(self.stream, name)


@contextlib.contextmanager
def _guarded_output():
    """Standard output and error through PipeGuard, warnings in one line, for a command."""
    saved = sys.stdout, sys.stderr
    sys.stdout, sys.stderr = PipeGuard(sys.stdout), PipeGuard(sys.stderr)
    with warnings.catch_warnings():
        warnings.showwarning = _show_warning
        try:
            yield
        finally:
            for stream in (sys.stdout, sys.stderr):
                stream.flush()
            sys.stdout, sys.stderr = saved


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    """A warning on the command line: one line, as the errors are, no source location."""
    print(f"{PROG}: warning: {one_line(message)}", file=sys.stderr)


def _quiet_teardown_hook(previous):
    def hook(args) -> None:
        """An executor's management thread that fails as an interrupted sweep's futures
        are cancelled (concurrent.futures raises InvalidStateError or BrokenProcessPool
        there, a CPython teardown race) says nothing: the command already said
        "interrupted". Any other thread's error is reported as before."""
        from concurrent.futures import InvalidStateError
        from concurrent.futures.process import BrokenProcessPool

        if not issubclass(args.exc_type, InvalidStateError | BrokenProcessPool):
            previous(args)

    hook.quiet_teardown = True
    return hook


def quiet_teardown() -> None:
    """The teardown races of concurrent.futures print no traceback when a command's
    sweep is interrupted (installed once, for the process)."""
    if not getattr(threading.excepthook, "quiet_teardown", False):
        threading.excepthook = _quiet_teardown_hook(threading.excepthook)


def main(argv: list[str] | None = None) -> int:
    with _guarded_output():
        return _main(argv)


def _main(argv: list[str] | None) -> int:
    parser = build_parser()
    quiet_teardown()  # before any pool exists: the race can come before the interrupt's line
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
        print(f"{PROG}: error: {one_line(exc)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"{PROG}: interrupted", file=sys.stderr)
        if argv is None and threading.current_thread() is threading.main_thread():
            # the command line itself (not a caller's main([...])): a second Ctrl-C while
            # the interpreter joins the pools' threads on its way out ends it at once,
            # quietly, instead of printing threading's "Exception ignored" traceback
            signal.signal(signal.SIGINT, lambda signum, frame: os._exit(130))
        return 130
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


if __name__ == "__main__":
    sys.exit(main())
