"""The product store: every cached result of the pipeline, in one place and one format.

The stages (``wavefront``, ``ao``, ``coronagraph``, ``contrast``, ``yields``) are pure
physics: none of them reads or writes a cache. What is worth keeping between runs is
kept here, by :func:`cached`, which keys a result by

- the function (module and qualified name),
- its inputs by content (arrays by their bytes, dtype and shape; frozen dataclasses field
  by field; files by the SHA-256 of their bytes, :func:`yieldao._io.file_sha256`), and
- a hash of the package source (:func:`yieldao._io.source_fingerprint`: every file under
  ``yieldao/``), so that a result computed by other code -- a physics function edited
  without a version bump -- is never answered from the store (issue 28).

A product is stored as one NPZ file ``<name>-<key>.npz`` (read with
``allow_pickle=False``, never pickle) holding its arrays, its key and a SHA-256 of its
payload: an absent, truncated, mismatched or edited entry is recomputed, never trusted.
Frozen dataclasses go through one form, :func:`product_to_arrays` /
:func:`product_from_arrays`; results that are dicts of arrays are stored as they are.
"""
from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Callable

import numpy as np

from .._io import atomic_path, content_key, file_sha256, payload_checksum
from ..coronagraph.products import ContrastSensitivity
from ..coronagraph.sensitivity import (SensitivityInputs, assemble_sensitivity, mode_fields, photometry_arrays,
                                       sensitivity_inputs, static_field)
from ..defaults import Config, CoronagraphParams
from ..errors import InputError
from ..wavefront import scale_modes, series_modes
from ..wavefront.products import ModalBasis, ModalPSD, OPDSeries

__all__ = ["ProductStore", "cached", "product_to_arrays", "product_from_arrays",
           "open_store", "frames_to_arrays", "frames_from_arrays", "cached_series_modes",
           "cached_sensitivity"]

SYNTHETIC_SERIES = ("A", "B", "C", "random")


class ProductStore:
    """A folder of ``<name>-<key>.npz`` files, each holding a dict of arrays.

    :meth:`get` returns None when the file is absent, unreadable, was written for another
    key (the key is stored inside the file and compared) or its payload no longer matches
    the checksum stored beside it (:func:`yieldao._io.payload_checksum`).
    """

    def __init__(self, directory: str | Path):
        self.directory = Path(directory)

    def __repr__(self) -> str:
        return f"ProductStore({str(self.directory)!r})"

    def _path(self, name: str, key: str) -> Path:
        return self.directory / f"{name}-{key[:20]}.npz"

    def get(self, name: str, key: str) -> dict | None:
        path = self._path(name, key)
        if not path.is_file():
            return None
        try:
            with np.load(path, allow_pickle=False) as data:
                if str(data["__key__"]) != key or "__checksum__" not in data.files:
                    return None
                out = {k: data[k] for k in data.files if k not in ("__key__", "__checksum__")}
                if str(data["__checksum__"]) != payload_checksum(out):
                    return None
                return out
        except Exception:  # corrupt/truncated file: recompute
            return None

    def has(self, name: str, key: str) -> bool:
        """True when an entry for ``key`` exists (its stored key is read, not its payload
        or checksum: a cheap probe; :meth:`get` still validates what it returns)."""
        path = self._path(name, key)
        if not path.is_file():
            return False
        try:
            with np.load(path, allow_pickle=False) as data:
                return str(data["__key__"]) == key
        except Exception:
            return False

    def put(self, name: str, key: str, arrays: dict) -> Path:
        path = self._path(name, key)
        with atomic_path(path) as tmp:
            with open(tmp, "wb") as fh:
                np.savez(fh, __key__=np.array(key),
                         __checksum__=np.array(payload_checksum(arrays)), **arrays)
        return path


def open_store(store) -> ProductStore | None:
    """``store`` as a :class:`ProductStore` (a folder path is opened; None stays None)."""
    if store is None or isinstance(store, ProductStore):
        return store
    return ProductStore(store)


# ----------------------------------------------------------------------------- one form
_SCALARS = (bool, int, float, str)


def product_to_arrays(product) -> dict:
    """A frozen dataclass as a dict of NPZ-safe arrays (the store's one form).

    Array fields are stored as they are; scalars (bool, int, float, str) as 0-d arrays;
    None, dicts and lists of plain values as JSON; the kind of each field is recorded
    in ``__fields__`` so that :func:`product_from_arrays` restores the exact types.
    Only fields taken by ``__init__`` are stored (the rest are derived).
    """
    if not (dataclasses.is_dataclass(product) and not isinstance(product, type)):
        raise TypeError(f"product_to_arrays takes a dataclass instance, got "
                        f"{type(product).__name__}")
    out, kinds = {}, {}
    for f in dataclasses.fields(product):
        if not f.init:
            continue
        v = getattr(product, f.name)
        if isinstance(v, np.ndarray):
            out[f.name], kinds[f.name] = v, "array"
        elif isinstance(v, np.generic):
            out[f.name], kinds[f.name] = np.array(v), "array0"
        elif isinstance(v, _SCALARS):
            out[f.name], kinds[f.name] = np.array(v), type(v).__name__
        elif v is None or isinstance(v, (dict, list, tuple)):
            out[f.name] = np.array(json.dumps(v, default=_json_default))
            kinds[f.name] = "tuple" if isinstance(v, tuple) else "json"
        else:
            raise TypeError(f"{type(product).__name__}.{f.name}: a "
                            f"{type(v).__name__} has no NPZ form")
    out["__fields__"] = np.array(json.dumps(kinds))
    out["__product__"] = np.array(type(product).__name__)
    return out


def _json_default(v):
    if isinstance(v, np.generic):
        return v.item()
    if isinstance(v, np.ndarray):
        return v.tolist()
    return str(v)


def product_from_arrays(cls, arrays: dict):
    """Inverse of :func:`product_to_arrays` (``cls`` is the dataclass to rebuild)."""
    if str(arrays.get("__product__", "")) != cls.__name__:
        raise ValueError(f"the arrays hold a {str(arrays.get('__product__', '?'))}, "
                         f"not a {cls.__name__}")
    kinds = json.loads(str(arrays["__fields__"]))
    kw = {}
    for name, kind in kinds.items():
        a = arrays[name]
        if kind == "array":
            kw[name] = np.asarray(a)
        elif kind == "array0":
            kw[name] = np.asarray(a)[()]
        elif kind in ("bool", "int", "float", "str"):
            kw[name] = {"bool": bool, "int": int, "float": float, "str": str}[kind](a[()])
        elif kind == "tuple":
            kw[name] = tuple(json.loads(str(a)))
        else:
            kw[name] = json.loads(str(a))
    return cls(**kw)


def frames_to_arrays(frames: dict) -> dict:
    """A dict of named DataFrames as NPZ-safe arrays (exact: numeric columns keep their
    dtype and every bit; text columns as unicode arrays; the column order is recorded)."""
    out = {}
    for name, df in frames.items():
        cols = []
        for i, col in enumerate(df.columns):
            v = df[col].to_numpy()
            if v.dtype == object or str(df[col].dtype) in ("string", "str"):
                if not all(isinstance(x, str) for x in v):
                    raise TypeError(f"{name}.{col}: a column of mixed objects has no NPZ form")
                v = v.astype(str)
            out[f"{name}.{i}"] = v
            cols.append(str(col))
        out[f"{name}.__columns__"] = np.array(json.dumps(cols))
    return out


def frames_from_arrays(arrays: dict) -> dict:
    """Inverse of :func:`frames_to_arrays`."""
    import pandas as pd
    names = [k[:-len(".__columns__")] for k in arrays if k.endswith(".__columns__")]
    out = {}
    for name in names:
        cols = json.loads(str(arrays[f"{name}.__columns__"]))
        out[name] = pd.DataFrame({c: (arrays[f"{name}.{i}"].astype(object)
                                      if arrays[f"{name}.{i}"].dtype.kind == "U"
                                      else arrays[f"{name}.{i}"]) for i, c in enumerate(cols)})
    return out


# ----------------------------------------------------------------------------- cached
def cached(store, name: str, fn: Callable, *args, to_arrays: Callable | None = None,
           from_arrays: Callable | None = None, key_parts: tuple | None = None, **kwargs):
    """``fn(*args, **kwargs)``, read from ``store`` when it was computed before.

    Parameters
    ----------
    store : ProductStore, folder path or None
        None computes without storing.
    name : str
        Entry name (the file prefix, e.g. ``"modes"``).
    fn : callable
        The pure function; its module and qualified name are part of the key.
    to_arrays, from_arrays : callable, optional
        The result's NPZ form (default: the result is a dict of arrays).
    key_parts : tuple, optional
        What identifies the inputs, when ``args``/``kwargs`` are not themselves a good
        key (a file path: pass its SHA-256); default ``(args, kwargs)``.

    The key also holds the package source hash (:func:`yieldao._io.content_key`), so
    any edit of the package recomputes.
    """
    store = open_store(store)
    if store is None:
        return fn(*args, **kwargs)
    ident = f"{fn.__module__}.{getattr(fn, '__qualname__', repr(fn))}"
    key = content_key(ident, (args, kwargs) if key_parts is None else key_parts)
    got = store.get(name, key)
    if got is not None:
        try:
            return got if from_arrays is None else from_arrays(got)
        except (KeyError, ValueError, TypeError):
            pass                                    # an entry of another form: recompute
    result = fn(*args, **kwargs)
    store.put(name, key, result if to_arrays is None else to_arrays(result))
    return result


# ----------------------------------------------------------------------------- stages
def _pair_to_arrays(pair) -> dict:
    basis, psd = pair
    return {**{f"basis.{k}": v for k, v in product_to_arrays(basis).items()},
            **{f"psd.{k}": v for k, v in product_to_arrays(psd).items()}}


def _pair_from_arrays(arrays: dict):
    part = {p: {k[len(p) + 1:]: v for k, v in arrays.items() if k.startswith(p + ".")}
            for p in ("basis", "psd")}
    return (product_from_arrays(ModalBasis, part["basis"]),
            product_from_arrays(ModalPSD, part["psd"]))


def cached_series_modes(name_or_path: str, config: Config = Config(), *, seed: int = 0,
                        n_modes: int | None = None, rms_scale: float = 1.0, store=None,
                        series: OPDSeries | None = None) -> tuple[ModalBasis, ModalPSD]:
    """:func:`yieldao.wavefront.series_modes`, kept in ``store`` (a folder or a
    :class:`ProductStore`; None: computed, not kept).

    The key holds the series name (a file by the SHA-256 of its bytes), the seed, the
    ``config.series`` parameters, the telescope (a synthetic series is built from its
    segments), ``n_modes`` and the package source; ``rms_scale`` is applied to the kept
    decomposition (:func:`yieldao.wavefront.scale_modes`).
    """
    n_modes = n_modes or config.series.pca_modes(name_or_path)
    source = name_or_path
    if name_or_path not in SYNTHETIC_SERIES:
        if not Path(name_or_path).is_file():
            raise InputError(f"series {name_or_path!r} is neither A, B, C, random nor an "
                             "existing file")
        source = file_sha256(name_or_path)
    basis, psd = cached(store, "modes", series_modes, name_or_path, config, seed=seed,
                        n_modes=n_modes, series=series,
                        key_parts=(source, seed, config.series, config.telescope, n_modes),
                        to_arrays=_pair_to_arrays, from_arrays=_pair_from_arrays)
    # one decomposition per series: a scaled series is the unscaled one's, scaled
    return scale_modes(basis, psd, rms_scale)


def _only(inputs: SensitivityInputs, *keep: str) -> SensitivityInputs:
    """``inputs`` with every field but ``keep`` (and the diameter) blanked: the key of
    each piece holds only what that piece reads (a piece that read a blanked field would
    differ from :func:`compute_sensitivity`, which the tests compare bit for bit)."""
    blank = {"transmission": np.zeros((1, 1)), "modes": np.zeros((0, 1, 1)),
             "apodizer": None, "static_transmission": np.zeros((1, 1)),
             "static_apodizer": None, "separations_lod": np.zeros(0), "pupil_label": ""}
    return dataclasses.replace(inputs, **{k: v for k, v in blank.items() if k not in keep})


def cached_sensitivity(pupil, modes, apodizer, params: CoronagraphParams = CoronagraphParams(),
                       *, static_pupil=None, separations_lod=None, store=None,
                       label: str = "", metadata: dict | None = None) -> ContrastSensitivity:
    """:func:`yieldao.coronagraph.sensitivity.compute_sensitivity` with each of its
    pieces kept in ``store`` under its own key: dE_i (``coronagraph-fields``), the
    off-axis photometry (``coronagraph-photometry``, shared by every mode set of a pupil)
    and E0 (``coronagraph-static-field``, shared by every series of a run)."""
    inputs = sensitivity_inputs(pupil, modes, apodizer, params, static_pupil=static_pupil,
                                separations_lod=separations_lod)
    fields = cached(store, "coronagraph-fields", mode_fields,
                    _only(inputs, "transmission", "modes", "apodizer"), params)
    photometry = cached(store, "coronagraph-photometry", photometry_arrays,
                        _only(inputs, "transmission", "apodizer", "separations_lod"), params)
    e0 = cached(store, "coronagraph-static-field", static_field,
                _only(inputs, "static_transmission", "static_apodizer"), params,
                to_arrays=lambda a: {"e0": a}, from_arrays=lambda d: d["e0"])
    return assemble_sensitivity(inputs, params, fields, photometry, e0, label=label,
                                metadata=metadata)
