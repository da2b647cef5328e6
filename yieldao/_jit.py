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

__all__ = ["compiled"]


def compiled(fn):
    """Decorator: ``fn`` compiled by numba with the package's options (module notes;
    no bounds checks: the callers pass arrays of the documented shapes)."""
    opts = dict(nogil=True, error_model="numpy", boundscheck=False)
    try:
        return numba.njit(cache=True, **opts)(fn)
    except RuntimeError:          # "cannot cache function ...: no locator available"
        return numba.njit(cache=False, **opts)(fn)
