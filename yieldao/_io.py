"""File helpers shared by the stages: atomic writes and content-keyed caches.

Caches are keyed by a SHA-256 of every input (arrays by their bytes, dtype and shape;
parameters by their canonical JSON) and the package version, and stored as NPZ read with
``allow_pickle=False``. A corrupt or mismatched cache file is recomputed, never trusted.
"""
from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import json
import os
import tempfile
from pathlib import Path

import numpy as np

__all__ = ["atomic_path", "atomic_write_bytes", "content_key", "NpzCache"]


@contextlib.contextmanager
def atomic_path(path: str | Path):
    """Yield a temporary path next to ``path``; rename it onto ``path`` on success.

    The rename is atomic on POSIX, so readers never see a half-written file.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".part" + path.suffix,
                               dir=path.parent)
    os.close(fd)
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o666 & ~umask)      # mkstemp makes 0600; follow the umask like open()
    try:
        yield Path(tmp)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def atomic_write_bytes(path: str | Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically."""
    with atomic_path(path) as tmp:
        Path(tmp).write_bytes(data)
    return Path(path)


def _canonical(obj):
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {"__dataclass__": type(obj).__name__, **{
            f.name: _canonical(getattr(obj, f.name)) for f in dataclasses.fields(obj)}}
    if isinstance(obj, dict):
        return {str(k): _canonical(v) for k, v in sorted(obj.items(), key=lambda kv: str(kv[0]))}
    if isinstance(obj, (list, tuple)):
        return [_canonical(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return {"__array__": hashlib.sha256(np.ascontiguousarray(obj).tobytes()).hexdigest(),
                "dtype": str(obj.dtype), "shape": list(obj.shape)}
    if isinstance(obj, (np.floating, np.integer)):
        return obj.item()
    if isinstance(obj, Path):
        return str(obj)
    return obj


def content_key(*parts, version: str | None = None) -> str:
    """SHA-256 hex digest of the parts (arrays, dataclasses, dicts, scalars) and version."""
    if version is None:
        from . import __version__ as version
    payload = json.dumps({"version": version, "parts": _canonical(list(parts))},
                         sort_keys=True, default=str)
    return hashlib.sha256(payload.encode()).hexdigest()


class NpzCache:
    """A directory of ``<name>-<key>.npz`` files holding dicts of arrays.

    ``get`` returns None when the file is absent, unreadable, or was written for another
    key (the key is stored inside the file and compared), so stale or corrupt entries are
    recomputed.
    """

    def __init__(self, directory: str | Path):
        self.directory = Path(directory)

    def _path(self, name: str, key: str) -> Path:
        return self.directory / f"{name}-{key[:20]}.npz"

    def get(self, name: str, key: str) -> dict | None:
        path = self._path(name, key)
        if not path.is_file():
            return None
        try:
            with np.load(path, allow_pickle=False) as data:
                if str(data["__key__"]) != key:
                    return None
                return {k: data[k] for k in data.files if k != "__key__"}
        except Exception:  # corrupt/truncated file: recompute
            return None

    def put(self, name: str, key: str, arrays: dict) -> Path:
        path = self._path(name, key)
        with atomic_path(path) as tmp:
            with open(tmp, "wb") as fh:
                np.savez(fh, __key__=np.array(key), **arrays)
        return path
