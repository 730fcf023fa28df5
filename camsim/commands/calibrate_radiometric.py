"""``camsim calibrate radiometric CONFIG --out DIR``: EMVA 1288 (Release 4.0) characterisation of the simulated
sensor from a rendered flat field, compared with the configured truth (``camsim.radiometric_run``)."""
from __future__ import annotations

import argparse
from pathlib import Path

from ..outdir import path_argument


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("config", type=Path, help="flat-field scene, e.g. scenes/flat_field.yaml")
    parser.add_argument("--out", type=path_argument, required=True,
                        help="output folder (replaced only when it holds an earlier camsim output)")
    parser.add_argument("--seed", type=int, help="override the config's seed")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")


def main(args) -> int:
    from .. import config as cfgmod
    from .. import outdir, radiometric_run

    cfg = cfgmod.load(args.config, args.seed)
    out = outdir.check(args.out, [args.config])
    record = radiometric_run.characterise(cfg, progress=not args.quiet)
    text = radiometric_run.report_text(record)
    with outdir.staged(out, "calibrate radiometric", [args.config]) as staging:
        radiometric_run.write(staging, cfg, record, text)
    print(text)
    print(f"results written to {out}/")
    return 0
