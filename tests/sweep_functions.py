"""Functions the sweep tests run in worker processes (importable by name)."""

import os
import time
from pathlib import Path

import numpy as np


def square(params):
    if params["x"] < 0:
        raise ValueError(f"negative x: {params['x']}")
    return {"y": params["x"] ** 2, "arr": np.arange(2) * params["x"]}


def slow_logged(params):
    """Sleep, then leave a marker file per call (to count how often each set ran)."""
    time.sleep(params.get("sleep", 0.1))
    Path(params["log"], f"{params['i']}-{os.getpid()}-{time.monotonic_ns()}").touch()
    return {"i": params["i"]}


def square_batch(chunk):
    """A batched square: fails as a whole if any set is negative."""
    if any(p["x"] < 0 for p in chunk):
        raise ValueError("a negative x in the chunk")
    return [{"y": p["x"] ** 2, "arr": [0, p["x"]], "batched": True} for p in chunk]
