"""Reference trajectories with exact derivatives up to the second.

A reference gives, at time t, the joint-space target as a tangent vector ``s`` about the
arm's home configuration (so ``q_ref = pin.integrate(model, q_home, s)``) and its first
two time derivatives. Tangent coordinates keep continuous joints (nq = 2, nv = 1) right.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple, Protocol

import numpy as np
from numba import njit

from .config import Vector, _as_vector, broadcast
from .exceptions import ConfigError


class ReferenceSample(NamedTuple):
    s: np.ndarray  # target, tangent coordinates about q_home [rad or m]
    s_dot: np.ndarray  # first derivative [rad/s]
    s_ddot: np.ndarray  # second derivative [rad/s^2]


class Reference(Protocol):
    nv: int

    def sample(self, t: float) -> ReferenceSample: ...


@njit(cache=True)
def ramped_sine_at(t, P, ramp_time, s, s_dot, s_ddot):
    """s, s', s'' of a RampedSine at time t, P rows = amplitude, omega, phase, bias."""
    decay = math.exp(-t / ramp_time)
    e, e1, e2 = 1.0 - decay, decay / ramp_time, -decay / ramp_time**2
    for j in range(s.shape[0]):
        A, w = P[0, j], P[1, j]
        arg = w * t + P[2, j]
        sin, cos = math.sin(arg), math.cos(arg)
        p, p1, p2 = P[3, j] + A * sin, A * w * cos, -A * w * w * sin
        s[j] = p * e
        s_dot[j] = p1 * e + p * e1
        s_ddot[j] = p2 * e + 2.0 * p1 * e1 + p * e2


@njit(cache=True)
def ramped_sine_many(t, P, ramp_time, S, SD, SDD):
    for i in range(t.shape[0]):
        ramped_sine_at(t[i], P, ramp_time, S[i], SD[i], SDD[i])


@dataclass(frozen=True)
class RampedSine:
    """s_j(t) = (bias_j + A_j sin(w_j t + phase_j)) (1 - exp(-t / ramp_time)).

    The paper's Sec. 4.1 references are A = (0.6, 0.8) rad, w = 3.14 rad/s, no bias; its
    Sec. 4.2 reference 10 [1 - cos(3.14 t)] [1 - exp(-t)] is bias = A = 10 (in the unit
    chosen), phase = -pi/2. The ramp (1 - exp(-t)) starts the motion at rest.
    """

    amplitude: Vector
    omega: Vector = (3.14,)
    phase: Vector = (0.0,)
    bias: Vector = (0.0,)
    ramp_time: float = 1.0  # [s]
    nv: int = 0  # 0: the length of the longest per-joint tuple

    def __post_init__(self) -> None:
        for name in ("amplitude", "omega", "phase", "bias"):
            object.__setattr__(self, name, _as_vector(name, getattr(self, name), positive=False))
        if not (math.isfinite(self.ramp_time) and self.ramp_time > 0):
            raise ConfigError("ramp_time", self.ramp_time, "must be finite and > 0")
        object.__setattr__(self, "ramp_time", float(self.ramp_time))
        n = self.nv or max(len(self.amplitude), len(self.omega), len(self.phase), len(self.bias))
        object.__setattr__(self, "nv", n)
        P = np.array(
            [broadcast(getattr(self, k), n, k) for k in ("amplitude", "omega", "phase", "bias")]
        )
        object.__setattr__(self, "_P", P)  # the compiled formula's parameters

    def sample(self, t: float) -> ReferenceSample:
        out = np.empty((3, self.nv))
        ramped_sine_at(float(t), self._P, self.ramp_time, out[0], out[1], out[2])  # type: ignore[attr-defined]
        return ReferenceSample(out[0], out[1], out[2])

    def sample_many(self, t: np.ndarray):
        """s, s', s'' at the times t (n,), each of shape (n, nv)."""
        t = np.ascontiguousarray(t, dtype=float).reshape(-1)
        S, SD, SDD = (np.empty((t.shape[0], self.nv)) for _ in range(3))
        ramped_sine_many(t, self._P, self.ramp_time, S, SD, SDD)  # type: ignore[attr-defined]
        return S, SD, SDD


def reference_range(reference: Reference, duration: float, n: int = 4001):
    """Per-joint (min, max) of s and of s_dot over [0, duration], sampled on n points."""
    ts = np.linspace(0.0, duration, n)
    many = getattr(reference, "sample_many", None)
    if many is not None:
        s, sd, _ = many(ts)
    else:
        samples = [reference.sample(t) for t in ts]
        s = np.array([x.s for x in samples])
        sd = np.array([x.s_dot for x in samples])
    s, sd = np.asarray(s).reshape(n, -1), np.asarray(sd).reshape(n, -1)
    return (s.min(0), s.max(0)), (sd.min(0), sd.max(0))


def minimum_jerk_profile(tau: np.ndarray | float):
    """The quintic 10 tau^3 - 15 tau^4 + 6 tau^5 and its first two derivatives in tau."""
    t = np.clip(tau, 0.0, 1.0)
    p = t**3 * (10.0 - 15.0 * t + 6.0 * t * t)
    dp = 30.0 * t * t * (1.0 - t) ** 2
    ddp = 60.0 * t * (1.0 - t) * (1.0 - 2.0 * t)
    return p, dp, ddp


@dataclass(frozen=True)
class MinimumJerk:
    """Point-to-point minimum-jerk moves through waypoints, one every ``segment_time`` s.

    ``waypoints`` is a sequence of tangent vectors about home (each of length nv); the
    motion starts at the first, moves to each next one in turn with zero velocity and
    acceleration at every waypoint, and (``cyclic``) returns to the first and repeats.
    """

    waypoints: tuple[Vector, ...]
    segment_time: float = 2.0  # [s]
    cyclic: bool = True
    nv: int = 0

    def __post_init__(self) -> None:
        pts = [tuple(float(x) for x in w) for w in self.waypoints]
        if len(pts) < 2 or len({len(w) for w in pts}) != 1:
            raise ConfigError("waypoints", self.waypoints, "needs >= 2 points of equal length")
        if not all(math.isfinite(x) for w in pts for x in w):
            raise ConfigError("waypoints", self.waypoints, "every entry must be finite")
        if not (math.isfinite(self.segment_time) and self.segment_time > 0):
            raise ConfigError("segment_time", self.segment_time, "must be finite and > 0 [s]")
        object.__setattr__(self, "waypoints", tuple(pts))
        object.__setattr__(self, "nv", len(pts[0]))
        loop = pts + [pts[0]] if self.cyclic else pts
        object.__setattr__(self, "_points", np.array(loop))

    def sample(self, t: float) -> ReferenceSample:
        pts = self._points  # type: ignore[attr-defined]
        n_seg = len(pts) - 1
        T = self.segment_time
        k = int(t // T)
        if self.cyclic:
            k %= n_seg
            local = t - T * math.floor(t / T)
        elif k >= n_seg:
            return ReferenceSample(pts[-1].copy(), np.zeros(self.nv), np.zeros(self.nv))
        else:
            local = t - k * T
        p, dp, ddp = minimum_jerk_profile(local / T)
        delta = pts[k + 1] - pts[k]
        return ReferenceSample(pts[k] + p * delta, (dp / T) * delta, (ddp / T**2) * delta)


class CallableReference:
    """A user function ``fn(t) -> (s, s_dot, s_ddot)`` with its own exact derivatives."""

    def __init__(self, fn, nv: int) -> None:
        self.fn = fn
        self.nv = int(nv)
        s = self.sample(0.0)
        if any(x.shape != (self.nv,) for x in s):
            raise ConfigError("reference", fn, f"must return three arrays of length {nv}")

    def sample(self, t: float) -> ReferenceSample:
        out = self.fn(t)
        if not isinstance(out, tuple | list) or len(out) != 3:
            raise ConfigError("reference", self.fn, "must return (s, s_dot, s_ddot)")
        return ReferenceSample(*(np.asarray(x, dtype=float).reshape(-1) for x in out))


class SampledReference:
    """Samples (t_i, s_i) interpolated by a C2 cubic spline, differentiated exactly.

    The spline (scipy's ``CubicSpline``, clamped to zero velocity at both ends) is the
    reference: its first and second derivatives are those of the interpolant itself, not
    finite differences. After the last sample the reference holds still.
    """

    def __init__(self, t: np.ndarray, s: np.ndarray) -> None:
        from scipy.interpolate import CubicSpline

        t = np.asarray(t, dtype=float)
        s = np.asarray(s, dtype=float)
        if s.ndim == 1:
            s = s[:, None]
        if t.ndim != 1 or len(t) < 2 or s.shape[0] != len(t):
            raise ConfigError("samples", s.shape, "need >= 2 rows of time and one column per joint")
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(s))):
            raise ConfigError("samples", "non-finite", "every sample must be finite")
        if np.any(np.diff(t) <= 0):
            raise ConfigError("samples", "time column", "time must increase strictly")
        self.t0, self.t1 = float(t[0]), float(t[-1])
        self.nv = s.shape[1]
        self.spline = CubicSpline(t, s, bc_type="clamped")
        self._d1 = self.spline.derivative(1)
        self._d2 = self.spline.derivative(2)

    def sample(self, t: float) -> ReferenceSample:
        if t >= self.t1:
            return ReferenceSample(self.spline(self.t1), np.zeros(self.nv), np.zeros(self.nv))
        tc = max(t, self.t0)
        return ReferenceSample(self.spline(tc), self._d1(tc), self._d2(tc))

    @classmethod
    def from_csv(cls, path, offset: np.ndarray | None = None) -> SampledReference:
        """Read ``t, p_1, ..., p_nv`` rows (a header line is allowed); s = p - offset."""
        from pathlib import Path

        path = Path(path)
        if not path.is_file():
            raise ConfigError("reference", str(path), "no such CSV file")
        data = _read_csv(path)
        if data.ndim != 2 or data.shape[1] < 2 or np.isnan(data).any():
            raise ConfigError("reference", str(path), "needs numeric rows: t, p_1, ..., p_nv")
        if offset is not None and data.shape[1] - 1 != len(offset):
            raise ConfigError(
                "reference", str(path),
                f"has {data.shape[1] - 1} joint columns, the arm has {len(offset)} joints",
            )  # fmt: skip
        s = data[:, 1:] - (0.0 if offset is None else np.asarray(offset, dtype=float))
        return cls(data[:, 0], s)


def _read_csv(path) -> np.ndarray:
    """Numeric rows of a CSV file; '#' comments, blank lines and one header line allowed."""
    rows: list[list[float]] = []
    header_seen = False
    with open(path) as f:
        for lineno, line in enumerate(f, 1):
            line = line.split("#", 1)[0].strip()
            if not line:
                continue
            try:
                rows.append([float(x) for x in line.split(",")])
            except ValueError:
                if rows or header_seen:
                    where = f"{path}:{lineno}"
                    raise ConfigError("reference", where, "is not a numeric row") from None
                header_seen = True  # the header line
                continue
    if not rows or len({len(r) for r in rows}) != 1:
        raise ConfigError("reference", str(path), "needs rows of equal length: t, p_1, ..., p_nv")
    return np.array(rows)
