"""The camera plugin's wavelength estimator is unbiased: rendered channel values match the analytic band integrals.

The plugin hands Mitsuba u / 4 so the four wavelengths of a ray are (u + j) / 4 of the film's CDF, one per
quarter (``renderer/camera.py``); with lateral chromatic aberration only the hero wavelength counts and u stays
whole. Either way the expected film value of a pixel seeing spectral radiance L is
    B_c = integral L(lambda) w_c(lambda) dlambda
(the plain-radiance film, ``irradiance_weight`` off, so no geometry enters). The expectation here is computed
independently of the renderer: the same tabulated spectra (linear between grid points, as Mitsuba's regular
spectra) integrated on a 0.05 nm grid. The rendered mean over pixels and seeds must agree within 4.5 standard
errors, the standard error taken from the scatter of the same pixels (independent samples).
"""
import colour
import numpy as np
import pytest

from camsim import assemble, capture
from camsim import config as cfgmod
from camsim.optics import spectra

from conftest import ci_sized_config, tiny_config

SEEDS = (1, 2, 3)
Z_LIMIT = 4.5  # 72 patch-channel comparisons: P(any beyond 4.5 sigma by chance) ~ 5e-4


def _integral(wl, *curves):
    """integral of the product of piecewise-linear curves tabulated on ``wl`` [nm], on a fine grid."""
    fine = np.arange(wl[0], wl[-1] + 1e-9, 0.05)
    product = np.ones_like(fine)
    for c in curves:
        product = product * np.interp(fine, wl, c)
    return np.trapezoid(product, fine, axis=0)


def _renders(asm, spp):
    camera = capture.Camera.create(asm)
    view = asm.views[0]
    return np.stack([camera.render_pass(asm.lens, view.R, view.t, spp, seed, asm.cfg.sensor.exposure_time_s,
                                        irradiance_weight=False) for seed in SEEDS]).astype(np.float64)


def _check(samples, expected):
    """samples [n, C] (independent), expected [C]: the z-scores of the sample means."""
    mean = samples.mean(axis=0)
    se = samples.std(axis=0, ddof=1) / np.sqrt(len(samples))
    return (mean - expected) / se


@pytest.mark.parametrize("lateral_ca, spp", [(0.0, 16), (0.02, 64)], ids=["quarter-stratified", "hero-wavelength"])
def test_flat_field_mean_equals_band_integral(mi, lateral_ca, spp):
    overrides = {"camera.resolution": [64, 48], "camera.pixel_pitch_um": 40.0,
                 "targets": [{"type": "emitter", "size_m": [4.0, 4.0], "position_m": [0.0, 0.0, 1.0],
                              "illuminant": "FL11", "luminance_cd_m2": 100.0}]}  # a spiky spectrum
    if lateral_ca:
        overrides["camera.chromatic_aberration"] = {"lateral_ca_per_100nm": lateral_ca}
    asm = assemble.assemble(cfgmod.parse(tiny_config(**overrides)))
    wl = asm.colour.wavelengths
    radiance = spectra.illuminant_spd("FL11", wl, 100.0)
    expected = np.array([_integral(wl, radiance, asm.colour.band_weights[:, c])
                         for c in range(asm.colour.band_weights.shape[1])])
    films = _renders(asm, spp)
    z = _check(films.reshape(-1, films.shape[-1]), expected)
    assert np.all(np.abs(z) < Z_LIMIT), z
    # Power: the standard error is small enough that a bias of 1 % would be seen (> Z_LIMIT standard errors).
    samples = films.reshape(-1, films.shape[-1])
    assert np.all(samples.std(axis=0, ddof=1) / np.sqrt(len(samples)) < 0.01 * expected / Z_LIMIT)


def test_colorchecker_patch_means_equal_band_integrals(mi):
    cfg = cfgmod.parse(ci_sized_config("colorchecker.yaml", **{"camera.resolution": [320, 240],
                                                               "camera.pixel_pitch_um": 15.0}))
    assert tuple(cfg.illumination.direction) == (0.0, 0.0, 1.0)  # frontal light on a chart facing -z: cos = 1
    asm = assemble.assemble(cfg)
    wl, weights = asm.colour.wavelengths, asm.colour.band_weights
    irradiance = spectra.illuminant_spd(cfg.illumination.illuminant, wl, cfg.illumination.illuminance_lux)
    chart = assemble.colorchecker_truth(cfg, asm.lens, asm.views)
    corners = np.array(chart["views"][asm.views[0].name])  # [24, 4, 2] px
    films = _renders(asm, 4)
    h, w = films.shape[1:3]
    ys, xs = np.mgrid[0:h, 0:w]
    z_all = []
    for k, name in enumerate(chart["patch_names"]):
        sd = colour.SDS_COLOURCHECKERS[cfg.targets[0].chart][name].copy()
        sd.interpolator = colour.LinearInterpolator
        sd.extrapolator_kwargs = {"method": "Constant"}
        rho = np.asarray(sd[wl], float)
        expected = np.array([_integral(wl, rho, irradiance, weights[:, c]) for c in range(weights.shape[1])]) / np.pi
        # pixel centres well inside the patch (half its size around the centre: no edge or defocus mixing)
        centre, half = corners[k].mean(axis=0), 0.25 * np.ptp(corners[k], axis=0)
        inside = (np.abs(xs - centre[0]) < half[0]) & (np.abs(ys - centre[1]) < half[1])
        assert inside.sum() >= 20
        z_all.append(_check(films[:, inside].reshape(-1, films.shape[-1]), expected))
    z_all = np.array(z_all)
    assert np.all(np.abs(z_all) < Z_LIMIT), np.abs(z_all).max()
    # the z-scores of 72 unbiased means scatter as a unit normal
    assert 0.5 < z_all.std() < 1.6
