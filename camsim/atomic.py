"""A file put in place whole: written under a temporary name beside it, then renamed over it (``os.replace`` is
atomic within a file system), so a reader, a crash or Ctrl-C never finds a half-written file under the real name;
the temporary file goes when the writing fails.

A leaf: it imports nothing of camsim, so every layer uses it (tests/project/test_layering.py), the stages included.
"""
from __future__ import annotations

import contextlib
import os
import re
import secrets
from pathlib import Path


def temp_name(path: Path, tag: str) -> Path:
    """``.NAME.TAG-PID-TOKEN`` beside ``path``: the writing process's id in it (a stale-temp sweep reads it)."""
    return path.with_name(f".{path.name}.{tag}-{os.getpid()}-{secrets.token_hex(4)}")


def temp_pattern(name: str, tag: str) -> re.Pattern:
    """The names ``temp_name`` gives the files whose names match the regular expression ``name``, with the
    writer's process id as the group ``pid``."""
    return re.compile(rf"^\.{name}{re.escape('.' + tag)}-(?P<pid>\d+)-[0-9a-f]{{8}}$")


def write(path, write_to, tag: str = "tmp", around_replace=contextlib.nullcontext) -> Path:
    """``write_to(temporary path)`` then the rename to ``path`` (inside the context ``around_replace()``)."""
    path = Path(path)
    tmp = temp_name(path, tag)
    try:
        write_to(tmp)
        with around_replace():
            os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise
    return path
