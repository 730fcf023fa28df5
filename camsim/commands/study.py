"""``camsim study dof | exposure | dolly CONFIG [--out DIR]``: one scene swept over camera settings
(``camsim.studies``: each study renders once where it can and writes its table, plots, contact sheet and summary),
its cells run by the execution engine (``camsim.engine``: on Dask or serially, resumable)."""
from __future__ import annotations

import argparse
import importlib


def add_arguments(p: argparse.ArgumentParser) -> None:
    from ..studies import common

    common.add_engine_arguments(p)


def main(args) -> int:
    from ..studies import STUDIES

    study = importlib.import_module(STUDIES[args.words.split()[-1]])
    for line in study.run(args):
        print(line)
    return 0
