"""Sensor stage speed on a 12-megapixel frame: channel integrals -> electrons -> full noise -> mosaic -> DN.

camsim (``SensorModel.expose``: mosaic first, fused float32 chunks on a thread pool) against the same chain
written naively in the same run: per-component numpy in float64 over the full [H, W, 3] image, the fixed
patterns drawn per frame, scipy.stats for the Poisson and Gaussian draws, mosaic last via an index map.
Prints both rates (megapixels per second, best wall time of the repeats), their ratio, the peak memory of each
(tracemalloc), and the CPU time per frame (process_time: all threads), which a busy shared machine inflates
much less than wall time; CPU time / 2 is what the frame takes on 2 otherwise idle cores if both threads stay busy.

    python benchmarks/sensor_stage.py [--repeat 3] [--width 4000 --height 3000]
"""
from __future__ import annotations

import argparse
import sys
import time
import tracemalloc
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from camsim.optics.thin_lens import irradiance_factor  # noqa: E402
from camsim.sensor import cfa, radiometry  # noqa: E402
from camsim.sensor.model import SensorModel  # noqa: E402
from camsim.sensor.noise_model import NoiseModel, fixed_pattern  # noqa: E402

NOISE = NoiseModel(prnu_pixel=0.01, prnu_row=0.003, prnu_column=0.004, dsnu_pixel_e=3.0, dsnu_row_e=1.0,
                   dsnu_column_e=1.5, row_noise_e=1.0, temperature_c=32.0, hot_pixel_fraction=1e-4, fpn_seed=1)
OPTICS = (2e18, irradiance_factor(2.8, 0.05, 0.0505))  # band_scale [e-/J], G of N, f [m], d1 [m]
EXPOSURE_S = 0.01


def naive(model, bands, seed):
    """The chain component by component in float64 with scipy.stats draws (the baseline)."""
    from scipy import stats

    h, w, c = bands.shape
    rng = np.random.default_rng(seed)
    mean = radiometry.mean_electrons(bands, *OPTICS, radiometry.pixel_area_m2(*model.pixel_pitch_m),
                                     EXPOSURE_S).astype(np.float64)
    n = model.noise_model
    prnu = (1 + n.prnu_pixel * stats.norm.rvs(size=(h, w, c), random_state=rng)
            + n.prnu_row * stats.norm.rvs(size=(h, 1, c), random_state=rng)
            + n.prnu_column * stats.norm.rvs(size=(1, w, c), random_state=rng))
    dsnu = (n.dsnu_pixel_e * stats.norm.rvs(size=(h, w, c), random_state=rng)
            + n.dsnu_row_e * stats.norm.rvs(size=(h, 1, c), random_state=rng)
            + n.dsnu_column_e * stats.norm.rvs(size=(1, w, c), random_state=rng))
    hot = stats.uniform.rvs(size=(h, w, c), random_state=rng) < n.hot_pixel_fraction
    dark = model.dark_current_at_temperature_e_per_s * EXPOSURE_S * (1 + (n.hot_pixel_dark_factor - 1) * hot)
    electrons = stats.poisson.rvs(mean * prnu + dark, random_state=rng).astype(np.float64)
    electrons = np.minimum(electrons, model.full_well_e)
    electrons = electrons + dsnu + n.row_noise_e * stats.norm.rvs(size=(h, 1, c), random_state=rng)
    electrons = electrons + model.read_noise_e * stats.norm.rvs(size=(h, w, c), random_state=rng)
    dn = np.clip(np.rint(electrons * model.gain_dn_per_e) + model.black_level_dn, 0, model.white_level_dn)
    index = cfa.channel_index_map(model.cfa_pattern, (h, w), model.channel_names)
    return np.take_along_axis(dn, index[..., None], axis=2)[..., 0].astype(np.uint16)


def camsim(model, bands, seed):
    return model.expose(bands, *OPTICS, EXPOSURE_S, np.random.default_rng(seed), keep_electrons_mean=False).dn


def timed(fn, *args, repeat):
    best, cpu = float("inf"), float("inf")
    for _ in range(repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        fn(*args)
        best = min(best, time.perf_counter() - t0)
        cpu = min(cpu, time.process_time() - c0)
    tracemalloc.start()
    fn(*args)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    return best, peak, cpu


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--width", type=int, default=4000)
    p.add_argument("--height", type=int, default=3000)
    p.add_argument("--repeat", type=int, default=3)
    a = p.parse_args()
    model = SensorModel(resolution=(a.width, a.height), noise_model=NOISE)
    rng = np.random.default_rng(0)
    # mid-grey-ish channel integrals with structure (about 10 to 5000 e- per pixel)
    bands = (rng.random((a.height, a.width, 3), dtype=np.float32) * np.float32(0.5) + np.float32(0.001))
    mp = a.width * a.height / 1e6
    fixed_pattern(model.noise_model, (a.height, a.width))  # a sensor's maps exist once; not per frame
    t_cam, mem_cam, cpu_cam = timed(camsim, model, bands, 1, repeat=a.repeat)
    t_naive, mem_naive, cpu_naive = timed(naive, model, bands, 1, repeat=max(1, a.repeat - 1))
    print(f"frame: {a.width} x {a.height} = {mp:.1f} MP, RGGB, full noise (PRNU/DSNU row+col+pixel, row noise, "
          f"hot pixels, dark at temperature, Poisson, full well, read noise, ADC)")
    print(f"camsim : {t_cam:7.3f} s  {mp / t_cam:7.1f} MP/s  peak memory {mem_cam / 2**20:7.1f} MiB  "
          f"CPU {cpu_cam:6.3f} s ({mp / (cpu_cam / 2):5.1f} MP/s at CPU time / 2)")
    print(f"naive  : {t_naive:7.3f} s  {mp / t_naive:7.1f} MP/s  peak memory {mem_naive / 2**20:7.1f} MiB  "
          f"CPU {cpu_naive:6.3f} s (float64 numpy + scipy.stats, full RGB then mosaic)")
    print(f"ratio  : camsim is {t_naive / t_cam:.1f}x faster, {mem_naive / mem_cam:.1f}x less peak memory")


if __name__ == "__main__":
    main()
