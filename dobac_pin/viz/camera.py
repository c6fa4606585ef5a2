"""Where Meshcat's camera goes: far enough along a fixed direction to hold the arm in view.

Pinocchio's ``MeshcatVisualizer.setCameraTarget`` / ``setCameraPosition`` call
``meshcat.Visualizer.set_cam_target`` / ``set_cam_pos``, which meshcat 0.3.2 has not (nor
has its viewer a command to move the orbit target): the camera is placed here, by the
``set_property`` meshcat's viewer does understand.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from ..model.arm import Arm
from .scene import set_property

FOV = 75.0  # [deg] vertical field of view of Meshcat's default camera
CAMERA_DIRECTION = (0.9, -1.3, 1.2)  # from the target towards the camera: front right, above


def arm_points(arm: Arm, qs: np.ndarray, count: int = 60) -> np.ndarray:
    """(m, 3) positions of the base, every joint and every frame over (up to ``count`` of)
    the configurations qs: the points the camera must hold in view."""
    model = arm.model
    data = model.createData()
    pts = [np.zeros(3)]
    for q in qs[:: max(1, len(qs) // count)]:
        pin.framesForwardKinematics(model, data, q)
        pts += [data.oMi[j].translation.copy() for j in range(model.njoints)]
        pts += [f.translation.copy() for f in data.oMf]
    return np.array(pts)


def reach_points(arm: Arm) -> np.ndarray:
    """Corners of the box the arm can reach, at most (sum of its joint offsets), around
    its home pose: for a camera that must hold an arm whose motion is not known yet."""
    home = arm_points(arm, np.asarray([arm.q_home]))
    reach = 0.7 * sum(float(np.linalg.norm(p.translation)) for p in arm.model.jointPlacements)
    lo = np.minimum(home.min(axis=0), [-reach, -reach, 0.0])
    hi = np.maximum(home.max(axis=0), [reach, reach, reach])
    return np.array(
        [[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])]
    )


def camera_fit(
    points: np.ndarray,
    direction=CAMERA_DIRECTION,
    fill: float = 0.8,
    padding: float = 0.05,
    target=None,
) -> tuple[np.ndarray, float]:
    """Target (the points' box centre, unless given) and the distance [m] from which,
    looking at it along -direction, every point lies within ``fill`` of the half field of
    view (the vertical one, used for both axes: any landscape window holds it). ``padding``
    [m] pads each point for the links' thickness."""
    d = np.asarray(direction, dtype=float)
    d /= np.linalg.norm(d)
    points = np.asarray(points, dtype=float)
    if target is None:
        target = 0.5 * (points.min(axis=0) + points.max(axis=0))
    target = np.asarray(target, dtype=float)
    right = np.cross(-d, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, -d)
    o = points - target
    half = fill * math.tan(math.radians(FOV) / 2)
    lateral = np.maximum(np.abs(o @ right), np.abs(o @ up)) + padding
    depth = o @ d + padding  # towards the camera
    distance = float(np.max(depth + lateral / half))
    return target, max(distance, float(np.max(depth)) + 0.1, 0.3)


def camera_commands(target: np.ndarray, distance: float, direction=CAMERA_DIRECTION) -> list[dict]:
    """Put Meshcat's default camera ``distance`` [m] from ``target`` along ``direction``.

    The camera node /Cameras/default/rotated cancels the scene root's y-up turn, so the
    camera's position is in three.js world axes: world (x, y, z) is (x, z, -y) there. Its
    orbit controls look at the world origin; the static page moves their target to
    ``target``, a live tab keeps the origin.
    """
    d = np.asarray(direction, dtype=float)
    d /= np.linalg.norm(d)
    eye = np.asarray(target, dtype=float) + distance * d
    return [
        set_property(
            "/Cameras/default/rotated/<object>",
            "position",
            [float(eye[0]), float(eye[2]), float(-eye[1])],
        )
    ]
