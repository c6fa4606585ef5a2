"""References from data: a user function, or samples (a CSV file) through a C2 spline."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..exceptions import ConfigError
from .base import ReferenceSample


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
        from scipy.interpolate import CubicSpline  # 0.5 s to import: only for sampled data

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
