"""File helpers shared by the stages: atomic writes and content keys.

A content key is a SHA-256 of every input (arrays by their bytes, dtype and shape;
parameters by their canonical JSON; input files by the SHA-256 of their bytes, see
:func:`file_sha256`), the package version and a hash of the package source
(:func:`source_fingerprint`). The one cache that uses them is the pipeline's product
store (:mod:`yieldao.pipeline.store`); the stages themselves cache nothing.
"""
from __future__ import annotations

import contextlib
import dataclasses
import functools
import hashlib
import json
import os
import re
import shutil
import socket
import tempfile
import time
from pathlib import Path

import numpy as np

from . import __version__
from .errors import InputError

__all__ = ["atomic_path", "markdown_table", "atomic_write_bytes", "content_key", "file_sha256",
           "payload_checksum", "check_output_dir", "staged_output", "MANIFEST_NAME",
           "write_manifest", "sweep_stale_partials"]

#: The file a multi-stage run (``yieldao demo``) writes last: its output set is complete
#: when this file is present and lists every output with its SHA-256.
MANIFEST_NAME = "MANIFEST.json"


def _owner_tag() -> str:
    """``<host>-<pid>`` of this process (host letters and digits only): written into the
    name of every partial file and staging folder, so that the next run can tell one
    left by a killed process (:func:`sweep_stale_partials`) from one being written."""
    host = re.sub(r"[^A-Za-z0-9]", "", socket.gethostname()) or "host"
    return f"{host}-{os.getpid()}"


#: A partial file of :func:`atomic_path` (``.<name>.<host>-<pid>.<random>.part<ext>``)
#: and a staging folder of :func:`staged_output` (``.incomplete-<host>-<pid>-<random>``);
#: the owner is optional: earlier versions wrote none.
_PARTIAL = re.compile(r"^\..+?\.(?:(?P<host>[A-Za-z0-9]+)-(?P<pid>\d+)\.)?[A-Za-z0-9_]+"
                      r"\.part(\.[A-Za-z0-9]+)*$")
_STAGING = re.compile(r"^\.incomplete-(?:(?P<host>[A-Za-z0-9]+)-(?P<pid>\d+)-)?")

#: Age [s] past which a partial file or staging folder that names no owner (written by
#: an earlier version) is taken as left by a killed run: no write of the package takes
#: a day between two modifications of its partial file.
STALE_WITHOUT_OWNER_S = 86400.0


def _abandoned(path: Path, match, now: float) -> bool:
    """Whether the partial ``path`` (its name's ``match``) belongs to no running process:
    its owner ran on this host and is gone, or it names no owner and is older than
    :data:`STALE_WITHOUT_OWNER_S`. One of another host, or of a live process (even an
    unrelated one that took a dead owner's pid), is left alone."""
    host, pid = match.group("host"), match.group("pid")
    if pid is None:
        try:
            return now - path.stat().st_mtime > STALE_WITHOUT_OWNER_S
        except OSError:
            return False
    if host != _owner_tag().split("-")[0] or int(pid) == os.getpid():
        return False
    try:
        os.kill(int(pid), 0)
    except ProcessLookupError:
        return True
    except (PermissionError, OverflowError, OSError):
        return False
    return False


def sweep_stale_partials(root: str | Path, max_depth: int = 4) -> list:
    """Remove what killed runs left under ``root``: partial files of :func:`atomic_path`
    and staging folders of :func:`staged_output` whose process is gone
    (:func:`_abandoned`); returns the removed paths.

    A run ended by Ctrl-C or SIGTERM removes its own; SIGKILL (or a power cut) cannot,
    and nothing else would ever remove them. Folders up to ``max_depth`` below ``root``
    are searched (the product store and the sweeps' folders are 1-2 deep); hidden
    folders other than staging ones are not entered.
    """
    root = Path(root)
    removed, now = [], time.time()
    if not root.is_dir():
        return removed
    for folder, dirs, files in os.walk(root):
        depth = len(Path(folder).relative_to(root).parts)
        keep_dirs = []
        for d in dirs:
            m = _STAGING.match(d)
            if m and _abandoned(Path(folder, d), m, now):
                shutil.rmtree(Path(folder, d), ignore_errors=True)
                removed.append(Path(folder, d))
            elif not d.startswith(".") and depth < max_depth:
                keep_dirs.append(d)
        dirs[:] = keep_dirs
        for f in files:
            m = _PARTIAL.match(f)
            if m and _abandoned(Path(folder, f), m, now):
                with contextlib.suppress(OSError):
                    os.unlink(Path(folder, f))
                    removed.append(Path(folder, f))
    return removed


@contextlib.contextmanager
def atomic_path(path: str | Path):
    """Yield a temporary path next to ``path``; rename it onto ``path`` on success.

    The rename is atomic on POSIX, so readers never see a half-written file. The
    temporary file's name carries this process's host and pid (:func:`_owner_tag`), so
    that one left by a killed run is recognised and removed by the next
    (:func:`sweep_stale_partials`).
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.{_owner_tag()}.",
                               suffix=".part" + path.suffix, dir=path.parent)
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


@contextlib.contextmanager
def staged_output(out: str | Path):
    """Yield a staging folder inside ``out`` for a command's whole output set; on success
    move every file it holds into ``out`` (each an atomic rename, within one
    filesystem), on any error (or Ctrl-C / SIGTERM) remove it: the outputs of a command
    appear together or not at all, and an earlier run's set stays whole.

    The staging folder is hidden (``.incomplete-<host>-<pid>-XXXX``) and unique per run,
    so concurrent runs into one folder do not mix their files, and one left by a killed
    run is removed by the next (:func:`sweep_stale_partials`).
    """
    out = Path(out)
    created = [p for p in (out, *out.parents) if not p.exists()]
    out.mkdir(parents=True, exist_ok=True)
    stage = Path(tempfile.mkdtemp(prefix=f".incomplete-{_owner_tag()}-", dir=out))
    done = False
    try:
        yield stage
        for src in sorted(p for p in stage.rglob("*") if p.is_file()):
            dest = out / src.relative_to(stage)
            dest.parent.mkdir(parents=True, exist_ok=True)
            os.replace(src, dest)
        done = True
    finally:
        shutil.rmtree(stage, ignore_errors=True)
        if not done:                     # leave no folder this run made, if still empty
            for p in created:
                with contextlib.suppress(OSError):
                    p.rmdir()


def write_manifest(out: str | Path, exclude=("cache",)) -> Path:
    """Write ``out/MANIFEST.json`` (atomically, last): every file under ``out`` but the
    ``exclude`` folders and hidden files, with its size and SHA-256. A run that removes
    the manifest when it starts and writes it when it ends makes its outputs appear
    together (a reader trusts a folder with a manifest whose hashes match)."""
    out = Path(out)
    files = {}
    for p in sorted(out.rglob("*")):
        rel = p.relative_to(out)
        if not p.is_file() or rel.parts[0] in exclude or rel.name == MANIFEST_NAME \
                or any(part.startswith(".") for part in rel.parts):
            continue
        files[rel.as_posix()] = {"bytes": p.stat().st_size, "sha256": file_sha256(p)}
    text = json.dumps({"written_by": f"yieldao {__version__}", "files": files}, indent=1)
    return atomic_write_bytes(out / MANIFEST_NAME, text.encode())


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
        if obj.dtype == object:     # its bytes are pointers: hash what the items say
            data = json.dumps([str(v) for v in obj.ravel().tolist()]).encode()
        else:
            data = np.ascontiguousarray(obj).tobytes()
        return {"__array__": hashlib.sha256(data).hexdigest(),
                "dtype": str(obj.dtype), "shape": list(obj.shape)}
    if isinstance(obj, (np.floating, np.integer)):
        return obj.item()
    if isinstance(obj, Path):
        return str(obj)
    return obj


@functools.lru_cache(maxsize=1)
def source_fingerprint() -> str:
    """SHA-256 of the package's source and data files (every file under ``yieldao/``
    except bytecode), computed once per process: part of every cache key, so that a
    result cached by other code -- a physics function edited without a version bump, a
    different shipped apodizer -- is never answered from the cache (issue 28). Coarse on
    purpose: any edit of the package invalidates every cached product."""
    h = hashlib.sha256()
    root = Path(__file__).resolve().parent
    for src in sorted(root.rglob("*")):
        if src.is_dir() or src.suffix in (".pyc", ".pyo") or "__pycache__" in src.parts:
            continue
        h.update(str(src.relative_to(root)).encode() + b"\0")
        with contextlib.suppress(OSError):
            h.update(src.read_bytes())
    return h.hexdigest()


def content_key(*parts, version: str | None = None) -> str:
    """SHA-256 hex digest of the parts (arrays, dataclasses, dicts, scalars) and version.

    ``version`` defaults to the package version and :func:`source_fingerprint` (the key
    of a cached result then changes with any edit of the package); pass a fixed string
    for an identity that must not depend on the code (e.g. a pupil's id)."""
    if version is None:
        version = f"{__version__}+{source_fingerprint()}"
    payload = json.dumps({"version": version, "parts": _canonical(list(parts))},
                         sort_keys=True, default=str)
    return hashlib.sha256(payload.encode()).hexdigest()


#: (resolved path, size, mtime_ns, inode) -> SHA-256 of the bytes: the fast pre-check of
#: :func:`file_sha256` (an unchanged size and modification time reuse the hash computed
#: in this process; anything else re-reads the file).
_FILE_HASHES: dict = {}


def file_sha256(path: str | Path) -> str:
    """SHA-256 hex digest of a file's bytes (read in 8 MiB chunks).

    Size, modification time and inode are a pre-check: while they are unchanged the
    digest computed earlier in this process is reused; any change re-hashes the content,
    so a file edited in place gets a new key even when its name is the same.
    """
    path = Path(path)
    try:
        st = path.stat()
    except OSError as exc:
        raise InputError(f"cannot read {str(path)!r}: {exc.strerror or exc}") from None
    memo = (str(path.resolve()), st.st_size, st.st_mtime_ns, st.st_ino)
    if memo in _FILE_HASHES:
        return _FILE_HASHES[memo]
    h = hashlib.sha256()
    try:
        with open(path, "rb") as fh:
            for chunk in iter(lambda: fh.read(1 << 23), b""):
                h.update(chunk)
    except OSError as exc:
        raise InputError(f"cannot read {str(path)!r}: {exc.strerror or exc}") from None
    _FILE_HASHES[memo] = h.hexdigest()
    return _FILE_HASHES[memo]


def payload_checksum(arrays: dict) -> str:
    """SHA-256 over the names, dtypes, shapes and bytes of a dict of arrays (sorted)."""
    h = hashlib.sha256()
    for name in sorted(arrays):
        a = np.ascontiguousarray(np.asarray(arrays[name]))
        h.update(f"{name}|{a.dtype.str}|{a.shape}|".encode())
        h.update(a.tobytes())
    return h.hexdigest()


def check_output_dir(path: str | Path, option: str = "--out") -> Path:
    """Prove that ``path`` is (or can be made) a writable folder, before any work.

    Nothing is created: an existing ``path`` must be a folder where a probe file can be
    written; a missing one needs its nearest existing parent to be such a folder. Raises
    :class:`~yieldao.errors.InputError` naming the option otherwise (a file in the way,
    a read-only folder).
    """
    path = Path(path)
    base = next((q for q in (path, *path.absolute().parents) if q.exists()), None)
    if base is None or not base.is_dir():
        raise InputError(f"{option} {str(path)!r}: {str(base)!r} is a file, not a folder; "
                         "choose another output folder")
    try:
        fd, probe = tempfile.mkstemp(prefix=".yieldao-write-test-", dir=base)
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        where = "" if base == path else f" (its parent {str(base)!r} is not writable)"
        raise InputError(f"{option} {str(path)!r} is not writable{where}: "
                         f"{exc.strerror or exc}; choose another output folder") from None
    return path


def markdown_table(frame) -> str:
    """A DataFrame as a Markdown table, cells as printed (the reports' and the studies')."""
    cols = [str(c) for c in frame.columns]
    rows = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    rows += ["| " + " | ".join(str(v) for v in r) + " |" for r in frame.itertuples(index=False)]
    return "\n".join(rows) + "\n"
