"""What the render cache and the resume journal cost a cold run (issue 14: under 5 %).

The CI-size default scene (640x480, 20 views, 32 spp) run as `camsim run` does, with a fresh cache folder and the
journal each time, against the same run with neither (`--no-cache` and no journal: the code path before the
cache). Interleaved repeats, medians; prints both and the overhead.

    .venv/bin/python benchmarks/cache_overhead.py [REPEATS]
"""
from __future__ import annotations

import shutil
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))


def main(repeats: int = 3) -> int:
    from _timing import interleaved_medians
    from conftest import small_calibration_config

    from camsim import cache, config, runner
    from camsim.sensor.noise_model import usable_cores

    cfg = config.parse(small_calibration_config())
    work = Path(tempfile.mkdtemp(prefix="camsim-bench-overhead-"))
    try:
        runner.run(cfg, work / "warmup", progress=False)

        def plain(k):
            runner.run(cfg, work / f"plain{k}", progress=False)

        def cached(k):
            runner.run(cfg, work / f"cached{k}", progress=False, cache=cache.RenderStore(work / f"cache{k}", int(50e9)),
                       journal=True)

        t = interleaved_medians({"no cache": plain, "cold cache + journal": cached}, repeats)
        size = sum(p.stat().st_size for p in (work / "cache0").rglob("*") if p.is_file())
        # The time spent inside the cache's code itself (keys, lookups, encoding, writing, linking), summed over one
        # more cold run: a figure that machine load scales alike with the run's own time.
        from camsim import capture

        spent = [0.0]

        def timed(fn):
            def wrapper(*a, **kw):
                t0 = time.perf_counter()
                try:
                    return fn(*a, **kw)
                finally:
                    spent[0] += time.perf_counter() - t0
            return wrapper

        originals = (cache.Stores.get, cache.Stores.put, capture.Camera.render_key_of)
        cache.Stores.get, cache.Stores.put = timed(originals[0]), timed(originals[1])
        capture.Camera.render_key_of = timed(originals[2])
        t0 = time.perf_counter()
        try:
            cached("timed")
        finally:
            cache.Stores.get, cache.Stores.put, capture.Camera.render_key_of = originals
        total = time.perf_counter() - t0
    finally:
        shutil.rmtree(work, ignore_errors=True)
    print(f"CI-size default run (640x480, 20 views, 32 spp), {usable_cores()} cores, median of {repeats}")
    print(f"no cache: {t['no cache']:.2f} s; cold cache + resume journal: {t['cold cache + journal']:.2f} s "
          f"({size / 1e6:.0f} MB written to the cache, the journal hard-linked)")
    print(f"difference of the medians: {100 * (t['cold cache + journal'] / t['no cache'] - 1):+.1f} % (machine load "
          "varies between runs)")
    print(f"time inside the cache's code in a cold run: {spent[0]:.2f} s of {total:.2f} s = "
          f"{100 * spent[0] / total:.1f} % (target < 5 %)")
    return 0


if __name__ == "__main__":
    sys.exit(main(*(int(a) for a in sys.argv[1:])))
