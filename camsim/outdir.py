"""Output folders: a command's results appear at ``--out`` in one step, replace only an earlier camsim output, and
nothing is ever written outside ``--out`` or lost.

A command writes into a hidden staging folder beside ``--out`` (same file system), named
``.NAME.camsim-staging-PID-START-TOKEN`` after the process that owns it. When the work is done the folder gets
its manifest, ``.camsim.json`` (the command and every file it wrote) and ``status.json``, and takes the place of
``--out``: by one rename when ``--out`` does not exist or is empty, by an atomic exchange of the two folders
(Linux renameat2 RENAME_EXCHANGE) when it holds an earlier camsim output, so there is no moment without a result
and the earlier output stays whole until the new one is complete. The earlier output is then removed.

``--out`` is refused (``OutError``, exit status 2, before any work) when it is a file or a symbolic link, a
folder that is not empty and not a camsim output (or a camsim output holding files camsim did not write), the
current folder or one above it, or a folder that holds an input (the config, the images). A failure before the
results are complete (an error, Ctrl-C, SIGTERM) removes the staging folder and leaves ``--out`` as it was; a
staging folder left by a killed process (SIGKILL) is found and removed by the next command in the same parent.
A stage that fails after the expensive work (``StageFailed``: calibration finds no board) keeps the results with
``status.json`` saying what failed, and the command exits with status 1.
"""
from __future__ import annotations

import contextlib
import ctypes
import ctypes.util
import errno
import json
import os
import re
import secrets
import shutil
import signal
import sys
from pathlib import Path
from typing import Iterator

from camsim.calibrate import jsonio

from . import atomic

MANIFEST = ".camsim.json"
STATUS = "status.json"
_STAGING = re.compile(r"^\.(?P<name>.+)\.camsim-(?:staging|old)-(?P<pid>\d+)-(?P<start>\d+)-[0-9a-f]{8}$")
INSTALLED: list[Path] = []  # outputs this process has put in place (for the message after a late signal)
# The signals a command turns into a clean exit (camsim.cli) and defers while results are put in place.
SIGNALS = tuple(s for s in (signal.SIGINT, signal.SIGTERM, getattr(signal, "SIGHUP", None)) if s is not None)


class OutError(ValueError):
    """An output location that cannot be used; ``str()`` is the one-line reason."""


_FULL = (errno.ENOSPC, errno.EDQUOT)


def disk_full(exc: BaseException) -> bool:
    """Whether ``exc`` says the file system is full (an OSError's errno, or its text in a library's RuntimeError:
    OpenEXR's writer raises one)."""
    if isinstance(exc, OSError) and exc.errno in _FULL:
        return True
    return isinstance(exc, Exception) and any(os.strerror(e) in str(exc) for e in _FULL)


def full_error(folder: Path, what: str) -> "OutError":
    """The one line for a file system that filled up while writing ``what`` into ``folder``."""
    free = shutil.disk_usage(folder).free if folder.exists() else 0
    return OutError(f"{folder}: the file system is full ({os.strerror(errno.ENOSPC)}; {free / 1e6:.1f} MB free) "
                    f"while writing {what}, which were removed again; free some space and run the command again")


class StageFailed(Exception):
    """Raised inside ``staged`` by a stage that fails after results worth keeping exist: the output is kept with
    status 'failed'."""

    def __init__(self, stage: str, reason: str):
        super().__init__(f"{stage}: {reason}")
        self.stage, self.reason = stage, reason


class RunFailed(Exception):
    """What ``staged`` raises after keeping the output of a StageFailed (the CLI exits with status 1)."""


def path_argument(text: str) -> Path:
    """argparse type of --out and other output names: a path, not blank (Path('') would mean the current folder)."""
    import argparse

    if not text.strip():
        raise argparse.ArgumentTypeError("must name a folder or file; got an empty name")
    return Path(text)


def camsim_version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("camsim")
    except PackageNotFoundError:  # running from a source tree that is not installed
        return "0+source"


def _start_ticks(pid: int) -> int:
    """The process's start time in clock ticks since boot (field 22 of /proc/PID/stat), 0 where unknown: with the
    pid it names one process even after the pid is reused."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
        return int(stat[stat.rindex(")") + 2:].split()[19])
    except (OSError, ValueError, IndexError):
        return 0


def process_alive(pid: int, start: int = 0) -> bool:
    """Whether process ``pid`` runs (and, given its ``start`` ticks, is still the one that started then)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return start == 0 or _start_ticks(pid) in (0, start)


def _size(path: Path) -> int:
    return sum(f.stat().st_size for f in path.rglob("*") if f.is_file() and not f.is_symlink())


def remove_stale(parent: Path) -> None:
    """Remove staging folders in ``parent`` whose owner process is gone (killed by SIGKILL), saying so in one line."""
    removed, size = 0, 0
    with contextlib.suppress(OSError):
        for entry in parent.iterdir():
            m = _STAGING.match(entry.name)
            if not m or entry.is_symlink() or not entry.is_dir() or process_alive(int(m["pid"]), int(m["start"])):
                continue
            size += _size(entry)
            shutil.rmtree(entry, ignore_errors=True)
            removed += 1
    if removed:
        print(f"camsim: removed {removed} staging folder{'s' if removed > 1 else ''} of killed runs in "
              f"{parent} ({size / 1e6:.1f} MB)", file=sys.stderr)


def _manifest(folder: Path) -> dict | None:
    try:
        data = jsonio.loads((folder / MANIFEST).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) and isinstance(data.get("files"), list) else None


def foreign_files(folder: Path) -> list[str]:
    """Files in a camsim output folder that no camsim manifest in it lists (a user's additions)."""
    manifest = _manifest(folder)
    if manifest is None:
        return sorted(p.name for p in folder.iterdir())
    known = set(manifest["files"]) | {MANIFEST}
    # Folders below with a manifest of their own (RUN/calibration/colour) answer for their files themselves.
    subs = [p.parent for p in folder.rglob(MANIFEST) if p.parent != folder]
    out = []
    for sub in subs:
        out += [f"{sub.relative_to(folder).as_posix()}/{rel}" for rel in foreign_files(sub)]
    for path in sorted(folder.rglob("*")):
        if (path.is_dir() and not path.is_symlink()) or any(sub in path.parents for sub in subs):
            continue
        rel = path.relative_to(folder).as_posix()
        if rel not in known:
            out.append(rel)
    return sorted(out)


def _is_within(path: Path, folder: Path) -> bool:
    return path == folder or folder in path.parents


def check(out: Path | str, inputs=()) -> Path:
    """``out`` if a command may write its results there (module docstring), else OutError."""
    text = str(out)
    if not text.strip():
        raise OutError("--out is empty; name the output folder")
    out = Path(out)
    if out.is_symlink():
        raise OutError(f"--out {out} is a symbolic link; give the folder itself")
    resolved = out.resolve()
    cwd = Path.cwd().resolve()
    if _is_within(cwd, resolved):
        raise OutError(f"--out {out} is the current folder or one above it; name a new folder for the results")
    for item in inputs:
        item = Path(item).resolve()
        folder = item if item.is_dir() else item.parent
        if _is_within(folder, resolved):
            raise OutError(f"--out {out} holds the input {item}; name a folder apart from the inputs")
    if out.exists():
        if not out.is_dir():
            raise OutError(f"--out {out} is a file, not a folder; camsim writes only folders it created")
        if any(out.iterdir()):
            if _manifest(out) is None:
                raise OutError(f"--out {out} is a folder that is not a camsim output and not empty; camsim replaces "
                               "only its own earlier results (choose a new or empty folder)")
            extra = foreign_files(out)
            if extra:
                shown = ", ".join(extra[:3]) + (f" and {len(extra) - 3} more" if len(extra) > 3 else "")
                raise OutError(f"--out {out} is an earlier camsim output that now also holds files camsim did not "
                               f"write ({shown}); move them or choose another folder")
    return out


_libc = None


def _exchange(a: Path, b: Path) -> bool:
    """Swap two paths atomically (Linux renameat2 RENAME_EXCHANGE); False where the system cannot."""
    global _libc
    if not sys.platform.startswith("linux"):
        return False
    if _libc is None:
        _libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
    renameat2 = getattr(_libc, "renameat2", None)
    if renameat2 is None:
        return False
    at_fdcwd, rename_exchange = -100, 2
    if renameat2(at_fdcwd, os.fsencode(a), at_fdcwd, os.fsencode(b), rename_exchange) == 0:
        return True
    err = ctypes.get_errno()
    if err in (errno.ENOSYS, errno.EINVAL, errno.ENOTSUP, errno.EOPNOTSUPP):
        return False
    raise OSError(err, os.strerror(err), str(b))


@contextlib.contextmanager
def _signals_blocked():
    """Defer Ctrl-C / SIGTERM / SIGHUP while the results are put in place or removed (they act right after)."""
    if not hasattr(signal, "pthread_sigmask"):
        yield
        return
    old = signal.pthread_sigmask(signal.SIG_BLOCK, SIGNALS)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


def _finish(staging: Path, command: str, status: dict) -> None:
    (staging / STATUS).write_text(json.dumps(status, indent=2, sort_keys=True) + "\n", encoding="utf-8")
    files = sorted(p.relative_to(staging).as_posix() for p in staging.rglob("*") if p.is_file())
    manifest = {"camsim": camsim_version(), "command": command, "files": files}
    (staging / MANIFEST).write_text(json.dumps(manifest, indent=1) + "\n", encoding="utf-8")


def _install(staging: Path, out: Path) -> None:
    """Put ``staging`` in the place of ``out`` (module docstring) and remove what was there."""
    if not out.exists() or not any(out.iterdir()):
        os.replace(staging, out)  # replaces an empty folder too
        return
    check(out)  # still only camsim's (nothing was added while this command ran)
    if _exchange(staging, out):
        shutil.rmtree(staging, ignore_errors=True)  # the earlier output, now at the staging name
        return
    old = staging.with_name(staging.name.replace(".camsim-staging-", ".camsim-old-"))
    os.replace(out, old)
    try:
        os.replace(staging, out)
    except OSError:
        os.replace(old, out)
        raise
    shutil.rmtree(old, ignore_errors=True)


@contextlib.contextmanager
def staged(out: Path | str, command: str, inputs=()) -> Iterator[Path]:
    """Yield the staging folder that receives the command's files; on success they appear at ``out`` (module
    docstring). ``inputs``: files the command reads (``out`` must not hold them)."""
    out = check(out, inputs)
    created = [p for p in reversed(out.parents) if not p.exists()]
    out.parent.mkdir(parents=True, exist_ok=True)
    remove_stale(out.parent)
    pid = os.getpid()
    staging = out.parent / f".{out.name}.camsim-staging-{pid}-{_start_ticks(pid)}-{secrets.token_hex(4)}"
    staging.mkdir()
    try:
        yield staging
    except StageFailed as exc:
        _put_in_place(staging, out, command, {"status": "failed", "stage": exc.stage, "reason": exc.reason})
        raise RunFailed(f"{exc.stage} failed: {exc.reason}; what was done is kept in {out}/ (status.json)") from None
    except BaseException as exc:
        with _signals_blocked():
            shutil.rmtree(staging, ignore_errors=True)
            for folder in reversed(created):
                with contextlib.suppress(OSError):
                    folder.rmdir()
        if disk_full(exc):
            raise full_error(out.parent, f"the outputs of --out {out}") from None
        raise
    _put_in_place(staging, out, command, {"status": "ok"})


def _put_in_place(staging: Path, out: Path, command: str, status: dict) -> None:
    """Finish the staging folder (status, manifest) and install it at ``out``, signals deferred; OutError (and
    the staging folder removed) when the file system refuses."""
    with _signals_blocked():
        try:
            _finish(staging, command, status)
            _install(staging, out)
        except (OSError, OutError) as exc:
            shutil.rmtree(staging, ignore_errors=True)
            reason = exc.strerror if isinstance(exc, OSError) and exc.strerror else str(exc)
            raise OutError(f"--out {out}: the results could not be put in place ({reason})") from None
        INSTALLED.append(out)


def check_file(path: Path | str, is_ours) -> Path:
    """A single output file a command names (``measure --json F``): OutError for a folder, a symbolic link, or
    an existing file that ``is_ours(path)`` does not recognise as this command's earlier output."""
    path = Path(path)
    if not str(path).strip():
        raise OutError("the output file name is empty")
    if path.is_symlink() or (path.exists() and not path.is_file()):
        raise OutError(f"{path} is not a plain file; name a new file")
    if path.exists() and not is_ours(path):
        raise OutError(f"{path} exists and was not written by this camsim command; name a new file")
    return path


def write_file(path: Path, data: str | bytes) -> None:
    """Write ``data`` to a temporary name beside ``path``, then rename it into place (nothing half-written;
    ``camsim.atomic``), signals deferred during the rename."""
    write = (lambda tmp: tmp.write_text(data, encoding="utf-8")) if isinstance(data, str) else (
        lambda tmp: tmp.write_bytes(data))
    atomic.write(path, write, tag="camsim", around_replace=_signals_blocked)
