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


def test_default_steps_equal_develop(tmp_path):
    """The default step list gives exactly the image isp.develop + the sensitivity CCM gave before."""
    rng = np.random.default_rng(5)
    dn = rng.integers(64, 4000, (48, 64)).astype(np.uint16)
    wl, qe, ill = spec = spectral()
    state = pipeline.run_steps(pipeline.PipelineState(dn, "RGGB", 64, 4095, spectral=spec, out_stem=tmp_path / "a"),
                               pipeline.default_steps())
    wb = isp.illuminant_white_balance_gains(wl, qe, ill)
    camera_rgb = isp.develop(dn, "RGGB", 64, 4095, wb_gains=wb)
    np.testing.assert_array_equal(state.camera_rgb, camera_rgb)
    expected = isp.to_srgb8(isp.apply_ccm(camera_rgb, isp.fit_ccm(*isp.chart_colours(wl, qe, ill)[:2])))
    np.testing.assert_array_equal(isp.to_srgb8(state.image), expected)
    assert (tmp_path / "a.png").is_file()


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
