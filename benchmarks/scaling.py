"""How the main job's cost grows: stage times against pixels, samples per pixel and views (3 sizes each, x4 or x2
apart), with the fitted exponents.

The default scene, one stage at a time in this process (serially, so the stages do not share the cores): the
render (``Camera.capture``: both noise-budget passes and their statistics), the sensor stage (``camsim.runner``'s
per-view expose, develop, write and corner detection into a temporary folder), the detection alone (the part of
the sensor stage calibration needs, timed again on its own) and the calibration solve. Each
configuration is rendered once before timing, so kernel compilation (a per-configuration fixed cost, printed)
stays out. Fixed costs that remain: per view, building the sensor and reading the film back (independent of spp)
and per run the solve's setup; they are estimated as the intercept f of the least-squares line t = f + b n
through the three points, and the exponent k is the slope of log(t - f) against log n (raw: of log t).
Linear cost gives k = 1.

    python benchmarks/scaling.py [--views 8]
"""
from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))


def stage_times(overrides: dict) -> dict:
    """{stage: seconds} for the default scene with ``overrides``; 'first' is the warm-up render (kernel compilation
    and one view), not counted in 'render'."""
    from camsim import assemble, capture, seeds
    from camsim import config as cfgmod
    from camsim import runner as run_mod
    from camsim.calibrate import pipeline
    from camsim.calibrate.detect import detect_checkerboard
    from camsim.calibrate.images import load_gray
    from conftest import with_overrides
    import yaml

    cfg = cfgmod.parse(with_overrides(yaml.safe_load((ROOT / "scenes" / "calibration_checkerboard.yaml")
                                                     .read_text()), overrides))
    asm = assemble.assemble(cfg)
    camera = capture.Camera.create(asm)
    lens, views = asm.lens, asm.views
    t0 = time.perf_counter()
    camera.capture(lens, views[0].R, views[0].t, 12345)
    times = {"first": time.perf_counter() - t0}
    t0 = time.perf_counter()
    films = [camera.capture(lens, v.R, v.t, seeds.render_seed(cfg.seed, i), label=v.name)
             for i, v in enumerate(views)]
    times["render"] = time.perf_counter() - t0
    with tempfile.TemporaryDirectory() as tmp:
        staging = Path(tmp)
        for sub in ("render", "raw", "images", "images/gray"):
            (staging / sub).mkdir(parents=True)
        t0 = time.perf_counter()
        outputs = [run_mod._sensor_stage(staging, camera, asm, i, v.name, film, t_exp, False)
                   for i, (v, (film, t_exp, _)) in enumerate(zip(views, films))]
        times["sensor"] = time.perf_counter() - t0
        grays = [load_gray(o.path) for o in outputs]
        t0 = time.perf_counter()
        for gray in grays:  # the detection the sensor stage includes, timed on its own
            detect_checkerboard(gray, tuple(asm.board.inner_corners), cfg.calibration.detector)
        times["detect"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        pipeline.calibrate_detections([o.corners for o in outputs], tuple(lens.resolution),
                                      tuple(asm.board.inner_corners), asm.board.square_mm)
        times["calibrate"] = time.perf_counter() - t0
    return times


def exponents(n, t) -> tuple[float, float, float]:
    """(fixed cost f, exponent of t - f, raw exponent of t) against n (module docstring)."""
    n, t = np.asarray(n, float), np.asarray(t, float)
    b, f = np.polyfit(n, t, 1)
    k = np.polyfit(np.log(n), np.log(np.maximum(t - f, 1e-9)), 1)[0]
    return float(f), float(k), float(np.polyfit(np.log(n), np.log(t), 1)[0])


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--views", type=int, default=8, help="views for the pixel and spp axes")
    a = ap.parse_args()
    gen = {"views.generate.count": a.views, "render.spp": 32}  # the spp axis varies it; the scene itself asks 128
    axes = {
        "pixels": ([320 * 240, 640 * 480, 1280 * 960],
                   [{**gen, "camera.resolution": [w, w * 3 // 4], "camera.pixel_pitch_um": 3.75 * 1280 / w,
                     "sensor.exposure_time_s": 0.04 * (1280 / w) ** -2} for w in (320, 640, 1280)]),
        "spp": ([8, 32, 128], [{**gen, "render.spp": s} for s in (8, 32, 128)]),
        "views": ([5, 10, 20], [{"views.generate.count": v, "render.spp": 32} for v in (5, 10, 20)]),
    }
    from camsim.renderer import variant

    print(f"{variant.select().variant()}; default scene (1280x960, 32 spp, 20 views) unless the axis varies it; "
          f"pixel and spp axes with {a.views} views")
    for axis, (sizes, configs) in axes.items():
        rows = [stage_times(c) for c in configs]
        print(f"\n{axis}: {sizes}")
        for stage in ("render", "sensor", "detect", "calibrate"):
            t = [r[stage] for r in rows]
            f, k, raw = exponents(sizes, t)
            fit = ("   (below 0.1 s: no exponent)" if max(t) < 0.1 else
                   f"   (does not grow with {axis}: raw exponent {raw:4.2f})" if abs(raw) < 0.1 else
                   f"   fixed {f:6.2f} s   exponent {k:5.2f} (raw {raw:4.2f})")
            print(f"  {stage:<10} " + "  ".join(f"{v:7.2f} s" for v in t) + fit)
        print("  first view " + "  ".join(f"{r['first']:7.2f} s" for r in rows) + "   (kernel compilation and one "
              "view, not in the rows above)")


if __name__ == "__main__":
    main()
