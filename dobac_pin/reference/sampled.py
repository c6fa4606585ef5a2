"""References from data: a user function, or samples (a CSV file) through a C2 spline."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np

from .._validation import check_allocation
from ..exceptions import ConfigError, shown
from .base import ReferenceSample


class ReferenceHoldWarning(UserWarning):
    """A sampled reference ends before the run does and holds its last sample from then on."""


# The CSV files (and their end times) already warned about: once per process, as
# Python's own warnings are once per place, so a reference rebuilt for each run of a
# command (the check before it runs, then each controller's run) warns once.
_HELD_FILES: set[tuple[str, float]] = set()
END_TOLERANCE = 1e-9  # [s] a run may end this far past the last sample and still fit
# The closest two samples may be [s]: the spline's velocity and acceleration divide by the
# spacing h (s' ~ dp / h, s'' ~ dp / h^2), so samples 1e-300 s apart overflow to inf and
# NaN; 1e-6 s is far below any control period (the paper's is 5e-4 s) and keeps s'' finite.
MIN_SPACING = 1e-6
# The largest magnitude of a sampled position [rad or m] (1e6 rad: 1.6e5 turns), so that
# the spline's coefficients (positions / h^3) stay finite at the closest spacing.
MAX_POSITION = 1e6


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

    def __init__(
        self, t: np.ndarray, s: np.ndarray, hold: bool = False, source: str | None = None
    ) -> None:
        from scipy.interpolate import CubicSpline  # 0.5 s to import: only for sampled data

        t = np.asarray(t, dtype=float)
        s = np.asarray(s, dtype=float)
        if s.ndim == 1:
            s = s[:, None]
        if t.ndim != 1 or len(t) < 2 or s.shape[0] != len(t):
            raise ConfigError("samples", s.shape, "need >= 2 rows of time and one column per joint")
        field, value = ("reference", source) if source else ("samples", "time column")
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(s))):
            raise ConfigError(field, source or "non-finite", "every sample must be finite")
        if np.abs(s).max() > MAX_POSITION:
            raise ConfigError(
                field,
                source or "positions",
                f"has a position of "
                f"{np.abs(s).max():g}: every position must be within "
                f"+-{MAX_POSITION:g} rad or m",
            )
        gaps = np.diff(t)
        k = int(np.argmin(gaps))
        where = f"samples {k + 1} and {k + 2}: t = {t[k]:.17g} s, {t[k + 1]:.17g} s"
        if gaps[k] <= 0:
            raise ConfigError(field, value, f"time must increase strictly ({where})")
        if gaps[k] < MIN_SPACING:
            raise ConfigError(
                field,
                value,
                f"samples must be >= {MIN_SPACING:g} s apart ({where}): the spline's "
                "velocity and acceleration divide by the spacing; merge or resample them",
            )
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
                "reference",
                what,
                f"ends at t = {self.t1:g} s, before the run does (t = {t_end:g} s): give samples "
                "up to the run's end, shorten the run, or hold the last sample (hold = true "
                "under [reference], --hold-reference, SampledReference(..., hold=True))",
            )
        key = (what, self.t1)
        if self._warned or (self.source is not None and key in _HELD_FILES):
            return
        self._warned = True
        if self.source is not None:
            _HELD_FILES.add(key)
        warnings.warn(
            f"the reference {what} ends at t = {self.t1:g} s, before the run does "
            f"(t = {t_end:g} s): it holds its last sample, at rest, from t = {self.t1:g} s",
            ReferenceHoldWarning,
            stacklevel=3,
        )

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
        S, SD, SDD = (
            np.asarray(f(tc), dtype=float).reshape(len(t), self.nv)
            for f in (self.spline, self._d1, self._d2)
        )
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
                "reference",
                str(path),
                f"has {data.shape[1] - 1} joint columns, the arm has {len(offset)} joints",
            )
        t0 = data[0, 0]
        if np.isfinite(t0) and abs(t0) > END_TOLERANCE:
            raise ConfigError(
                "reference",
                str(path),
                f"starts at t = {t0:g} s: the time column starts at 0 (the "
                f"run's start): subtract {t0:g} s from it",
            )
        s = data[:, 1:] - (0.0 if offset is None else np.asarray(offset, dtype=float))
        return cls(data[:, 0], s, hold=hold, source=str(path))


def _count_lines(path) -> int:
    """The number of lines of a file (read in blocks: no more memory than one)."""
    count, last = 0, b"\n"
    with open(path, "rb") as f:
        while block := f.read(2**20):
            count += block.count(b"\n")
            last = block[-1:]
    return count + (last != b"\n")


def _lines(f, skip: int = 0):
    """(line number, text) of the lines after the first ``skip`` that hold something, with
    their comments and surrounding spaces removed."""
    for lineno, raw in enumerate(f, 1):
        line = raw.split("#", 1)[0].strip()
        if line and lineno > skip:
            yield lineno, line


def _width(line: str) -> int:
    """The number of numbers of a row, 0 if it is not a numeric row."""
    try:
        return len([float(x) for x in line.split(",")])
    except ValueError:
        return 0


def _first_row(path) -> tuple[int, int]:
    """(the header's line number, 0 without one; the number of columns of the first
    numeric row, 0 if none) of a CSV file."""
    header_at = 0
    with open(path, errors="replace") as f:
        for lineno, line in _lines(f):
            if width := _width(line):
                return header_at, width
            if header_at:
                raise ConfigError("reference", f"{path}:{lineno}", "is not a numeric row")
            header_at = lineno
    return header_at, 0


def _bad_row(path, skip: int, width: int) -> ConfigError:
    """The error for the first row after line ``skip`` that is not ``width`` numbers."""
    with open(path, errors="replace") as f:
        for lineno, line in _lines(f, skip):
            if not (n := _width(line)):
                return ConfigError("reference", f"{path}:{lineno}", "is not a numeric row")
            if n != width:
                return ConfigError(
                    "reference",
                    f"{path}:{lineno}",
                    f"has {n} columns, the rows before it {width}: give rows "
                    "of equal length t, p_1, ..., p_nv",
                )
    return ConfigError("reference", str(path), "needs numeric rows: t, p_1, ..., p_nv")


#: The memory [bytes] per value (a row's time or position) that reading a CSV reference
#: and building its spline take at their peak, measured: the parsed table (twice, while
#: numpy grows it), the positions, and scipy's CubicSpline with its two derivatives
#: (12 floats per position, 5 per time row, at the peak of its solve).
CSV_BYTES_PER_ROW = (8 * 15, 8 * 7)  # [bytes] per joint column, per row


def _read_csv(path) -> np.ndarray:
    """Numeric rows of a CSV file; '#' comments, blank lines and one header line allowed.

    Before anything is parsed, the file's lines bound its rows: a file whose table and
    spline would exceed the memory budget (:func:`dobac_pin._validation.memory_budget`) is
    refused then; numpy parses the rows (``np.loadtxt``, after the header)."""
    skip, width = _first_row(path)
    if width:
        rows = _count_lines(path) - skip
        per_joint, per_row = CSV_BYTES_PER_ROW
        check_allocation(
            f"the reference {shown(path)} ({rows} rows of {width} columns)",
            float(rows) * (per_row + per_joint * max(width - 1, 1)),
            "give fewer rows (a cubic spline needs no more than a few per second of motion) "
            "or resample the file",
        )
    with open(path, errors="replace") as f, warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # "input contained no data": said below
        rows = (line for _, line in _lines(f, skip))
        try:
            data = np.loadtxt(rows, delimiter=",", comments=None, ndmin=2, dtype=float)
        except ValueError:
            raise _bad_row(path, skip, width) from None
    if not data.size:
        raise ConfigError("reference", str(path), "needs rows of equal length: t, p_1, ..., p_nv")
    return data
