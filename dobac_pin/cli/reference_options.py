"""The command line's reference flags: ``--reference`` (a kind or a CSV file) and the
flags that shape a task-space path (``--frame``, ``--radius``, ``--plane``, ``--axis``,
``--length``, ``--period``); and the controller names of ``--controllers`` read without
regard to case."""

from __future__ import annotations

import argparse
import difflib
from pathlib import Path

from ..exceptions import ConfigError
from ..reference.paths import is_task_csv
from ..studies.references import TASK_SPACE_KINDS, ReferenceSpec

#: What ``--reference`` takes besides a CSV file.
REFERENCE_FLAG_KINDS = ("sine", "minjerk", "circle", "line")
#: The flags of a task-space path, with the reference kinds that take them.
PATH_FLAGS = {
    "frame": TASK_SPACE_KINDS,
    "radius": ("circle",),
    "plane": ("circle",),
    "period": ("circle", "line"),
    "axis": ("line",),
    "length": ("line",),
}


def add_reference_options(p: argparse.ArgumentParser, positive_float) -> None:
    """Add the reference flags to ``p``; ``positive_float(name)``: the options' checked
    type of a positive number."""
    p.add_argument(
        "--reference",
        help="sine (default), minjerk, circle, line (a path of --frame in task space, by "
        "differential IK), or a CSV file: rows t, q_1..q_n (joints), or under a header "
        "t,x,y,z[,qw,qx,qy,qz] (the frame's path)",
    )
    p.add_argument(
        "--frame",
        help="the frame a circle, line or task-space CSV moves (default: the arm's tool frame)",
    )
    p.add_argument(
        "--radius", type=positive_float("--radius"), help="circle radius [m] (default 0.1)"
    )
    p.add_argument(
        "--plane",
        choices=("xy", "yz", "xz"),
        help="world plane of the circle (default xy); it passes through the frame's home",
    )
    p.add_argument("--axis", choices=("x", "y", "z"), help="world axis of a line (default x)")
    p.add_argument("--length", type=float, help="line length [m], from home and back (default 0.2)")
    p.add_argument(
        "--period", type=positive_float("--period"), help="[s] of a circle or line (default 4)"
    )


def unknown_reference(text: str) -> ConfigError:
    """The error for a ``--reference`` that is neither a kind nor a CSV file."""
    close = difflib.get_close_matches(text.lower(), REFERENCE_FLAG_KINDS, n=2, cutoff=0.5)
    hint = f"did you mean {' or '.join(close)}? " if close else ""
    return ConfigError(
        "--reference",
        text,
        f"is no reference kind nor a CSV file: {hint}(valid: "
        f"{', '.join(REFERENCE_FLAG_KINDS)}, or a .csv file)",
    )


def reference_from_flags(args: argparse.Namespace, current) -> ReferenceSpec:
    """The reference of ``--reference`` and the path flags: a kind, or a CSV file (a joint
    one, or a frame's path under a t,x,y,z header); the path flags alone reshape the
    current (TOML file's) path."""
    text = args.reference
    if text is None:
        if not isinstance(current, ReferenceSpec) or current.kind not in TASK_SPACE_KINDS:
            flag = next(f for f in PATH_FLAGS if getattr(args, f, None) is not None)
            raise ConfigError(
                f"--{flag}", getattr(args, flag), "shapes a path: give --reference circle or line"
            )
        kind, params = current.kind, dict(current.params)
    elif text.lower() in REFERENCE_FLAG_KINDS:
        kind, params = text.lower(), {}
    elif text.lower().endswith(".csv") or Path(text).is_file():
        kind, params = ("waypoints" if is_task_csv(text) else "csv"), {"file": text}
    else:
        raise unknown_reference(text)
    for flag, kinds in PATH_FLAGS.items():
        value = getattr(args, flag, None)
        if value is None:
            continue
        if kind not in kinds:
            raise ConfigError(
                f"--{flag}", value, f"shapes a {' or '.join(kinds)} reference, not {kind}"
            )
        params[flag] = value
    return ReferenceSpec(kind, params)
