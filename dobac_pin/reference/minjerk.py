"""Point-to-point minimum-jerk moves through waypoints."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .._validation import Vector
from ..exceptions import ConfigError
from .base import ReferenceSample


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
