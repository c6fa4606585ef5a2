"""Checks shared by every configuration dataclass: numbers, per-joint vectors, integers.

Each check raises :class:`~dobac_pin.exceptions.ConfigError` naming the field, the value
and what is required, so that a bad value is refused where it is given.
"""

from __future__ import annotations

import math
import numbers

import numpy as np

from .exceptions import ConfigError

Vector = tuple[float, ...]


def is_bool(x) -> bool:
    return isinstance(x, bool | np.bool_)


def is_real(x) -> bool:
    """A real number (Python or NumPy), not a bool."""
    return isinstance(x, numbers.Real) and not is_bool(x)


def is_finite(x) -> bool:
    try:
        return math.isfinite(x)
    except OverflowError:  # an int beyond float range
        return False


def as_vector(name: str, value, positive: bool, allow_zero: bool = False) -> Vector:
    """``value`` (a number or a sequence of numbers) as a tuple of finite floats."""
    if isinstance(value, np.ndarray) and value.ndim == 0:
        value = value.item()
    if is_real(value):
        values: tuple = (value,)
    else:
        try:
            values = tuple(value)
        except TypeError:
            raise ConfigError(name, value, "must be a number or a sequence of numbers") from None
    if not values:
        raise ConfigError(name, value, "must hold at least one number")
    for x in values:
        if not is_real(x) or not is_finite(x):
            raise ConfigError(name, value, "every entry must be a finite number")
        if positive and (x < 0 or (x == 0 and not allow_zero)):
            raise ConfigError(
                name, value, "every entry must be > 0" + (" or 0" if allow_zero else "")
            )
    return tuple(float(x) for x in values)


def check_positive(name: str, value, allow_zero: bool = False) -> float:
    """``value`` as a finite float > 0 (or >= 0)."""
    ok = is_real(value) and is_finite(value)
    if not ok or value < 0 or (value == 0 and not allow_zero):
        raise ConfigError(
            name, value, "must be a finite number " + (">= 0" if allow_zero else "> 0")
        )
    return float(value)


def check_count(name: str, value, minimum: int = 1) -> int:
    """``value`` as an integer >= minimum (a bool is not an integer here)."""
    if not isinstance(value, numbers.Integral) or is_bool(value) or value < minimum:
        raise ConfigError(name, value, f"must be an integer >= {minimum}")
    return int(value)


def broadcast(values: Vector, n: int, name: str) -> list[float]:
    """A per-joint vector from a tuple of length 1 (broadcast) or n."""
    if len(values) == 1:
        return [values[0]] * n
    if len(values) != n:
        raise ConfigError(name, values, f"needs 1 or {n} entries (one per joint)")
    return list(values)
