"""The camera plugin's real lens (renderer.camera._sample_real_lens_ray) against independent computations: the film
irradiance of a uniform radiance field against the numpy integral over the rear plane and against the relative
illumination traced from object space, the exit-pupil bounds against sampling the whole rear plane, and the
plugin's chief rays against the truth K and distortion fitted to them."""
from __future__ import annotations

import math

import numpy as np
import pytest

from camsim import lenses
from camsim.optics import poses as pose
from camsim.optics import raytrace, spectra
from camsim.optics.real_lens import RealLensCamera, chief_ray_map
from camsim.optics.thin_lens import ThinLensCamera
from camsim.renderer import render, scene

PITCH = 120e-6


def _camera(name="dgauss_50mm", f=0.05, n=2.8, s=3.0, resolution=(240, 160), pitch=PITCH):
    return RealLensCamera.for_camera(ThinLensCamera(f, n, s, (pitch, pitch), resolution), lenses.read(name))


def _uniform_scene(mi, distance_m):
    wl = spectra.wavelength_grid()
    return scene.build(mi, {"illumination": {"illuminant": "D65", "illuminance_lux": 0.0, "direction": (0, 0, 1)},
                            "targets": [{"type": "emitter", "size_m": (60 * distance_m, 60 * distance_m),
                                         "illuminant": "E", "luminance_cd_m2": 100.0,
                                         "position_m": (0.0, 0.0, distance_m), "rotation_deg": (0.0, 0.0, 0.0)}]},
                       wl), wl


def _irradiance(mi, cam, spp, seed=3, **props):
    """E / L per pixel rendered through the plugin (film x G / the band's radiance integral)."""
    sc, wl = _uniform_scene(mi, 3.0)
    R, t = pose.look_at((0, 0, 0), (0, 0, 1))
    sensor = render.make_sensor(mi, cam, R, t, [(wl, np.ones_like(wl))], spp=spp)
    for key, value in props.items():   # plugin overrides (the tests' own bounds)
        setattr(sensor, key, value)
    img = render.render(mi, sc, sensor, seed=seed)[..., 0].astype(np.float64)
    radiance = np.trapezoid(spectra.illuminant_spd("E", wl, 100.0), wl)
    return img * cam.irradiance_factor / radiance


def _radius_rings(cam, rings):
    h, w = cam.resolution[1], cam.resolution[0]
    K = cam.K
    v, u = np.mgrid[0:h, 0:w]
    r = np.hypot((u - K[0, 2]) * cam.pixel_pitch_m[0], (v - K[1, 2]) * cam.pixel_pitch_m[1])
    edges = np.linspace(0, r.max() * 1.0001, rings + 1)
    return r, np.digitize(r, edges) - 1


def _band_mean(cam, radii, grid):
    """E / L averaged over the flat band (360-830 nm, illuminant E): at the design wavelength for a lens without
    dispersion, else the trapezoid over 5 wavelengths (a dispersive lens's pupil and vignetting move with it)."""
    p = cam.prescription
    if not any(s.glass is not None and math.isfinite(s.glass.v_d) for s in p.surfaces):
        return raytrace.film_irradiance_per_radiance(p, radii, grid=grid)
    wl = np.linspace(360.0, 830.0, 5)
    values = np.array([raytrace.film_irradiance_per_radiance(p, radii, grid=grid, wavelength_nm=w) for w in wl])
    return np.trapezoid(values, wl, axis=0) / (wl[-1] - wl[0])


@pytest.mark.parametrize("name", ["dgauss_50mm", "wide_22mm"])
def test_rendered_irradiance_of_a_uniform_field_matches_the_rear_plane_integral(mi, name):
    """Each ring of pixels: the render's mean E / L against E / L integrated in numpy (midpoint rule over the
    last surface's plane, 200 x 200 over the passing beam, alive cos^4 / dz^2, averaged over the band's wavelengths
    for the dispersive double Gauss; independent of the plugin's sampling and bounds) at the ring's pixels' radii
    (interpolated between five). Tolerance: 4 standard errors of the ring's mean (from its pixels' residuals)
    plus the grid's error, estimated by halving the grid (100 x 100)."""
    f = 0.05 if name == "dgauss_50mm" else 0.022
    cam = _camera(name, f=f)
    e = _irradiance(mi, cam, spp=64)
    r, ring = _radius_rings(cam, 4)
    for k in range(4):
        pick = ring == k
        radii = np.quantile(r[pick], [0.0, 0.25, 0.5, 0.75, 1.0])
        fine, coarse = (_band_mean(cam, radii, n) for n in (200, 100))
        exact = np.interp(r[pick], radii, fine)     # at each pixel's radius: the ring's own mean
        mean = e[pick].mean()
        sem = (e[pick] - exact).std(ddof=1) / math.sqrt(pick.sum())   # the render's noise, not the falloff
        tol = 4 * sem + np.abs(fine - coarse).max() + 1e-4 * fine.mean()
        assert abs(mean - exact.mean()) < tol, (name, k, mean, exact.mean(), tol)
    # and the falloff is real: the corner ring gets visibly less than the axis
    assert e[ring == 3].mean() < 0.9 * e[ring == 0].mean()


def test_rendered_relative_illumination_matches_the_object_side_trace(mi):
    """Relative illumination two ways: the render's film irradiance at the image point of a field angle (film
    side, from the exit pupil) against raytrace.relative_illumination (object side: the passing beam's area and
    the chief rays' image-area Jacobian), within 1 % (the issue's bar) plus 4 standard errors of the render."""
    cam = _camera(resolution=(200, 8), pitch=PITCH)
    e = _irradiance(mi, cam, spp=256)
    row = e.mean(axis=0)            # the 8 rows at the centre line
    sem = e.std(axis=0, ddof=1) / math.sqrt(e.shape[0])
    K = cam.K
    x_film = (np.arange(cam.resolution[0]) - K[0, 2]) * PITCH
    lens = cam.prescription
    fields = np.radians([3.0, 7.0, 11.0])   # inside the row (12 mm from the axis: 13.5 deg)
    heights, _, _ = raytrace.chief_ray_image(lens, fields)
    ri = raytrace.relative_illumination(lens, fields, n=160)
    axis = np.interp(0.0, x_film, row)
    for y, expected in zip(heights, ri):
        rendered = np.interp(y, x_film, row) / axis       # the right half of the row: film x > 0
        err = 4 * np.interp(y, x_film, sem) / axis
        assert abs(rendered / expected - 1) < 0.01 + err, (y, rendered, expected)


def test_exit_pupil_bounds_lose_no_rays(mi):
    """Sampling each radius bin's box gives the same image as sampling the whole rear plane (one box 3 semi-
    apertures wide for every bin): the boxes hold every ray that passes. Both at 128 spp, compared ring by ring
    (so that one bin losing rays shows): each ring's mean difference within 4 standard errors of the per-pixel
    differences (two independent renders: no falloff in them); and the boxes cover less area (fewer wasted rays)."""
    cam = _camera(resolution=(96, 64))
    bounded = _irradiance(mi, cam, spp=128, seed=5)
    props = render.real_lens_properties(cam)
    a = 1.5 * cam.prescription.surfaces[-1].semi_aperture_m
    bins = len(props["lens_bounds_m"].split(",")) // 4
    import drjit as dr

    whole = mi.Float([-a, -a, a, a] * bins)
    dr.make_opaque(whole)
    everything = _irradiance(mi, cam, spp=128, seed=6, lens_bounds=whole)
    r, ring = _radius_rings(cam, 8)
    for k in range(8):
        d = (bounded - everything)[ring == k]
        assert abs(d.mean()) < 4 * d.std(ddof=1) / math.sqrt(d.size), (k, d.mean())
    boxes = np.array([float(v) for v in props["lens_bounds_m"].split(",")]).reshape(-1, 4)
    assert np.max((boxes[:, 2] - boxes[:, 0]) * (boxes[:, 3] - boxes[:, 1])) < 0.8 * (2 * a) ** 2


def test_a_small_stop_renders_the_paraxial_irradiance(mi):
    """f/200: the kernel's boxes shrink to the beam (a fixed grid would find none and render black); the centre's
    E / L equals pi / (4 N_w^2) within 4 standard errors plus 0.3 % (the 8 x 8 centre block spans 0.5 degrees)."""
    cam = _camera(name="wide_22mm", f=0.022, n=200.0, s=2.0, resolution=(64, 48), pitch=60e-6)
    e = _irradiance(mi, cam, spp=64)
    centre = e[20:28, 28:36]
    expected = math.pi / (4 * cam.working_f_number ** 2)
    sem = centre.std(ddof=1) / math.sqrt(centre.size)
    assert abs(centre.mean() - expected) < 4 * sem + 3e-3 * expected, (centre.mean(), expected)


def _facing_sensor(mi, cam):
    """The plugin for ``cam`` at the origin looking along +z (camera frame = world frame), its pose, and the
    distance of the focus plane from the camera's origin."""
    R, t = pose.look_at((0, 0, 0), (0, 0, 1))
    wl = spectra.wavelength_grid()
    sensor = render.make_sensor(mi, cam, R, t, [(wl, np.ones_like(wl))], spp=4)
    return sensor, (R, t), cam.focus_distance_m - cam.film_distance_m


def _pixel_rays_at_plane(mi, sensor, size, pose_, pixel, n, z, rng):
    """The plugin's ``n`` rays of one pixel centre (random wavelengths and pupil samples): where each crosses the
    plane z (OpenCV camera frame) as (x/z, y/z), and its weight summed over the wavelength lanes."""
    (w, h), (R, t), (u, v) = size, pose_, pixel
    ray, weight = sensor.sample_ray(0.0, mi.Float(rng.random(n)), mi.Point2f(np.full(n, (u + 0.5) / w),
                                                                          np.full(n, (v + 0.5) / h)),
                                    mi.Point2f(rng.random(n), rng.random(n)))
    o, d = (np.array(a, np.float64) for a in (ray.o, ray.d))
    o, d = (o, d) if o.shape[0] == 3 else (o.T, d.T)
    wgt = np.array(weight, np.float64)
    wgt = wgt if wgt.ndim == 1 else wgt.reshape(-1, n).sum(0) if wgt.shape[-1] == n else wgt.sum(1)
    o_c, d_c = R @ o + t[:, None], R @ d        # the OpenCV camera frame
    s_ = (z - o_c[2]) / d_c[2]
    return (o_c[0] + s_ * d_c[0]) / z, (o_c[1] + s_ * d_c[1]) / z, wgt


def test_plugin_rays_meet_the_ray_map_at_the_focus_plane(mi):
    """The kernel's rays of a pixel (its centre, 4000 pupil samples, the passing ones) cross the plane at the focus
    distance around the truth's ray-map point: their mean within 4 standard errors of the map (the bundle's spread
    there over sqrt(n)) plus its aberration (half the spread's distance from the chief ray is not measured: the
    lens is well corrected at f/8), at four pixels across the image, signs included (a 180 degree turn of the
    image, or a mirror, is off by the pixel's whole radius)."""
    from camsim import lens_truth

    cam = _camera(name="wide_22mm", f=0.022, n=8.0, s=1.0, resolution=(300, 200), pitch=40e-6)
    sensor, (R, t), z = _facing_sensor(mi, cam)
    w, h = cam.resolution
    rng = np.random.default_rng(0)
    for u, v in [(20, 30), (250, 170), (150, 100), (290, 10)]:
        x, y, wgt = _pixel_rays_at_plane(mi, sensor, (w, h), (R, t), (u, v), 4000, z, rng)
        alive = wgt > 0
        x, y = x[alive], y[alive]
        xe, ye = lens_truth.ray_map(cam, np.array([u]), np.array([v]))
        tol = 4 * np.hypot(x.std(), y.std()) / math.sqrt(alive.sum()) + 1e-5
        assert abs(x.mean() - xe[0]) < tol and abs(y.mean() - ye[0]) < tol, ((u, v), x.mean(), xe, y.mean(), ye)


def test_truth_K_and_distortion_fit_the_real_chief_rays():
    """The truth's K and k1, k2, k3 (fitted) reproduce the real chief rays: a point on a chief ray at the focus
    distance, projected by OpenCV with the truth's K and distortion, lands on the film point the ray left, within
    the fit's reported residual (and that is far below a pixel)."""
    import cv2

    cam = _camera(name="wide_22mm", f=0.022, n=4.0, s=1.0, resolution=(640, 480), pitch=20e-6)
    K = cam.K
    r = np.linspace(0.2, 0.95, 8) * cam.film_radius_m()
    x, alive = chief_ray_map(cam.prescription, r, cam.focus_distance_m - cam.film_distance_m)
    assert alive.all()
    pts = np.stack([x, np.zeros_like(x), np.ones_like(x)], 1)
    uv, _ = cv2.projectPoints(pts, np.zeros(3), np.zeros(3), K, np.array(cam.distortion))
    err_px = np.abs(uv[:, 0, 0] - K[0, 2] - r / cam.pixel_pitch_m[0])
    assert np.all(err_px <= cam.fit["residual_max_px"] + 1e-9)
    assert cam.fit["residual_max_px"] < 0.05
    # a lens with visible distortion: the fit is not the thin lens's
    assert cam.fit["coefficients"][0] != 0 and abs(K[0, 0] - cam.image_distance_m / cam.pixel_pitch_m[0]) > 1.0


def _wide_asphere():
    """wide_22mm with a conic (k = -0.8) and an A4 term on its first surface: the kernel's asphere path."""
    from dataclasses import replace

    d = lenses.read("wide_22mm")
    s = list(d.surfaces)
    s[0] = replace(s[0], conic=-0.8, aspheric_m=(0.0, 1e-6 / 1e-9))
    return replace(d, surfaces=tuple(s), name="wide_asphere")


@pytest.mark.parametrize("aspheric", [False, True], ids=["spherical", "aspheric"])
def test_plugin_rays_weighted_centre_is_the_blurs_centroid(mi, aspheric):
    """The wide angle near wide open (f/2.8) near the corner, where coma moves the blur's centroid off the chief ray
    (a lens without dispersion, so the band's wavelengths share one centroid; and the same with an even asphere on
    its first surface, the kernel's Newton intersection against numpy's):
    the kernel's rays of a pixel (20000 pupil samples), each weighted by the plugin's own weight, cross the focus
    plane on average at the truth's centroid (optics.real_lens.centroid_map) within 4 standard errors plus the
    centroid grid's error (its 64 x 64 grid against 128 x 128), and measurably off the chief ray (the test sees
    the difference)."""
    from camsim import lens_truth
    from camsim.optics.real_lens import centroid_map

    cam = RealLensCamera.for_camera(ThinLensCamera(0.022, 2.8, 3.0, (PITCH, PITCH), (240, 160)),
                                    _wide_asphere() if aspheric else lenses.read("wide_22mm"))
    sensor, (R, t), z = _facing_sensor(mi, cam)
    w, h = cam.resolution
    rng = np.random.default_rng(2)
    u, v = 228, 150
    x, y, wgt = _pixel_rays_at_plane(mi, sensor, (w, h), (R, t), (u, v), 20000, z, rng)
    x, y = np.where(wgt > 0, x, 0.0), np.where(wgt > 0, y, 0.0)
    # the weighted mean and its standard error (ratio estimator)
    mx, my = (wgt * x).sum() / wgt.sum(), (wgt * y).sum() / wgt.sum()
    se = [math.sqrt(((wgt * (q - m)) ** 2).sum()) / wgt.sum() for q, m in ((x, mx), (y, my))]
    dx, dy = (u - cam.K[0, 2]) * PITCH, (v - cam.K[1, 2]) * PITCH
    r = math.hypot(dx, dy)
    fine, coarse = (centroid_map(cam.prescription, [r], z, grid=g)[0] for g in (128, 64))
    cx_, cy_ = lens_truth.ray_map(cam, np.array([u]), np.array([v]), (np.array([0.0, r]), np.array([0.0, coarse])))
    xe, ye = lens_truth.ray_map(cam, np.array([u]), np.array([v]))
    grid_err = abs(fine - coarse)
    assert abs(mx - cx_[0]) < 4 * se[0] + grid_err * abs(dx) / r + 1e-9, (mx, cx_, se)
    assert abs(my - cy_[0]) < 4 * se[1] + grid_err * abs(dy) / r + 1e-9, (my, cy_, se)
    if not aspheric:
        assert math.hypot(mx - xe[0], my - ye[0]) > 8 * math.hypot(*se), (mx - xe[0], my - ye[0], se)
    else:   # the asphere moves the point far beyond the noise: a kernel that traced the sphere would fail
        sphere = RealLensCamera.for_camera(ThinLensCamera(0.022, 2.8, 3.0, (PITCH, PITCH), (240, 160)),
                                           lenses.read("wide_22mm"))
        zs = sphere.focus_distance_m - sphere.film_distance_m
        assert abs(centroid_map(sphere.prescription, [r], zs, grid=64)[0] - coarse) > 8 * math.hypot(*se)
