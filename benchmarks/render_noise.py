"""Render variance of camsim's camera against Mitsuba's built-in ``thinlens`` (the baseline) on the same view,
samples and sampler, in the same run: the gain of camsim's wavelength placement.

Both draw a ray's four wavelengths from the film's band response. ``thinlens`` (Mitsuba's default) shifts them by
quarters of the CDF, (u + j/4) mod 1, so a pixel's n stratified samples cover the CDF in n strata; camsim's
camera passes u / 4, giving (u + j) / 4, one wavelength per quarter, 4n strata (``renderer/camera.py``). On flat
regions the wavelength dimension is the whole render variance. Printed per scene and sampler: rho = render
variance / photon shot-noise variance at mid-grey (camsim.noise_budget, two passes of spp / 2, typical pixel and
including edges), the variance ratio camsim / thinlens, and the render time of each.

    python benchmarks/render_noise.py [--spp 32] [--size 640 480]
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from _view import SCENES, builtin_thinlens

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

SAMPLERS = ("independent", "stratified", "multijitter")


def measure(mi, cfg_dict, sampler, spp):
    """{camera: (rho typical, rho incl. edges, seconds)} for camsim's camera and thinlens."""
    from camsim import assemble, capture, noise_budget, seeds
    from camsim import config as cfgmod
    from camsim.renderer import render

    cfg = cfgmod.parse(cfg_dict)
    asm = assemble.assemble(cfg)
    lens, view, bands = asm.lens, asm.views[0], asm.colour.bands
    scene = capture.build_scene(mi, asm)
    mid_grey = noise_budget.MID_GREY_FRACTION * asm.sensor.full_well_e
    makers = {"camsim_camera": lambda n: render.make_sensor(mi, lens, view.R, view.t, bands, n, sampler),
              "thinlens": lambda n: builtin_thinlens(mi, lens, view.R, view.t, bands, n, sampler)}
    out = {}
    for name, make in makers.items():
        sensor = make(spp // 2)
        passes = lambda n, k: render.render(mi, scene, sensor, seeds.render_seed(cfg.seed, 0) ^ (0x2545F49 * k))
        passes(spp // 2, 0)  # compile outside the timing
        t0 = time.perf_counter()
        _, _, rho, rho_edges = noise_budget.render_with_budget(passes, spp, mid_grey)
        out[name] = (rho, rho_edges, time.perf_counter() - t0)
    return out


def main():
    import yaml
    from camsim.renderer import variant
    from conftest import small_calibration_config

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--spp", type=int, default=32, help="total spp (two passes of spp / 2; use 2 x a square)")
    p.add_argument("--size", type=int, nargs=2, default=(640, 480))
    a = p.parse_args()
    mi = variant.select()
    flat = yaml.safe_load((SCENES / "flat_field.yaml").read_text())
    flat["camera"]["resolution"] = list(a.size)
    flat["targets"][0]["illuminant"] = "D65"  # a spectrum with structure: spectral sampling has variance
    board = small_calibration_config(**{"camera.resolution": list(a.size), "views.generate.count": 1,
                                        "camera.pixel_pitch_um": 3.75 * 1280 / a.size[0],
                                        "calibration.enabled": False})
    print(f"{mi.variant()}, spp {a.spp} (two passes of {a.spp // 2}), {a.size[0]}x{a.size[1]} px; "
          f"rho = render / shot-noise variance at mid-grey")
    print(f"{'scene':<18} {'sampler':<12} {'rho thinlens':>13} {'rho camsim':>11} {'ratio':>7}  "
          f"{'incl. edges: thinlens':>21} {'camsim':>7}  {'time thinlens':>13} {'camsim':>7}")
    for label, cfg in {"flat field (D65)": flat, "checkerboard": board}.items():
        for sampler in SAMPLERS:
            r = measure(mi, cfg, sampler, a.spp)
            (b, be, bt), (c, ce, ct) = r["thinlens"], r["camsim_camera"]
            print(f"{label:<18} {sampler:<12} {b:13.4g} {c:11.4g} {c / b:7.3f}  {be:21.4g} {ce:7.4g}  "
                  f"{bt:11.2f} s {ct:5.2f} s")


if __name__ == "__main__":
    main()
