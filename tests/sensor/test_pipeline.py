"""The image pipeline's steps (sensor/pipeline.py) against the formulas they implement."""
from __future__ import annotations

import numpy as np
import pytest
import tifffile

from camsim.sensor import isp, pipeline
from camsim.sensor.cfa import mosaic
from camsim.sensor.model import SensorModel
from camsim.sensor.spectral import illuminant_spd

WAVELENGTHS = np.arange(360.0, 831.0, 5.0)


def spectral(illuminant="D65"):
    return WAVELENGTHS, SensorModel().quantum_efficiency(WAVELENGTHS)[0], illuminant_spd(illuminant, WAVELENGTHS)


def _srgb_oetf(x):
    """IEC 61966-2-1: 12.92 x below 0.0031308, else 1.055 x^(1/2.4) - 0.055."""
    return np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(np.maximum(x, 0), 1 / 2.4) - 0.055)


def _raw_of(reflectance, wl, qe, ill, level, pattern="RGGB", shape=(48, 64)):
    """Noise-free raw DN of a uniform surface of spectral ``reflectance`` under ``ill``: the channel responses
    integral E rho QE_c lambda dlambda (the sensor's electrons-per-joule curves, written out here), scaled so
    that the perfect white's green is ``level`` of the range above black (64 .. 4095)."""
    w = qe * wl[:, None]
    cam = np.trapezoid(ill[:, None] * reflectance[:, None] * w, wl, axis=0) / np.trapezoid(ill * w[:, 1], wl)
    return np.rint(mosaic(np.broadcast_to(cam * level, shape + (3,)), pattern) * 4031 + 64).astype(np.uint16)


@pytest.mark.parametrize("illuminant", ["D65", "A"])
def test_default_steps_develop_a_spectrally_flat_grey_to_its_srgb_value(tmp_path, illuminant):
    """An 18 % grey (flat spectrum) under any illuminant: as-shot white balance makes it neutral and the
    white-preserving CCM keeps it so, so the linear sRGB is 0.18 x level in every channel, and the PNG holds the
    IEC 61966-2-1 encoding of it. Tolerance: the raw's rounding, 0.5 DN of 4031 (1.2e-4 in linear)."""
    wl, qe, ill = spec = spectral(illuminant)
    level = 0.6
    dn = _raw_of(np.full(wl.size, 0.18), wl, qe, ill, level)
    state = pipeline.run_steps(pipeline.PipelineState(dn, "RGGB", 64, 4095, spectral=spec, out_stem=tmp_path / "a"),
                               pipeline.default_steps())
    linear = 0.18 * level
    np.testing.assert_allclose(state.image[4:-4, 4:-4], linear, atol=3 * 0.5 / 4031)
    from PIL import Image

    png = np.asarray(Image.open(tmp_path / "a.png"))
    assert np.abs(png[4:-4, 4:-4].astype(int) - np.round(255 * _srgb_oetf(linear))).max() <= 1


def test_default_steps_develop_the_colorchecker_to_its_colorimetric_srgb():
    """Each ColorChecker patch under D65 through the default steps against colour-science's colorimetry of the
    same reflectance (CIE 1931 2 deg, D65, sRGB): CIE 2000 Delta E. A 3x3 matrix cannot be exact (the camera's
    curves are not a linear combination of the CMFs, the Luther condition), so the bound is the 3x3 limit for
    this sensor, mean 2 and max 5 (measured 1.1 and 4.1); the neutral patches, flat-ish spectra, within 1."""
    import colour

    wl, qe, ill = spec = spectral("D65")
    patches = colour.SDS_COLOURCHECKERS["ColorChecker N Ohta"]
    level = 0.5
    shape = colour.SpectralShape(360, 780, 5)  # where the CMFs, D65 and the chart's data all are tabulated
    cmfs = colour.MSDS_CMFS["CIE 1931 2 Degree Standard Observer"].copy().align(shape)
    d65 = colour.SDS_ILLUMINANTS["D65"].copy().align(shape)
    lab_pipeline, lab_truth = [], []
    for name, sd in patches.items():
        refl = sd.copy().align(colour.SpectralShape(360, 830, 5), extrapolator_kwargs={"method": "Constant"})
        dn = _raw_of(refl.values, wl, qe, ill, level, shape=(16, 16))
        state = pipeline.run_steps(pipeline.PipelineState(dn, "RGGB", 64, 4095, spectral=spec),
                                   [st for st in pipeline.default_steps() if st["step"] != "srgb_png"])
        rgb = state.image[4:-4, 4:-4].reshape(-1, 3).mean(axis=0) / level
        lab_pipeline.append(colour.XYZ_to_Lab(colour.sRGB_to_XYZ(rgb, apply_cctf_decoding=False)))
        xyz = colour.sd_to_XYZ(sd.copy().align(shape, extrapolator_kwargs={"method": "Constant"}), cmfs, d65) / 100
        lab_truth.append(colour.XYZ_to_Lab(xyz))
    de = colour.delta_E(np.array(lab_pipeline), np.array(lab_truth), method="CIE 2000")
    print(f"default steps vs colorimetry, ColorChecker under D65: mean dE00 {de.mean():.2f}, max {de.max():.2f}")
    assert de.mean() < 2.0 and de.max() < 5.0
    assert de[18:].max() < 1.0, de[18:]  # the six neutral patches


@pytest.mark.parametrize("illuminant", ["D65", "A"])
def test_gray_world_equals_as_shot_on_a_grey_scene(illuminant):
    """A uniform grey lit by the illuminant: gray-world gains = the as-shot gains (both make it neutral)."""
    wl, qe, ill = spec = spectral(illuminant)
    from camsim.sensor.spectral import channel_response

    grey = 0.3 * channel_response(wl, qe, ill) / channel_response(wl, qe, ill).max()
    raw = mosaic(np.broadcast_to(grey, (32, 32, 3)), "GRBG").astype(np.float32)
    states = []
    for method in ("as_shot", "gray_world"):
        st = pipeline.PipelineState(raw.copy(), "GRBG", 0, 1, spectral=spec)
        pipeline.white_balance(st, method)
        states.append(st)
    np.testing.assert_allclose(states[0].record["wb_gains"], states[1].record["wb_gains"], rtol=1e-6)
    pipeline.demosaic(states[0], "bilinear")
    np.testing.assert_allclose(states[0].image, states[0].image[..., 1:2].repeat(3, axis=2), rtol=1e-5)


def test_chart_steps_use_the_fitted_correction():
    rgb = np.random.default_rng(1).uniform(0.1, 0.9, (8, 8, 3)).astype(np.float32)
    m = np.array([[1.5, -0.3, -0.2], [-0.1, 1.2, -0.1], [0.0, -0.4, 1.4]])
    st = pipeline.PipelineState(rgb.copy(), None, 0, 1, chart={"wb_gains": [2.0, 1.0, 0.5], "ccm": m.tolist()})
    pipeline.white_balance(st, "chart")
    pipeline.colour_correction(st, "chart", "3x3")
    np.testing.assert_allclose(st.image, (rgb * [2.0, 1.0, 0.5]) @ m.T, rtol=1e-5)
    with pytest.raises(ValueError, match="root_polynomial"):
        pipeline.colour_correction(st, "chart", "root_polynomial")


def test_root_polynomial_fits_the_chart_better_than_3x3():
    wl, qe, ill = spec = spectral("A")
    camera, target = isp.chart_colours(wl, qe, ill)[:2]
    errors = {}
    for model in ("3x3", "root_polynomial"):
        st = pipeline.PipelineState(camera.reshape(4, 6, 3).astype(np.float32), None, 0, 1, spectral=spec)
        pipeline.colour_correction(st, "sensitivities", model)
        errors[model] = np.abs(st.image.reshape(24, 3) - target).mean()
    assert errors["root_polynomial"] < errors["3x3"]
    # exposure invariance of the root-polynomial terms (Finlayson 2015): phi(k rgb) = k phi(rgb)
    matrix = np.random.default_rng(2).normal(size=(3, 6))
    x = camera.reshape(4, 6, 3).astype(np.float32)
    np.testing.assert_allclose(pipeline.apply_root_polynomial(2 * x, matrix),
                               2 * pipeline.apply_root_polynomial(x, matrix), rtol=1e-5, atol=1e-6)


@pytest.mark.parametrize("encoding", ["linear", "srgb"])
def test_tiff16_roundtrip(tmp_path, encoding):
    rgb = np.random.default_rng(4).uniform(0, 1, (16, 16, 3)).astype(np.float32)
    st = pipeline.PipelineState(rgb, None, 0, 1, out_stem=tmp_path / "t")
    pipeline.tiff16(st, encoding)
    data = tifffile.imread(tmp_path / "t.tif")
    assert data.dtype == np.uint16 and data.shape == (16, 16, 3)
    values = data / 65535.0
    if encoding == "srgb":
        values = isp.colour.cctf_decoding(values, function="sRGB")
    np.testing.assert_allclose(values, rgb, atol=2e-4 if encoding == "srgb" else 0.6 / 65535)


def test_unknown_step_and_parameter():
    with pytest.raises(ValueError, match="unknown step 'blur'"):
        pipeline.validate_steps([{"step": "blur"}])
    with pytest.raises(ValueError, match=r"unknown parameter of demosaic; allowed: method"):
        pipeline.validate_steps([{"step": "demosaic", "strength": 2}])
