"""Diffraction: the Airy PSF against its analytic properties, the FFT convolution against the sampled PSF, the
channel-weighted PSF against the per-wavelength sum it replaces (exact for one illuminant on grey targets)."""
from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.special import j0, j1

from camsim.optics import diffraction, spectra

WL_M = 550e-9


def test_airy_first_zero_is_at_1_22_lambda_n():
    n = 5.6
    r0 = diffraction.airy_first_zero_m(WL_M, n)
    assert r0 == pytest.approx(1.21967 * WL_M * n, rel=1e-5)
    r = np.linspace(0.9, 1.1, 2001) * r0
    assert r[np.argmin(diffraction.airy_psf(r, WL_M, n))] == pytest.approx(r0, rel=1e-4)
    assert diffraction.airy_psf(r0, WL_M, n) < 1e-12 * diffraction.airy_psf(0.0, WL_M, n)


@pytest.mark.parametrize("v", [1.0, 3.8317, 7.0156, 20.0])
def test_airy_encircled_energy_is_rayleighs(v):
    """Energy within v = pi r / (lambda N): 1 - J0(v)^2 - J1(v)^2 (Born & Wolf 8.5.2, eq. 52)."""
    n = 4.0
    r_max = v * WL_M * n / np.pi
    energy, _ = quad(lambda r: 2 * np.pi * r * diffraction.airy_psf(r, WL_M, n), 0, r_max, limit=200)
    assert energy == pytest.approx(1 - j0(v) ** 2 - j1(v) ** 2, abs=1e-9)


def test_fft_convolution_of_a_point_gives_the_sampled_airy_psf():
    """A well-sampled PSF (pitch lambda N / 4, cutoff below Nyquist): the filtered impulse equals h(r) p^2."""
    n = 8.0
    pitch = WL_M * n / 4
    img = np.zeros((129, 129))
    img[64, 64] = 1.0
    out = diffraction.apply_diffraction(img, (pitch, pitch), n, [550.0], [[1.0]])
    y, x = np.mgrid[0:129, 0:129]
    expected = diffraction.airy_psf(np.hypot(x - 64, y - 64) * pitch, WL_M, n) * pitch ** 2
    assert out[64, 64] == pytest.approx(expected[64, 64], rel=2e-3)
    assert np.max(np.abs(out - expected)[np.hypot(x - 64, y - 64) < 40]) < 2e-3 * expected.max()


def test_channel_psf_equals_the_per_wavelength_sum_for_one_illuminant_on_grey():
    """B_c = sum_lambda w_c S (rho * h_lambda) == (channel PSF) * B_c^0 when L = S(lambda) rho(x)."""
    from camsim.sensor.spectral import electrons_per_joule, quantum_efficiency

    wl = spectra.wavelength_grid(10.0)
    response = electrons_per_joule(wl, quantum_efficiency(wl)[0])
    s = spectra.illuminant_spd("A", wl, 1.0)
    rng = np.random.default_rng(0)
    rho = (rng.random((48, 64)) > 0.5).astype(float)
    n, pitch = 2.8, (3.75e-6, 3.75e-6)
    q = diffraction.channel_weights(wl, response, s)
    b0 = rho[..., None] * np.ones(3)
    channel = diffraction.apply_diffraction(b0, pitch, n, wl, q)
    per_wavelength = sum(q[k] * diffraction.apply_diffraction(rho, pitch, n, wl, np.eye(wl.size)[:, k])[..., None]
                         for k in range(wl.size) if np.any(q[k] > 0))
    assert np.max(np.abs(channel - per_wavelength)) < 1e-5
    # and diffraction really blurs: red (longer wavelengths) more than blue
    err = [np.abs(channel[..., c] - rho).mean() for c in range(3)]
    assert err[0] > err[2] > 0.01


def test_cube_band_weights_cover_each_band_once():
    edges = np.linspace(400, 700, 11)
    wl, q = diffraction.band_weights(edges, np.array([360.0, 830.0]), np.array([1.0, 2.0]))
    assert q.shape == (wl.size, 10)
    assert np.allclose(q.sum(axis=0), 1.0)
    assert np.all((q > 0).sum(axis=1) == 1)
    lo, hi = wl[q[:, 3] > 0][[0, -1]]
    assert edges[3] < lo and hi < edges[4]


def test_run_applies_the_channel_psf_weighted_by_the_scene_illuminant():
    from camsim import config, diffraction as run_diffraction
    from camsim.assemble import lens_of, sensor_of

    cfg = config.parse({"camera": {"diffraction": True, "f_number": 11.0, "resolution": [64, 48]},
                        "illumination": {"illuminant": "A"},
                        "targets": [{"type": "edge"}], "views": {"poses": [{"position_m": [0, 0, -0.6],
                                                                             "look_at_m": [0, 0, 0]}]}})
    lens, sensor = lens_of(cfg), sensor_of(cfg)
    wl = spectra.wavelength_grid()
    bands, _ = sensor.bands(wl)
    img = np.zeros((48, 64, 3), np.float32)
    img[:, 32:] = 1.0
    out = run_diffraction.apply_to_channels(cfg, lens, img, wl, bands)
    # The weights written out here: CIE 15 illuminant A, S_A = 100 (560/l)^5 (e^(c2 / 2848 560) - 1) /
    # (e^(c2 / 2848 l) - 1), c2 = 1.435e7 nm K, times each channel's band, times the trapezoid rule's dl.
    s_a = 100 * (560 / wl) ** 5 * np.expm1(1.435e7 / (2848 * 560)) / np.expm1(1.435e7 / (2848 * wl))
    dl = np.full(wl.size, wl[1] - wl[0])  # the grid is even: the end points get half
    dl[[0, -1]] *= 0.5
    q = bands * (s_a * dl)[:, None]
    q /= q.sum(axis=0)
    assert np.allclose(out, diffraction.apply_diffraction(img, lens.pixel_pitch_m, lens.working_f_number, wl, q),
                       rtol=1e-6, atol=1e-7)
    assert lens.working_f_number == pytest.approx(11.0 * lens.image_distance_m / 0.008)
    assert out[:, 31].mean() > 0.01 and out[:, 32].mean() < 0.99


@pytest.mark.parametrize("diffraction_on", [False, True])
def test_camsim_run_with_diffraction_blurs_channels_and_cube(tmp_path, diffraction_on):
    """camera.diffraction in a run: the channel integrals and the spectral cube both get the Airy blur (f/22:
    MTF50 of the in-focus edge drops from the pixel-limited ~0.6 cy/px to ~0.13)."""
    from camsim.calibrate import mtf
    from camsim.cli import main
    from camsim.renderer import exr
    from camsim.sensor import io as sensor_io
    from conftest import write_config

    cfg = {"seed": 1, "camera": {"resolution": [96, 64], "f_number": 22.0, "focus_distance_m": 0.6,
                                 "diffraction": diffraction_on},
           "targets": [{"type": "edge", "size_m": [1.0, 1.0]}],
           "views": {"poses": [{"position_m": [0, 0, -0.6], "look_at_m": [0, 0, 0]}]},
           "render": {"spp": 8, "spectral_cube": {"bands": 3, "range_nm": [500, 620], "spp": 16}},
           "calibration": {"enabled": False}}
    out = tmp_path / "run"
    assert main(["run", str(write_config(tmp_path / "c.yaml", cfg)), "--out", str(out), "--quiet"]) == 0
    green = sensor_io.read_channel_integrals(out / "render" / "view_000.exr", ("R", "G", "B"))[..., 1]
    _, cube, _ = exr.read_spectral(out / "render" / "view_000_spectral.exr")
    for image in (green, cube[..., 1]):
        mtf50 = mtf.slanted_edge_mtf(image).mtf50_cy_px
        assert (mtf50 < 0.2) if diffraction_on else (mtf50 > 0.5)


def test_diffracted_irradiance_is_never_negative():
    """Next to black the FFT product rings (a few 1e-5 of the peak, negative): the result is clipped at 0, so the
    sensor never gets a negative photon count (found by fuzzing: a camera turned sideways to dark edges)."""
    from camsim.optics.diffraction import apply_diffraction

    image = np.zeros((64, 80, 1), np.float32)
    image[20:40, 30:50] = 1.0
    out = apply_diffraction(image, (3.75e-6, 3.75e-6), 22.0, np.array([550.0]), np.ones((1, 1)))
    assert out.min() >= 0.0 and 0.9 < out.max() < 1.0
