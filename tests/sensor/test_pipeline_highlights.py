"""Clipped highlights (sensor/pipeline.py highlights step, pipeline.highlights): white balance lifts the clipped
channels with the larger gains above the others, so a clipped white turns magenta (D65) or violet (A) unless the
pipeline handles it. Each mode develops a white patch driven past saturation in every channel to neutral
(CIE Lab a*, b* of the developed sRGB within 1); reconstruct also keeps partially clipped colours; and an image
with nothing clipped develops as it did before the step existed, bit for bit."""
from __future__ import annotations

import colour
import numpy as np
import pytest
from PIL import Image

from camsim import assemble, config
from camsim.optics.thin_lens import irradiance_factor
from camsim.sensor import isp, pipeline, radiometry
from camsim.sensor.cfa import mosaic
from camsim.sensor.model import SensorModel
from camsim.sensor.spectral import channel_response, illuminant_spd
from conftest import small_calibration_config

WAVELENGTHS = np.arange(360.0, 831.0, 5.0)
MODES = ("clip", "blend", "reconstruct")
WHITE = (slice(8, -8), slice(56, -8))  # the white patch's interior (columns 48.. hold it)
GREY = (slice(8, -8), slice(8, 40))


def spectral(illuminant):
    return WAVELENGTHS, SensorModel().quantum_efficiency(WAVELENGTHS)[0], illuminant_spd(illuminant, WAVELENGTHS)


def _camera(illuminant, reflectance=None):
    """Camera response to a surface of ``reflectance`` (default: the perfect white) under the illuminant,
    integral E rho QE_c lambda dlambda, scaled so that the perfect white's green is 1."""
    wl, qe, ill = spectral(illuminant)
    rho = np.ones_like(wl) if reflectance is None else reflectance
    return channel_response(wl, qe, ill * rho) / channel_response(wl, qe, ill)[1]


def _card_and_white(illuminant, white=3.0, grey=0.6 * 0.18):
    """[64, 96, 3] camera values (1 = the white level above black): an 18 % grey card at 60 % exposure on the
    left, a white patch at ``white`` x the white level (its green; every channel past it) on the right."""
    cam = _camera(illuminant)
    image = np.empty((64, 96, 3))
    image[:, :48], image[:, 48:] = grey * cam, white * cam
    return image


def _raw(image, noise_dn=0.0, seed=0):
    """RGGB mosaic in DN (black 64), Gaussian read noise, then the ADC's clip at the white level 4095."""
    dn = mosaic(image, "RGGB") * 4031 + 64
    dn = dn + noise_dn * np.random.default_rng(seed).standard_normal(dn.shape)
    return np.clip(np.rint(dn), 0, 4095).astype(np.uint16)


def _develop(dn, illuminant, steps, out_stem=None):
    return pipeline.run_steps(pipeline.PipelineState(dn, "RGGB", 64, 4095, spectral=spectral(illuminant),
                                                     out_stem=out_stem), steps)


def _lab(linear_srgb):
    return colour.XYZ_to_Lab(colour.sRGB_to_XYZ(linear_srgb, apply_cctf_decoding=False))


def _lab_of_png(path, region):
    srgb = np.asarray(Image.open(path))[region].reshape(-1, 3).mean(axis=0) / 255.0
    return colour.XYZ_to_Lab(colour.sRGB_to_XYZ(srgb))


@pytest.mark.parametrize("illuminant", ["D65", "A"])
def test_without_highlight_handling_a_clipped_white_is_not_neutral(illuminant):
    """The bug being fixed: the steps of before (no highlights step) make the clipped white strongly coloured."""
    steps = [s for s in pipeline.default_steps() if s["step"] not in ("highlights", "srgb_png")]
    lab = _lab(_develop(_raw(_card_and_white(illuminant)), illuminant, steps).image[WHITE].reshape(-1, 3).mean(0))
    print(f"{illuminant}, no highlight handling: clipped white a* {lab[1]:.1f}, b* {lab[2]:.1f}")
    assert np.hypot(lab[1], lab[2]) > 20


@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize("illuminant", ["D65", "A"])
def test_clipped_white_develops_to_neutral(tmp_path, illuminant, mode):
    """Default steps with pipeline.highlights = mode: the white patch, clipped at the white level in every
    channel, has |a*|, |b*| < 1 in the sRGB PNG and in the linear image; the grey card keeps its value."""
    gains = isp.illuminant_white_balance_gains(*spectral(illuminant))
    assert gains.max() / gains.min() > 1.5  # the gains differ enough to colour the clipped white
    dn = _raw(_card_and_white(illuminant), noise_dn=1.0)
    state = _develop(dn, illuminant, pipeline.default_steps(highlights=mode), tmp_path / "v")
    lab_png = _lab_of_png(tmp_path / "v.png", WHITE)
    lab_linear = _lab(state.image[WHITE].reshape(-1, 3).mean(axis=0))
    print(f"{illuminant} {mode}: clipped white, PNG L* {lab_png[0]:.2f} a* {lab_png[1]:.3f} b* {lab_png[2]:.3f}; "
          f"linear L* {lab_linear[0]:.2f} a* {lab_linear[1]:.3f} b* {lab_linear[2]:.3f}")
    assert np.all(np.abs(lab_png[1:]) < 1) and np.all(np.abs(lab_linear[1:]) < 1)
    # every clipped pixel, not only the mean, is neutral (to the opencv demosaic's 16-bit quantisation)
    white = state.image[WHITE].reshape(-1, 3)
    np.testing.assert_allclose(white, white[:, 1:2].repeat(3, axis=1), rtol=1e-4)
    # The grey card is not clipped: as without the step, but for that quantisation, which is of the image's range
    # (sensor/demosaic.py _opencv) and so moves by < 1e-4 when clipping lowers the maximum; bit for bit with a
    # demosaic of fixed scale.
    plain = [s for s in pipeline.default_steps() if s["step"] not in ("highlights", "srgb_png")]
    np.testing.assert_allclose(state.image[GREY], _develop(dn, illuminant, plain).image[GREY], rtol=0, atol=1e-4)
    for_bilinear = [dict(s, method="bilinear") if s["step"] == "demosaic" else s for s in plain]
    np.testing.assert_array_equal(
        _develop(dn, illuminant, pipeline.with_highlights(for_bilinear, mode)).image[GREY],
        _develop(dn, illuminant, for_bilinear).image[GREY])


@pytest.mark.parametrize("mode", MODES)
def test_full_well_limited_sensor_saturates_below_the_white_level(mode):
    """The default sensor fills its well at 3964 DN, below the 4095 white level, and read noise scatters the
    full pixels: the saturation level camsim.assemble gives the step (pipeline.saturation_dn: the full well
    less 4 sigma of that noise) makes the white neutral; the white level would not."""
    illuminant = "D65"
    sensor = SensorModel(resolution=(96, 64))
    assert sensor.full_well_dn < sensor.white_level_dn
    area = radiometry.pixel_area_m2(*sensor.pixel_pitch_m)
    per_unit = float(radiometry.mean_electrons(np.ones((1, 1, 1)), 1.0, irradiance_factor(4.0, 0.01, 0.01), area, 0.01)[0, 0, 0])
    # the white 3 x the full well in green (every channel past it), the grey card at 10 % of it
    integrals = _card_and_white(illuminant, white=3.0, grey=0.1) * sensor.full_well_e / per_unit
    frame = sensor.expose(integrals.astype(np.float32), 1.0, irradiance_factor(4.0, 0.01, 0.01), 0.01, np.random.default_rng(5))
    base = [s for s in pipeline.default_steps() if s["step"] not in ("highlights", "srgb_png")]
    results = {}
    for name, saturation in (("full well", pipeline.saturation_dn(sensor)), ("white level", None)):
        steps = pipeline.with_highlights(base, mode, saturation)
        state = _develop(frame.dn, illuminant, steps)
        results[name] = _lab(state.image[WHITE].reshape(-1, 3).mean(axis=0))
    print(f"{mode}: saturation {pipeline.saturation_dn(sensor):.1f} DN: a*, b* {np.round(results['full well'][1:], 3)};"
          f" at the white level: {np.round(results['white level'][1:], 2)}")
    assert np.all(np.abs(results["full well"][1:]) < 1)
    assert np.hypot(*results["white level"][1:]) > 2  # (reconstruct then finds nothing clipped: magenta)


@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize("illuminant", ["D65", "A"])
def test_unclipped_image_is_unchanged_bit_for_bit(tmp_path, illuminant, mode):
    """The 24 ColorChecker patches at half exposure with read noise, nothing near saturation: the default steps
    with the highlights step give the same float32 image, the same camera RGB and the same PNG bytes as without
    it, and the same image as isp.develop (the stand-alone development, which has no highlight handling)."""
    spec = spectral(illuminant)
    patches = colour.SDS_COLOURCHECKERS["ColorChecker N Ohta"]
    shape = colour.SpectralShape(360, 830, 5)
    cams = [_camera(illuminant, sd.copy().align(shape, extrapolator_kwargs={"method": "Constant"}).values)
            for sd in patches.values()]
    image = np.kron(np.reshape(cams, (4, 6, 3)), np.ones((12, 12, 1))) * 0.5
    dn = _raw(image, noise_dn=2.0, seed=3)
    with_step = pipeline.default_steps(highlights=mode)
    without = [s for s in with_step if s["step"] != "highlights"]
    a = _develop(dn, illuminant, with_step, tmp_path / "a")
    b = _develop(dn, illuminant, without, tmp_path / "b")
    assert a.record["highlights"]["mode"] == mode
    np.testing.assert_array_equal(a.image, b.image)
    np.testing.assert_array_equal(a.camera_rgb, b.camera_rgb)
    assert (tmp_path / "a.png").read_bytes() == (tmp_path / "b.png").read_bytes()
    ccm = isp.fit_ccm(*isp.chart_colours(*spec)[:2])
    reference = isp.develop(dn, "RGGB", 64, 4095, wb_gains=isp.illuminant_white_balance_gains(*spec), ccm=ccm)
    np.testing.assert_array_equal(a.image, reference)


def _ramp(illuminant, patch, top=6.0, width=320):
    """A ColorChecker patch lit by an exposure ramp: its brightest channel from 0.4 to ``top`` x the white
    level across ``width`` columns. Returns the RGGB raw (read noise 1 DN) and the true white-balanced camera
    RGB of each column (unclipped)."""
    sd = colour.SDS_COLOURCHECKERS["ColorChecker N Ohta"][patch]
    cam = _camera(illuminant, sd.copy().align(colour.SpectralShape(360, 830, 5),
                                              extrapolator_kwargs={"method": "Constant"}).values)
    ramp = np.geomspace(0.4, top, width) / cam.max()
    image = cam * ramp[None, :, None] * np.ones((48, 1, 1))
    return _raw(image, noise_dn=1.0, seed=7), image[0] * isp.illuminant_white_balance_gains(*spectral(illuminant))


@pytest.mark.parametrize("patch", ["orange", "yellow", "light skin", "blue sky"])
def test_reconstruct_keeps_partially_clipped_colours(patch):
    """Where one or two channels are clipped, reconstruct rebuilds them from the unclipped ones with the colour
    of the unclipped part of the same surface: hue within 2 degrees and chroma within 10 % of the truth (the
    same surface unclipped, through the same CCM), lightness rising with the exposure; clip and blend lose the
    hue (tens of degrees) there. All clipped columns (the ramp's end) are neutral."""
    illuminant = "D65"
    spec = spectral(illuminant)
    dn, truth_cam = _ramp(illuminant, patch)
    ccm = isp.fit_ccm(*isp.chart_colours(*spec)[:2])
    base = [s for s in pipeline.default_steps() if s["step"] not in ("highlights", "srgb_png")]
    levels = np.asarray(isp.illuminant_white_balance_gains(*spec), np.float64)  # S_c (saturation 1)
    clipped = (truth_cam >= levels).sum(axis=1)
    partial = np.flatnonzero((clipped >= 1) & (clipped < 3))[3:-3]  # away from the demosaic's blend
    every = np.flatnonzero(clipped == 3)[3:]
    lab_truth = _lab(truth_cam[partial] @ ccm.T)
    hue_error = {}
    for mode in MODES:
        image = _develop(dn, illuminant, pipeline.with_highlights(base, mode)).image
        lab = _lab(image[8:-8, partial].mean(axis=0))
        dh = np.degrees(np.angle(np.exp(1j * (np.arctan2(lab[:, 2], lab[:, 1])
                                              - np.arctan2(lab_truth[:, 2], lab_truth[:, 1])))))
        chroma = np.hypot(lab[:, 1], lab[:, 2]) / np.hypot(lab_truth[:, 1], lab_truth[:, 2])
        hue_error[mode] = np.abs(dh).mean()
        print(f"{patch}, {len(partial)} partially clipped columns, {mode}: hue error mean {np.abs(dh).mean():.2f} "
              f"max {np.abs(dh).max():.2f} deg, chroma ratio {chroma.min():.3f}..{chroma.max():.3f}")
        if mode == "reconstruct":
            assert np.abs(dh).max() < 2 and np.all(np.abs(chroma - 1) < 0.1)
            assert np.all(np.diff(lab[:, 0]) > -0.5)  # lightness keeps rising with the exposure
            if every.size:
                core = image[8:-8, every].reshape(-1, 3)
                np.testing.assert_allclose(core, core[:, :1].repeat(3, axis=1), rtol=1e-5)
    assert min(hue_error["clip"], hue_error["blend"]) > 10


@pytest.mark.parametrize("mode, placement", [("clip", "before demosaic"), ("clip", "after demosaic"),
                                             ("blend", "after demosaic"), ("reconstruct", "after demosaic")])
def test_geometry_sees_the_recorded_values(mode, placement):
    """The step renders colour; geometry is measured on camera_rgb (the linear gray of calibration), which must
    hold what the sensor recorded. On a ramp where one, then two, then all three channels clip, every mode and
    placement gives the camera RGB of the same steps without the step, bit for bit, while the developed image is
    the step's (and there are recorded values above the clip level L for it to handle). Demosaicing the
    mosaic clipped at L for geometry (87b43ea..4f4d3d9) put corners 0.121 px RMS from the truth instead of
    0.080 px on a distorted 800x600 camera with whites at 180 % of the full well."""
    dn, _ = _ramp("D65", "light skin")
    plain = [s for s in pipeline.default_steps() if s["step"] not in ("highlights", "srgb_png")]
    at = [s["step"] for s in plain].index("white_balance" if placement == "before demosaic" else "demosaic") + 1
    steps = plain[:at] + [{"step": "highlights", "mode": mode}] + plain[at:]
    handled, recorded = _develop(dn, "D65", steps), _develop(dn, "D65", plain)
    np.testing.assert_array_equal(handled.camera_rgb, recorded.camera_rgb)
    level = min(handled.record["highlights"]["clip_levels"])
    assert (recorded.camera_rgb > 1.05 * level).mean() > 0.1  # what a clip at L would cut
    assert np.abs(handled.image - recorded.image).max() > 0.05   # the developed image is the step's


def test_blend_keeps_lightness_and_clips_chroma():
    """isp.blend_highlights (dcraw -H 2) on random values: pixels above L keep R + G + B, their chroma (in dcraw's
    opponent space) is that of the values clipped at L, its hue theirs; pixels at or below L are untouched."""
    rng = np.random.default_rng(11)
    rgb = rng.uniform(0, 2, (40, 50, 3)).astype(np.float32)
    level = 1.0
    out = isp.blend_highlights(rgb, level)
    over = np.any(rgb > level, axis=-1)
    np.testing.assert_array_equal(out[~over], rgb[~over])
    opp = np.array([[np.sqrt(3), -np.sqrt(3), 0], [-1, -1, 2]])
    c0, c1, c = rgb[over].astype(np.float64), np.minimum(rgb[over], level).astype(np.float64), out[over]
    np.testing.assert_allclose(c.sum(axis=1), c0.sum(axis=1), rtol=1e-5)
    np.testing.assert_allclose(np.linalg.norm(c @ opp.T, axis=1), np.linalg.norm(c1 @ opp.T, axis=1), atol=1e-5)
    h0, h = np.arctan2(*(c0 @ opp.T).T), np.arctan2(*(c @ opp.T).T)
    moving = np.linalg.norm(c1 @ opp.T, axis=1) > 1e-3
    np.testing.assert_allclose(np.angle(np.exp(1j * (h - h0)))[moving], 0, atol=1e-4)


def test_step_order_and_parameters_are_checked():
    with pytest.raises(pipeline.StepError, match="after white_balance"):
        pipeline.validate_steps([{"step": "highlights"}, {"step": "white_balance"}, {"step": "demosaic"}])
    with pytest.raises(pipeline.StepError, match="after demosaic"):
        pipeline.validate_steps([{"step": "white_balance"}, {"step": "highlights", "mode": "reconstruct"},
                                 {"step": "demosaic"}])
    with pytest.raises(pipeline.StepError, match="must be one of clip, blend, reconstruct"):
        pipeline.validate_steps([{"step": "white_balance"}, {"step": "highlights", "mode": "magic"}])
    with pytest.raises(pipeline.StepError, match="saturation_dn must be a number"):
        pipeline.validate_steps([{"step": "white_balance"}, {"step": "highlights", "saturation_dn": "full"}])
    with pytest.raises(pipeline.StepError, match="needs a colour sensor"):
        pipeline.validate_steps([{"step": "demosaic"}, {"step": "highlights"}], channels=1)


def test_config_key_builds_the_step():
    """pipeline.highlights picks the mode of the step the assembly puts into the default list (clip after white
    balance, the others after demosaic) and into an explicit list without one, with the sensor's saturation
    level; an explicit highlights step of another mode than an explicit key is refused."""
    def steps(**overrides):
        cfg = config.parse(small_calibration_config(**overrides))
        return assemble.steps_of(cfg, assemble.sensor_of(cfg)), assemble.sensor_of(cfg)

    default, sensor = steps()
    names = [s["step"] for s in default]
    assert names.index("highlights") == names.index("white_balance") + 1
    assert default[names.index("highlights")] == {"step": "highlights", "mode": "clip",
                                                  "saturation_dn": pipeline.saturation_dn(sensor)}
    assert pipeline.saturation_dn(sensor) < sensor.full_well_dn < sensor.white_level_dn
    for mode in ("blend", "reconstruct"):
        got = steps(**{"pipeline.highlights": mode})[0]
        names = [s["step"] for s in got]
        assert names.index("highlights") == names.index("demosaic") + 1
        assert got[names.index("highlights")]["mode"] == mode
    explicit = [{"step": "black_level"}, {"step": "white_balance"}, {"step": "demosaic"}, {"step": "srgb_png"}]
    got = steps(**{"pipeline.steps": explicit, "pipeline.highlights": "reconstruct"})[0]
    assert [s["step"] for s in got] == ["black_level", "white_balance", "demosaic", "highlights", "srgb_png"]
    own = explicit[:2] + [{"step": "highlights", "mode": "blend", "saturation_dn": 3000}] + explicit[2:]
    own[2]["mode"] = "clip"
    got = steps(**{"pipeline.steps": own})[0]
    assert got[2] == {"step": "highlights", "mode": "clip", "saturation_dn": 3000}
    with pytest.raises(config.ConfigError, match="pipeline.highlights"):
        steps(**{"pipeline.steps": own, "pipeline.highlights": "blend"})
