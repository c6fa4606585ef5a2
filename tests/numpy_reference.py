"""The numpy reference the tests hold the package to: benchmarks/numpy_controller1.py,
Controller 1 and its plant (classical RK4 on ``pin.aba``) written the plain way, numpy
and Pinocchio in a Python loop. One implementation of each, which the benchmark runs
and the tests import from here."""

from __future__ import annotations

import functools
import importlib.util
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


@functools.cache
def numpy_controller1():
    """The module benchmarks/numpy_controller1.py (loaded once)."""
    spec = importlib.util.spec_from_file_location(
        "numpy_controller1", ROOT / "benchmarks" / "numpy_controller1.py"
    )
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def rk4_step(accel, t, q, v, u, dt):
    """One classical RK4 step of q' = v, v' = accel(t, q, v, u) over dt, u held."""
    return numpy_controller1().rk4_step(accel, t, q, v, u, dt)
