"""References for any arm: the paper's sinusoid and minimum-jerk moves inside the joint
limits, and :class:`ReferenceSpec`, a reference named by kind and parameters (as a TOML
file or the command line gives it) and built for an arm.
"""

from __future__ import annotations

import difflib
import warnings
from dataclasses import dataclass, field

import numpy as np

from ..exceptions import ConfigError, DobacError, shown
from ..model.arm import Arm
from ..reference import (
    MinimumJerk,
    RampedSine,
    Reference,
    SampledReference,
    TaskSpace,
    reference_range,
)
from ..reference.paths import is_task_csv


class ReferenceLimitWarning(UserWarning):
    """The reference leaves the URDF's joint position limits."""


REFERENCE_KEYS = {
    "sine": ("amplitude", "omega", "spread", "margin", "ramp_time"),
    "minjerk": ("amplitude", "segment_time", "margin", "waypoints"),
    "csv": ("file", "hold"),
    # Task-space paths of a frame, through differential IK (dobac_pin.reference.TaskSpace).
    "circle": ("radius", "plane", "period", "ramp_time", "frame", "orientation"),
    "line": ("length", "axis", "period", "ramp_time", "frame", "orientation"),
    "waypoints": ("file", "frame", "hold", "orientation"),
}
#: The kinds whose reference is a frame's path in task space.
TASK_SPACE_KINDS = ("circle", "line", "waypoints")
# The task-space references already solved in this process, by arm, kind, parameters and
# duration: a command builds its reference more than once (its checks, then its runs),
# and each build of a 20 s path is 2 s of IK.
_SOLVED: dict[tuple, TaskSpace] = {}
_SOLVED_MAX = 8


def check_keys(section: str, table: dict, valid) -> None:
    """Refuse a key of ``table`` that is not among ``valid`` (naming the valid ones)."""
    for key in table:
        if key not in valid:
            close = difflib.get_close_matches(str(key).lower(), [str(v) for v in valid], n=2)
            hint = f"did you mean {' or '.join(close)}? " if close else ""
            raise ConfigError(
                f"{section}.{key}",
                table[key],
                f"unknown key ({hint}valid: {', '.join(sorted(valid))})",
            )


def joint_swing(arm: Arm, amplitude: float = 0.3, margin: float = 0.05):
    """Per joint, the amplitude and the centre offset (bias) from home of a swing that stays
    ``margin`` inside the joint limits: amplitude ``min(amplitude, 45 % of the range)``
    (prismatic joints: 45 % of the range), at most 90 % of the half-range less margin."""
    lo, hi = arm.position_limits()
    home = arm.angles(arm.q_home)
    prismatic = arm.prismatic_mask()
    amp = np.full(arm.nv, float(amplitude))
    bias = np.zeros(arm.nv)
    for j in range(arm.nv):
        if not (np.isfinite(lo[j]) and np.isfinite(hi[j]) and hi[j] > lo[j]):
            continue  # continuous or unlimited joint: any amplitude fits
        m = min(margin, 0.1 * (hi[j] - lo[j]))  # a short joint (a finger) keeps 10 %
        room = max(0.0, (hi[j] - lo[j]) / 2 - m)
        amp[j] = min(0.45 * (hi[j] - lo[j]) if prismatic[j] else amplitude, 0.9 * room)
        centre = np.clip(home[j], lo[j] + m + amp[j], hi[j] - m - amp[j])
        bias[j] = centre - home[j]
    return amp, bias


def sine_for_arm(
    arm: Arm,
    amplitude: float = 0.3,
    omega: float = 3.14,
    spread: float = 0.15,
    margin: float = 0.05,
    ramp_time: float = 1.0,
) -> RampedSine:
    """The paper's ramped sinusoid generalised to every joint, inside the joint limits.

    amplitude [rad] (revolute; prismatic joints get 45 % of their range), omega [rad/s]
    for the first joint and omega / (1 + spread j) for joint j, margin [rad or m] kept
    from each limit.
    """
    amp, bias = joint_swing(arm, amplitude, margin)
    omegas = omega / (1.0 + spread * np.arange(arm.nv))
    return RampedSine(tuple(amp), tuple(omegas), (0.0,), tuple(bias), ramp_time, nv=arm.nv)


def minjerk_for_arm(
    arm: Arm, amplitude: float = 0.3, segment_time: float = 2.0, margin: float = 0.05
) -> MinimumJerk:
    """Minimum-jerk moves centre -> +swing -> centre -> -swing -> ..., inside the limits.

    The first move starts at home (the centre may be offset from home to fit the limits).
    """
    amp, bias = joint_swing(arm, amplitude, margin)
    points = [np.zeros(arm.nv), bias + amp, bias, bias - amp]
    return MinimumJerk(tuple(tuple(p) for p in points), segment_time, cyclic=True)


def check_reference_end(reference: Reference, duration: float) -> None:
    """Refuse a reference that ends before ``duration`` [s] (a CSV file shorter than the
    run), unless it holds its last row: then a ReferenceHoldWarning."""
    check_end = getattr(reference, "check_end", None)
    if check_end is not None:
        check_end(duration)


def check_reference_limits(arm: Arm, reference: Reference, duration: float) -> list[str]:
    """Warn (ReferenceLimitWarning) for each joint the reference takes outside its limits
    (after :func:`check_reference_end`)."""
    check_reference_end(reference, duration)
    lo, hi = arm.position_limits()
    (s_lo, s_hi), _ = reference_range(reference, duration)
    home = arm.angles(arm.q_home)
    names = arm.joint_names
    out = []
    for j in range(arm.nv):
        if home[j] + s_lo[j] < lo[j] - 1e-9 or home[j] + s_hi[j] > hi[j] + 1e-9:
            msg = (
                f"the reference takes joint {shown(names[j])} to [{home[j] + s_lo[j]:.3f}, "
                f"{home[j] + s_hi[j]:.3f}], outside its limits [{lo[j]:.3f}, {hi[j]:.3f}]"
            )
            warnings.warn(msg, ReferenceLimitWarning, stacklevel=2)
            out.append(msg)
    return out


@dataclass(frozen=True)
class ReferenceSpec:
    """Which reference to build for the arm, and its parameters (:data:`REFERENCE_KEYS`;
    ``csv``: ``file`` and ``hold``, see :class:`~dobac_pin.reference.SampledReference`;
    ``circle``, ``line`` and ``waypoints``: a frame's path in task space,
    :class:`~dobac_pin.reference.TaskSpace`, solved over the run's duration; a ``csv``
    file whose header reads ``t, x, y, z[, qw, qx, qy, qz]`` is ``waypoints``)."""

    kind: str = "sine"
    """The reference's kind, one of :data:`REFERENCE_KEYS` (sine, minjerk, csv, circle, line,
    waypoints)."""
    params: dict = field(default_factory=dict)
    """Its parameters, by the names :data:`REFERENCE_KEYS` lists for the kind."""

    def __post_init__(self) -> None:
        if self.kind not in REFERENCE_KEYS:
            close = difflib.get_close_matches(str(self.kind).lower(), list(REFERENCE_KEYS), n=2)
            hint = f"did you mean {' or '.join(close)}? " if close else ""
            raise ConfigError(
                "reference.kind", self.kind, f"{hint}must be one of {', '.join(REFERENCE_KEYS)}"
            )
        check_keys("reference", self.params, REFERENCE_KEYS[self.kind])
        if self.kind in ("csv", "waypoints") and not isinstance(self.params.get("file"), str):
            raise ConfigError("reference.file", self.params.get("file"), "must name a CSV file")
        if not isinstance(self.params.get("hold", False), bool):
            raise ConfigError("reference.hold", self.params["hold"], "must be true or false")

    def build(self, arm: Arm, duration: float | None = None) -> Reference:
        """The reference for ``arm``; a task-space one is solved over ``duration`` [s]."""
        try:
            if self.kind in TASK_SPACE_KINDS or (
                self.kind == "csv" and is_task_csv(self.params["file"])
            ):
                return self._task_space(arm, duration)
            return self._build(arm)
        except (TypeError, ValueError) as exc:
            if isinstance(exc, DobacError):  # a ConfigError, a path out of reach
                raise
            raise ConfigError(f"reference ({self.kind})", self.params, str(exc)) from None

    def _build(self, arm: Arm) -> Reference:
        p = dict(self.params)
        if self.kind == "sine":
            return sine_for_arm(arm, **p)
        if self.kind == "minjerk":
            waypoints = p.pop("waypoints", None)
            if waypoints is not None:
                return MinimumJerk(tuple(map(tuple, waypoints)), p.get("segment_time", 2.0))
            return minjerk_for_arm(arm, **p)
        ref = SampledReference.from_csv(
            p["file"], offset=arm.angles(arm.q_home), hold=p.get("hold", False)
        )
        if ref.nv != arm.nv:
            raise ConfigError(
                "reference", p["file"], f"has {ref.nv} joint columns, the arm has {arm.nv}"
            )
        return ref

    def _task_space(self, arm: Arm, duration: float | None) -> TaskSpace:
        kind = "waypoints" if self.kind == "csv" else self.kind
        if duration is None and kind != "waypoints":
            raise ConfigError(f"reference ({kind})", self.params, "needs the run's duration")
        key = (
            arm.name,
            arm.urdf,
            tuple(arm.joint_names),
            arm.q_home.tobytes(),
            kind,
            tuple(sorted((k, repr(v)) for k, v in self.params.items())),
            duration,
        )
        if key in _SOLVED:
            return _SOLVED[key]
        p = dict(self.params)
        if kind == "circle":
            ref = TaskSpace.circle(arm, duration, **p)
        elif kind == "line":
            ref = TaskSpace.line(arm, duration, **p)
        else:
            ref = TaskSpace.from_csv(arm, p.pop("file"), duration, **p)
        if len(_SOLVED) >= _SOLVED_MAX:
            _SOLVED.pop(next(iter(_SOLVED)))
        _SOLVED[key] = ref
        return ref


def held(reference) -> ReferenceSpec:
    """The CSV reference ``reference`` (a ReferenceSpec) holding its last row past its end
    (``--hold-reference``); any other reference is refused: it has no end to hold."""
    if not (isinstance(reference, ReferenceSpec) and reference.kind in ("csv", "waypoints")):
        raise ConfigError(
            "--hold-reference",
            getattr(reference, "kind", type(reference).__name__),
            "holds a CSV reference only (--reference FILE.csv, or kind = 'csv' under [reference])",
        )
    return ReferenceSpec(reference.kind, {**reference.params, "hold": True})
