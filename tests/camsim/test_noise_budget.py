"""Monte Carlo noise budget in a run: per-view render variance vs photon shot noise, spp: auto, the warning."""
import json


from camsim import config as cfgmod
from camsim import noise_budget
from camsim.report import run_summary
from camsim.runner import run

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
    # The rule written out (camsim/noise_budget.py, README "render.spp: auto"), not noise_budget.auto_spp: the
    # smallest spp = 2 x 4^k (two passes of a square power of two) that is at least the 32-spp pilot and whose
    # predicted ratio 32 rho_pilot / spp is below 0.1, else the largest such spp within render.max_spp = 1024.
    pilot_spp, rho = noise["pilot"]["spp"], noise["pilot"]["ratio"]
    assert pilot_spp == 32 and cfg.render.max_spp == 1024
    allowed = [2 * 4 ** k for k in range(8) if 32 <= 2 * 4 ** k <= 1024]  # 32, 128, 512
    assert noise["spp"] == next((spp for spp in allowed if pilot_spp * rho / spp < 0.1), allowed[-1])
    assert noise["max_ratio"] < noise_budget.TARGET_RATIO  # every view within the budget at the chosen spp
    saved = json.loads((tmp_path / "auto" / "render" / "noise_budget.json").read_text())
    assert set(saved["ratio_per_view"]) == {"view_000", "view_001"}
    summary = run_summary(cfg, result)
    assert "render noise: variance / photon shot-noise variance at mid-grey" in summary
    assert f"{noise['spp']} spp" in summary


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
