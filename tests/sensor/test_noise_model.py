"""Full noise/readout chain (sensor.noise_model): statistics of every component against its analytic answer."""
import numpy as np
import pytest
from scipy import stats

from camsim.optics.thin_lens import irradiance_factor
from camsim.sensor import adc, cfa, noise_model
from camsim.sensor.model import SensorModel
from camsim.sensor.noise_model import NoiseModel, fixed_pattern, simulate


def chain(signal, rng, noise=NoiseModel(), **kw):
    """simulate() as an electron counter: K = 1 DN/e-, no black level, 16-bit, no dark, no read noise."""
    args = dict(dark_mean_e=0.0, full_well_e=1e9, read_noise_e=0.0, gain_dn_per_e=1.0, black_level_dn=0,
                white_level_dn=65535, noise=noise, dark_noise=False, read_noise_on=False)
    args.update(kw)
    return simulate(signal, rng, **args)


@pytest.mark.parametrize("mean_e", [1.0, 3.0, 10.0, 30.0, 100.0, 1000.0, 1e4])
def test_shot_noise_variance_to_mean_ratio_is_one(mean_e):
    n = 512 * 512
    dn = chain(np.full((512, 512), mean_e, np.float32), np.random.default_rng(int(mean_e * 7)))
    x = dn.astype(np.float64).ravel()
    vmr = x.var(ddof=1) / mean_e
    # SD of s^2 / mu for Poisson samples: sqrt((mu + 2 mu^2) / n) / mu
    sigma = np.sqrt((mean_e + 2 * mean_e**2) / n) / mean_e
    assert abs(vmr - 1) < 3 * sigma, (vmr, sigma)
    assert abs(x.mean() - mean_e) < 3 * np.sqrt(mean_e / n)


@pytest.mark.parametrize("signal_e", [0.3, 1.0, 5.0])
def test_shot_and_dark_noise_are_exactly_poisson_on_the_production_branch(signal_e):
    """With dark noise on (every real run) signal and dark charge are one Poisson draw of mean signal + dark. A
    chi-square goodness of fit over the counts must not reject Poisson(mu) at p = 1e-3, and the same test with the
    same number of samples rejects a Gaussian of the same mean and variance, rounded, at p < 1e-6 (its power)."""
    dark_e, n = 0.2, 512 * 512
    mu = signal_e + dark_e
    dn = chain(np.full((512, 512), signal_e, np.float32), np.random.default_rng(11), dark_mean_e=dark_e,
               dark_noise=True).ravel().astype(np.int64)

    def p_value(counts):
        k_max = int(stats.poisson.ppf(1 - 1e-4, mu))  # bins 0..k_max-1 and a tail bin, each expecting >= ~26
        observed = np.append(np.bincount(np.minimum(counts, k_max), minlength=k_max + 1)[:k_max],
                             np.sum(counts >= k_max))
        expected = n * np.append(stats.poisson.pmf(np.arange(k_max), mu), stats.poisson.sf(k_max - 1, mu))
        return stats.chisquare(observed, expected).pvalue

    assert p_value(dn) > 1e-3
    gaussian = np.rint(np.random.default_rng(12).normal(mu, np.sqrt(mu), n)).clip(0).astype(np.int64)
    assert p_value(gaussian) < 1e-6


def test_saturated_pixels_keep_read_noise_and_dsnu():
    """The full well clips the collected charge; read noise and DSNU come after it (readout), so a saturated
    pixel's DN still scatters by the read noise and carries its offset."""
    noise = NoiseModel(dsnu_pixel_e=3.0, fpn_seed=5)
    shape = (256, 256)
    dn = chain(np.full(shape, 1e6, np.float32), np.random.default_rng(3), noise=noise, full_well_e=10000.0,
               read_noise_e=5.0, read_noise_on=True, black_level_dn=100, white_level_dn=65535)
    frame_minus_offset = dn.astype(np.float64) - 100 - 10000 - fixed_pattern(noise, shape).offset_e
    n = frame_minus_offset.size
    # read noise 5 e- plus the DN rounding (uniform, variance 1/12), K = 1; SD of a sample SD ~ sigma / sqrt(2 n)
    sigma = np.sqrt(25 + 1 / 12)
    assert abs(frame_minus_offset.std() - sigma) < 5 * sigma / np.sqrt(2 * n)
    assert abs(frame_minus_offset.mean()) < 5 * sigma / np.sqrt(n)


def test_fixed_pattern_identical_across_frames_and_different_for_another_seed():
    noise = NoiseModel(prnu_pixel=0.01, prnu_row=0.003, prnu_column=0.004, dsnu_pixel_e=2.0, dsnu_row_e=0.5,
                       dsnu_column_e=1.0, hot_pixel_fraction=0.01, fpn_seed=5)
    shape = (96, 128)
    a = fixed_pattern(noise, shape)
    fixed_pattern.cache_clear()
    b = fixed_pattern(noise, shape)
    for x, y in ((a.gain, b.gain), (a.offset_e, b.offset_e), (a.hot, b.hot)):
        assert x.tobytes() == y.tobytes()
    other = fixed_pattern(NoiseModel(**{**noise.__dict__, "fpn_seed": 6}), shape)
    assert not np.array_equal(a.gain, other.gain) and not np.array_equal(a.offset_e, other.offset_e)
    # Through the sensor: temporal noise off, two frames with different frame streams are bit-identical (the
    # pattern is all that is left), and another sensor seed changes them.
    model = SensorModel(resolution=(128, 96), shot_noise=False, read_noise=False, dark_noise=False,
                        noise_model=noise)
    bands = np.full((96, 128, 3), 3e-3, np.float32)
    f1 = model.expose(bands, 1e18, irradiance_factor(2.0, 0.05, 0.05), 0.01, np.random.default_rng(1)).dn
    f2 = model.expose(bands, 1e18, irradiance_factor(2.0, 0.05, 0.05), 0.01, np.random.default_rng(2)).dn
    assert f1.tobytes() == f2.tobytes()
    model_b = SensorModel(resolution=(128, 96), shot_noise=False, read_noise=False, dark_noise=False,
                          noise_model=NoiseModel(**{**noise.__dict__, "fpn_seed": 6}))
    assert not np.array_equal(f1, model_b.expose(bands, 1e18, irradiance_factor(2.0, 0.05, 0.05), 0.01, np.random.default_rng(1)).dn)
    assert f1.std() > 0.5  # the pattern is there (a flat frame without it would be one or two codes)


def test_fixed_pattern_parts_have_their_configured_sigma():
    noise = NoiseModel(prnu_pixel=0.01, prnu_row=0.003, prnu_column=0.004, dsnu_pixel_e=2.0, dsnu_row_e=0.5,
                       dsnu_column_e=1.0, fpn_seed=3)
    g = fixed_pattern(noise, (2000, 2000)).gain.astype(np.float64)
    o = fixed_pattern(noise, (2000, 2000)).offset_e.astype(np.float64)
    for m, (pix, row, col) in ((g - 1, (0.01, 0.003, 0.004)), (o, (2.0, 0.5, 1.0))):
        row_part = m.mean(axis=1) - m.mean()
        col_part = m.mean(axis=0) - m.mean()
        pixel_part = m - m.mean(axis=1, keepdims=True) - m.mean(axis=0, keepdims=True) + m.mean()
        # 2000 rows / columns: the SD of a sample SD is sigma / sqrt(2 n) = 1.6 %; 5 sigma = 8 %
        assert row_part.std() == pytest.approx(np.hypot(row, pix / np.sqrt(2000)), rel=0.08)
        assert col_part.std() == pytest.approx(np.hypot(col, pix / np.sqrt(2000)), rel=0.08)
        assert pixel_part.std() == pytest.approx(pix, rel=0.01)


def test_tukey_lambda_sd_matches_scipy():
    for lam in (-0.3, -0.1, 0.0, 0.14, 0.5, 1.0):
        assert noise_model.tukey_lambda_sd(lam) == pytest.approx(stats.tukeylambda(lam).std(), rel=1e-9)


@pytest.mark.parametrize("lam", [-0.2, 0.0, 0.15])
def test_tukey_lambda_shape_recovered_from_a_dark_frame(lam):
    """Dark frame through the whole chain (read noise only, 4 DN/e-): the PPCC maximum (Filliben 1975, as Wei et
    al. 2020 fit it) recovers lambda within 0.02, and read_noise_e stays the standard deviation."""
    sigma_e, k = 3.0, 4.0
    noise = NoiseModel(read_noise_distribution="tukey_lambda", tukey_lambda=lam)
    dn = simulate(np.zeros((480, 640), np.float32), np.random.default_rng(17), dark_mean_e=0.0, full_well_e=1e4,
                  read_noise_e=sigma_e, gain_dn_per_e=k, black_level_dn=2048, white_level_dn=65535, noise=noise,
                  shot_noise=False, dark_noise=False)
    x = (dn.astype(np.float64).ravel() - 2048) / k
    estimate = stats.ppcc_max(x[:200_000], brack=(-0.45, 0.6), dist="tukeylambda")
    assert abs(estimate - lam) < 0.02, estimate
    assert x.std() == pytest.approx(np.sqrt(sigma_e**2 + 1 / (12 * k**2)), rel=0.01)


def test_row_noise_sigma_recovered():
    """Row means of dark frames: var = sigma_row^2 + sigma_read^2 / W; sigma_row within 5 %."""
    sigma_row, sigma_read, width = 1.5, 3.0, 2000
    noise = NoiseModel(row_noise_e=sigma_row)
    estimates = []
    for seed in range(4):
        dn = simulate(np.zeros((1000, width), np.float32), np.random.default_rng(seed), dark_mean_e=0.0,
                      full_well_e=1e4, read_noise_e=sigma_read, gain_dn_per_e=4.0, black_level_dn=1024,
                      white_level_dn=65535, noise=noise, shot_noise=False, dark_noise=False)
        estimates.append(((dn.astype(np.float64) - 1024) / 4.0).mean(axis=1))
    row_means = np.concatenate(estimates)
    var_quant = 1 / (12 * 4.0**2)
    sigma = np.sqrt(row_means.var(ddof=1) - (sigma_read**2 + var_quant) / width)
    assert sigma == pytest.approx(sigma_row, rel=0.05), sigma


def test_dark_current_doubles_every_doubling_temperature():
    assert noise_model.dark_current_at(10.0, 39.0, 25.0, 7.0) == pytest.approx(40.0, rel=1e-12)
    assert noise_model.dark_current_at(10.0, 18.0, 25.0, 7.0) == pytest.approx(5.0, rel=1e-12)
    model = SensorModel(resolution=(256, 256), dark_current_e_per_s=100.0, read_noise=False,
                        noise_model=NoiseModel(temperature_c=39.0, dark_doubling_k=7.0))
    frame = model.expose(np.zeros((256, 256, 3), np.float32), 1e18, irradiance_factor(2.0, 0.05, 0.05), 1.0, np.random.default_rng(0))
    electrons = (frame.dn.astype(np.float64) - model.black_level_dn) / model.gain_dn_per_e
    assert electrons.mean() == pytest.approx(400.0, rel=0.01)  # 4x: two doublings
    assert frame.metadata["dark_mean_e"] == pytest.approx(400.0)


def test_hot_pixels():
    noise = NoiseModel(hot_pixel_fraction=0.01, hot_pixel_dark_factor=50.0, fpn_seed=2)
    hot = fixed_pattern(noise, (500, 500)).hot
    assert hot.mean() == pytest.approx(0.01, abs=4 * np.sqrt(0.01 * 0.99 / 250000))
    dn = chain(np.zeros((500, 500), np.float32), np.random.default_rng(3), noise=noise, dark_mean_e=10.0,
               dark_noise=True)
    assert dn[hot].mean() == pytest.approx(500.0, rel=0.01) and dn[~hot].mean() == pytest.approx(10.0, rel=0.01)


def test_full_well_and_adc_clip_are_separate_limits():
    bright = np.full((64, 64), 1e6, np.float32)
    base = SensorModel(resolution=(64, 64), read_noise=False, full_well_e=10000, base_gain_dn_per_e=0.3)
    dn = chain(bright, np.random.default_rng(0), full_well_e=base.full_well_e, gain_dn_per_e=base.gain_dn_per_e,
               black_level_dn=64, white_level_dn=4095)
    assert np.all(dn == 3064) and base.full_well_dn == 3064  # full well first: 0.3 x 10000 + 64
    high_iso = chain(bright, np.random.default_rng(0), full_well_e=10000, gain_dn_per_e=1.2, black_level_dn=64,
                     white_level_dn=4095)
    assert np.all(high_iso == 4095)  # ADC first: 1.2 x 10000 + 64 > 4095
    assert adc.full_well_dn(10000, 1.2, 64, 12) == 4095


def test_prnu_scales_signal_and_switches_off():
    noise = NoiseModel(prnu_pixel=0.02, fpn_seed=9)
    dn = chain(np.full((300, 300), 1000.0, np.float32), np.random.default_rng(0), noise=noise, shot_noise=False)
    g = fixed_pattern(noise, (300, 300)).gain
    np.testing.assert_array_equal(dn, np.rint(np.float32(1000.0) * g).astype(np.uint16))
    assert chain(np.full((8, 8), 1000.0, np.float32), np.random.default_rng(0), shot_noise=False).min() == 1000


def test_result_independent_of_thread_count():
    noise = NoiseModel(prnu_pixel=0.01, dsnu_pixel_e=1.0, row_noise_e=0.5, fpn_seed=1)
    signal = np.random.default_rng(0).random((300, 200), dtype=np.float32) * 1000
    kw = dict(dark_mean_e=5.0, full_well_e=800.0, read_noise_e=2.0, gain_dn_per_e=0.5, black_level_dn=64,
              white_level_dn=4095, noise=noise)
    one = simulate(signal, np.random.default_rng(4), threads=1, **kw)
    two = simulate(signal, np.random.default_rng(4), threads=2, **kw)
    assert one.tobytes() == two.tobytes()


def test_three_chip_and_stacked_sensors_have_no_mosaic():
    for arch, sens in (("three_chip", "Nikon 5100 (NPL)"), ("stacked", "Sigma SDMerill (NPL)")):
        model = SensorModel(resolution=(40, 30), cfa_pattern=None, sensitivities=sens, architecture=arch,
                            noise_model=NoiseModel(prnu_pixel=0.02, fpn_seed=1))
        frame = model.expose(np.full((30, 40, 3), 2e-3, np.float32), 1e18, irradiance_factor(2.0, 0.05, 0.05), 0.01,
                             np.random.default_rng(0))
        assert frame.dn.shape == (30, 40, 3) and frame.cfa_pattern is None
        g = fixed_pattern(model.noise_model, (30, 40, 3)).gain
        assert not np.array_equal(g[..., 0], g[..., 1])  # an independent pattern per imager / layer
    qe, names = model.quantum_efficiency(np.arange(400.0, 681.0, 10.0))
    assert names == ("R", "G", "B") and qe.max() == pytest.approx(0.5)


def test_mosaic_matches_index_map_for_every_named_pattern():
    rng = np.random.default_rng(0)
    for name in cfa.PATTERNS:
        names = tuple(sorted(set(cfa.pattern_array(name).ravel())))
        img = rng.random((13, 17, len(names)), dtype=np.float32)
        index = cfa.channel_index_map(name, (13, 17), names)
        expected = np.take_along_axis(img, index[..., None], axis=2)[..., 0]
        np.testing.assert_array_equal(cfa.mosaic(img, name, names), expected)


def test_quantisation_switch():
    """Rounding adds 1/12 DN^2 to a noise-free ramp's error; switched off, DN = K n + black exactly."""
    signal = np.linspace(0, 1000, 200_000, dtype=np.float32).reshape(400, 500)
    kw = dict(dark_mean_e=0.0, full_well_e=1e4, read_noise_e=0.0, gain_dn_per_e=0.37, black_level_dn=64,
              white_level_dn=4095, shot_noise=False, dark_noise=False, read_noise_on=False)
    exact = signal.astype(np.float64) * np.float32(0.37) + 64
    rounded = simulate(signal, np.random.default_rng(0), **kw)
    plain = simulate(signal, np.random.default_rng(0), noise=NoiseModel(quantise=False), **kw)
    assert rounded.dtype == np.uint16 and plain.dtype == np.float32
    np.testing.assert_allclose(plain, exact, rtol=1e-6)
    assert np.var(rounded - exact) == pytest.approx(1 / 12, rel=0.02)
