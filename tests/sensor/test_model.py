"""Sensor stage: each formula against its analytic answer."""

import cv2
import colour
import numpy as np
import OpenEXR
import pytest

from camsim.optics.thin_lens import irradiance_factor
from camsim.sensor import adc, cfa, demosaic, io, isp, noise_model, radiometry, spectral
from camsim.sensor.model import SensorModel

PLANCK_J_S = 6.62607015e-34  # exact SI values since 2019, written out so the test does not share scipy's
SPEED_OF_LIGHT_M_PER_S = 299792458.0
WAVELENGTHS_NM = np.arange(380.0, 781.0, 5.0)
BAYER = ("RGGB", "BGGR", "GRBG", "GBRG")


def sample_sigma_of_variance_ratio(mean, n):
    """SD of s^2 / mean for n Poisson(mean) samples: Var(s^2) ~ (mu4 - sigma^4) / n, mu4 = m (1 + 3 m)."""
    return np.sqrt((mean + 2 * mean**2) / n) / mean


# --- spectral / radiometry -----------------------------------------------------------------------------------


def test_irradiance_factor_hand_values():
    assert irradiance_factor(1.0, 0.05, 0.05) == pytest.approx(np.pi / 4, rel=1e-15)
    # N = 2 focused at 2f (d1 = 2f): pi / 16 * (1/2)^2 = pi / 64
    assert irradiance_factor(2.0, 0.05, 0.1) == pytest.approx(np.pi / 64, rel=1e-15)
    assert radiometry.pixel_area_m2(4e-6, 5e-6) == pytest.approx(2e-11, rel=1e-15)


def test_electrons_per_joule_at_555nm():
    expected = 555e-9 / (PLANCK_J_S * SPEED_OF_LIGHT_M_PER_S)  # 2.79394e18 photons per joule
    assert expected == pytest.approx(2.79394e18, rel=1e-5)
    assert spectral.electrons_per_joule([555.0], [1.0])[0] == pytest.approx(expected, rel=1e-12)
    assert spectral.electrons_per_joule([555.0], [[0.5, 0.25]])[0] == pytest.approx([expected / 2, expected / 4])


def test_quantum_efficiency_scaling_and_mono():
    qe, names = spectral.quantum_efficiency(WAVELENGTHS_NM, peak_qe=0.6)
    assert names == ("R", "G", "B") and qe.shape == (WAVELENGTHS_NM.size, 3)
    assert qe.max() == pytest.approx(0.6, rel=1e-12) and qe.min() >= 0
    # peak of the table, not of the grid: a sub-grid gives the same values where they overlap
    assert np.array_equal(spectral.quantum_efficiency(WAVELENGTHS_NM[::3], peak_qe=0.6)[0], qe[::3])
    outside = spectral.quantum_efficiency([300.0, 379.0, 781.0, 1000.0])[0]
    assert np.all(outside == 0)
    mono, mono_names = spectral.quantum_efficiency(WAVELENGTHS_NM, "mono")
    assert mono_names == ("Y",) and mono.shape == (WAVELENGTHS_NM.size, 1) and mono.max() == pytest.approx(0.5)
    with pytest.raises(ValueError, match="sensitivities"):
        spectral.quantum_efficiency(WAVELENGTHS_NM, "no such camera")


def test_mean_electrons_flat_band_image():
    # G = pi/16 (N = 2, f = d1); B = 0.5 * 2e18; A = 16e-12 m^2; t = 10 ms -> pi/16 * 1e18 * 1.6e-13 = pi * 1e4
    bands = np.full((4, 6, 3), 0.5, dtype=np.float32)
    electrons = radiometry.mean_electrons(bands, 2e18, irradiance_factor(2.0, 0.05, 0.05), 16e-12, 0.01)
    assert electrons.dtype == np.float32 and electrons.shape == bands.shape
    np.testing.assert_allclose(electrons, np.pi * 1e4, rtol=1e-6)


def test_band_convention_matches_photon_count():
    """Rendered band integrals with model.bands, times band_scale, give the camera-equation photon count."""
    model = SensorModel(resolution=(3, 2), pixel_pitch_m=(3.45e-6, 3.45e-6), shot_noise=False, read_noise=False,
                        dark_noise=False)
    radiance = np.full(WAVELENGTHS_NM.size, 0.01)  # W m^-2 sr^-1 nm^-1
    weights, band_scale = model.bands(WAVELENGTHS_NM)
    assert weights.max() == pytest.approx(1.0)
    rendered = np.trapezoid(radiance[:, None] * weights, WAVELENGTHS_NM, axis=0)  # what the film integrates
    f_number, focal_m, image_m, time_s = 4.0, 0.05, 0.052, 0.02
    frame = model.expose(np.broadcast_to(rendered, (2, 3, 3)).astype(np.float32), band_scale,
                         irradiance_factor(f_number, focal_m, image_m), time_s, np.random.default_rng(0))
    irradiance = np.pi * radiance / (4 * f_number**2) * (focal_m / image_m) ** 2
    qe = model.quantum_efficiency(WAVELENGTHS_NM)[0]
    photons_per_nm = irradiance * 3.45e-6**2 * time_s * WAVELENGTHS_NM * 1e-9 / (PLANCK_J_S * SPEED_OF_LIGHT_M_PER_S)
    expected = np.trapezoid(photons_per_nm[:, None] * qe, WAVELENGTHS_NM, axis=0)
    np.testing.assert_allclose(frame.electrons_mean[1, 2], expected, rtol=1e-6)


# --- noise ---------------------------------------------------------------------------------------------------


def collected(signal_e, rng, dark_e=0.0, read_noise_e=0.0, full_well_e=1e9, quantise=True, **switches):
    """The production noise chain (noise_model.simulate) at unit gain, no black level and a 16-bit ADC, so the
    DN are the collected electrons (plus read noise, offset by 1000 DN when it is on)."""
    black = 1000 if read_noise_e else 0
    dn = noise_model.simulate(np.asarray(signal_e, np.float32), rng, dark_mean_e=dark_e, full_well_e=full_well_e,
                              read_noise_e=read_noise_e, gain_dn_per_e=1.0, black_level_dn=black,
                              white_level_dn=65535, noise=noise_model.NoiseModel(quantise=quantise),
                              read_noise_on=bool(read_noise_e), **switches)
    return dn.astype(np.float64) - black


@pytest.mark.parametrize("signal_e, dark_e", [(0.3, 0.2), (3.0, 2.0), (1000.0, 0.0)])
def test_poisson_variance_equals_mean(signal_e, dark_e):
    """Signal and dark current share one exact Poisson draw on the path every run takes (both noises on)."""
    shape = (1000, 1000)
    n = shape[0] * shape[1]
    electrons = collected(np.full(shape, signal_e), np.random.default_rng(int(signal_e * 10)), dark_e)
    mean = signal_e + dark_e
    assert np.all(electrons == np.round(electrons))
    assert abs(electrons.mean() - mean) < 3 * np.sqrt(mean / n)
    assert abs(electrons.var(ddof=1) / mean - 1) < 3 * sample_sigma_of_variance_ratio(mean, n)


def test_noise_switches():
    shape = (400, 500)
    n = shape[0] * shape[1]
    quiet = collected(np.full(shape, 50.0), np.random.default_rng(2), 7.0, shot_noise=False, dark_noise=False)
    np.testing.assert_array_equal(quiet, 57.0)
    dark_only = collected(np.full(shape, 50.0), np.random.default_rng(2), 7.0, shot_noise=False)
    assert abs(dark_only.var(ddof=1) / 7.0 - 1) < 3 * sample_sigma_of_variance_ratio(7.0, n)
    assert abs(dark_only.mean() - 57.0) < 3 * np.sqrt(7.0 / n)


def test_read_noise_sigma():
    shape, sigma = (1000, 1000), 3.0
    n = shape[0] * shape[1]
    electrons = collected(np.zeros(shape), np.random.default_rng(3), read_noise_e=sigma, quantise=False,
                          shot_noise=False, dark_noise=False)
    assert abs(electrons.mean()) < 3 * sigma / np.sqrt(n)
    assert abs(electrons.std(ddof=1) - sigma) < 3 * sigma / np.sqrt(2 * (n - 1))


def test_full_well_clipping():
    electrons = collected(np.array([[20_000.0, 100.0]]), np.random.default_rng(4), full_well_e=10_000)
    assert electrons[0, 0] == 10_000 and electrons[0, 1] < 10_000
    model = SensorModel(resolution=(4, 2), read_noise=False, dark_noise=False)
    frame = model.expose(np.full((2, 4, 3), 1e3, np.float32), 1e18, irradiance_factor(2.0, 0.05, 0.05), 1.0, np.random.default_rng(5))
    full_well_dn = round(0.39 * 10_000) + 64  # the default sensor: gain x full well + black level
    assert (model.base_gain_dn_per_e, model.full_well_e, model.black_level_dn) == (0.39, 10_000, 64)
    assert frame.metadata["full_well_dn"] == full_well_dn < frame.white_level_dn
    np.testing.assert_array_equal(frame.dn, full_well_dn)


def test_stage_rng_streams():
    from camsim.seeds import stage_rng

    a = stage_rng(7, "sensor", 0).standard_normal(5)
    np.testing.assert_array_equal(a, stage_rng(7, "sensor", 0).standard_normal(5))
    assert not np.array_equal(a, stage_rng(7, "sensor", 1).standard_normal(5))
    assert not np.array_equal(a, stage_rng(8, "sensor", 0).standard_normal(5))
    assert not np.array_equal(a, stage_rng(7, "views", 0).standard_normal(5))


# --- ADC -----------------------------------------------------------------------------------------------------


def test_adc_gain_black_level_and_clipping():
    """DN = clip(rint(K n) + black, 0, 2^bits - 1) on the production path (no noise: n is the signal)."""
    signal = np.array([[0.0, 1000.0, 1e6]], np.float32)

    def dn(gain, black=64, white=4095):
        return noise_model.simulate(signal, np.random.default_rng(0), dark_mean_e=0.0, full_well_e=1e9,
                                    read_noise_e=0.0, gain_dn_per_e=gain, black_level_dn=black, white_level_dn=white,
                                    shot_noise=False, dark_noise=False, read_noise_on=False)

    base, double = dn(adc.conversion_gain(0.5, 100, 100)), dn(adc.conversion_gain(0.5, 200, 100))
    assert base.dtype == np.uint16
    assert base[0, 0] == 64 and base[0, 1] == 564 and double[0, 1] == 1064  # ISO x2 doubles DN above black
    assert base[0, 2] == 4095 == adc.white_level_dn(12)
    assert dn(1.0, 0, 65535)[0, 2] == 65535
    assert adc.full_well_dn(10_000, 0.3, 64, 12) == 3064  # full-well limited
    assert adc.full_well_dn(10_000, 1.2, 64, 12) == 4095  # ADC limited
    with pytest.raises(ValueError, match="adc_bits"):
        adc.white_level_dn(17)


# --- CFA and demosaicing -------------------------------------------------------------------------------------


@pytest.mark.parametrize("pattern", BAYER)
def test_mosaic_picks_pattern_channel(pattern):
    index_image = np.broadcast_to(np.arange(3, dtype=np.float32), (4, 6, 3))
    raw = cfa.mosaic(index_image, pattern)
    letters = np.array(["R", "G", "B"])[raw.astype(int)]
    assert "".join(letters[:2, :2].ravel()) == pattern
    np.testing.assert_array_equal(letters, np.tile(letters[:2, :2], (2, 3)))
    mask = cfa.pattern_mask(pattern, (4, 6))
    assert mask.shape == (4, 6, 3) and np.all(mask.sum(axis=2) == 1)


def smooth_image(height=96, width=128):
    """0.5 + 0.4 sin(k . x) per channel, and the second-order error bound of bilinear demosaicing on it.

    A missing sample interpolated as the mean of its 2 (or 4) nearest same-colour samples at offsets (+-1, 0) or
    (+-1, +-1) has error (f_xx + f_yy) / 2 + O(h^4) at worst; |f_xx| + |f_yy| <= 0.4 (kx^2 + ky^2).
    """
    y, x = np.mgrid[0:height, 0:width].astype(np.float64)
    wavevectors = np.array([[1 / 9, 1 / 13], [-1 / 17, 1 / 7], [1 / 11, 1 / 11]])
    image = np.stack([0.5 + 0.4 * np.sin(kx * x + ky * y + c) for c, (kx, ky) in enumerate(wavevectors)], -1)
    bound = 0.4 * (wavevectors**2).sum(axis=1).max() / 2
    return image.astype(np.float32), bound


def psnr_db(estimate, truth, border=2):
    """PSNR for a peak of 1, ignoring a border where each method extends the image its own way."""
    inner = (slice(border, -border), slice(border, -border))
    return 10 * np.log10(1 / np.mean((estimate[inner] - truth[inner]) ** 2))


@pytest.mark.parametrize("suffix, dtype", [("", np.uint16), ("_EA", np.uint16), ("_VNG", np.uint8)])
@pytest.mark.parametrize("pattern", BAYER)
def test_opencv_bayer_code_found_empirically(pattern, suffix, dtype):
    """Try every two-letter OpenCV Bayer code on a known mosaic: the table must name the one that reconstructs."""
    image, _ = smooth_image()
    top = np.iinfo(dtype).max
    raw = np.rint(cfa.mosaic(image, pattern) * top).astype(dtype)
    scores = {code: psnr_db(cv2.cvtColor(raw, getattr(cv2, f"COLOR_Bayer{code}2RGB{suffix}")) / top, image)
              for code in ("RG", "BG", "GR", "GB")}
    best = max(scores, key=scores.get)
    assert best == demosaic.OPENCV_BAYER_CODES[pattern]
    assert sorted(scores.values())[-2] < 20 < scores[best]  # wrong codes swap or shift colours: no near miss


# Bilinear-type methods must meet the second-order bound (PSNR >= -20 log10(bound), every pixel at the bound:
# 46.4 dB here). VNG is non-linear (gradient-selected neighbours) and 8-bit (quantisation alone caps it at
# 58.9 dB), with no such bound: it must reach 40 dB, RMS error 1 % of full scale, where a wrong code gives ~10 dB.
@pytest.mark.parametrize("method", ["bilinear", "opencv", "opencv_ea", "opencv_vng"])
@pytest.mark.parametrize("pattern", BAYER)
@pytest.mark.parametrize("as_uint16", [False, True])
def test_mosaic_demosaic_roundtrip(pattern, method, as_uint16):
    image, bound = smooth_image()
    raw = cfa.mosaic(image, pattern)
    scale = 65535.0 if as_uint16 else 1.0
    if as_uint16:
        raw = np.rint(raw * scale).astype(np.uint16)
    rgb = demosaic.demosaic(raw, pattern, method)
    assert rgb.dtype == np.float32 and rgb.shape == image.shape
    threshold = 40.0 if method == "opencv_vng" else -20 * np.log10(bound)
    score = psnr_db(rgb / scale, image)
    print(f"demosaic {method:10s} {pattern} {raw.dtype}: PSNR {score:.1f} dB (threshold {threshold:.1f})")
    assert score > threshold


def test_bilinear_equals_opencv_bilinear_inside():
    image, _ = smooth_image()
    raw = np.rint(cfa.mosaic(image, "GRBG") * 65535).astype(np.uint16)
    ours, theirs = demosaic.demosaic(raw, "GRBG", "bilinear"), demosaic.demosaic(raw, "GRBG", "opencv")
    np.testing.assert_allclose(ours[2:-2, 2:-2], theirs[2:-2, 2:-2], atol=1.0)  # OpenCV rounds to integer DN


# --- white balance, colour correction, encoding --------------------------------------------------------------


@pytest.mark.parametrize("illuminant", ["D65", "A", "FL2"])
def test_white_balance_makes_illuminant_white_neutral(illuminant):
    model = SensorModel(resolution=(6, 4))
    spd = spectral.illuminant_spd(illuminant, WAVELENGTHS_NM) * 0.01  # a white diffuser lit by it, any scale
    weights, band_scale = model.bands(WAVELENGTHS_NM)
    rendered = np.trapezoid(spd[:, None] * weights, WAVELENGTHS_NM, axis=0)
    frame = model.expose(np.broadcast_to(rendered, (4, 6, 3)).astype(np.float32), band_scale, irradiance_factor(2.8, 0.05, 0.05),
                         0.01, np.random.default_rng(9))
    qe = model.quantum_efficiency(WAVELENGTHS_NM)[0]
    gains = isp.illuminant_white_balance_gains(WAVELENGTHS_NM, qe, spd)
    assert gains[1] == 1
    balanced = isp.apply_white_balance(cfa.mosaic(frame.electrons_mean, "RGGB"), gains, "RGGB")
    np.testing.assert_allclose(balanced, balanced[0, 0], rtol=1e-6)
    np.testing.assert_allclose(isp.apply_white_balance(frame.electrons_mean, gains), balanced[0, 0], rtol=1e-6)
    gray_world = isp.gray_world_gains(cfa.mosaic(frame.electrons_mean, "RGGB"), "RGGB")
    np.testing.assert_allclose(gray_world, gains, rtol=1e-6)


@pytest.mark.parametrize("illuminant", ["D65", "A"])
def test_ccm_on_colorchecker(illuminant):
    """The CCM fitted on the chart (isp.chart_colours, isp.fit_ccm) against the chart's colorimetry computed here
    with colour-science: each ColorChecker N Ohta patch's XYZ under the illuminant (sd_to_XYZ, ASTM E308, on
    360-780 nm at 5 nm), / 100 so the perfect white has Y = 1 (the camera's perfect white reads (1, 1, 1)),
    adapted from the illuminant's white to D65 by von Kries in Bradford cone space. Measured: D65 mean dE00 1.09,
    max 4.15, white 0.69; A mean 1.18, max 4.16, white 0.42."""
    qe = spectral.quantum_efficiency(WAVELENGTHS_NM)[0]
    spd = spectral.illuminant_spd(illuminant, WAVELENGTHS_NM)
    camera, target, _, names = isp.chart_colours(WAVELENGTHS_NM, qe, spd)
    ccm = isp.fit_ccm(camera, target)
    np.testing.assert_allclose(ccm @ np.ones(3), 1.0, rtol=1e-12)  # perfect white -> sRGB white exactly
    predicted = isp.apply_ccm(camera.astype(np.float32), ccm)
    lab_predicted = colour.XYZ_to_Lab(colour.RGB_to_XYZ(predicted, isp.SRGB), isp.SRGB.whitepoint)
    shape = colour.SpectralShape(360, 780, 5)
    cmfs = colour.MSDS_CMFS["CIE 1931 2 Degree Standard Observer"].copy().align(shape)
    light = colour.SDS_ILLUMINANTS[illuminant].copy().align(shape)
    chart = colour.SDS_COLOURCHECKERS["ColorChecker N Ohta"]
    assert tuple(chart) == tuple(names)
    xyz = np.array([colour.sd_to_XYZ(chart[name].copy().align(shape), cmfs, light) for name in chart]) / 100
    xyz_white = colour.sd_to_XYZ(colour.sd_ones(shape), cmfs, light) / 100
    xyz_d65_white = colour.xy_to_XYZ(colour.CCS_ILLUMINANTS["CIE 1931 2 Degree Standard Observer"]["D65"])
    xyz_d65 = colour.chromatic_adaptation(xyz, xyz_white, xyz_d65_white, method="Von Kries", transform="Bradford")
    lab_target = colour.XYZ_to_Lab(xyz_d65, isp.SRGB.whitepoint)
    delta_e = colour.delta_E(lab_predicted, lab_target, method="CIE 2000")
    white = names.index("white 9.5 (.05 D)")
    chroma_white = np.hypot(*lab_predicted[white, 1:])
    unconstrained = isp.fit_ccm(camera, target, preserve_white=False)
    residual = [np.sum((camera @ m.T - target) ** 2) for m in (unconstrained, ccm)]
    print(f"CCM {illuminant}: mean dE00 {delta_e.mean():.2f}, max {delta_e.max():.2f} ({names[delta_e.argmax()]}),"
          f" white patch dE00 {delta_e[white]:.2f}, C*ab {chroma_white:.2f}")
    # 1 dE00 is about one just-noticeable difference; a 3x3 matrix cannot be exact because the camera curves are
    # not a linear combination of the CMFs (Luther condition), and ~1-3 mean dE00 is what 3x3 fits reach.
    assert chroma_white < 1.0 and delta_e[white] < 1.0
    assert delta_e.mean() < 2.0 and delta_e.max() < 5.0
    assert residual[0] <= residual[1]  # the constraint costs fit, never gains it


def test_srgb_encoding_and_luminance():
    # 1.055 * 0.18^(1/2.4) - 0.055 = 0.46135 -> 117.6 -> 118; below 0.0031308 the curve is 12.92 x
    np.testing.assert_array_equal(isp.to_srgb8(np.float32([[[0.0, 0.18, 1.0]], [[2.0, -1.0, 0.002]]])),
                                  [[[0, 118, 255]], [[255, 0, 7]]])
    assert isp.to_gray_linear(np.float32([1.0, 1.0, 1.0])) == pytest.approx(1.0, abs=1e-6)
    assert isp.to_gray_linear(np.float32([0.0, 1.0, 0.0])) == pytest.approx(0.7152)
    assert isp.brightness_scale(np.full((2, 2, 3), 0.09, np.float32), "mean") == pytest.approx(2.0, rel=1e-6)


def test_fast_srgb8_equals_colour_science_for_every_decision_point():
    """The table lookup of ``to_srgb8`` against colour-science's encoding rounded to 8 bits: every float32 within
    two ulps of each of the 255 code boundaries (where a wrong table would show first), a million random values
    over [-0.5, 1.5], near black (the linear segment) and the specials."""
    import warnings

    _, boundaries = isp._srgb8_tables()
    bits = np.unique(boundaries[np.isfinite(boundaries)]).view(np.int32)
    assert len(bits) == 255  # one boundary per code step
    near = (bits[:, None] + np.arange(-2, 3)[None, :]).ravel().view(np.float32)
    rng = np.random.default_rng(0)
    x = np.concatenate([near, rng.uniform(-0.5, 1.5, 1_000_000).astype(np.float32),
                        rng.uniform(0, 0.01, 100_000).astype(np.float32),
                        np.float32([0.0, -0.0, 1.0, np.nextafter(np.float32(1), np.float32(2)), 1e-45, 3e38,
                                    np.inf, -np.inf, np.nan, -np.nan])])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the reference casts NaN to uint8
        np.testing.assert_array_equal(isp.to_srgb8(x), isp.to_srgb8_reference(x))


def test_develop_grey_card_end_to_end():
    """Noiseless 18 % grey card under A, developed with illuminant white balance and the CCM: neutral sRGB."""
    model = SensorModel(resolution=(32, 24), pixel_pitch_m=(3.45e-6, 3.45e-6), base_gain_dn_per_e=0.37,
                        shot_noise=False, read_noise=False, dark_noise=False)
    spd = spectral.illuminant_spd("A", WAVELENGTHS_NM)
    weights, band_scale = model.bands(WAVELENGTHS_NM)
    rendered = np.trapezoid(0.18 * 4e-5 * spd[:, None] * weights, WAVELENGTHS_NM, axis=0)  # ~300-800 DN
    frame = model.expose(np.broadcast_to(rendered, (24, 32, 3)).astype(np.float32), band_scale, irradiance_factor(2.0, 0.05, 0.05),
                         0.01, np.random.default_rng(10))
    qe = model.quantum_efficiency(WAVELENGTHS_NM)[0]
    ccm = isp.fit_ccm(*isp.chart_colours(WAVELENGTHS_NM, qe, spd)[:2])
    rgb = isp.develop(frame.dn, frame.cfa_pattern, frame.black_level_dn, frame.white_level_dn,
                      wb_gains=isp.illuminant_white_balance_gains(WAVELENGTHS_NM, qe, spd), ccm=ccm,
                      brightness="mean")
    assert rgb.shape == (24, 32, 3) and rgb.dtype == np.float32
    assert np.all(frame.dn > 300) and np.all(frame.dn < 1000)
    # ADC rounding (+-0.5 DN of >= 240 DN above black) times the CCM's largest row norm (~2.7) is all that is left
    np.testing.assert_allclose(rgb, 0.18, rtol=0.01)


def test_mono_sensor_frame_and_develop():
    model = SensorModel(resolution=(5, 4), sensitivities="mono", cfa_pattern=None)
    frame = model.expose(np.full((4, 5, 1), 1e-3, np.float32), 1e18, irradiance_factor(2.0, 0.05, 0.05), 0.01, np.random.default_rng(11))
    assert frame.dn.shape == (4, 5, 1) and frame.channel_names == ("Y",)
    assert isp.develop(frame.dn, None, frame.black_level_dn, frame.white_level_dn).shape == (4, 5)


# --- model determinism and writers ---------------------------------------------------------------------------


def test_same_seed_same_frame_different_seed_different():
    model = SensorModel(resolution=(40, 30))
    bands = np.full((30, 40, 3), 2e-3, np.float32)

    def frame(seed):
        return model.expose(bands, 1e18, irradiance_factor(2.0, 0.05, 0.05), 0.01, np.random.default_rng([seed, 3, 0]))

    first, again, other = frame(1), frame(1), frame(2)
    assert first.dn.dtype == np.uint16 and first.dn.shape == (30, 40)
    np.testing.assert_array_equal(first.dn, again.dn)
    np.testing.assert_array_equal(first.electrons_mean, again.electrons_mean)
    assert first.metadata == again.metadata
    assert not np.array_equal(first.dn, other.dn)


def test_read_noise_draws_independent_of_shot_switch():
    bands = np.full((30, 40, 3), 2e-3, np.float32)
    shot_on, shot_off = (SensorModel(resolution=(40, 30), shot_noise=s, dark_noise=False)
                         .expose(bands, 1e18, irradiance_factor(2.0, 0.05, 0.05), 0.01, np.random.default_rng(3)) for s in (True, False))
    # same read-noise stream: switching shot noise off changes the frame, not the read-noise draws
    assert not np.array_equal(shot_on.dn, shot_off.dn)
    from camsim.sensor.noise_model import CHUNK_ROWS

    chunks = np.random.default_rng(3).spawn(3)[1].spawn(-(-30 // CHUNK_ROWS))  # the read stream, one child per chunk
    rows = [min(CHUNK_ROWS, 30 - k * CHUNK_ROWS) for k in range(len(chunks))]
    expected = np.concatenate([r.standard_normal((n, 40), dtype=np.float32) for r, n in zip(chunks, rows)]) * \
        np.float32(SensorModel().read_noise_e)
    signal = cfa.mosaic(shot_off.electrons_mean, "RGGB") + np.float32(shot_off.metadata["dark_mean_e"])
    k = np.float32(shot_off.gain_dn_per_e)  # DN = clip(rint(K n) + black, 0, 2^12 - 1), written out
    np.testing.assert_array_equal(shot_off.dn, np.clip(np.rint((signal + expected) * k) + np.float32(64), 0, 4095)
                                  .astype(np.uint16))


def test_writers_roundtrip_and_deterministic(tmp_path):
    rng = np.random.default_rng(12)
    raw = rng.integers(0, 4096, (30, 40), dtype=np.uint16)
    rgb8 = rng.integers(0, 256, (30, 40, 3), dtype=np.uint8)
    linear = rng.random((30, 40, 3), dtype=np.float32)

    for name in ("a", "b"):
        io.write_png16(tmp_path / f"raw_{name}.png", raw)
        io.write_srgb_png(tmp_path / f"rgb_{name}.png", rgb8)
        io.write_exr(tmp_path / f"lin_{name}.exr", linear, ("R", "G", "B"))
    for stem in ("raw", "rgb", "lin"):
        (first,), (second,) = tmp_path.glob(f"{stem}_a.*"), tmp_path.glob(f"{stem}_b.*")
        assert first.read_bytes() == second.read_bytes()
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
        f"{s}_{n}.{e}" for s, e in (("raw", "png"), ("rgb", "png"), ("lin", "exr")) for n in "ab")

    back = cv2.imread(str(tmp_path / "raw_a.png"), cv2.IMREAD_UNCHANGED)
    assert back.dtype == np.uint16 and np.array_equal(back, raw)
    back = cv2.cvtColor(cv2.imread(str(tmp_path / "rgb_a.png"), cv2.IMREAD_UNCHANGED), cv2.COLOR_BGR2RGB)
    assert np.array_equal(back, rgb8)
    channels = OpenEXR.File(str(tmp_path / "lin_a.exr"), separate_channels=True).channels()
    for c, name in enumerate("RGB"):
        assert channels[name].pixels.dtype == np.float32
        np.testing.assert_array_equal(channels[name].pixels, linear[..., c])


def test_writer_failure_leaves_nothing(tmp_path):
    with pytest.raises(ValueError):
        io.write_png16(tmp_path / "bad.png", np.zeros((4, 4), np.float32))
    with pytest.raises(ValueError):
        io.write_exr(tmp_path / "bad.exr", np.zeros((4, 4, 2), np.float32), ("R", "G", "B"))
    assert list(tmp_path.iterdir()) == []
