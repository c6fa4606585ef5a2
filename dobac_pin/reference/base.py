"""What a reference is: the target configuration and its first two derivatives in time.

A reference gives, at time t, the joint-space target as a tangent vector ``s`` about the
arm's home configuration (so ``q_ref = pin.integrate(model, q_home, s)``) and its first
two time derivatives. Tangent coordinates keep continuous joints (nq = 2, nv = 1) right.
"""

from __future__ import annotations

from typing import NamedTuple, Protocol

import numpy as np


class ReferenceSample(NamedTuple):
    s: np.ndarray  # target, tangent coordinates about q_home [rad or m]
    s_dot: np.ndarray  # first derivative [rad/s]
    s_ddot: np.ndarray  # second derivative [rad/s^2]


class Reference(Protocol):
    nv: int

    def sample(self, t: float) -> ReferenceSample: ...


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


def sample_table(reference: Reference, t: np.ndarray):
    """s, s', s'' at every time of t, shape (n, nv) each (vectorised where the
    reference offers ``sample_many``)."""
    many = getattr(reference, "sample_many", None)
    n = len(t)
    if many is not None:
        S, SD, SDD = many(t)
    else:  # filled in place: no Python object per tick
        S, SD, SDD = (np.empty((n, reference.nv)) for _ in range(3))
        for i, x in enumerate(t):
            S[i], SD[i], SDD[i] = reference.sample(float(x))
    return tuple(np.asarray(x, dtype=float).reshape(n, reference.nv) for x in (S, SD, SDD))
