"""Shared by the benchmarks: the median time of each of several calls, run in turn."""
from __future__ import annotations

import statistics
import time


def interleaved_medians(calls: dict, repeats: int) -> dict[str, float]:
    """{name: median seconds} of ``calls`` ({name: function of the repeat index}), each run once per repeat in
    turn, so drifting machine load hits all of them alike."""
    times = {name: [] for name in calls}
    for k in range(repeats):
        for name, call in calls.items():
            t0 = time.perf_counter()
            call(k)
            times[name].append(time.perf_counter() - t0)
    return {name: statistics.median(ts) for name, ts in times.items()}
