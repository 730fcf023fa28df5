"""camsim's messages to the user go through the ``camsim`` logger (``logging``), so a script that imports
camsim decides where they go; the command line prints them as ``camsim: warning: ...`` lines on stderr.
Misuse of the Python API is reported with ``warnings.warn`` instead (Python's channel for the programmer)."""
from __future__ import annotations

import logging
import sys

logger = logging.getLogger("camsim")


def warn(lines) -> None:
    """Each line as one warning of the ``camsim`` logger."""
    for line in lines:
        logger.warning(line)


class _OneLine(logging.Formatter):
    def format(self, record: logging.LogRecord) -> str:
        from .cli import clean

        return f"camsim: {record.levelname.lower()}: {clean(record.getMessage())}"


def command_line_handler() -> logging.Handler:
    """The handler ``camsim`` commands install while they run: one line per message on the current stderr."""
    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(_OneLine())
    handler.setLevel(logging.INFO)
    return handler
