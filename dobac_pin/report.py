"""Text tables and figure opening shared by the scenarios and the command line."""

from __future__ import annotations

import os
import sys
import webbrowser
from collections.abc import Iterable, Mapping
from pathlib import Path


def fmt_vector(values: Iterable[float], spec: str = ".4g") -> str:
    return "(" + ", ".join(format(x, spec) for x in values) + ")"


def metrics_table(
    runs: Mapping[str, dict], paper: Mapping[str, Iterable[float]] | None = None,
    joints: Iterable[str] | None = None,
) -> str:  # fmt: skip
    """Mz, mu and sigma per joint, one block each, a row per run; the paper's Mz beside."""
    first = next(iter(runs.values()))
    nv = len(first["Mz"])
    names = list(joints) if joints is not None else [f"joint {j + 1}" for j in range(nv)]
    names = [n if len(n) <= 11 else n[:10] + "." for n in names]
    width = max(12, *(len(k) + 2 for k in runs))
    lines = []
    for key, unit in (("Mz", "rad"), ("mu", "rad"), ("sigma", "rad")):
        head = f"{key + ' [' + unit + ']':<{width}}" + "".join(f"{n:>12}" for n in names)
        lines += [head, "-" * len(head)]
        for name, rec in runs.items():
            row = f"{name:<{width}}" + "".join(f"{x:>12.4g}" for x in rec[key])
            if key == "Mz" and paper and rec.get("controller") in paper:
                row += "   paper " + fmt_vector(paper[rec["controller"]])
            lines.append(row)
        lines.append("")
    return "\n".join(lines[:-1])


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


def scenario_parser(doc: str, out: str, duration: float, html: bool = True):
    """The options every scenario script shares: --out, --duration, --no-show, --quiet,
    --force (and --html DIR)."""
    import argparse

    parser = argparse.ArgumentParser(description=doc.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path(out))
    parser.add_argument("--duration", type=float, default=duration,
                        help=f"[s] (default {duration:g})")  # fmt: skip
    parser.add_argument("--no-show", action="store_true", help="do not open the figures")
    parser.add_argument("--quiet", action="store_true", help="no progress bars")
    parser.add_argument("--force", action="store_true", help="write into a non-empty --out")
    if html:
        parser.add_argument("--html", type=Path, metavar="DIR",
                            help="also write one self-contained Meshcat playback per run into DIR")  # fmt: skip
    return parser


def parse_scenario_args(parser, argv):
    """Parse, then refuse a non-positive duration or an --out that is a file, not writable,
    or not empty without --force (one line, exit status 2)."""
    from .cli import check_out_dir
    from .exceptions import DobacError

    args = parser.parse_args(argv)
    if not args.duration > 0:
        parser.error(f"--duration must be > 0, got {args.duration}")
    try:
        check_out_dir(args.out, args.force)
    except DobacError as exc:
        parser.exit(2, f"{parser.prog}: error: {exc}\n")
    return args
