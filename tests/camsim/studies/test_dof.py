"""``camsim study dof``: config errors name the key, and a small sweep writes its table and plots, reuses renders
for sensor-only settings and reports the thin-lens ground truth next to what it measured."""
from __future__ import annotations

import csv
import math
import re

import pytest
import yaml

from camsim.cli import main
from conftest import ROOT


def _study(tmp_path, **study):
    cfg = yaml.safe_load((ROOT / "scenes" / "dof_study.yaml").read_text())
    cfg["camera"]["resolution"] = [320, 240]  # same field of view: half the pixels, twice the pitch
    cfg["camera"]["pixel_pitch_um"] = 7.5
    cfg["sensor"]["exposure_time_s"] /= 4
    cfg["render"]["spp"] = 16
    cfg["study"] = study or {"f_numbers": [2, 8], "focus_distances_m": [0.6], "isos": [100, 400]}
    path = tmp_path / "study.yaml"
    path.write_text(yaml.safe_dump(cfg, sort_keys=False))
    return path


@pytest.mark.parametrize("study, message", [
    ({"f_numbers": [2, -1], "focus_distances_m": [0.6]}, r"study\.f_numbers\[1\]: must be >= 0.5; got -1"),
    ({"f_numbers": [2], "focus_distances_m": [0.005]}, r"study\.focus_distances_m\[0\]: must be beyond"),
    ({"f_numbers": [2], "focus_distances_m": [0.6], "zoom": 1}, r"study\.zoom: unknown key"),
])
def test_bad_study_block_names_key_and_line(tmp_path, capsys, study, message):
    assert main(["study", "dof", str(_study(tmp_path, **study)), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("camsim: error: ") and ".yaml:" in err
    assert __import__("re").search(message, err)
    assert not (tmp_path / "out").exists()


def test_missing_study_block_is_an_error(tmp_path, capsys):
    cfg = yaml.safe_load((ROOT / "scenes" / "calibration_checkerboard.yaml").read_text())
    path = tmp_path / "x.yaml"
    path.write_text(yaml.safe_dump(cfg))
    assert main(["study", "dof", str(path), "--out", str(tmp_path / "out")]) == 2
    assert "study: required key is missing" in capsys.readouterr().err


def test_small_sweep_writes_table_and_plots_and_reuses_renders(tmp_path, capsys):
    out = tmp_path / "dof"
    assert main(["study", "dof", str(_study(tmp_path)), "--serial", "--out", str(out), "--quiet"]) == 0
    assert "4 settings, 2 renders (2 reused)" in capsys.readouterr().out
    # The render time's throughput counts the rays the 2 renders drew: 320 x 240 pixels at 16 spp each.
    m = re.search(r"render [0-9.]+ s at [0-9.e+]+ Mrays/s \(([0-9.e+]+) M camera rays\)",
                  (out / "summary.txt").read_text())
    assert m and float(m.group(1)) * 1e6 == pytest.approx(2 * 320 * 240 * 16, rel=5e-4)  # 4 digits printed
    for name in ("dof_study.csv", "targets.csv", "summary.txt", "config.resolved.yaml", "plots/blur_vs_distance.png",
                 "plots/mtf50_vs_f_number.png", "plots/contact_sheet.png"):
        assert (out / name).stat().st_size > 0, name
    rows = list(csv.DictReader((out / "dof_study.csv").open()))
    assert [int(r["rendered"]) for r in rows] == [1, 1, 2, 2]  # ISO 400 re-exposes the same render
    for r in rows:
        # Thin-lens depth of field from its definition (f = 8 mm, s = 0.6 m, c = 7.5 um): the near limit is where
        # the blur circle A d1 (1/z - 1/s) (A = f/N, d1 = f s / (s - f)) reaches c; focused at the hyperfocal
        # distance H the far limit is infinity, so A d1_H / H = c with d1_H = f H / (H - f).
        f, s, c, n = 0.008, 0.6, 7.5e-6, float(r["f_number"])
        aperture, near, hyperfocal = f / n, float(r["dof_near_m"]), float(r["hyperfocal_m"])
        assert aperture * f * s / (s - f) * (1 / near - 1 / s) == pytest.approx(c, rel=1e-5)
        assert aperture * f * hyperfocal / (hyperfocal - f) / hyperfocal == pytest.approx(c, rel=1e-5)
        # keep_exposure: the exposure time undoes the aperture and the ISO; the image level stays, H drops 2 stops
        assert float(r["lens_exposure_change_stops"]) == pytest.approx(
            2 * math.log2(2 / float(r["f_number"])), abs=1e-4)
        expected = -2.0 if r["iso"] == "400" else 0.0
        assert float(r["exposure_change_stops"]) == pytest.approx(expected, abs=1e-6)
        assert float(r["measured_exposure_change_stops"]) == pytest.approx(expected, abs=0.1)
        assert float(r["focus_target_depth_m"]) == 0.6
        assert float(r["mtf50_focus_cy_px"]) == pytest.approx(float(r["mtf50_cy_px_z0.6m"]))
    targets = list(csv.DictReader((out / "targets.csv").open()))
    assert len(targets) == 4 * 6
    in_focus = [t for t in targets if float(t["object_distance_m"]) == 0.6]
    for t in in_focus:  # the focus plane: diffraction and the pixel alone
        assert float(t["mtf50_cy_px"]) == pytest.approx(float(t["mtf50_predicted_cy_px"]), rel=0.1)
    big = [t for t in targets if float(t["blur_predicted_px"]) > 5]
    assert big
    # Measured on the noisy white-balanced raw mosaic with diffraction on (at f/2 a small addition to a 5 px disc).
    for t in big:
        assert float(t["blur_measured_px"]) == pytest.approx(float(t["blur_predicted_px"]), rel=0.05)
        assert float(t["mtf50_cy_px"]) == pytest.approx(float(t["mtf50_predicted_cy_px"]), rel=0.1)


def test_resolved_config_holds_the_study_once_and_loads_again(tmp_path):
    from camsim.studies import dof

    cfg, study, study_dict = dof.load(_study(tmp_path))
    assert cfg.study is None and study.f_numbers == [2, 8]
    cfg2, study2, _ = dof.load(_study(tmp_path, **study_dict))
    assert study2 == study and cfg2.camera.diffraction


def test_focal_length_sweep_orders_settings_so_renders_are_shared(tmp_path):
    from camsim.studies import dof

    cfg, study, _ = dof.load(_study(tmp_path, f_numbers=[2, 4], focus_distances_m=[0.6, 1.2],
                                    focal_lengths_mm=[8, 12], isos=[100, 200, 400]))
    settings = dof.settings_of(cfg, study)
    assert len(settings) == 2 * 2 * 2 * 3
    keys = [s.render_key for s in settings]
    assert len(set(keys)) == 8 and all(keys[i] == keys[i - 1] for i in range(len(keys)) if i % 3)
