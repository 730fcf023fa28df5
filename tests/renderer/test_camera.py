"""The renderer against analytic answers: field of view (focus breathing), the camera equation with cos^4
falloff, ground-truth projection of board corners onto detected corners, the spectral cube, kernel reuse."""
from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.constants as const

from camsim.optics import poses as pose, spectra
from camsim.optics.thin_lens import ThinLensCamera
from camsim.optics.targets import target_points_world
from camsim.renderer import pose as renderer_pose
from camsim.renderer import render, scene


def _lens(focus_m, resolution=(320, 240), pitch=15e-6, **kw):
    return ThinLensCamera(0.008, 4.0, focus_m, (pitch, pitch), resolution, **kw)


def _emitter(width_m, height_m, distance_m, luminance=100.0, illuminant="D65"):
    return {"type": "emitter", "size_m": (width_m, height_m), "illuminant": illuminant,
            "luminance_cd_m2": luminance, "position_m": (0.0, 0.0, distance_m), "rotation_deg": (0.0, 0.0, 0.0)}


def _scene(mi, targets, lux=0.0):
    return scene.build(mi, {"illumination": {"illuminant": "D65", "illuminance_lux": lux, "direction": (0, 0, 1)},
                            "targets": targets}, spectra.wavelength_grid())


def _flat_band():
    wl = spectra.wavelength_grid()
    return [(wl, np.ones_like(wl))]


def _edges(profile):
    """Sub-pixel left/right edge of a bright bar in a box-filtered row (OpenCV pixel centres at integers):
    the partially covered pixel's value over the neighbouring plateau is the covered fraction."""
    inside = np.nonzero(profile > 0.5 * profile.max())[0]
    left, right = inside[0], inside[-1]
    plateau_l = profile[left + 2:left + 6].mean()
    plateau_r = profile[right - 5:right - 1].mean()
    # Pixel i spans [i - 0.5, i + 0.5]; include the partial pixel outside the 50% run when there is one.
    frac_l = profile[left - 1] / plateau_l
    frac_r = profile[right + 1] / plateau_r
    cover_l = profile[left] / plateau_l
    cover_r = profile[right] / plateau_r
    x_left = left - 0.5 + (1 - cover_l) - frac_l
    x_right = right + 0.5 - (1 - cover_r) + frac_r
    return x_left, x_right


@pytest.mark.parametrize("focus_m", [0.25, 3.0])
def test_field_of_view_measured_matches_thin_lens(mi, focus_m):
    lens = _lens(focus_m)
    sensor_w, _ = lens.sensor_size_m
    field_w = focus_m * sensor_w / lens.image_distance_m
    width, height = 0.5 * field_w, 0.3 * field_w
    sc = _scene(mi, [_emitter(width, height, focus_m)])
    R, t = pose.look_at((0, 0, 0), (0, 0, 1))
    img = render.render(mi, sc, render.make_sensor(mi, lens, R, t, _flat_band(), spp=64), seed=3)[..., 0]
    rows = img[100:140]
    widths = np.array([np.subtract(*_edges(r)[::-1]) for r in rows])
    width_px = widths.mean()
    d1_measured = width_px * lens.pixel_pitch_m[0] * focus_m / width
    # Thin lens written out (not lens.fov_deg): 2 atan(W p / (2 d1)), d1 = f s / (s - f), W = 320 px, p = 15 um.
    f, s, p, w_px = 0.008, focus_m, 15e-6, 320
    fov_measured = math.degrees(2 * math.atan(w_px * p / (2 * d1_measured)))
    fov_thin_lens = math.degrees(2 * math.atan(w_px * p / (2 * f * s / (s - f))))
    # 2e-4: the sub-pixel edge estimate reads the width 4.4e-5 short at both focus settings (a systematic of the
    # 64-sample box-filtered edge pixels: the 40 rows' standard error is 4e-7), and a hundredth of the breathing.
    assert fov_measured == pytest.approx(fov_thin_lens, rel=2e-4)
    # The breathing d1(s) / d1(inf) - 1 = f / (s - f) is 3.3 % at 0.25 m and 0.27 % at 3 m, above this tolerance.
    assert f / (s - f) > (0.02 if focus_m < 1 else 0.002)


def _analytic_electrons(lens, wavelengths, radiance, qe, exposure_s):
    """pi/(4 N^2) (f/d1)^2 t A_pix integral L(lambda) QE(lambda) lambda/(h c) dlambda, per channel, on the axis.

    Mitsuba evaluates the emitter's spectrum and the film's band response as linear interpolants of their tables,
    so the integral is the exact one of the product of two piecewise-linear functions: on [a, b] of width h,
    h/6 (2 L_a w_a + L_a w_b + L_b w_a + 2 L_b w_b) (the trapezoid rule of the product is 2e-4 off here)."""
    w = qe * (wavelengths * 1e-9 / (const.h * const.c))[:, None]
    L = radiance[:, None]
    h = np.diff(wavelengths)[:, None]
    integral = (h / 6 * (2 * L[:-1] * w[:-1] + L[:-1] * w[1:] + L[1:] * w[:-1] + 2 * L[1:] * w[1:])).sum(axis=0)
    g = math.pi / (4 * lens.f_number ** 2) * (lens.focal_length_m / lens.image_distance_m) ** 2
    return g * exposure_s * lens.pixel_pitch_m[0] * lens.pixel_pitch_m[1] * integral


def test_uniform_emitter_gives_camera_equation_electrons_and_cos4(mi):
    import colour
    from camsim.sensor.model import SensorModel

    lens = _lens(0.5, resolution=(160, 120), pitch=30e-6)
    wl = spectra.wavelength_grid()
    sensor = SensorModel(resolution=lens.resolution, pixel_pitch_m=lens.pixel_pitch_m, cfa_pattern=None,
                         shot_noise=False, read_noise=False, dark_noise=False)
    weights, band_scale = sensor.bands(wl)
    sc = _scene(mi, [_emitter(10.0, 10.0, 0.5, luminance=100.0)])
    R, t = pose.look_at((0, 0, 0), (0, 0, 1))
    cam = render.make_sensor(mi, lens, R, t, [(wl, weights[:, c]) for c in range(3)], spp=512)
    integrals = render.render(mi, sc, cam, seed=11)
    frame = sensor.expose(integrals, band_scale, lens.irradiance_factor, 0.01,
                          np.random.default_rng(0))
    e = frame.electrons_mean.astype(np.float64)

    # The emitter's spectral radiance built here from colour-science's tables, not from camsim.optics.spectra:
    # L(lambda) = S_D65(lambda) L_v / (K_m integral S_D65 V dlambda), K_m = 683.002 lm/W (CIE 15:2018), the integral
    # by the trapezoid rule on the 5 nm grid. V is tabulated 360-830 nm at 1 nm and D65 at 5 nm, so the grid
    # samples are table values; colour's D65 ends at 780 nm and np.interp holds its last value out to 830 nm.
    d65 = colour.SDS_ILLUMINANTS["D65"]
    lef = colour.colorimetry.SDS_LEFS_PHOTOPIC["CIE 1924 Photopic Standard Observer"]
    s_d65 = np.interp(wl, d65.wavelengths, d65.values)
    v = np.interp(wl, lef.wavelengths, lef.values)
    radiance = s_d65 * 100.0 / (683.002 * np.trapezoid(s_d65 * v, wl))
    # The same float64 sums in another order differ by ~1e-15; 1e-12 is rounding with margin (a K_m of 680: 4e-3).
    np.testing.assert_allclose(spectra.illuminant_spd("D65", wl, 100.0), radiance, rtol=1e-12, atol=0)
    sens = colour.MSDS_CAMERA_SENSITIVITIES["Nikon 5100 (NPL)"].copy().align(
        colour.SpectralShape(wl[0], wl[-1], 5.0), extrapolator_kwargs={"method": "Constant", "left": 0, "right": 0})
    qe = sens.values / sens.values.max() * sensor.peak_qe
    expected = _analytic_electrons(lens, wl, radiance, qe, 0.01)

    # cos^4 of each pixel's chief ray, tan(theta) = r / d1 from the principal point; the 8 x 8 centre block reaches
    # 0.95 deg off the axis (cos^4 = 0.99933, mean 0.99971), so the expectation carries it.
    K = lens.K
    vs, us = np.mgrid[0:lens.resolution[1], 0:lens.resolution[0]]
    r = np.hypot((us - K[0, 2]) * lens.pixel_pitch_m[0], (vs - K[1, 2]) * lens.pixel_pitch_m[1])
    cos4 = (lens.image_distance_m / np.hypot(r, lens.image_distance_m)) ** 4
    flat = e / cos4[..., None]  # uniform under the camera equation; its scatter is the render's Monte Carlo noise
    block = np.s_[56:64, 76:84]
    centre = e[block].reshape(-1, 3).mean(axis=0)
    n_centre = flat[block].size // 3
    rel_sd = flat[block].reshape(-1, 3).std(axis=0, ddof=1) / flat[block].reshape(-1, 3).mean(axis=0)
    # Tolerance: 4.5 standard errors of the block mean (from its own pixels' scatter, ~1e-5 to 5e-5) plus the
    # worst-case float32 rounding of Mitsuba's accumulation of 529 samples per pixel, 529 x 2^-24 = 3.2e-5.
    fp32 = 529 * 2.0 ** -24
    z_tol = 4.5 * rel_sd / math.sqrt(n_centre) + fp32
    np.testing.assert_array_less(np.abs(centre / (expected * cos4[block].mean()) - 1), z_tol)

    # cos^4 falloff: corner blocks (clipped at the image edge) against the centre, each expected as the mean cos^4
    # of its own pixels; tolerance 4.5 standard errors of the ratio (the centre block's relative scatter, which a
    # wrong falloff law does not inflate there, over both blocks' pixel counts) plus float32 rounding of each.
    for (v0, u0) in [(0, 0), (0, 159), (119, 0), (119, 159)]:
        corner_block = np.s_[max(v0 - 1, 0):v0 + 2, max(u0 - 1, 0):u0 + 2]
        corner = e[corner_block].reshape(-1, 3).mean(axis=0)
        n_corner = e[corner_block].size // 3
        predicted = cos4[corner_block].mean() / cos4[block].mean()
        tol = 4.5 * rel_sd * math.sqrt(1 / n_corner + 1 / n_centre) + 2 * fp32
        np.testing.assert_array_less(np.abs(corner / centre / predicted - 1), tol)
    assert predicted < 0.8  # a 22 % falloff; cos^3 instead of cos^4 would be 6.4 % off, over 50x the tolerance


def test_truth_projection_lands_on_detected_corners(mi):
    """Pins the half-pixel convention: renders of the board, detected, against K [R|t] projection."""
    import cv2
    from camsim.calibrate.detect import detect_checkerboard

    board = {"type": "checkerboard", "inner_corners": (9, 6), "square_mm": 25.0, "margin_squares": 1,
             "white_reflectance": 0.85, "black_reflectance": 0.04, "position_m": (0, 0, 0),
             "rotation_deg": (0, 0, 0)}
    lens = _lens(0.6, resolution=(1280, 960), pitch=3.75e-6)
    sc = _scene(mi, [board], lux=500)
    wl = spectra.wavelength_grid()
    pts = target_points_world(board)
    centre = pts.mean(axis=0)
    residuals = []
    for position in [(0.1, 0.0625, -0.6), (0.33, 0.2, -0.5), (-0.15, -0.05, -0.55)]:
        R, t = pose.look_at(position, centre)
        img = render.render(mi, sc, render.make_sensor(mi, lens, R, t, [(wl, np.ones_like(wl))], spp=16), seed=5)
        gray = np.clip(img[..., 0] / img.max() * 65535, 0, 65535).astype(np.uint16)
        found = detect_checkerboard(gray, (9, 6))
        assert found is not None
        proj, _ = cv2.projectPoints(pts, cv2.Rodrigues(R)[0], t, lens.K, None)
        proj = proj.reshape(-1, 2)
        # The detector's canonical order may start at either end of a symmetric pattern; align to the truth.
        if np.abs(found - proj).mean() > np.abs(found[::-1] - proj).mean():
            found = found[::-1]
        residuals.append(found - proj)
    d = np.concatenate(residuals)
    rms = math.sqrt((d ** 2).sum(axis=1).mean())
    assert rms < 0.08, rms
    assert np.all(np.abs(d.mean(axis=0)) < 0.05), d.mean(axis=0)


def test_spectral_cube_exr_layout_and_values(mi, tmp_path):
    import OpenEXR
    from colour.io.fichet2021 import PATTERN_FICHET2021
    import re

    from camsim.renderer import exr

    lens = _lens(0.5, resolution=(80, 60), pitch=60e-6)
    sc = _scene(mi, [_emitter(10.0, 10.0, 0.5, luminance=50.0, illuminant="A")])
    R, t = pose.look_at((0, 0, 0), (0, 0, 1))
    centres, bands = render.spectral_cube_bands((400.0, 700.0), 10)
    cube = render.render(mi, sc, render.make_sensor(mi, lens, R, t, bands, spp=256, irradiance_weight=False),
                         seed=1)
    path = tmp_path / "cube.exr"
    exr.write_spectral(path, cube, centres)
    f = OpenEXR.File(str(path), separate_channels=True)
    header = f.header()
    assert header["spectralLayoutVersion"] == "1.0" and header["emissiveUnits"] == "W.m^-2.sr^-1"
    names = [n for n in f.channels() if n not in ("R", "G", "B")]  # the RGB preview, below
    assert "S0.415nm" in names and "S0.685nm" in names
    for name in names:
        assert re.fullmatch(r"S0\." + PATTERN_FICHET2021, name), name
    wl_back, cube_back, _ = exr.read_spectral(path)
    np.testing.assert_array_equal(wl_back, centres)
    # Band means of the emitter's spectral radiance (linear between its 5 nm grid points, as Mitsuba evaluates it),
    # integrated exactly on a fine grid; the rendered means must agree within 4.5 standard errors of the pixels'
    # scatter, and that test must be able to see a bias of 1e-3 (each band's old excess integral).
    grid = spectra.wavelength_grid()
    fine = np.linspace(400.0, 700.0, 30001)
    spd = np.interp(fine, grid, spectra.illuminant_spd("A", grid, 50.0))
    expected = np.array([np.trapezoid(spd[(fine >= lo) & (fine <= hi)], fine[(fine >= lo) & (fine <= hi)]) / 30.0
                         for lo, hi in zip(centres - 15, centres + 15)])
    pixels = cube_back.reshape(-1, 10).astype(np.float64)
    se = pixels.std(axis=0, ddof=1) / np.sqrt(len(pixels))
    z = (pixels.mean(axis=0) - expected) / se
    assert np.all(np.abs(z) < 4.5), z
    assert np.all(4.5 * se < 1e-3 * expected)
    # The RGB preview (linear sRGB, Y in cd m^-2): the cube's band means through the CIE 1931 CMFs at the band
    # centres (30 nm each) and IEC 61966-2-1's XYZ -> sRGB, written out here; its luminance is the emitter's
    # 50 cd m^-2 to the banding's 1 %, its chromaticity illuminant A's.
    import colour

    assert {"R", "G", "B"} <= set(f.channels()) and header["whiteLuminance"] == 1.0
    rgb = np.stack([f.channels()[c].pixels for c in "RGB"], axis=-1).astype(np.float64)
    cmfs = colour.MSDS_CMFS["CIE 1931 2 Degree Standard Observer"]
    xyz_bar = cmfs.values[[int(np.flatnonzero(cmfs.wavelengths == c)[0]) for c in centres]]
    xyz = 683.0 * 30.0 * cube_back.astype(np.float64) @ xyz_bar
    srgb_matrix = np.array([[3.2406, -1.5372, -0.4986], [-0.9689, 1.8758, 0.0415], [0.0557, -0.2040, 1.0570]])
    np.testing.assert_allclose(rgb, xyz @ srgb_matrix.T, rtol=5e-4, atol=1e-3)
    mean_xyz = colour.sRGB_to_XYZ(rgb.reshape(-1, 3).mean(axis=0), apply_cctf_decoding=False)
    assert abs(mean_xyz[1] / 50.0 - 1) < 0.01, mean_xyz
    np.testing.assert_allclose(colour.XYZ_to_xy(mean_xyz),
                               colour.CCS_ILLUMINANTS["CIE 1931 2 Degree Standard Observer"]["A"], atol=2e-3)


def test_new_camera_values_reuse_the_compiled_kernel(mi):
    import drjit as dr

    sc = _scene(mi, [_emitter(1.0, 1.0, 1.0)])
    wl = spectra.wavelength_grid()

    def render_once(lens, position):
        R, t = pose.look_at(position, (0, 0, 1))
        render.render(mi, sc, render.make_sensor(mi, lens, R, t, [(wl, np.ones_like(wl))], spp=4), seed=0)

    render_once(_lens(0.6, resolution=(64, 48)), (0, 0, 0))
    dr.set_flag(dr.JitFlag.KernelHistory, True)
    dr.kernel_history_clear()
    render_once(_lens(2.0, resolution=(64, 48), principal_point_offset_px=(3.0, -2.0)), (0.01, 0.02, 0))
    history = [k for k in dr.kernel_history() if k.get("type") == dr.KernelType.JIT]
    dr.set_flag(dr.JitFlag.KernelHistory, False)
    assert history, "no kernel ran"
    assert all(k["cache_hit"] for k in history), [k for k in history if not k["cache_hit"]]


def test_principal_point_offset_and_non_square_pixels_land_where_K_says(mi):
    import cv2
    from camsim.calibrate.detect import detect_checkerboard

    board = {"type": "checkerboard", "inner_corners": (9, 6), "square_mm": 25.0, "margin_squares": 1,
             "white_reflectance": 0.85, "black_reflectance": 0.04, "position_m": (0, 0, 0),
             "rotation_deg": (0, 0, 0)}
    lens = ThinLensCamera(0.008, 4.0, 0.6, (7.5e-6, 8.5e-6), (640, 480),
                                 principal_point_offset_px=(23.0, -14.0))
    assert lens.K[0, 0] != lens.K[1, 1]
    sc = _scene(mi, [board], lux=500)
    pts = target_points_world(board)
    R, t = pose.look_at((0.2, 0.15, -0.6), pts.mean(axis=0))
    wl = spectra.wavelength_grid()
    img = render.render(mi, sc, render.make_sensor(mi, lens, R, t, [(wl, np.ones_like(wl))], spp=16), seed=2)
    found = detect_checkerboard(np.clip(img[..., 0] / img.max() * 65535, 0, 65535).astype(np.uint16), (9, 6))
    proj = cv2.projectPoints(pts, cv2.Rodrigues(R)[0], t, lens.K, None)[0].reshape(-1, 2)
    if np.abs(found - proj).mean() > np.abs(found[::-1] - proj).mean():
        found = found[::-1]
    d = found - proj
    assert math.sqrt((d ** 2).sum(axis=1).mean()) < 0.1 and np.all(np.abs(d.mean(axis=0)) < 0.05), d.mean(axis=0)


def test_plugin_rays_match_K_to_float_precision(mi):
    """The truth K and the plugin's ray generation agree far below a calibration's std (issue 13): the chief ray
    of a film point (aperture sample at the disc centre) projects back onto that point, and a ray through an
    off-centre aperture point meets the chief ray on the focus plane. Independent math: K written out from
    d1 = f s / (s - f), f_x = d1 / p_x, c = ((W - 1) / 2, (H - 1) / 2) + offset, OpenCV pixel centres at
    integers, Mitsuba's position sample (u + 0.5) / W. A film size of (W - 1) p instead of W p, f instead of
    d1 or a half-pixel shift would be 1e-4..1e-2 relative or 0.5 px off; a fx error of one calibration std on
    the default scene is 8e-5 relative. Float32 directions leave about 1e-7 relative (2e-4 px here)."""
    f, s, pitch, (w, h), offset = 0.008, 0.6, (3.75e-6, 4.1e-6), (1280, 960), (7.0, -5.0)
    lens = ThinLensCamera(f, 4.0, s, pitch, (w, h), principal_point_offset_px=offset)
    d1 = f * s / (s - f)
    fx, fy = d1 / pitch[0], d1 / pitch[1]
    cx, cy = (w - 1) / 2 + offset[0], (h - 1) / 2 + offset[1]
    R, t = pose.look_at((0.05, -0.03, -0.5), (0.1, 0.02, 0.0))
    cam = render.make_sensor(mi, lens, R, t, _flat_band(), spp=4)
    u = np.array([0.0, 1.0, cx, 640.0, 1279.0, 0.0, 1279.0, 300.25, 1000.75])
    v = np.array([0.0, 0.0, cy, 480.0, 959.0, 959.0, 0.0, 700.5, 100.125])
    n = len(u)
    position = mi.Point2f((u + 0.5) / w, (v + 0.5) / h)

    def camera_frame_rays(aperture):
        ray, _ = cam.sample_ray(mi.Float(0.0), mi.Float([0.3] * n), position,
                                mi.Point2f([aperture[0]] * n, [aperture[1]] * n))
        o, d = np.array(ray.o, np.float64), np.array(ray.d, np.float64)
        o, d = (o.T, d.T) if o.shape[0] == 3 and o.shape[1] == n else (o, d)
        return o @ R.T + t, d @ R.T     # OpenCV camera frame: X_c = R X_w + t

    o, d = camera_frame_rays((0.5, 0.5))   # the concentric disc maps (0.5, 0.5) to its centre: the chief ray
    assert np.abs(o).max() < 1e-7
    assert np.abs(fx * d[:, 0] / d[:, 2] + cx - u).max() < 5e-4
    assert np.abs(fy * d[:, 1] / d[:, 2] + cy - v).max() < 5e-4
    o, d = camera_frame_rays((0.1, 0.9))
    assert np.hypot(o[:, 0], o[:, 1]).min() > 0.5 * 0.5 * f / 4.0     # well off the axis of the 2 mm pupil
    on_focus_plane = o + ((s - o[:, 2]) / d[:, 2])[:, None] * d
    assert np.abs(fx * on_focus_plane[:, 0] / s + cx - u).max() < 5e-4
    assert np.abs(fy * on_focus_plane[:, 1] / s + cy - v).max() < 5e-4


@pytest.mark.parametrize("pinhole", [False, True])
def test_defocus_blur_and_pinhole(mi, pinhole):
    """An edge at 2 s is blurred by the thin lens to c = A d1 |1/z - 1/s| and stays sharp through a pinhole."""
    lens = _lens(0.3, resolution=(320, 240), pitch=2.5e-6, pinhole=pinhole)
    z = 0.6
    sc = _scene(mi, [_emitter(0.02, 0.02, z)])
    R, t = pose.look_at((0, 0, 0), (0, 0, 1))
    img = render.render(mi, sc, render.make_sensor(mi, lens, R, t, _flat_band(), spp=256), seed=4)[..., 0]
    profile = img[115:125].mean(axis=0)
    profile = profile / profile[140:180].mean()
    right = profile[160:]  # falling edge: the blur of a uniform disc gives a ramp of width c
    width_px = np.count_nonzero((right > 0.02) & (right < 0.98))
    c_px = lens.blur_diameter_m(z) / lens.pixel_pitch_m[0]
    if pinhole:
        assert c_px == 0 and width_px <= 2
    else:
        assert c_px > 10
        assert abs(width_px - c_px) <= 2.0, (width_px, c_px)


def test_pose_conventions():
    R, t = pose.look_at((0, 0, -1), (0, 0, 0))
    np.testing.assert_allclose(R, np.eye(3), atol=1e-12)  # board frame seen head-on: camera axes = world axes
    np.testing.assert_allclose(t, [0, 0, 1])
    R2, _ = pose.yaw_pitch_roll((0, 0, -1), (0, 0, 0))
    np.testing.assert_allclose(R2, np.eye(3), atol=1e-12)
    R3, _ = pose.yaw_pitch_roll((0, 0, 0), (0, 10, 0))  # positive pitch looks down (+y in OpenCV)
    forward_world = R3.T @ [0, 0, 1]
    assert forward_world[1] > 0 and abs(forward_world[1] - math.sin(math.radians(10))) < 1e-12
    R4, _ = pose.yaw_pitch_roll((0, 0, 0), (10, 0, 0))  # positive yaw turns right (+x)
    assert (R4.T @ [0, 0, 1])[0] > 0
    m = renderer_pose.mitsuba_to_world(R, t)  # Mitsuba's sensor x (left) is OpenCV's -x
    np.testing.assert_allclose(m[:3, 0], -(R.T @ [1, 0, 0]), atol=1e-12)
    np.testing.assert_allclose(m[:3, 3], [0, 0, -1], atol=1e-12)
