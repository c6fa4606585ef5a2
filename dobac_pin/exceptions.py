"""Exceptions of dobac_pin: one base class and specific errors that carry the facts."""

from __future__ import annotations

import difflib
import os
import re
import reprlib
from collections.abc import Iterable

#: The most characters of a value (a name, a path, a TOML value) a message shows.
SHOWN_CHARS = 120
#: The most characters of a name (a joint, a link, a frame, an MJCF element, a TOML key)
#: the library takes: a model or file with a longer one is refused where it is loaded.
MAX_NAME_CHARS = 256


class _Shown(reprlib.Repr):
    """reprlib's bounded repr (nesting, items and characters cut), with a string cut in
    the middle and its length said."""

    def __init__(self) -> None:
        super().__init__()
        self.maxlevel, self.maxdict, self.maxlist, self.maxtuple = 3, 6, 8, 8
        self.maxset = self.maxfrozenset = self.maxdeque = self.maxarray = 8
        self.maxother = self.maxlong = 40

    def repr_str(self, x: str, level: int) -> str:
        return _cut(x, SHOWN_CHARS)


def _cut(text: str, limit: int) -> str:
    if len(text) <= limit:
        return repr(text)
    half = max(1, (limit - 20) // 2)
    return f"{text[:half]!r}...{text[-half:]!r} ({len(text):,} characters)"


_SHOWN = _Shown()


def elide(text: str, limit: int = 48) -> str:
    """``text`` cut in the middle to at most ``limit`` characters (a name in a table's
    column or a page's label: plain text, no quotes; it is whole when it fits)."""
    text = str(text)
    if len(text) <= limit:
        return text
    half = (limit - 3) // 2
    return f"{text[:half]}...{text[len(text) - (limit - 3 - half) :]}"


def shown(value: object) -> str:
    """``value`` as a message shows it: repr-escaped (a newline or another control
    character cannot split the one-line message), a path as its text, a long string cut
    in the middle with its length said, a deep or large container cut (reprlib), and the
    whole at most a few hundred characters. Every message of the library that echoes a
    value the user gave (a name, a path, a file's field) shows it through this."""
    if isinstance(value, os.PathLike):
        value = os.fspath(value)
    if isinstance(value, bytes):
        value = value.decode("utf-8", "backslashreplace")
    try:
        text = _SHOWN.repr(value)
    except Exception:  # a value whose own repr fails or recurses
        text = f"<{type(value).__name__}>"
    if len(text) > 4 * SHOWN_CHARS:
        text = text[: 2 * SHOWN_CHARS] + "..." + text[-SHOWN_CHARS:]
    return text


#: The most characters one line of the command line's errors and warnings has.
MAX_LINE_CHARS = 2000
_CONTROL = {c: repr(chr(c))[1:-1] for c in (*range(32), 127) if chr(c) != " "}


def as_argument(text: str) -> str:
    """``text`` as a command-line argument in a message's suggestion: as it is when it is
    a plain word (letters, digits, ``_.-/:,``), else :func:`shown` (quoted, escaped)."""
    return text if re.fullmatch(r"[\w.\-/:,]{1,200}", text, re.ASCII) else shown(text)


def one_line(text: object) -> str:
    """``text`` as one line of at most :data:`MAX_LINE_CHARS` characters: every control
    character escaped (a newline shown as backslash-n), a longer text cut in the middle.
    What the command line prints of an error or a warning goes through it, so that a
    message that embeds another library's text (urdfdom's, MuJoCo's) stays one line too."""
    text = str(text).translate(_CONTROL)
    if len(text) > MAX_LINE_CHARS:
        half = MAX_LINE_CHARS // 2 - 20
        text = f"{text[:half]} ... ({len(text):,} characters) ... {text[-half:]}"
    return text


class DobacError(Exception):
    """Base class of every error raised on purpose by dobac_pin."""


class ConfigError(DobacError, ValueError):
    """A configuration value is out of its valid range (a gain, a period, a window...)."""

    def __init__(self, field: str, value: object, requirement: str) -> None:
        self.field = field
        self.value = value
        self.requirement = requirement
        super().__init__(f"{field} = {shown(value)} is invalid: {requirement}")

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
            f"{shown(name)} has a floating base (joint {shown(joint)}): fix it in place by "
            f"locking that joint (lock=[{shown(joint)}], or --lock {as_argument(joint)}), or load "
            "a URDF "
            "without a floating "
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
        short = len(name) <= MAX_NAME_CHARS if isinstance(name, str) else False
        by_lower = {v.lower(): v for v in self.valid}  # case-insensitive: "PD" is near "pd"
        close = (
            [
                by_lower[c]
                for c in difflib.get_close_matches(str(name).lower(), list(by_lower), 3, 0.4)
            ]
            if short
            else []
        )
        hint = f"; did you mean {', '.join(map(shown, close))}?" if close else ""
        listed = ", ".join(map(shown, self.valid[:12])) + (", ..." if len(self.valid) > 12 else "")
        # Exception's own init (not the next class in a subclass's MRO: GainNotFound is
        # also a ConfigError, whose init takes the facts)
        Exception.__init__(self, f"unknown {self.kind} {shown(name)}{hint} (valid: {listed})")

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


class GainNotFound(NameNotFound, ConfigError):
    """A gain name (``adrc.bandwidth``) that the controller's gains class does not have."""

    kind = "gain"

    def __init__(self, name: str, valid: Iterable[str]) -> None:
        NameNotFound.__init__(self, name, valid)
        self.field, self.value, self.requirement = name, name, str(self.args[0])

    def __reduce__(self):
        return type(self), (self.name, self.valid)


class DivergenceError(DobacError):
    """The closed loop left the admissible state region (non-finite or beyond a bound)."""

    def __init__(self, time: float, joint: str, quantity: str, value: float, result=None) -> None:
        self.time = time
        self.joint = joint
        self.quantity = quantity
        self.value = value
        self.result = result  # the trajectory up to the divergence
        super().__init__(
            f"simulation diverged at t = {time:.4f} s: {quantity} of joint {shown(joint)} is "
            f"{value:.4g}"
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
        super().__init__(f"{shown(path)} is not a {self.kind} file: {reason}")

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
            f"the controller state {shown(source)} does not fit this run: {what} is "
            f"{shown(saved)} in the state and {shown(current)} here (train a state for this "
            "run, or run what the "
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
