"""Static browser playback: a saved run as one self-contained Meshcat HTML file.

The pieces, one module each: :mod:`.scene` (the arm's visuals as Pinocchio's
MeshcatVisualizer draws them, the ghost, the paths), :mod:`.camera` (a camera that holds
the arm), :mod:`.animation` (the frames and the ``set_animation`` that plays them) and
:mod:`.page` (the HTML page around Meshcat's viewer). This module puts them together.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..exceptions import ConfigError
from ..io import write_atomic
from ..model.arm import Arm
from ..sim.result import SimulationResult
from .animation import animation_command, check_playback, frame_indices, node_placements
from .camera import arm_points, camera_commands, camera_fit
from .page import legend, render_page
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

FORMAT = 2  # of the page's dobac-playback metadata: 2 = one node per geometry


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


def build_page(
    result: SimulationResult, arm: Arm, fps: float = 30.0, ghost: bool = True, paths: bool = True
) -> str:
    """The playback page of ``result`` on ``arm``, as HTML text (see :func:`write_html`)."""
    _check_result(result, arm)
    rate = 1.0 / result.dt if result.dt > 0 else None
    check_playback(arm, float(result.t[-1] - result.t[0]) if result.n else 0.0, fps, rate)
    times, idx = frame_indices(result, fps)
    q = np.asarray(result.q, dtype=float)
    q_ref = np.asarray(result.q_ref, dtype=float)
    arm_scene = ArmScene(arm)
    roots = {ROBOT: q[idx], GHOST: q_ref[idx]} if ghost else {ROBOT: q[idx]}
    placements = node_placements(arm_scene, roots)

    # Each node's first placement sets its mesh scale, which the animation keeps.
    scene = style_commands() + arm_scene.floor_commands()
    scene += [set_transform(p, frames[0]) for p, frames in placements.items()]
    ee_color = path_color(result.controller)
    # The frame a task-space reference moves (its path drawn: the frame's targets, which
    # the joint reference reaches to the IK's tolerance), else the tool frame.
    frame = result.meta.get("reference_frame", arm.tool_frame)
    if paths:
        keep = path_indices(len(q))
        scene.append(end_effector_path(tool_positions(arm, q[keep], frame=frame), ee_color))
        scene.append(reference_path(tool_positions(arm, q_ref[keep], frame=frame)))
    target, distance = camera_fit(arm_points(arm, np.concatenate([q[idx], q_ref[idx]])))
    scene += camera_commands(target, distance)

    meta = {
        "format": FORMAT,
        "robot": arm.name,
        "controller": result.controller,
        "fps": float(fps),
        "dt": float(result.dt),
        "duration": float(result.duration),
        "frames": len(times),
        "times": [float(x) for x in times],
        "sample_index": [int(i) for i in idx],
        "tool_frame": frame,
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
    controller = result.controller or "run"
    return render_page(
        title=f"{arm.name}: {controller} ({result.duration:.3g} s)",
        legend_html=legend(
            arm.name,
            controller,
            result.duration,
            frame,
            ee_color if paths else None,
            ghost,
        ),
        meta=meta,
        objects=arm_scene.objects,
        scene=scene,
        animation=animation_command(placements, fps),
    )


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


def run_paths(target: str | Path, names: list[str]) -> dict[str, Path]:
    """Where the playbacks of several runs go: DIR/<run>.html for a folder (an existing one,
    or a name without suffix); for FILE, FILE itself for one run and FILE with ``_<run>``
    before its suffix for several."""
    target = Path(target)
    if target.is_dir() or not target.suffix:
        return {n: target / f"{n}.html" for n in names}
    if len(names) == 1:
        return {names[0]: target}
    return {n: target.with_name(f"{target.stem}_{n}{target.suffix}") for n in names}


def write_html_runs(
    results: dict[str, SimulationResult], arm: Arm, target: str | Path, fps: float = 30.0, **kwargs
) -> dict[str, Path]:
    """One playback file per run, placed by :func:`run_paths` (the scenarios' ``--html DIR``)."""
    paths = run_paths(target, list(results))
    return {n: write_html(results[n], arm, paths[n], fps=fps, **kwargs) for n in results}
