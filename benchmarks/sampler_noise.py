"""The noise and time cost of a sampler against ``stratified`` (the baseline) on the default scene, in one run:
render variance / photon shot-noise variance at mid-grey (camsim.noise_budget: two passes of spp / 2 and their
difference, as ``camsim run`` measures it), typical pixel (median, the flat squares) and including edges
(signal-weighted mean), and the render time per view (both passes), for each sampler at each spp.

The scene is scenes/calibration_checkerboard.yaml at ``--size`` (default 320 x 240, pixels scaled to keep the
field of view; the same exposure per pixel area) with ``--views`` of its generated views, rendered through
``capture.Camera.film`` with only render.sampler and render.spp changed (the sampler after validation, which
refuses stratified now). Each configuration renders every view
once to compile its kernels; then the configurations are timed in turn, view by view (``_timing``), so machine
load hits them alike. Printed: rho (mean over the views) and its ratio to stratified's, the time ratio.

    python benchmarks/sampler_noise.py [--samplers auto stratified independent] [--spp 32 128]
"""
from __future__ import annotations

import argparse
import copy
import sys
from pathlib import Path

import numpy as np

from _timing import interleaved_medians

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))


def main() -> None:
    import yaml

    from camsim import assemble, capture, seeds
    from camsim import config as cfgmod
    from conftest import with_overrides

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--samplers", nargs="+", default=["auto", "stratified", "independent"],
                   help="auto: camsim's default (multijitter here); stratified: the former default, the baseline")
    p.add_argument("--spp", type=int, nargs="+", default=[32, 128], help="totals: two passes of spp / 2")
    p.add_argument("--size", type=int, nargs=2, default=(320, 240))
    p.add_argument("--views", type=int, default=2)
    p.add_argument("--repeats", type=int, default=3, help="timed renders of each view (median)")
    a = p.parse_args()
    base = yaml.safe_load((ROOT / "scenes" / "calibration_checkerboard.yaml").read_text())
    scale = base["camera"]["resolution"][0] / a.size[0]
    cameras = {}
    for spp in a.spp:
        for sampler in a.samplers:
            cfg = cfgmod.parse(with_overrides(copy.deepcopy(base), {
                "camera.resolution": list(a.size), "camera.pixel_pitch_um": base["camera"]["pixel_pitch_um"] * scale,
                "sensor.exposure_time_s": base["sensor"]["exposure_time_s"] / scale ** 2,
                "views.generate.count": a.views, "render.spp": spp, "calibration.enabled": False}))
            # The sampler set after validation, so that the refused stratified baseline can still be measured.
            cfg = cfg.model_copy(update={"render": cfg.render.model_copy(update={"sampler": sampler})})
            cameras[sampler, spp] = capture.Camera.create(assemble.assemble(cfg))
    views = next(iter(cameras.values())).asm.views
    lens = next(iter(cameras.values())).asm.lens
    t_exp = next(iter(cameras.values())).cfg.sensor.exposure_time_s

    def film(key, i, label=None):
        return cameras[key].film(lens, views[i].R, views[i].t, seeds.render_seed(7, i), t_exp, label)

    for key in cameras:  # compile, and the noise record of every view
        for i, v in enumerate(views):
            film(key, i, v.name)
    times = interleaved_medians({key: (lambda k, key=key: [film(key, i) for i in range(len(views))])
                                 for key in cameras}, a.repeats)
    import mitsuba as mi

    print(f"{mi.variant()}, default scene at {a.size[0]}x{a.size[1]} px, {len(views)} views; rho = render / "
          f"shot-noise variance at mid-grey (mean over the views); ratios against stratified at the same spp")
    print(f"{'spp':>5} {'sampler':<12} {'renders':<12} {'rho typical':>11} {'ratio':>7} {'rho incl. edges':>15} "
          f"{'ratio':>7} {'time/view':>9} {'ratio':>6}")
    for spp in a.spp:
        ref = cameras.get(("stratified", spp))
        for sampler in a.samplers:
            cam = cameras[sampler, spp]
            rho = np.mean(list(cam.noise["ratio_per_view"].values()))
            rho_e = np.mean(list(cam.noise["ratio_incl_edges_per_view"].values()))
            r0 = np.mean(list(ref.noise["ratio_per_view"].values())) if ref else np.nan
            r0e = np.mean(list(ref.noise["ratio_incl_edges_per_view"].values())) if ref else np.nan
            t0 = times[("stratified", spp)] if ref else np.nan
            t = times[sampler, spp]
            print(f"{spp:>5} {sampler:<12} {cam.noise['sampler']:<12} {rho:11.4g} {rho / r0:7.2f} {rho_e:15.4g} "
                  f"{rho_e / r0e:7.2f} {t / len(views):8.3f}s {t / t0:6.2f}")


if __name__ == "__main__":
    main()
