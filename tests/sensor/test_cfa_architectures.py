"""CFAs beyond Bayer, the generic demosaic, sensitivities from CSV / silicon model, sensor presets, config keys."""
import numpy as np
import pytest
import yaml

from camsim import config as cfgmod
from camsim.assemble import sensor_of
from camsim.optics.thin_lens import irradiance_factor
from camsim.sensor import PRESETS_DIR, cfa, demosaic, demosaic_generic, sensitivities
from camsim.sensor.model import SensorModel

from conftest import small_calibration_config

WL = np.arange(380.0, 781.0, 5.0)


def test_xtrans_tile_counts_and_every_row_and_column_has_all_colours():
    tile = cfa.pattern_array("XTRANS")
    assert tile.shape == (6, 6)
    assert [(tile == c).sum() for c in "RGB"] == [8, 20, 8]
    for line in list(tile) + list(tile.T):
        assert set(line) == {"R", "G", "B"}


def test_rgbw_and_rccc_channels_and_clear_sensitivity():
    rgbw = SensorModel(resolution=(8, 8), cfa_pattern="RGBW")
    rccc = SensorModel(resolution=(8, 8), cfa_pattern="RCCC")
    assert rgbw.channel_names == ("R", "G", "B", "W") and rccc.channel_names == ("R", "G", "B", "C")
    qe = rgbw.quantum_efficiency(WL)[0]
    # Written out from colour-science's table (sensor/sensitivities.py, sensor/spectral.py "mono"): colour channels
    # QE_c = peak_qe S_c / max_{c, k} S_c(lambda_k); clear = the dyes removed, S_R + S_G + S_B of the Nikon 5100
    # (NPL) set scaled so that its own tabulated peak is peak_qe (0.5, the SensorModel default). Linear
    # interpolation, zero outside the table (380-780 nm at 5 nm: WL hits its points).
    import colour

    nikon = colour.MSDS_CAMERA_SENSITIVITIES["Nikon 5100 (NPL)"]
    table = np.stack([np.interp(WL, nikon.wavelengths, nikon.values[:, c], left=0.0, right=0.0) for c in range(3)],
                     axis=1)
    clear = 0.5 * table.sum(axis=1) / nikon.values.sum(axis=1).max()
    np.testing.assert_allclose(qe[:, 3], clear, rtol=1e-12, atol=0)  # float64 rounding of the same sums
    np.testing.assert_allclose(qe[:, :3], 0.5 * table / nikon.values.max(), rtol=1e-12, atol=0)
    assert qe[:, 3].max() == pytest.approx(0.5, rel=1e-12)  # the table's peak is on WL
    frame = rccc.expose(np.full((8, 8, 4), 1e-3, np.float32), 1e18, irradiance_factor(2.0, 0.05, 0.05), 0.01, np.random.default_rng(0))
    assert frame.dn.shape == (8, 8)


@pytest.mark.parametrize("pattern", ["XTRANS", "RGBW", "RCCC", (("R", "G", "B"), ("G", "B", "R"), ("B", "R", "G"))])
def test_generic_demosaic_reproduces_a_flat_colour_exactly(pattern):
    names = demosaic_generic.pattern_channels(pattern)
    colour = np.arange(1, len(names) + 1, dtype=np.float32) * 0.1
    raw = cfa.mosaic(np.broadcast_to(colour, (36, 48, len(names))), pattern, names)
    planes = demosaic_generic.demosaic_channels(raw, pattern, names)
    np.testing.assert_allclose(planes, np.broadcast_to(colour, planes.shape), rtol=1e-6)
    assert demosaic.demosaic(raw, pattern, "generic").shape == (36, 48, 3)


def test_generic_demosaic_of_xtrans_on_a_smooth_image():
    y, x = np.mgrid[0:120, 0:180].astype(np.float32)
    rgb = np.stack([0.2 + x / 400, 0.5 + 0.1 * np.sin(y / 15), 0.3 + (x + y) / 900], axis=-1)
    raw = cfa.mosaic(rgb, "XTRANS")
    out = demosaic.demosaic(raw, "XTRANS", "generic")
    inner = (slice(6, -6), slice(6, -6))
    assert np.abs(out[inner] - rgb[inner]).max() < 3e-3  # tent interpolation of a smooth field


def test_channels_to_rgb_matrix_identity_on_rgb_and_least_squares_for_rccc():
    qe, names = sensitivities.quantum_efficiency(WL, "Nikon 5100 (NPL)", 1.0, ("C",))
    m_rgbw = demosaic_generic.channels_to_rgb_matrix(qe, names, qe[:, :3])
    np.testing.assert_array_equal(m_rgbw[:, :3], np.eye(3))
    rc = qe[:, [0, 3]]
    m = demosaic_generic.channels_to_rgb_matrix(rc, ("R", "C"), qe[:, :3])
    np.testing.assert_allclose(m, np.linalg.lstsq(rc, qe[:, :3], rcond=None)[0].T)
    assert m[0, 0] > 0.5  # red mostly from R


def test_sensitivities_from_csv(tmp_path):
    path = tmp_path / "cam.csv"
    rows = ["wavelength_nm,red,green,blue"] + [f"{w},{0.5 if w > 600 else 0},{2.0 if 500 <= w <= 600 else 0},"
                                              f"{1.0 if w < 500 else 0}" for w in range(400, 701, 10)]
    path.write_text("\n".join(rows) + "\n")
    qe, names = sensitivities.quantum_efficiency([450.0, 550.0, 650.0, 800.0], str(path), 0.6)
    assert names == ("R", "G", "B")
    np.testing.assert_allclose(qe, [[0, 0, 0.3], [0, 0.6, 0], [0.15, 0, 0], [0, 0, 0]])
    with pytest.raises(FileNotFoundError, match="sensitivities"):
        sensitivities.quantum_efficiency(WL, str(tmp_path / "missing.csv"))


def test_silicon_model_sensitivities():
    assert sensitivities.silicon_qe([500.0])[0] == pytest.approx(1 - np.exp(-1.11e4 * 3e-4), rel=1e-9)
    assert sensitivities.ir_cut([650.0])[0] == pytest.approx(0.5)
    qe, names = sensitivities.quantum_efficiency(np.arange(350.0, 1101.0, 1.0), "silicon", 0.6, ("W",))
    assert names == ("R", "G", "B", "W") and qe[:, :3].max() == pytest.approx(0.6, rel=1e-6)
    assert np.all(qe[:, 3] >= qe[:, :3].max(axis=1) - 1e-12)  # a clear pixel passes at least any colour
    assert qe[-1].max() < 1e-6  # the IR cut and the silicon bandgap: nothing at 1100 nm


def test_sensor_presets_load_and_explicit_keys_win():
    assert set(cfgmod.sensor_presets()) >= {"imx250_global_shutter", "imx363_phone", "imx157_full_frame"}
    for name in cfgmod.sensor_presets():
        text = (PRESETS_DIR / f"{name}.yaml").read_text()
        assert "Source" in text or "Sources" in text
        data = small_calibration_config(**{"sensor": {"preset": name}})
        del data["camera"]["resolution"], data["camera"]["pixel_pitch_um"]
        cfg = cfgmod.parse(data)
        preset = yaml.safe_load(text)
        assert list(cfg.camera.resolution) == preset["camera"]["resolution"]
        assert cfg.camera.pixel_pitch_um == preset["camera"]["pixel_pitch_um"]
        assert cfg.sensor.full_well_e == preset["sensor"]["full_well_e"]
    phone = cfgmod.parse(small_calibration_config(**{"sensor": {"preset": "imx363_phone", "read_noise_e": 2.0}}))
    assert phone.sensor.read_noise_e == 2.0 and phone.sensor.adc_bits == 10  # the config's own key wins
    assert list(phone.camera.resolution) == [640, 480]
    assert sensor_of(phone).noise_model.prnu_pixel == pytest.approx(0.007)
    with pytest.raises(cfgmod.ConfigError, match="sensor.preset: unknown"):
        cfgmod.parse(small_calibration_config(**{"sensor": {"preset": "nope"}}))


def test_config_noise_keys_reach_the_sensor_and_defaults_are_off():
    default = sensor_of(cfgmod.parse(small_calibration_config()))
    n = default.noise_model
    assert not (n.has_prnu or n.has_dsnu or n.row_noise_e or n.hot_pixel_fraction)
    assert default.dark_current_at_temperature_e_per_s == default.dark_current_e_per_s
    cfg = cfgmod.parse(small_calibration_config(**{
        "sensor.prnu_row_percent": 0.5, "sensor.dsnu_column_e": 2.0, "sensor.row_noise_e": 1.0,
        "sensor.read_noise_distribution": "tukey_lambda", "sensor.tukey_lambda": -0.1, "sensor.temperature_c": 39.0,
        "sensor.cfa": [["R", "G"], ["W", "B"]]}))
    s = sensor_of(cfg)
    assert s.noise_model.prnu_row == pytest.approx(0.005) and s.noise_model.dsnu_column_e == 2.0
    assert s.noise_model.read_noise_distribution == "tukey_lambda" and s.cfa_pattern == (("R", "G"), ("W", "B"))
    assert s.dark_current_at_temperature_e_per_s == pytest.approx(4 * s.dark_current_e_per_s)
    stacked = sensor_of(cfgmod.parse(small_calibration_config(**{"sensor.architecture": "stacked",
                                                                 "sensor.sensitivities": "Sigma SDMerill (NPL)"})))
    assert stacked.cfa_pattern is None and stacked.architecture == "stacked"
    for bad, msg in (({"sensor.cfa": [["R", "X"]]}, "custom CFA letters"),
                     ({"sensor.sensitivities": "Canon"}, "unknown sensitivities"),
                     ({"sensor.tukey_lambda": -0.6}, "sensor.tukey_lambda")):
        with pytest.raises(cfgmod.ConfigError, match=msg):
            cfgmod.parse(small_calibration_config(**bad))


@pytest.mark.parametrize("sensor_keys", [{"sensor.cfa": "XTRANS"}, {"sensor.cfa": "RCCC"},
                                         {"sensor.cfa": "RGBW"},
                                         {"sensor.architecture": "stacked",
                                          "sensor.sensitivities": "Sigma SDMerill (NPL)"},
                                         {"sensor.architecture": "three_chip"}])
def test_run_develops_every_architecture(tmp_path, mi, sensor_keys):
    from camsim.runner import run

    data = small_calibration_config(**{"views.generate.count": 1, "calibration.enabled": False,
                                       "camera.resolution": [160, 120], "camera.pixel_pitch_um": 30.0,
                                       "render.spp": 8, **sensor_keys})
    result = run(cfgmod.parse(data), tmp_path / "out", progress=False)
    import cv2

    srgb = cv2.imread(str(result.out_dir / "images" / "view_000.png"))
    raw = cv2.imread(str(result.out_dir / "raw" / "view_000.png"), cv2.IMREAD_UNCHANGED)
    assert srgb.shape == (120, 160, 3) and srgb.std() > 10  # the checkerboard is visible
    assert raw.shape[:2] == (120, 160)


def test_mosaic_to_rgb_dn_keeps_the_black_level():
    qe, names = sensitivities.quantum_efficiency(WL, "Nikon 5100 (NPL)", 1.0, ("C",))
    to_rgb = demosaic_generic.channels_to_rgb_matrix(qe[:, [0, 3]], ("R", "C"), qe[:, :3])
    signal = np.array([100.0, 400.0], np.float32)  # R, C above black
    raw = cfa.mosaic(np.broadcast_to(signal + 64, (24, 32, 2)), "RCCC", ("R", "C"))
    out = demosaic_generic.mosaic_to_rgb_dn(raw, "RCCC", 64, ("R", "C"), to_rgb)
    np.testing.assert_allclose(out, np.broadcast_to(to_rgb @ signal + 64, out.shape), rtol=1e-5)
    dark = demosaic_generic.mosaic_to_rgb_dn(np.full((24, 32), 64, np.uint16), "RCCC", 64, ("R", "C"), to_rgb)
    np.testing.assert_array_equal(dark, 64)
