"""``camsim run CONFIG --out DIR``: render every view, simulate the sensor, write the images, calibrate and compare
with the ground truth (``camsim.runner``)."""
from __future__ import annotations

import argparse
from pathlib import Path

from ..outdir import path_argument


def add_arguments(p: argparse.ArgumentParser) -> None:
    from .. import cache

    p.add_argument("config", type=Path, help="scene config (YAML), e.g. scenes/calibration_checkerboard.yaml")
    p.add_argument("--out", type=path_argument, required=True,
                   help="output folder (replaced only when it holds an earlier camsim output; it appears when the "
                        "run is done)")
    p.add_argument("--seed", type=int, help="override the config's seed")
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    p.add_argument("--preview", action="store_true",
                   help="a first look in seconds: render.quality: draft (4 spp, one pass, no noise budget), every "
                        "output marked draft")
    cache.add_arguments(p)
    p.add_argument("--resume", action="store_true",
                   help="continue an interrupted run of the same --out: the renders it finished are kept beside "
                        "--out (.NAME.camsim-resume) and not made again; the outputs are byte-identical to an "
                        "uninterrupted run")


def main(args) -> int:
    from .. import config
    from ..cache import of_arguments
    from ..report import renders_line, run_summary
    from ..runner import run
    from ..studies import check_study

    cfg = config.load(args.config, draft=args.preview)
    check_study(cfg)  # a study block the run ignores is still checked, as validate does
    if args.seed is not None:
        cfg = config.with_seed(cfg, args.seed)
    cache = of_arguments(args)
    if cfg.rig is not None:
        from .. import rig

        print(rig.run(cfg, args.out, progress=not args.quiet, config_path=args.config, cache=cache, journal=True,
                      resume=args.resume).summary)
        return 0
    result = run(cfg, args.out, progress=not args.quiet, config_path=args.config, cache=cache, journal=True,
                 resume=args.resume)
    print(run_summary(cfg, result))
    print(renders_line(result.renders, cache))
    return 0
