"""Render throughput of the real-lens camera (and of a lensfun lens on the thin lens) against the thin-lens camera
on the default view, in one run.

The default scene's first view (scenes/calibration_checkerboard.yaml: 8 mm f/4 at 0.6 m, 1280x960) rendered by
the ideal thin lens and through each shipped prescription scaled to 8 mm (the camera.lens of the same config),
same spp and sampler, interleaved repeats; prints seconds, Mrays/s and the ratio to the thin lens (the issue's
goal: >= 0.5x), and the fraction of the rays the real-lens kernel traces that the lens blocks (numpy, the
kernel's own sampling: film points over the sensor, each toward its radius bin's exit-pupil box).
Usage: python benchmarks/real_lens.py [--spp 16] [--repeats 3] [--lenses dgauss_50mm,wide_22mm] [--lensfun NAME]
"""
from __future__ import annotations

import argparse
import math
import statistics
import time

import numpy as np
from _view import SCENES, first_view


def blocked_fraction(lens, n: int = 400_000, seed: int = 0) -> float:
    """Fraction of the kernel's rays that the lens blocks: film points uniform over the sensor, each toward a
    uniform point of its radius bin's box rotated to its azimuth (renderer.camera._sample_real_lens_ray)."""
    from camsim.optics import raytrace
    from camsim.renderer.render import real_lens_properties

    props = real_lens_properties(lens)
    boxes = np.array([float(v) for v in props["lens_bounds_m"].split(",")]).reshape(-1, 4)
    rng = np.random.default_rng(seed)
    w, h = lens.resolution
    cx, cy = lens.principal_point_px
    u, v = rng.uniform(-0.5, w - 0.5, n), rng.uniform(-0.5, h - 0.5, n)
    fx, fy = -(u - cx) * lens.pixel_pitch_m[0], (v - cy) * lens.pixel_pitch_m[1]
    r = np.hypot(fx, fy)
    i = np.clip((r / props["lens_bounds_radius_m"] * len(boxes)).astype(int), 0, len(boxes) - 1)
    bx = boxes[i, 0] + rng.uniform(size=n) * (boxes[i, 2] - boxes[i, 0])
    by = boxes[i, 1] + rng.uniform(size=n) * (boxes[i, 3] - boxes[i, 1])
    c, s = np.where(r > 0, fx / np.maximum(r, 1e-30), 1.0), np.where(r > 0, fy / np.maximum(r, 1e-30), 0.0)
    _, _, alive, _ = raytrace.rear_rays(lens.prescription, (fx, fy), (bx * c - by * s, bx * s + by * c))
    return 1.0 - float(alive.mean())


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--spp", type=int, default=16)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--lenses", default="dgauss_50mm,wide_22mm,fisheye_10mm,telephoto_250mm")
    ap.add_argument("--lensfun", default="Canon PowerShot SX220 HS & compatibles, with CHDK's DNG",
                    help="a lensfun lens on the thin lens (its distortion, TCA and vignetting), '' for none")
    args = ap.parse_args()

    from camsim import config, lenses
    from camsim.optics.real_lens import RealLensCamera
    from camsim.renderer import render, variant

    mi = variant.select()
    cfg = config.load(SCENES / "calibration_checkerboard.yaml")
    lens, R, t, bands, sc = first_view(mi, cfg)
    variants = {"thin lens": lens}
    for name in args.lenses.split(","):
        try:
            variants[name] = RealLensCamera.for_camera(lens, lenses.read(name))
        except ValueError as exc:
            print(f"{name}: not on this camera ({exc})")
    if args.lensfun:
        from camsim.optics.lensfun import LensfunCamera

        variants["lensfun"] = LensfunCamera.for_camera(lens, args.lensfun)
    sensors = {k: render.make_sensor(mi, v, R, t, bands, args.spp, "independent") for k, v in variants.items()}
    for sensor in sensors.values():
        render.render(mi, sc, sensor, seed=0)   # compile
    times = {k: [] for k in sensors}
    for k in range(args.repeats):
        for name, sensor in sensors.items():
            t0 = time.perf_counter()
            render.render(mi, sc, sensor, seed=k + 1)
            times[name].append(time.perf_counter() - t0)
    w, h = lens.resolution
    thin = statistics.median(times["thin lens"])
    for name, ts in times.items():
        m = statistics.median(ts)
        extra = "" if name == "thin lens" else "  (TCA: one wavelength per ray)" if name == "lensfun" else \
            f"  blocked {100 * blocked_fraction(variants[name]):.1f} %" + \
            ("  (dispersive: one wavelength per ray)" if render.real_lens_properties(variants[name])
             ["lens_dispersive"] else "")
        print(f"{name:16s} {m:7.3f} s  {w * h * args.spp / m / 1e6:6.2f} Mrays/s  ratio to thin lens "
              f"{thin / m:.3f}{extra}")
    print(f"({mi.variant()}, {w}x{h}, {args.spp} spp, independent sampler, median of {args.repeats}; "
          f"f = {lens.focal_length_m * 1e3:g} mm f/{lens.f_number:g}, focus {lens.focus_distance_m:g} m)")


if __name__ == "__main__":
    main()
