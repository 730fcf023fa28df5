"""Lens aberrations against their analytic answers: Brown-Conrady inversion (Newton, dense check against OpenCV),
distorted renders against the truth projection, irradiance cos^4 / det J, longitudinal CA against the lensmaker
scaling, the hero wavelength (unbiased, its noise cost), the vignetting stop against the two-circle overlap, and
calibration recovering the distortion and the lateral CA."""
from __future__ import annotations

import json
import math

import cv2
import numpy as np
import pytest

from camsim.optics import lens as lm
from camsim.optics import poses as pose, spectra
from camsim.optics.thin_lens import ThinLensCamera
from camsim.optics.targets import target_points_world
from camsim.renderer import render, scene

DISTORTED_CAMERA = dict(focal_length_m=0.004, f_number=4.0, focus_distance_m=0.28, pixel_pitch_m=(7.5e-6, 7.5e-6),
                        resolution=(640, 480))  # scenes/calibration_distorted.yaml at CI size


def _grid(K, size, n=300):
    u, v = np.meshgrid(np.linspace(0, size[0] - 1, n), np.linspace(0, size[1] - 1, n))
    return u.ravel(), v.ravel()


@pytest.mark.parametrize("name", sorted(lm.DISTORTION_PRESETS))
@pytest.mark.parametrize("camera", ["default", "distorted"])
def test_newton_inversion_converges_to_a_micropixel_and_agrees_with_opencv(name, camera):
    lens = (ThinLensCamera(0.008, 4.0, 0.6, (3.75e-6, 3.75e-6), (1280, 960)) if camera == "default"
            else ThinLensCamera(**DISTORTED_CAMERA))
    K, dist = lens.K, lm.preset_distortion(name)
    assert lm.invertibility_error(dist, K, lens.resolution) is None
    u, v = _grid(K, lens.resolution, n=150)
    xd, yd = (u - K[0, 2]) / K[0, 0], (v - K[1, 2]) / K[1, 1]
    x, y, det_j = lm.undistort(xd, yd, dist)
    fx_, fy_ = lm.distort(x, y, dist)
    residual_px = np.hypot((fx_ - xd) * K[0, 0], (fy_ - yd) * K[1, 1])
    assert residual_px.max() < 1e-6, residual_px.max()
    ref = cv2.undistortPoints(np.stack([u, v], 1).reshape(-1, 1, 2), K, np.array(dist),
                              criteria=(cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 500, 1e-15)).reshape(-1, 2)
    assert np.hypot(ref[:, 0] - x, ref[:, 1] - y).max() * K[0, 0] < 1e-6
    assert np.all(det_j > 0)


def test_distortion_jacobian_matches_finite_differences():
    dist = lm.preset_distortion("opencv_sample")
    x, y, h = np.array([0.3, -0.5, 0.1]), np.array([-0.2, 0.35, 0.6]), 1e-6
    a, b, c, d = lm.distortion_jacobian(x, y, dist)
    xp, yp = lm.distort(x + h, y, dist)
    xm, ym = lm.distort(x - h, y, dist)
    np.testing.assert_allclose([a, c], [(xp - xm) / (2 * h), (yp - ym) / (2 * h)], rtol=1e-7)
    xp, yp = lm.distort(x, y + h, dist)
    xm, ym = lm.distort(x, y - h, dist)
    np.testing.assert_allclose([b, d], [(xp - xm) / (2 * h), (yp - ym) / (2 * h)], rtol=1e-7, atol=1e-9)


def test_folding_distortion_is_rejected_by_the_config():
    from camsim import config

    base = {"targets": [{"type": "checkerboard"}], "views": {"generate": {}}}
    cfg = config.parse({**base, "camera": {"distortion": "wide_machine_vision"}})
    assert cfg.camera.distortion_coefficients == lm.preset_distortion("wide_machine_vision")
    with pytest.raises(config.ConfigError, match="folds over inside the image"):
        config.parse({**base, "camera": {"focal_length_mm": 3.0, "distortion": {"k1": -0.6}}})
    with pytest.raises(config.ConfigError, match="camera.distortion"):
        config.parse({**base, "camera": {"distortion": "fisheye"}})
    with pytest.raises(config.ConfigError, match="glass"):
        config.parse({**base, "camera": {"chromatic_aberration": {"glass": "unobtainium"}}})


@pytest.mark.parametrize("glass", sorted(lm.GLASSES))
def test_sellmeier_glasses_give_their_catalogue_nd_and_abbe_number(glass):
    n_d, v_d = lm.glass_nd_vd(glass)
    assert n_d == pytest.approx(lm.GLASSES[glass]["n_d"], abs=2e-5)
    assert v_d == pytest.approx(lm.GLASSES[glass]["V_d"], abs=0.05)
    # The Cauchy fit through that n_d and V_d has exactly them (n_d and n_F - n_C), and between 450 and 650 nm
    # stays within 7 % of the glass's dispersion n_F - n_C of the Sellmeier index (the two-term fit's limit).
    assert lm.glass_nd_vd((n_d, v_d)) == pytest.approx((n_d, v_d), rel=1e-12)
    n_f, n_c = lm.refractive_index([lm.LAMBDA_F_NM, lm.LAMBDA_C_NM], glass)
    wl = np.linspace(450, 650, 21)
    assert np.abs(lm.refractive_index(wl, (n_d, v_d)) - lm.refractive_index(wl, glass)).max() < 0.07 * (n_f - n_c)


def _f2_index(wavelength_nm):
    """SCHOTT F2 from its data sheet, written out here (not camsim's table): Sellmeier
    n^2 = 1 + sum B_i l^2 / (l^2 - C_i), l in um."""
    l2 = (wavelength_nm * 1e-3) ** 2
    b, c = (1.34533359, 0.209073176, 0.937357162), (0.00997743871, 0.0470450767, 111.886764)
    return math.sqrt(1 + sum(bi * l2 / (l2 - ci) for bi, ci in zip(b, c)))


def test_power_ratio_follows_the_lensmaker_equation():
    """The renderer's dispersion table f_d / f(lambda) for F2 against the lensmaker equation of a biconvex
    singlet R1 = -R2 = R, 1/f = (n - 1) 2 / R, with n from the data-sheet Sellmeier written out in _f2_index:
    the ratio depends only on n, and blue (shorter f) focuses a nearer object on the sensor."""
    radius_m = 0.0082
    f_d = 1.0 / ((_f2_index(587.5618) - 1.0) * 2.0 / radius_m)
    for wl in (420.0, 450.0, 587.5618, 656.2725, 700.0):
        f_lensmaker = 1.0 / ((_f2_index(wl) - 1.0) * 2.0 / radius_m)
        assert lm.power_ratio(wl, "F2") == pytest.approx(f_d / f_lensmaker, rel=1e-9)
    assert lm.power_ratio(450.0, "F2") > 1.0 > lm.power_ratio(650.0, "F2")


def test_circle_overlap_area_limits():
    r = 1.3
    assert lm.circle_overlap_area(r, 2.0, 0.1) == pytest.approx(math.pi * r * r)     # contained
    assert lm.circle_overlap_area(r, 1.0, 2.4) == 0.0                                # disjoint
    assert lm.circle_overlap_area(r, r, r) == pytest.approx((2 * math.pi / 3 - math.sqrt(3) / 2) * r * r)
    # Monte Carlo on a dense grid for a generic pair.
    xs = np.linspace(-1.3, 1.3, 2001)
    X, Y = np.meshgrid(xs, xs)
    inside = (X ** 2 + Y ** 2 <= 1.3 ** 2) & ((X - 1.1) ** 2 + Y ** 2 <= 0.8 ** 2)
    assert lm.circle_overlap_area(1.3, 0.8, 1.1) == pytest.approx(inside.sum() * (xs[1] - xs[0]) ** 2, rel=2e-3)


# --- renders ----------------------------------------------------------------------------------------------------

def _flat_scene(mi, distance_m=0.5, size_m=10.0):
    emitter = {"type": "emitter", "size_m": (size_m, size_m), "illuminant": "D65", "luminance_cd_m2": 100.0,
               "position_m": (0.0, 0.0, distance_m), "rotation_deg": (0.0, 0.0, 0.0)}
    return scene.build(mi, {"illumination": {"illuminant": "D65", "illuminance_lux": 0.0, "direction": (0, 0, 1)},
                            "targets": [emitter]}, spectra.wavelength_grid())


def _flat_band():
    wl = spectra.wavelength_grid()
    return [(wl, np.ones_like(wl))]


def _board_scene(mi):
    board = {"type": "checkerboard", "inner_corners": (9, 6), "square_mm": 25.0, "margin_squares": 1,
             "white_reflectance": 0.85, "black_reflectance": 0.04, "position_m": (0, 0, 0),
             "rotation_deg": (0, 0, 0)}
    sc = scene.build(mi, {"illumination": {"illuminant": "D65", "illuminance_lux": 500, "direction": (0, 0, 1)},
                          "targets": [board]}, spectra.wavelength_grid())
    return board, sc


def test_distorted_render_lands_on_the_truth_projection(mi):
    """Corners detected in renders through the opencv_sample lens against cv2.projectPoints with its dist."""
    from camsim.calibrate.detect import detect_checkerboard

    lens = ThinLensCamera(**DISTORTED_CAMERA, distortion=lm.preset_distortion("opencv_sample"))
    board, sc = _board_scene(mi)
    pts = target_points_world(board)
    residuals, shift = [], []
    for position in [(0.1, 0.06, -0.25), (0.3, 0.2, -0.2), (-0.1, -0.05, -0.22)]:
        R, t = pose.look_at(position, pts.mean(axis=0) + [0.04, 0.03, 0])
        # 36 spp: the count the stratified sampler rendered when this asked for 32 (it rounds up to a square)
        img = render.render(mi, sc, render.make_sensor(mi, lens, R, t, _flat_band(), spp=36), seed=5)[..., 0]
        found = detect_checkerboard(np.clip(img / img.max() * 65535, 0, 65535).astype(np.uint16), (9, 6))
        rvec = cv2.Rodrigues(R)[0]
        proj = cv2.projectPoints(pts, rvec, t, lens.K, np.array(lens.distortion))[0].reshape(-1, 2)
        pinhole = cv2.projectPoints(pts, rvec, t, lens.K, None)[0].reshape(-1, 2)
        residuals.append(found - proj)
        shift.append(np.abs(pinhole - proj).max())
    d = np.concatenate(residuals)
    rms = math.sqrt((d ** 2).sum(axis=1).mean())
    assert rms < 0.05, rms
    assert min(shift) > 5.0  # the distortion moves corners by pixels, so 0.05 px is a sharp test of it


@pytest.mark.parametrize("preset", ["opencv_sample", "rgbd_pincushion"])
def test_flat_field_falls_off_as_cos4_over_det_j(mi, preset):
    """A uniform emitter through a distorted lens: irradiance ~ cos^4(theta) / det J, theta the field angle of the
    undistorted ray (x, y, 1) and J the Jacobian of the Brown-Conrady map there (the flux of an area dA lands on
    det J dA). Independent of camsim.optics.lens: (x, y) from cv2.undistortPoints iterated to 1e-12 (residual
    1e-12 px), det J by central differences of the forward map written out here (h = 1e-6: truncation ~h^2,
    rounding ~1e-16 / h, both below 1e-9), each pixel's model averaged over its area (4 x 4 sub-points: the box
    filter integrates it; at pixel centres alone the corners read 2-4e-4 off)."""
    dist = lm.preset_distortion(preset)
    lens = ThinLensCamera(0.004, 4.0, 0.5, (30e-6, 30e-6), (160, 120), distortion=dist)
    R, t = pose.look_at((0, 0, 0), (0, 0, 1))
    img = render.render(mi, _flat_scene(mi), render.make_sensor(mi, lens, R, t, _flat_band(), spp=256),
                        seed=2)[..., 0].astype(np.float64)
    K = lens.K
    k1, k2, p1, p2, k3 = dist

    def forward(x, y):  # Brown-Conrady, OpenCV's order [k1, k2, p1, p2, k3]
        r2 = x * x + y * y
        radial = 1.0 + k1 * r2 + k2 * r2 ** 2 + k3 * r2 ** 3
        return (x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x),
                y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y)

    def model(u, v):  # (cos^4 theta / det J, det J) at pixel positions u, v (OpenCV convention)
        pts = np.stack([np.ravel(u), np.ravel(v)], axis=-1).reshape(-1, 1, 2).astype(np.float64)
        xy = cv2.undistortPoints(pts, K, np.array(dist), R=None, P=None,
                                 criteria=(cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 100, 1e-12))
        x, y = xy.reshape(-1, 2).T
        h = 1e-6
        (xd_px, yd_px), (xd_mx, yd_mx) = forward(x + h, y), forward(x - h, y)
        (xd_py, yd_py), (xd_my, yd_my) = forward(x, y + h), forward(x, y - h)
        det_j = ((xd_px - xd_mx) * (yd_py - yd_my) - (xd_py - xd_my) * (yd_px - yd_mx)) / (2.0 * h) ** 2
        return (1.0 / (1.0 + x * x + y * y) ** 2 / det_j).reshape(np.shape(u)), det_j.reshape(np.shape(u))

    def area_mean(rows, cols):  # the model over pixels rows x cols, each averaged over 4 x 4 sub-points
        sub = (np.arange(4) + 0.5) / 4 - 0.5
        v, u = np.meshgrid((np.asarray(rows)[:, None] + sub).ravel(), (np.asarray(cols)[:, None] + sub).ravel(),
                           indexing="ij")
        return model(u, v)[0].mean()

    rows_c, cols_c = np.arange(58, 62), np.arange(78, 82)
    centre_px = img[58:62, 78:82]
    centre = centre_px.mean() / area_mean(rows_c, cols_c)

    def rel_sd(rows, cols):  # per-pixel relative scatter of the render about the model (its Monte Carlo noise)
        v, u = np.meshgrid(rows, cols, indexing="ij")
        flat = img[v, u] / model(u, v)[0]
        return flat.std(ddof=1) / flat.mean()

    # Tolerance: 4.5 standard errors of the ratio of the 3 x 3 block mean to the 4 x 4 centre mean, each pixel's
    # relative scatter (1.5e-5 on the axis, 4-6e-5 in the corners) measured about the model in a 7 x 7 window
    # (clipped at the border; a wrong model varies too slowly to inflate it there), plus the worst-case float32
    # rounding of each pixel's sum of 256 samples, 256 x 2^-24 per block.
    sd_centre = rel_sd(rows_c, cols_c)
    for (v, u) in [(1, 1), (1, 158), (118, 1), (118, 158), (60, 1)]:
        measured = img[v - 1:v + 2, u - 1:u + 2].mean() / centre
        expected = area_mean(np.arange(v - 1, v + 2), np.arange(u - 1, u + 2))
        sd = rel_sd(np.arange(max(v - 3, 0), min(v + 4, 120)), np.arange(max(u - 3, 0), min(u + 4, 160)))
        tol = 4.5 * math.sqrt(sd ** 2 / 9 + sd_centre ** 2 / 16) + 2 * 256 * 2.0 ** -24
        assert abs(measured / expected - 1) < tol, (v, u, measured / expected - 1, tol)
    det_j = model(np.array([1.0]), np.array([1.0]))[1][0]
    if preset == "opencv_sample":
        assert 1 / det_j > 1.15   # barrel: the corner is 15+ % brighter than cos^4 alone
    else:
        assert 1 / det_j < 0.9    # pincushion: 10+ % darker


def _disc_edge_width(c_px, level=0.02):
    """Width between the ``level`` and 1 - ``level`` points of the edge spread of a uniform disc of diameter c:
    c (1 - h/r), h the segment height whose area is ``level`` of the disc."""
    from scipy.optimize import brentq

    h = brentq(lambda h: (np.arccos(1 - h) - (1 - h) * np.sqrt(2 * h - h * h)) / np.pi - level, 1e-9, 1.0)
    return c_px * (1.0 - h)


def _edge_width_px(img, row_band):
    profile = img[row_band].mean(axis=0)
    profile = profile / profile[140:180].mean()
    right = profile[160:]
    return np.count_nonzero((right > 0.02) & (right < 0.98))


def test_longitudinal_ca_blur_follows_the_lensmaker_focus_shift(mi):
    """An F2 singlet focused at s for 587.6 nm: an object at s is blurred by c = A d1 |1/s - 1/s(lambda)|.
    Independent of camsim's optics: lensmaker 1/f(l) = (n(l) - 1) / (n_d - 1) / f_d for a thin singlet, the
    sensor at d1 = 1 / (1/f_d - 1/s), and s(l) = 1 / (1/f(l) - 1/d1) the distance in focus at l."""
    lens = ThinLensCamera(0.008, 2.0, 0.3, (2.5e-6, 2.5e-6), (320, 24), glass="F2")  # a strip
    emitter = {"type": "emitter", "size_m": (0.02, 0.02), "illuminant": "E", "luminance_cd_m2": 100.0,
               "position_m": (0.0, 0.0, 0.3), "rotation_deg": (0.0, 0.0, 0.0)}
    sc = scene.build(mi, {"illumination": {"illuminant": "D65", "illuminance_lux": 0.0, "direction": (0, 0, 1)},
                          "targets": [emitter]}, spectra.wavelength_grid())
    R, t = pose.look_at((0, 0, 0), (0, 0, 1))
    for wl in (420.0, 587.5618, 700.0):
        band = [(np.array([wl - 1.5, wl - 1.0, wl + 1.0, wl + 1.5]), np.array([0.0, 1.0, 1.0, 0.0]))]
        img = render.render(mi, sc, render.make_sensor(mi, lens, R, t, band, spp=256), seed=4)[..., 0]
        d1 = 1 / (1 / 0.008 - 1 / 0.3)
        f_wl = 0.008 * (_f2_index(587.5618) - 1) / (_f2_index(wl) - 1)
        s_wl = 1 / (1 / f_wl - 1 / d1)
        c_px = (0.008 / 2.0) * d1 * abs(1 / 0.3 - 1 / s_wl) / 2.5e-6
        width = _edge_width_px(img, slice(4, 20))
        assert abs(width - _disc_edge_width(c_px)) <= 2.0, (wl, width, c_px)
        if wl != 587.5618:
            assert c_px > 8


def test_hero_wavelength_is_unbiased_and_its_noise_cost(mi):
    """One wavelength per ray (lateral CA on, but zero at the image centre) against Mitsuba's four: the same
    mean, and the variance ratio at the same spp (printed; the figure in the report)."""
    wl = spectra.wavelength_grid()
    from camsim.sensor.model import SensorModel

    weights, _ = SensorModel(cfa_pattern=None).bands(wl)
    bands = [(wl, weights[:, c]) for c in range(3)]
    sc = _flat_scene(mi)
    R, t = pose.look_at((0, 0, 0), (0, 0, 1))
    out = {}
    ratios = {}
    for sampler, spp in (("independent", 4), ("multijitter", 16)):
        for key, kw in (("four", {}), ("hero", {"lateral_ca_per_100nm": 1e-9})):
            lens = ThinLensCamera(0.008, 4.0, 0.5, (30e-6, 30e-6), (64, 48), pinhole=True, **kw)
            img = render.render(mi, sc, render.make_sensor(mi, lens, R, t, bands, spp=spp, sampler=sampler,
                                                           irradiance_weight=False), seed=9)
            out[key] = img.reshape(-1, 3).astype(np.float64)
        mean_four, mean_hero = out["four"].mean(axis=0), out["hero"].mean(axis=0)
        se = out["hero"].std(axis=0) / math.sqrt(len(out["hero"]))
        assert np.all(np.abs(mean_hero - mean_four) < 4 * se + 1e-4 * mean_four), (mean_hero, mean_four, se)
        ratios[sampler, spp] = out["hero"].var(axis=0) / out["four"].var(axis=0)
        print(f"hero-wavelength pixel variance / four-wavelength, R G B, {sampler} {spp} spp: "
              f"{np.round(ratios[sampler, spp], 1)}")
    # Four stratified lanes beat one wavelength by far more than 4x: lanes are the wavelength strata.
    assert np.all(ratios["independent", 4] > 4.0)


def test_lateral_ca_conserves_each_wavelengths_flux(mi):
    """Lateral CA scales a wavelength's image by m(lambda) = 1 + c (lambda - lambda_d) / 100 nm about the
    principal point; the lens passes the same flux, so the irradiance falls by m^2 (spread over m^2 the area) and
    the flux on the sensor does not change. A uniform emitter square (E, flat spectrum) of half-width a in
    normalised coordinates, its whole image inside a 64 x 64 pinhole render, in a 2.5 nm band at 420 nm, the d
    line and 700 nm: the film summed over all pixels times the pixel's normalised area (p / d1)^2 must be the
    band radiance times the integral of cos^4 over the undistorted square, 4 a / q atan(a / q) with q = sqrt(1 +
    a^2), at every wavelength (the box filter integrates each pixel: no sampling error). With c = 0.05 per 100 nm
    the image is 0.916x at 420 nm and 1.056x at 700 nm: a 1/m weight instead of 1/m^2 reads 8.4 % low and 5.6 %
    high. Tolerance: 4.5 standard errors of the sum, from two independent renders (the variance of a pixel's mean
    of two is (A - B)^2 / 4 in expectation; only the emitter's edge pixels vary), plus float32 accumulation."""
    c_per_100nm, distance_m, half_m, spp = 0.05, 0.5, 0.022, 64
    lens = ThinLensCamera(0.008, 4.0, distance_m, (30e-6, 30e-6), (64, 64), pinhole=True,
                          lateral_ca_per_100nm=c_per_100nm)
    emitter = {"type": "emitter", "size_m": (2 * half_m, 2 * half_m), "illuminant": "E", "luminance_cd_m2": 100.0,
               "position_m": (0.0, 0.0, distance_m), "rotation_deg": (0.0, 0.0, 0.0)}
    wl = spectra.wavelength_grid()
    sc = scene.build(mi, {"illumination": {"illuminant": "D65", "illuminance_lux": 0.0, "direction": (0, 0, 1)},
                          "targets": [emitter]}, wl)
    radiance = spectra.illuminant_spd("E", wl, 100.0)   # W m^-2 sr^-1 nm^-1 on the scene's grid
    assert np.ptp(radiance) <= 1e-12 * radiance[0]         # E is flat: a band's integral is its width x this
    a = half_m / distance_m
    q = math.sqrt(1 + a * a)
    expected = 2.5 * radiance[0] * 4 * a / q * math.atan(a / q)
    pixel_area = lens.pixel_pitch_m[0] * lens.pixel_pitch_m[1] / lens.image_distance_m ** 2
    R, t = pose.look_at((0, 0, 0), (0, 0, 1))
    for centre in (420.0, lm.LAMBDA_D_NM, 700.0):
        band = [(np.array([centre - 1.5, centre - 1.0, centre + 1.0, centre + 1.5]), np.array([0.0, 1.0, 1.0, 0.0]))]
        a_img, b_img = (render.render(mi, sc, render.make_sensor(mi, lens, R, t, band, spp=spp),
                                      seed=s)[..., 0].astype(np.float64) for s in (1, 2))
        mean = 0.5 * (a_img + b_img)
        assert not (mean[[0, -1]].any() or mean[:, [0, -1]].any())  # the whole image lies inside the film
        flux = mean.sum() * pixel_area
        se = math.sqrt((np.square(a_img - b_img) / 4).sum()) * pixel_area
        tol = 4.5 * se + 2 * spp * 2.0 ** -24 * expected
        print(f"\n{centre:.1f} nm: flux / expected - 1 = {flux / expected - 1:+.2e} (tolerance {tol / expected:.2e})")
        assert abs(flux - expected) < tol, (centre, flux / expected - 1, tol / expected)
        m = lm.lateral_magnification(centre, c_per_100nm)
        assert abs(m - 1) * expected > 10 * tol or centre == lm.LAMBDA_D_NM  # power against a 1/m weight


def test_vignetting_stop_matches_two_circle_overlap(mi):
    """The rendered fraction of each pixel's bundle that passes the stop against the two-circle overlap of the
    truth (camsim.optics.lens.vignetting_fraction). Focused at 0.1 m, the bundle at the stop 8 mm in front has
    narrowed to 0.92 of the pupil, so the convergence is part of what is checked. Tolerance: each column's
    fraction is a mean over 13 rows x 1024 samples, each passing or not: 5 binomial standard errors."""
    lens_kw = dict(focal_length_m=0.008, f_number=2.0, focus_distance_m=0.1, pixel_pitch_m=(30e-6, 30e-6),
                   resolution=(160, 13))   # a strip through the axis
    stop = (2.5e-3, 8e-3)   # 2.5 mm radius, 8 mm in front of the 2 mm-radius pupil
    R, t = pose.look_at((0, 0, 0), (0, 0, 1))
    sc = _flat_scene(mi)
    free = render.render(mi, sc, render.make_sensor(mi, ThinLensCamera(**lens_kw), R, t, _flat_band(),
                                                    spp=1024, irradiance_weight=False), seed=3)[..., 0]
    lens = ThinLensCamera(**lens_kw, vignetting_stop_m=stop)
    cut = render.render(mi, sc, render.make_sensor(mi, lens, R, t, _flat_band(), spp=1024, irradiance_weight=False),
                        seed=3)[..., 0]
    u = np.arange(80, 160, 2)
    tan_field = np.hypot((u - lens.K[0, 2]) / lens.K[0, 0], (np.arange(13)[:, None] - lens.K[1, 2]) / lens.K[1, 1])
    expected = lm.vignetting_fraction(tan_field, lens.aperture_radius_m, lens.focus_distance_m, *stop).mean(axis=0)
    measured = cut[:, u].mean(axis=0) / free[:, u].mean(axis=0)
    assert expected.max() == pytest.approx(1.0) and expected.min() < 0.6   # from unvignetted to nearly half cut
    se = np.sqrt(expected * (1 - expected) / (13 * 1024))
    assert np.all(np.abs(measured - expected) <= 5 * se + 1e-6), np.max(np.abs(measured - expected) / (se + 1e-9))


def test_configured_vignetting_stop_reaches_the_truth_and_the_renderer():
    """camera.vignetting_stop in mm: the lens, the truth record (camera.json) and the camera plugin's properties
    carry the same radius and distance (SI inside), not a diameter or a distance behind the lens."""
    from camsim import config
    from camsim.assemble import lens_of

    cfg = config.parse({"camera": {"vignetting_stop": {"radius_mm": 2.5, "distance_mm": 8.0}},
                        "targets": [{"type": "emitter"}],
                        "views": {"poses": [{"position_m": [0, 0, -0.6], "look_at_m": [0, 0, 0]}]}})
    lens = lens_of(cfg)
    assert lens.vignetting_stop_m == pytest.approx((2.5e-3, 8e-3), rel=1e-12)
    assert lens.lens_record()["vignetting_stop"] == pytest.approx({"radius_mm": 2.5, "distance_mm": 8.0}, rel=1e-12)
    props = render.aberration_properties(lens)
    assert (props["stop_radius_m"], props["stop_distance_m"]) == pytest.approx((2.5e-3, 8e-3), rel=1e-12)


def test_new_aberration_values_reuse_the_compiled_kernel(mi):
    import drjit as dr

    sc = _flat_scene(mi, 1.0, 1.0)
    R, t = pose.look_at((0, 0, 0), (0, 0, 1))

    def render_once(**kw):
        lens = ThinLensCamera(0.008, 4.0, 0.6, (30e-6, 30e-6), (64, 48), **kw)
        render.render(mi, sc, render.make_sensor(mi, lens, R, t, _flat_band(), spp=4), seed=0)

    render_once(distortion=(-0.2, 0.05, 0.001, 0.0, 0.01), glass="N-BK7", lateral_ca_per_100nm=0.003,
                vignetting_stop_m=(3e-3, 5e-3))
    dr.set_flag(dr.JitFlag.KernelHistory, True)
    dr.kernel_history_clear()
    render_once(distortion=(0.1, -0.02, 0.0, 0.002, 0.0), glass=(1.6, 40.0), lateral_ca_per_100nm=-0.001,
                vignetting_stop_m=(2e-3, 9e-3))
    history = [k for k in dr.kernel_history() if k.get("type") == dr.KernelType.JIT]
    dr.set_flag(dr.JitFlag.KernelHistory, False)
    assert history and all(k["cache_hit"] for k in history)


# --- calibration recovers the lens -------------------------------------------------------------------------------

def _distorted_ci_config(**overrides):
    from conftest import ci_sized_config

    return ci_sized_config("calibration_distorted.yaml", **overrides)


@pytest.mark.heavy
def test_calibration_recovers_the_distortion(tmp_path):
    from camsim.cli import main
    from conftest import write_config

    config = write_config(tmp_path / "scene.yaml", _distorted_ci_config())
    assert main(["run", str(config), "--out", str(tmp_path / "out"), "--quiet"]) == 0
    data = json.loads((tmp_path / "out" / "calibration" / "geometric.json").read_text())
    rows = {r["parameter"]: r for r in data["comparison"]}
    assert rows["k1"]["truth"] == pytest.approx(lm.preset_distortion("opencv_sample")[0])
    for name in ("fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2", "k3"):
        assert abs(rows[name]["error_over_std"]) < 3.0, (name, rows[name])
    assert abs(rows["k1"]["error"]) < 0.01 * abs(rows["k1"]["truth"])
    # The truth lands on the detections within the 0.05 px, as closely as the fitted model does: corner
    # noise only (0.045 px here at 32 spp; it was 0.057 px at 16 spp, where render noise doubled the corner noise).
    assert data["truth_reprojection_rms_px"] < 0.05
    assert data["truth_reprojection_rms_px"] < 1.1 * data["rms_px"]
    assert data["projection_rms_px"] < 0.5


@pytest.mark.heavy
def test_per_channel_calibration_measures_lateral_ca(tmp_path):
    from camsim.cli import main
    from conftest import small_calibration_config, write_config

    cfg = small_calibration_config(**{"camera.chromatic_aberration": {"lateral_ca_per_100nm": 0.004},
                                      "calibration.per_channel": True, "views.generate.count": 10})
    config = write_config(tmp_path / "scene.yaml", cfg)
    assert main(["run", str(config), "--out", str(tmp_path / "out"), "--quiet"]) == 0
    data = json.loads((tmp_path / "out" / "calibration" / "per_channel.json").read_text())
    expected = data["magnification_expected"]["R"] - data["magnification_expected"]["B"]
    measured = data["magnification_from_corners"]["R"] - data["magnification_from_corners"]["B"]
    assert expected == pytest.approx(0.004 * 1.2, rel=0.2)   # R and B centroids ~120 nm apart
    assert measured == pytest.approx(expected, rel=0.10)
    assert "relative magnification against G" in (tmp_path / "out" / "calibration" / "summary.txt").read_text()


def _synthetic_views(K, dist, n=8, seed=3):
    """Board corners projected exactly from n poses (camera 0.3-0.4 m away, tilted up to 30 deg)."""
    from camsim.calibrate.geometric import board_object_points

    rng = np.random.default_rng(seed)
    obj = board_object_points((9, 6), 0.025).astype(np.float64)
    views = []
    for _ in range(n):
        R, t = pose.look_at(obj.mean(axis=0) + rng.uniform(-0.15, 0.15, 3) * [1, 1, 0] + [0, 0, -0.35],
                            obj.mean(axis=0))
        views.append((R, t, cv2.projectPoints(obj, cv2.Rodrigues(R)[0], t, K, np.asarray(dist))[0].reshape(-1, 2)))
    return views


def test_per_channel_magnification_recovers_an_exact_scale():
    from camsim.calibrate.per_channel import calibrate_channels

    K = np.array([[1080.0, 0, 321.0], [0, 1080.0, 238.0], [0, 0, 1]])
    dist = lm.preset_distortion("zhang_msr")
    m = {"R": 1.003, "G": 1.0, "B": 0.9975}
    corners = [[K[:2, 2] + m[c] * (uv - K[:2, 2]) for c in "RGB"] for _, _, uv in _synthetic_views(K, dist)]
    result = calibrate_channels(corners, (640, 480), ("R", "G", "B"), (9, 6), 25.0)
    for c in "RGB":
        assert result.magnification_from_corners[c] == pytest.approx(m[c] - 1.0, abs=1e-6)
        assert result.results[c].K[0, 0] == pytest.approx(1080.0 * m[c], rel=1e-5)
    assert "relative magnification against G" in result.summary()
    with pytest.raises(ValueError, match="at least 3"):
        calibrate_channels(corners[:2] + [None], (640, 480), ("R", "G", "B"), (9, 6), 25.0)


def test_truth_reprojection_rms_sees_a_missing_distortion():
    from camsim.calibrate.camera_model import CameraModel, View
    from camsim.calibrate.compare import truth_reprojection_rms
    from camsim.calibrate.geometric import calibrate_camera

    K = np.array([[1080.0, 0, 319.5], [0, 1080.0, 239.5], [0, 0, 1]])
    dist = np.array(lm.preset_distortion("zhang_msr"))
    views = _synthetic_views(K, dist)
    est = calibrate_camera([uv for *_, uv in views], (640, 480), (9, 6), 0.025)
    truth = CameraModel((640, 480), K, dist, [View(f"view_{k:03d}", R, t) for k, (R, t, _) in enumerate(views)])
    assert truth_reprojection_rms(est, truth) < 1e-4   # the float32 rounding of corners (~3e-5 px at 600 px)
    no_dist = CameraModel((640, 480), K, np.zeros(5), truth.views)
    assert truth_reprojection_rms(est, no_dist) > 1.0


@pytest.mark.parametrize("name", ["opencv_sample", "rgbd_pincushion"])
def test_newton_in_the_kernel_precision_matches_float64(mi, name):
    """The plugin runs the same Newton code on Dr.Jit float32: it agrees with the float64 solution to float32
    rounding of the coordinates (8e-5 px measured, 400 px from the axis), over a dense grid of the image."""
    lens = ThinLensCamera(**DISTORTED_CAMERA)
    K, dist = lens.K, lm.preset_distortion(name)
    u, v = _grid(K, lens.resolution, n=200)
    xd, yd = (u - K[0, 2]) / K[0, 0], (v - K[1, 2]) / K[1, 1]
    x64, y64, _ = lm.undistort(xd, yd, dist)
    x32, y32, _ = lm.undistort(mi.Float(xd), mi.Float(yd), [mi.Float(c) for c in dist])
    err_px = np.hypot(np.array(x32) - x64, np.array(y32) - y64) * K[0, 0]
    assert err_px.max() < 2e-4, err_px.max()
