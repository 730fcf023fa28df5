"""Throughput of camsim's Python thin-lens sensor plugin against Mitsuba's built-in ``thinlens`` on the same scene.

Both render the default checkerboard scene at the same resolution, samples and bands; the field of view and
aperture of ``thinlens`` are set to match. Prints Mrays/s for each and the ratio (target: >= 0.95).
Usage: python benchmarks/camera_plugin.py [--spp 64] [--repeats 5]
"""
from __future__ import annotations

import argparse
import math
import statistics
import time

from _view import SCENES, first_view


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--spp", type=int, default=64)
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()

    from camsim import config
    from camsim.renderer import pose as renderer_pose
    from camsim.renderer import render, variant
    from camsim.renderer import spectra as renderer_spectra

    mi = variant.select()
    lens, R, t, bands, sc = first_view(mi, config.load(SCENES / "calibration_checkerboard.yaml"))

    ours = render.make_sensor(mi, lens, R, t, bands, args.spp, "independent")
    w, h = lens.resolution
    film = {"type": "specfilm", "width": w, "height": h, "rfilter": {"type": "box"}}
    for c, (b_wl, b_w) in enumerate(bands):
        film[f"band_{c:03d}"] = renderer_spectra.to_mitsuba(b_wl, b_w)
    builtin = mi.load_dict({
        "type": "thinlens", "fov_axis": "x",
        "fov": math.degrees(2 * math.atan(lens.sensor_size_m[0] / (2 * lens.image_distance_m))),
        "aperture_radius": lens.aperture_radius_m, "focus_distance": lens.focus_distance_m,
        "to_world": mi.ScalarTransform4f(renderer_pose.mitsuba_to_world(R, t)), "film": film,
        "sampler": {"type": "independent", "sample_count": args.spp}})

    rays = w * h * args.spp
    sensors = {"thinlens (Mitsuba built-in)": builtin, "camsim_camera (Python plugin)": ours}
    times = {name: [] for name in sensors}
    for sensor in sensors.values():
        render.render(mi, sc, sensor, seed=0)  # compile
    for k in range(args.repeats):  # interleaved, so drifting machine load hits both alike
        for name, sensor in sensors.items():
            t0 = time.perf_counter()
            render.render(mi, sc, sensor, seed=k + 1)
            times[name].append(time.perf_counter() - t0)
    results = {name: statistics.median(ts) for name, ts in times.items()}
    for name, median in results.items():
        print(f"{name:32s} {median:7.3f} s  {rays / median / 1e6:7.2f} Mrays/s")
    base, mine = results.values()
    print(f"throughput ratio camsim / thinlens: {base / mine:.3f}  (target >= 0.95; {mi.variant()}, "
          f"{w}x{h}, {args.spp} spp, median of {args.repeats})")


if __name__ == "__main__":
    main()
