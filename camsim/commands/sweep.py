"""``camsim sweep SWEEP.yaml --out DIR``: a base config, axes over config keys, one run per cell, one tidy table
(``camsim.sweep``), on Dask or serially (``camsim.distributed``), resumable (``camsim.resume``)."""
from __future__ import annotations

import argparse
import contextlib
import hashlib
import json
import os
import shutil
import sys
import time
from pathlib import Path

from ..outdir import path_argument
from .run import add_cache_arguments, cache_of


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("sweep", type=Path, help="sweep file (YAML), e.g. scenes/sweeps/views_fnumber.yaml")
    p.add_argument("--out", type=path_argument, required=True,
                   help="output folder: results.csv, results.parquet, sweep.json, timings.csv, plot.png, "
                        "cells/cell_NNNN/ (each a camsim run folder); it appears when the sweep is done")
    p.add_argument("--resume", action="store_true",
                   help="continue an interrupted sweep of the same --out: its finished cells are kept beside "
                        "--out (.NAME.camsim-resume) and not run again")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--scheduler", metavar="ADDRESS",
                       help="run the cells on an existing Dask cluster (tcp://HOST:8786)")
    where.add_argument("--workers", type=int, metavar="N",
                       help="worker processes of the embedded Dask LocalCluster (default: one per usable core)")
    where.add_argument("--serial", action="store_true", help="run the cells one after another in this process")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    add_cache_arguments(p)


class _Folder:
    """A run folder's files by relative path (what ``sweep.metrics_of`` reads)."""

    def __init__(self, root: Path):
        self.root = root

    def get(self, name):
        try:
            return (self.root / name).read_bytes()
        except OSError:
            return None


def _finished(folder: Path, config_hash: str) -> bool:
    try:
        resolved = (folder / "config.resolved.yaml").read_bytes()
    except OSError:
        return False
    return (folder / "status.json").is_file() and (folder / ".camsim.json").is_file() and \
        hashlib.sha256(resolved).hexdigest() == config_hash


def _write_cell(cells_dir: Path, name: str, files: dict) -> None:
    """The cell's files into ``cells_dir/name`` in one rename."""
    tmp = cells_dir / f".{name}.tmp-{os.getpid()}"
    shutil.rmtree(tmp, ignore_errors=True)
    for rel, data in files.items():
        path = tmp / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(data)
    tmp.mkdir(exist_ok=True)
    final = cells_dir / name
    if final.exists():
        shutil.rmtree(final)  # an unfinished or other config's cell of an earlier sweep, inside the journal
    os.rename(tmp, final)


def _link_tree(src: Path, dst: Path) -> None:
    def link(a, b):
        try:
            os.link(a, b)
        except OSError:
            shutil.copy2(a, b)

    shutil.copytree(src, dst, copy_function=link)


def main(args) -> int:
    from tqdm import tqdm

    from .. import distributed, outdir, resume
    from .. import sweep as sweep_mod
    from ..log import warn

    t_start = time.perf_counter()
    sweep = sweep_mod.load(args.sweep)
    cache = cache_of(args)
    if args.workers is not None and not 1 <= args.workers <= 4096:
        raise ValueError(f"--workers must be 1-4096; got {args.workers}")
    out = outdir.check(args.out, sweep.inputs)
    journal, _ = resume.open_journal(out, "sweep", args.resume)
    cells_dir = journal / "cells"
    done = {c.index for c in sweep.cells if _finished(cells_dir / c.name, c.config_hash)}
    todo = [c for c in sweep.cells if c.index not in done]
    records: dict[int, dict] = {}
    for c in sweep.cells:
        if c.index in done:
            with contextlib.suppress(OSError, ValueError):
                records[c.index] = {**json.loads((journal / "timings" / f"{c.name}.json").read_text()),
                                    "resumed": True}
    made = reused = 0
    warnings: list[str] = []
    remote = distributed.connect(args.scheduler) if args.scheduler and todo else None  # before writing anything
    with resume.kept_on_failure(journal, lambda: len(_done_cells(cells_dir)) and
                                f"{len(_done_cells(cells_dir))} finished cells"):
        if todo:
            journal.mkdir(parents=True, exist_ok=True)
            if not (journal / resume.MARKER).exists():
                (journal / resume.MARKER).write_text(resume.marker_text("sweep"), encoding="utf-8")
            for sub in ("cells", "timings"):
                (journal / sub).mkdir(exist_ok=True)
            shutil.rmtree(journal / "scratch", ignore_errors=True)  # runs of killed cells
            runner = distributed.executor(remote, args.serial, args.workers, len(todo), journal / "dask")
            print(f"camsim: sweep '{sweep.name}': {len(todo)} of {len(sweep.cells)} cells to run"
                  + (f" ({len(done)} finished earlier)" if done else "") + f", {runner.description}",
                  file=sys.stderr)
            bar = tqdm(total=len(sweep.cells), initial=len(done), desc=f"sweep {sweep.name}", unit="cell",
                       disable=True if args.quiet else None, file=sys.stderr)
            tasks = [{"index": c.index, "name": c.name, "config_hash": c.config_hash, "group": c.group, "data": c.data,
                      "source": f"{sweep.source}: cell {c.index} ({c.label()})", "base_dir": str(sweep.base_dir),
                      "cache": str(cache.root) if cache is not None else None,
                      "cache_max_bytes": cache.max_bytes if cache is not None else None,
                      "scratch": str(journal / "scratch"), "variant": "auto"} for c in todo]
            try:
                for result in runner.map(tasks):
                    cell = sweep.cells[result["index"]]
                    _write_cell(cells_dir, cell.name, result["files"])
                    record = {"worker": result["worker"], "seconds": result["seconds"], **result["timings"],
                              "renders_made": result["renders"].get("misses", 0),
                              "renders_reused": result["renders"].get("hits", 0)}
                    (journal / "timings" / f"{cell.name}.json").write_text(json.dumps(record))
                    records[cell.index] = record
                    made += record["renders_made"]
                    reused += record["renders_reused"]
                    warnings += [f"{cell.name}: {w}" for w in result["warnings"]]
                    bar.set_postfix_str(f"renders: {made} made, {reused} cached", refresh=False)
                    bar.update()
            finally:
                bar.close()
                runner.close()
        _shown(warnings, warn)
        metrics = [sweep_mod.metrics_of(_Folder(cells_dir / c.name), sweep.metrics) for c in sweep.cells]
        columns, rows = sweep_mod.table(sweep, metrics)
        with outdir.staged(out, "sweep", sweep.inputs) as staging:
            (staging / "cells").mkdir()
            for c in sweep.cells:
                _link_tree(cells_dir / c.name, staging / "cells" / c.name)
            (staging / "results.csv").write_bytes(sweep_mod.csv_bytes(columns, rows))
            (staging / "results.parquet").write_bytes(sweep_mod.parquet_bytes(columns, rows))
            (staging / "sweep.json").write_text(json.dumps(sweep_mod.sweep_record(sweep), indent=1) + "\n")
            png = sweep_mod.plot_png(sweep, columns, rows)
            if png is not None:
                (staging / "plot.png").write_bytes(png)
            elif sweep.plot:
                warn([f"{sweep.source}: plot.y: no cell has the metric {sweep.plot['y']!r} (columns: "
                      f"{', '.join(columns[2 + len(sweep.axes):])}); no plot.png"])
            keys = ["worker", "seconds", "render_s", "sensor_s", "calibrate_s", "total_s", "renders_made",
                    "renders_reused", "resumed"]
            t_rows = [[c.name, c.config_hash, *(records.get(c.index, {}).get(k) for k in keys)] for c in sweep.cells]
            (staging / "timings.csv").write_bytes(sweep_mod.csv_bytes(["cell", "config_hash", *keys], t_rows))
    resume.discard(out)
    wall = time.perf_counter() - t_start
    failed = sum(1 for m in metrics if m.get("status") != "ok")
    print(f"camsim sweep '{sweep.name}': {len(sweep.cells)} cells"
          + (f" ({len(done)} from the interrupted sweep)" if done else "")
          + (f", {failed} failed (status column)" if failed else "")
          + f", renders: {made} made, {reused} reused -> {out}/ (results.csv, results.parquet"
          + (", plot.png" if sweep.plot else "") + f"); wall time {wall:.1f} s")
    return 0


def _done_cells(cells_dir: Path) -> list[Path]:
    with contextlib.suppress(OSError):
        return [p for p in cells_dir.iterdir() if p.is_dir() and not p.name.startswith(".")]
    return []


def _shown(warnings: list[str], warn) -> None:
    """The cells' warnings, each text once with the cells that gave it (at most 5 texts)."""
    by_text: dict[str, list[str]] = {}
    for w in sorted(warnings, key=lambda w: w.split(": ", 1)[0]):  # cell order, not the order cells finished
        cell, text = w.split(": ", 1)
        by_text.setdefault(text, []).append(cell)
    lines = [f"{', '.join(cells[:3])}{f' and {len(cells) - 3} more cells' if len(cells) > 3 else ''}: {text}"
             for text, cells in by_text.items()]
    warn(lines[:5])
    if len(lines) > 5:
        warn([f"and {len(lines) - 5} other warnings from the cells' runs"])
