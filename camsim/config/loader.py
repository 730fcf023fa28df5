"""Loading a config: a YAML file read safely with its line map, validated into a ``Config`` (errors naming the
file, line and key), a command's --seed, the resolved YAML saved with each run, and the JSON Schema.
"""
from __future__ import annotations

import math
from pathlib import Path

from pydantic import ValidationError

from .. import yamlio
from .errors import ConfigError, error_lines, located
from .root import Config

SCHEMA_ID = "urn:camsim:config-schema:0.1"  # a name, not a download location: editors take the file path


def non_finite(data, path: tuple = ()) -> list[tuple[tuple, float]]:
    """(key path, value) of every NaN or infinite number anywhere in a document, free-form parts (study:,
    scene.mitsuba_dict, a rig camera's keys) included: the schema's own fields refuse them one by one, this
    covers every number at once."""
    if isinstance(data, float):
        return [] if math.isfinite(data) else [(path, data)]
    items = data.items() if isinstance(data, dict) else enumerate(data) if isinstance(data, (list, tuple)) else ()
    return [found for key, value in items for found in non_finite(value, path + (key,))]


def parse(data, source: str = "<config>", lines: dict | None = None, base_dir: str | Path | None = None) -> Config:
    """Validate plain data; raise ConfigError with one 'source:line: key.path: what is wrong' per problem.
    ``base_dir``: the folder that relative file names in the config are relative to."""
    lines = lines or {}
    if not isinstance(data, dict):
        raise ConfigError(f"{source}: the config must be a YAML mapping of keys (name, seed, camera, sensor, "
                          "illumination, targets, views, render, output, pipeline, calibration)")
    infinite = non_finite(data)
    if infinite:
        raise ConfigError(*(located(source, lines, path, f"must be a finite number (not .nan or .inf); got {value!r}")
                            for path, value in infinite))
    try:
        config = Config.model_validate(data, context={"base_dir": base_dir})
    except ValidationError as exc:
        raise ConfigError(*error_lines(exc, data, source, lines, Config)) from None
    return config.read_from(source, lines)


def read_document(path: str | Path) -> tuple[object, dict]:
    """(data, line map) of a YAML file, loaded safely; ConfigError naming the file (and line) if it cannot be."""
    try:
        return yamlio.read_document(path)
    except yamlio.DocumentError as exc:
        where = f"{path}:{exc.line}" if exc.line else str(path)
        raise ConfigError(f"{where}: {exc}") from None


def load(path: str | Path, seed: int | None = None, draft: bool = False) -> Config:
    """Read and validate a scene config file; ``seed`` (a command's --seed) replaces its seed; ``draft`` (``camsim
    run --preview``) sets render.quality: draft."""
    data, lines = read_document(path)
    render = data.get("render", {}) if isinstance(data, dict) else None
    if draft and isinstance(render, dict) and render.get("quality", "final") in ("final", "draft"):
        data["render"] = {**render, "quality": "draft"}  # anything else (render: null, a bad quality): parse names it
    config = parse(data, str(path), lines, Path(path).parent)
    return config if seed is None else with_seed(config, seed)


def with_seed(config: Config, seed: int) -> Config:
    """``config`` with its seed replaced (the ``--seed`` option); ConfigError for a seed out of range."""
    if not 0 <= seed <= 2**63 - 1:
        raise ConfigError(f"--seed must be an integer in [0, 2^63 - 1]; got {seed}")
    return config.model_copy(update={"seed": seed})


def resolved_yaml(config: Config, variant: str | None = None, **extra) -> str:
    """The config with every default filled in, as YAML (saved with each run): run again, it renders what the
    run rendered. ``variant``: the Mitsuba variant that ran, written instead of ``auto``; ``extra`` top-level keys
    replace the config's (a study writes its validated study block)."""
    import yaml

    data = config.model_dump(mode="json")
    if variant is not None:
        data["render"]["variant"] = variant
    if config.scene is not None and "illumination" not in config.model_fields_set:
        data["illumination"]["illuminance_lux"] = 0.0  # a scene's own lights only, as in the run: camsim's is off
    return yaml.safe_dump({**data, **extra}, sort_keys=False, allow_unicode=True)


def json_schema() -> dict:
    """The config's JSON Schema (draft 2020-12), with defaults, units and ranges in the descriptions."""
    schema = Config.model_json_schema()
    return {"$schema": "https://json-schema.org/draft/2020-12/schema", "$id": SCHEMA_ID,
            **schema, "title": "camsim scene config"}
