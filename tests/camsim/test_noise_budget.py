"""Monte Carlo noise budget in a run: per-view render variance vs photon shot noise, spp: auto, the warning."""
import json

import numpy as np
import pytest


from camsim import config as cfgmod
from camsim import noise_budget
from camsim.report import run_summary
from camsim.runner import run

from conftest import small_calibration_config


def small(**keys):
    return cfgmod.parse(small_calibration_config(**{"views.generate.count": 2, "calibration.enabled": False,
                                                    "camera.resolution": [320, 240], "camera.pixel_pitch_um": 15.0,
                                                    **keys}))


def test_spp_auto_samples_each_pixel_and_says_what_it_met(tmp_path, mi):
    cfg = small(**{"render.spp": "auto", "render.max_spp": 128})
    result = run(cfg, tmp_path / "auto", progress=False)
    noise = result.render_noise
    records = noise["adaptive_per_view"]
    assert set(records) == {"view_000", "view_001"} and noise["spp"] == "auto"
    saved = json.loads((tmp_path / "auto" / "render" / "noise_budget.json").read_text())
    assert saved["adaptive_per_view"] == records
    import OpenEXR

    for name, rec in records.items():
        with OpenEXR.File(str(tmp_path / "auto" / "render" / f"{name}_samples.exr")) as f:
            spp, ratio = f.channels()["spp"].pixels, f.channels()["budget_ratio"].pixels
        # the samples file is the record: its mean, the samples drawn, the fraction that met the budget
        assert spp.shape == (240, 320) and set(np.unique(spp)) <= set(rec["tiers_spp"])
        assert spp.mean() == pytest.approx(rec["spp_mean"]) and spp.sum() == rec["samples"]
        assert np.mean(ratio <= rec["alpha2"]) == pytest.approx(rec["fraction_met"])
        assert 16 <= rec["spp_mean"] < 128 and rec["alpha2"] == noise_budget.TARGET_RATIO
    summary = run_summary(cfg, result)
    assert "adaptive sampling (spp: auto" in summary and "Mrays/s" in summary
    rays = sum(r["samples"] + r["pilot_samples"] for r in records.values())
    assert result.render_rays == rays  # the throughput's rays are the samples drawn, pilot included


def test_low_spp_warns(tmp_path, mi, caplog):
    with caplog.at_level("WARNING", logger="camsim"):
        result = run(small(**{"render.spp": 2, "sensor.exposure_time_s": 0.04}), tmp_path / "low", progress=False)
    ratio = result.render_noise["max_ratio"]
    assert ratio > noise_budget.TARGET_RATIO  # 2 spp: render noise far above a tenth of the shot noise
    assert any(r.getMessage().startswith("in ") and "render's own variance" in r.getMessage()
               for r in caplog.records if r.name == "camsim")


def test_budget_off_renders_a_single_pass(tmp_path, mi):
    cfg = small(**{"render.noise_budget": False, "render.spp": 16})
    result = run(cfg, tmp_path / "plain", progress=False)
    assert "ratio_per_view" not in result.render_noise and result.render_noise["spp"] == cfg.render.spp
    assert not (tmp_path / "plain" / "render" / "noise_budget.json").exists()
