"""Resumable commands: what a run or sweep has finished is kept in a journal beside ``--out``,
``.NAME.camsim-resume/`` (hidden, on the same file system as the staging folder, like it), until the command's
results are in place. A run keeps every render it made there (a ``camsim.cache.RenderStore`` without a size
limit, its entries hard links to the render cache's where both are on one file system); a sweep keeps every
finished cell's run folder. After a crash, Ctrl-C, SIGTERM or SIGKILL, the same command with ``--resume`` uses
them and renders only what is missing; the outputs are those of an uninterrupted run, byte for byte (renders are
content-addressed and every later stage is a function of the renders and the seed). Without ``--resume`` an
earlier journal for the same ``--out`` is discarded first. Only files camsim wrote are removed.
"""
from __future__ import annotations

import contextlib
import json
from pathlib import Path

from camsim.calibrate import jsonio

SUFFIX = ".camsim-resume"
MARKER = "journal.json"
KEPT: list[tuple[Path, str]] = []  # journals this process kept after a failure (for the interruption message)


def journal_dir(out: Path) -> Path:
    out = Path(out)
    return out.parent / f".{out.name}{SUFFIX}"


def is_journal(folder: Path) -> bool:
    with contextlib.suppress(OSError):
        if not any(folder.iterdir()):  # made, and killed before its marker was written
            return True
    try:
        data = jsonio.loads((folder / MARKER).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return False
    return isinstance(data, dict) and data.get("camsim_journal") == 1


def discard(out: Path) -> None:
    """Remove the journal of ``out`` if it is one camsim wrote (a folder with its marker); anything else there
    is left alone."""
    folder = journal_dir(out)
    if folder.is_symlink() or not folder.is_dir() or not is_journal(folder):
        return
    remove_tree(folder)


def remove_tree(folder: Path) -> None:
    """Remove ``folder`` file by file, by full path (no symbolic link is followed)."""
    for path in sorted(folder.rglob("*"), key=lambda p: len(p.parts), reverse=True):
        with contextlib.suppress(OSError):
            if path.is_dir() and not path.is_symlink():
                path.rmdir()
            else:
                path.unlink()
    with contextlib.suppress(OSError):
        folder.rmdir()


def marker_text(command: str) -> str:
    return json.dumps({"camsim_journal": 1, "command": command}) + "\n"


def open_journal(out: Path, command: str, resume: bool) -> tuple[Path, bool]:
    """(the journal folder of ``out``, whether it holds an earlier command's work). Without ``resume`` an
    earlier journal is discarded; nothing is created here (the journal appears with its first entry, its
    marker ``journal.json`` first). OutError for a path there that camsim did not write."""
    from .outdir import OutError

    folder = journal_dir(out)
    existed = folder.is_dir() and not folder.is_symlink() and is_journal(folder)
    if existed and not resume:
        discard(out)
        existed = False
    if (folder.exists() or folder.is_symlink()) and not existed:
        raise OutError(f"{folder} exists and is not a camsim resume journal; move it away")
    return folder, existed


def keep(folder: Path, what: str) -> None:
    """Note that ``folder`` was kept with ``what`` (e.g. '12 renders') after a failure."""
    KEPT.append((Path(folder), what))


def kept_message() -> str:
    if not KEPT:
        return ""
    folder, what = KEPT[-1]
    return f"; {what} kept in {folder}/: the same command with --resume continues from there"


@contextlib.contextmanager
def kept_on_failure(folder: Path, count):
    """Discard nothing on failure: record that ``folder`` holds ``count()`` finished items (a str) for the message."""
    try:
        yield
    except BaseException:
        with contextlib.suppress(Exception):
            what = count()
            if what:
                keep(folder, what)
        raise
