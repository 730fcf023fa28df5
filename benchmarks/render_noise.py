"""What wavelength (and pixel) sampling costs and gains: render variance of a flat field and of the checkerboard
scene for each Mitsuba sampler at a fixed spp, against independent sampling (the baseline) in the same run.

The camera plugin draws its wavelengths from the sampler's first 1-D sample (``sample1`` in
``renderer/camera.py``, importance-sampled by the film's band response), so the sampler decides how they are
spread over a pixel's samples: independent (uniform random), stratified (one per stratum, jittered),
multijitter, and ldsampler (deterministic low-discrepancy points with a random scramble, the quadrature-like
option). On a flat field the wavelength dimension is the only one with variance, so the flat-field column isolates
the spectral part. Printed: rho = render variance / photon shot-noise variance at mid-grey (camsim.noise_budget),
the variance ratio to independent sampling, and the render time ratio.

    python benchmarks/render_noise.py [--spp 16] [--size 320 240]
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))

SAMPLERS = ("independent", "stratified", "multijitter", "ldsampler")


def measure(cfg_dict, sampler, spp):
    from camsim import assemble, capture, noise_budget, seeds
    from camsim import config as cfgmod
    from camsim.renderer import render, variant

    cfg = cfgmod.parse(cfg_dict)
    asm = assemble.assemble(cfg)
    lens, sensor = asm.lens, asm.sensor
    mi = variant.select(cfg.render.variant)
    bands, scene = asm.colour.bands, capture.build_scene(mi, asm)
    R, t = asm.views[0].R, asm.views[0].t

    def render_pass(n, k):
        cam = render.make_sensor(mi, lens, R, t, bands, n, sampler)
        return render.render(mi, scene, cam, seeds.render_seed(cfg.seed, 0) ^ (0x2545F49 * k))

    render_pass(spp // 2, 0)  # compile once outside the timing
    t0 = time.perf_counter()
    rho = noise_budget.render_with_budget(render_pass, spp, noise_budget.MID_GREY_FRACTION * sensor.full_well_e)[2]
    return rho, time.perf_counter() - t0


def main():
    import yaml
    from conftest import small_calibration_config

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--spp", type=int, default=32, help="total spp (two passes of spp / 2; use 2 x a square)")
    p.add_argument("--size", type=int, nargs=2, default=(320, 240))
    a = p.parse_args()
    flat = yaml.safe_load((ROOT / "scenes" / "flat_field.yaml").read_text())
    flat["camera"]["resolution"] = list(a.size)
    flat["targets"][0]["illuminant"] = "D65"  # a spectrum with structure: spectral sampling has variance
    board = small_calibration_config(**{"camera.resolution": list(a.size), "views.generate.count": 1,
                                        "camera.pixel_pitch_um": 7.5 * 640 / a.size[0],
                                        "calibration.enabled": False})
    scenes = {"flat field (D65)": flat, "checkerboard": board}
    print(f"spp {a.spp}, {a.size[0]}x{a.size[1]} px; rho = render / shot-noise variance at mid-grey")
    for label, cfg in scenes.items():
        base = None
        for sampler in SAMPLERS:
            rho, seconds = measure(cfg, sampler, a.spp)
            base = base or (rho, seconds)
            print(f"{label:<18} {sampler:<12} rho {rho:10.4g}   variance x{rho / base[0]:8.4f} of independent   "
                  f"time x{seconds / base[1]:5.2f} ({seconds:.2f} s)")


if __name__ == "__main__":
    main()
