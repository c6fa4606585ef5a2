"""Named layouts of the flat arrays the compiled steps share: described once, used everywhere.

A controller's compiled step takes two flat float arrays, its parameters ``P`` and its
state ``X`` (numba charges every array argument on every call, so everything rides in
these two). Both start with the tracking law's part and go on with the controller's own:

    P = [law parameters | the controller's own parameters]
    X = [out | law scratch | the controller's own state]

``out`` holds each tick's diagnostics, the same for every controller (:class:`OutLayout`),
and is what the simulation logs. The controller's own parts are described by a
:class:`Layout` (field names and shapes); the offsets of its fields are written into a
header at the start of its own parameters, so the compiled code finds every field
through the one description and never counts offsets itself.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numba import njit

# The accessors below are inlined where they are called (inline="always"): compiled on
# their own, each call with a different constant (a block, a field) would be a compile
# of its own, seconds of a first run for a few index sums.

# --- out: the diagnostics of a tick ------------------------------------------------------
# Blocks of nv entries, then scalars.
OUT_BLOCKS = ("u", "u_demand", "f_hat", "xi_hat", "z1")
OUT_SCALARS = ("value", "wa_norm", "wc_norm")
U, U_DEMAND, F_HAT, XI_HAT, Z1 = range(len(OUT_BLOCKS))  # block indices
VALUE, WA_NORM, WC_NORM = range(len(OUT_SCALARS))  # scalar indices
N_OUT_BLOCKS, N_OUT_SCALARS = len(OUT_BLOCKS), len(OUT_SCALARS)
OUT_DOC = {
    "u": "the torque the controller returns (after its own saturation) [N m]",
    "u_demand": "the torque before saturation [N m]",
    "f_hat": "the learned (actor) part of the lumped estimate [rad/s^2]",
    "xi_hat": "the observed (disturbance observer) part of the lumped estimate [rad/s^2]",
    "z1": "the tracking error q - q_ref [rad]",
    "value": "the critic's value V_hat [-]",
    "wa_norm": "the Frobenius norm of the actor weights [-]",
    "wc_norm": "the norm of the critic weights [-]",
}


@njit(cache=True, inline="always")
def out_size(nv):
    """Length of ``out``."""
    return N_OUT_BLOCKS * nv + N_OUT_SCALARS


@njit(cache=True, inline="always")
def out_block(out, i, nv):
    """Block i (U, U_DEMAND, F_HAT, XI_HAT or Z1) of ``out``: a view of nv entries."""
    return out[i * nv : (i + 1) * nv]


@njit(cache=True, inline="always")
def out_scalar(nv, i):
    """Index in ``out`` of scalar i (VALUE, WA_NORM or WC_NORM)."""
    return N_OUT_BLOCKS * nv + i


class OutLayout:
    """Names to slices of ``out`` for an arm of nv joints (Python side); ``doc`` says
    what each field holds."""

    doc = OUT_DOC

    def __init__(self, nv: int) -> None:
        self.nv = nv
        self.size = int(out_size(nv))
        self.slices: dict[str, slice | int] = {
            name: slice(i * nv, (i + 1) * nv) for i, name in enumerate(OUT_BLOCKS)
        }
        for i, name in enumerate(OUT_SCALARS):
            self.slices[name] = int(out_scalar(nv, i))

    def columns(self, table: np.ndarray) -> dict[str, np.ndarray]:
        """Each field's columns of a log whose last axis is ``out`` (views)."""
        return {name: table[..., s] for name, s in self.slices.items()}


# --- the tracking law's part of P and X --------------------------------------------------
# P: scalars, then per-joint rows.
LAW_K1, LAW_K2, LAW_DT, LAW_LIMITED, N_LAW_SCALARS = range(5)
LAW_LIMIT, LAW_QHOME, N_LAW_ROWS = range(3)
# X after out: blocks of nv, then the nv x nv Cholesky work matrix.
W_Z1_DOT, W_GU, W_DU, W_DGU, N_WORK_BLOCKS = range(5)


@njit(cache=True, inline="always")
def law_params_size(nv):
    return N_LAW_SCALARS + N_LAW_ROWS * nv


@njit(cache=True, inline="always")
def law_state_size(nv):
    return out_size(nv) + N_WORK_BLOCKS * nv + nv * nv


@njit(cache=True, inline="always")
def law_row(P, row, nv):
    """Row LAW_LIMIT or LAW_QHOME of the law's parameters (nv entries)."""
    o = N_LAW_SCALARS + row * nv
    return P[o : o + nv]


@njit(cache=True, inline="always")
def work_block(X, i, nv):
    """Block i (W_Z1_DOT, W_GU, W_DU, W_DGU) of the law's scratch."""
    o = out_size(nv) + i * nv
    return X[o : o + nv]


@njit(cache=True, inline="always")
def cholesky_work(X, nv):
    o = out_size(nv) + N_WORK_BLOCKS * nv
    return X[o : o + nv * nv].reshape((nv, nv))


# --- a controller's own part: named fields ---------------------------------------------


class Layout:
    """Named fields (name, shape) laid one after another in a flat float array.

    ``offsets`` [k] is where field k starts; a controller writes them into the header of
    its own parameters (:meth:`header`), and its compiled code reads them back with
    :func:`field` / :func:`field2`.
    """

    def __init__(self, fields: Sequence[tuple[str, int | tuple[int, ...]]]) -> None:
        self.names = tuple(name for name, _ in fields)
        self.shapes = tuple((s,) if isinstance(s, int) else tuple(s) for _, s in fields)
        sizes = [int(np.prod(s)) for s in self.shapes]
        self.offsets = tuple(int(x) for x in np.concatenate(([0], np.cumsum(sizes)[:-1])))
        self.size = int(sum(sizes))
        self._index = {name: k for k, name in enumerate(self.names)}

    def slice(self, name: str) -> slice:
        k = self._index[name]
        return slice(self.offsets[k], self.offsets[k] + int(np.prod(self.shapes[k])))

    def view(self, array: np.ndarray, name: str) -> np.ndarray:
        """Field ``name`` of a flat array laid out this way (a view, reshaped)."""
        view = array[self.slice(name)].reshape(self.shapes[self._index[name]])
        if not np.shares_memory(view, array):
            raise ValueError("a layout view must share the array's memory")
        return view

    def header(self, base: int) -> np.ndarray:
        """The offsets of the fields, shifted by ``base`` (where the array starts in
        the buffer the compiled code indexes), as floats for a parameter array."""
        return np.asarray(self.offsets, dtype=float) + base


@njit(cache=True, inline="always")
def field(A, P, header, k, size):
    """Field k (size entries) of A, at the offset the header at P[header] records."""
    o = int(P[header + k])
    return A[o : o + size]


@njit(cache=True, inline="always")
def field2(A, P, header, k, rows, cols):
    """Field k of A as a (rows, cols) matrix (a reshape costs ~30 ns in compiled code)."""
    o = int(P[header + k])
    return A[o : o + rows * cols].reshape((rows, cols))
