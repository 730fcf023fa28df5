"""``camsim dataset SOURCE --format kalibr|mrcal|colmap|opencv --out DIR``: a calibration run's views as the
input another calibrator reads (camsim.dataset), with the truth beside them for ``camsim score``. SOURCE is a run
folder, or a config, which is run first (into DIR/run)."""
from __future__ import annotations

import argparse
from pathlib import Path

from ..outdir import path_argument


def add_arguments(p: argparse.ArgumentParser) -> None:
    from ..dataset import FORMATS

    p.add_argument("source", help="a calibration run's folder, or a config to run first")
    p.add_argument("--format", required=True, choices=FORMATS, help="the tool the dataset is for")
    p.add_argument("--out", required=True, type=path_argument, help="the dataset's folder")


def main(args) -> int:
    from .. import api, dataset, outdir

    source = Path(args.source)
    inputs = [source]
    out = outdir.check(args.out, inputs)
    run = source
    if source.is_file():   # a config: its run goes inside the dataset
        api.load(source)   # the config's own errors first, before anything renders
    with outdir.staged(out, "dataset", inputs) as staging:
        if source.is_file():
            run = staging / "run"
            api.run(source, run, progress=True)
        written = dataset.write(run, args.format, staging)
    print(f"camsim dataset ({args.format}): {', '.join(written)} and truth/ -> {out}/")
    return 0
