"""What every section of the config shares: the strict base model, the document a loaded config came from, the
number types of places and directions, safe names, and the files a config names.

``Problem`` is a validator's complaint about one key below its model; ``camsim.config.errors`` turns it into the
message that names that key and its line.
"""
from __future__ import annotations

import re
import typing
from pathlib import Path
from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field, PrivateAttr, ValidationInfo, model_validator

Component = Annotated[float, Field(ge=-1e6, le=1e6)]
Direction = tuple[Component, Component, Component]
Coordinate = Annotated[float, Field(ge=-1e6, le=1e6)]
Place = tuple[Coordinate, Coordinate, Coordinate]
Angle = Annotated[float, Field(ge=-3600, le=3600)]

# A name that becomes a file or folder name: letters, digits, '_', '-', '.', starting with a letter or digit.
SAFE_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]{0,63}")
SAFE_NAME_RULE = ("1-64 characters: letters, digits, '_', '-' and '.', starting with a letter or digit (it "
                  "becomes a file name)")


class Problem(ValueError):
    """A validator's complaint about the key ``path`` below the model that raises it (so the message can name
    that key and its line rather than the model)."""

    def __init__(self, path: tuple, message: str):
        super().__init__(message)
        self.path = tuple(path)


def _accepts_bool(annotation) -> bool:
    """Whether a field type admits true/false (bool, a model, a dict or Any somewhere in it)."""
    if annotation is bool or annotation is typing.Any or annotation is dict:
        return True
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return True
    origin = typing.get_origin(annotation)
    if origin is Literal:
        return any(isinstance(a, bool) for a in typing.get_args(annotation))
    if origin is dict:
        return True
    return any(_accepts_bool(a) for a in typing.get_args(annotation) if not isinstance(a, (int, float, str)))


def _has_bool(value) -> bool:
    if isinstance(value, bool):
        return True
    return isinstance(value, (list, tuple)) and any(_has_bool(v) for v in value)


class Strict(BaseModel):
    """The base of every config model (and a study's settings): unknown keys, NaN, infinity and booleans given
    as numbers are refused; a validated model is frozen."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

    @model_validator(mode="before")
    @classmethod
    def _no_booleans_as_numbers(cls, data):
        if isinstance(data, dict):
            for key, value in data.items():
                field = cls.model_fields.get(key)
                if field is not None and _has_bool(value) and not _accepts_bool(field.annotation):
                    raise Problem((key,), "true/false is not allowed here (YAML reads yes/no/on/off as booleans "
                                  "too; quote a name that is one)")
        return data


class Documented(Strict):
    """A model read from a YAML document: it keeps the document's file name and {key path: line} map, so that a
    problem found after validation (a study block, a physics check) names the file, line and key as the loader's
    errors do."""

    _source: str = PrivateAttr("<config>")
    _lines: dict = PrivateAttr(default_factory=dict)

    @property
    def source_file(self) -> str:
        """The file this was read from ('<config>' for data that came from no file)."""
        return self._source

    @property
    def line_map(self) -> dict:
        """{key path: line} of the document (empty for data that came from no file)."""
        return self._lines

    def read_from(self, source: str, lines: dict):
        """Record ``source`` and ``lines`` as the document of this model; returns it."""
        self._source, self._lines = source, lines
        return self


def config_file(value: str, info: ValidationInfo, what: str) -> Path:
    """A file named in the config, resolved relative to the config's folder; it must exist."""
    base = (info.context or {}).get("base_dir")
    path = Path(value).expanduser()
    if not path.is_absolute() and base is not None:
        path = Path(base) / path
    if not path.is_file():
        raise ValueError(f"{what} {value!r} not found" + (f" (looked for {path})" if str(path) != value else ""))
    return path.resolve()


def safe_name(name: str | None) -> str | None:
    """``name`` if it is a SAFE_NAME (or None); ValueError naming the rule otherwise."""
    if name is not None and not SAFE_NAME.fullmatch(name):
        raise ValueError(f"{name!r} is not a usable name; a name is {SAFE_NAME_RULE}")
    return name
