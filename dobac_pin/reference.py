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

from .config import Vector, _as_vector, broadcast
from .exceptions import ConfigError


class ReferenceSample(NamedTuple):
    s: np.ndarray  # target, tangent coordinates about q_home [rad or m]
    s_dot: np.ndarray  # first derivative [rad/s]
    s_ddot: np.ndarray  # second derivative [rad/s^2]


class Reference(Protocol):
    nv: int

    def sample(self, t: float) -> ReferenceSample: ...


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
        n = self.nv or max(len(self.amplitude), len(self.omega), len(self.phase), len(self.bias))
        object.__setattr__(self, "nv", n)
        for name in ("amplitude", "omega", "phase", "bias"):
            object.__setattr__(self, f"_{name}", np.array(broadcast(getattr(self, name), n, name)))

    def sample(self, t: float) -> ReferenceSample:
        A, w = self._amplitude, self._omega  # type: ignore[attr-defined]
        arg = w * t + self._phase  # type: ignore[attr-defined]
        sin, cos = np.sin(arg), np.cos(arg)
        p = self._bias + A * sin  # type: ignore[attr-defined]
        p1 = A * w * cos
        p2 = -A * w * w * sin
        decay = math.exp(-t / self.ramp_time)
        e, e1, e2 = 1.0 - decay, decay / self.ramp_time, -decay / self.ramp_time**2
        return ReferenceSample(p * e, p1 * e + p * e1, p2 * e + 2.0 * p1 * e1 + p * e2)


def reference_range(reference: Reference, duration: float, n: int = 4001):
    """Per-joint (min, max) of s and of s_dot over [0, duration], sampled on n points."""
    ts = np.linspace(0.0, duration, n)
    samples = [reference.sample(t) for t in ts]
    s = np.array([x.s for x in samples])
    sd = np.array([x.s_dot for x in samples])
    return (s.min(0), s.max(0)), (sd.min(0), sd.max(0))
