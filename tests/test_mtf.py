"""Slanted-edge MTF (ISO 12233 manner) against analytic MTFs: a Gaussian-blurred synthetic edge, a rendered
diffraction-limited lens, and the optimum aperture of defocus combined with diffraction."""
from __future__ import annotations

import numpy as np
import pytest
from scipy.special import erf

from camsim.calibrate import mtf
from camsim.optics.diffraction import diffraction_otf
from camsim.optics import diffraction, poses as pose, spectra
from camsim.optics.thin_lens import ThinLensCamera
from camsim.renderer import render, scene

PITCH_M = 3.75e-6
SLANT_DEG = 5.0
F = np.linspace(0.0, 1.0, 20001)


def _gaussian_edge(sigma_px, shape=(100, 64), pixel_box=True, ss=8):
    t = np.tan(np.radians(SLANT_DEG))
    y, x = np.mgrid[0:shape[0], 0:shape[1]].astype(float)
    offsets = (np.arange(ss) + 0.5) / ss - 0.5 if pixel_box else [0.0]
    esf = [0.5 * (1 + erf((x + du - 31.3 - t * (y + dv)) * np.cos(np.arctan(t)) / (np.sqrt(2) * sigma_px)))
           for du in offsets for dv in offsets]
    return 0.05 + 0.8 * np.mean(esf, axis=0)


@pytest.mark.parametrize("sigma_px", [0.6, 1.2, 2.5])
def test_gaussian_edge_gives_the_analytic_mtf50(sigma_px):
    result = mtf.slanted_edge_mtf(_gaussian_edge(sigma_px), pixel_pitch_um=3.75)
    analytic = mtf.frequency_at(F, mtf.gaussian_mtf(F, sigma_px) * mtf.pixel_aperture_mtf(F))
    print(f"\nsigma {sigma_px} px: MTF50 {result.mtf50_cy_px:.4f} cy/px (analytic {analytic:.4f}), "
          f"{result.mtf50_lp_mm:.1f} lp/mm; MTF(Nyquist/2) {result.mtf_half_nyquist:.4f} (analytic "
          f"{np.interp(0.25, F, mtf.gaussian_mtf(F, sigma_px) * mtf.pixel_aperture_mtf(F)):.4f})")
    assert result.angle_deg == pytest.approx(SLANT_DEG, abs=0.05)
    assert result.mtf50_cy_px == pytest.approx(analytic, rel=0.05)
    assert result.mtf50_lp_mm == pytest.approx(result.mtf50_cy_px / 3.75e-3)
    assert result.mtf_half_nyquist == pytest.approx(
        np.interp(0.25, F, mtf.gaussian_mtf(F, sigma_px) * mtf.pixel_aperture_mtf(F)), rel=0.05, abs=2e-3)


def test_point_sampled_gaussian_edge_has_no_pixel_aperture():
    result = mtf.slanted_edge_mtf(_gaussian_edge(1.0, pixel_box=False))
    assert result.mtf50_cy_px == pytest.approx(mtf.frequency_at(F, mtf.gaussian_mtf(F, 1.0)), rel=0.02)


def test_horizontal_edge_and_reversed_polarity_give_the_same_mtf():
    img = _gaussian_edge(1.2)
    ref = mtf.slanted_edge_mtf(img).mtf50_cy_px
    assert mtf.slanted_edge_mtf(img.T).mtf50_cy_px == pytest.approx(ref, rel=1e-6)
    assert mtf.slanted_edge_mtf(img[:, ::-1]).mtf50_cy_px == pytest.approx(ref, rel=1e-3)


def test_region_without_an_edge_is_refused():
    with pytest.raises(ValueError, match="edge"):
        mtf.slanted_edge_mtf(np.ones((32, 32)))


@pytest.fixture(scope="module")
def edge_scene(mi):
    target = {"type": "edge", "size_m": (2.0, 2.0), "dark_reflectance": 0.05, "bright_reflectance": 0.8,
              "edge_angle_deg": SLANT_DEG, "position_m": (0.0, 0.0, 0.0), "rotation_deg": (0.0, 0.0, 0.0)}
    return scene.build(mi, {"illumination": {"illuminant": "D65", "illuminance_lux": 500.0,
                                             "direction": (0.0, 0.0, 1.0)}, "targets": [target]},
                       spectra.wavelength_grid())


def _render(mi, edge_scene, lens, distance_m, spp=256):
    wl = spectra.wavelength_grid()
    R, t = pose.look_at((0.0, 0.0, -distance_m), (0.0, 0.0, 0.0))
    cam = render.make_sensor(mi, lens, R, t, [(wl, np.ones_like(wl))], spp=spp)
    return render.render(mi, edge_scene, cam, seed=5)[..., 0]


@pytest.mark.parametrize("f_number", [8.0, 16.0])
def test_diffraction_limited_lens_gives_the_analytic_diffraction_mtf(mi, edge_scene, f_number):
    """In focus (no defocus), 550 nm: measured / pixel aperture = (2/pi)(acos x - x sqrt(1 - x^2)), x = f/f_c,
    f_c = 1 / (lambda N_w), within 5 % up to half the cutoff."""
    lens = ThinLensCamera(0.008, f_number, 0.6, (PITCH_M, PITCH_M), (128, 96))
    img = diffraction.apply_diffraction(_render(mi, edge_scene, lens, 0.6), lens.pixel_pitch_m,
                                        lens.working_f_number, [550.0], [[1.0]])
    result = mtf.slanted_edge_mtf(img, pixel_pitch_um=3.75)
    cutoff_cy_px = PITCH_M / (550e-9 * lens.working_f_number)
    f = result.frequency_cy_px
    band = (f > 0) & (f <= 0.5 * cutoff_cy_px)
    analytic = diffraction_otf(f[band], 550e-9 / PITCH_M, lens.working_f_number)
    measured = result.mtf[band] / mtf.pixel_aperture_mtf(f[band])
    rel = measured / analytic - 1
    print(f"\nf/{f_number}: cutoff {cutoff_cy_px:.3f} cy/px, max |error| up to cutoff/2 {100 * np.abs(rel).max():.2f} %"
          f", MTF50 {result.mtf50_cy_px:.4f} cy/px = {result.mtf50_lp_mm:.1f} lp/mm")
    assert np.abs(rel).max() < 0.05


def test_stopping_down_sharpens_then_diffraction_softens(mi, edge_scene):
    """An edge at 0.45 m with focus at 0.6 m: defocus falls as 1/N, diffraction grows as N; the measured MTF50
    peaks at an interior f-number and follows the analytic product defocus x diffraction x pixel within 5 %."""
    f_numbers = (1.4, 2.8, 4.0, 5.6, 8.0, 11.0, 16.0, 22.0)
    measured, predicted = [], []
    for n in f_numbers:
        lens = ThinLensCamera(0.008, n, 0.6, (PITCH_M, PITCH_M), (128, 96))
        img = diffraction.apply_diffraction(_render(mi, edge_scene, lens, 0.45, spp=64), lens.pixel_pitch_m,
                                            lens.working_f_number, [550.0], [[1.0]])
        measured.append(mtf.slanted_edge_mtf(img).mtf50_cy_px)
        c_px = float(lens.blur_diameter_m(0.45)) / PITCH_M
        model = (mtf.defocus_mtf(F, c_px) * diffraction_otf(F, 550e-9 / PITCH_M, lens.working_f_number)
                 * mtf.pixel_aperture_mtf(F))
        predicted.append(mtf.frequency_at(F, model))
    print("\n   N   MTF50 measured  predicted (cy/px)")
    for n, m, p in zip(f_numbers, measured, predicted):
        print(f"{n:5.1f} {m:10.4f} {p:10.4f}")
    best = int(np.argmax(measured))
    assert 0 < best < len(f_numbers) - 1
    assert best == int(np.argmax(predicted))
    assert np.allclose(measured, predicted, rtol=0.05)
