"""Monte Carlo noise budget in a run: per-view render variance vs photon shot noise, spp: auto, the warning."""
import json


from camsim import config as cfgmod
from camsim import noise_budget
from camsim.report import run_summary
from camsim.run import run

from conftest import small_calibration_config


def small(**keys):
    return cfgmod.parse(small_calibration_config(**{"views.generate.count": 2, "calibration.enabled": False,
                                                    "camera.resolution": [320, 240], "camera.pixel_pitch_um": 15.0,
                                                    **keys}))


def test_auto_spp_keeps_render_noise_below_a_tenth_of_shot_noise(tmp_path, mi, capsys):
    cfg = small(**{"render.spp": "auto"})
    result = run(cfg, tmp_path / "auto", progress=False)
    noise = result.render_noise
    assert noise["spp"] >= noise_budget.PILOT_SPP
    assert noise["spp"] == noise_budget.auto_spp(noise["pilot"]["ratio"], noise_budget.PILOT_SPP, 1024)
    assert noise["max_ratio"] < noise_budget.TARGET_RATIO  # every view within the budget at the chosen spp
    saved = json.loads((tmp_path / "auto" / "render" / "noise_budget.json").read_text())
    assert set(saved["ratio_per_view"]) == {"view_000", "view_001"}
    summary = run_summary(cfg, result)
    assert "render noise: variance / photon shot-noise variance at mid-grey" in summary
    assert f"{noise['spp']} spp" in summary


def test_low_spp_warns(tmp_path, mi, capsys):
    result = run(small(**{"render.spp": 2, "sensor.exposure_time_s": 0.04}), tmp_path / "low", progress=False)
    ratio = result.render_noise["max_ratio"]
    err = capsys.readouterr().err
    assert ratio > noise_budget.TARGET_RATIO  # 2 spp: render noise far above a tenth of the shot noise
    assert "camsim: warning: in " in err and "render's own variance" in err


def test_budget_off_renders_a_single_pass(tmp_path, mi):
    cfg = small(**{"render.noise_budget": False, "render.spp": 16})
    result = run(cfg, tmp_path / "plain", progress=False)
    assert "ratio_per_view" not in result.render_noise and result.render_noise["spp"] == cfg.render.spp
    assert not (tmp_path / "plain" / "render" / "noise_budget.json").exists()
