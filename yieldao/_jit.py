"""Compiled loops: the package's one way to call numba.

:func:`compiled` is ``numba.njit`` with the options every kernel of the package uses:

- no fast-math, so each result is the same IEEE operations in the written order, the same
  bit for bit on every machine (kernels vectorise over independent items, never by
  reassociating a sum);
- numpy's error model (``1 / 0 = inf``, no exception check in the inner loops);
- ``nogil``, and the machine code cached on disk next to the module (or in numba's user
  cache), so a new process loads it instead of compiling it again (the first load,
  numba's start-up included, took ~1 s in the demo's profile). Where no cache location is
  writable the kernel is compiled in each process instead.
"""
from __future__ import annotations

import numba
import numpy as np

__all__ = ["compiled", "array", "scalar", "precompile"]


def array(dtype, ndim: int, readonly: bool = False):
    """numba type of a C-contiguous ``ndim``-D array of ``dtype`` (``readonly`` for numpy's
    non-writeable arrays, e.g. cached lookup tables): the parts of a kernel's
    :func:`compiled` signature."""
    return numba.types.Array(numba.from_dtype(np.dtype(dtype)), ndim, "C", readonly=readonly)


def scalar(dtype):
    """numba type of a scalar of ``dtype`` (a part of a :func:`compiled` signature)."""
    return numba.from_dtype(np.dtype(dtype))


def compiled(fn=None, *, signature: tuple | None = None, inline: bool = False):
    """Decorator: ``fn`` compiled by numba with the package's options (module notes;
    no bounds checks: the callers pass arrays of the documented shapes).

    ``inline``: a helper of other kernels, inlined into them at numba's IR level (a call
    that passes arrays otherwise costs reference counting on each, measured at ~3x the
    arithmetic of the revisit kernel's per-phase helper).

    Compilation stays lazy (at the first call). ``signature``, the argument types of the
    kernel's one specialisation (:func:`array`, :func:`scalar`), lets
    :func:`precompile` compile it ahead of the first call; it is the
    ``yieldao_signature`` attribute of the returned dispatcher.
    """
    def build(f):
        opts = dict(nogil=True, error_model="numpy", boundscheck=False)
        if inline:
            opts["inline"] = "always"
        try:
            kernel = numba.njit(cache=True, **opts)(f)
        except RuntimeError:      # "cannot cache function ...: no locator available"
            kernel = numba.njit(cache=False, **opts)(f)
        kernel.yieldao_signature = None if signature is None else tuple(signature)
        return kernel
    return build if fn is None else build(fn)


def precompile(kernels) -> None:
    """Compile each kernel for its declared signature, or load it from numba's on-disk
    cache (where another process may have written it): a process that runs this before
    starting workers that call the kernels spares each of them the compilation (~1-3 s
    per kernel in a new environment). Kernels already compiled, or without a signature,
    are left as they are."""
    for kernel in kernels:
        sig = getattr(kernel, "yieldao_signature", None)
        if sig is not None and not kernel.signatures:
            kernel.compile(sig)
