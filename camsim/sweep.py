"""``camsim sweep``: one base config, axes over config key paths, one camsim run per cell, one tidy table.

A sweep file::

    name: views_fnumber                      # optional (default: the file's name)
    base: calibration_checkerboard.yaml      # a config file (relative to this file) or an inline mapping
    set: {camera.resolution: [640, 480]}     # optional: keys every cell shares
    mode: product                            # or zip (the axes side by side, equal lengths)
    axes:
      camera.f_number: [2.8, 5.6]
      views.generate.count: [6, 12]
      seed: {range: [0, 3]}                  # range: [start, stop] or [start, stop, step] (integers)
    metrics: [calib_fx_error, calib_rms_px]  # optional: the metric columns to keep (default all); a metric may
                                             # also be FILE:KEY.PATH, a number in a JSON file of the run (FILE a
                                             # path inside the cell's folder: no '..', not absolute)
    plot: {x: views.generate.count, y: calib_fx_error_over_std, hue: camera.f_number}   # optional

Everything is checked before anything runs: an axis key that is no config key (against the config schema), an empty
axis, axes of unequal length in zip mode, more than MAX_CELLS cells, and every cell's config as ``camsim validate``
checks it (the error names the cell, its values and the key). Each cell is a ``camsim run`` (``camsim.runner``) of
the base with the cell's values; its folder is ``cells/cell_NNNN/``, and the table ``results.csv`` /
``results.parquet`` has one row per cell: the cell, the SHA-256 of its resolved config (``config_hash``), its axis
values, its status and the metrics read from the files the run wrote (calibration error, std and error/std per parameter
against the truth, RMS errors, clipping, EV, render noise, and what ``camsim.measurements`` measured: the SNR of
flat patches, the blur and MTF50 of edges, the Delta E 2000 of a colour chart, each with its prediction;
``camsim.sweep_results``).
Timings and where a cell ran are in ``timings.csv``, the one file that differs between two executions.

Execution (``camsim.engine``, ``camsim.distributed``): serially in this process, on an embedded Dask
``LocalCluster`` (the default, sized to the machine), or on an existing Dask cluster (``--scheduler``). Workers
return each cell's files to this process, which alone writes the output (module ``camsim.distributed`` says
why). A finished cell is kept in the resume journal beside ``--out`` (``camsim.resume``) as soon as it arrives,
so ``--resume`` after an interruption runs only the cells that are missing. The outputs are byte-identical
whatever the execution.
"""
from __future__ import annotations

import copy
import hashlib
import json
import math
import re
import typing
from dataclasses import dataclass, field
from pathlib import Path

from pydantic import BaseModel

from . import config as cfgmod
from . import overrides

TOP_KEYS = ("name", "base", "set", "mode", "axes", "metrics", "plot")
# Every cell is checked in this process before any runs (0.13 s a cell measured for a 32x24 config on 2 cores: 22
# min for 10,000) and is then a whole camsim run (seconds at the least): more is a mistake or a job to split.
MAX_CELLS = 10_000
CELL_DIR = "cells"


@dataclass
class Cell:
    index: int
    values: dict              # {axis key: value}
    data: dict                # the cell's config document
    config_hash: str = ""
    group: str = ""           # cells of one group are likely to share renders (``camsim.keys.plan_digest``)
    key: str = ""             # its key in the resume journal (``camsim.keys.inputs_digest``)
    disk_bytes: int = 0       # what its run writes at most (``camsim.limits.disk_needed``)

    @property
    def name(self) -> str:
        return f"cell_{self.index:04d}"

    def label(self) -> str:
        return ", ".join(f"{k}={json.dumps(v)}" for k, v in self.values.items())


@dataclass
class Sweep:
    source: str
    name: str
    base_dir: Path
    inputs: list[Path]
    mode: str
    axes: dict[str, list]
    fixed: dict
    metrics: list[str] | None
    plot: dict | None
    cells: list[Cell] = field(default_factory=list)


# --- the schema's key paths ------------------------------------------------------------------------------------

def _leaves(annotation) -> list:
    """The concrete types an annotation allows (Annotated, Optional and unions unwrapped)."""
    origin = typing.get_origin(annotation)
    if origin is typing.Annotated:
        return _leaves(typing.get_args(annotation)[0])
    if origin is typing.Union or (origin is not None and str(origin) == "<class 'types.UnionType'>"):
        return [t for a in typing.get_args(annotation) for t in _leaves(a)]
    import types

    if isinstance(annotation, types.UnionType):
        return [t for a in typing.get_args(annotation) for t in _leaves(a)]
    return [annotation]


def schema_problem(parts: tuple) -> str | None:
    """None if the key path ``parts`` names a key of the config schema (list entries by index), else what is
    wrong, with the keys allowed at that place."""
    current = [cfgmod.Config]
    for i, part in enumerate(parts):
        nxt, allowed, models = [], [], False
        for ann in (leaf for c in current for leaf in _leaves(c)):
            origin = typing.get_origin(ann)
            if isinstance(ann, type) and issubclass(ann, BaseModel):
                models = True
                allowed += [k for k in ann.model_fields if k not in allowed]
                if isinstance(part, str) and part in ann.model_fields:
                    nxt.append(ann.model_fields[part].annotation)
            elif ann is dict or origin is dict or ann is typing.Any:
                return None  # free-form below (study:, scene.mitsuba_dict)
            elif origin in (list, tuple) and isinstance(part, int):
                args = [a for a in typing.get_args(ann) if a is not Ellipsis]
                nxt += args[part:part + 1] if origin is tuple and len(args) > 1 else args[:1]
        if not nxt:
            where = ".".join(map(str, parts[:i])) or "the config"
            if models:
                return f"{cfgmod.format_loc(parts[:i + 1])} is not a config key ({where} has: {', '.join(allowed)})"
            return f"{cfgmod.format_loc(parts[:i + 1])} is not a config key ({where} is a value, not a section)"
        current = nxt
    return None


def split_key(key: str) -> tuple:
    return tuple(int(p) if p.isdigit() else p for p in key.split("."))


def set_key(data: dict, parts: tuple, value) -> None:
    """Set ``parts`` in the document ``data`` (sections created, values in the way replaced by one; list entries
    by index must exist): ``camsim.overrides.set_path``."""
    try:
        overrides.set_path(data, parts, copy.deepcopy(value), replace_values=True)
    except overrides.Blocked as exc:
        where = cfgmod.format_loc(parts[:exc.depth])
        raise KeyError(f"{where}: the base config has no such entry" if exc.reason == "missing"
                       else f"{where}: is not a section in the base config") from None


# --- loading ---------------------------------------------------------------------------------------------------

def _axis_values(spec, where) -> list:
    if isinstance(spec, list):
        return spec
    if isinstance(spec, dict) and set(spec) == {"range"}:
        r = spec["range"]
        if not (isinstance(r, list) and len(r) in (2, 3) and all(isinstance(v, int) and not isinstance(v, bool)
                                                                   for v in r)) or (len(r) == 3 and r[2] == 0):
            raise ValueError("range must be [start, stop] or [start, stop, step], integers (step not 0)")
        start, stop, step = (r + [1])[:3]
        count = max(0, -((start - stop) // step))  # len(range(...)), which overflows beyond 2^63
        if count > MAX_CELLS:  # counted before the list is made (a range of 1e9 is 8 GB of list)
            raise ValueError(f"range has {count} values; a sweep has at most {MAX_CELLS} cells")
        return list(range(start, stop, step))
    raise ValueError("must be a list of values or {range: [start, stop(, step)]}")


def load(path: str | Path) -> Sweep:
    """Read and check a sweep file and every cell's config (module docstring); ConfigError with one line per
    problem, naming the file, line, cell and key."""
    path = Path(path)
    data, lines = cfgmod.read_document(path)
    return parse(data, str(path), lines, path.parent, [path])


def parse(data, source: str, lines: dict | None = None, base_dir: Path | None = None, inputs=()) -> Sweep:
    """A sweep from its document (``lines``: its keys' line numbers), checked as ``load`` says; ``base_dir``:
    where a base config file named in it is looked for."""
    lines = lines or {}
    base_dir = Path(base_dir or ".")

    def err(key_path: tuple, message: str) -> cfgmod.ConfigError:
        return cfgmod.ConfigError(cfgmod.located(source, lines, key_path, message))

    _check_top_keys(data, source, err)
    inputs = list(inputs)
    base, base_source, base_lines, cfg_dir = _base(data["base"], base_dir, source, inputs, err)
    mode = data.get("mode", "product")
    if mode not in ("product", "zip"):
        raise err(("mode",), f"must be product or zip; got {mode!r}")
    name = data.get("name", Path(source).stem if source.endswith((".yaml", ".yml")) else "sweep")
    if not isinstance(name, str) or not cfgmod.SAFE_NAME.fullmatch(name):
        raise err(("name",), f"must be {cfgmod.SAFE_NAME_RULE}; got {name!r}")
    fixed, axes = _keyed(data, "set", err), _axes(_keyed(data, "axes", err), mode, err)
    metrics = _metrics(data.get("metrics"), err)
    plot = _plot(data.get("plot"), axes, err)
    sweep = Sweep(source, name, cfg_dir, inputs, mode, axes, fixed, metrics, plot)
    sweep.cells = _cells(sweep, base, base_source, base_lines, err)
    return sweep


def _check_top_keys(data, source: str, err) -> None:
    if not isinstance(data, dict):
        raise cfgmod.ConfigError(f"{source}: a sweep must be a YAML mapping with base: and axes: (and optionally "
                                 f"name, set, mode, metrics, plot)")
    unknown = [k for k in data if k not in TOP_KEYS]
    if unknown:
        raise err((unknown[0],), f"unknown key (allowed here: {', '.join(TOP_KEYS)})")
    for required in ("base", "axes"):
        if required not in data:
            raise err((), f"{required}: is missing (a sweep needs base: and axes:)")


def _base(base, base_dir: Path, source: str, inputs: list, err):
    """(base document, its source, its lines, the folder its relative paths start from): inline, or a config file
    (added to ``inputs``)."""
    base_lines, base_source, cfg_dir = {}, f"{source}: base", base_dir
    if isinstance(base, str):
        given = Path(base).expanduser()
        base_path = given if given.is_absolute() else (base_dir / base).resolve()
        if not base_path.is_file():
            raise err(("base",), f"config file {base!r} not found (looked for {base_path})")
        base, base_lines = cfgmod.read_document(base_path)
        base_source, cfg_dir = str(base_path), base_path.parent
        inputs.append(base_path)
    if not isinstance(base, dict):
        raise err(("base",), "must be a config file name or a config mapping")
    return base, base_source, base_lines, cfg_dir


def _keyed(data: dict, section: str, err) -> dict:
    """The ``section`` mapping (set:, axes:), its keys checked as config key paths of the schema."""
    value = data.get(section) or {}
    if not isinstance(value, dict):
        raise err((section,), "must be a mapping of config key paths (camera.f_number: ...)")
    out = {}
    for key, v in value.items():
        if not isinstance(key, str) or not re.fullmatch(r"[A-Za-z0-9_]+(\.[A-Za-z0-9_]+)*", key):
            raise err((section, key), f"{key!r} is not a config key path (dotted keys: camera.f_number, "
                      "targets.0.position_m)")
        problem = schema_problem(split_key(key))
        if problem:
            raise err((section, key), problem)
        out[key] = v
    return out


def _axes(axes_spec: dict, mode: str, err) -> dict:
    """Every axis' values (lists or ranges), none empty, equal lengths for zip, at most MAX_CELLS cells."""
    if not axes_spec:
        raise err(("axes",), "is empty; give at least one axis (camera.f_number: [2.8, 4])")
    axes = {}
    for key, spec in axes_spec.items():
        try:
            values = _axis_values(spec, key)
        except ValueError as exc:
            raise err(("axes", key), str(exc)) from None
        if not values:
            raise err(("axes", key), "is empty; give at least one value")
        axes[key] = values
    if mode == "zip" and len({len(v) for v in axes.values()}) > 1:
        raise err(("axes",), "zip needs axes of equal length; got " +
                  ", ".join(f"{k}: {len(v)}" for k, v in axes.items()))
    count = math.prod(len(v) for v in axes.values()) if mode == "product" else len(next(iter(axes.values())))
    if count > MAX_CELLS:
        raise err(("axes",), f"gives {count} cells; a sweep has at most {MAX_CELLS} (each cell is a camsim run: "
                  "split the sweep or thin an axis)")
    return axes


def _metrics(metrics, err) -> list[str] | None:
    """The metrics: list: names, or FILE:KEY.PATH with FILE a relative path inside the cell's run folder."""
    if metrics is not None and not (isinstance(metrics, list) and metrics and all(isinstance(m, str) for m in
                                                                                  metrics)):
        raise err(("metrics",), "must be a list of metric names (columns of results.csv) or FILE:KEY.PATH")
    for i, m in enumerate(metrics or []):
        file = m.split(":", 1)[0] if ":" in m else None
        if file is not None and (not file or file.startswith("/") or "\\" in file
                                 or any(part in ("", ".", "..") for part in file.split("/"))):
            raise err(("metrics", i), f"{file!r} is not a file of the cell's run folder: FILE is a relative path "
                      "inside it (e.g. calibration/geometric.json), without '..', '.' or a leading '/'")
    return metrics


def _plot(plot, axes: dict, err) -> dict | None:
    """The plot: block: x and hue among the axes."""
    if plot is not None:
        if not isinstance(plot, dict) or set(plot) - {"x", "y", "hue"} or not {"x", "y"} <= set(plot):
            raise err(("plot",), "must be {x: AXIS KEY, y: METRIC, hue: AXIS KEY (optional)}")
        for k in ("x", "hue"):
            if k in plot and plot[k] not in axes:
                raise err(("plot", k), f"must be one of the axes ({', '.join(axes)}); got {plot[k]!r}")
    return plot


def _combinations(sweep: Sweep) -> list[dict]:
    keys = list(sweep.axes)
    if sweep.mode == "zip":
        return [dict(zip(keys, vals)) for vals in zip(*sweep.axes.values())]
    import itertools

    return [dict(zip(keys, vals)) for vals in itertools.product(*sweep.axes.values())]


def _cells(sweep: Sweep, base: dict, base_source: str, base_lines: dict, err) -> list[Cell]:
    from . import assemble, keys, limits

    base = copy.deepcopy(base)
    for key, value in sweep.fixed.items():
        try:
            set_key(base, split_key(key), value)
        except KeyError as exc:
            raise err(("set", key), str(exc).strip("'\"")) from None
    # The base with the fixed keys must be a valid config by itself only through its cells: a base may leave out
    # what the axes give.
    cells, seen = [], {}
    combos = _combinations(sweep)
    for i, values in enumerate(combos):
        data = copy.deepcopy(base)
        for key, value in values.items():
            try:
                set_key(data, split_key(key), value)
            except KeyError as exc:
                raise err(("axes", key), str(exc).strip("'\"")) from None
        cell = Cell(i, values, data)
        where = f"{sweep.source}: cell {i} of {len(combos)} ({cell.label()})"
        try:
            cfg = cfgmod.parse(data, where, {}, sweep.base_dir)
            resolved = cfgmod.resolved_yaml(cfg)
            cell.config_hash = hashlib.sha256(resolved.encode()).hexdigest()
            if cell.config_hash in seen:
                raise cfgmod.ConfigError(f"{where}: is the same config as cell {seen[cell.config_hash]} (an axis "
                                         "whose values the config does not tell apart)")
            seen[cell.config_hash] = i
            asm = assemble.assemble(cfg)
            cell.group, cell.key = keys.plan_digest(asm), keys.inputs_digest(cfg, asm.user)
            cell.disk_bytes = limits.disk_needed(cfg, len(asm.sensor.channel_names), len(asm.views))
            for f in keys.config_inputs(cfg, None):
                if Path(f).resolve() not in sweep.inputs:
                    sweep.inputs.append(Path(f).resolve())
        except cfgmod.ConfigError as exc:
            raise cfgmod.ConfigError(exc.lines[0]) from None
        cells.append(cell)
    return cells


def tasks(sweep: Sweep) -> list[dict]:
    """The engine's tasks (``camsim.engine``): one ``run_cell`` per cell."""
    return [{"index": c.index, "name": c.name, "key": c.key, "group": c.group, "data": c.data,
             "fn": "camsim.sweep:run_cell", "source": f"{sweep.source}: cell {c.index} ({c.label()})",
             "base_dir": str(sweep.base_dir)} for c in sweep.cells]


# --- one cell ---------------------------------------------------------------------------------------------------

def run_cell(task: dict) -> dict:
    """One sweep cell on a worker (``camsim.distributed.run_task``): its config's ``camsim run`` into a scratch
    folder; the run folder's files, renders and timings."""
    import shutil

    from . import distributed, outdir, runner

    cfg = cfgmod.parse(task["data"], task["source"], {}, task["base_dir"])
    work = distributed.scratch_folder(task)
    try:
        try:
            result = runner.run(cfg, work / "run", progress=False, cache=distributed.render_store(task))
            renders, timings = result.renders, {**result.timings_s, "render_rays": result.render_rays}
        except outdir.RunFailed:  # a stage failed after the renders: the cell's folder says so (status.json)
            renders, timings = {}, {}
        files = {p.relative_to(work / "run").as_posix(): p.read_bytes()
                 for p in sorted((work / "run").rglob("*")) if p.is_file()}
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return {"files": files, "renders": renders, "timings": timings}
