"""The cost of camsim's own distortion inversion against OpenCV's, and of the lens aberrations in the render.

1. Undistortion of every pixel centre of the default 1280x960 image through the opencv_sample lens (the
   distorted scene's 4 mm lens): optics.lens.undistort (Newton, 6 steps, numpy float64; the same code runs in
   the plugin's Dr.Jit kernel) against cv2.undistortPoints with its default 5 fixed-point steps and with 100
   steps. Prints time, largest error in pixels against a converged reference, and the time ratio.
2. Render throughput of the camera plugin on the distorted scene's first view: ideal lens, with distortion, and
   with distortion plus lateral CA (one wavelength per ray), same spp, and the ratios to the ideal lens.
Usage: python benchmarks/lens_distortion.py [--spp 16] [--repeats 3]
"""
from __future__ import annotations

import argparse
import dataclasses
import statistics
import time

import cv2
import numpy as np
from _view import SCENES, first_view


def _timed(fn, repeats):
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--spp", type=int, default=16)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()

    from camsim import config
    from camsim.assemble import lens_of
    from camsim.optics import lens as lm

    cfg = config.load(SCENES / "calibration_distorted.yaml")
    lens = lens_of(cfg)
    K, dist = lens.K, np.array(lens.distortion)
    w, h = lens.resolution
    v, u = np.mgrid[0:h, 0:w].astype(np.float64)
    pix = np.stack([u.ravel(), v.ravel()], axis=1).reshape(-1, 1, 2)
    ref = cv2.undistortPoints(pix, K, dist, criteria=(cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 1000, 1e-15))
    ref = ref.reshape(-1, 2)

    def err_px(xy):
        return float(np.abs(xy - ref).max() * K[0, 0])

    newton = lambda: np.stack(lm.undistort((pix[:, 0, 0] - K[0, 2]) / K[0, 0], (pix[:, 0, 1] - K[1, 2]) / K[1, 1],
                                           lens.distortion)[:2], axis=1)  # noqa: E731
    cv_default = lambda: cv2.undistortPoints(pix, K, dist).reshape(-1, 2)  # noqa: E731
    cv_100 = lambda: cv2.undistortPoints(pix, K, dist, criteria=(  # noqa: E731
        cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 100, 1e-12)).reshape(-1, 2)
    rows = {}
    for name, fn in (("optics.lens.undistort (Newton x6)", newton), ("cv2.undistortPoints (5 steps)", cv_default),
                     ("cv2.undistortPoints (<=100 steps)", cv_100)):
        t, xy = _timed(fn, args.repeats)
        rows[name] = t
        print(f"{name:38s} {t * 1e3:8.1f} ms  max error {err_px(xy):.2e} px  ({w * h} points)")
    base = rows["cv2.undistortPoints (<=100 steps)"]
    print(f"time ratio cv2 (converged) / Newton: {base / rows['optics.lens.undistort (Newton x6)']:.2f}")

    from camsim.renderer import render, variant

    mi = variant.select()
    lens, R, t, bands, sc = first_view(mi, cfg)
    variants = {"ideal lens": dataclasses.replace(lens, distortion=(0.0,) * 5),
                "distortion": lens,
                "distortion + lateral CA (hero wavelength)": dataclasses.replace(lens, lateral_ca_per_100nm=0.004)}
    sensors = {k: render.make_sensor(mi, v, R, t, bands, args.spp, "independent") for k, v in variants.items()}
    times = {k: [] for k in sensors}
    for sensor in sensors.values():
        render.render(mi, sc, sensor, seed=0)  # compile
    for k in range(args.repeats):
        for name, sensor in sensors.items():
            t0 = time.perf_counter()
            render.render(mi, sc, sensor, seed=k + 1)
            times[name].append(time.perf_counter() - t0)
    ideal = statistics.median(times["ideal lens"])
    for name, ts in times.items():
        m = statistics.median(ts)
        print(f"{name:44s} {m:7.3f} s  {w * h * args.spp / m / 1e6:6.2f} Mrays/s  ratio to ideal {ideal / m:.3f}")
    print(f"({mi.variant()}, {w}x{h}, {args.spp} spp, median of {args.repeats})")


if __name__ == "__main__":
    main()
