"""The camera plugin with a lensfun lens (optics.lensfun.LensfunCamera) against lensfun's own correction of what it
renders: a checkerboard through the Canon PowerShot G1X Mark II's lens at 12.5 mm (strong barrel), undistorted by
lensfun's geometry map, lies where an ideal pinhole puts it; a flat field's fall-off is lensfun's vignetting and lensfun's
correction of it leaves the field flat; each ray leaves in the direction the numpy model gives its film point and
wavelength (TCA and distortion inverted)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from camsim.optics import lensfun as lf
from camsim.optics import poses as pose
from camsim.optics import spectra
from camsim.optics.targets import target_points_world
from camsim.optics.thin_lens import ThinLensCamera
from camsim.renderer import render, scene

lensfunpy = pytest.importorskip("lensfunpy")

# lensfun's strongest barrel among its lenses with distortion, TCA and vignetting data (-20 % at r = 1.5), on its
# own sensor size (crop factor 1.93)
MODEL, FOCAL_M = "Canon PowerShot G1X Mark II & compatibles", 0.0125
SIZE = (480, 320)
PITCH = 2 * lf.FULL_FRAME_HALF_DIAGONAL_M / 1.93 / math.hypot(SIZE[0] - 1, SIZE[1] - 1)


def _camera(f_number=4.0, focus=0.3):
    return lf.LensfunCamera.for_camera(ThinLensCamera(FOCAL_M, f_number, focus, (PITCH, PITCH), SIZE), MODEL)


def _modifier(cam, flags, pixel_format=np.uint8, reverse=False):
    p = cam.profile
    lens = next(ln for ln in lensfunpy.Database().lenses if ln.model == p.model and ln.maker == p.maker
                and abs(ln.crop_factor - p.crop_factor) < 1e-6)
    mod = lensfunpy.Modifier(lens, lf.crop_factor_for_lensfun(PITCH, SIZE), *SIZE)
    mod.initialize(p.focal_length_mm, p.f_number, p.distance_m, scale=1.0, pixel_format=pixel_format, flags=flags,
                   reverse=reverse)
    return mod


def _corners(image, proj):
    from camsim.calibrate.detect import detect_checkerboard

    found = detect_checkerboard(np.clip(image / image.max() * 65535, 0, 65535).astype(np.uint16), (9, 6))
    assert found is not None
    return found[::-1] if np.abs(found - proj).mean() > np.abs(found[::-1] - proj).mean() else found


def _rms(d):
    return math.sqrt((np.asarray(d) ** 2).sum(axis=1).mean())


def test_lensfuns_correction_of_a_rendered_board_gives_the_pinhole_image(mi):
    """A board filling the view, rendered (radiance, 32 spp, a 520-540 nm band: the green image, where the TCA is
    nil) through the lens and through the ideal thin lens (the detector's own error on such a render: the floor).
    The corners detected on the lens's render and moved by lensfun's own inverse map land on the pinhole
    projection with the thin lens's K (no distortion) as closely as the ideal render's corners do (1.5x the floor;
    uncorrected they are over 50x); lensfun's correction of the image itself (cv2.remap of its
    ApplyGeometryDistortion map) within 4x the floor (the resampling of a compressed, stretched image costs ~0.1 px)."""
    import cv2

    cam = _camera(focus=0.2)
    board = {"type": "checkerboard", "inner_corners": (9, 6), "square_mm": 25.0, "margin_squares": 1,
             "white_reflectance": 0.85, "black_reflectance": 0.04, "position_m": (0, 0, 0), "rotation_deg": (0, 0, 0)}
    wl = spectra.wavelength_grid()
    sc = scene.build(mi, {"illumination": {"illuminant": "D65", "illuminance_lux": 500, "direction": (0, 0, 1)},
                          "targets": [board]}, wl)
    band = [(wl, (np.abs(wl - 530.0) <= 10.0).astype(float))]
    pts = target_points_world(board)
    centre = pts.mean(axis=0)
    R, t = pose.look_at(tuple(centre + np.array([0.02, 0.01, -0.2])), centre)
    ideal = ThinLensCamera(FOCAL_M, 4.0, 0.2, (PITCH, PITCH), SIZE)
    proj = cv2.projectPoints(pts, cv2.Rodrigues(R)[0], t, ideal.K, None)[0].reshape(-1, 2)
    shots = {name: render.render(mi, sc, render.make_sensor(mi, lens, R, t, band, spp=32, irradiance_weight=False),
                                 seed=5)[..., 0] for name, lens in (("ideal", ideal), ("lensfun", cam))}
    floor = _rms(_corners(shots["ideal"], proj) - proj)
    raw = _corners(shots["lensfun"], proj)
    inverse = _modifier(cam, lensfunpy.ModifyFlags.DISTORTION, reverse=True)
    moved = np.array([inverse.apply_geometry_distortion(float(u), float(v), 1, 1)[0, 0] for u, v in raw], float)
    mapping = _modifier(cam, lensfunpy.ModifyFlags.DISTORTION).apply_geometry_distortion().astype(np.float32)
    fixed = cv2.remap(shots["lensfun"].astype(np.float32), mapping[..., 0], mapping[..., 1], cv2.INTER_CUBIC)
    errors = {"floor": floor, "raw": _rms(raw - proj), "points": _rms(moved - proj),
              "image": _rms(_corners(fixed, proj) - proj)}
    assert errors["points"] < 1.5 * floor and errors["image"] < 4 * floor and errors["raw"] > 50 * floor, errors


def test_flat_field_fall_off_is_lensfuns_vignetting_and_its_correction_flattens_it(mi):
    """A uniform emitter filling the view (64 spp): the film over the band's radiance (E / (G L)) in rings against
    V(r) at the rings' pixels, within 4 standard errors of each ring; lensfun's ApplyColorModification of the render
    is flat to the same noise (its max ring deviation from the centre)."""
    cam = _camera(f_number=4.0, focus=3.0)
    wl = spectra.wavelength_grid()
    sc = scene.build(mi, {"illumination": {"illuminant": "D65", "illuminance_lux": 0.0, "direction": (0, 0, 1)},
                          "targets": [{"type": "emitter", "size_m": (200.0, 200.0), "illuminant": "E",
                                       "luminance_cd_m2": 100.0, "position_m": (0.0, 0.0, 3.0),
                                       "rotation_deg": (0.0, 0.0, 0.0)}]}, wl)
    R, t = pose.look_at((0, 0, 0), (0, 0, 1))
    img = render.render(mi, sc, render.make_sensor(mi, cam, R, t, [(wl, np.ones_like(wl))], spp=64), seed=3)
    ratio = img[..., 0].astype(np.float64) / np.trapezoid(spectra.illuminant_spd("E", wl, 100.0), wl)
    w, h = SIZE
    v, u = np.mgrid[0:h, 0:w]
    r = np.hypot(u - (w - 1) / 2, v - (h - 1) / 2)
    V = lf.relative_illumination(r * PITCH / cam.profile.vignetting_unit_m, cam.profile.vignetting_terms)
    corrected = np.repeat(img[..., :1], 3, axis=2).astype(np.float32)
    assert _modifier(cam, lensfunpy.ModifyFlags.VIGNETTING, np.float32).apply_color_modification(corrected)
    corrected = corrected[..., 1] / np.trapezoid(spectra.illuminant_spd("E", wl, 100.0), wl)
    ring = np.digitize(r, np.linspace(0, r.max() * 1.0001, 6)) - 1
    for k in range(5):
        pick = ring == k
        resid = ratio[pick] / V[pick]
        se = resid.std() / math.sqrt(pick.sum())
        assert abs(resid.mean() - 1) < 4 * se + 1e-4, (k, resid.mean(), se)
        assert abs(corrected[pick].mean() - 1) < 4 * corrected[pick].std() / math.sqrt(pick.sum()) + 1e-4, k
    assert V.min() < 0.75   # the lens loses a quarter of the light in the corners: not a no-op


def test_each_rays_direction_is_the_models_for_its_wavelength(mi):
    """Pinhole rays (pupil centre) of four pixels and random wavelengths: the ray's normalised direction equals
    the numpy model's, the film point's radius taken back through the TCA at the ray's wavelength (the parabola
    of lensfun.tca_coefficients) and then through the distortion (radial_inverse)."""
    import mitsuba as m

    cam = _camera()
    wl = spectra.wavelength_grid()
    R, t = pose.look_at((0, 0, 0), (0, 0, 1))
    sensor = render.make_sensor(mi, cam, R, t, [(wl, np.ones_like(wl))], spp=1)
    rng = np.random.default_rng(1)
    w, h = SIZE
    p = cam.profile
    d1, unit = cam.image_distance_m, p.unit_m
    for u, v in [(10, 12), (470, 300), (240, 160), (400, 40)]:
        n = 256
        ray, _ = sensor.sample_ray(0.0, m.Float(rng.random(n)), m.Point2f(np.full(n, (u + 0.5) / w),
                                                                         np.full(n, (v + 0.5) / h)),
                                   m.Point2f(np.full(n, 0.5), np.full(n, 0.5)))
        d = np.array(ray.d, np.float64)
        d = d if d.shape[0] == 3 else d.T
        lam = np.array(ray.wavelengths, np.float64)
        lam = lam[0] if lam.shape[0] == 4 else lam[:, 0]
        x, y = d[0] / d[2], d[1] / d[2]                       # OpenCV frame = world frame for this pose
        dx, dy = (u - (w - 1) / 2) * PITCH, (v - (h - 1) / 2) * PITCH
        r_c = math.hypot(dx, dy) / unit
        tv, tc, tb = lf.tca_coefficients(p, lam)
        r_g = lf.radial_inverse(np.full(n, r_c), (tv, tc, tb, 0.0, 0.0))
        r_u = lf.radial_inverse(r_g, p.coefficients())
        scale = r_u * unit / d1 / math.hypot(dx, dy)
        assert np.abs(x - dx * scale).max() < 2e-6 and np.abs(y - dy * scale).max() < 2e-6, (u, v)
        assert np.ptp(lam) > 100   # the wavelengths do span the band (the TCA is exercised)
