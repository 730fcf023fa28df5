"""Throughput of camsim's Python thin-lens sensor plugin against Mitsuba's built-in ``thinlens`` on the same scene.

Both render the default checkerboard scene at the same resolution, samples and bands; the field of view and
aperture of ``thinlens`` are set to match. Prints Mrays/s for each and the ratio (target: >= 0.95).
Usage: python benchmarks/camera_plugin.py [--spp 64] [--repeats 5]
"""
from __future__ import annotations

import argparse

from _timing import interleaved_medians
from _view import SCENES, builtin_thinlens, first_view


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--spp", type=int, default=64)
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()

    from camsim import config
    from camsim.renderer import render, variant

    mi = variant.select()
    lens, R, t, bands, sc = first_view(mi, config.load(SCENES / "calibration_checkerboard.yaml"))

    ours = render.make_sensor(mi, lens, R, t, bands, args.spp, "independent")
    w, h = lens.resolution
    builtin = builtin_thinlens(mi, lens, R, t, bands, args.spp)

    rays = w * h * args.spp
    sensors = {"thinlens (Mitsuba built-in)": builtin, "camsim_camera (Python plugin)": ours}
    for sensor in sensors.values():
        render.render(mi, sc, sensor, seed=0)  # compile
    results = interleaved_medians({name: lambda k, s=sensor: render.render(mi, sc, s, seed=k + 1)
                                   for name, sensor in sensors.items()}, args.repeats)
    for name, median in results.items():
        print(f"{name:32s} {median:7.3f} s  {rays / median / 1e6:7.2f} Mrays/s")
    base, mine = results.values()
    print(f"throughput ratio camsim / thinlens: {base / mine:.3f}  (target >= 0.95; {mi.variant()}, "
          f"{w}x{h}, {args.spp} spp, median of {args.repeats})")


if __name__ == "__main__":
    main()
