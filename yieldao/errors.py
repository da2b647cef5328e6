"""One error type for bad input, and small validators that name the field.

Every public function validates its inputs at the door (scikit-learn habit) and raises
:class:`InputError` -- a :class:`ValueError` subclass -- whose message names the field,
the offending value and the allowed range, instead of letting a NaN or a traceback from
deep inside numpy reach the user.
"""
from __future__ import annotations

import numbers

import numpy as np

__all__ = [
    "read_bool", "TRUE_SPELLINGS", "FALSE_SPELLINGS",
    "InputError",
    "UnstableControllerError",
    "check_finite",
    "check_in_range",
    "check_positive",
    "check_integer",
    "check_shape",
    "check_choice",
]


class InputError(ValueError):
    """Bad input: the message names the field, the value and what is allowed."""


class UnstableControllerError(InputError):
    """A user-given controller whose closed loop is unstable (or below the margins)."""


def _describe(value) -> str:
    arr = np.asarray(value)
    if arr.ndim == 0:
        return repr(value)
    return f"array of shape {arr.shape}"


def check_finite(name: str, value) -> np.ndarray:
    """Return ``value`` as an array, raising if any element is NaN or infinite."""
    arr = np.asarray(value)
    if arr.dtype.kind not in "biufc":
        raise InputError(f"{name} must be numeric, got dtype {arr.dtype}")
    if arr.dtype.kind in "fc":
        bad = ~np.isfinite(arr)
        if bad.any():
            first = np.argwhere(bad)[0]
            raise InputError(
                f"{name} contains {int(bad.sum())} non-finite value(s) (NaN or inf); "
                f"first at index {tuple(int(i) for i in first)}"
            )
    return arr


def check_in_range(name: str, value, low=None, high=None, *, low_inclusive=True,
                   high_inclusive=True):
    """Raise unless every element of ``value`` lies in the interval [low, high]."""
    arr = check_finite(name, value)
    lo_ok = True if low is None else (arr >= low if low_inclusive else arr > low)
    hi_ok = True if high is None else (arr <= high if high_inclusive else arr < high)
    if not (np.all(lo_ok) and np.all(hi_ok)):
        lb = "[" if low_inclusive else "("
        rb = "]" if high_inclusive else ")"
        lo_s = "-inf" if low is None else f"{low:g}"
        hi_s = "inf" if high is None else f"{high:g}"
        raise InputError(f"{name} = {_describe(value)} is outside the allowed range "
                         f"{lb}{lo_s}, {hi_s}{rb}"
                         + ("" if arr.ndim == 0 else
                            f" (min {arr.min():g}, max {arr.max():g})"))
    return value


def check_positive(name: str, value):
    """Raise unless ``value`` is finite and strictly positive."""
    return check_in_range(name, value, 0.0, None, low_inclusive=False)


def check_integer(name: str, value, low=None, high=None) -> int:
    """Raise unless ``value`` is an integer in [low, high]; return it as ``int``."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise InputError(f"{name} must be an integer, got {value!r}")
    check_in_range(name, int(value), low, high)
    return int(value)


def check_shape(name: str, value, ndim=None, shape=None) -> np.ndarray:
    """Raise unless ``value`` has ``ndim`` dimensions and matches ``shape`` (None = any)."""
    arr = np.asarray(value)
    if ndim is not None and arr.ndim != ndim:
        raise InputError(f"{name} must have {ndim} dimension(s), got {arr.ndim} "
                         f"(shape {arr.shape})")
    if shape is not None:
        if len(shape) != arr.ndim or any(s is not None and s != a
                                         for s, a in zip(shape, arr.shape)):
            want = tuple("any" if s is None else s for s in shape)
            raise InputError(f"{name} must have shape {want}, got {arr.shape}")
    return arr


def check_choice(name: str, value, choices):
    """Raise unless ``value`` is one of ``choices``."""
    if value not in choices:
        raise InputError(f"{name} = {value!r} is not one of {sorted(map(str, choices))}")
    return value


#: The spellings of a truth value a user may write (any case, surrounding blanks
#: ignored): in a TOML file or ``--set`` (:mod:`yieldao.config`) and in a FITS header
#: card (:func:`yieldao._fitsmeta.header_bool`).
TRUE_SPELLINGS = ("true", "t", "yes", "on", "1")
FALSE_SPELLINGS = ("false", "f", "no", "off", "0")


def read_bool(value):
    """``value`` as a bool: a bool (numpy's too), the integers 0 and 1, or one of
    :data:`TRUE_SPELLINGS` / :data:`FALSE_SPELLINGS`; None for anything else ("maybe",
    2, 0.5), which the caller refuses naming its field (a string is never true merely
    for being non-empty)."""
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)) and value in (0, 1):
        return bool(value)
    if isinstance(value, str):
        word = value.strip().lower()
        if word in TRUE_SPELLINGS + FALSE_SPELLINGS:
            return word in TRUE_SPELLINGS
    return None
