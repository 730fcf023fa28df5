"""``camsim dataset SOURCE --format kalibr|mrcal|colmap|opencv --out DIR``: a calibration run's views as the
input another calibrator reads (camsim.dataset), with the truth beside them for ``camsim score``. SOURCE is a run
folder, or a config, which is run first (into DIR/run)."""
from __future__ import annotations

import argparse
from pathlib import Path

from ..outdir import path_argument


FRAME_PERIOD_S = 0.1   # camsim.dataset.FRAME_PERIOD_S (not imported here: --help stays light)


def _period(text: str) -> float:
    import math

    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and 1e-6 <= value <= 3600):
        raise argparse.ArgumentTypeError(f"must be a time in seconds, 1e-6..3600; got {text!r}")
    return value


def add_arguments(p: argparse.ArgumentParser) -> None:
    from ..dataset import FORMATS

    p.add_argument("source", help="a calibration run's folder, or a config to run first")
    p.add_argument("--format", required=True, choices=FORMATS, help="the tool the dataset is for")
    p.add_argument("--out", required=True, type=path_argument, help="the dataset's folder")
    p.add_argument("--frame-period-s", type=_period, default=None,
                   help="kalibr: the time from one view's start to the next's, seconds (default "
                        f"{FRAME_PERIOD_S}); the stamps are each frame's first-row mid-exposure")


def main(args) -> int:
    from .. import api, dataset, outdir

    if args.frame_period_s is not None and args.format != "kalibr":
        raise ValueError(f"--frame-period-s is for --format kalibr (its stamps); not {args.format}")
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
        written = dataset.write(run, args.format, staging, args.frame_period_s or dataset.FRAME_PERIOD_S)
    print(f"camsim dataset ({args.format}): {', '.join(written)} and truth/ -> {out}/")
    return 0
