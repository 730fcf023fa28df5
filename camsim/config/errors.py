"""Error messages: one line per problem, 'file:line: key.path: what is wrong; got X', from pydantic's
ValidationError (union branches merged, the keys allowed where an unknown one stands) or from a check after
validation (``located``). ``ConfigError`` carries them.
"""
from __future__ import annotations

import json
import typing

from pydantic import BaseModel, ValidationError

from .. import yamlio
from .base import Problem
from .targets import TARGET_TYPES

class ConfigError(ValueError):
    """A config that cannot be used; ``lines`` holds one message per problem, ``str()`` joins them."""

    def __init__(self, *lines: str):
        super().__init__("\n".join(lines))
        self.lines = list(lines)



# Error types that only say the input has another type than one branch of a union wanted.
_TYPE_ERRORS = {"float_type", "float_parsing", "int_type", "int_parsing", "int_from_float", "string_type",
                "list_type", "tuple_type", "dict_type", "model_type", "model_attributes_type", "bool_type",
                "bool_parsing", "none_required", "literal_error", "is_instance_of"}


def format_loc(loc: tuple) -> str:
    out = ""
    for part in loc:
        out += f"[{part}]" if isinstance(part, int) else (f".{part}" if out else str(part))
    return out


def located(source: str, lines: dict, path: tuple, message: str) -> str:
    """'source:line: key.path: message' (line of the deepest key of ``path`` the document has)."""
    line = yamlio.line_of(lines, path)
    where = f"{source}:{line}" if line else source
    return f"{where}: {format_loc(path)}: {message}" if path else f"{where}: {message}"


def _walk_loc(loc: tuple, data, err_type: str) -> tuple[tuple, int | None]:
    """(path in the document, how many of its keys precede the first union tag, or None): pydantic's locations
    also name union branches ('constrained-float', 'tuple[...]', 'checkerboard') that are no keys of the
    document."""
    path, node, tag_at = [], data, None
    for k, part in enumerate(loc):
        last = k == len(loc) - 1
        if isinstance(node, dict) and part in node:
            node = node[part]
            path.append(part)
        elif isinstance(node, (list, tuple)) and isinstance(part, int) and 0 <= part < len(node):
            node = node[part]
            path.append(part)
        elif last and err_type in ("missing", "extra_forbidden") and isinstance(part, str):
            path.append(part)
        elif isinstance(part, str) and node is not None:
            tag_at = len(path) if tag_at is None else tag_at
        else:
            path.append(part)
            node = None
    return tuple(path), tag_at


def _what(err: dict) -> str:
    """What a pydantic error asks for, in the config's words."""
    kind, ctx, msg = err["type"], err.get("ctx", {}), err["msg"]
    simple = {
        "finite_number": "must be a finite number (not .nan or .inf)", "float_type": "must be a number",
        "float_parsing": "must be a number", "int_type": "must be a whole number",
        "int_parsing": "must be a whole number", "int_from_float": "must be a whole number",
        "bool_type": "must be true or false", "bool_parsing": "must be true or false",
        "string_type": "must be text", "list_type": "must be a list", "tuple_type": "must be a list",
        "dict_type": "must be a mapping of keys", "model_type": "must be a mapping of keys",
        "model_attributes_type": "must be a mapping of keys", "missing": "required key is missing",
        "extra_forbidden": "unknown key", "none_required": "must be null",
    }
    if kind in ("greater_than", "greater_than_equal", "less_than", "less_than_equal"):
        op = {"greater_than": ">", "greater_than_equal": ">=", "less_than": "<", "less_than_equal": "<="}[kind]
        bound = next(iter(ctx.values()))
        return f"must be {op} {bound:g}" if isinstance(bound, float) else f"must be {op} {bound}"
    if kind in ("too_short", "too_long"):
        lo, hi = ctx.get("min_length"), ctx.get("max_length")
        if lo is not None and lo == hi:
            return f"must have {lo} entries"
        return f"must have at least {lo} entries" if kind == "too_short" else f"must have at most {hi} entries"
    if kind == "literal_error":
        return f"must be one of {ctx.get('expected', '')}"
    if kind == "union_tag_invalid":
        return f"type must be one of {', '.join(TARGET_TYPES)}; got {ctx.get('tag')!r}"
    if kind == "union_tag_not_found":
        return f"needs a type: one of {', '.join(TARGET_TYPES)}"
    if kind == "value_error":
        error = ctx.get("error")
        return str(error) if error is not None else msg.removeprefix("Value error, ")
    return simple.get(kind, msg[0].lower() + msg[1:] if msg else kind)


def _got(value) -> str:
    text = json.dumps(value, default=str) if isinstance(value, (dict, list, tuple)) else repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _allowed_keys(model: type[BaseModel], loc: tuple) -> str:
    """For an unknown key at pydantic location ``loc`` below ``model``: the keys allowed at that place (parts of
    ``loc`` that are no field, union branch tags such as 'checkerboard' or 'DistortionConfig', are passed over)."""
    for part in loc[:-1]:
        if isinstance(part, int):
            continue
        if part in TARGET_TYPES:
            model = TARGET_TYPES[part]
            continue
        field = model.model_fields.get(part)
        if field is None:
            continue
        stack, found = [field.annotation], None
        while stack and found is None:
            ann = stack.pop()
            if isinstance(ann, type) and issubclass(ann, BaseModel):
                found = ann
            stack.extend(a for a in typing.get_args(ann) if not isinstance(a, (str, int, float)))
        if found is None:
            return ""
        model = found
    return ", ".join(model.model_fields)


def error_lines(exc: ValidationError, data, source: str, lines: dict, model: type[BaseModel],
                prefix: tuple = ()) -> list[str]:
    """One 'source:line: key.path: what is wrong; got X' per problem of a ValidationError of ``model`` (the
    document's keys below ``prefix``), union branches merged, in document order."""
    groups: dict[tuple, list] = {}
    for err in exc.errors(include_url=False):
        loc = tuple(err["loc"])
        path, tag_at = _walk_loc(loc, data, err["type"])
        error = err.get("ctx", {}).get("error")
        if isinstance(error, Problem):  # a validator's own key below the model (it may be absent: a default)
            path, loc = path + error.path, loc + error.path
        # Errors from the branches of one union share the document path up to the first tag.
        groups.setdefault(path if tag_at is None else path[:tag_at], []).append((path, loc, err))
    out = []
    for key, errs in groups.items():
        # A union branch that took the input's shape and failed inside it (a mapping or list) says more than the
        # branches that wanted another type altogether.
        deeper = [e for e in errs if len(e[0]) > len(key)]
        if deeper and len(errs) > 1:
            errs = deeper
        specific = [e for e in errs if e[2]["type"] not in _TYPE_ERRORS]
        if specific and len(errs) > 1:
            errs = specific
        if len(errs) > 1 and all(e[2]["type"] in _TYPE_ERRORS for e in errs):
            wants = list(dict.fromkeys(_what(e[2]) for e in errs))
            msg = " or ".join(w.removeprefix("must be ") if i else w for i, w in enumerate(wants))
            inp = errs[0][2].get("input")
            out.append((key, f"{msg}; got {_got(inp)}"))
            continue
        for path, loc, err in errs:
            msg = _what(err)
            if err["type"] == "missing" and path and isinstance(path[-1], int):
                path, msg = path[:-1], f"has too few values (no entry [{path[-1]}])"
            elif err["type"] == "extra_forbidden":
                allowed = _allowed_keys(model, loc)
                msg += f" (allowed here: {allowed})" if allowed else ""
            elif err["type"] not in ("missing", "value_error", "union_tag_invalid", "union_tag_not_found") and \
                    "input" in err and not isinstance(err["input"], dict):
                msg += f"; got {_got(err['input'])}"
            out.append((path, msg))
    seen, result = set(), []
    for path, msg in sorted(out, key=lambda pm: yamlio.line_of(lines, prefix + pm[0]) or 0):
        text = located(source, lines, prefix + path, msg)
        if text not in seen:
            seen.add(text)
            result.append(text)
    return result
