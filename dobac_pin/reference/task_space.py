"""A task-space reference: a frame's path turned into a joint reference by differential
inverse kinematics with pink (the Pinocchio-based differential-IK library).

At every ``step`` [s] of the path, pink's ``solve_ik`` finds the joint velocity that takes
the frame to its target (a ``FrameTask``; a ``PostureTask`` towards home resolves the
redundancy of an arm with more joints than the task needs) inside the joint position
and velocity limits (pink's ``ConfigurationLimit`` and ``VelocityLimit``), iterated a few
times per sample; the joint samples, as tangent coordinates about home, go through the
C2 cubic spline of :class:`~dobac_pin.reference.SampledReference`, which gives the
reference its exact velocities and accelerations. The solution is checked before any run:
a path the frame misses by more than ``tolerance`` anywhere (out of reach, or a joint
held at its limit) raises :class:`~dobac_pin.exceptions.UnreachablePath`, one that needs
a joint beyond its velocity limit :class:`~dobac_pin.exceptions.PathTooFast`.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ..exceptions import ConfigError, PathTooFast, UnreachablePath
from ..model.arm import Arm
from .paths import Path3, circle_path, csv_path, line_path
from .sampled import SampledReference

STEP = 0.01  # [s] the IK's sampling step (the spline's knots)
TOLERANCE = 1e-3  # [m] the largest miss of the frame's target a path may have
ITERATIONS = 2  # pink solves per sample (the first sample: FIRST_ITERATIONS)
FIRST_ITERATIONS = 200
CONVERGED = 1e-10  # [m or rad] the frame task's error at which a sample is solved
POSTURE_COST = 1e-5  # [cost / rad] the posture task's, against the frame task's 1 / m
END_MARGIN = 10  # samples solved past the run's end (the spline's clamped end lies there)
# The QP solver pink calls (quadprog: a dense active-set solver, exact on these small QPs).
SOLVER = "quadprog"


def solve_path(
    arm: Arm,
    frame: str,
    times: np.ndarray,
    positions: np.ndarray,
    rotations: np.ndarray | None,
    *,
    orientation: bool,
    posture_cost: float = POSTURE_COST,
) -> np.ndarray:
    """The configurations (n, nq) that put ``frame`` at ``positions`` (n, 3) [m] (and
    ``rotations`` (n, 3, 3), or the home rotation if ``orientation`` and none are given)
    at ``times`` (n,) [s], by pink's differential IK from the home configuration."""
    import pink  # with its QP solvers, 1 s to import: only for a task-space reference
    from pink.limits import ConfigurationLimit, VelocityLimit
    from pink.tasks import FrameTask, PostureTask

    model = arm.model
    configuration = pink.Configuration(model, model.createData(), arm.q_home.copy())
    home = configuration.get_transform_frame_to_world(frame)
    frame_task = FrameTask(frame, position_cost=1.0, orientation_cost=1.0 if orientation else 0.0)
    posture = PostureTask(cost=posture_cost)
    posture.set_target(arm.q_home)
    limits = [ConfigurationLimit(model)]
    if np.all(np.isfinite(model.velocityLimit)) and np.all(model.velocityLimit > 0):
        limits.append(VelocityLimit(model))
    Q = np.empty((len(times), model.nq))
    for k in range(len(times)):
        rotation = home.rotation if rotations is None else rotations[k]
        frame_task.set_target(pin.SE3(rotation, positions[k]))
        dt = times[k] - times[k - 1] if k else times[1] - times[0]  # [s]
        for _ in range(ITERATIONS if k else FIRST_ITERATIONS):
            if np.linalg.norm(frame_task.compute_error(configuration)) < CONVERGED:
                break
            v = pink.solve_ik(
                configuration, (frame_task, posture), dt, solver=SOLVER, limits=limits
            )
            configuration.integrate_inplace(v, dt)
        Q[k] = configuration.q
    return Q


class TaskSpace(SampledReference):
    """The joint reference that moves ``frame`` (default: the arm's tool frame) along a
    task-space ``path`` (:mod:`dobac_pin.reference.paths`), by differential IK on the
    arm's model (the nominal one: the controller's) with pink.

    ``duration`` [s]: the span to solve (the run's). ``orientation``: "hold" (the home
    rotation of the frame, where the path gives none), "free" (the position only) or
    None: hold on an arm of 6 joints or more, free on fewer. ``t_end`` [s]: where the path
    ends (a CSV file's last row; a longer run is refused unless ``hold``), None for a
    path without end. After the solve, ``targets`` and ``reached`` (n, 3) [m] hold the
    frame's target and reached positions at the IK's ``times``, ``miss`` their distance.
    """

    def __init__(
        self,
        arm: Arm,
        path: Path3,
        duration: float,
        frame: str | None = None,
        *,
        orientation: str | None = None,
        step: float = STEP,
        tolerance: float = TOLERANCE,
        t_end: float | None = None,
        hold: bool = False,
        source: str | None = None,
    ) -> None:
        if not (np.isfinite(duration) and duration > 0):
            raise ConfigError("duration", duration, "must be a positive number of seconds")
        if not (np.isfinite(step) and 0 < step <= 0.1):
            raise ConfigError("step", step, "must be in (0, 0.1] s")
        if not (np.isfinite(tolerance) and tolerance > 0):
            raise ConfigError("tolerance", tolerance, "must be a positive distance [m]")
        if orientation not in (None, "hold", "free"):
            raise ConfigError("orientation", orientation, "must be 'hold' or 'free'")
        self.frame = arm.tool_frame if frame is None else frame
        arm.frame_id(self.frame)
        self.arm_name = arm.name
        span = duration + END_MARGIN * step if t_end is None else t_end
        self.times = np.linspace(0.0, span, int(np.ceil(span / step - 1e-9)) + 1)
        self.targets, rotations = path(self.times)
        hold_rotation = arm.nv >= 6 if orientation is None else orientation == "hold"
        Q = solve_path(
            arm,
            self.frame,
            self.times,
            self.targets,
            rotations,
            orientation=hold_rotation or rotations is not None,
        )
        self.reached = frame_positions(arm, Q, self.frame)
        self.miss = np.linalg.norm(self.reached - self.targets, axis=1)  # [m]
        worst = int(np.argmax(self.miss))
        if self.miss[worst] > tolerance:
            _check_lag(arm, self.times, Q, worst, self.frame)  # behind at its speed limits?
            raise UnreachablePath(
                self.frame,
                float(self.times[worst]),
                float(self.miss[worst]),
                _why(arm, Q[worst]),
            )
        s = np.array([arm.coordinates(q) for q in Q])
        super().__init__(self.times, s, hold=hold, source=source)
        _check_speed(arm, self, self.frame)

    @classmethod
    def circle(
        cls,
        arm: Arm,
        duration: float,
        radius: float = 0.1,
        plane: str = "xy",
        period: float = 4.0,
        ramp_time: float = 1.0,
        frame: str | None = None,
        **options,
    ) -> TaskSpace:
        """A circle of ``radius`` [m] through the frame's home position
        (:func:`~dobac_pin.reference.paths.circle_path`)."""
        start = home_position(arm, frame)
        return cls(
            arm, circle_path(start, radius, plane, period, ramp_time), duration, frame, **options
        )

    @classmethod
    def line(
        cls,
        arm: Arm,
        duration: float,
        length: float = 0.2,
        axis: str = "x",
        period: float = 4.0,
        ramp_time: float = 1.0,
        frame: str | None = None,
        **options,
    ) -> TaskSpace:
        """To and fro along a world axis from the frame's home position
        (:func:`~dobac_pin.reference.paths.line_path`)."""
        start = home_position(arm, frame)
        return cls(
            arm, line_path(start, length, axis, period, ramp_time), duration, frame, **options
        )

    @classmethod
    def from_csv(
        cls,
        arm: Arm,
        file,
        duration: float | None = None,
        frame: str | None = None,
        hold: bool = False,
        **options,
    ) -> TaskSpace:
        """The rows ``t, x, y, z[, qw, qx, qy, qz]`` of a CSV file (header line first),
        :func:`~dobac_pin.reference.paths.csv_path`; solved to the file's last row."""
        path, t_end = csv_path(file)
        return cls(
            arm,
            path,
            t_end if duration is None else duration,
            frame,
            t_end=t_end,
            hold=hold,
            source=str(file),
            **options,
        )


def frame_positions(arm: Arm, Q: np.ndarray, frame: str | None = None) -> np.ndarray:
    """The world positions (n, 3) [m] of ``frame`` (default: the tool frame) at the
    configurations Q (n, nq), by Pinocchio's forward kinematics."""
    fid = arm.frame_id(arm.tool_frame if frame is None else frame)
    data = arm.model.createData()
    out = np.empty((len(Q), 3))
    for k, q in enumerate(Q):
        pin.forwardKinematics(arm.model, data, q)
        out[k] = pin.updateFramePlacement(arm.model, data, fid).translation
    return out


def home_position(arm: Arm, frame: str | None = None) -> np.ndarray:
    """The world position [m] of ``frame`` (default: the tool frame) at the arm's home."""
    fid = arm.frame_id(arm.tool_frame if frame is None else frame)
    data = arm.model.createData()
    pin.framesForwardKinematics(arm.model, data, arm.q_home)
    return data.oMf[fid].translation.copy()


def _why(arm: Arm, q: np.ndarray) -> str:
    """What stops the frame at configuration q: the joints at their limits, or the reach."""
    lo, hi = arm.position_limits()
    x = arm.angles(q)
    span = np.where(np.isfinite(hi - lo), hi - lo, 1.0)
    stuck = [
        name
        for name, xj, low, high, w in zip(arm.joint_names, x, lo, hi, span, strict=True)
        if min(xj - low, high - xj) < 1e-3 * w
    ]
    if stuck:
        return f"joint {', '.join(map(repr, stuck))} at its limit"
    return "beyond the arm's reach or at a singular pose"


#: A joint at this fraction of its velocity limit is at the limit (pink's velocity limit
#: keeps the IK's steps at or just under it).
AT_LIMIT = 0.99


def _check_lag(arm: Arm, times: np.ndarray, Q: np.ndarray, worst: int, frame: str) -> None:
    """Refuse (PathTooFast) a path the IK missed because a joint ran at its velocity limit
    up to the worst miss (index ``worst`` of ``times``): too fast, not out of reach."""
    limit = arm.model.velocityLimit
    if worst < 1 or not (np.all(np.isfinite(limit)) and np.all(limit > 0)):
        return
    s = np.array([arm.coordinates(q) for q in Q[: worst + 1]])
    speed = np.abs(np.diff(s, axis=0)) / np.diff(times[: worst + 1])[:, None]
    ratio = speed / limit
    k, j = np.unravel_index(int(np.argmax(ratio)), ratio.shape)
    if ratio[k, j] >= AT_LIMIT:
        raise PathTooFast(
            frame, float(times[k + 1]), arm.joint_names[j], float(speed[k, j]), limit[j]
        )


def _check_speed(arm: Arm, reference: SampledReference, frame: str) -> None:
    """Refuse (PathTooFast) a joint reference faster than the model's velocity limits."""
    limit = arm.model.velocityLimit
    if not (np.all(np.isfinite(limit)) and np.all(limit > 0)):
        return
    t = reference.spline.x
    speed = np.abs(reference._d1(t))
    ratio = speed / limit
    k, j = np.unravel_index(int(np.argmax(ratio)), ratio.shape)
    if ratio[k, j] > 1.0:
        raise PathTooFast(frame, float(t[k]), arm.joint_names[j], float(speed[k, j]), limit[j])
