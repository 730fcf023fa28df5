"""Depth of field in a real scene (issue 12, test 8): ``camsim study dof`` on the shipped lab scene
(scenes/dof_lab.yaml) finds the depth edges of the instrument case against the back wall from the per-pixel truth
and measures their blur against the thin-lens c map; ``camsim study exposure`` reports the scene's c map.

Expected values come from the geometry of the scene file and the thin-lens formula written out here: the case's
front face is the plane y = 0.18 m and the camera looks along -y from y = 1.0 (so the near side is at 0.82 m along
the axis, up to the 0.7 deg downward tilt), the back wall at y = -0.65 (1.65 m); c = (f/N) d1 |1/z - 1/s| with
d1 = f s / (s - f). The tolerance for the measured / predicted ratio comes from the spread of the ratios over the
edges of one setting (4 standard errors of their mean), and the requirement's 3 % is asserted as well.
"""
from __future__ import annotations

import csv
import math
import re

import numpy as np
import pytest
import yaml

from camsim.cli import main
from camsim.studies import depth_edges
from conftest import ROOT, write_config


def _lab_study(tmp_path, study: dict, kind="dof", spp=36):
    """The shipped lab study at half the resolution; ``spp`` a fixed count (one pass), or "auto" as shipped."""
    cfg = yaml.safe_load((ROOT / "scenes" / "dof_lab.yaml").read_text())
    cfg["scene"]["file"] = str(ROOT / "scenes" / cfg["scene"]["file"])
    cfg["camera"]["resolution"], cfg["camera"]["pixel_pitch_um"] = [320, 240], 15.0   # same field of view
    cfg["sensor"]["exposure_time_s"] /= 4
    if spp != "auto":
        cfg["render"] = {"spp": spp, "noise_budget": False, "integrator": cfg["render"]["integrator"]}
    cfg["study"] = study
    return write_config(tmp_path / f"{kind}.yaml", cfg), cfg


def _c_px(f_m, n, s_m, z_m, pitch_m):
    d1 = f_m * s_m / (s_m - f_m)
    return (f_m / n) * d1 * abs(1.0 / z_m - 1.0 / s_m) / pitch_m


@pytest.mark.parametrize("spp", [36, "auto"])
def test_depth_edge_blur_matches_the_c_map(tmp_path, capsys, spp):
    config, cfg = _lab_study(tmp_path, {"f_numbers": [1.4, 2.8], "focus_distances_m": [2.0]}, spp=spp)
    out = tmp_path / "dof"
    assert main(["study", "dof", str(config), "--serial", "--out", str(out), "--quiet"]) == 0, capsys.readouterr().err
    summary = capsys.readouterr().out
    assert "measurable depth edges" in summary and "1 sharp reference render" in summary
    if spp == "auto":  # as shipped: the measured depth edges sampled as they need, the rest one pass of min_spp
        share = re.search(r"the measured depth edges up to 162 spp, the other ([0-9]+) % a preview of 16 spp in 2 x 2 blocks", summary)
        assert share and 50 < int(share.group(1)) < 100, summary
    for name in ("depth_edges.csv", "plots/depth_edge_blur.png", "plots/coc_maps.png", "plots/contact_sheet.png",
                 "plots/blur_vs_distance.png", "dof_study.csv"):
        assert (out / name).stat().st_size > 0, name
    rows = list(csv.DictReader((out / "depth_edges.csv").open()))
    pitch = cfg["camera"]["pixel_pitch_um"] * 1e-6
    f = cfg["camera"]["focal_length_mm"] * 1e-3
    tilt = math.atan2(0.01, 0.82)
    wall = {r["far_shape"] for r in rows if abs(float(r["far_m"]) - 1.65) < 0.02}
    assert len(wall) == 1  # the back wall (1.65 m), one shape, behind most of the edges
    for n in (1.4, 2.8):
        sel = [r for r in rows if float(r["f_number"]) == n]
        assert len(sel) >= 6, len(sel)  # both vertical sides of the case, several 32-px stretches each
        ratios = []
        for r in sel:
            near, far = float(r["near_m"]), float(r["far_m"])
            # The case's front face along the (slightly tilted) axis: within the tilt's spread. Its blur depends on
            # the near side only (module docstring of camsim.studies.depth_edges), so the far side is the back wall
            # or any other single surface behind the case (which of them pass the sharp render's uniformity test
            # depends on that render's noise: one against a surface at 1.2 m with the multijitter sampler).
            assert abs(near - 0.82) < 0.82 * (1 - math.cos(tilt)) + 0.003, near
            assert far > depth_edges.MIN_DEPTH_RATIO * near, far
            assert abs(far - 1.65) < 0.02 or r["far_shape"] not in wall, (far, r["far_shape"])
            assert r["orientation"] == "vertical"
            predicted = _c_px(f, n, 2.0, near, pitch)
            assert float(r["c_predicted_px"]) == pytest.approx(predicted, rel=2e-5)  # 6 digits in the CSV
            ratios.append(float(r["c_measured_px"]) / predicted)
        ratios = np.array(ratios)
        mean, sem = ratios.mean(), ratios.std(ddof=1) / math.sqrt(len(ratios))
        print(f"\n[8] f/{n:g} focused at 2 m: c = {predicted:.2f} px at {near:.3f} m; measured / c map over "
              f"{len(ratios)} depth edges {mean:.4f} +- {sem:.4f} (single edges {ratios.min():.3f}-{ratios.max():.3f})")
        assert abs(mean - 1) < 0.03 and abs(mean - 1) < 4 * sem + 0.005
    # The depth of field table: a wider aperture leaves no more of the image sharp.
    table = {float(r["f_number"]): float(r["sharp_fraction"]) for r in csv.DictReader((out / "dof_study.csv").open())}
    assert 0 <= table[1.4] <= table[2.8] <= 1


def test_exposure_study_on_a_scene_reports_its_c_map(tmp_path, capsys):
    config, _ = _lab_study(tmp_path, {"f_numbers": [2, 4], "exposure_times_s": [0.0005]}, kind="exposure")
    out = tmp_path / "exp"
    assert main(["study", "exposure", str(config), "--serial", "--out", str(out), "--quiet"]) == 0, \
        capsys.readouterr().err
    rows = {float(r["f_number"]): r for r in csv.DictReader((out / "exposure.csv").open())}
    # c = (f/N) d1 |1/z - 1/s| at every pixel: halving the aperture halves every c, so its median and percentile.
    for key in ("scene_coc_median_px", "scene_coc_p90_px"):
        assert float(rows[4][key]) == pytest.approx(float(rows[2][key]) / 2, rel=1e-5)
    assert float(rows[2]["scene_sharp_fraction"]) <= float(rows[4]["scene_sharp_fraction"])
    assert math.isnan(float(rows[2]["defocus_blur_px"]))  # no depth target in the scene config


def test_scene_study_needs_a_view(tmp_path, capsys):
    config, cfg = _lab_study(tmp_path, {"f_numbers": [2], "focus_distances_m": [1.0]})
    del cfg["views"]
    bad = write_config(tmp_path / "noview.yaml", cfg)
    assert main(["study", "dof", str(bad), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "views" in err and "camera_from_scene" in err and not (tmp_path / "o").exists()


def test_a_draft_study_says_so(tmp_path, capsys):
    """render.quality: draft (4 spp in one pass): the summary opens with the DRAFT mark, and where the draft's
    sharp render finds no depth edge it says the draft may be why."""
    config, cfg = _lab_study(tmp_path, {"f_numbers": [2], "focus_distances_m": [2.0]}, spp="auto")
    cfg["render"]["quality"] = "draft"
    out = tmp_path / "o"
    assert main(["study", "dof", str(write_config(config, cfg)), "--serial", "--out", str(out), "--quiet"]) == 0
    summary = (out / "summary.txt").read_text()
    assert summary.startswith("DRAFT (render.quality: draft") and ", 4 spp," in summary
    # its 4-spp sharp render is too noisy for the uniformity test: no edge qualifies, and the summary says why
    assert "0 measurable depth edges (none: no straight occlusion edge between uniform surfaces, or a draft's " \
           "sharp render too noisy to tell)" in summary
