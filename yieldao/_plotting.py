"""Shared figure helpers: a headless pyplot, an atomic PNG writer, a legend placed
outside the axes (so that it never hides a curve) and a content-keyed figure cache.

Figure cache (:func:`cached_figure`): a decorated plot function computes a key from
everything its figure depends on -- its qualified name, the package version and source
code, matplotlib's version and rc settings, :data:`DPI` and every argument but the output
path (arrays by their bytes, dataclasses field by field, tables column by column, see
:func:`figure_key`) -- and :func:`save_figure` writes that key into the PNG itself (a
``tEXt`` chunk named :data:`KEY_CHUNK`). When the PNG already holds the key, the function
returns without drawing; a missing, unreadable, corrupt or differently keyed file, or an
argument of a type the key cannot represent faithfully, is drawn again. Set the environment
variable ``YIELDAO_FIGURE_CACHE=0`` to draw every figure.
"""
from __future__ import annotations

import contextvars
import dataclasses
import functools
import inspect
import os
from pathlib import Path

import numpy as np

from . import __version__
from ._io import atomic_path, content_key, source_fingerprint

__all__ = ["pyplot", "save_figure", "legend_outside", "thin_log_minor_ticks", "DPI",
           "cached_figure", "figure_key", "stored_figure_key", "KEY_CHUNK", "CACHE_ENV",
           "MINOR_TICK_MAX_DECADES"]

#: Resolution of every PNG the package writes [dots per inch].
DPI = 110

#: A log axis spanning more decades than this shows no minor ticks
#: (:func:`thin_log_minor_ticks`).
MINOR_TICK_MAX_DECADES = 4.0

#: Name of the PNG ``tEXt`` chunk holding the figure's cache key.
KEY_CHUNK = "yieldao figure key"

#: Environment variable: ``0`` (or ``false``, ``no``, ``off``) draws every figure.
CACHE_ENV = "YIELDAO_FIGURE_CACHE"

#: Key of the figure being drawn by a :func:`cached_figure` function (None outside one);
#: :func:`save_figure` stores it in every PNG it writes meanwhile.
_ACTIVE_KEY: contextvars.ContextVar = contextvars.ContextVar("yieldao_figure_key",
                                                             default=None)


def pyplot():
    """matplotlib.pyplot on the non-interactive Agg backend (no display needed)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def save_figure(fig, path, dpi: int = DPI) -> Path:
    """Write ``fig`` to ``path`` atomically (format from the suffix, PNG by default).

    The bounding box is fitted to every artist (``bbox_inches="tight"``), so titles,
    colour bars and legends placed outside the axes are never clipped; callers need not
    (and should not, it costs a second layout pass) call ``tight_layout`` first. Log axes
    spanning many decades lose their minor ticks first (:func:`thin_log_minor_ticks`).

    Inside a :func:`cached_figure` function a PNG also records the function's cache key
    (``tEXt`` chunk :data:`KEY_CHUNK`).
    """
    path = Path(path)
    fmt = path.suffix.lstrip(".").lower() or "png"
    thin_log_minor_ticks(fig)
    key = _ACTIVE_KEY.get()
    extra = {"metadata": {KEY_CHUNK: key}} if key is not None and fmt == "png" else {}
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=dpi, bbox_inches="tight", format=fmt, **extra)
    return path


def thin_log_minor_ticks(fig, max_decades: float = MINOR_TICK_MAX_DECADES) -> int:
    """Remove the minor ticks (and minor grid lines) of every log axis of ``fig`` whose
    view spans more than ``max_decades`` decades; returns how many axes lost them.

    Over many decades matplotlib draws 8 minor ticks per decade, too dense to read a value
    from, and each tick is a set of artists laid out one by one: on the demo's figures
    (2-vCPU machine) they took 10.6 of the 26.4 s of CPU that drawing every figure cost.
    Axes of a few decades keep them.
    """
    from matplotlib.ticker import NullLocator  # matplotlib is imported lazily (pyplot)
    n = 0
    for ax in fig.axes:
        for axis, lim in ((ax.xaxis, ax.get_xlim), (ax.yaxis, ax.get_ylim)):
            if axis.get_scale() != "log":
                continue
            lo, hi = sorted(lim())
            if lo > 0 and np.log10(hi / lo) > max_decades:
                axis.set_minor_locator(NullLocator())
                n += 1
    return n


def legend_outside(ax, handles=None, labels=None, title: str | None = None, y: float = 1.0,
                   **kwargs):
    """A legend to the right of ``ax``, top edge at axes fraction ``y``; returns it.

    ``handles``/``labels`` default to the labelled artists of ``ax``. Several calls with
    decreasing ``y`` stack several legends (each is an artist of ``ax``).
    """
    from matplotlib.legend import Legend

    if handles is None:
        handles, auto = ax.get_legend_handles_labels()
        labels = auto if labels is None else labels
    elif labels is None:
        labels = [h.get_label() for h in handles]
    kwargs.setdefault("fontsize", 7)
    leg = Legend(ax, handles, labels, loc="upper left", bbox_to_anchor=(1.02, y),
                 borderaxespad=0.0, title=title, title_fontsize=kwargs["fontsize"], **kwargs)
    ax.add_artist(leg)
    leg.set_clip_on(False)            # add_artist clips to the axes patch; it lies outside
    return leg


# ----------------------------------------------------------------------------- cache
class _Unkeyable(Exception):
    """An argument whose content the key cannot represent faithfully (draw, do not cache)."""


def _plain(obj):
    """``obj`` as JSON-ready data that differs whenever its content differs.

    Unlike the canonical form of :func:`yieldao._io.content_key` alone, dict order is kept
    (it sets the order of curves and legends), tables are keyed by every cell, and an
    object of any other type raises :class:`_Unkeyable` rather than being keyed by its
    ``str`` (which may omit content or hold a memory address).
    """
    if obj is None or isinstance(obj, (bool, int, float, str)):
        return obj
    if isinstance(obj, (np.bool_, np.integer, np.floating, np.complexfloating)):
        return _plain(np.asarray(obj))
    if isinstance(obj, complex):
        return {"__complex__": [obj.real, obj.imag]}
    if isinstance(obj, Path):
        return {"__path__": str(obj)}
    if isinstance(obj, np.ndarray):
        if type(obj) not in (np.ndarray, np.memmap):    # masked arrays, matrices...
            raise _Unkeyable(type(obj).__name__)
        if obj.dtype.hasobject:                          # the bytes would be pointers
            if obj.dtype.fields is not None:
                raise _Unkeyable("structured array with object fields")
            return {"__objects__": [_plain(v) for v in obj.ravel().tolist()],
                    "shape": list(obj.shape)}
        return np.asarray(obj)                  # content_key hashes bytes, dtype and shape
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        cls = type(obj)
        return {"__dataclass__": f"{cls.__module__}.{cls.__qualname__}",
                "fields": [[f.name, _plain(getattr(obj, f.name))]
                           for f in dataclasses.fields(obj)]}
    if isinstance(obj, dict):
        return {"__dict__": [[_plain(k), _plain(v)] for k, v in obj.items()]}
    if isinstance(obj, (list, tuple)):
        return {"__" + type(obj).__name__ + "__": [_plain(v) for v in obj]}
    if not type(obj).__module__.startswith("pandas"):
        raise _Unkeyable(type(obj).__name__)
    import pandas as pd
    if isinstance(obj, pd.DataFrame):
        return {"__frame__": [[_plain(c), str(obj[c].dtype), _column(obj[c])]
                              for c in obj.columns],
                "index": _column(obj.index), "shape": list(obj.shape)}
    if isinstance(obj, (pd.Series, pd.Index)):
        return {"__series__": _plain(obj.name), "dtype": str(obj.dtype),
                "values": _column(obj), "index": None if isinstance(obj, pd.Index)
                else _column(obj.index)}
    raise _Unkeyable(type(obj).__name__)


def _column(values):
    """One table column or index: its numeric array, or its cells one by one."""
    a = values.to_numpy()
    if a.dtype.hasobject or a.dtype.fields is not None:
        return {"__cells__": [_plain(v) for v in a.tolist()]}
    return a


@functools.lru_cache(maxsize=1)
def _environment() -> str:
    """What every figure depends on besides its arguments: the package's source and data
    (:func:`yieldao._io.source_fingerprint`: a plot edited without a version bump is
    redrawn), matplotlib's version
    and rc settings (the backend excepted) and :data:`DPI`. Computed once per process."""
    import matplotlib

    rc = sorted((k, repr(v)) for k, v in dict.items(matplotlib.rcParams)
                if not k.startswith("backend"))
    return content_key(source_fingerprint(), matplotlib.__version__, rc, DPI)


def figure_key(qualname: str, arguments: dict) -> str | None:
    """Cache key of a figure: :func:`yieldao._io.content_key` of ``qualname``, the
    package version (:func:`content_key`'s own), :func:`_environment` and ``arguments``
    ({name: value}, in call order); None when an argument cannot be keyed."""
    try:
        plain = [[name, _plain(value)] for name, value in arguments.items()]
    except _Unkeyable:
        return None
    return content_key("figure", qualname, _environment(), plain, version=__version__)


def stored_figure_key(path) -> str | None:
    """The key stored in the PNG ``path`` by :func:`save_figure`, or None when the file is
    missing, not a PNG, fails its chunk checksums or holds no key."""
    from PIL import Image

    try:
        with Image.open(path) as im:
            if im.format != "PNG":
                return None
            key = im.info.get(KEY_CHUNK)
            im.verify()                       # every chunk's CRC up to IEND: not truncated
    except Exception:  # missing, unreadable, truncated or corrupt: draw again
        return None
    return key if isinstance(key, str) else None


def _cache_enabled() -> bool:
    return os.environ.get(CACHE_ENV, "1").strip().lower() not in ("0", "false", "no", "off")


def cached_figure(path_arg: str = "path", files: tuple = (), returns_path: bool = False):
    """Decorator: skip drawing when the output PNG already holds this call's key.

    Parameters
    ----------
    path_arg : str
        Name of the parameter holding the output: the PNG itself, or the folder of
        ``files``. It is the only argument left out of the key (the key is read back from
        the file at that path, so the same figure written to two paths is cached twice).
    files : tuple of str
        For a function writing several PNGs into the folder ``path_arg``: their names. The
        call is skipped only if every one holds the key.
    returns_path : bool
        What a skipped call returns: the PNG path (or the list of the ``files`` paths)
        when True, as the drawing call does, None when False (the function returns None).

    Notes
    -----
    The key is :func:`figure_key`. An iterator argument is read into a list first (so it
    is both keyed and plotted). A call with an argument that cannot be keyed, or with a
    non-PNG output, is drawn every time (its files hold no key). Drawing stays atomic
    (:func:`save_figure`). ``YIELDAO_FIGURE_CACHE=0`` disables the skip (figures are
    still keyed, so a later cached run reuses them).
    """
    def decorate(func):
        sig = inspect.signature(func)
        if path_arg not in sig.parameters:
            raise TypeError(f"{func.__qualname__} has no parameter {path_arg!r}")
        qualname = f"{func.__module__}.{func.__qualname__}"

        @functools.wraps(func)
        def wrapper(*args, **kwargs):
            bound = sig.bind(*args, **kwargs)
            bound.apply_defaults()
            for name, value in bound.arguments.items():
                if name != path_arg and _iter_once(value):
                    bound.arguments[name] = list(value)
            out = Path(bound.arguments[path_arg])
            targets = [out / f for f in files] if files else [out]
            key = None
            if all(t.suffix.lower() == ".png" for t in targets):
                key = figure_key(qualname, {k: v for k, v in bound.arguments.items()
                                            if k != path_arg})
            if key is not None and _cache_enabled() and all(
                    stored_figure_key(t) == key for t in targets):
                if not returns_path:
                    return None
                return targets if files else out
            token = _ACTIVE_KEY.set(key)
            try:
                return func(*bound.args, **bound.kwargs)
            finally:
                _ACTIVE_KEY.reset(token)
        return wrapper
    return decorate


def _iter_once(value) -> bool:
    """True for a one-pass iterator (a generator, ``map``, ``zip``...), which must be read
    into a list before it is both keyed and plotted."""
    try:
        return iter(value) is value
    except TypeError:
        return False
