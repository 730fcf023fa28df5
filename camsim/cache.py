"""The render cache: renders stored content-addressed by their render key (``camsim.capture.Camera.render_key_of``:
the scene, the optics, the pose, the time window when something moves, the render settings and the versions), so
a second run or a sweep cell that differs only in sensor or pipeline settings re-exposes instead of re-rendering.

Layout: ``ROOT/renders-v1/KK/KEY.camsim-render``, KEY the hex SHA-256 of the key. An entry is a header line
(magic, JSON with the arrays' names, dtypes and shapes, the SHA-256 of the payload) followed by the raw arrays.
It is written to a temporary name in the same folder and renamed into place, so a reader sees a whole entry or
none; a reader verifies the checksum and the length, and an entry that fails (a partial or corrupt file) is
removed and rendered again, never used. A hit refreshes the entry's modification time; when the cache grows
beyond its size limit the least recently used entries are removed. Only files with camsim's entry names are ever
removed: ``camsim cache clear`` leaves anything else in the folder alone.

A cache that cannot be written (full disk, quota, read-only) is turned off for the rest of the process with one
warning; the run goes on rendering. Where the cache lives: ``--cache DIR``, else ``$CAMSIM_CACHE_DIR``, else
``$XDG_CACHE_HOME/camsim``, else ``~/.cache/camsim`` (``$CAMSIM_NO_CACHE`` set: off unless ``--cache`` names
one); its limit ``--cache-max-gb`` or ``$CAMSIM_CACHE_MAX_GB``
(default 5 GB).

The same store class keeps a run's own renders for ``--resume`` (``camsim.runner``): a journal without a limit
beside ``--out``, whose entries are hard links to the cache's where both are on one file system.
"""
from __future__ import annotations

import contextlib
import errno
import hashlib
import json
import os
import re
import secrets
import threading
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import outdir

MAGIC = b"camsim-render-v1\n"
SUBDIR = "renders-v1"
SUFFIX = ".camsim-render"
MARKER = "CACHEDIR.TAG"
MARKER_TEXT = ("Signature: 8a477f597d28d172789f06886806bc55\n"
               "# This file is a cache directory tag created by camsim (the render cache).\n"
               "# For information about cache directory tags see https://bford.info/cachedir/\n")
DEFAULT_MAX_GB = 5.0
_ENTRY = re.compile(r"^[0-9a-f]{64}" + re.escape(SUFFIX) + "$")
_TEMP = re.compile(r"^\.[0-9a-f]{64}" + re.escape(SUFFIX) + r"\.tmp-(?P<pid>\d+)-[0-9a-f]{8}$")
# Errors that mean "this cache cannot take more": the run goes on without it.
_FULL = {errno.ENOSPC, errno.EDQUOT, errno.EFBIG, errno.EROFS, errno.EACCES, errno.EPERM}


def default_dir() -> Path:
    """The cache folder when no ``--cache`` is given (module docstring)."""
    env = os.environ.get("CAMSIM_CACHE_DIR")
    if env:
        return Path(env).expanduser()
    xdg = os.environ.get("XDG_CACHE_HOME")
    base = Path(xdg).expanduser() if xdg and Path(xdg).is_absolute() else Path.home() / ".cache"
    return base / "camsim"


def default_max_bytes() -> int:
    text = os.environ.get("CAMSIM_CACHE_MAX_GB")
    try:
        gb = float(text) if text else DEFAULT_MAX_GB
    except ValueError:
        raise ValueError(f"CAMSIM_CACHE_MAX_GB must be a number of gigabytes; got {text!r}") from None
    if not gb > 0:
        raise ValueError(f"CAMSIM_CACHE_MAX_GB must be > 0; got {text!r}")
    return int(gb * 1e9)


# --- keys ------------------------------------------------------------------------------------------------------

def _canonical(value):
    """``value`` as plain JSON data, arrays by dtype, shape and the SHA-256 of their bytes."""
    if isinstance(value, np.ndarray):
        a = np.asarray(value, order="C")
        return {"ndarray": a.dtype.str, "shape": list(a.shape), "sha256": hashlib.sha256(a.tobytes()).hexdigest()}
    if isinstance(value, dict):
        return {str(k): _canonical(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_canonical(v) for v in value]
    if isinstance(value, (np.floating, float)):
        return float(value)
    if isinstance(value, (np.integer, int)) and not isinstance(value, bool):
        return int(value)
    if value is None or isinstance(value, (bool, str)):
        return value
    if isinstance(value, Path):
        return str(value)
    raise TypeError(f"cannot key a {type(value).__name__}")


def digest(parts) -> str:
    """Hex SHA-256 of ``parts`` (nested dicts, lists, numbers, text, numpy arrays) in canonical JSON."""
    text = json.dumps(_canonical(parts), sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(text.encode()).hexdigest()


def file_digest(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


# --- entries ---------------------------------------------------------------------------------------------------

def _parts(arrays: dict[str, np.ndarray]) -> list:
    """An entry as buffers: the header line, then each array's bytes (views, not copies)."""
    arrays = {k: np.asarray(v, order="C") for k, v in arrays.items()}
    views = [memoryview(a.reshape(-1)).cast("B") for a in arrays.values()]
    h = hashlib.sha256()
    for v in views:
        h.update(v)
    header = {"arrays": [{"name": k, "dtype": a.dtype.str, "shape": list(a.shape)} for k, a in arrays.items()],
              "bytes": sum(v.nbytes for v in views), "sha256": h.hexdigest()}
    return [MAGIC + json.dumps(header, separators=(",", ":")).encode() + b"\n", *views]


def encode(arrays: dict[str, np.ndarray]) -> bytes:
    """An entry's bytes: header line + raw arrays."""
    return b"".join(_parts(arrays))


class CorruptEntry(ValueError):
    pass


def decode(data: bytes) -> dict[str, np.ndarray]:
    """The arrays of an entry; CorruptEntry for anything but a whole, intact entry."""
    if not data.startswith(MAGIC):
        raise CorruptEntry("no camsim render header")
    end = data.find(b"\n", len(MAGIC))
    if end < 0:
        raise CorruptEntry("truncated header")
    try:
        header = json.loads(data[len(MAGIC):end])
        specs = header["arrays"]
        expected, checksum = int(header["bytes"]), header["sha256"]
    except (ValueError, KeyError, TypeError) as exc:
        raise CorruptEntry(f"unreadable header ({exc})") from None
    payload = memoryview(data)[end + 1:]
    if len(payload) != expected:
        raise CorruptEntry(f"{len(payload)} payload bytes, header says {expected}")
    if hashlib.sha256(payload).hexdigest() != checksum:
        raise CorruptEntry("checksum mismatch")
    out, offset = {}, 0
    try:
        for spec in specs:
            dtype, shape = np.dtype(spec["dtype"]), tuple(spec["shape"])
            n = int(np.prod(shape, dtype=np.int64)) * dtype.itemsize
            out[spec["name"]] = np.frombuffer(payload[offset:offset + n], dtype=dtype).reshape(shape).copy()
            offset += n
    except (ValueError, KeyError, TypeError) as exc:
        raise CorruptEntry(f"array layout ({exc})") from None
    if offset != expected:
        raise CorruptEntry("arrays do not cover the payload")
    return out


# --- the store -------------------------------------------------------------------------------------------------

@dataclass
class Stats:
    hits: int = 0       # renders served from the store
    misses: int = 0     # renders that had to be made
    corrupt: int = 0    # entries found damaged (removed, rendered again)
    written: int = 0

    def add(self, other: "Stats") -> None:
        for k in ("hits", "misses", "corrupt", "written"):
            setattr(self, k, getattr(self, k) + getattr(other, k))

    def as_dict(self) -> dict:
        return {"hits": self.hits, "misses": self.misses, "corrupt": self.corrupt, "written": self.written}


@dataclass
class RenderStore:
    """A folder of entries (module docstring). ``max_bytes`` None: no limit (a run's resume journal)."""

    root: Path
    max_bytes: int | None = None
    stats: Stats = field(default_factory=Stats)
    marker: tuple[str, str] = (MARKER, MARKER_TEXT)  # written with the first entry: what the folder is
    label: tuple[str, str] = ("render cache", "caching renders")  # for the warning when it cannot be written
    writable: bool = True
    _size: int | None = None
    _lock: threading.Lock = field(default_factory=threading.Lock, repr=False)

    def __post_init__(self):
        self.root = Path(self.root).expanduser()

    @property
    def entries_dir(self) -> Path:
        return self.root / SUBDIR

    def path(self, key: str) -> Path:
        return self.entries_dir / key[:2] / f"{key}{SUFFIX}"

    def get(self, key: str) -> dict[str, np.ndarray] | None:
        """The arrays stored under ``key``, or None (absent, or damaged: then removed)."""
        path = self.path(key)
        try:
            data = path.read_bytes()
        except OSError:
            return None
        try:
            arrays = decode(data)
        except CorruptEntry:
            self.stats.corrupt += 1
            with contextlib.suppress(OSError):
                path.unlink()
            return None
        with contextlib.suppress(OSError):
            os.utime(path)  # least recently used = oldest modification time
        return arrays

    def _disable(self, exc: OSError) -> None:
        from .log import warn

        if self.writable:
            self.writable = False
            warn([f"{self.label[0]} {self.root}: {exc.strerror or exc}; going on without {self.label[1]}"])

    def _prepare(self) -> bool:
        if not self.writable:
            return False
        try:
            self.root.mkdir(parents=True, exist_ok=True)
            marker = self.root / self.marker[0]
            if not marker.exists():
                _atomic_write(marker, self.marker[1].encode())
            self.entries_dir.mkdir(exist_ok=True)
        except OSError as exc:
            if exc.errno in _FULL or isinstance(exc, (PermissionError, FileExistsError, NotADirectoryError)):
                self._disable(exc)
                return False
            raise
        return True

    def put(self, key: str, arrays: dict[str, np.ndarray], link_from: Path | None = None) -> Path | None:
        """Store ``arrays`` under ``key`` (a hard link to ``link_from``, an entry of another store, where the
        file system allows); the entry's path, or None when this store cannot take it."""
        if not self._prepare():
            return None
        path = self.path(key)
        try:
            path.parent.mkdir(exist_ok=True)
            if link_from is not None and _link(link_from, path):
                size = path.stat().st_size
            else:
                parts = _parts(arrays)
                size = sum(len(b) if isinstance(b, bytes) else b.nbytes for b in parts)
                if self.max_bytes is not None and size > self.max_bytes:
                    return None
                _atomic_write(path, parts)
        except OSError as exc:
            if exc.errno in _FULL:
                self._disable(exc)
                return None
            raise
        self.stats.written += 1
        if self.max_bytes is not None:
            with self._lock:
                if self._size is None:
                    self._size = self.size_bytes()
                else:
                    self._size += size
                if self._size > self.max_bytes:
                    self._size = self.evict(self.max_bytes, keep=path)
        return path

    def entries(self) -> list[tuple[Path, os.stat_result]]:
        out = []
        with contextlib.suppress(OSError):
            for sub in self.entries_dir.iterdir():
                if not sub.is_dir() or sub.is_symlink() or not re.fullmatch(r"[0-9a-f]{2}", sub.name):
                    continue
                for p in sub.iterdir():
                    if _ENTRY.match(p.name):
                        with contextlib.suppress(OSError):
                            out.append((p, p.lstat()))
        return out

    def size_bytes(self) -> int:
        return sum(st.st_size for _, st in self.entries())

    def evict(self, max_bytes: int, keep: Path | None = None) -> int:
        """Remove the least recently used entries until the total is at most ``max_bytes``; the total left."""
        entries = sorted(self.entries(), key=lambda e: e[1].st_mtime_ns)
        total = sum(st.st_size for _, st in entries)
        for p, st in entries:
            if total <= max_bytes:
                break
            if p == keep:
                continue
            with contextlib.suppress(OSError):
                p.unlink()
                total -= st.st_size
        return total

    def clear(self) -> tuple[int, int]:
        """Remove every entry (and temporary files of killed writers); (files removed, bytes freed). Files and
        folders camsim did not write stay."""
        removed = freed = 0
        for p, st in self.entries():
            with contextlib.suppress(OSError):
                p.unlink()
                removed, freed = removed + 1, freed + st.st_size
        with contextlib.suppress(OSError):
            for sub in self.entries_dir.iterdir():
                if not sub.is_dir() or sub.is_symlink():
                    continue
                for p in sub.iterdir():
                    if _TEMP.match(p.name) and not outdir.process_alive(int(_TEMP.match(p.name)["pid"])):
                        with contextlib.suppress(OSError):
                            freed += p.lstat().st_size
                            p.unlink()
                            removed += 1
                with contextlib.suppress(OSError):
                    sub.rmdir()  # only when empty
        return removed, freed


def _link(src: Path, dst: Path) -> bool:
    """Hard-link ``src`` to ``dst`` (replacing it atomically); False where the file system cannot."""
    tmp = dst.with_name(f".{dst.name}.tmp-{os.getpid()}-{secrets.token_hex(4)}")
    try:
        os.link(src, tmp)
    except OSError as exc:
        if exc.errno in (errno.EXDEV, errno.EPERM, errno.EMLINK, errno.ENOTSUP, errno.EOPNOTSUPP, errno.ENOENT):
            return False
        raise
    try:
        os.replace(tmp, dst)
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise
    return True


def _atomic_write(path: Path, data) -> None:
    """``data`` (bytes, or a list of buffers written in turn) to a temporary name, renamed to ``path``."""
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}-{secrets.token_hex(4)}")
    try:
        with open(tmp, "wb") as f:
            for chunk in (data if isinstance(data, list) else [data]):
                f.write(chunk)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise


class Stores:
    """Several stores read in order (a run's resume journal, then the shared cache); a render is written to the
    first that takes it and linked into the others."""

    def __init__(self, *stores: RenderStore | None):
        self.stores = [s for s in stores if s is not None]
        self.stats = Stats()
        self._lock = threading.Lock()

    def __bool__(self) -> bool:
        return bool(self.stores)

    def get(self, key: str) -> dict[str, np.ndarray] | None:
        for i, store in enumerate(self.stores):
            arrays = store.get(key)
            if arrays is not None:
                with self._lock:
                    self.stats.hits += 1
                for other in self.stores[:i]:  # keep the journal whole (a link, when it can be)
                    other.put(key, arrays, link_from=store.path(key))
                return arrays
        with self._lock:
            self.stats.misses += 1
        return None

    def put(self, key: str, arrays: dict[str, np.ndarray]) -> None:
        first = None
        for store in self.stores:
            path = store.put(key, arrays, link_from=first)
            first = first or path

    @property
    def corrupt(self) -> int:
        return sum(s.stats.corrupt for s in self.stores)


def info(root: Path, max_bytes: int | None = None) -> dict:
    store = RenderStore(root)
    entries = store.entries()
    return {"path": str(store.root), "entries": len(entries), "bytes": sum(st.st_size for _, st in entries),
            "max_bytes": max_bytes if max_bytes is not None else default_max_bytes(), "exists": store.root.is_dir()}


def resolve(cache_dir: Path | str | None, disabled: bool = False, max_gb: float | None = None) -> RenderStore | None:
    """The cache a command uses (``--cache DIR``, ``--no-cache``, ``--cache-max-gb``), or None."""
    if max_gb is not None and not (max_gb > 0 and max_gb < 1e9):
        raise ValueError(f"--cache-max-gb must be > 0; got {max_gb:g}")
    if disabled or (cache_dir is None and os.environ.get("CAMSIM_NO_CACHE")):
        return None
    root = Path(cache_dir).expanduser() if cache_dir is not None else default_dir()
    if root.exists() and not root.is_dir():
        raise ValueError(f"--cache {root} is a file, not a folder")
    return RenderStore(root, int(max_gb * 1e9) if max_gb is not None else default_max_bytes())
