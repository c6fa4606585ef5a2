"""``dobac-pin compile``: compile the kernels once, ahead of the first run (the README's
set-up runs it), on every core; later runs load them from numba's cache."""

from __future__ import annotations

import time

from ..sim import native
from ..studies.precompile import precompile
from .arg_types import positive_int


def add_compile_parser(subparsers) -> None:
    cmd = subparsers.add_parser(
        "compile",
        help="compile the kernels ahead of the first run (once after installing)",
        description="Compile every compiled kernel a run can use (each controller's, the "
        "ticks', the batch's) into numba's on-disk cache, on every core, so that the "
        "first run loads them as later runs do instead of compiling them (tens of "
        "seconds). Run it once after installing; a run after an edit of the sources "
        "recompiles what changed by itself.",
    )
    cmd.add_argument(
        "--workers",
        type=positive_int("--workers"),
        default=None,
        metavar="N",
        help="processes compiling side by side (default: one per core)",
    )
    cmd.set_defaults(func=cmd_compile)


def cmd_compile(args) -> int:
    start = time.perf_counter()
    walls = precompile(args.workers)
    print(f"compiled {len(walls)} warm-up runs' kernels in {time.perf_counter() - start:.1f} s")
    on, why = native.status()
    print("the compiled tick loop (C++): " + ("on" if on else f"off: {why}"))
    return 0
