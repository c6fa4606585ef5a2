"""The fused tick's loop in compiled code: no Python between Pinocchio's calls.

A fused tick (:func:`dobac_pin.sim.tick.fused_parts`) is ten calls: ``pin.crba`` (and the
controller's ``pin.nonLinearEffects``), the compiled start of the tick, four ``pin.aba``
with three compiled RK4 stages between them, the compiled end. From Python each call
pays the interpreter's and the bindings' charge, most of a 2-joint tick. The extension
:mod:`dobac_pin.sim._native` (C++, built at install against the ``pin`` wheel's headers
and libraries, ``setup.py``) runs the same ticks in one loop: Pinocchio's algorithms
called directly, the same compiled code the bindings call, and the tick's compiled parts
(these numba functions, unchanged) through C function pointers (numba ``cfunc``
wrappers, below), on the very arrays the Python tick uses. The numbers are the same, bit
for bit (tests/test_native.py).

:class:`CompiledLoop` is what a run's parts carry (``Parts.native``) when the loop can
take them: the extension is built and matches the running Pinocchio, no monitor and no
kept measurement (Python callbacks per tick), and the controller's model terms, if any,
are one Pinocchio call it names (``terms_algorithm``). Otherwise, or with
``DOBAC_PIN_NATIVE=0`` in the environment, the run takes the Python tick, with the same
numbers. :func:`status` says which and why.
"""

from __future__ import annotations

import functools
import importlib
import os
from importlib import metadata

import numpy as np
import pinocchio as pin  # first: the extension links the libraries it loads
from numba import carray, njit
from numba import types as nt

from .. import _numba_cache
from .._jit import kernel_name, specialise
from ..control.registry import KERNELS, kernel_code
from ..exceptions import ModelError
from ..plant.rk4 import rk4_stage
from ..plant.sensors import X_Q, X_V, sense
from ..plant.unknowns import E_ROWS
from ._kernels import SENSED_TICK_STARTS, TICK_STARTS, tick_end
from .result import log_width

_MISSING = ""  # why the extension did not import, where it did not
try:
    _native = importlib.import_module(f"{__package__}._native")
except ModuleNotFoundError:  # not built: no C++ compiler at install, or a source checkout
    _native, _MISSING = None, "no C++ compiler at install?"
except ImportError as exc:  # built, but its libraries do not load
    _native, _MISSING = None, str(exc)

ENV = "DOBAC_PIN_NATIVE"  # "0": every run takes the Python tick
# Builds the extension against the Pinocchio installed (build isolation would fetch the
# newest pin from the index instead; cmeel-eigen gives Eigen's headers).
REBUILD = (
    "pip install cmeel-eigen && pip install --no-build-isolation --no-deps --force-reinstall -e ."
)

_F8P = nt.CPointer(nt.float64)
_I8, _F8 = nt.int64, nt.float64
# The C signatures the extension calls (dobac_pin/sim/_native.cpp: start_fn, sense_fn,
# stage_fn, end_fn). Arrays travel as pointers with their sizes; each part returns its
# status: 0, or 1 where the compiled code raised (the tick end: -1 or >= 0 as its check,
# -2 raised).
START = _I8(_I8, _F8, _F8P, _I8, _F8P, _I8, _F8P, _I8, _F8P, _F8P, _F8P, _I8, _F8P, _I8, _F8P, _I8)
SENSE = _I8(_I8, _F8P, _I8, _F8P, _I8, _F8P, _F8P, _I8)
STAGE = _I8(_I8, _F8, _F8, _F8P, _F8P, _F8P, _I8)
KERNEL = _I8(_F8P, _I8, _F8P, _I8, _F8P, _F8P, _F8P, _F8P, _F8P, _F8P, _I8)
END = _I8(_I8, _F8, _F8P, _F8P, _F8P, _F8P, _F8P, _I8, _I8, _F8P, _I8, _F8P, _F8, _I8, _I8)
B_ROWS = 8  # the RK4 buffer's rows (dobac_pin.plant.rk4)


def status() -> tuple[bool, str]:
    """Whether runs may take the compiled loop, and why not when they may not."""
    if os.environ.get(ENV, "1") == "0":
        return False, f"switched off ({ENV}=0)"
    if _native is None:
        return False, f"the extension dobac_pin.sim._native is not built ({_MISSING})"
    if _native.PINOCCHIO_VERSION != pin.__version__:
        return False, (
            f"built against Pinocchio {_native.PINOCCHIO_VERSION}, running {pin.__version__}: "
            f"rebuild it against yours ({REBUILD})"
        )
    boost = _boost_version()
    built = f"{_native.BOOST_VERSION // 100000}.{_native.BOOST_VERSION // 100 % 1000}"
    if boost is not None and not boost.startswith(built + "."):
        return False, f"built against Boost {built}, running {boost}: rebuild it ({REBUILD})"
    return True, "on"


@functools.cache  # the installed distributions' metadata: read once, not every run
def _boost_version() -> str | None:
    try:
        return metadata.version("cmeel-boost")
    except metadata.PackageNotFoundError:  # Boost from elsewhere than the cmeel wheels
        return None


# --- the tick's compiled parts as C functions -----------------------------------------


@njit(cache=True, inline="always")
def _tick_arrays(P_, nP, X_, nX, REF_, n_ref, M_, B_, E_, nv):
    """The arrays of a tick start, (P, X, REF, M, B, E), over the C pointers."""
    return (
        carray(P_, (nP,)),
        carray(X_, (nX,)),
        carray(REF_, (n_ref, 3, nv)),
        carray(M_, (nv, nv)),
        carray(B_, (B_ROWS, nv)),
        carray(E_, (E_ROWS, nv)),
    )


def _start_c(k, t, P_, nP, X_, nX, REF_, n_ref, M_, B_, E_, nv, SP_, nSP, SX_, nSX):
    """tick_start through C pointers (the sensor arrays unused); 1 where it raised."""
    P, X, REF, M, B, E = _tick_arrays(P_, nP, X_, nX, REF_, n_ref, M_, B_, E_, nv)
    try:
        kernel(k, t, P, X, REF, M, B, E)  # noqa: F821 (bound by specialise: TICK_STARTS[code])
    except Exception:  # noqa: BLE001 (numba: the one kind it raises, ModelError)
        return 1
    return 0


def _sensed_start_c(k, t, P_, nP, X_, nX, REF_, n_ref, M_, B_, E_, nv, SP_, nSP, SX_, nSX):
    """sensed_tick_start through C pointers; 1 where it raised."""
    P, X, REF, M, B, E = _tick_arrays(P_, nP, X_, nX, REF_, n_ref, M_, B_, E_, nv)
    SP, SX = carray(SP_, (nSP,)), carray(SX_, (nSX // nv, nv))
    try:
        kernel(k, t, P, X, REF, M, B, E, SP, SX)  # noqa: F821 (SENSED_TICK_STARTS[code])
    except Exception:  # noqa: BLE001
        return 1
    return 0


def _kernel_c(P_, nP, X_, nX, q_, v_, s_, sd_, sdd_, M_, nv):
    """The controller's kernel alone through C pointers (a benchmark's step); 1 where it
    raised."""
    vector = (nv,)
    try:
        kernel(  # noqa: F821 (bound by specialise: KERNELS[code])
            carray(P_, (nP,)),
            carray(X_, (nX,)),
            carray(q_, vector),
            carray(v_, vector),
            carray(s_, vector),
            carray(sd_, vector),
            carray(sdd_, vector),
            carray(M_, (nv, nv)),
        )
    except Exception:  # noqa: BLE001
        return 1
    return 0


def _sense_c(k, SP_, nSP, SX_, nSX, q_, v_, nv):
    sense(
        carray(SP_, (nSP,)), carray(SX_, (nSX // nv, nv)), k, carray(q_, (nv,)), carray(v_, (nv,))
    )
    return 0


def _stage_c(i, h, t, B_, a_, E_, nv):
    rk4_stage(i, h, t, carray(B_, (B_ROWS, nv)), carray(a_, (nv,)), carray(E_, (E_ROWS, nv)))
    return 0


def _end_c(k, h, B_, a_, a1_, M_, LOG_, rows, width, X_, n_out, W_, max_velocity, every, nv):
    try:
        return tick_end(
            k,
            h,
            carray(B_, (B_ROWS, nv)),
            carray(a_, (nv,)),
            carray(a1_, (nv,)),
            carray(M_, (nv, nv)),
            carray(LOG_, (rows, width)),
            carray(X_, (n_out,)),
            carray(W_, (nv + 1, nv)),
            max_velocity,
            every,
        )
    except Exception:  # noqa: BLE001
        return -2


_PARTS: dict[tuple, object] = {}  # the C functions compiled so far, by part (and kernel)


def _part(name: str, code: int | None = None):
    """The C function of a part of the tick (compiled, or loaded from the cache, on the
    first call that needs it): ``start``/``sensed_start`` per kernel code, ``sense``,
    ``stage``, ``end``; ``kernel`` per code, the controller's kernel alone (benchmarks)."""
    key = (name, code)
    if key not in _PARTS:
        _numba_cache.enter()  # into the package's cache folder: see _make_part
        try:
            _PARTS[key] = _make_part(name, code)
        finally:
            _numba_cache.leave()
    return _PARTS[key]


def _make_part(name: str, code: int | None):
    """A part's C function, made (and compiled or loaded) where numba caches the
    package's functions (:mod:`dobac_pin._numba_cache`): each embeds the compiled code
    it calls, so that it must be cached with the version of that code, as the tick
    starts are, not beside this file alone."""
    if name == "start":
        return specialise(_start_c, TICK_STARTS[code], kernel_name(KERNELS[code]), START)
    if name == "kernel":
        return specialise(_kernel_c, KERNELS[code], kernel_name(KERNELS[code]), KERNEL)
    if name == "sensed_start":
        kernel = SENSED_TICK_STARTS[code]
        return specialise(_sensed_start_c, kernel, kernel_name(KERNELS[code]), START)
    template, signature = {
        "sense": (_sense_c, SENSE),
        "stage": (_stage_c, STAGE),
        "end": (_end_c, END),
    }[name]
    return specialise(template, None, "c", signature)


def offset_in(X: np.ndarray, view: np.ndarray) -> int:
    """Where the contiguous ``view`` starts in the flat array ``X`` (in entries)."""
    at, base = view.__array_interface__["data"][0], X.__array_interface__["data"][0]
    index, rest = divmod(at - base, X.itemsize)
    if rest or not 0 <= index <= X.size - view.size or not view.flags.c_contiguous:
        raise ValueError("not a contiguous view of X")
    return index


class CompiledLoop:
    """A run's fused ticks in the compiled loop: ``loop(k0, k1, first, dt)`` runs ticks
    k0 .. k1 - 1 at t = (first + k) dt exactly as the Python tick would, and returns -1 or
    the tick that stopped the run (the divergence check). ``M`` holds the last tick's
    nominal mass matrix. Built by :func:`compiled_loop`; raises ModelError where the
    Python tick would (a mass matrix that is not positive definite)."""

    def __init__(self, controller, stepper, code, REF, LOG, W, every, max_velocity, sensing):
        nv = controller.nv
        self.M = np.zeros((nv, nv))
        # Its own data for the nominal model: the arm's (controller.data) is shared by every
        # controller on the arm, and the loop runs without the GIL (runs in threads).
        self.data = controller.model.createData()
        self._args = (controller, stepper, code, REF, LOG, W, every, max_velocity, sensing)
        self._feed: tuple[np.ndarray, int] | None = None
        self._loop = None

    def feed(self, FF: np.ndarray, tau_ff: np.ndarray) -> None:
        """Write row k of the table FF into the controller's hook ``tau_ff`` (a view of
        its state) before tick k's kernel, as the Python tick's feed-forward does."""
        X = self._args[0].X
        self._feed = (np.ascontiguousarray(FF, dtype=float), offset_in(X, tau_ff))

    def _build(self):
        controller, stepper, code, REF, LOG, W, every, max_velocity, sensing = self._args
        nv, X = controller.nv, controller.X
        terms_at = -1
        if controller.terms_rows:
            terms_at = offset_in(X, controller.terms[0])
        FF, ff_at = (None, -1) if self._feed is None else self._feed
        if sensing is None:
            start, sense_fn, SP, SX, truth = _part("start", code), None, None, None, None
        else:
            start, sense_fn = _part("sensed_start", code), _part("sense")
            SP, SX, truth = sensing.P, sensing.X, controller.model.createData()
        return _native.loop(
            controller.model,
            self.data,
            truth,
            stepper.model,
            stepper.data,
            controller.P,
            X,
            REF,
            self.M,
            stepper.B,
            stepper.E,
            LOG,
            W,
            FF,
            SP,
            SX,
            nv,
            REF.shape[0],
            LOG.shape[0],
            LOG.shape[1],
            controller.out.shape[0],
            every,
            terms_at,
            ff_at,
            X_Q,
            X_V,
            E_ROWS,
            stepper.h,
            max_velocity,
            start.address,
            0 if sense_fn is None else sense_fn.address,
            _part("stage").address,
            _part("end").address,
        )

    def _built(self):
        if self._loop is None:
            self._loop = self._build()
        return self._loop

    def __call__(self, k0: int, k1: int, first: int, dt: float) -> int:
        stop = _native.run(self._built(), k0, k1, first, dt)
        if stop <= -2:
            raise ModelError("the nominal mass matrix is not positive definite")
        return stop

    def hand_back(self) -> None:
        """Leave in the controller's data what the Python tick leaves there, its last M
        and model terms (once a run is over, however it ended; nothing before a tick)."""
        if self._loop is None:
            return
        controller = self._args[0]
        controller.data.M = self.data.M
        if controller.terms_rows:
            controller.data.nle = self.data.nle

    def steps(self, Q: np.ndarray, V: np.ndarray, k0: int, k1: int) -> None:
        """The controller's step of ticks k0 .. k1 - 1 alone (its mass matrix, model terms
        and kernel, as the loop makes them) at the states Q[k], V[k] and the loop's
        reference: what a benchmark times."""
        kernel = _part("kernel", self._args[2]).address
        if _native.steps(self._built(), Q, V, k0, k1, kernel) >= 0:
            raise ModelError("the nominal mass matrix is not positive definite")

    def accelerations(self, Q: np.ndarray, V: np.ndarray, TAU: np.ndarray, k0: int, k1: int):
        """One pin.aba of the plant per row k0 .. k1 - 1 of Q, V, TAU, as the loop calls it
        (its result left in the plant's data): a benchmark's yardstick."""
        _native.accelerations(self._built(), Q, V, TAU, k0, k1)

    def pinocchio_calls(self, n: int) -> None:
        """A tick's Pinocchio calls alone (crba, four aba at the plant's buffer), n times,
        as the loop makes them: a benchmark's yardstick."""
        _native.pinocchio_calls(self._built(), n)


def _terms_known(controller) -> bool:
    """Whether the controller's model terms are the one call the loop makes itself: its
    ``model_terms`` is the one of the class that declares ``terms_algorithm``
    "nonLinearEffects" (a subclass or an instance with a ``model_terms`` of its own runs
    it in Python), and its terms one row."""
    cls = type(controller)
    owner = next((c for c in cls.__mro__ if "terms_algorithm" in vars(c)), None)
    return (
        owner is not None
        and vars(owner)["terms_algorithm"] == "nonLinearEffects"
        and cls.model_terms is vars(owner).get("model_terms")
        and "model_terms" not in vars(controller)
        and controller.terms.shape == (1, controller.nv)
    )


def compiled_loop(controller, stepper, code, REF, LOG, W, every, max_velocity, sensing):
    """The :class:`CompiledLoop` of a fused run's parts, or None where the run must take
    the Python tick (the extension off: :func:`status`; model terms other than one
    Pinocchio call the loop knows; arrays not C-contiguous floats)."""
    if not status()[0] or code is None:
        return None
    if controller.terms_rows and not _terms_known(controller):
        return None
    if controller.model.nq != controller.nv or stepper.model.nq != stepper.model.nv:
        return None
    arrays = [controller.P, controller.X, REF, LOG, W, stepper.B, stepper.E]
    if sensing is not None:
        arrays += [sensing.P, sensing.X]
    if not all(a.dtype == np.float64 and a.flags.c_contiguous for a in arrays):
        return None
    return CompiledLoop(controller, stepper, code, REF, LOG, W, every, max_velocity, sensing)


def replay_loop(controller, stepper, REF: np.ndarray) -> CompiledLoop | None:
    """A compiled loop of ``controller`` on ``stepper`` over the reference REF (n, 3, nv),
    its log and scratch its own, for timing its parts at given states
    (:meth:`CompiledLoop.steps`, :meth:`~CompiledLoop.accelerations`,
    :meth:`~CompiledLoop.pinocchio_calls`: the benchmarks), or None where a run takes the
    Python tick."""
    nv, n_out = controller.nv, controller.out.shape[0]
    LOG = np.zeros((REF.shape[0], log_width(controller.arm.nq, nv, n_out)))
    W = np.empty((nv + 1, nv))
    code = kernel_code(controller)
    return compiled_loop(controller, stepper, code, REF, LOG, W, 1, np.inf, None)
