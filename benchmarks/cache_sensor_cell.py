"""A sensor-only sweep cell from the render cache against the same cell rendered (issue 14: at least 20x).

The cell is a `camsim run` of the lab bench (scenes/lab_bench.yaml: path tracing in a room, lux meter) at 320x240,
4 views, 288 spp; the cached cell differs only in ISO, so every render (and the meter) comes from the cache and
only the sensor, the image pipeline, the files and the calibration run. A warm-up run (another seed) compiles the
kernels first, so the rendered cell is timed as a sweep worker would see it. Prints both times and the ratio.

    .venv/bin/python benchmarks/cache_sensor_cell.py
"""
from __future__ import annotations

import copy
import shutil
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def main() -> int:
    import yaml

    from camsim import cache, config, runner
    from camsim.sensor.noise_model import usable_cores

    base = yaml.safe_load((ROOT / "scenes" / "lab_bench.yaml").read_text())
    base["camera"].update(resolution=[320, 240], pixel_pitch_um=15.0)
    base["sensor"]["exposure_time_s"] /= 4  # 4x the pixel area
    base["views"]["generate"]["count"] = 4
    base["render"].update(spp=288)

    def cfg(seed, iso):
        data = copy.deepcopy(base)
        data["seed"], data["sensor"]["iso"] = seed, iso
        return config.parse(data, "lab_bench (benchmark)", {}, ROOT / "scenes")

    work = Path(tempfile.mkdtemp(prefix="camsim-bench-cache-"))
    try:
        store = cache.RenderStore(work / "cache", int(50e9))
        runner.run(cfg(1, 100), work / "warmup", progress=False)  # imports, kernels
        t0 = time.perf_counter()
        cold = runner.run(cfg(2, 100), work / "rendered", progress=False, cache=store)
        rendered = time.perf_counter() - t0
        t0 = time.perf_counter()
        warm = runner.run(cfg(2, 800), work / "cached", progress=False, cache=store)
        cached = time.perf_counter() - t0
    finally:
        shutil.rmtree(work, ignore_errors=True)
    print(f"lab bench cell, 320x240, 4 views, 288 spp, {usable_cores()} cores")
    print(f"rendered cell: {rendered:.2f} s ({cold.renders['misses']} renders made)")
    print(f"cached cell (ISO 800 instead of 100): {cached:.2f} s ({warm.renders['hits']} renders from the cache, "
          f"{warm.renders['misses']} made)")
    print(f"ratio: {rendered / cached:.1f}x (target >= 20x)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
