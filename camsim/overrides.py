"""Dotted-key overrides: one value set at a path of keys into a config document (nested dicts and lists), as
``camsim.load``'s overrides (``{"camera.f_number": 5.6}``) and a sweep's ``set:`` and ``axes:`` do it. Sections
missing on the path are made.

What is in the way differs by caller (``replace_values``): ``camsim.load`` refuses a path through a value that is
not a mapping (the override would silently drop what the document holds there); a sweep replaces such a value by
a section, and takes list entries by index (an int part: ``targets.0.square_mm``), which must exist.
"""
from __future__ import annotations


class Blocked(Exception):
    """The path cannot be set: the first ``depth`` parts name what is in the way, ``reason`` says why: "missing"
    (no such list entry), "not a section" (a path through a value), "not a mapping" (refused, without
    ``replace_values``)."""

    def __init__(self, depth: int, reason: str):
        super().__init__(depth, reason)
        self.depth, self.reason = depth, reason


def set_path(data: dict, parts: tuple, value, replace_values: bool = False) -> None:
    """``data[parts[0]][parts[1]]... = value`` (``value`` as given: the caller copies it); Blocked when the path
    cannot be set (``data`` then may hold sections made on the way)."""
    node = data
    for depth, part in enumerate(parts, 1):
        if isinstance(part, int):
            if not isinstance(node, list) or part >= len(node):
                raise Blocked(depth, "missing")
        elif not isinstance(node, dict):
            raise Blocked(depth - 1, "not a section")
        if depth == len(parts):
            node[part] = value
            return
        if replace_values:
            if not isinstance(node[part] if isinstance(part, int) else node.get(part), (dict, list)):
                node[part] = {}
        elif not isinstance(node.setdefault(part, {}), dict):
            raise Blocked(depth, "not a mapping")
        node = node[part]
