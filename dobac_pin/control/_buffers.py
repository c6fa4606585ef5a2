"""State arrays that live inside one preallocated buffer.

A controller keeps all its state (weights, observer and estimator states, diagnostics,
scratch) in one contiguous float array, so that its compiled step takes a single
argument for it: numba charges each array argument on every call, and that charge is a
large part of a microsecond step. The components (actor, critic, observer, estimator)
expose their pieces of that buffer as ordinary attributes; assigning to one copies into
the buffer, so the compiled step always sees what the user set.
"""

from __future__ import annotations

import numpy as np


class BufferArray:
    """A data descriptor for an array attribute stored in place.

    The first assignment (in ``__init__``) binds the attribute to the given array, which
    may be a view into a larger buffer; later assignments copy into it, after checking
    the shape, so views held elsewhere (the compiled step's buffer) stay current.
    """

    def __set_name__(self, owner: type, name: str) -> None:
        self.name = name
        self.slot = "_" + name

    def __get__(self, obj, objtype=None):
        if obj is None:
            return self
        return obj.__dict__[self.slot]

    def __set__(self, obj, value) -> None:
        current = obj.__dict__.get(self.slot)
        if current is None:
            obj.__dict__[self.slot] = value
            return
        value = np.asarray(value, dtype=float)
        if value.shape != current.shape:
            raise ValueError(
                f"{type(obj).__name__}.{self.name} has shape {current.shape}; got {value.shape}"
            )
        current[...] = value


def rebind(obj, name: str, view: np.ndarray) -> None:
    """Point obj's BufferArray attribute ``name`` at ``view`` (no copy): for an owner
    whose buffer was replaced wholesale, as a deep copy or unpickling does."""
    obj.__dict__["_" + name] = view


def storage(buffer: np.ndarray | None, shape: tuple[int, ...]) -> np.ndarray:
    """A zeroed array of ``shape``: the given buffer view reshaped, or a new array."""
    if buffer is None:
        return np.zeros(shape)
    view = buffer.reshape(shape)
    if not np.shares_memory(view, buffer):
        raise ValueError("the storage buffer must be contiguous")
    view[...] = 0.0
    return view
