"""``camsim sweep SWEEP.yaml --out DIR``: a base config, axes over config keys, one run per cell, one tidy table
(``camsim.sweep``), run by the execution engine (``camsim.engine``: on Dask or serially, resumable)."""
from __future__ import annotations

import argparse
import json
import os
import shutil
import time
from pathlib import Path

from ..outdir import path_argument


def add_arguments(p: argparse.ArgumentParser) -> None:
    from ..engine import add_arguments as engine_arguments

    p.add_argument("sweep", type=Path, help="sweep file (YAML), e.g. scenes/sweeps/views_fnumber.yaml")
    p.add_argument("--out", type=path_argument, required=True,
                   help="output folder: results.csv, results.parquet, sweep.json, timings.csv, plot.png, "
                        "cells/cell_NNNN/ (each a camsim run folder); it appears when the sweep is done")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    engine_arguments(p, "cells")


def _link_tree(src: Path, dst: Path) -> None:
    def link(a, b):
        try:
            os.link(a, b)
        except OSError:
            shutil.copy2(a, b)

    shutil.copytree(src, dst, copy_function=link)


def main(args) -> int:
    from .. import engine, limits, outdir
    from .. import sweep as sweep_mod
    from ..log import warn

    t_start = time.perf_counter()
    engine.check_arguments(args)
    sweep = sweep_mod.load(args.sweep)
    out = outdir.check(args.out, sweep.inputs)
    limits.check_sweep_disk(sweep.source, sweep.cells, next(p for p in [out, *out.parents] if p.exists()))
    tasks = [{"index": c.index, "name": c.name, "key": c.key, "group": c.group, "data": c.data,
              "fn": "camsim.sweep:run_cell", "source": f"{sweep.source}: cell {c.index} ({c.label()})",
              "base_dir": str(sweep.base_dir)} for c in sweep.cells]
    with engine.session(out, "sweep", args) as session:
        session.run(tasks, f"sweep {sweep.name}", args.quiet)
        session.show_warnings()
        metrics = [sweep_mod.metrics_of(session.files(c.name), sweep.metrics) for c in sweep.cells]
        columns, rows = sweep_mod.table(sweep, metrics)
        with outdir.staged(out, "sweep", sweep.inputs) as staging:
            (staging / "cells").mkdir()
            for c in sweep.cells:
                _link_tree(session.folder(c.name), staging / "cells" / c.name)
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
            t_rows = [[c.name, c.config_hash, *(session.records.get(c.name, {}).get(k) for k in keys)]
                      for c in sweep.cells]
            (staging / "timings.csv").write_bytes(sweep_mod.csv_bytes(["cell", "config_hash", *keys], t_rows))
    wall = time.perf_counter() - t_start
    failed = sum(1 for m in metrics if m.get("status") != "ok")
    done = session.resumed
    print(f"camsim sweep '{sweep.name}': {len(sweep.cells)} cells"
          + (f" ({done} from the interrupted sweep)" if done else "")
          + (f", {failed} failed (status column)" if failed else "")
          + f", renders: {session.made} made, {session.reused} reused -> {out}/ (results.csv, results.parquet"
          + (", plot.png" if sweep.plot else "") + f"); wall time {wall:.1f} s")
    return 0
