"""LP solver set-up shared by the yield optimiser and the apodizer design.

HiGHS (through cvxpy) prints a licence banner to the process's C-level stdout the first
time a solver object is built, whatever its ``output_flag`` (seen with highspy 1.16):
``yieldao`` commands print tables on stdout, so the banner would end up in them.
:func:`quiet_highs` builds that first object once with file descriptor 1 pointed at
``os.devnull`` (Python's ``redirect_stdout`` does not reach C output); later solves print
nothing unless asked.
"""
from __future__ import annotations

import os
import sys
from functools import lru_cache

__all__ = ["quiet_highs"]


@lru_cache(maxsize=1)
def quiet_highs() -> bool:
    """Absorb HiGHS's one-time banner (idempotent; False when highspy is missing)."""
    try:
        import highspy  # optional at import time: cvxpy may solve with Clarabel only
    except ImportError:
        return False
    sys.stdout.flush()
    saved = os.dup(1)
    null = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(null, 1)
        highspy.Highs()
    finally:
        sys.stdout.flush()
        os.dup2(saved, 1)
        os.close(saved)
        os.close(null)
    return True
