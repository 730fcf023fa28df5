"""``camsim cache info`` and ``camsim cache clear``: the render cache's folder, entries, size and limit; remove its
entries (only files camsim wrote there: ``camsim.cache``)."""
from __future__ import annotations

import argparse

from ..outdir import path_argument


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--cache", type=path_argument, metavar="DIR",
                   help="the cache folder (default $CAMSIM_CACHE_DIR, else $XDG_CACHE_HOME/camsim or ~/.cache/camsim)")
    p.add_argument("--cache-max-gb", type=float, metavar="GB", help="the limit to report (as camsim run takes it)")


def main(args) -> int:
    from .. import cache

    store = cache.resolve(args.cache, max_gb=args.cache_max_gb) or cache.RenderStore(
        args.cache or cache.default_dir(), cache.default_max_bytes())
    if args.words == "cache clear":
        removed, freed = store.clear()
        print(f"render cache {store.root}: removed {removed} entr{'y' if removed == 1 else 'ies'} "
              f"({freed / 1e6:.1f} MB)")
        return 0
    data = cache.info(store.root, store.max_bytes)
    state = "" if data["exists"] else " (not created yet)"
    print(f"render cache {data['path']}{state}: {data['entries']} entr{'y' if data['entries'] == 1 else 'ies'}, "
          f"{data['bytes'] / 1e6:.1f} MB of {data['max_bytes'] / 1e9:g} GB")
    return 0
