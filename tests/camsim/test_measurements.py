"""What a run measures in its own images (camsim.measurements, ``measurements.json``), each against an
independent prediction: the SNR of flat patches against EMVA 1288's total SNR written out here, the blur of edge
targets against the thin lens's c, the Delta E 2000 of a ColorChecker against the noise-free chart through the
pipeline's CCM; and ``camsim sweep`` collects them as columns."""
from __future__ import annotations

import csv
import json
import math

import numpy as np
import pytest
import yaml

from camsim.cli import main
from conftest import ROOT, with_overrides, write_config


def _run(tmp_path, cfg, name="out") -> dict:
    assert main(["run", str(write_config(tmp_path / f"{name}.yaml", cfg)), "--out", str(tmp_path / name),
                 "--quiet"]) == 0
    return json.loads((tmp_path / name / "measurements.json").read_text())


def _flat_patches(**overrides) -> dict:
    """Two static uniform emitters filling most of a 160x120 view (about 3300 green photosites each)."""
    cfg = {"name": "snr", "seed": 5,
           "camera": {"resolution": [160, 120], "pixel_pitch_um": 30.0, "focal_length_mm": 8.0},
           "sensor": {"exposure_time_s": 0.001, "read_noise_e": 3.0, "dark_current_e_per_s": 200.0,
                      "prnu_pixel_percent": 1.0, "dsnu_pixel_e": 4.0, "row_noise_e": 1.5},
           "illumination": {"illuminance_lux": 0},
           "targets": [{"type": "emitter", "size_m": [0.3, 0.45], "luminance_cd_m2": 64,
                        "position_m": [-0.16, 0.0, 1.0]},
                       {"type": "emitter", "size_m": [0.3, 0.45], "luminance_cd_m2": 8,
                        "position_m": [0.16, 0.0, 1.0]}],
           "views": {"poses": [{"name": "v", "position_m": [0.0, 0.0, 0.0], "look_at_m": [0.0, 0.0, 1.0]}]},
           "render": {"spp": 18}, "calibration": {"enabled": False}}
    return with_overrides(cfg, overrides)


def test_flat_patch_snr_is_emva_1288s_total_snr(tmp_path):
    cfg = _flat_patches()
    snr = _run(tmp_path, cfg)["v"]["snr"]
    s = cfg["sensor"]
    k = 0.39  # the config's default conversion gain at base ISO (DN/e-)
    dark = s["dark_current_e_per_s"] * s["exposure_time_s"]  # at the reference temperature (the default)
    for patch in ("0", "1"):
        m = snr[patch]
        mu = m["signal_e"]
        var = (mu + dark + s["read_noise_e"] ** 2 + s["row_noise_e"] ** 2 + 1 / 12 / k ** 2 + s["dsnu_pixel_e"] ** 2
               + (s["prnu_pixel_percent"] / 100 * mu) ** 2)
        assert m["snr_predicted"] == pytest.approx(mu / math.sqrt(var), rel=1e-12)
        # The SNR of N photosites from their sample std: relative standard error 1 / sqrt(2 (N - 1)).
        se = 1 / math.sqrt(2 * (m["pixels"] - 1))
        assert m["pixels"] > 2000
        assert abs(m["snr_measured"] / m["snr_predicted"] - 1) < 4 * se, (patch, m, se)
    assert snr["0"]["signal_e"] / snr["1"]["signal_e"] == pytest.approx(8.0, rel=2e-3)  # 64 / 8 cd/m^2


def test_a_clipped_patch_has_no_snr(tmp_path):
    snr = _run(tmp_path, _flat_patches(**{"sensor.exposure_time_s": 0.01}))["v"]["snr"]
    assert math.isnan(snr["0"]["snr_measured"]) and math.isnan(snr["0"]["snr_predicted"])


def test_edge_blur_in_a_run_is_the_thin_lens_c(tmp_path):
    cfg = yaml.safe_load((ROOT / "scenes" / "dof_study.yaml").read_text())
    cfg.pop("study")
    cfg["camera"].update(resolution=[320, 240], pixel_pitch_um=7.5, f_number=2.0)
    cfg["sensor"]["exposure_time_s"] /= 4
    cfg["render"]["spp"] = 16
    edges = next(iter(_run(tmp_path, cfg).values()))["edges"]  # the one view
    focal, n, s = cfg["camera"]["focal_length_mm"] * 1e-3, 2.0, cfg["camera"]["focus_distance_m"]
    d1 = focal * s / (s - focal)
    big = 0
    for k, e in edges.items():
        z = cfg["targets"][int(k)]["position_m"][2] - cfg["views"]["poses"][0]["position_m"][2]
        c_px = focal / n * d1 * abs(1 / z - 1 / s) / 7.5e-6
        assert e["blur_predicted_px"] == pytest.approx(c_px, rel=1e-9)
        if c_px >= 3:  # below, pixel and diffraction dominate (the dof study's tests cover that range)
            big += 1
            assert e["blur_px"] == pytest.approx(c_px, rel=0.05)
        assert 0 < e["mtf50_cy_px"] < 1
    assert big >= 2


def test_chart_delta_e_is_the_ccms_own_error(tmp_path):
    """With the sensitivities' CCM, the chart's Delta E is what the 3x3 matrix leaves on the noise-free patches
    (computed here from colour-science's spectra through the camera's QE); without colour correction the camera's
    raw RGB is far from sRGB."""
    from camsim import assemble, config
    from camsim.calibrate import colour as cc
    from camsim.sensor import isp

    cfg = yaml.safe_load((ROOT / "scenes" / "colorchecker.yaml").read_text())
    cfg["camera"].update(resolution=[320, 240], pixel_pitch_um=15.0)
    cfg["sensor"]["exposure_time_s"] /= 4
    cfg["render"]["spp"] = 32
    chart = _run(tmp_path, cfg)["view_000"]["chart"]
    c = assemble.assemble(config.parse(cfg)).colour
    camera, _, xyz, _ = isp.chart_colours(c.wavelengths, c.qe_rgb, c.illuminant, "BabelColor Average")
    out = cc.linear_srgb_to_xyz(camera @ np.asarray(c.ccm).T)
    predicted = cc.delta_e_2000(out * xyz[18, 1] / out[18, 1], xyz)
    measured = np.array(chart["delta_e_2000"])
    # Noise clipped at black lifts the darkest patches and demosaicing touches the patches' rims: the mean is
    # within 0.25 of the noise-free value (0.11 at 640x480).
    assert abs(measured.mean() - predicted.mean()) < 0.25, (measured.mean(), predicted.mean())
    assert chart["delta_e_2000_mean"] == pytest.approx(measured.mean(), rel=1e-3)
    cfg["pipeline"]["steps"] = [{"step": "black_level"}, {"step": "white_balance"}, {"step": "demosaic"},
                                {"step": "srgb_png"}]
    raw = _run(tmp_path, cfg, "raw")["view_000"]["chart"]
    assert raw["delta_e_2000_mean"] > measured.mean() + 2


def test_sweep_collects_the_measurements(tmp_path):
    """Four times the exposure: the shot-noise-limited SNR doubles, within the estimates' standard errors."""
    cfg = _flat_patches(**{"sensor.read_noise_e": 1.0, "sensor.prnu_pixel_percent": 0.0, "sensor.dsnu_pixel_e": 0.0,
                           "sensor.row_noise_e": 0.0, "sensor.dark_current_e_per_s": 0.0})
    base = write_config(tmp_path / "base.yaml", cfg)
    sweep = tmp_path / "s.yaml"
    sweep.write_text(yaml.safe_dump({"base": str(base), "axes": {"sensor.exposure_time_s": [0.00025, 0.001]}}))
    assert main(["sweep", str(sweep), "--out", str(tmp_path / "out"), "--serial", "--quiet", "--no-cache"]) == 0
    with open(tmp_path / "out" / "results.csv") as fh:
        rows = list(csv.DictReader(fh))
    low, high = (float(r["snr_target1"]) for r in rows)
    assert float(rows[1]["snr_predicted_target1"]) / float(rows[0]["snr_predicted_target1"]) == \
        pytest.approx(2.0, rel=0.02)
    se = math.hypot(1, 1) / math.sqrt(2 * 3000)  # two independent SNR estimates of ~3300 photosites
    assert abs(high / low / 2 - 1) < 4 * se
