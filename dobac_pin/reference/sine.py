"""The paper's reference: a sinusoid ramped up from rest, with exact derivatives."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from .._validation import Vector, as_vector, broadcast
from ..exceptions import ConfigError
from .base import ReferenceSample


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
    Sec. 4.2 reference ``10 [1 - cos(3.14 t)] [1 - exp(-t)]`` is bias = A = 10 (in the unit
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
            object.__setattr__(self, name, as_vector(name, getattr(self, name), positive=False))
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
