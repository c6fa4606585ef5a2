"""A run as a Meshcat animation: the frames to show and the ``set_animation`` that plays them.

Frames are the run's samples nearest k / fps. Each node of the scene gets a position and a
quaternion track (the only kinds meshcat's animations carry) from its placement per frame,
as Pinocchio sets it (oMg . diag(meshScale)). The scale is no track: it is the one the
node's first ``set_transform`` gave it, which three.js keeps while the animation moves
position and quaternion; the rotation is split from the scale as three.js splits a
matrix, so that the animated node is the placement exactly.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from .._validation import check_allocation, memory_budget
from ..exceptions import ConfigError
from ..sim.result import SimulationResult
from .scene import ArmScene, rerooted

# What one scene node costs per frame while a playback page is built: its position,
# quaternion and scale as Python floats in the keyframe lists, the packed and the JSON
# text [bytes] (measured: 1.4 kB, 20001 frames of 12 nodes, peak RSS up 340 MB).
NODE_FRAME_BYTES = 2000


def check_playback(arm, duration: float, fps: float, sample_rate: float | None = None) -> int:
    """The number of frames of a playback of ``duration`` s at ``fps``, after refusing a
    frame rate above the run's ``sample_rate`` [samples/s] (its frames would repeat
    samples) and (:func:`~dobac_pin._validation.check_allocation`) a playback whose
    keyframes (the arm's visual nodes and their ghost) exceed the memory budget; called
    before any run."""
    if not (math.isfinite(fps) and fps > 0):
        raise ConfigError("fps", fps, "must be finite and > 0 [frames/s]")
    if sample_rate is not None and fps > sample_rate * (1 + 1e-9):
        raise ConfigError(
            "--fps",
            fps,
            f"is above the run's {sample_rate:.6g} samples/s (every frame "
            f"beyond would repeat a sample): give --fps <= {sample_rate:.6g}",
        )
    frames = math.floor(duration * fps + 1e-9) + 1
    visual = getattr(arm, "visual_model", None)
    nodes = 2 * max(1, visual.ngeoms if visual is not None else arm.model.nframes)
    check_allocation(
        f"a playback of {duration:g} s at {fps:g} frames/s ({frames:.4g} frames of {nodes} nodes)",
        float(frames) * nodes * NODE_FRAME_BYTES,
        f"a lower --fps (at most {max_fps(duration, nodes):.3g} here) or a shorter run",
    )
    return frames


def max_fps(duration: float, nodes: int) -> float:
    """The highest frame rate whose playback of ``duration`` s fits the memory budget."""
    return memory_budget() / (nodes * NODE_FRAME_BYTES) / max(duration, 1e-9)


def frame_indices(result: SimulationResult, fps: float) -> tuple[np.ndarray, np.ndarray]:
    """Frame times k / fps [s] over the run and the index of the sample nearest each."""
    if not (math.isfinite(fps) and fps > 0):
        raise ConfigError("fps", fps, "must be finite and > 0 [frames/s]")
    if result.n == 0:
        raise ConfigError("result", result.controller or "run", "has no samples to play")
    t = np.asarray(result.t, dtype=float)
    count = int(math.floor((t[-1] - t[0]) * fps + 1e-9)) + 1
    times = t[0] + np.arange(count) / fps
    idx = np.clip(np.searchsorted(t, times), 1, len(t) - 1) if len(t) > 1 else np.zeros(count, int)
    if len(t) > 1:
        idx = np.where(np.abs(t[idx - 1] - times) <= np.abs(t[idx] - times), idx - 1, idx)
    return times, idx.astype(int)


def decompose(matrix: np.ndarray) -> tuple[list[float], list[float], list[float]]:
    """(position, quaternion x y z w, scale) of a 4x4 placement, as three.js's
    ``Matrix4.decompose`` splits it (a mirroring scale flips the first axis' scale)."""
    m = np.asarray(matrix, dtype=float)
    scale = np.linalg.norm(m[:3, :3], axis=0)
    if np.linalg.det(m[:3, :3]) < 0:
        scale[0] = -scale[0]
    xyzw = pin.Quaternion(m[:3, :3] / scale).normalized().coeffs()
    return [float(x) for x in m[:3, 3]], [float(x) for x in xyzw], [float(x) for x in scale]


def node_placements(scene: ArmScene, roots_qs: dict[str, np.ndarray]) -> dict[str, list]:
    """{node path: its 4x4 placement per frame}, for each root (ROBOT, GHOST) along its
    configurations."""
    out: dict[str, list] = {}
    for root, qs in roots_qs.items():
        for q in qs:
            for path, matrix in scene.placements(q).items():
                out.setdefault(rerooted(path, root), []).append(matrix)
    return out


def _track(name: str, kind: str, values: list) -> dict:
    """A keyframe track, key times in frames (meshcat's clips scale them by 1 / fps)."""
    return {
        "name": name,
        "type": kind,
        "keys": [{"time": k, "value": v} for k, v in enumerate(values)],
    }


def animation_command(placements: dict[str, list], fps: float, play: bool = True) -> dict:
    """One ``set_animation`` (the command meshcat's ``SetAnimation`` lowers to) moving each
    node through its placements, one per frame."""
    animations = []
    for path, matrices in placements.items():
        split = [decompose(m) for m in matrices]
        tracks = [
            _track(".position", "vector3", [p for p, _, _ in split]),
            _track(".quaternion", "quaternion", [r for _, r, _ in split]),
        ]
        clip = {"fps": float(fps), "name": "default", "tracks": tracks}
        animations.append({"path": path, "clip": clip})
    return {
        "type": "set_animation",
        "path": "",
        "animations": animations,
        "options": {"play": play, "repetitions": 1},
    }
