"""camsim's messages to the user go through the ``camsim`` logger (``logging``), so a script that imports
camsim decides where they go; the command line prints them as ``camsim: warning: ...`` lines on stderr.
Misuse of the Python API is reported with ``warnings.warn`` instead (Python's channel for the programmer)."""
from __future__ import annotations

import logging
import sys
import unicodedata

logger = logging.getLogger("camsim")


def clean(text: str) -> str:
    """``text`` on one line with control characters escaped (file names can hold anything)."""
    out = []
    for ch in str(text):
        if unicodedata.category(ch) in ("Cc", "Cf", "Zl", "Zp") and ch != " ":
            out.append(ch.encode("unicode_escape").decode("ascii"))
        else:
            out.append(ch)
    return "".join(out)


def warn(lines) -> None:
    """Each line as one warning of the ``camsim`` logger."""
    for line in lines:
        logger.warning(line)


class _OneLine(logging.Formatter):
    def format(self, record: logging.LogRecord) -> str:
        return f"camsim: {record.levelname.lower()}: {clean(record.getMessage())}"


def command_line_handler() -> logging.Handler:
    """The handler ``camsim`` commands install while they run: one line per message on the current stderr."""
    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(_OneLine())
    handler.setLevel(logging.INFO)
    return handler
