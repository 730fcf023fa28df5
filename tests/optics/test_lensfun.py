"""camsim.optics.lensfun against lensfun itself (lensfunpy's Modifier, the library's own correction code): the
distortion and TCA maps, point by point, and the vignetting correction over a whole image, for the three
distortion models, a 3:2 and a 4:3 calibration, and a sensor much smaller than the calibration's."""
from __future__ import annotations

import math

import numpy as np
import pytest

from camsim.optics import lensfun as lf
from camsim.optics.thin_lens import ThinLensCamera

lensfunpy = pytest.importorskip("lensfunpy")

# (model, focal mm, image size, pitch m): ptlens + poly3 TCA + vignetting on full frame and on a 1/3-inch sensor; a
# 4:3 compact calibration; poly3 distortion; poly5.
CASES = [("Canon EF 50mm f/1.8 MkII", 50.0, (1200, 800), 30e-6), ("Canon EF 50mm f/1.8 MkII", 50.0, (640, 480), 5e-6),
         ("DSC-H1 & compatibles (Standard)", 7.1, (640, 480), 2e-6)]
# lensfun computes in float32: coordinates of ~1000 px carry ~1e-4 px of rounding
FLOAT32_PX = 5e-4


def _library(model, focal, size, pitch, flags, pixel_format=np.uint8, f_number=4.0, distance=1.0):
    crop = lf.crop_factor_for_lensfun(pitch, size)
    profile = lf.lookup(model, None, focal, f_number, distance, crop)
    lens = next(ln for ln in lensfunpy.Database().lenses if ln.model == profile.model
                and ln.maker == profile.maker and abs(ln.crop_factor - profile.crop_factor) < 1e-6)
    mod = lensfunpy.Modifier(lens, crop, *size)
    mod.initialize(focal, f_number, distance, scale=1.0, pixel_format=pixel_format, flags=flags)
    return profile, mod


def _camsim_map(profile, size, pitch, u, v):
    """Where camsim's model images, per channel R, G, B, the ideal point lensfun's corrected pixel (u, v) shows:
    distortion of the green image, then the TCA of red and blue (lensfun's units, the image centre the axis)."""
    w, h = size
    cx, cy, unit = (w - 1) / 2, (h - 1) / 2, profile.unit_m / pitch
    x, y = (u - cx) / unit, (v - cy) / unit
    k = lf.radial_factor(math.hypot(x, y), profile.coefficients())
    xg, yg = x * k, y * k
    rg = math.hypot(xg, yg)
    out = []
    for ch in "RGB":
        tv, tc, tb = (1.0, 0.0, 0.0) if ch == "G" else profile.tca_channel(ch)
        s = tv + tc * rg + tb * rg * rg
        out.append((xg * s * unit + cx, yg * s * unit + cy))
    return np.array(out)


@pytest.mark.parametrize("model,focal,size,pitch", CASES)
def test_distortion_and_tca_match_lensfuns_correction_map(model, focal, size, pitch):
    """For pixels over the image (corners included), lensfun's ApplySubpixelGeometryDistortion (one pixel per call:
    its row loop accumulates float32 steps) against camsim's forward model, within float32 rounding."""
    profile, mod = _library(model, focal, size, pitch, lensfunpy.ModifyFlags.DISTORTION | lensfunpy.ModifyFlags.TCA)
    assert profile.distortion_model is not None
    w, h = size
    worst = 0.0
    for u in (0.0, 37.0, w / 2, w - 1.0):
        for v in (0.0, h / 3, h - 1.0):
            ref = mod.apply_subpixel_geometry_distortion(u, v, 1, 1)[0, 0].astype(np.float64)
            worst = max(worst, float(np.abs(_camsim_map(profile, size, pitch, u, v) - ref).max()))
    assert worst < FLOAT32_PX, worst


def test_the_aspect_ratio_comes_from_the_database():
    """The compact's calibration is 4:3 (its <aspect-ratio> in lensfun's XML), the Canon's the default 3:2; a wrong
    one would shift its corners by 7 % of the radius, which the map test above would catch."""
    crop = lf.crop_factor_for_lensfun(2e-6, (640, 480))
    assert lf.lookup("DSC-H1 & compatibles (Standard)", None, 7.1, 4.0, 1.0, crop).aspect_ratio == pytest.approx(4 / 3)
    assert lf.lookup("Canon EF 50mm f/1.8 MkII", None, 50.0, 4.0, 1.0, crop).aspect_ratio == 1.5


@pytest.mark.parametrize("model,focal,size,pitch", CASES[:2])
def test_vignetting_matches_lensfuns_correction_of_a_flat_image(model, focal, size, pitch):
    """lensfun's ApplyColorModification divides a float image of ones by its model; camsim's V times that is 1,
    within the rounding lensfun accumulates by updating r^2 step by step along a row in float32 (W eps_32)."""
    profile, mod = _library(model, focal, size, pitch, lensfunpy.ModifyFlags.VIGNETTING, pixel_format=np.float32,
                            f_number=2.8, distance=2.0)
    assert profile.vignetting_terms is not None
    w, h = size
    img = np.ones((h, w, 3), np.float32)
    assert mod.apply_color_modification(img)
    v, u = np.mgrid[0:h, 0:w]
    r = np.hypot(u - (w - 1) / 2, v - (h - 1) / 2) * pitch / profile.vignetting_unit_m
    V = lf.relative_illumination(r, profile.vignetting_terms)
    assert np.abs(img[..., 1] * V - 1).max() < w * np.finfo(np.float32).eps
    if size[0] == 1200:   # full frame: the corners lose light (a real fall-off, not a no-op)
        assert V.min() < 0.8


def test_newton_inverts_every_model_to_the_corner():
    """radial_inverse(radial(r)) = r over the image for every shipped model of these lenses."""
    for model, focal, size, pitch in CASES:
        profile = lf.lookup(model, None, focal, 4.0, 1.0, lf.crop_factor_for_lensfun(pitch, size))
        corner = math.hypot(*size) / 2 * pitch / profile.unit_m
        r = np.linspace(0.0, corner / profile.coefficients()[0], 2001)
        for c in (profile.coefficients(), profile.tca_channel("R") + (0.0, 0.0)):
            assert np.abs(lf.radial_inverse(lf.radial(r, c), c) - r).max() < 1e-9


def test_models_are_lensfuns_formulas():
    """poly3, poly5 and ptlens as written in lensfun's documentation, at one radius."""
    r = 0.7
    assert lf.radial(r, lf.radial_coefficients("poly3", [0.1])) == pytest.approx(r * (1 - 0.1 + 0.1 * r * r))
    assert lf.radial(r, lf.radial_coefficients("poly5", [0.1, -0.02])) == pytest.approx(
        r * (1 + 0.1 * r ** 2 - 0.02 * r ** 4))
    a, b, c = 0.01, -0.03, 0.02
    assert lf.radial(r, lf.radial_coefficients("ptlens", [a, b, c])) == pytest.approx(
        r * (a * r ** 3 + b * r ** 2 + c * r + 1 - a - b - c))


def test_tca_wavelengths_are_the_default_sensors_channel_centroids():
    """TCA_WAVELENGTHS_NM: the signal-weighted centroid wavelengths of camsim's default sensor's B, G, R film bands
    (QE lambda / hc) under D65, within 0.5 nm (they are rounded to 1 nm)."""
    from camsim.optics import spectra
    from camsim.sensor.model import SensorModel

    sensor = SensorModel(resolution=(64, 48), pixel_pitch_m=(3.75e-6, 3.75e-6))
    wl = spectra.wavelength_grid()
    weights, _ = sensor.bands(wl)
    signal = weights * spectra.illuminant_spd("D65", wl, 1.0)[:, None]
    centroid = dict(zip(sensor.channel_names, np.trapezoid(wl[:, None] * signal, wl, axis=0)
                        / np.trapezoid(signal, wl, axis=0)))
    assert [centroid[c] for c in "BGR"] == pytest.approx(lf.TCA_WAVELENGTHS_NM, abs=0.5)


def test_truth_fit_and_kernel_units():
    """The truth's K and k1 k2 k3 reproduce the profile's map within the residual the fit reports (recomputed here
    from lensfun's own formula: ptlens has odd powers of r, which OpenCV's model lacks, 0.2 px on full frame), and
    the kernel's coefficients are the profile's in units of d_1 (x_d the same either way)."""
    base = ThinLensCamera(0.05, 4.0, 2.0, (30e-6, 30e-6), (1200, 800))
    cam = lf.LensfunCamera.for_camera(base, "Canon EF 50mm f/1.8 MkII")
    a_, b_, c_ = cam.profile.distortion_terms
    unit = cam.profile.unit_m
    r_u = np.linspace(0.0, 0.99 * math.hypot(599.5, 399.5) * 30e-6 / unit, 500)   # inside the pixel centres
    r_d = r_u * (a_ * r_u ** 3 + b_ * r_u ** 2 + c_ * r_u + 1 - a_ - b_ - c_)
    x = r_u * unit / cam.image_distance_m
    assert cam.fisheye is None   # a rectilinear lens: OpenCV's model, whatever it leaves
    k1, k2, _, _, k3 = cam.distortion
    fitted_px = cam.K[0, 0] * x * (1 + k1 * x ** 2 + k2 * x ** 4 + k3 * x ** 6)
    worst = np.abs(fitted_px - r_d * unit / 30e-6).max()
    assert 0.05 < worst <= cam.fit["residual_max_px"] * 1.01, (worst, cam.fit)
    props = cam.kernel_properties()
    a = [float(v) for v in props["lensfun_distortion"].split(",")]
    r = 0.4   # lensfun units
    x = r * cam.profile.unit_m / cam.image_distance_m
    assert lf.radial(x, a) * cam.image_distance_m / cam.profile.unit_m == pytest.approx(
        lf.radial(r, cam.profile.coefficients()), rel=1e-12)


@pytest.mark.parametrize("kwargs,key,text", [
    ({"model": "Canon EF 50mm f/1.8 MkIII"}, "camera.lens.lensfun", "close: 'Canon EF 50mm f/1.8 MkII'"),
    ({"model": "Canon EF 50mm f/1.8 MkII", "f_number": 1.4}, "camera.f_number", "f/1.8"),
    ({"model": "Canon EF 50mm f/1.8 MkII", "focal": 35.0}, "camera.focal_length_mm", "50 mm"),
    ({"model": "Nikon AF DX Fisheye-Nikkor 10.5mm f/2.8G ED", "focal": 10.5}, "camera.lens.lensfun", "fisheye"),
])
def test_refusals_name_the_key(kwargs, key, text):
    with pytest.raises(ValueError) as info:
        lf.lookup(kwargs["model"], None, kwargs.get("focal", 50.0), kwargs.get("f_number", 4.0), 1.0, 5.0)
    assert str(info.value).startswith(key + ": ") and text in str(info.value), info.value
