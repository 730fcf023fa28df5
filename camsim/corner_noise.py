"""How much of a calibration view's corner noise is the render's (spp: auto, ``camsim.adaptive``).

The corners are measured at the board's edges, where the render's Monte Carlo noise is largest. Two estimates of
the corner positions' scatter, each from a pair of detections that differ in one source of noise only:

* render: the view's two independent half films A and B (their mean is the film) exposed without temporal
  noise (shot, dark and read noise off; the fixed pattern and the ADC stay). Corner positions c_A, c_B differ by
  the render's noise alone (the same noise draws would not do: a Poisson draw's rejection sampling takes a
  different path for a slightly different mean, so a 1e-5 change of the film moved the corners by 0.014 px RMS,
  the whole sensor noise); that of the mean film has variance Var(c_A - c_B) / 4, so sigma_render =
  rms|c_A - c_B| / 2. Pixels of one pass (flat regions) are the same in both halves and add nothing: the
  estimate is of the noise the edges carry (near the corners, the pixels their detection reads).
* sensor: the film exposed twice with independent sensor noise: sigma_sensor = rms|c_1 - c_2| / sqrt(2).

c_A, c_B and c_2 are the detector's sub-pixel step (``calibrate.detect.refine_corners``) started at the view's
own detected corners c_1: the coarse detection does not move a refined corner (it converges to the image's
saddle point: on a default-scene view the two agree within 6e-5 px, and the noise estimates within 1e-6 px), and
skipping it takes the three detections from 0.62 s to 0.016 s a view.

rms is over the corners of the 2D distance (as the corners' RMS distance from the truth's projection). The
render's share is below the sensor's own when sigma_render < sigma_sensor: the run says so per view.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np

from camsim.calibrate.detect import refine_corners

from . import seeds

# a sensor-noise stream of its own (the view's own frame uses stage_rng(seed, "sensor", index))
SECOND_DRAWS = 2


def gray16(state) -> np.ndarray:
    """The 16-bit linear gray image corners are detected in: the mean of white-balanced camera RGB."""
    return np.clip(state.camera_rgb.mean(axis=2) * 65535.0 + 0.5, 0, 65535).astype(np.uint16)


def _rms(d) -> float:
    return float(math.sqrt(np.mean(np.sum(np.square(d), axis=1))))


def view_corner_noise(asm, index: int, film, halves, exposure_time_s: float, first_corners) -> dict | None:
    """{"render_px", "sensor_px"} of one view (module docstring), None when the board was not found in the view.
    ``first_corners``: the corners of the view's own frame (the film with its own sensor draws)."""
    cfg = asm.cfg
    quiet = dataclasses.replace(asm.sensor, shot_noise=False, dark_noise=False, read_noise=False)

    if first_corners is None:
        return None

    def corners(integrals, sensor, stream):
        frame = sensor.expose(integrals, asm.colour.band_scale, asm.lens.irradiance_factor, exposure_time_s,
                              seeds.stage_rng(cfg.seed, "sensor", index, stream), keep_electrons_mean=False,
                              threads=1)
        return refine_corners(gray16(asm.develop(frame)), first_corners, cfg.calibration.detector)

    a, b = corners(halves[0], quiet, 0), corners(halves[1], quiet, 0)
    second = corners(film, asm.sensor, SECOND_DRAWS)
    return {"render_px": _rms(a - b) / 2, "sensor_px": _rms(first_corners - second) / math.sqrt(2)}
