"""Which calibrator is right, which is honest about its error, and where each breaks (camsim.calibrator_bench).

Every hard case (calibrator_bench.CASES) rendered by camsim at each seed (its own poses, render and noise; the
renders go through the render cache, so a second run of the benchmark renders nothing), calibrated by camsim,
OpenCV (default and rational), OpenCV's fisheye module and mrcal from the same detected corners, scored by
``camsim score``. Writes results.json (every seed), results.csv, table.md and calibrators.png into --out.

Usage: python benchmarks/calibrators.py --out DIR [--size full|ci] [--seeds 6] [--cases a,b] [--mrcal-python P]
                                        [--cache DIR] [--cache-max-gb 12]
mrcal runs under --mrcal-python (default .venv-mrcal/bin/python, which ``./setup.sh --mrcal`` makes where a
Python 3.12+ is found); without one its column says so.
"""
from __future__ import annotations

import argparse
import csv
import io
import os
import signal
import sys
import time
from pathlib import Path

import yaml
from tqdm import tqdm

from camsim import calibrator_bench as bench
from camsim import outdir
from camsim.calibrate.camera_model import json_text

ROOT = Path(__file__).resolve().parents[1]


def _cases(text: str) -> list[str]:
    names = [n for n in text.split(",") if n]
    bad = [n for n in names if n not in bench.CASES]
    if bad or not names:
        raise argparse.ArgumentTypeError(f"unknown case {', '.join(bad) or text!r}; the cases: "
                                         f"{', '.join(bench.CASES)}")
    return names


def _csv(rows: list[dict]) -> str:
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(["case", "seed", "calibrator", "model", "rms_px", "worst_corner_px", "parameter", "error",
                     "std", "z", "error_message"])
    for r in rows:
        params = r.get("parameters") or {"": {"error": "", "std": "", "z": ""}}
        for name, p in params.items():
            writer.writerow([r["case"], r["seed"], r["calibrator"], r.get("model", ""), r.get("rms_px", ""),
                             r.get("worst_corner_px", ""), name, p["error"], p["std"], p["z"], r["error"]])
    return buf.getvalue()


class _Stopped(BaseException):
    pass


def _stop(signum, frame):
    bench.STOPPED.append(signum)
    raise _Stopped


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", type=Path, required=True, help="output folder (replaced only when it holds an earlier "
                                                            "output of this benchmark)")
    p.add_argument("--size", choices=sorted(bench.SIZES), default="full", help="full: 640x480, up to 20 views, "
                   "32 spp; ci: 640x480, up to 8 views, 32 spp")
    p.add_argument("--seeds", type=int, default=6, help="seeds per case (each its own poses, render and noise)")
    p.add_argument("--cases", type=_cases, default=list(bench.CASES), help="comma-separated cases (default all)")
    p.add_argument("--scene", type=Path, default=ROOT / "scenes" / "calibration_checkerboard.yaml")
    p.add_argument("--mrcal-python", default=str(ROOT / ".venv-mrcal" / "bin" / "python"))
    p.add_argument("--cache", help="render cache folder (default $CAMSIM_CACHE_DIR, else camsim's default)")
    p.add_argument("--cache-max-gb", type=float, default=12.0, help="the render cache's size limit while this runs "
                   "(default 12: the full suite's renders take about 5 GB, camsim's default limit)")
    args = p.parse_args(argv)
    if args.cache:
        os.environ["CAMSIM_CACHE_DIR"] = args.cache
    if not 0.1 <= args.cache_max_gb <= 1e4:
        p.error(f"--cache-max-gb must be 0.1..10000; got {args.cache_max_gb}")
    os.environ["CAMSIM_CACHE_MAX_GB"] = repr(args.cache_max_gb)
    if not 1 <= args.seeds <= 100:
        p.error(f"--seeds must be 1..100; got {args.seeds}")
    for signum in outdir.SIGNALS:   # the staging folder goes, nothing half-written stays
        signal.signal(signum, _stop)
    try:
        base = yaml.safe_load(args.scene.read_text(encoding="utf-8"))
        return _run(args, base)
    except BaseException as exc:   # a signal (however it surfaced) or bad input: one line, no traceback
        if bench.STOPPED:
            signum = bench.STOPPED[0]
            print(f"calibrators.py: interrupted by {signal.Signals(signum).name}; nothing written", file=sys.stderr)
            return 128 + signum
        if not isinstance(exc, (OSError, ValueError, KeyError, TypeError, yaml.YAMLError)):
            raise
        print(f"calibrators.py: {str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__}",
              file=sys.stderr)
        return 2


def _run(args, base: dict) -> int:
    python = args.mrcal_python if Path(args.mrcal_python).exists() else None
    mrcal, why = bench.mrcal_python(python)
    if mrcal is None:
        print(f"mrcal: {why}", file=sys.stderr)
    t0 = time.perf_counter()
    rows = []
    jobs = [(case, seed) for case in args.cases for seed in range(1, args.seeds + 1)]
    with outdir.staged(args.out, "calibrator benchmark", [args.scene]) as staging:
        for case, seed in tqdm(jobs, desc="calibrator benchmark", unit="run", file=sys.stderr):
            rows += bench.run_case_seed(base, case, seed, args.size, staging / "work" / f"{case}_{seed}", mrcal)
        (staging / "work").rmdir()
        summaries, pooled = bench.aggregate(rows), bench.pooled_coverage(rows)
        unavailable = {} if mrcal else {"mrcal": why}
        table = bench.table_markdown(summaries, pooled, unavailable)
        doc = {"size": args.size, "seeds": args.seeds, "cases": {c: bench.CASES[c].what for c in args.cases},
               "mrcal": mrcal and "available" or why, "seconds": time.perf_counter() - t0, "summaries": summaries,
               "pooled_coverage": pooled, "rows": rows}
        (staging / "results.json").write_text(json_text(doc), encoding="utf-8")
        (staging / "results.csv").write_text(_csv(rows), encoding="utf-8")
        (staging / "table.md").write_text(table + "\n", encoding="utf-8")
        bench.plot(summaries, pooled, staging / "calibrators.png")
    print(table)
    print(f"{len(jobs)} runs in {time.perf_counter() - t0:.0f} s; results in {args.out}/")
    return 0


if __name__ == "__main__":
    sys.exit(main())
