"""References from data: a user function, or samples (a CSV file) through a C2 spline."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np

from ..exceptions import ConfigError
from .base import ReferenceSample


class ReferenceHoldWarning(UserWarning):
    """A sampled reference ends before the run does and holds its last sample from then on."""


# The CSV files (and their end times) already warned about: once per process, as
# Python's own warnings are once per place, so a reference rebuilt for each run of a
# command (the check before it runs, then each controller's run) warns once.
_HELD_FILES: set[tuple[str, float]] = set()
END_TOLERANCE = 1e-9  # [s] a run may end this far past the last sample and still fit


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
    finite differences. It covers [t_0, t_last]; before t_0 it is at its first sample.

    A run longer than the samples is refused (a :class:`ConfigError` before it starts,
    saying where the samples end) unless ``hold``: then the reference holds its last
    sample, at rest, after t_last, and says so once with a :class:`ReferenceHoldWarning`.
    A run samples its whole table first (``sample_many``, which checks the end);
    ``sample(t)`` alone evaluates anywhere, held past the end.
    ``source`` names the samples in those messages (``from_csv`` gives the file).
    """

    def __init__(self, t: np.ndarray, s: np.ndarray, hold: bool = False,
                 source: str | None = None) -> None:  # fmt: skip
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
        if not isinstance(hold, bool):
            raise ConfigError("hold", hold, "must be true or false")
        self.t0, self.t1 = float(t[0]), float(t[-1])
        self.nv = s.shape[1]
        self.hold = hold
        self.source = source
        self._warned = False
        self.spline = CubicSpline(t, s, bc_type="clamped")
        self._d1 = self.spline.derivative(1)
        self._d2 = self.spline.derivative(2)

    def check_end(self, t_end: float) -> None:
        """Refuse a run to ``t_end`` [s] past the last sample, unless ``hold`` (then warn, once)."""
        if t_end <= self.t1 + END_TOLERANCE:
            return
        what = self.source or "the samples"
        if not self.hold:
            raise ConfigError(
                "reference", what,
                f"ends at t = {self.t1:g} s, before the run does (t = {t_end:g} s): give samples "
                "up to the run's end, shorten the run, or hold the last sample (hold = true "
                "under [reference], --hold-reference, SampledReference(..., hold=True))",
            )  # fmt: skip
        key = (what, self.t1)
        if self._warned or (self.source is not None and key in _HELD_FILES):
            return
        self._warned = True
        if self.source is not None:
            _HELD_FILES.add(key)
        warnings.warn(
            f"the reference {what} ends at t = {self.t1:g} s, before the run does "
            f"(t = {t_end:g} s): it holds its last sample, at rest, from t = {self.t1:g} s",
            ReferenceHoldWarning, stacklevel=3,
        )  # fmt: skip

    def sample(self, t: float) -> ReferenceSample:
        if t >= self.t1:
            return ReferenceSample(self.spline(self.t1), np.zeros(self.nv), np.zeros(self.nv))
        tc = max(t, self.t0)
        return ReferenceSample(self.spline(tc), self._d1(tc), self._d2(tc))

    def sample_many(self, t: np.ndarray):
        """s, s', s'' at the times t (n,), each of shape (n, nv) (a run's whole table: the
        check of its end happens here, before the run starts)."""
        t = np.asarray(t, dtype=float).reshape(-1)
        if len(t):
            self.check_end(float(t.max()))
        after = t >= self.t1
        tc = np.clip(t, self.t0, self.t1)
        S, SD, SDD = (np.asarray(f(tc), dtype=float).reshape(len(t), self.nv)
                      for f in (self.spline, self._d1, self._d2))  # fmt: skip
        SD[after] = 0.0
        SDD[after] = 0.0
        return S, SD, SDD

    @classmethod
    def from_csv(
        cls, path, offset: np.ndarray | None = None, hold: bool = False
    ) -> SampledReference:
        """Read ``t, p_1, ..., p_nv`` rows (a header line is allowed); s = p - offset;
        ``hold``: see the class."""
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
        return cls(data[:, 0], s, hold=hold, source=str(path))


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
