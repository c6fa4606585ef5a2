"""Static browser playback: saved runs as one self-contained Meshcat HTML file (one run,
or several of one arm that the page switches between, the meshes stored once).

The pieces, one module each: :mod:`.scene` (the arm's visuals as Pinocchio's
MeshcatVisualizer draws them, the ghost, the paths), :mod:`.camera` (a camera that holds
the arm), :mod:`.animation` (the frames and the ``set_animation`` that plays them) and
:mod:`.page` (the HTML page around Meshcat's viewer). This module puts them together.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np

from ..exceptions import ConfigError
from ..io import write_atomic
from ..model.arm import Arm
from ..sim.result import SimulationResult
from .animation import animation_command, check_playback, frame_indices, node_placements
from .camera import arm_points, camera_commands, camera_fit
from .outputs import PLAYBACK
from .page import legend, pack, render_page
from .scene import (
    GHOST,
    GHOST_COLOR,
    GHOST_OPACITY,
    PATHS,
    ROBOT,
    ArmScene,
    end_effector_path,
    path_color,
    path_indices,
    reference_path,
    set_transform,
    style_commands,
    tool_positions,
)

FORMAT = 3  # of the page's dobac-playback metadata: 2 = one node per geometry, 3 = meta.runs


def _check_result(result: SimulationResult, arm: Arm) -> None:
    q = np.asarray(result.q)
    if q.ndim != 2 or q.shape[1] != arm.nq:
        raise ConfigError(
            "result",
            f"q of shape {q.shape}",
            f"does not fit {arm.name} (nq = {arm.nq}): load the arm the run used "
            "(same robot, same locked joints)",
        )
    if np.asarray(result.q_ref).shape != q.shape:
        raise ConfigError(
            "result",
            f"q_ref of shape {np.asarray(result.q_ref).shape}",
            f"must have the shape of q {q.shape}",
        )


def _run_part(
    name: str,
    result: SimulationResult,
    arm: Arm,
    arm_scene: ArmScene,
    fps: float,
    ghost: bool,
    paths: bool,
) -> tuple[dict, list[dict], dict, np.ndarray]:
    """One run of a page: (its metadata, its paths' commands, its ``set_animation``, the
    configurations the camera must hold). Its keyframes are dropped once packed by the
    caller, so that a page of several runs holds one run's placements at a time."""
    _check_result(result, arm)
    rate = 1.0 / result.dt if result.dt > 0 else None
    check_playback(arm, float(result.t[-1] - result.t[0]) if result.n else 0.0, fps, rate)
    times, idx = frame_indices(result, fps)
    q = np.asarray(result.q, dtype=float)
    q_ref = np.asarray(result.q_ref, dtype=float)
    roots = {ROBOT: q[idx], GHOST: q_ref[idx]} if ghost else {ROBOT: q[idx]}
    placements = node_placements(arm_scene, roots)
    ee_color = path_color(result.controller)
    # The frame a task-space reference moves (its path drawn: the frame's targets, which
    # the joint reference reaches to the IK's tolerance), else the tool frame.
    frame = result.meta.get("reference_frame", arm.tool_frame)
    scene = []
    if paths:
        keep = path_indices(len(q))
        scene.append(end_effector_path(tool_positions(arm, q[keep], frame=frame), ee_color))
        scene.append(reference_path(tool_positions(arm, q_ref[keep], frame=frame)))
    meta = {
        "name": name,
        "controller": result.controller,
        "dt": float(result.dt),
        "duration": float(result.duration),
        "frames": len(times),
        "times": [float(x) for x in times],
        "sample_index": [int(i) for i in idx],
        "tool_frame": frame,
        "legend": legend(
            arm.name,
            result.controller or name,
            result.duration,
            frame,
            ee_color if paths else None,
            ghost,
        ),
    }
    first = [set_transform(p, frames[0]) for p, frames in placements.items()]
    return (
        meta,
        first + scene,
        animation_command(placements, fps),
        np.concatenate([q[idx], q_ref[idx]]),
    )


def build_runs_page(
    results: Mapping[str, SimulationResult],
    arm: Arm,
    fps: float = 30.0,
    ghost: bool = True,
    paths: bool = True,
) -> str:
    """One playback page of several runs of ``arm`` (see :func:`write_html_runs`), as HTML
    text: the meshes once, each run's animation and paths, a list to switch between them."""
    if not results:
        raise ConfigError("results", "{}", "is empty: give at least one run to play")
    arm_scene = ArmScene(arm)
    runs, held = [], []
    for name, result in results.items():
        meta, commands, animation, qs = _run_part(name, result, arm, arm_scene, fps, ghost, paths)
        runs.append((meta, pack(commands), pack([animation])[0]))
        held.append(qs)
    # Each node's first placement sets its mesh scale, which the animation keeps; the
    # camera, set once, holds every run (switching runs keeps it where the user put it).
    target, distance = camera_fit(arm_points(arm, np.concatenate(held)))
    scene = style_commands() + arm_scene.floor_commands() + camera_commands(target, distance)
    first = {k: v for k, v in runs[0][0].items() if k not in ("name", "legend")}
    meta = {
        "format": FORMAT,
        "robot": arm.name,
        "fps": float(fps),
        **first,  # the run shown first, as a page of one run has always said
        "runs": [m for m, _, _ in runs],
        "roots": {
            "robot": ROBOT,
            "ghost": GHOST if ghost else None,
            "paths": PATHS if paths else None,
        },
        "visuals": arm_scene.nodes,  # node path under ROBOT -> geometry name
        "ghost": {
            "color": GHOST_COLOR,
            "opacity": GHOST_OPACITY,
            "pairs": arm_scene.ghost_pairs() if ghost else [],
        },
        "camera": {"target": [float(x) for x in target], "distance": distance},
    }
    shown = runs[0][0]
    what = (shown["controller"] or shown["name"]) if len(runs) == 1 else f"{len(runs)} runs"
    return render_page(
        title=f"{arm.name}: {what} ({shown['duration']:.3g} s)",
        meta=meta,
        objects=pack(arm_scene.objects),
        scene=pack(scene),
        runs=[{"scene": s, "animation": a} for _, s, a in runs],
    )


def build_page(
    result: SimulationResult, arm: Arm, fps: float = 30.0, ghost: bool = True, paths: bool = True
) -> str:
    """The playback page of ``result`` on ``arm``, as HTML text (see :func:`write_html`)."""
    return build_runs_page({result.controller or "run": result}, arm, fps, ghost, paths)


def write_html(
    result: SimulationResult,
    arm: Arm,
    path: str | Path,
    fps: float = 30.0,
    ghost: bool = True,
    paths: bool = True,
) -> Path:
    """Write one self-contained HTML file that plays ``result`` as a Meshcat animation.

    Frames are the run's samples nearest k / fps, played at the recorded time scale;
    ``ghost`` adds the translucent arm at q_ref, ``paths`` the tool frame's path and its
    reference path. The page opens offline: the meshes and Meshcat's viewer are inside.
    """
    text = build_page(result, arm, fps=fps, ghost=ghost, paths=paths)
    return write_atomic(path, lambda f: f.write(text.encode("utf-8")))


def playback_path(target: str | Path, names: list[str]) -> Path:
    """Where the one playback page of the runs ``names`` goes: FILE itself; for a folder
    (an existing one, or a name without suffix) DIR/<run>.html for one run and
    DIR/playback.html for several."""
    target = Path(target)
    if target.is_dir() or not target.suffix:
        return target / (f"{names[0]}.html" if len(names) == 1 else PLAYBACK)
    return target


def write_html_runs(
    results: Mapping[str, SimulationResult],
    arm: Arm,
    target: str | Path,
    fps: float = 30.0,
    ghost: bool = True,
    paths: bool = True,
) -> Path:
    """Write one self-contained page that plays every run of ``results`` (by name), at
    :func:`playback_path`: the meshes and the viewer once, each run's animation and paths;
    a list at the top left switches runs at the time shown, keeping the camera, and the
    address's ``#<run>`` picks the run shown first."""
    text = build_runs_page(results, arm, fps=fps, ghost=ghost, paths=paths)
    path = playback_path(target, list(results))
    return write_atomic(path, lambda f: f.write(text.encode("utf-8")))
