"""Undistorting a batch of images: the look-up table built once and reused (calibrate.mapping.UndistortMap)
against recomputing the mapping for every image, and backward against forward mapping.

Baselines, timed in the same run on the same images: ``cv2.undistort`` per image (OpenCV's one-call path; it
rebuilds the map internally every call) and camsim's own recompute path (``calibrate.mapping.undistort``:
initUndistortRectifyMap + remap per image). Forward mapping: ``ForwardMap`` built once, splat per image.
Prints seconds per image (median over the batch, repeats interleaved) and the speed-up ratios.
Usage: python benchmarks/undistort_lut.py [--size 1280x960] [--images 20] [--repeats 3] [--channels 1]
"""
from __future__ import annotations

import argparse
import statistics
import time

import cv2
import numpy as np


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--size", default="1280x960")
    ap.add_argument("--images", type=int, default=20)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--channels", type=int, default=1)
    ap.add_argument("--interpolation", default="bilinear")
    args = ap.parse_args()

    from camsim.calibrate import mapping
    from camsim.calibrate.camera_model import CameraModel

    w, h = (int(v) for v in args.size.lower().split("x"))
    f = 0.94 * w  # the default camera's field of view
    model = CameraModel((w, h), [[f, 0, (w - 1) / 2 + 3], [0, f, (h - 1) / 2 - 2], [0, 0, 1]],
                        [-0.25, 0.08, 0.0008, -0.0005, -0.01])
    rng = np.random.default_rng(0)
    shape = (h, w) if args.channels == 1 else (h, w, args.channels)
    images = [rng.integers(0, 4096, shape, dtype=np.uint16) for _ in range(args.images)]
    mapping.interpolation_flag(args.interpolation)  # a clear error for an unknown name

    t0 = time.perf_counter()
    lut = mapping.undistort_map(model)
    lut_build_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    fwd = mapping.forward_map(model)
    fwd_build_s = time.perf_counter() - t0
    paths = {
        "LUT reused (UndistortMap.apply)": lambda im: lut.apply(im, args.interpolation),
        "cv2.undistort per image": lambda im: cv2.undistort(im, model.K, model.dist),
        "own recompute per image (undistort)": lambda im: mapping.undistort(im, model, args.interpolation),
        "forward splat, map reused": lambda im: fwd.apply(im).image,
    }
    times = {name: [] for name in paths}
    for _ in range(args.repeats):
        for name, fn in paths.items():  # interleaved, so drifting machine load hits all alike
            for im in images:
                t0 = time.perf_counter()
                fn(im)
                times[name].append(time.perf_counter() - t0)
    med = {name: statistics.median(ts) for name, ts in times.items()}
    print(f"{w}x{h} px, {args.channels} channel(s) uint16, {args.images} images x {args.repeats} repeats, "
          f"{args.interpolation} (cv2.undistort: always bilinear); LUT build {1e3 * lut_build_s:.1f} ms, forward map build {1e3 * fwd_build_s:.1f} ms")
    for name, s in med.items():
        print(f"  {name:38s} {1e3 * s:8.2f} ms/image")
    lut_s = med["LUT reused (UndistortMap.apply)"]
    print(f"speed-up of LUT reuse over cv2.undistort per image: {med['cv2.undistort per image'] / lut_s:.2f}x")
    print(f"speed-up of LUT reuse over own recompute per image: "
          f"{med['own recompute per image (undistort)'] / lut_s:.2f}x")
    print(f"forward splat / backward LUT time per image: {med['forward splat, map reused'] / lut_s:.2f}x "
          f"(build: {fwd_build_s / lut_build_s:.1f}x)")


if __name__ == "__main__":
    main()
