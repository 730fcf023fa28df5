"""``camsim sweep SWEEP.yaml --out DIR``: a base config, axes over config keys, one run per cell, one tidy table
(``camsim.sweep``, ``camsim.sweep_results``), run by the execution engine (``camsim.engine``: on Dask or serially,
resumable)."""
from __future__ import annotations

import argparse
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


def main(args) -> int:
    from .. import engine, limits, outdir, sweep_results
    from .. import sweep as sweep_mod

    t_start = time.perf_counter()
    engine.check_arguments(args)
    sweep = sweep_mod.load(args.sweep)
    out = outdir.check(args.out, sweep.inputs)
    limits.check_sweep_disk(sweep.source, sweep.cells, next(p for p in [out, *out.parents] if p.exists()))
    with engine.session(out, "sweep", args) as session:
        session.run(sweep_mod.tasks(sweep), f"sweep {sweep.name}", args.quiet)
        session.show_warnings()
        metrics = sweep_results.write(out, sweep, session)
    print(sweep_results.summary_line(sweep, session, metrics, out, time.perf_counter() - t_start))
    return 0
