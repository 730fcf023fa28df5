"""``camsim calibrate colour SOURCE``: colour calibration from a ColorChecker image: a run folder of
``scenes/colorchecker.yaml`` or a photo (camera raw, or linear 16-bit TIFF/PNG); the work is ``camsim.colour_run``."""
from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from camsim.sensor.demosaic import METHODS
from ..colour_run import CHARTS
from ..outdir import path_argument


def _corners(text):
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        values = []
    if len(values) != 8 or not np.all(np.isfinite(values)):
        raise argparse.ArgumentTypeError("must be 8 finite numbers x,y of the patch area's top-left, top-right, "
                                         f"bottom-right, bottom-left corners (pixels); got {text!r}")
    return np.array(values).reshape(4, 2)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("source", type=Path, help="run folder, camera raw file, or linear 16-bit TIFF/PNG")
    p.add_argument("--view", default=None, help="view of a run (default: the first)")
    p.add_argument("--detect", action="store_true", help="find the chart with OpenCV's MCC detector (photos)")
    p.add_argument("--corners", type=_corners, help="x,y x4: outer corners of the patch area (photos)")
    p.add_argument("--chart", default="BabelColor Average", choices=CHARTS, metavar="CHART",
                   help=f"reference chromaticities (colour-science): {', '.join(CHARTS)}")
    p.add_argument("--white-balance", choices=("as_shot", "chart"), default="as_shot",
                   help="as_shot: the file's / illuminant's white; chart: the chart's neutral patches")
    p.add_argument("--demosaic", default="menon2007", choices=sorted(METHODS), metavar="METHOD",
                   help=f"demosaicing method for raw input: {', '.join(sorted(METHODS))}")
    p.add_argument("--shading", choices=("cos4", "none"), default=None,
                   help="lens-shading correction before averaging: cos4 from the run's true K (default for runs), "
                        "none (default for photos)")
    p.add_argument("--no-demosaic-study", action="store_true", help="skip the demosaic comparison of a run")
    p.add_argument("--out", type=path_argument, help="output folder (default RUN/calibration/colour or ./colour; "
                                                     "replaced only when it holds an earlier camsim output)")
    p.add_argument("--quiet", action="store_true")


def main(args) -> int:
    from .. import colour_run, outdir

    source = args.source
    if not source.exists():
        raise FileNotFoundError(f"{source}: no such file or folder")
    if source.is_dir():
        chart = colour_run.open_run(source, args.view, args.out, args.demosaic, args.shading,
                                    not args.no_demosaic_study, not args.quiet)
    else:
        chart = colour_run.open_photo(source, args.out, args.demosaic, args.corners, args.detect, args.shading)
    fit = colour_run.fit(chart, args.chart, args.white_balance)
    with outdir.staged(chart.out_dir, "calibrate colour", chart.inputs) as staging:
        colour_run.write(staging, chart, fit)
    print(colour_run.summary_text(chart, fit))
    print(f"results written to {chart.out_dir}/")
    return 0
