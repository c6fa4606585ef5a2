"""Compiled functions specialised per controller kernel, so that a run compiles only
the kernel it uses.

numba cannot call a function chosen at run time, and a compiled ``if code == ...``
dispatch compiles every branch on its first call: one call of the old seven-way
dispatch compiled all seven controllers (most of a first run's 30 s). Instead, a
function that calls "the" kernel is written once, as a template that names it as the
global ``kernel``, and :func:`specialise` makes one compiled copy of it per kernel, each
compiled on its own first call (numba compiles lazily) and cached on disk under its own
name (numba's cache is keyed by the function's qualified name; a closure would not do,
its cache key changes from process to process).
"""

from __future__ import annotations

import types
from collections.abc import Callable

from numba import cfunc, njit


def specialise(template: Callable, kernel, name: str, signature=None, **options):
    """A compiled copy of the plain Python function ``template`` in which the global
    ``kernel`` is ``kernel``, cached under ``template``'s qualified name + ``_`` + ``name``
    (``name`` must tell the kernels apart: the cache knows them by it); ``options`` go to
    ``njit`` (``parallel=True`` for a batch's loop over its runs). With a ``signature``
    (numba types), a C function of it instead (``numba.cfunc``: compiled, or loaded from
    the cache, at once; its ``address`` is what C code calls)."""
    bound = dict(template.__globals__, kernel=kernel)
    fn = types.FunctionType(
        template.__code__, bound, template.__name__, template.__defaults__, template.__closure__
    )
    fn.__qualname__ = f"{template.__qualname__}_{name}"
    fn.__module__ = template.__module__
    fn.__doc__ = template.__doc__
    if signature is not None:
        return cfunc(signature, cache=True, **options)(fn)
    return njit(cache=True, **options)(fn)


def kernel_name(kernel) -> str:
    """A kernel's name for :func:`specialise`: its module's last part and its own name
    (``pd_step`` for ``dobac_pin.control.pd.step``), unique among the kernels."""
    py_func = getattr(kernel, "py_func", kernel)
    return f"{py_func.__module__.rsplit('.', 1)[-1]}_{py_func.__name__}"
