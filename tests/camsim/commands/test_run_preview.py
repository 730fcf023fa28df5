"""``camsim run --preview``: the shipped calibration scene at 64x48 px and one view, as a draft (render.quality:
draft, 4 spp in one pass, no noise budget): it runs, its summary and report say DRAFT first, and its saved config
says draft; the same scene rendered as final at the same 4 spp in one pass says none of it."""
from __future__ import annotations

import yaml

from camsim.cli import main
from conftest import ROOT, write_config


def _preview_scene() -> dict:
    """The default calibration scene at 64x48 px with 20x the pixel pitch (same field of view; exposure / 400: the
    same electrons per pixel), one generated view, no calibration (too few pixels per square to detect corners)."""
    cfg = yaml.safe_load((ROOT / "scenes" / "calibration_checkerboard.yaml").read_text())
    cfg["camera"].update({"resolution": [64, 48], "pixel_pitch_um": 75.0})
    cfg["sensor"]["exposure_time_s"] /= 400
    cfg["views"]["generate"].update({"count": 1, "margin_px": 2})
    cfg["calibration"] = {"enabled": False}
    return cfg


def _run(tmp_path, capsys, name, cfg, *flags):
    path = write_config(tmp_path / f"{name}.yaml", cfg)
    out = tmp_path / name
    assert main(["run", str(path), "--out", str(out), "--quiet", *flags]) == 0
    return out, capsys.readouterr().out.splitlines()


def test_preview_is_marked_draft(tmp_path, capsys):
    out, lines = _run(tmp_path, capsys, "preview", _preview_scene(), "--preview")
    assert lines[0].startswith("DRAFT (render.quality: draft, 4 spp"), lines[0]
    assert "camsim run 'calibration_checkerboard': 1 view, 64x48 px, 4 spp" in lines[0]
    assert "DRAFT (render.quality: draft" in (out / "report.html").read_text(encoding="utf-8")
    render = yaml.safe_load((out / "config.resolved.yaml").read_text())["render"]
    assert (render["quality"], render["spp"], render["noise_budget"]) == ("draft", 4, False)
    assert render["max_spp"] == _preview_scene()["render"]["max_spp"]  # the scene's own keys stay
    assert not (out / "render" / "noise_budget.json").exists()  # nothing measured

    final = _preview_scene()
    final["render"] = {"spp": 4, "noise_budget": False}  # the draft's samples, as a final render
    out, lines = _run(tmp_path, capsys, "final", final)
    assert lines[0].startswith("camsim run 'calibration_checkerboard': 1 view, 64x48 px, 4 spp"), lines[0]
    assert "DRAFT" not in "\n".join(lines) and "DRAFT" not in (out / "report.html").read_text(encoding="utf-8")
    assert yaml.safe_load((out / "config.resolved.yaml").read_text())["render"]["quality"] == "final"
