"""Rendering one view to channel integrals (specfilm bands) or to a spectral radiance cube."""
from __future__ import annotations

import math

import numpy as np

from ..optics import lens as lens_math
from ..optics import spectra as spectra_math
from ..optics.thin_lens import ThinLensCamera
from . import pose, spectra

_MITSUBA_RANGE_NM = (360.0, 830.0)  # the wavelengths Mitsuba's spectral variants sample


def _sampler_uses(sampler: str, n: int) -> bool:
    """Whether Mitsuba 3's ``sampler`` renders ``n`` samples per pixel as given (it rounds other counts up)."""
    if sampler == "stratified":  # a square n = k^2 (k strata per axis)
        return math.isqrt(n) ** 2 == n
    if sampler == "ldsampler":  # a power of 4 from 4 on
        return n >= 4 and n & (n - 1) == 0 and (n.bit_length() - 1) % 2 == 0
    if sampler == "multijitter":  # a x b with a = floor(sqrt(n)), b = ceil(n / a)
        a = math.isqrt(n)
        return a * -(-n // a) == n
    return True


def sample_count_problem(sampler: str, n: int) -> str | None:
    """None if Mitsuba's ``sampler`` uses ``n`` samples per pixel as given, else a one-line reason with the
    nearest counts it does use (it would otherwise round the count up and warn)."""
    if _sampler_uses(sampler, n):
        return None
    below = next((k for k in range(n - 1, 0, -1) if _sampler_uses(sampler, k)), None)
    above = next(k for k in range(n + 1, 4 * n + 8) if _sampler_uses(sampler, k))
    rule = {"stratified": "a square", "ldsampler": "a power of 4", "multijitter": "a x b, a = floor(sqrt(n)), "
            "b = ceil(n / a)"}[sampler]
    nearest = f"{below} or {above}" if below else f"{above}"
    return f"the {sampler} sampler uses {rule} per pass (Mitsuba would round {n} up to {above}); nearest: {nearest}"


def make_sensor(mi, lens: ThinLensCamera, R: np.ndarray, t: np.ndarray, bands: list[tuple[np.ndarray, np.ndarray]],
                spp: int, sampler: str = "stratified", irradiance_weight: bool = True, motion: dict | None = None,
                unit_m: float = 1.0):
    """The camsim camera for one view, its film recording one specfilm band per (wavelengths_nm, weights) pair in
    ``bands``: band c stores integral L(lambda) w_c(lambda) dlambda per pixel, box-filtered.
    ``irradiance_weight`` applies the cos^4 factor (sensor irradiance); off, the film records plain radiance.
    ``motion``: camera motion and shutter window properties from ``renderer.motion.plugin_properties`` (the film
    then records the time average over each pixel's window). ``unit_m``: metres per unit of the scene the camera
    is put in (its pose and lens stay in metres; ``to_world`` maps them into the scene's units)."""
    from . import camera  # defines a Mitsuba class: needs the variant chosen first (renderer.variant.select)

    camera.register()
    w, h = lens.resolution
    film = {"type": "specfilm", "width": w, "height": h, "rfilter": {"type": "box"}, "component_format": "float32"}
    for c, (wavelengths_nm, weights) in enumerate(bands):
        # Zero-padded names keep Mitsuba's channel order equal to the list order.
        film[f"band_{c:03d}"] = spectra.to_mitsuba(wavelengths_nm, weights)
    cx, cy = lens.principal_point_px
    extra = {} if motion is None else {k: mi.ScalarVector3f(v) if isinstance(v, list) else v
                                       for k, v in motion.items()}
    return mi.load_dict({**aberration_properties(lens), **extra,
        "type": camera.PLUGIN_NAME,
        "image_distance_m": lens.image_distance_m,
        "focus_distance_m": lens.focus_distance_m,
        "aperture_radius_m": lens.aperture_radius_m,
        "pitch_x_m": lens.pixel_pitch_m[0], "pitch_y_m": lens.pixel_pitch_m[1],
        "cx_px": cx, "cy_px": cy,
        "irradiance_weight": irradiance_weight,
        "to_world": mi.ScalarTransform4f(np.diag([1 / unit_m] * 3 + [1.0]) @ pose.mitsuba_to_world(R, t)),
        "scaled_to_scene": unit_m != 1.0,
        "film": film,
        "sampler": {"type": sampler, "sample_count": spp},
    })


def aberration_properties(lens: ThinLensCamera, step_nm: float = 1.0) -> dict:
    """Camera-plugin properties of the lens aberrations that are configured (none for an ideal lens)."""
    props = {}
    if getattr(lens, "fisheye", None) is not None:
        props.update(fisheye=True, **dict(zip(("kb1", "kb2", "kb3", "kb4"), map(float, lens.fisheye))))
    if any(lens.distortion):
        props.update(zip(("k1", "k2", "p1", "p2", "k3"), map(float, lens.distortion)))
    if lens.lateral_ca_per_100nm:
        props["lateral_ca_per_100nm"] = float(lens.lateral_ca_per_100nm)
    if lens.glass is not None:
        grid = np.arange(_MITSUBA_RANGE_NM[0], _MITSUBA_RANGE_NM[1] + 0.5 * step_nm, step_nm)
        ratio = lens_math.power_ratio(grid, lens.glass)
        props.update(power_ratio_table=",".join(f"{v:.9g}" for v in ratio), power_ratio_start_nm=float(grid[0]),
                     power_ratio_step_nm=float(step_nm), focal_length_m=lens.focal_length_m)
    if lens.vignetting_stop_m is not None:
        props.update(stop_radius_m=float(lens.vignetting_stop_m[0]), stop_distance_m=float(lens.vignetting_stop_m[1]))
    return props


def render(mi, scene, sensor, seed: int) -> np.ndarray:
    """Render ``sensor`` and return the film as float32 [H, W, C]."""
    image = mi.render(scene, sensor=sensor, seed=seed)
    return np.array(image, dtype=np.float32)


def spectral_cube_bands(range_nm, count: int) -> tuple[np.ndarray, list[tuple[np.ndarray, np.ndarray]]]:
    """Box bands of weight 1/width, so a band value is the mean spectral radiance over the band in
    W m^-2 sr^-1 nm^-1; returns (band centres, bands for ``make_sensor``).

    Mitsuba's spectra are piecewise linear, so each box edge is a ramp of 1e-3 x the width centred on the edge:
    the band still integrates to exactly 1 (the ramps gain and lose the same area) and neighbouring bands sum to
    1/width across their shared edge."""
    centres, edges = spectra_math.box_bands(range_nm, count)
    half = 0.5e-3 * (edges[1] - edges[0])
    bands = []
    for lo, hi in zip(edges[:-1], edges[1:]):
        wl = np.array([lo - half, lo + half, hi - half, hi + half])
        bands.append((wl, np.array([0.0, 1.0, 1.0, 0.0]) / (hi - lo)))
    return centres, bands
