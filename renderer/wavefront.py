"""Rendering a chosen set of pixels: the wavefront holds only their samples, so a render's cost follows the
samples it draws (adaptive sampling renders each pass on the pixels that still need samples).

``render_pixels`` draws, for every listed pixel, ``spp`` samples in one wavefront laid out pixel-major (the
samples of a pixel contiguous, as Mitsuba's ``SamplingIntegrator::render`` lays out a full film), in Mitsuba's
order of dimensions: pixel position (2D), aperture (2D), time (1D, when the shutter is open for a time) and
wavelength (1D), then the integrator's own. The sensor's film turns each sample into its channels
(``Film.prepare_sample``: specfilm's band integrals) and a box pixel filter makes a pixel's value the mean of
its samples, summed per pixel by ``dr.block_sum`` (one thread per pixel: the same bytes for any thread count).
With the full pixel list and the same seed this is Mitsuba's own render to the last bit or one ulp (the order
of a sum; tests/renderer/test_wavefront.py), at the same speed (3.6 s against 3.7 s for 1280x960 x 16 spp,
llvm_ad_spectral, 2 cores).
"""
from __future__ import annotations

import numpy as np

MAX_WAVEFRONT = 1 << 25  # samples per kernel launch (about 0.4 GB of per-sample channels for three channels)


def render_pixels(mi, scene, sensor, pixels: np.ndarray, spp: int, seed: int) -> np.ndarray:
    """The film values [len(pixels), C] of the flat pixel indices ``pixels`` (y * width + x) of ``sensor``'s
    film, each the mean of ``spp`` samples drawn with ``sensor``'s sampler seeded by ``seed`` (the wavefront is
    cut into launches of at most MAX_WAVEFRONT samples, each seeded by ``seed`` and its first pixel's position in
    the list)."""
    pixels = np.ascontiguousarray(pixels, dtype=np.uint32)
    per_launch = max(1, MAX_WAVEFRONT // spp)
    parts = [_launch(mi, scene, sensor, pixels[i:i + per_launch], spp, seed if i == 0 else (seed + 104729 * i)
                     & 0x7FFFFFFF) for i in range(0, len(pixels), per_launch)]
    return np.concatenate(parts) if parts else np.zeros((0, sensor.film().base_channels_count()), np.float32)


def _launch(mi, scene, sensor, pixels: np.ndarray, spp: int, seed: int) -> np.ndarray:
    import drjit as dr

    film = sensor.film()
    film.prepare([])  # specfilm sets up its bands' storage here (mi.render calls it; without it prepare_sample crashes)
    width, height = (int(v) for v in film.crop_size())
    channels = film.base_channels_count()
    sampler = sensor.sampler().clone()
    sampler.set_samples_per_wavefront(spp)
    sampler.seed(seed, len(pixels) * spp)
    index = dr.arange(mi.UInt32, len(pixels) * spp)
    pixel = dr.gather(mi.UInt32, mi.UInt32(pixels), index // spp)
    row = pixel // width
    position = mi.Vector2f(mi.Float(pixel - row * width), mi.Float(row)) + sampler.next_2d()
    aperture = sampler.next_2d() if sensor.needs_aperture_sample() else mi.Point2f(0.5)
    time = mi.Float(sensor.shutter_open())
    if sensor.shutter_open_time() > 0:
        time += sampler.next_1d() * sensor.shutter_open_time()
    ray, weight = sensor.sample_ray_differential(time, sampler.next_1d(), position * mi.ScalarVector2f(
        1.0 / width, 1.0 / height), aperture)
    spectrum, _, _ = scene.integrator().sample(scene, sampler, ray, None, True)
    values = film.prepare_sample(weight * spectrum, ray.wavelengths, channels + 2)[:channels]
    dr.eval(values)
    sums = [dr.block_sum(v, spp) for v in values]
    dr.eval(sums)
    return np.stack([np.asarray(s, dtype=np.float32) for s in sums], axis=-1) / np.float32(spp)
