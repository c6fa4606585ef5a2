"""What every scenario script shares: its options, its output folder, opening its figures.

The scenarios (``scenarios/*.py``) are thin: they parse these options, wire a study's
runs to the figures and the report, and print a table; the logic lives in the package
(the paper's two studies entirely: ``dobac-pin paper``, :mod:`.paper`).
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import webbrowser
from collections.abc import Iterable
from pathlib import Path

from .._validation import check_writable
from ..exceptions import ConfigError, DobacError
from ..io import prepare_out_dir
from .arg_types import refuse_repeats


def has_display() -> bool:
    return sys.platform in ("darwin", "win32") or bool(
        os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
    )


def show(paths: Iterable[Path]) -> None:
    """Open written figures in the desktop's viewer; says so when there is no display."""
    paths = list(paths)
    if not has_display():
        print(f"(no display: {len(paths)} figure(s) written, not shown)")
        return
    for p in paths:
        webbrowser.open(Path(p).resolve().as_uri())


def add_scenario_options(
    parser: argparse.ArgumentParser, out: str, duration: float, html: bool = True
) -> None:
    """The options every scenario and ``dobac-pin paper`` study shares: --out, --duration,
    --no-show, --quiet, --force (and --html DIR)."""
    parser.add_argument(
        "--out", type=Path, default=Path(out), help=f"the output folder (default {out})"
    )
    parser.add_argument(
        "--duration",
        type=float,
        default=duration,
        help=f"length of each run [s] (default {duration:g})",
    )
    parser.add_argument("--no-show", action="store_true", help="do not open the figures")
    parser.add_argument("--quiet", action="store_true", help="no progress bars")
    parser.add_argument("--force", action="store_true", help="write into a non-empty --out")
    if html:
        parser.add_argument(
            "--html",
            type=Path,
            metavar="DIR",
            help="also write one self-contained Meshcat playback per run into DIR",
        )


def scenario_parser(
    doc: str, out: str, duration: float, html: bool = True
) -> argparse.ArgumentParser:
    """A scenario script's parser: its docstring's first line and the shared options."""
    parser = refuse_repeats(argparse.ArgumentParser(description=doc.splitlines()[0]))
    add_scenario_options(parser, out, duration, html)
    return parser


def check_scenario_args(args: argparse.Namespace) -> None:
    """Refuse a duration that is not finite and > 0, or an --out that is a file or not
    writable (a ConfigError, before anything runs). Creates nothing: the caller makes the
    folder (:func:`dobac_pin.io.prepare_out_dir`, which refuses a non-empty one without
    --force) once everything else is checked."""
    if not (math.isfinite(args.duration) and args.duration > 0):
        raise ConfigError("--duration", args.duration, "must be finite and > 0 [s]")
    check_writable("--out", args.out, folder=True)


def parse_scenario_args(parser: argparse.ArgumentParser, argv) -> argparse.Namespace:
    """Parse, :func:`check_scenario_args`, then make the --out folder (a refusal: one
    line, exit status 2)."""
    args = parser.parse_args(argv)
    try:
        check_scenario_args(args)
        prepare_out_dir(args.out, args.force)
    except DobacError as exc:
        parser.exit(2, f"{parser.prog}: error: {exc}\n")
    return args
