"""JSON documents read with a bound on their nesting: Python's ``json`` recurses once per level of ``[`` and
``{``, so a file of a few thousand of them (a hostile camera.json, an mrcal literal) is a RecursionError instead
of a message. ``loads`` counts the levels first (strings skipped) and refuses more than ``MAX_DEPTH`` with a
ValueError naming the line; a camera.json nests 4 levels (views[i].R[row][col]).
"""
from __future__ import annotations

import json
import re

MAX_DEPTH = 32  # as camsim's YAML configs (camsim.yamlio)
_STRING = re.compile(r'"(?:[^"\\]|\\.)*"')
_BRACKET = re.compile(r"[\[\]{}]")


def check_depth(text: str) -> None:
    """ValueError when ``text`` nests deeper than MAX_DEPTH arrays and objects."""
    depth = 0
    for m in _BRACKET.finditer(_STRING.sub(lambda s: " " * len(s[0]), text)):
        depth += 1 if m[0] in "[{" else -1
        if depth > MAX_DEPTH:
            line = text.count("\n", 0, m.start()) + 1
            raise ValueError(f"nests deeper than {MAX_DEPTH} levels of arrays and objects, at line {line}")


def loads(text: str, **kwargs):
    """``json.loads(text, **kwargs)`` after ``check_depth``; ValueError for what is not JSON."""
    check_depth(text)
    return json.loads(text, **kwargs)
