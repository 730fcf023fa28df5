"""Slanted-edge MTF (ISO 12233 manner) against analytic MTFs: a Gaussian-blurred synthetic edge, a rendered
diffraction-limited lens, and the optimum aperture of defocus combined with diffraction."""
from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import brentq
from scipy.special import erf, j1

from camsim.calibrate import mtf
from camsim.optics import diffraction, poses as pose, spectra
from camsim.optics.thin_lens import ThinLensCamera
from camsim.renderer import render, scene

PITCH_M = 3.75e-6
SLANT_DEG = 5.0

# The analytic MTFs the measurements are held to, written out here (not camsim.calibrate.mtf's or
# camsim.optics.diffraction's): frequencies f in cycles per pixel.


def _gauss(f, sigma_px):
    """Gaussian LSF of standard deviation sigma px: exp(-2 pi^2 sigma^2 f^2)."""
    return np.exp(-2.0 * np.pi ** 2 * sigma_px ** 2 * np.asarray(f, float) ** 2)


def _pixel_box(f):
    """Full-fill square pixel along a pixel axis: |sin(pi f) / (pi f)| (np.sinc is sin(pi x) / (pi x))."""
    return np.abs(np.sinc(np.asarray(f, float)))


def _airy_otf(f, wavelength_m, n_w):
    """Incoherent OTF of an aberration-free circular pupil (Goodman, Fourier Optics, 6.3):
    (2/pi)(acos x - x sqrt(1 - x^2)), x = f lambda N_w / p (p the pitch), 0 beyond the cutoff x = 1."""
    x = np.minimum(np.asarray(f, float) * wavelength_m * n_w / PITCH_M, 1.0)
    return 2.0 / np.pi * (np.arccos(x) - x * np.sqrt(1.0 - x * x))


def _disc(f, c_px):
    """Uniform blur disc of diameter c px (geometric defocus): |2 J1(v) / v|, v = pi c f."""
    v = np.pi * c_px * np.asarray(f, float)
    return np.abs(np.where(v > 1e-12, 2.0 * j1(v) / np.where(v > 1e-12, v, 1.0), 1.0))


def _working_f_number(n, focus_m, focal_m=0.008):
    """N_w = N d1 / f with the thin-lens image distance d1 = f s / (s - f)."""
    return n * (focal_m * focus_m / (focus_m - focal_m)) / focal_m


def _mtf50(model):
    """Lowest f where model(f) = 0.5: the first grid step (1e-3 cy/px) where it falls below 0.5, then brentq to
    1e-12 cy/px (far below the tolerances the measurements are held to)."""
    grid = np.linspace(0.0, 1.0, 1001)
    k = int(np.nonzero(model(grid) < 0.5)[0][0])
    return brentq(lambda f: float(model(f)) - 0.5, grid[k - 1], grid[k], xtol=1e-12)


def _gaussian_edge(sigma_px, shape=(100, 64), pixel_box=True, ss=8):
    t = np.tan(np.radians(SLANT_DEG))
    y, x = np.mgrid[0:shape[0], 0:shape[1]].astype(float)
    offsets = (np.arange(ss) + 0.5) / ss - 0.5 if pixel_box else [0.0]
    esf = [0.5 * (1 + erf((x + du - 31.3 - t * (y + dv)) * np.cos(np.arctan(t)) / (np.sqrt(2) * sigma_px)))
           for du in offsets for dv in offsets]
    return 0.05 + 0.8 * np.mean(esf, axis=0)


@pytest.mark.parametrize("sigma_px", [0.6, 1.2, 2.5])
def test_gaussian_edge_gives_the_analytic_mtf50(sigma_px):
    """MTF50 of a Gaussian LSF times the pixel box: the root of exp(-2 pi^2 sigma^2 f^2) sinc(f) = 0.5 (brentq);
    the estimator on this noiseless edge is 0.1, 0.3 and 1.5 % off at sigma 0.6, 1.2, 2.5 px (its own window and
    binning biases), inside the 5 % bound."""
    result = mtf.slanted_edge_mtf(_gaussian_edge(sigma_px), pixel_pitch_um=3.75)
    analytic = _mtf50(lambda f: _gauss(f, sigma_px) * _pixel_box(f))
    half_nyquist = float(_gauss(0.25, sigma_px) * _pixel_box(0.25))
    print(f"\nsigma {sigma_px} px: MTF50 {result.mtf50_cy_px:.4f} cy/px (analytic {analytic:.4f}), "
          f"{result.mtf50_lp_mm:.1f} lp/mm; MTF(Nyquist/2) {result.mtf_half_nyquist:.4f} (analytic "
          f"{half_nyquist:.4f})")
    assert result.angle_deg == pytest.approx(SLANT_DEG, abs=0.05)
    assert result.mtf50_cy_px == pytest.approx(analytic, rel=0.05)
    assert result.mtf50_lp_mm == pytest.approx(result.mtf50_cy_px / 3.75e-3)
    assert result.mtf_half_nyquist == pytest.approx(half_nyquist, rel=0.05, abs=2e-3)


def test_point_sampled_gaussian_edge_has_no_pixel_aperture():
    """Without the pixel box the MTF50 is closed-form: exp(-2 pi^2 sigma^2 f^2) = 1/2 -> f = sqrt(ln 2 / 2)/(pi sigma),
    0.18739 cy/px at sigma = 1 px (measured 0.014 % off)."""
    result = mtf.slanted_edge_mtf(_gaussian_edge(1.0, pixel_box=False))
    assert result.mtf50_cy_px == pytest.approx(np.sqrt(np.log(2.0) / 2.0) / (np.pi * 1.0), rel=0.02)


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
    f_c = p / (lambda N_w), N_w = N d1 / f (written out in the helpers above), within 5 % up to half the cutoff
    (measured: 1.1 % at f/8, 2.0 % at f/16)."""
    lens = ThinLensCamera(0.008, f_number, 0.6, (PITCH_M, PITCH_M), (128, 96))
    img = diffraction.apply_diffraction(_render(mi, edge_scene, lens, 0.6), lens.pixel_pitch_m,
                                        lens.working_f_number, [550.0], [[1.0]])
    result = mtf.slanted_edge_mtf(img, pixel_pitch_um=3.75)
    n_w = _working_f_number(f_number, 0.6)
    cutoff_cy_px = PITCH_M / (550e-9 * n_w)
    f = result.frequency_cy_px
    band = (f > 0) & (f <= 0.5 * cutoff_cy_px)
    analytic = _airy_otf(f[band], 550e-9, n_w)
    measured = result.mtf[band] / _pixel_box(f[band])
    rel = measured / analytic - 1
    print(f"\nf/{f_number}: cutoff {cutoff_cy_px:.3f} cy/px, max |error| up to cutoff/2 {100 * np.abs(rel).max():.2f} %"
          f", MTF50 {result.mtf50_cy_px:.4f} cy/px = {result.mtf50_lp_mm:.1f} lp/mm")
    assert np.abs(rel).max() < 0.05


def test_stopping_down_sharpens_then_diffraction_softens(mi, edge_scene):
    """An edge at 0.45 m with focus at 0.6 m: defocus falls as 1/N, diffraction grows as N; the measured MTF50
    peaks at an interior f-number and follows the analytic product defocus x diffraction x pixel within 5 %
    (measured: 1.1 to 2.4 % high). The model is written out: blur disc c = A d1 |1/z - 1/s| with A = f/N and
    d1 = f s / (s - f), the Airy OTF at N_w = N d1 / f, the pixel box, and its MTF50 by brentq."""
    f_numbers = (1.4, 2.8, 4.0, 5.6, 8.0, 11.0, 16.0, 22.0)
    focal_m, focus_m, edge_m = 0.008, 0.6, 0.45
    d1 = focal_m * focus_m / (focus_m - focal_m)
    measured, predicted = [], []
    for n in f_numbers:
        lens = ThinLensCamera(focal_m, n, focus_m, (PITCH_M, PITCH_M), (128, 96))
        img = diffraction.apply_diffraction(_render(mi, edge_scene, lens, edge_m, spp=64), lens.pixel_pitch_m,
                                            lens.working_f_number, [550.0], [[1.0]])
        measured.append(mtf.slanted_edge_mtf(img).mtf50_cy_px)
        c_px = (focal_m / n) * d1 * abs(1.0 / edge_m - 1.0 / focus_m) / PITCH_M
        n_w = _working_f_number(n, focus_m, focal_m)
        predicted.append(_mtf50(lambda f: _disc(f, c_px) * _airy_otf(f, 550e-9, n_w) * _pixel_box(f)))
    print("\n   N   MTF50 measured  predicted (cy/px)")
    for n, m, p in zip(f_numbers, measured, predicted):
        print(f"{n:5.1f} {m:10.4f} {p:10.4f}")
    best = int(np.argmax(measured))
    assert 0 < best < len(f_numbers) - 1
    assert best == int(np.argmax(predicted))
    assert np.allclose(measured, predicted, rtol=0.05)


def test_ensemble_of_point_sampled_edges_gives_the_gaussian_mtf_with_the_bin_box_divided_out():
    """Averaging the ESF in bins of width Delta = 1/4 px convolves it with a box of width Delta when the pixels'
    distances fill each bin uniformly, which they do on average over edges at random sub-pixel positions and
    angles (one edge fills its bins unevenly: a phase error of ~1 % of the MTF at Nyquist that changes from
    edge to edge). So over K = 24 point-sampled Gaussian edges (sigma 0.3 px, angles 4-6 deg; no pixel box) the
    mean MTF is the Gaussian's exp(-2 pi^2 sigma^2 f^2) once the estimator divides sinc(f Delta) out, times the
    Hamming window's own effect on the LSF: G (0.54 + 0.46 cos(pi x / h)) transforms to 0.54 G(f) + 0.23
    [G(f - 1/2h) + G(f + 1/2h)] (h the window's half width; the cosine's clipping beyond h is negligible for a
    0.3 px LSF), +2e-4 at Nyquist. Tolerance: 4.5 standard errors of the mean from the K edges' own scatter.
    Left in, the box makes the MTF sinc(f Delta) low, 2.6 % at Nyquist and 6.5 % at 0.8 cy/px: 12 standard
    errors there (measured z of the mean 0.1 to 0.2)."""
    sigma, k_edges, bin_px = 0.3, 24, 0.25
    rng = np.random.default_rng(7)
    freq = np.linspace(0.3, 0.8, 6)   # where the box matters (sinc(f Delta) 0.4 to 6.5 % low with 1/4-px bins)

    def gauss(f):
        return np.exp(-2.0 * np.pi ** 2 * sigma ** 2 * f ** 2)

    measured, expected = [], []
    y, x = np.mgrid[0:96, 0:64].astype(float)
    for _ in range(k_edges):
        t, x0 = np.tan(np.radians(rng.uniform(4.0, 6.0))), rng.uniform(30.0, 31.0)
        img = 0.05 + 0.4 * (1 + erf((x - x0 - t * y) / np.hypot(1.0, t) / (np.sqrt(2) * sigma)))
        result = mtf.slanted_edge_mtf(img, bin_px=bin_px)
        measured.append(np.interp(freq, result.frequency_cy_px, result.mtf))
        xs, lsf = result.esf_x_px, result.lsf
        centre = np.sum(xs * lsf) / np.sum(lsf)
        shift = 1.0 / (2.0 * max(centre - xs[0], xs[-1] - centre))
        expected.append((0.54 * gauss(freq) + 0.23 * (gauss(freq - shift) + gauss(freq + shift)))
                        / (0.54 + 0.46 * gauss(shift)))
    measured, expected = np.array(measured), np.mean(expected, axis=0)
    se = measured.std(axis=0, ddof=1) / np.sqrt(k_edges)
    z = (measured.mean(axis=0) - expected) / se
    print(f"\nz {np.round(z, 2)}, relative standard error {np.round(se / expected, 5)}")
    assert np.all(np.abs(z) < 4.5), z
    # Power: the box left in would be more than 10 standard errors away at the top frequency.
    assert (1 - np.sinc(freq[-1] * bin_px)) * expected[-1] > 10 * se[-1]
