"""Sweep throughput on 1 and 2 Dask worker processes of an embedded LocalCluster (issue 14: at least 1.7x on 2
cores).

Cells (seeds) of a small calibration run (320x240, 6 views, 32 spp), no render cache. Each cluster is started
and every worker initialised (Mitsuba variant, plugin, kernels: one warm-up cell per worker) before the clock
starts; batches run on the three clusters in turn. Two baselines: one worker with one Dr.Jit thread (process
scaling), and one worker with both cores' Dr.Jit threads (what a single process gets from the machine).

    .venv/bin/python benchmarks/sweep_workers.py [CELLS_PER_BATCH [ROUNDS]]
"""
from __future__ import annotations

import hashlib
import shutil
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))


def tasks(n: int, scratch: Path, offset: int = 0) -> list[dict]:
    from conftest import ci_sized_config

    from camsim import config

    out = []
    for i in range(n):
        data = ci_sized_config("calibration_checkerboard.yaml", **{
            "camera.resolution": [320, 240], "camera.pixel_pitch_um": 15.0, "views.generate.count": 6,
            "seed": 100 + offset + i, "output.dng": False, "render.spp": 32})
        data["sensor"]["exposure_time_s"] /= 4
        cfg = config.parse(data)
        out.append({"index": i, "name": f"cell_{offset + i:04d}", "data": data, "source": "bench", "base_dir": ".",
                    "key": hashlib.sha256(config.resolved_yaml(cfg).encode()).hexdigest(),
                    "fn": "camsim.sweep:run_cell",
                    "group": f"g{offset + i}", "cache": None, "scratch": str(scratch)})
    return out


def main(n: int = 4, rounds: int = 3) -> int:
    """``rounds`` rounds; in each, a batch of ``n`` cells on each cluster in turn (all three clusters stay up, the
    idle ones costing no CPU), so drifting machine load hits every configuration alike; medians per batch."""
    import statistics

    from camsim import distributed
    from camsim.sensor.noise_model import usable_cores

    work = Path(tempfile.mkdtemp(prefix="camsim-bench-workers-"))
    configs = {"1 worker x 1 Dr.Jit thread": (1, 1), "1 worker x 2 Dr.Jit threads": (1, 2),
               "2 workers x 1 Dr.Jit thread": (2, 1)}
    clusters, times = {}, {k: [] for k in configs}
    try:
        for name, (workers, threads) in configs.items():
            clusters[name] = distributed.local_cluster(workers, work / f"dask{workers}-{threads}", threads=threads)
            list(clusters[name].map(tasks(workers, work / "scratch", offset=1000)))  # warm-up: one cell per worker
        for r in range(rounds):
            for name, ex in clusters.items():
                t0 = time.perf_counter()
                results = list(ex.map(tasks(n, work / "scratch", offset=10 * r)))
                times[name].append(time.perf_counter() - t0)
                assert len(results) == n
    finally:
        for ex in clusters.values():
            ex.close()
        shutil.rmtree(work, ignore_errors=True)
    med = {k: statistics.median(v) for k, v in times.items()}
    print(f"batches of {n} cells (320x240, 6 views, 32 spp, calibrated), {rounds} rounds interleaved, "
          f"{usable_cores()} cores; median seconds per batch")
    for k, v in med.items():
        print(f"{k}: {v:.1f} s ({n / v:.2f} cells/s)")
    one, one2, two = med["1 worker x 1 Dr.Jit thread"], med["1 worker x 2 Dr.Jit threads"], \
        med["2 workers x 1 Dr.Jit thread"]
    print(f"ratio 2 workers / 1 worker (1 thread each): {one / two:.2f}x (target >= 1.7x)")
    print(f"ratio 2 workers / 1 worker with 2 threads: {one2 / two:.2f}x")
    return 0


if __name__ == "__main__":
    sys.exit(main(*(int(a) for a in sys.argv[1:])))
