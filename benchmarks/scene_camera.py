"""Throughput of camsim's camera in a user's scene (the ``scene:`` block) against Mitsuba's own sensors, in one run.

The Cornell box (``mi.cornell_box()``, loaded and composed by ``renderer.user_scene`` as ``camsim run`` does, with
the ``path`` integrator) is rendered at the same resolution, samples per pixel, sampler, film bands (the default
sensor's three channel bands) and variant by

* Mitsuba's ``perspective`` sensor (the box's own sensor: its pose and 39.3077 deg field of view), the baseline of
* camsim's camera as a pinhole with the same field of view and pose (``user_scene.sensor_pose``), and by
* Mitsuba's ``thinlens``, the baseline of camsim's camera as a thin lens (f/2.8 focused on the back wall).

Each is rendered once to compile its kernels, then timed as the median of ``--repeats`` interleaved renders
(``_timing.interleaved_medians``). Printed: Mrays/s of each, the throughput ratios camsim / Mitsuba (target >=
0.95), and the cost of ``path`` against ``direct`` for camsim's pinhole camera.

    python benchmarks/scene_camera.py [--size 256] [--spp 64] [--repeats 5] [--max-depth 6]
"""
from __future__ import annotations

import argparse
import math

from _timing import interleaved_medians

FOV_DEG = 39.3077  # the Cornell box sensor's field of view (smaller axis; the image is square)


def lens_for(size: int, f_number: float, pinhole: bool, focus_m: float):
    """camsim's lens with the box sensor's field of view at ``focus_m`` (the field of view follows d1)."""
    from camsim.optics.thin_lens import ThinLensCamera

    f = 0.01
    d1 = f * focus_m / (focus_m - f)
    pitch = 2 * d1 * math.tan(math.radians(FOV_DEG / 2)) / size
    return ThinLensCamera(f, f_number, focus_m, (pitch, pitch), (size, size), pinhole=pinhole)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--size", type=int, default=256)
    ap.add_argument("--spp", type=int, default=64)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--max-depth", type=int, default=6)
    ap.add_argument("--sampler", default="independent")
    args = ap.parse_args()

    from camsim import assemble
    from camsim import config as cfgmod
    from camsim.renderer import render
    from camsim.renderer import scene as scene_builder
    from camsim.renderer import spectra, user_scene, variant

    mi = variant.select()
    n, spp = args.size, args.spp
    # The film bands of camsim's default sensor, as a run with this scene would use them.
    cfg = cfgmod.parse({"name": "bench", "scene": {"builtin": "cornell_box", "camera_from_scene": True},
                        "camera": {"resolution": [n, n]}, "calibration": {"enabled": False},
                        "output": {"dng": False}})
    bands = assemble.assemble(cfg).colour.bands
    user = user_scene.load(mi, None, "cornell_box").scene
    scenes = {kind: user_scene.composed(mi, user, {}, 1.0, scene_builder.integrator_spec(kind, args.max_depth))
              for kind in ("path", "direct")}
    R, t, _ = user_scene.sensor_pose(mi, user, 1.0)
    focus = 4.9  # the back wall (z = -1) from the box's camera at z = 3.9
    pinhole = lens_for(n, 2.8, True, focus)
    thin = lens_for(n, 2.8, False, focus)

    film = {"type": "specfilm", "width": n, "height": n, "rfilter": {"type": "box"}, "component_format": "float32"}
    for c, (wl, w) in enumerate(bands):
        film[f"band_{c:03d}"] = spectra.to_mitsuba(wl, w)
    box = mi.cornell_box()["sensor"]
    sampler = {"type": args.sampler, "sample_count": spp}
    perspective = mi.load_dict({**box, "film": film, "sampler": sampler})
    thinlens = mi.load_dict({"type": "thinlens", "fov": FOV_DEG, "fov_axis": "smaller", "to_world": box["to_world"],
                             "aperture_radius": thin.aperture_radius_m, "focus_distance": focus, "film": film,
                             "sampler": sampler})
    ours = {"pinhole": render.make_sensor(mi, pinhole, R, t, bands, spp, args.sampler, irradiance_weight=False),
            "thin": render.make_sensor(mi, thin, R, t, bands, spp, args.sampler, irradiance_weight=False)}
    runs = {"perspective (Mitsuba)": (scenes["path"], perspective),
            "camsim pinhole": (scenes["path"], ours["pinhole"]),
            "thinlens (Mitsuba)": (scenes["path"], thinlens),
            "camsim thin lens": (scenes["path"], ours["thin"]),
            "camsim pinhole, direct": (scenes["direct"], ours["pinhole"])}
    for scene, sensor in runs.values():
        render.render(mi, scene, sensor, seed=0)  # compile
    medians = interleaved_medians({name: lambda k, s=scene, c=sensor: render.render(mi, s, c, seed=k + 1)
                                   for name, (scene, sensor) in runs.items()}, args.repeats)
    rays = n * n * spp
    for name, median in medians.items():
        print(f"{name:26s} {median:7.3f} s  {rays / median / 1e6:7.2f} Mrays/s")
    m = medians
    print(f"throughput ratio camsim pinhole / perspective:   {m['perspective (Mitsuba)'] / m['camsim pinhole']:.3f}"
          f"  (target >= 0.95)")
    print(f"throughput ratio camsim thin lens / thinlens:    {m['thinlens (Mitsuba)'] / m['camsim thin lens']:.3f}"
          f"  (target >= 0.95)")
    print(f"throughput ratio camsim thin lens / perspective: {m['perspective (Mitsuba)'] / m['camsim thin lens']:.3f}")
    print(f"camsim pinhole, path / direct cost: {m['camsim pinhole'] / m['camsim pinhole, direct']:.2f}x "
          f"(max_depth {args.max_depth})")
    print(f"({mi.variant()}, Cornell box, {n}x{n}, {spp} spp, {args.sampler} sampler, {len(bands)} bands, "
          f"median of {args.repeats} interleaved renders after a compiling one)")


if __name__ == "__main__":
    main()
