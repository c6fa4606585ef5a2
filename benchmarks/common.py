"""What the benchmark scripts share: interleaved timing, the machine record, the output."""

from __future__ import annotations

import json
import os
import platform
import sys
import time
from pathlib import Path

import numba
import numpy as np
import pinocchio as pin

from dobac_pin.io import write_json


def interleaved_us(fns, calls: int, blocks: int = 9) -> np.ndarray:
    """Mean cost in microseconds of ``calls`` calls of each function, measured in
    ``blocks`` rounds that take the functions in turn: shape (blocks, len(fns)). A
    machine whose speed drifts (a shared VM) then slows every function of a round alike,
    so per-round ratios are steadier than ratios of separate medians."""
    for fn in fns:
        fn()
    samples = np.empty((blocks, len(fns)))
    for b in range(blocks):
        for i, fn in enumerate(fns):
            t0 = time.perf_counter()
            for _ in range(calls):
                fn()
            samples[b, i] = (time.perf_counter() - t0) / calls * 1e6
    return samples


def machine() -> dict:
    cpu = platform.processor()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {
        "cpu": cpu,
        "cores": os.cpu_count(),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "pin": pin.__version__,
        "numba": numba.__version__,
    }


def emit(out: dict, path: Path | None) -> int:
    """Write ``out`` to the JSON file ``path`` (if given) and print it; the exit status."""
    if path:
        write_json(path, out)
    json.dump(out, sys.stdout, indent=1)
    print()
    return 0
