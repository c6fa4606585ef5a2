"""Exceptions of dobac_pin: one base class and specific errors that carry the facts."""

from __future__ import annotations

import difflib
from collections.abc import Iterable


class DobacError(Exception):
    """Base class of every error raised on purpose by dobac_pin."""


class ConfigError(DobacError, ValueError):
    """A configuration value is out of its valid range (a gain, a period, a window...)."""

    def __init__(self, field: str, value: object, requirement: str) -> None:
        self.field = field
        self.value = value
        self.requirement = requirement
        super().__init__(f"{field} = {value!r} is invalid: {requirement}")

    def __reduce__(self):  # the facts survive pickling (a process pool returns errors)
        return type(self), (self.field, self.value, self.requirement)


class ModelError(DobacError):
    """A robot model cannot be used (missing file, malformed URDF, singular inertia...)."""


class FloatingBaseError(ModelError):
    """The model has a free-flyer (floating) root joint; the controller needs a fixed base."""

    def __init__(self, name: str, joint: str = "root_joint") -> None:
        self.name = name
        self.joint = joint
        super().__init__(
            f"{name} has a floating base (joint {joint!r}): fix it in place by locking that "
            f"joint (lock=[{joint!r}], or --lock {joint}), or load a URDF without a floating "
            "root joint"
        )

    def __reduce__(self):
        return type(self), (self.name, self.joint)


class NameNotFound(DobacError, KeyError):
    """A name (frame, joint, robot, controller) is not among the valid ones."""

    kind = "name"

    def __init__(self, name: str, valid: Iterable[str]) -> None:
        self.name = name
        self.valid = sorted(valid)
        by_lower = {v.lower(): v for v in self.valid}  # case-insensitive: "PD" is near "pd"
        close = [
            by_lower[c]
            for c in difflib.get_close_matches(str(name).lower(), list(by_lower), n=3, cutoff=0.4)
        ]
        hint = f"; did you mean {', '.join(close)}?" if close else ""
        shown = ", ".join(self.valid[:12]) + (", ..." if len(self.valid) > 12 else "")
        super().__init__(f"unknown {self.kind} {name!r}{hint} (valid: {shown})")

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0])

    def __reduce__(self):
        return type(self), (self.name, self.valid)


class FrameNotFound(NameNotFound):
    kind = "frame"


class JointNotFound(NameNotFound):
    kind = "joint"


class RobotNotFound(NameNotFound):
    kind = "robot"


class ControllerNotFound(NameNotFound):
    kind = "controller"


class DivergenceError(DobacError):
    """The closed loop left the admissible state region (non-finite or beyond a bound)."""

    def __init__(self, time: float, joint: str, quantity: str, value: float, result=None) -> None:
        self.time = time
        self.joint = joint
        self.quantity = quantity
        self.value = value
        self.result = result  # the trajectory up to the divergence
        super().__init__(
            f"simulation diverged at t = {time:.4f} s: {quantity} of joint {joint!r} is {value:.4g}"
        )

    def __reduce__(self):
        return type(self), (self.time, self.joint, self.quantity, self.value, self.result)

    def record(self) -> dict:
        """The facts as plain data: what a result, a batch and a sweep record."""
        return {
            "time": self.time,
            "joint": self.joint,
            "quantity": self.quantity,
            "value": self.value,
            "message": str(self),
        }

    @classmethod
    def from_record(cls, record: dict, result=None) -> DivergenceError:
        return cls(record["time"], record["joint"], record["quantity"], record["value"], result)


class FileFormatError(DobacError):
    """A file is not one dobac_pin can read back (damaged, foreign, or of another layout):
    ``path`` and ``reason`` say which file and what is wrong with it."""

    kind = "dobac_pin"

    def __init__(self, path: object, reason: str) -> None:
        self.path = str(path)
        self.reason = reason
        super().__init__(f"{path} is not a {self.kind} file: {reason}")

    def __reduce__(self):
        return type(self), (self.path, self.reason)


class ResultFileError(FileFormatError):
    """A file is not a result (``.npz``) of dobac_pin's."""

    kind = "dobac_pin result"


class SweepFileError(FileFormatError):
    """A sweep's file (its ``sweep.json`` or ``results.jsonl``) is damaged or not one."""

    kind = "dobac_pin sweep"

    @property
    def problem(self) -> str:
        return self.reason


class StateFileError(FileFormatError):
    """A file is not a controller state (``.npz``) of dobac_pin's, or it is damaged."""

    kind = "dobac_pin controller state"


class StateMismatchError(DobacError, ValueError):
    """A controller state (a state file) does not fit the controller it is loaded into:
    ``what`` differs, ``saved`` in the state, ``current`` in the controller (another arm,
    another nominal model, another RBF layout, another controller kind or config)."""

    def __init__(self, source: object, what: str, saved: object, current: object) -> None:
        self.source = str(source)
        self.what = what
        self.saved = saved
        self.current = current
        super().__init__(
            f"the controller state {source} does not fit this run: {what} is {saved!r} in "
            f"the state and {current!r} here (train a state for this run, or run what the "
            "state was trained on)"
        )

    def __reduce__(self):
        return type(self), (self.source, self.what, self.saved, self.current)


class UnreachablePath(DobacError, ValueError):
    """A task-space path the arm's frame cannot follow: at ``time`` [s] the best
    configuration inside the joint limits leaves the frame ``distance`` [m] from its
    target (``reason`` says what stops it: a joint at its limit, a singular pose, a path
    out of reach), or the path needs a joint faster than its velocity limit."""

    def __init__(self, frame: str, time: float, distance: float, reason: str) -> None:
        self.frame = frame
        self.time = time
        self.distance = distance
        self.reason = reason
        super().__init__(
            f"the path of frame {frame!r} is out of the arm's reach: at t = {time:.3f} s it "
            f"misses its target by {distance:.4g} m ({reason})"
        )

    def __reduce__(self):
        return type(self), (self.frame, self.time, self.distance, self.reason)


class PathTooFast(DobacError, ValueError):
    """A task-space path whose joint motion needs a joint faster than its velocity limit
    (``speed`` against ``limit`` [rad/s or m/s] of ``joint`` at ``time`` [s])."""

    def __init__(self, frame: str, time: float, joint: str, speed: float, limit: float) -> None:
        self.frame = frame
        self.time = time
        self.joint = joint
        self.speed = speed
        self.limit = limit
        super().__init__(
            f"the path of frame {frame!r} is too fast for the arm: at t = {time:.3f} s joint "
            f"{joint!r} would move at {speed:.4g}, beyond its velocity limit {limit:.4g} "
            "(rad/s or m/s): give the path a longer period or a smaller size"
        )

    def __reduce__(self):
        return type(self), (self.frame, self.time, self.joint, self.speed, self.limit)
