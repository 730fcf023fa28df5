"""``camsim validate CONFIG``: everything a run checks before it renders (camsim.assemble: the schema, the lens,
the sensor, the views, the board in view, exposure that clips, memory), and a study block when there is one;
warnings on stderr, exit status 2 at the first problem."""
from __future__ import annotations

import argparse
from pathlib import Path


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("config", type=Path, help="scene or study config (YAML)")


def main(args) -> int:
    from .. import assemble, config
    from ..log import warn
    from ..studies import check_study

    cfg = config.load(args.config)
    study = check_study(cfg)
    asm = assemble.assemble(cfg)
    warn(asm.warnings)
    w, h = cfg.camera.resolution
    print(f"{args.config}: valid ({len(cfg.targets)} target(s), {len(asm.views)} view(s), {w}x{h} px"
          + (f", study {study}" if study else "") + ")")
    return 0
