"""``camsim calibrate coverage CONFIG --trials N --out DIR``: Monte Carlo check of the calibration's reported
uncertainty over N independent noise realisations of the config's views (``camsim.coverage_run``: what the trials
share and what they do not). Writes coverage.json, coverage.txt and coverage.png."""
from __future__ import annotations

import argparse
from pathlib import Path

from ..outdir import path_argument


def _trials(text: str) -> int:
    try:
        n = int(text)
    except ValueError:
        n = 0
    if not 2 <= n <= 100000:
        raise argparse.ArgumentTypeError(f"must be a whole number of trials, 2..100000; got {text!r}")
    return n


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("config", type=Path, help="calibration scene config, e.g. scenes/calibration_checkerboard.yaml")
    p.add_argument("--trials", type=_trials, default=50, help="independent noise realisations (default 50)")
    p.add_argument("--out", type=path_argument, required=True,
                   help="output folder (replaced only when it holds an earlier camsim output)")
    p.add_argument("--seed", type=int, help="override the config's seed")
    p.add_argument("--shared-render", action="store_true",
                   help="render once and draw only the sensor noise anew per trial (fast, but the render's Monte "
                        "Carlo noise at the board's edges is then shared: the spread is understated)")
    p.add_argument("--new-poses", action="store_true",
                   help="every trial with views generated anew (its own seed): the corner detector's error that "
                        "depends on where corners fall on the pixel grid is then drawn anew too, as over real "
                        "calibrations, instead of repeating with the poses (needs views.generate)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def main(args) -> int:
    from .. import coverage_run
    from .. import config as cfgmod
    from .. import outdir

    cfg = cfgmod.load(args.config, args.seed)
    out = outdir.check(args.out, [args.config])
    if args.new_poses and args.shared_render:
        raise ValueError("--new-poses and --shared-render exclude each other (new poses need new renders)")
    result = coverage_run.run_trials(cfg, args.trials, rerender=not args.shared_render, progress=not args.quiet,
                                     new_poses=args.new_poses)
    text = coverage_run.summary_text(result)
    with outdir.staged(out, "calibrate coverage", [args.config]) as staging:
        coverage_run.write(staging, cfg, result, text)
    print(text)
    print(f"results written to {out}/")
    return 0
