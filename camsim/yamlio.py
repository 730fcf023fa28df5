"""Safe YAML loading that remembers the line of every key, so config errors can point at it."""
from __future__ import annotations

import yaml


class _LineLoader(yaml.SafeLoader):
    """SafeLoader that records the 1-based line of each mapping key and sequence item by key path."""

    def __init__(self, stream):
        super().__init__(stream)
        self.lines: dict[tuple, int] = {}

    def construct_document(self, node):
        self._record(node, ())
        return super().construct_document(node)

    def _record(self, node, path):
        self.lines.setdefault(path, node.start_mark.line + 1)
        if isinstance(node, yaml.MappingNode):
            for key_node, value_node in node.value:
                if isinstance(key_node, yaml.ScalarNode):
                    self.lines[path + (key_node.value,)] = key_node.start_mark.line + 1
                    self._record(value_node, path + (key_node.value,))
        elif isinstance(node, yaml.SequenceNode):
            for i, item in enumerate(node.value):
                self.lines[path + (i,)] = item.start_mark.line + 1
                self._record(item, path + (i,))


def load_with_lines(text: str) -> tuple[object, dict[tuple, int]]:
    """Parse YAML text safely; return the data and {key path: line}."""
    loader = _LineLoader(text)
    try:
        return loader.get_single_data(), loader.lines
    finally:
        loader.dispose()


def line_of(lines: dict[tuple, int], path: tuple) -> int | None:
    """Line of the deepest prefix of ``path`` that the document contains."""
    for n in range(len(path), -1, -1):
        if path[:n] in lines:
            return lines[path[:n]]
    return None
