"""The example-robot-data models that load as fixed-base models, arms apart from the rest.

An *arm* is a serial chain from the base (2 to :data:`MAX_ARM_JOINTS` joints), ending in
one end effector: at most a gripper after the chain, i.e. branches of at most
:data:`MAX_FINGER_JOINTS` joints each and :data:`MAX_GRIPPER_JOINTS` in all (Panda's
two fingers). Hands (several fingers from the palm), two-armed or humanoid upper bodies
and mobile manipulators with a head branch are *other fixed-base models*.

Loading every candidate takes tens of seconds, so the list is cached per
example-robot-data and Pinocchio version (in $XDG_CACHE_HOME/dobac-pin).
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

import pinocchio as pin

from ..io import write_json
from .loader import fixed_base_candidates, load_arm
from .validate import MimicJointError

CACHE_FORMAT = 2  # 2: each entry has "kind" ("arm" or "other") and "why"
MAX_ARM_JOINTS = 10  # a 7-joint arm with a 2-finger gripper has 9
MAX_FINGER_JOINTS = 2  # joints of one gripper finger
MAX_GRIPPER_JOINTS = 4


def _cache_file() -> Path:
    try:
        erd = version("example-robot-data")
    except PackageNotFoundError:  # pragma: no cover
        erd = "unknown"
    root = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "dobac-pin"
    # "-mimic": the lists written before mimic joints were refused did not lock them.
    return root / f"robots-v{CACHE_FORMAT}-erd{erd}-pin{pin.__version__}-mimic.json"


def _subtree(children: dict[int, list[int]], j: int) -> list[int]:
    out, stack = [], [j]
    while stack:
        k = stack.pop()
        out.append(k)
        stack += children[k]
    return out


def classify(model: pin.Model) -> tuple[str, str]:
    """("arm", shape) or ("other", why) for a fixed-base model, from its joint tree (see
    the module's docstring): e.g. ("arm", "7-joint chain + 2-joint gripper"),
    ("other", "4 branches from the base (a hand?)")."""
    children: dict[int, list[int]] = {j: [] for j in range(model.njoints)}
    for j in range(1, model.njoints):
        children[int(model.parents[j])].append(j)
    joints = model.njoints - 1
    roots = children[0]
    if len(roots) != 1:
        return "other", f"{len(roots)} branches from the base (a hand, or several limbs)"
    chain = [roots[0]]
    while len(children[chain[-1]]) == 1:
        chain.append(children[chain[-1]][0])
    branches = [_subtree(children, k) for k in children[chain[-1]]]
    gripper = sum(len(b) for b in branches)
    if len(chain) < 2:
        return "other", f"branches into {len(branches)} after its first joint"
    if branches and (
        max(len(b) for b in branches) > MAX_FINGER_JOINTS or gripper > MAX_GRIPPER_JOINTS
    ):
        return "other", (
            f"branches into {len(branches)} limbs of {', '.join(str(len(b)) for b in branches)} "
            f"joints after a {len(chain)}-joint chain"
        )
    if joints > MAX_ARM_JOINTS:
        return "other", f"{joints} joints (an arm has at most {MAX_ARM_JOINTS})"
    shape = f"{len(chain)}-joint chain"
    return "arm", shape + (f" + {gripper}-joint gripper" if gripper else "")


def list_fixed_base_models(
    refresh: bool = False, progress: Callable[[int, int], None] | None = None
) -> list[dict]:
    """example-robot-data models that load as fixed-base models: {"name", "kind" ("arm"
    or "other"), "why" (the chain's shape, or why it is no arm), "joints", "nq", "nv"}.

    Loading every candidate takes tens of seconds, so the list is cached per
    example-robot-data and Pinocchio version (in $XDG_CACHE_HOME/dobac-pin);
    ``refresh`` rebuilds it. ``progress(done, total)`` is called as the models load
    (not when the cache answers). A model with mimic joints is listed with the ``lock``
    it needs (the mimic joints, which load_arm refuses unlocked).
    """
    cache = _cache_file()
    if not refresh and cache.is_file():
        try:
            return json.loads(cache.read_text())
        except (OSError, ValueError):
            pass  # a damaged cache is rebuilt
    models = []
    candidates = fixed_base_candidates()
    for done, robot in enumerate(candidates):
        if progress is not None:
            progress(done, len(candidates))
        lock = []
        try:
            try:
                arm = load_arm(robot, unlock=True)  # the whole model, its gripper too
            except MimicJointError as exc:
                lock = [joint for joint, _ in exc.joints]
                arm = load_arm(robot, lock=lock, unlock=True)
        except Exception:  # noqa: BLE001 - a model that does not load is not listed
            continue
        kind, why = classify(arm.model)
        entry = {
            "name": robot,
            "kind": kind,
            "why": why,
            "joints": arm.model.njoints - 1,
            "nq": arm.nq,
            "nv": arm.nv,
        }
        models.append({**entry, "lock": lock} if lock else entry)
    if progress is not None:
        progress(len(candidates), len(candidates))
    try:
        write_json(cache, models)
    except OSError:
        pass  # no writable cache folder: the list is still right
    return models


def list_fixed_base_arms(refresh: bool = False, progress=None) -> list[dict]:
    """The arms of :func:`list_fixed_base_models` (kind "arm")."""
    return [m for m in list_fixed_base_models(refresh, progress) if m.get("kind", "arm") == "arm"]
