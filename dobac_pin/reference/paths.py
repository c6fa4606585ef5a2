"""Task-space paths: where a frame of the arm should be at each time.

A path is a function of an array of times ``t`` (n,) [s] that returns the frame's target
positions (n, 3) [m] in the world frame and its target rotations (n, 3, 3), or None when
only the position is asked for. :func:`circle_path` and :func:`line_path` start at rest
and ramp their speed up smoothly; :func:`csv_path` interpolates the rows of a CSV file
``t, x, y, z[, qw, qx, qy, qz]``. :class:`~dobac_pin.reference.TaskSpace` turns a path
into a joint reference.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np

from ..exceptions import ConfigError

#: The planes a circle may lie in: the two world axes that span each.
PLANES = {"xy": (0, 1), "yz": (1, 2), "xz": (0, 2)}
AXES = {"x": 0, "y": 1, "z": 2}
#: The header a task-space CSV file starts with (the orientation columns are optional).
POSITION_COLUMNS = ("t", "x", "y", "z")
ORIENTATION_COLUMNS = ("qw", "qx", "qy", "qz")

Path3 = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray | None]]


def ramped_phase(t: np.ndarray, omega: float, ramp_time: float) -> np.ndarray:
    """The phase theta(t) [rad] of a motion whose rate ramps from 0 to ``omega`` [rad/s]
    over ``ramp_time`` [s] along the quintic smoothstep 10x^3 - 15x^4 + 6x^5 (so the
    rate, its derivative and its second derivative start at 0), then stays at omega."""
    t = np.asarray(t, dtype=float)
    if ramp_time <= 0:
        return omega * np.maximum(t, 0.0)
    x = np.clip(t / ramp_time, 0.0, 1.0)
    during = ramp_time * (2.5 * x**4 - 3.0 * x**5 + x**6)  # the smoothstep's integral
    return omega * np.where(t < ramp_time, during, 0.5 * ramp_time + (t - ramp_time))


def _check_positive(name: str, value: float) -> float:
    if not (isinstance(value, int | float) and np.isfinite(value) and value > 0):
        raise ConfigError(name, value, "must be a positive number")
    return float(value)


def _choice(name: str, value: str, valid: dict) -> int | tuple[int, int]:
    if value not in valid:
        raise ConfigError(name, value, f"must be one of {', '.join(valid)}")
    return valid[value]


def circle_path(
    start: np.ndarray,
    radius: float = 0.1,
    plane: str = "xy",
    period: float = 4.0,
    ramp_time: float = 1.0,
) -> Path3:
    """A circle of ``radius`` [m] in a world ``plane`` through ``start`` [m] (its centre
    ``radius`` from start along the plane's first axis, towards -axis), run once every
    ``period`` [s] counter-clockwise about the plane's normal, after a ``ramp_time`` [s]."""
    radius = _check_positive("radius", radius)
    period = _check_positive("period", period)
    if not (np.isfinite(ramp_time) and ramp_time >= 0):
        raise ConfigError("ramp_time", ramp_time, "must be >= 0 s")
    a, b = _choice("plane", plane, PLANES)
    start = np.asarray(start, dtype=float).copy()
    omega = 2 * np.pi / period  # [rad/s]

    def path(t: np.ndarray):
        theta = ramped_phase(t, omega, ramp_time)
        p = np.repeat(start[None, :], len(theta), axis=0)
        p[:, a] += radius * (np.cos(theta) - 1.0)
        p[:, b] += radius * np.sin(theta)
        return p, None

    return path


def line_path(
    start: np.ndarray,
    length: float = 0.2,
    axis: str = "x",
    period: float = 4.0,
    ramp_time: float = 1.0,
) -> Path3:
    """To and fro along a world ``axis``: from ``start`` to ``length`` [m] beyond it and
    back (start + length (1 - cos theta) / 2), once every ``period`` [s]; a negative
    length goes the other way."""
    if not (isinstance(length, int | float) and np.isfinite(length) and length != 0):
        raise ConfigError("length", length, "must be a non-zero number of metres")
    period = _check_positive("period", period)
    if not (np.isfinite(ramp_time) and ramp_time >= 0):
        raise ConfigError("ramp_time", ramp_time, "must be >= 0 s")
    k = _choice("axis", axis, AXES)
    start = np.asarray(start, dtype=float).copy()
    omega = 2 * np.pi / period  # [rad/s]

    def path(t: np.ndarray):
        theta = ramped_phase(t, omega, ramp_time)
        p = np.repeat(start[None, :], len(theta), axis=0)
        p[:, k] += float(length) * (1.0 - np.cos(theta)) / 2.0
        return p, None

    return path


def csv_header(path) -> tuple[str, ...] | None:
    """The column names of a CSV file's header line (lower case), None without one."""
    with open(path, errors="replace") as f:
        for raw in f:
            line = raw.split("#", 1)[0].strip()
            if not line:
                continue
            cells = tuple(c.strip().lower() for c in line.split(","))
            try:
                [float(c) for c in cells]
            except ValueError:
                return cells
            return None
    return None


def is_task_csv(path) -> bool:
    """Whether a CSV file is a task-space path: its header reads ``t, x, y, z`` (and
    optionally ``qw, qx, qy, qz``), not the joint columns of a joint reference."""
    header = csv_header(path) if Path(path).is_file() else None
    return header in (POSITION_COLUMNS, POSITION_COLUMNS + ORIENTATION_COLUMNS)


def csv_path(file) -> tuple[Path3, float]:
    """The path of a CSV file's rows ``t, x, y, z[, qw, qx, qy, qz]`` (the header line
    names them), interpolated by a C2 cubic spline, clamped at rest at both ends (the
    rotations by scipy's C2 ``RotationSpline``); with the time of its last row [s]."""
    from scipy.interpolate import CubicSpline  # 0.5 s to import: only for sampled data
    from scipy.spatial.transform import Rotation, RotationSpline

    file = Path(file)
    if not file.is_file():
        raise ConfigError("reference", str(file), "no such CSV file")
    header = csv_header(file)
    if not is_task_csv(file):
        raise ConfigError(
            "reference",
            str(file),
            f"has the header {header}, not t, x, y, z[, qw, qx, qy, qz]",
        )
    try:
        data = np.loadtxt(file, delimiter=",", comments="#", ndmin=2, **_skip_header(file))
    except ValueError as exc:
        raise ConfigError("reference", str(file), f"is not numeric rows: {exc}") from None
    if data.shape[1] != len(header) or len(data) < 2 or not np.all(np.isfinite(data)):
        raise ConfigError(
            "reference", str(file), f"needs >= 2 finite rows of {len(header)} numbers"
        )
    t = data[:, 0]
    if abs(t[0]) > 1e-9:
        raise ConfigError("reference", str(file), f"starts at t = {t[0]:g} s: start at 0")
    if np.any(np.diff(t) <= 0):
        k = int(np.argmin(np.diff(t)))
        raise ConfigError("reference", f"{file}:row {k + 2}", "time must increase strictly")
    position = CubicSpline(t, data[:, 1:4], bc_type="clamped")
    rotation = None
    if data.shape[1] == 8:
        quat = data[:, 4:8]
        norm = np.linalg.norm(quat, axis=1)
        if np.any(norm < 1e-9):
            raise ConfigError("reference", str(file), "has a zero quaternion")
        rotation = RotationSpline(t, Rotation.from_quat(quat[:, [1, 2, 3, 0]] / norm[:, None]))
    t_end = float(t[-1])

    def path(times: np.ndarray):
        tc = np.clip(np.asarray(times, dtype=float), 0.0, t_end)
        p = position(tc)
        return p, (None if rotation is None else rotation(tc).as_matrix())

    return path, t_end


def _skip_header(file) -> dict:
    """np.loadtxt's ``skiprows`` that skips a task-space CSV's header line (and the
    comments and blank lines before it)."""
    with open(file, errors="replace") as f:
        for lineno, raw in enumerate(f, 1):
            if raw.split("#", 1)[0].strip():
                return {"skiprows": lineno}
    return {"skiprows": 0}
