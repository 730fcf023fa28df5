"""Cost of time in the render.

1. The per-ray rotation of the moving camera: Dr.Jit's quaternions (``renderer.motion.rotate``: ``dr.rotate``
   to a quaternion, then ``dr.quat_apply``) against a hand-written Rodrigues formula on the same rotation vectors
   (it is no faster, so the library is what the plugin uses).
2. A whole render of the default checkerboard scene: the static kernel against a panning camera with a rolling
   shutter (the time sample, the row window and the two rotations per ray).
Prints the times and ratios. Usage: python benchmarks/camera_motion.py [--rays 4194304] [--spp 16] [--repeats 5]
"""
from __future__ import annotations

import argparse
import statistics
import time

from _view import SCENES, first_view


def _best(fn, repeats):
    fn()  # compile
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times), statistics.median(times)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--rays", type=int, default=1 << 22)
    ap.add_argument("--spp", type=int, default=16)
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()

    from camsim.renderer import variant

    mi = variant.select()
    import drjit as dr
    import numpy as np

    from camsim import config
    from camsim.optics import motion
    from camsim.renderer import motion as renderer_motion
    from camsim.renderer import render

    n = args.rays
    idx = dr.arange(mi.UInt32, n)
    u = mi.PCG32(size=n, initstate=idx)
    v = mi.Vector3f(u.next_float32(), u.next_float32(), u.next_float32())
    rv = mi.Vector3f(u.next_float32(), u.next_float32(), u.next_float32()) * 0.01
    dr.eval(v, rv)

    def rodrigues(v, r):
        theta2 = dr.squared_norm(r)
        small = theta2 < 1e-12
        theta = dr.sqrt(theta2)
        s, c = dr.sincos(theta)
        a = dr.select(small, 1.0 - theta2 / 6.0, s / dr.select(small, 1.0, theta))
        b = dr.select(small, 0.5 - theta2 / 24.0, (1.0 - c) / dr.select(small, 1.0, theta2))
        return v * c + dr.cross(r, v) * a + r * (dr.dot(r, v) * b)

    def timed(fn):
        def run():
            dr.eval(fn(v, rv))
            dr.sync_thread()
        return run

    a = _best(timed(renderer_motion.rotate), args.repeats)[0]
    b = _best(timed(rodrigues), args.repeats)[0]
    check = np.abs(np.array(renderer_motion.rotate(v, rv)) - np.array(rodrigues(v, rv))).max()
    print(f"rotation of {n} vectors on {mi.variant()}: Dr.Jit quaternion {a * 1e3:.1f} ms, own Rodrigues "
          f"{b * 1e3:.1f} ms, time ratio (own / library) {b / a:.2f}; largest difference {check:.1e}")

    lens, R, t, bands, sc = first_view(mi, config.load(SCENES / "calibration_checkerboard.yaml"))
    static = render.make_sensor(mi, lens, R, t, bands, args.spp, "independent")
    shutter = motion.Shutter.create("rolling", 0.01, lens.resolution[1], frame_readout_s=0.02)
    moving = render.make_sensor(mi, lens, R, t, bands, args.spp, "independent", motion=renderer_motion.plugin_properties(
        motion.CameraMotion((0.01, 0.0, 0.0), (0.0, 0.5, 0.1)), shutter))

    def go(sensor):
        return lambda: (mi.render(sc, sensor=sensor, seed=0).numpy(), dr.sync_thread())

    s = _best(go(static), args.repeats)[0]
    m = _best(go(moving), args.repeats)[0]
    rays = lens.resolution[0] * lens.resolution[1] * args.spp / 1e6
    print(f"render {lens.resolution[0]}x{lens.resolution[1]} at {args.spp} spp: static {rays / s:.1f} Mrays/s, "
          f"moving camera + rolling shutter {rays / m:.1f} Mrays/s, throughput ratio (moving / static) {s / m:.3f}")


if __name__ == "__main__":
    main()
