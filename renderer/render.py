"""Rendering one view to channel integrals (specfilm bands) or to a spectral radiance cube.

Samplers (Mitsuba 3.9.1, llvm_ad_spectral, through camsim's camera; benchmarks/sampler_bias.py measures the bias
of renders and the correlation of dimensions, tests/renderer/test_render_sampler_bias.py checks it). A sampler
is unbiased for an integrand when the dimensions that integrand reads are independent of each other within one sample;
stratification across a pixel's samples only lowers the variance. The dimensions, in the order they are drawn:
the pixel position (2D), the lens (2D), the wavelength (1D; camsim's camera places a ray's four wavelengths by
quarters of it), then per bounce the light (2D), the BSDF's lobe choice (1D) and direction (2D) and Russian
roulette (1D). What reads which (``dimensions_read``): ``camera``, the direct integrator under camsim's distant
light (a delta light: its sample is drawn and ignored) and emitters seen directly: pixel, lens, wavelength;
``direct`` with area lights (a scene's, or an emitter target lighting another target): and the light;
``all``: path and volpath. Correlation is measured as chi^2/dof of the 8 x 8 histogram of each pair of
dimensions over 524288 samples: 1.0-1.7 for independent numbers, less for stratified ones.

* ``independent``: every number independent: unbiased at every count.
* ``stratified`` (src/samplers/stratified.cpp): dimension d permutes its strata with Kensler's hash keyed by
  seed + d. For N = 2^m samples the hash's output depends on the key only through its bits 0..m-1 and 8 on
  (include/mitsuba/core/random.h, ``permute_kensler``), so the strata of two dimensions of one sample never differ
  by exactly their dimension gap modulo N (0.1 % of samples instead of 1/N = 6.25 % at N = 16) and dimensions
  N apart repeat the stratum (94 % at N = 16); pixel and lens chi^2/dof 312 at 16. Measured bias: path traced
  Cornell box -6 % at 4 spp, -1.2 % at 9, -0.7 % / +0.8 % (red wall, floor) at 16 and at two passes of 16, +0.3 %
  at 64; direct with its area light -0.27 % (red wall, two passes of 16); the default scene's checkerboard at
  f/1.4 (edges blurred over tens of pixels), direct: 0.7 % rms per edge pixel at 16 spp and at two passes of
  16 (signs mixed: the edges' mean is unbiased). Refused.
* ``ldsampler`` (src/samplers/ldsampler.cpp): one scramble per pixel shared by every dimension, so the 1D
  dimensions of a sample sit at the same place within their strata (chi^2/dof 800 at 16): path traced -0.5 % to
  -1.6 % at every count from 4 to two passes of 64, not falling with the count; the blurred checkerboard 0.9 % rms
  per edge pixel at 4 spp. Refused.
* ``multijitter`` (src/samplers/multijitter.cpp): keys (seed + d) x a constant: 1D dimensions two apart are
  correlated below 36 samples per pass (chi^2/dof 95 at 16, 3-5 at 20-30, <= 1.5 from 36 on): the lobe choice
  against the wavelength and against Russian roulette, which path tracing reads; below 20 the lens and the light
  (18 at 16); below 16 the pixel and the lens (276 at 2, 6.4 at 4, 2.5 at 8). At MULTIJITTER_MIN of each set and
  above, no pair is correlated, and no render was biased (Cornell box and its plastic-coated version path traced,
  direct, the default scene). It keeps the stratification of the wavelength: on the default scene 1/110 (two
  passes of 16) to 1/950 (two of 64) of the independent sampler's render variance in flat regions, and 0.6-0.8 x
  stratified's at edges.

``auto`` (the default, ``sampler_for``): multijitter where it is unbiased for what the integrator reads, else
independent. ``sampler_problem``: the explicit choices that are refused (stratified, ldsampler: biases measured)
or warned about (multijitter below MULTIJITTER_MIN: correlated dimensions read, no bias measured).
"""
from __future__ import annotations

import functools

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


BIASED = ("stratified", "ldsampler")  # refused above one sample per pass (``sampler_problem``)
# The fewest samples per pass from which multijitter's dimensions that each integrand reads are independent.
MULTIJITTER_MIN = {"camera": 16, "direct": 20, "all": 36}


def dimensions_read(integrator: str, area_lights: bool) -> str:
    """Which sample dimensions the integrator's estimate depends on (module docstring): camera, direct or all.
    ``area_lights``: lights the direct integrator samples (a scene's, or an emitter target lighting another)."""
    if integrator in ("path", "volpath"):
        return "all"
    return "direct" if area_lights else "camera"


def sampler_for(sampler: str, integrator: str, n: int, area_lights: bool) -> str:
    """The Mitsuba sampler that renders passes of ``n`` samples: ``auto`` is multijitter where its dimensions the
    integrator reads are independent and it uses n as given, else independent; any other name as it is."""
    if sampler != "auto":
        return sampler
    ok = n >= MULTIJITTER_MIN[dimensions_read(integrator, area_lights)] and _sampler_uses("multijitter", n)
    return "multijitter" if ok else "independent"


def sampler_problem(sampler: str, integrator: str, n: int, area_lights: bool) -> tuple[str, str] | None:
    """None if ``sampler`` renders passes of ``n`` samples without bias (module docstring), else ("error": a bias
    measured, or "warning": multijitter's correlated dimensions, read here, no bias measured; the reason in one
    line). One sample per pass is one stratum: every sampler is then the independent one."""
    if n == 1 or sampler in ("auto", "independent"):
        return None
    dims = dimensions_read(integrator, area_lights)
    if sampler == "multijitter":
        least = MULTIJITTER_MIN[dims]
        pair = {"camera": "the pixel position with the lens", "direct": "the lens with the light",
                "all": "a BSDF's lobe choice with the wavelength and with Russian roulette"}[dims]
        return None if n >= least else ("warning", f"multijitter below {least} samples per pass ({n} here) "
                                                   f"correlates {pair}, which this render reads")
    bias = {("stratified", "all"): "-6 % at 4 spp, about 0.7 % at 16 and 0.3 % at 64 on a path traced Cornell box",
            ("stratified", "direct"): "-0.27 % on the Cornell box's red wall at two passes of 16, direct with its "
                                      "area light",
            ("stratified", "camera"): "0.7 % rms on the pixels of a defocused checkerboard's edges at 16 spp",
            ("ldsampler", "all"): "-0.5 to -1.6 % on a path traced Cornell box at every count",
            ("ldsampler", "direct"): "0.9 % rms on the pixels of a defocused checkerboard's edges at 4 spp",
            ("ldsampler", "camera"): "0.9 % rms on the pixels of a defocused checkerboard's edges at 4 spp"}
    how = "correlates its dimensions" if sampler == "stratified" else "shares one scramble between its dimensions"
    return "error", f"the {sampler} sampler {how} and biases this render ({bias[sampler, dims]})"


def make_sensor(mi, lens: ThinLensCamera, R: np.ndarray, t: np.ndarray, bands: list[tuple[np.ndarray, np.ndarray]],
                spp: int, sampler: str = "auto", irradiance_weight: bool = True, motion: dict | None = None,
                unit_m: float = 1.0, integrator: str = "direct", area_lights: bool = False):
    """The camsim camera for one view, its film recording one specfilm band per (wavelengths_nm, weights) pair in
    ``bands``: band c stores integral L(lambda) w_c(lambda) dlambda per pixel, box-filtered. ``sampler``: a
    Mitsuba sampler, or auto (``sampler_for``) for the scene's ``integrator`` and ``area_lights``; the defaults
    are camsim's own targets under its distant light.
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
    return mi.load_dict({**aberration_properties(lens, irradiance_weight=irradiance_weight), **extra,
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
        "sampler": {"type": sampler_for(sampler, integrator, spp, area_lights), "sample_count": spp},
    })


def aberration_properties(lens: ThinLensCamera, step_nm: float = 1.0, irradiance_weight: bool = True) -> dict:
    """Camera-plugin properties of the lens aberrations that are configured (none for an ideal lens); a real lens
    (``optics.real_lens.RealLensCamera``) and a lensfun lens (``optics.lensfun.LensfunCamera``) have only their
    own."""
    if getattr(lens, "prescription", None) is not None:
        return real_lens_properties(lens, irradiance_weight)
    if getattr(lens, "profile", None) is not None:   # a lensfun lens (optics.lensfun.LensfunCamera)
        return lens.kernel_properties()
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


def real_lens_properties(lens, irradiance_weight: bool = True, step_nm: float = 5.0) -> dict:
    """The prescription for the camera plugin's real-lens kernel (``renderer.camera._sample_real_lens_ray``):
    surfaces in lens coordinates, the film and entrance-pupil positions, the index of every medium (a table per
    wavelength if a glass disperses), the exit-pupil bounds per film radius, and the weight's scale: 1 / G of the
    camera equation the sensor applies (film x G = irradiance), or for a radiance image 1 / (E / L) on the axis."""
    from camsim.optics import raytrace

    p = lens.prescription
    geom = raytrace.Geometry.of(p)
    dispersive = any(s.glass is not None and np.isfinite(s.glass.v_d) for s in p.surfaces)
    grid = np.arange(_MITSUBA_RANGE_NM[0], _MITSUBA_RANGE_NM[1] + 0.5 * step_nm, step_nm)
    if dispersive:
        table = np.concatenate([np.ones(grid.size)] + [np.broadcast_to(s.index(grid), grid.shape)
                                                        for s in p.surfaces])
    else:
        table = p.indices()
    radius = lens.film_radius_m() * 1.001
    wavelengths = (_MITSUBA_RANGE_NM[0], raytrace.DESIGN_WAVELENGTH_NM, _MITSUBA_RANGE_NM[1]) if dispersive else \
        (raytrace.DESIGN_WAVELENGTH_NM,)
    bounds = _exit_pupil_bounds(p, radius, wavelengths)
    scale = 1.0 / lens.irradiance_factor if irradiance_weight else 1.0 / _axial_irradiance_per_radiance(p)
    join = lambda values: ",".join(f"{float(v):.17g}" for v in values)  # noqa: E731
    return {"real_lens": True, "lens_z_m": join(geom.z), "lens_curvature": join(geom.curvature),
            "lens_radius_sq_m2": join(geom.radius_sq), "lens_stop": ",".join("1" if s else "0" for s in geom.stop),
            "lens_film_z_m": geom.film_z, "lens_pupil_z_m": float(p.first_order().entrance_pupil_m),
            "lens_weight_scale": scale, "lens_dispersive": dispersive, "lens_index_table": join(table),
            "lens_bounds_m": join(bounds.ravel()), "lens_bounds_radius_m": radius,
            **({"lens_conic": join(geom.conic), "lens_aspheric": ";".join(join(a) for a in geom.aspheric)}
               if geom.conic is not None else {}),
            **({"lens_table_size": int(grid.size), "lens_table_start_nm": float(grid[0]),
                "lens_table_step_nm": float(step_nm)} if dispersive else {})}


@functools.lru_cache(maxsize=32)
def _exit_pupil_bounds(prescription, radius: float, wavelengths: tuple) -> np.ndarray:
    """Bounds per lens, once per process: every view of a run (and every pass) has the same."""
    from camsim.optics import raytrace

    return raytrace.exit_pupil_bounds(prescription, radius, wavelengths_nm=wavelengths)


@functools.lru_cache(maxsize=32)
def _axial_irradiance_per_radiance(prescription) -> float:
    from camsim.optics import raytrace

    return float(raytrace.film_irradiance_per_radiance(prescription, [0.0])[0])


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
