"""EMVA 1288 (Release 4.0) photon transfer: formulas, truth recovery on simulated flat fields, the PyPI emva1288
package on the same frames, and the ``camsim calibrate radiometric`` command."""
import json
from types import SimpleNamespace

import numpy as np
import pytest
import yaml

from camsim.calibrate import emva1288
from camsim import radiometric_run as cr
from camsim.config import FlatFieldConfig
from camsim.optics.thin_lens import irradiance_factor
from camsim.sensor.model import SensorModel
from camsim.sensor.noise_model import NoiseModel

from conftest import ROOT, write_config

ETA = 0.55
NOISE = NoiseModel(prnu_pixel=0.01, prnu_row=0.003, prnu_column=0.004, dsnu_pixel_e=3.0, dsnu_row_e=1.0,
                   dsnu_column_e=1.5, row_noise_e=1.0, temperature_c=32.0, fpn_seed=11)


def test_temporal_stats_of_a_pair():
    a = np.array([[1.0, 3.0], [5.0, 7.0]])
    b = np.array([[2.0, 2.0], [6.0, 6.0]])
    mean, var = emva1288.temporal_stats(a, b)
    # A - B = (-1, 1, -1, 1): <(A - B)^2> = 1, <A> - <B> = 0 -> var = 1/2
    assert mean == pytest.approx(4.0) and var == pytest.approx(0.5)


def test_spatial_stats_split_row_column_pixel():
    rng = np.random.default_rng(0)
    m, n, frames = 600, 800, 8
    pattern = (2.0 * rng.standard_normal((m, n)) + 0.7 * rng.standard_normal((m, 1))
               + 1.1 * rng.standard_normal((1, n)))
    stack = 100 + pattern + 3.0 * rng.standard_normal((frames, m, n))  # temporal noise removed by the method
    s = emva1288.spatial_stats(stack)
    assert np.sqrt(s.pixel) == pytest.approx(2.0, rel=0.01)
    assert np.sqrt(s.row) == pytest.approx(np.std(pattern.mean(axis=1) - pattern.mean(axis=1).mean()), rel=0.05)
    assert np.sqrt(s.column) == pytest.approx(1.1, rel=0.08)


@pytest.fixture(scope="module")
def sequence():
    """A flat field without rendering: uniform band integrals, photons per pixel = electrons / ETA."""
    sensor = SensorModel(resolution=(320, 240), sensitivities="mono", cfa_pattern=None, full_well_e=10000,
                         read_noise_e=4.0, dark_current_e_per_s=50.0, base_gain_dn_per_e=0.39, noise_model=NOISE)
    lens = SimpleNamespace(irradiance_factor=irradiance_factor(8.0, 0.1, 0.105))
    integrals = np.full((240, 320, 1), 0.3, np.float32)
    band_scale = 1e19
    from camsim.sensor import radiometry

    rate_e = float(radiometry.mean_electrons(integrals, band_scale, lens.irradiance_factor,
                                             radiometry.pixel_area_m2(*sensor.pixel_pitch_m), 1.0).mean())
    ff = FlatFieldConfig()
    ptc, bright, dark, _, pairs, dark_pairs = cr.simulate_sequence(sensor, integrals, band_scale, lens,
                                                                  rate_e / ETA, ff, seed=3)
    return sensor, ptc, bright, dark, pairs, dark_pairs, rate_e


def test_recovers_the_configured_truth(sequence):
    sensor, ptc, bright, dark, _, _, rate_e = sequence
    result = emva1288.analyse(ptc, bright, dark).as_dict()
    truth = cr.truth_of(sensor, ETA, cr.expected_saturation_e(sensor, rate_e, ptc.exposure_time_s, bright.shape[1:]))
    rows = {r["quantity"]: r for r in cr.comparison_rows(truth, result)}
    se = _standard_errors(sensor, ptc, emva1288.analyse(ptc, bright, dark), bright, dark)
    for key in cr.TOLERANCES_PERCENT:  # each within 5 standard errors, derived in _standard_errors
        assert abs(rows[key]["error_percent"]) <= 500 * se[key], (rows[key], se[key])
    assert truth["dark_current_e_per_s"] == pytest.approx(100.0)  # 50 e-/s doubled by +7 K
    assert truth["sigma_d_e"] == pytest.approx(np.hypot(4.0, 1.0))
    # the saturation point lies below the full well (PRNU: the brightest pixels fill first)
    assert truth["saturation_capacity_e"] < sensor.full_well_e
    assert result["snr_max"] == pytest.approx(np.sqrt(result["saturation_capacity_e"]))


def _intercept_and_slope_weights(x):
    """The coefficients c, d with intercept = sum c_i y_i and slope = sum d_i y_i of an unweighted line fit."""
    dx = x - x.mean()
    d = dx / np.sum(dx**2)
    return 1.0 / len(x) - x.mean() * d, d


def _standard_errors(sensor, ptc, r, bright, dark) -> dict:
    """Relative standard errors of the EMVA 1288 estimates from this series, derived from the sampling of the
    frames (not from the code under test):
    * a temporal variance from a frame pair over n pixels: Var = 2 v_pix^2 / n + 2 v_row^2 / rows (the temporal
      row noise v_row is shared along a row); a pair's mean: v / (2 n) + v_row / (2 rows);
    * a line fit's intercept or slope: sum c_i^2 Var(y_i) with its coefficients; K: the slope through the origin
      of the photon-transfer points, sum x^2 Var(y) / (sum x^2)^2;
    * a spatial variance of the averaged stack: 2 v_pix^2 / n + 2 v_row^2 / rows + 2 v_col^2 / columns, each
      component the configured map's variance plus the temporal residual 1 / frames of the pixel term (the
      estimate sees one realisation of the map: its row and column parts have only rows and columns samples).
    """
    k, noise = sensor.gain_dn_per_e, sensor.noise_model
    frames, rows, cols = bright.shape
    n = rows * cols
    row_t = (k * noise.row_noise_e) ** 2

    def var_of_variance(v):
        return 2 * (v - row_t) ** 2 / n + 2 * row_t**2 / rows

    signal = ptc.mu_y - ptc.mu_y_dark
    used = np.flatnonzero(signal <= emva1288.FIT_FRACTION * signal[r.saturation_index])[:r.fit_points]
    x = signal[used]
    rel_k = np.sqrt(np.sum(x**2 * (var_of_variance(ptc.var_y[used]) + var_of_variance(ptc.var_y_dark[used]))))
    rel_k /= np.sum(x**2) * k
    mean_var = (ptc.var_y[used] - row_t) / (2 * n) + row_t / (2 * rows)  # of a signal mean [DN^2]
    rel_r = np.sqrt(np.sum(ptc.mu_p[used] ** 2 * mean_var)) / np.sum(ptc.mu_p[used] * x)
    c, d = _intercept_and_slope_weights(ptc.exposure_time_s)
    var0 = float(np.sum(c * ptc.var_y_dark))
    se_var0 = np.sqrt(np.sum(c**2 * var_of_variance(ptc.var_y_dark)))
    dark_mean_var = (ptc.var_y_dark - row_t) / (2 * n) + row_t / (2 * rows)
    slope = np.sum(d * ptc.mu_y_dark)

    def spatial(pix, row, col, temporal):
        pix = pix + temporal / frames
        return np.sqrt(2 * pix**2 / n + 2 * row**2 / rows + 2 * col**2 / cols), pix + row + col

    dsnu_var = [(k * v) ** 2 for v in (noise.dsnu_pixel_e, noise.dsnu_row_e, noise.dsnu_column_e)]
    se_dark, dark_total = spatial(*dsnu_var, dark.var(axis=0, ddof=1).mean())
    mu_b = bright.mean() - dark.mean()  # [DN]
    prnu_var = [(mu_b * p) ** 2 for p in (noise.prnu_pixel, noise.prnu_row, noise.prnu_column)]
    se_bright, _ = spatial(*(a + b for a, b in zip(prnu_var, dsnu_var)), bright.var(axis=0, ddof=1).mean())
    step = np.diff(ptc.exposure_time_s)[r.saturation_index - 1] / ptc.exposure_time_s[r.saturation_index]
    return {
        "K_dn_per_e": rel_k,
        "eta": np.hypot(rel_r, rel_k),
        "sigma_d_e": np.hypot(0.5 * se_var0 / (var0 - emva1288.QUANTISATION_VAR_DN2), rel_k),
        "sigma_y_dark_dn": 0.5 * se_var0 / var0,
        "saturation_capacity_e": step / 5 + np.hypot(rel_r, rel_k),  # one exposure step, and eta's error
        "dark_current_e_per_s": np.hypot(np.sqrt(np.sum(d**2 * dark_mean_var)) / slope, rel_k),
        "dsnu_e": np.hypot(0.5 * se_dark / dark_total, rel_k),
        "prnu_percent": 0.5 * np.hypot(se_bright, se_dark) / sum(prnu_var),
    }


def test_derived_figures_match_the_truth_within_their_standard_errors(sequence):
    """sigma_y.dark, sigma_d (without the 1/12 DN^2 quantisation term), mu_e.min, mu_p.min, the dynamic range
    and the SNR in dB against the configured sensor, each within 5 standard errors derived here from the series.

    Truth: sigma_d^2 = read^2 + row^2 (the t -> 0 temporal dark noise), sigma_y.dark^2 = K^2 sigma_d^2 + 1/12
    (uniform quantisation). mu_e.min is where SNR(mu_e) = mu_e / sqrt(sigma_y.dark^2 / K^2 + mu_e) = 1 (EMVA 1288
    R4.0, absolute sensitivity threshold): the positive root of mu^2 - mu - sigma_y.dark^2 / K^2 = 0, found by
    np.roots. mu_p.min = mu_e.min / eta, DR = mu_e.sat / mu_e.min, DR_dB = 20 log10 DR, SNR_max = sqrt(mu_e.sat),
    in dB 20 log10 SNR_max.
    Standard errors: a variance from the difference of a frame pair over n pixels has relative SE sqrt(2 / n) for
    the pixel-independent part; the temporal row noise (sigma_r, shared along a row) adds 2 sigma_r^4 / rows. The
    dark variance at t = 0 is the intercept of a line through the series, so its SE combines the points' with the
    fit's coefficients; K's SE is that of the slope through the origin of the photon-transfer points."""
    sensor, ptc, bright, dark, _, _, rate_e = sequence
    r = emva1288.analyse(ptc, bright, dark)
    k, noise = sensor.gain_dn_per_e, sensor.noise_model
    se = _standard_errors(sensor, ptc, r, bright, dark)
    rel_se_k = se["K_dn_per_e"]

    sigma_d = np.hypot(sensor.read_noise_e, noise.row_noise_e)
    var0 = (k * sigma_d) ** 2 + 1 / 12
    rel_se_sigma_y = se["sigma_y_dark_dn"]
    assert abs(r.sigma_y_dark_dn / np.sqrt(var0) - 1) < 5 * rel_se_sigma_y
    rel_se_sigma_d = se["sigma_d_e"]
    assert abs(r.sigma_d_e / sigma_d - 1) < 5 * rel_se_sigma_d
    # power: keeping the quantisation term in sigma_d would be seen
    assert np.sqrt(var0) / k / sigma_d - 1 > 5 * rel_se_sigma_d

    s = var0 / k**2
    mu_e_min = max(np.roots([1.0, -1.0, -s]).real)
    assert mu_e_min * (mu_e_min - 1) == pytest.approx(s)
    rel_se_s = np.hypot(2 * rel_se_sigma_y, 2 * rel_se_k)
    rel_se_mu_min = s / (2 * np.sqrt(0.25 + s)) / mu_e_min * rel_se_s
    assert abs(r.mu_e_min / mu_e_min - 1) < 5 * rel_se_mu_min
    assert abs(r.mu_p_min / (mu_e_min / ETA) - 1) < 5 * np.hypot(rel_se_mu_min, se["eta"])

    sat = cr.expected_saturation_e(sensor, rate_e, ptc.exposure_time_s, bright.shape[1:])
    rel_tol_sat = 5 * se["saturation_capacity_e"]  # one exposure step (the grid's) and eta's error
    assert abs(r.saturation_capacity_e / sat - 1) < rel_tol_sat
    rel_tol_dr = rel_tol_sat + 5 * rel_se_mu_min
    assert abs(r.dynamic_range / (sat / mu_e_min) - 1) < rel_tol_dr
    assert abs(r.dynamic_range_db - 20 * np.log10(sat / mu_e_min)) < 20 * np.log10(1 + rel_tol_dr)
    assert abs(r.snr_max_db - 20 * np.log10(np.sqrt(sat))) < 20 * np.log10(1 + rel_tol_sat / 2)


def test_agrees_with_the_emva1288_package(sequence, monkeypatch):
    pytest.importorskip("emva1288")
    # emva1288 1.0.2 calls np.asfarray, which NumPy 2 removed: restore it for the package only, as it was.
    monkeypatch.setattr(np, "asfarray", lambda a, dtype=np.float64: np.asarray(a, dtype=dtype), raising=False)
    from emva1288.process.routines import get_int_imgs
    from emva1288.process.data import Data1288
    from emva1288.process.results import Results1288

    sensor, ptc, bright, dark, pairs, dark_pairs, rate_e = sequence
    ours = emva1288.analyse(ptc, bright, dark)
    temporal = {}
    for t, mu_p, (a, b), (da, db) in zip(ptc.exposure_time_s, ptc.mu_p, pairs, dark_pairs):
        entry = {}
        for photons, imgs in ((float(mu_p), [a, b]), (0.0, [da, db])):
            d = get_int_imgs(imgs)
            entry[photons] = {"sum": np.sum(d["sum"]), "pvar": np.sum(d["pvar"]), "dmean": d["dmean"]}
        temporal[float(t)] = entry
    t_spatial = 0.5 * sensor.full_well_e / rate_e
    spatial = {t_spatial: {0.0: get_int_imgs(list(dark)), float(rate_e * t_spatial / ETA): get_int_imgs(list(bright))}}
    data = Data1288({"temporal": temporal, "spatial": spatial, "width": 320, "height": 240})
    theirs = Results1288(data.data)
    assert ours.K_dn_per_e == pytest.approx(theirs.K, rel=0.005)
    assert ours.eta == pytest.approx(theirs.QE / 100, rel=0.005)


def test_command_end_to_end(tmp_path, mi, monkeypatch):
    """The command on the shipped flat-field scene (rendered field, configured sensor): every figure within 5
    standard errors of the truth, derived as in the unit test from the very frames the command analysed."""
    from camsim import assemble, config as cfgmod
    from camsim.cli import main

    cfg = yaml.safe_load((ROOT / "scenes" / "flat_field.yaml").read_text())
    cfg["camera"]["resolution"] = [320, 240]  # the shipped 640x480 at a quarter of the frames' cost
    config = write_config(tmp_path / "ff.yaml", cfg)
    seen = []
    analyse = emva1288.analyse
    monkeypatch.setattr(emva1288, "analyse", lambda *a: seen.append(a) or analyse(*a))
    assert main(["calibrate", "radiometric", str(config), "--out", str(tmp_path / "out"), "--quiet"]) == 0
    out = tmp_path / "out"
    for name in ("emva1288.json", "truth_vs_recovered.csv", "summary.txt", "photon_transfer.png", "snr.png",
                 "sensitivity.png", "config.resolved.yaml"):
        assert (out / name).is_file(), name
    report = json.loads((out / "emva1288.json").read_text())
    result, truth = report["result"], report["truth"]
    (ptc, bright, dark), = seen
    sensor = assemble.sensor_of(cfgmod.load(config))
    se = _standard_errors(sensor, ptc, analyse(ptc, bright, dark), bright, dark)
    for key in cr.TOLERANCES_PERCENT:
        assert abs(result[key] / truth[key] - 1) <= 5 * se[key], (key, result[key], truth[key], se[key])
    assert report["rendered_nonuniformity"] < 1e-3  # the rendered field is flat: no render noise posing as PRNU


def test_radiometer_photon_count_of_a_wide_field_carries_the_mean_cos4(mi):
    """The radiometer's photons per pixel and second, mu_p / t = pi / (4 N^2) (f / d1)^2 <cos^4 theta> A_pix
    integral L(lambda) lambda / (h c) dlambda, on a wide field (4 mm lens, 64 x 48 pixels of 50 um: 26 deg to the
    corner), where the mean cos^4 over the sensor is 0.859 and cos^3 would give 0.891 (3.8 % more photons).
    Independent of camsim's optics: d1 = f s / (s - f); the mean of cos^4 = (1 + x^2 + y^2)^-2 over the sensor
    [-a, a] x [-b, b] in normalised coordinates (a = W p / 2 d1, b = H p / 2 d1) in closed form, 4 x the quadrant
    integral (1/2) [a / qa atan(b / qa) + b / qb atan(a / qb)], qa = sqrt(1 + a^2), over 4 a b; L of illuminant E
    at 2000 cd/m^2 from colour-science's V (L_v / (683.002 integral V), the trapezoid rule on the 5 nm grid) and
    integral lambda dlambda = (830^2 - 360^2) / 2 (the trapezoid rule is exact for the linear integrand of a flat
    spectrum). Tolerance: the radiometer averages cos^4 at the pixel centres, a midpoint rule whose error is to
    leading order at most (hx^2 + hy^2) / 24 max|d^2 cos^4 / dx^2| = (hx^2 + hy^2) / 6 (h = p / d1, the pixel in
    normalised units): 6.0e-5 of the mean here (measured 3.8e-5)."""
    import colour
    import scipy.constants as const

    from camsim import config as cfgmod

    from conftest import with_overrides

    cfg = yaml.safe_load((ROOT / "scenes" / "flat_field.yaml").read_text())
    cfg = with_overrides(cfg, {"camera.resolution": [64, 48], "camera.pixel_pitch_um": 50.0,
                               "camera.focal_length_mm": 4.0, "camera.focus_distance_m": 2.0, "render.spp": 2})
    cfg["targets"][0]["size_m"] = [4.0, 4.0]   # fills the 1.6 x 1.2 m field at 2 m
    config = cfgmod.parse(cfg)
    photon_rate = cr.render_flat_field(config)[4]
    f, n, s, p, (w, h) = 0.004, 8.0, 2.0, 50e-6, (64, 48)
    d1 = f * s / (s - f)
    a, b = w * p / (2 * d1), h * p / (2 * d1)
    qa, qb = np.sqrt(1 + a * a), np.sqrt(1 + b * b)
    mean_cos4 = 2.0 * (a / qa * np.arctan(b / qa) + b / qb * np.arctan(a / qb)) / (4 * a * b)
    wl = np.arange(360.0, 830.1, 5.0)
    lef = colour.colorimetry.SDS_LEFS_PHOTOPIC["CIE 1924 Photopic Standard Observer"]
    radiance = 2000.0 / (683.002 * np.trapezoid(np.interp(wl, lef.wavelengths, lef.values), wl))
    photons_per_s_m2_sr = radiance * 1e-9 * (830.0 ** 2 - 360.0 ** 2) / 2 / (const.h * const.c)
    expected = np.pi / (4 * n ** 2) * (f / d1) ** 2 * mean_cos4 * p * p * photons_per_s_m2_sr
    midpoint = 2 * (p / d1) ** 2 / 6 / mean_cos4
    assert photon_rate == pytest.approx(expected, rel=midpoint + 1e-12)
    assert 1 - mean_cos4 > 100 * midpoint   # the field's falloff is far above the tolerance


def test_command_refuses_a_mosaic_or_missing_emitter(tmp_path, capsys):
    from camsim.cli import main

    cfg = yaml.safe_load((ROOT / "scenes" / "flat_field.yaml").read_text())
    cfg["sensor"]["cfa"] = "RGGB"
    cfg["sensor"]["sensitivities"] = "Nikon 5100 (NPL)"
    config = write_config(tmp_path / "bad.yaml", cfg)
    assert main(["calibrate", "radiometric", str(config), "--out", str(tmp_path / "o"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "sensor.cfa" in err and "Traceback" not in err and not (tmp_path / "o").exists()
    assert main(["calibrate", "radiometric", str(tmp_path / "none.yaml"), "--out", str(tmp_path / "o")]) == 2


def test_noise_budget_relative_variance():
    from camsim import noise_budget

    rng = np.random.default_rng(0)
    signal = rng.random((200, 300, 3)) + 0.5
    sigma = 0.05  # relative noise of one pass
    passes = signal * (1 + sigma * rng.standard_normal((2, 200, 300, 3)))
    # mean of 2 passes has relative variance sigma^2 / 2 (sum-weighted over pixels: same for every pixel)
    typical, weighted = noise_budget.relative_variance(passes)
    assert weighted == pytest.approx(sigma**2 / 2, rel=0.02)
    assert typical == pytest.approx(sigma**2 / 2, rel=0.03)  # chi^2 median corrected
    # the float32 computation against a float64 one written out here
    p = np.asarray(passes, np.float64)
    mean, var = p.mean(axis=0), p.var(axis=0, ddof=1) / 2
    assert typical == pytest.approx(np.median(var / mean**2) / 0.454936423119572, rel=1e-4)  # chi2(1) median
    assert weighted == pytest.approx(var.sum() / np.square(mean).sum(), rel=1e-4)
    assert noise_budget.shot_noise_ratio(1e-4, 1800.0) == pytest.approx(0.18)
