"""Kannala-Brandt fisheye: the inverse the kernel uses, the projection against cv2.fisheye, the radiometric falloff
against the solid angle per pixel measured by finite differences, rendered corners against the analytic
projection (up to and past 90 degrees off axis), and recovery of the lens by cv2.fisheye.calibrate."""
from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from camsim.optics import lens as L
from camsim.optics import poses as pose, spectra
from camsim.optics.targets import target_points_world
from camsim.optics.thin_lens import ThinLensCamera
from conftest import refused, tiny_config, write_config

TUM = L.FISHEYE_PRESETS["tum_vi_cam0"]["kb"]
STRONG = (-0.05, 0.02, -0.004, 0.0003)   # a steeper curve, still monotonic to 180 degrees
# 640x480 px of 7.5 um behind a 1.5 mm lens: fx = 201 px, 180 degrees across the width.
LENS = ThinLensCamera(0.0015, 8.0, 0.3, (7.5e-6, 7.5e-6), (640, 480), fisheye=TUM)
FLAT = {"position_m": (0, 0, 0), "rotation_deg": (0, 0, 0), "white_reflectance": 0.85, "black_reflectance": 0.04}
CHECKER = {**FLAT, "type": "checkerboard", "inner_corners": (9, 6), "square_mm": 25.0, "margin_squares": 1}
CHARUCO = {**FLAT, "type": "charuco", "squares": (10, 7), "square_mm": 25.0, "marker_mm": 18.75,
           "dictionary": "DICT_4X4_50", "first_id": 0, "margin_mm": 10.0}


@pytest.mark.parametrize("kb", [TUM, STRONG, (0.0, 0.0, 0.0, 0.0)])
def test_inverse_round_trip_to_1e9(kb):
    theta = np.linspace(0.0, math.radians(179.0), 20001)
    assert np.all(np.diff(L.kb_theta_d(theta, kb)) > 0)
    back = L.kb_theta(L.kb_theta_d(theta, kb), kb)
    assert np.abs(back - theta).max() < 1e-9, np.abs(back - theta).max()


def test_projection_is_cv2_fisheye():
    rng = np.random.default_rng(3)
    K = np.array([[201.0, 0, 322.5], [0, 199.5, 236.25], [0, 0, 1]])
    rvec, t = np.array([0.1, -0.2, 0.05]), np.array([0.02, -0.01, 0.3])
    # points in front of the camera (cv2.fisheye's atan(r) covers theta < 90 degrees)
    cam = np.c_[rng.uniform(-2, 2, (500, 2)), rng.uniform(0.05, 3, 500)]
    R = cv2.Rodrigues(rvec)[0]
    world = (cam - t) @ R
    for kb in (TUM, STRONG):
        ours, z = L.kb_project(K, kb, R, t, world)
        theirs = cv2.fisheye.projectPoints(world.reshape(-1, 1, 3), rvec, t, K, np.array(kb))[0].reshape(-1, 2)
        assert np.all(z > 0)
        np.testing.assert_allclose(ours, theirs, atol=1e-9, rtol=0)


def test_irradiance_falloff_is_the_solid_angle_per_image_area():
    """E(theta)/E(0) = sin theta / (theta_d theta_d') equals dOmega/dA relative to the axis, dOmega/dA measured
    as the solid angle of a small square of the image (the inverse mapping, finite differences)."""
    h = 1e-5
    for kb in (TUM, STRONG):
        for theta_d in (0.3, 1.0, 1.6, 2.2, 2.9):
            def ray(x, y):
                r = math.hypot(x, y)
                th = float(L.kb_theta(r, kb))
                return np.array([x / r * math.sin(th), y / r * math.sin(th), math.cos(th)])
            x0, y0 = theta_d * 0.6, theta_d * 0.8
            du = (ray(x0 + h, y0) - ray(x0 - h, y0)) / (2 * h)
            dv = (ray(x0, y0 + h) - ray(x0, y0 - h)) / (2 * h)
            d_omega_da = np.linalg.norm(np.cross(du, dv))   # axis: 1 (dOmega = dA / f^2)
            theta = float(L.kb_theta(theta_d, kb))
            assert abs(L.kb_relative_irradiance(theta, kb) / d_omega_da - 1) < 1e-6


def _render_gray(mi, target, R, t, lens, spp=16):
    from camsim.renderer import render, scene

    wl = spectra.wavelength_grid()
    sc = scene.build(mi, {"illumination": {"illuminant": "D65", "illuminance_lux": 500, "direction": (0, 0, 1)},
                          "targets": [target]}, wl)
    img = render.render(mi, sc, render.make_sensor(mi, lens, R, t, [(wl, np.ones_like(wl))], spp=spp), seed=5)
    return img, np.clip(img[..., 0] / np.percentile(img[..., 0], 99.9) * 60000, 0, 65535).astype(np.uint16)


def _view(target, angle_deg, back_m=0.18):
    """Camera 0.18 m in front of the board centre, turned by ``angle_deg`` about y away from it."""
    c = target_points_world(target).mean(axis=0)
    a = math.radians(angle_deg)
    pos = c + np.array([0.0, 0.0, -back_m])
    return pose.look_at(pos, pos + np.array([math.sin(a), 0.0, math.cos(a)]))


def _field_deg(target, R, t):
    cam = target_points_world(target) @ R.T + t
    return np.degrees(np.arctan2(np.hypot(cam[:, 0], cam[:, 1]), cam[:, 2]))


def test_rendered_fisheye_corners_land_on_the_kannala_brandt_projection(mi):
    """Checkerboard at 0, 30 and 55 degrees off axis (corners up to 84 degrees): detected corners against the
    analytic projection (own numpy KB and cv2.fisheye.projectPoints agree to 1e-9 px). Measured: 0.05-0.06 px
    RMS per view, the checkerboard's accuracy through the rectilinear lens (0.047 px, test_boards)."""
    from camsim.calibrate.detect import detect_checkerboard

    pts = target_points_world(CHECKER)
    ds = []
    for angle in (0, 30, 55):
        R, t = _view(CHECKER, angle)
        _, gray = _render_gray(mi, CHECKER, R, t, LENS)
        truth, _ = L.kb_project(LENS.K, TUM, R, t, pts)
        cvp = cv2.fisheye.projectPoints((pts @ R.T + t).reshape(-1, 1, 3), np.zeros(3), np.zeros(3), LENS.K,
                                        np.array(TUM))[0].reshape(-1, 2)
        np.testing.assert_allclose(truth, cvp, atol=1e-9)
        found = detect_checkerboard(gray, (9, 6))
        assert found is not None, angle
        if np.abs(found - truth).mean() > np.abs(found[::-1] - truth).mean():
            found = found[::-1]
        ds.append(found - truth)
    assert _field_deg(CHECKER, R, t).max() > 80
    d = np.concatenate(ds)
    rms = math.sqrt((d ** 2).sum(axis=1).mean())
    offset_ok = np.all(np.abs(d.mean(axis=0)) < 4 * d.std(axis=0) / math.sqrt(len(d)) + 0.005)
    assert rms < 0.09 and offset_ok, (rms, d.mean(0))


def test_rendered_fisheye_sees_past_90_degrees(mi):
    """A ChArUco board whose far end is 99 degrees off the axis (behind the lens plane) is imaged there (lit
    pixels beyond 90 degrees), and the corners found (to 86 degrees; beyond, the markers are too foreshortened
    for the detector) land on the KB projection (measured 0.096 px RMS over 40 corners)."""
    from camsim.calibrate.boards import detect_board

    R, t = _view(CHARUCO, 70)
    field = _field_deg(CHARUCO, R, t)
    assert field.max() > 95
    img, gray = _render_gray(mi, CHARUCO, R, t, LENS)
    v, u = np.mgrid[0:480, 0:640]
    pixel_theta = np.degrees(L.kb_theta(np.hypot((u - LENS.K[0, 2]) / LENS.K[0, 0],
                                                 (v - LENS.K[1, 2]) / LENS.K[1, 1]), TUM))
    beyond = img[..., 0][(pixel_theta > 91) & (pixel_theta < 97)]
    assert beyond.max() > 0.3 * img[..., 0].max(), "nothing imaged past 90 degrees"
    det = detect_board(gray, CHARUCO)
    truth, _ = L.kb_project(LENS.K, TUM, R, t, target_points_world(CHARUCO))
    assert det is not None and field[det.ids].max() > 85, field[det.ids].max()
    err = np.linalg.norm(det.corners - truth[det.ids], axis=1)
    assert math.sqrt((err ** 2).mean()) < 0.15 and err.max() < 0.5, err.max()


def test_rendered_falloff_is_sin_theta_over_theta_d_theta_d_prime(mi):
    """A uniform emitter filling the whole view (to 80 degrees): each pixel over the centre equals the model's
    E(theta)/E(0) averaged over the pixel (constant radiance, one band: the only noise is where in the pixel
    the samples fall)."""
    from camsim.renderer import render, scene

    lens = ThinLensCamera(0.0015, 8.0, 1.0, (50e-6, 50e-6), (64, 48), fisheye=STRONG)
    wl = spectra.wavelength_grid()
    emitter = {"type": "emitter", "size_m": (200.0, 200.0), "illuminant": "E", "luminance_cd_m2": 100.0,
               "position_m": (0.0, 0.0, 1.0), "rotation_deg": (0.0, 0.0, 0.0)}
    sc = scene.build(mi, {"illumination": None, "targets": [emitter]}, wl)
    img = render.render(mi, sc, render.make_sensor(mi, lens, np.eye(3), np.zeros(3), [(wl, np.ones_like(wl))],
                                                   spp=64), seed=1)[..., 0]
    K = lens.K
    # The film box-filters: average the prediction over each pixel's area (8 x 8 sub-samples).
    sub = (np.arange(8) + 0.5) / 8 - 0.5
    v, u = np.mgrid[0:48, 0:64]
    uu = u[..., None, None] + sub[None, None, None, :]
    vv = v[..., None, None] + sub[None, None, :, None]
    theta = L.kb_theta(np.hypot((uu - K[0, 2]) / K[0, 0], (vv - K[1, 2]) / K[1, 1]), STRONG)
    inside = theta.max(axis=(2, 3)) < math.atan(100.0) - 0.05
    predicted = L.kb_relative_irradiance(theta, STRONG).mean(axis=(2, 3))
    centre = img[23:25, 31:33].mean() / predicted[23:25, 31:33].mean()
    ratio = img[inside] / centre / predicted[inside]
    assert inside.all() and predicted.min() < 0.85, predicted.min()  # an 18 % falloff at the corners
    # Unbiased on average, and per pixel within the sampling error of the weight's variation over a pixel
    # (0.5 %/px at the corners, 64 samples of camsim's default multijitter sampler).
    assert abs(ratio.mean() - 1) < 1e-4 and np.abs(ratio - 1).max() < 1e-3, (ratio.mean(), np.abs(ratio - 1).max())


def test_cv2_fisheye_calibrate_recovers_the_lens_from_rendered_corners(mi):
    """Eight rendered checkerboard views (corners to 75 degrees off axis), cv2.fisheye.calibrate: K within 1 px
    and the estimated projection within 0.3 px of the truth's over the field the views cover."""
    from camsim.calibrate.boards import BoardDetection
    from camsim.calibrate.geometric import calibrate_points
    from camsim.calibrate.detect import detect_checkerboard
    from camsim.optics.boards import object_points

    obj = object_points((9, 6), 0.025)
    rng = np.random.default_rng(11)
    dets = []
    for k in range(8):
        R, t = _view(CHECKER, rng.uniform(-50, 50), back_m=rng.uniform(0.16, 0.22))
        roll = pose._rot(2, rng.uniform(-0.4, 0.4))
        tilt = pose._rot(0, math.radians(rng.uniform(-30, 30)))
        R, t = roll @ tilt @ R, roll @ tilt @ t
        # 16 spp: the fewest that camsim's default sampler stratifies here (auto: multijitter from 16 per pass)
        _, gray = _render_gray(mi, CHECKER, R, t, LENS, spp=16)
        found = detect_checkerboard(gray, (9, 6))
        if found is None:
            continue
        truth, _ = L.kb_project(LENS.K, TUM, R, t, target_points_world(CHECKER))
        if np.abs(found - truth).mean() > np.abs(found[::-1] - truth).mean():
            found = found[::-1]
        dets.append(BoardDetection(np.arange(54), found, obj))
    assert len(dets) >= 6
    result = calibrate_points([d.object_points for d in dets], [d.corners for d in dets], LENS.resolution,
                              model="fisheye")
    K, kb = result.K, result.coefficients
    assert result.rms_px < 0.1
    np.testing.assert_allclose(K[[0, 1, 0, 1], [0, 1, 2, 2]], LENS.K[[0, 1, 0, 1], [0, 1, 2, 2]], atol=1.0)
    theta = np.radians(np.linspace(1, 75, 60))
    gap_px = LENS.K[0, 0] * np.abs(L.kb_theta_d(theta, kb) - L.kb_theta_d(theta, TUM))
    assert gap_px.max() < 0.3, gap_px.max()


def test_fisheye_config_is_checked(tmp_path, capsys):
    bad = [({"model": "kannala_brandt", "p1": 0.01}, "kannala_brandt has no tangential terms"),
           ({"k4": 0.01}, "k4: is a kannala_brandt"),
           ({"preset": "tum_vi_cam0", "model": "brown_conrady"}, "is a kannala_brandt calibration"),
           ({"model": "kannala_brandt", "k1": -0.5}, "stops increasing")]
    for dist, words in bad:
        cfg = tiny_config(**{"camera.distortion": dist, "camera.focal_length_mm": 1.0})
        line = refused(["validate", write_config(tmp_path / "c.yaml", cfg)], capsys, words)
        assert "camera.distortion" in line, line
    # a field of view beyond 180 degrees is refused: 32 px of 40 um behind a 0.2 mm lens
    cfg = tiny_config(**{"camera.distortion": "tum_vi_cam0", "camera.focal_length_mm": 0.2,
                         "camera.focus_distance_m": 1.0})
    refused(["validate", write_config(tmp_path / "c.yaml", cfg)], capsys, "beyond 180 deg")
