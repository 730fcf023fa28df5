"""Safe, bounded YAML loading that remembers the line of every key, so config errors can point at it.

A config is read as UTF-8 text (a UTF-8 byte-order mark is allowed) of at most ``MAX_BYTES``, parsed with
PyYAML's SafeLoader (plain data only: no Python objects), and refused, with the line, when it

* nests deeper than ``MAX_DEPTH`` mappings and sequences (PyYAML's composer recurses per level),
* expands to more than ``MAX_NODES`` nodes once its aliases are followed (an alias bomb: ten lines of ``&a [*b,
  *b, ...]`` reach 10^9 nodes, although PyYAML shares the aliased objects, everything that walks the data would
  not), or holds a recursive alias,
* repeats a key within one mapping (YAML forbids it; PyYAML keeps the last silently).

Lines are recorded once per node, on the first path that reaches it, so the cost is linear in the file size.
"""
from __future__ import annotations

from pathlib import Path

import yaml

MAX_BYTES = 1 << 20
MAX_DEPTH = 32
MAX_NODES = 100_000
MAX_SCALAR_CHARS = 4000  # Python refuses to parse integers of more than 4300 digits; no config value is this long
_MERGE_TAG = "tag:yaml.org,2002:merge"
_STR_TAG = "tag:yaml.org,2002:str"


class DocumentError(ValueError):
    """A file that is not a usable YAML document; ``str()`` is the one-line message, ``line`` where (or None)."""

    def __init__(self, message: str, line: int | None = None):
        super().__init__(message)
        self.line = line


def read_text(path: str | Path) -> str:
    """The file's text, if it is UTF-8 text of at most MAX_BYTES; DocumentError otherwise."""
    try:
        data = Path(path).read_bytes()
    except IsADirectoryError:
        raise DocumentError("is a folder, not a YAML file") from None
    except OSError as exc:
        raise DocumentError(f"cannot be read ({exc.strerror or exc})") from None
    if len(data) > MAX_BYTES:
        raise DocumentError(f"is {len(data)} bytes; a config is at most {MAX_BYTES} bytes (1 MiB) of YAML text")
    if data[:2] in (b"\xff\xfe", b"\xfe\xff") or data[:4] in (b"\x00\x00\xfe\xff", b"\xff\xfe\x00\x00"):
        raise DocumentError("is UTF-16 or UTF-32 text; save it as UTF-8")
    if b"\x00" in data:
        line = data[:data.index(b"\x00")].count(b"\n") + 1
        raise DocumentError("holds NUL bytes: a binary file (or UTF-16 without a byte-order mark), not UTF-8 YAML "
                            "text", line)
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = data[:exc.start].count(b"\n") + 1
        raise DocumentError(f"is not UTF-8 text (byte 0x{data[exc.start]:02x} at offset {exc.start}); save it as "
                            "UTF-8", line) from None


def _check_depth(text: str) -> None:
    """Walk the event stream (PyYAML's parser is iterative) and refuse deep nesting before composing."""
    depth = 0
    for event in yaml.parse(text, Loader=yaml.SafeLoader):
        if isinstance(event, (yaml.MappingStartEvent, yaml.SequenceStartEvent)):
            depth += 1
            if depth > MAX_DEPTH:
                raise DocumentError(f"nests deeper than {MAX_DEPTH} levels of mappings and sequences",
                                    event.start_mark.line + 1)
        elif isinstance(event, (yaml.MappingEndEvent, yaml.SequenceEndEvent)):
            depth -= 1


def _walk(root) -> dict[tuple, int]:
    """Line of every key path (first path to each node), after checking duplicates, recursion and the size of the
    document with its aliases expanded (MAX_NODES)."""
    lines: dict[tuple, int] = {(): root.start_mark.line + 1}
    sizes: dict[int, int] = {}  # id(node) -> expanded node count
    visited: set[int] = set()

    def children(node):
        if isinstance(node, yaml.MappingNode):
            return [v for _, v in node.value] + [k for k, _ in node.value]
        if isinstance(node, yaml.SequenceNode):
            return list(node.value)
        return []

    # Iterative post-order walk: expanded size = 1 + sum over children, memoised per node (aliases share nodes).
    stack, active = [(root, False)], set()
    while stack:
        node, done = stack.pop()
        key = id(node)
        if done:
            active.discard(key)
            sizes[key] = 1 + sum(sizes[id(c)] for c in children(node))
            if sizes[key] > MAX_NODES:
                raise DocumentError(f"expands to more than {MAX_NODES} values once its aliases (*name) are "
                                    "followed", node.start_mark.line + 1)
            continue
        if key in sizes:
            continue
        if key in active:
            raise DocumentError("holds a recursive alias (a value that contains itself)", node.start_mark.line + 1)
        active.add(key)
        stack.append((node, True))
        stack.extend((c, False) for c in children(node) if id(c) not in sizes)

    def record(node, path):
        if id(node) in visited:
            return
        visited.add(id(node))
        if isinstance(node, yaml.ScalarNode) and len(node.value) > MAX_SCALAR_CHARS:
            raise DocumentError(f"holds a value of {len(node.value)} characters; the longest a config takes is "
                                f"{MAX_SCALAR_CHARS}", node.start_mark.line + 1)
        if isinstance(node, yaml.MappingNode):
            seen: dict[tuple, int] = {}
            for key_node, value_node in node.value:
                if not isinstance(key_node, yaml.ScalarNode) or key_node.tag == _MERGE_TAG:
                    continue
                line = key_node.start_mark.line + 1
                if key_node.tag != _STR_TAG:
                    raise DocumentError(f"key {key_node.value!r} is not text (YAML reads it as "
                                        f"{key_node.tag.rsplit(':', 1)[-1]}; quote it)", line)
                ident = (key_node.tag, key_node.value)
                name = ".".join(str(p) for p in path + (key_node.value,))
                if ident in seen:
                    raise DocumentError(f"{name}: duplicate key (first at line {seen[ident]}); a key may appear "
                                        "once in a mapping", line)
                seen[ident] = line
                lines.setdefault(path + (key_node.value,), line)
                record(value_node, path + (key_node.value,))
        elif isinstance(node, yaml.SequenceNode):
            for i, item in enumerate(node.value):
                lines.setdefault(path + (i,), item.start_mark.line + 1)
                record(item, path + (i,))

    record(root, ())
    return lines


def load_with_lines(text: str) -> tuple[object, dict[tuple, int]]:
    """Parse YAML text safely within the limits above; return the data and {key path: line}."""
    try:
        _check_depth(text)
        loader = yaml.SafeLoader(text)
        try:
            node = loader.get_single_node()
            if node is None:
                return None, {}
            lines = _walk(node)
            return loader.construct_document(node), lines
        finally:
            loader.dispose()
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None) or getattr(exc, "context_mark", None)
        line = mark.line + 1 if mark else None
        if isinstance(exc, yaml.reader.ReaderError):
            line = text[:exc.position].count("\n") + 1
            problem = f"the character #x{exc.character:04x} is not allowed in YAML text"
        else:
            problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise DocumentError(f"not valid YAML ({problem})", line) from None
    except (ValueError, OverflowError, RecursionError) as exc:  # e.g. an integer of more than 4300 digits
        if isinstance(exc, DocumentError):
            raise
        raise DocumentError(f"not usable YAML ({str(exc).splitlines()[0]})") from None


def read_document(path: str | Path) -> tuple[object, dict[tuple, int]]:
    """(data, {key path: line}) of a YAML file: ``read_text`` then ``load_with_lines``."""
    return load_with_lines(read_text(path))


def line_of(lines: dict[tuple, int], path: tuple) -> int | None:
    """Line of the deepest prefix of ``path`` that the document contains."""
    for n in range(len(path), -1, -1):
        if path[:n] in lines:
            return lines[path[:n]]
    return None
