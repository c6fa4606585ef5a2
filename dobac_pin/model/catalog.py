"""The example-robot-data models that load as usable fixed-base arms.

Loading every candidate takes tens of seconds, so the list is cached per
example-robot-data and Pinocchio version (in $XDG_CACHE_HOME/dobac-pin).
"""

from __future__ import annotations

import json
import os
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

import pinocchio as pin

from ..io import write_json
from .loader import fixed_base_candidates, load_arm
from .validate import MimicJointError


def _cache_file() -> Path:
    try:
        erd = version("example-robot-data")
    except PackageNotFoundError:  # pragma: no cover
        erd = "unknown"
    root = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "dobac-pin"
    # "-mimic": the lists written before mimic joints were refused did not lock them.
    return root / f"robots-erd{erd}-pin{pin.__version__}-mimic.json"


def list_fixed_base_arms(refresh: bool = False) -> list[dict]:
    """example-robot-data models that load as usable fixed-base arms, with their sizes.

    Loading every candidate takes tens of seconds, so the list is cached per
    example-robot-data and Pinocchio version (in $XDG_CACHE_HOME/dobac-pin);
    ``refresh`` rebuilds it. A model with mimic joints is listed with the ``lock`` it
    needs (the mimic joints, which load_arm refuses unlocked).
    """
    cache = _cache_file()
    if not refresh and cache.is_file():
        try:
            return json.loads(cache.read_text())
        except (OSError, ValueError):
            pass  # a damaged cache is rebuilt
    arms = []
    for robot in fixed_base_candidates():
        lock = []
        try:
            try:
                arm = load_arm(robot)
            except MimicJointError as exc:
                lock = [joint for joint, _ in exc.joints]
                arm = load_arm(robot, lock=lock)
        except Exception:  # noqa: BLE001 - a model that does not load is not listed
            continue
        entry = {"name": robot, "nq": arm.nq, "nv": arm.nv, "joints": arm.model.njoints - 1}
        arms.append({**entry, "lock": lock} if lock else entry)
    try:
        write_json(cache, arms)
    except OSError:
        pass  # no writable cache folder: the list is still right
    return arms
