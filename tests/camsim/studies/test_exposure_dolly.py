"""`camsim study exposure` and `camsim study dolly` on CI-sized versions of the shipped study configs."""
from __future__ import annotations

import csv
import math
import re

import numpy as np
import pytest
import yaml

from conftest import ROOT, write_config


def _small(name: str, **study) -> dict:
    cfg = yaml.safe_load((ROOT / "scenes" / name).read_text())
    cfg["camera"]["resolution"] = [160, 120]
    cfg["camera"]["pixel_pitch_um"] = 30.0  # same field of view
    cfg["render"]["spp"] = 9  # one pass of a square (the scenes have noise_budget: false)
    cfg["study"].update(study)
    return cfg


def _rays(summary: str):
    """The camera rays a study's summary gives beside its render time (and its throughput), to the 4 significant
    digits it prints."""
    m = re.search(r"render [0-9.]+ s at [0-9.e+]+ Mrays/s \(([0-9.e+]+) M camera rays\)", summary)
    assert m, summary
    return pytest.approx(float(m.group(1)) * 1e6, rel=5e-4)


def _rows(path):
    with open(path) as fh:
        return list(csv.DictReader(fh))


@pytest.fixture(scope="module")
def exposure_study(tmp_path_factory):
    from camsim.cli import main

    work = tmp_path_factory.mktemp("exposure_study")
    cfg = _small("exposure_study.yaml", f_numbers=[4.0, 5.656854], exposure_times_s=[0.002, 0.004], isos=[100, 400])
    cfg["render"]["spp"] = 64  # the measured blur is a sub-pixel edge shift: MC noise of the edge coverage
    assert main(["study", "exposure", str(write_config(work / "s.yaml", cfg)), "--serial", "--out",
                 str(work / "out"), "--quiet"]) == 0
    return work / "out", cfg


def test_exposure_study_outputs_and_reuse(exposure_study):
    out, cfg = exposure_study
    for name in ("exposure.csv", "exposure.png", "contact_sheet.png", "summary.txt"):
        assert (out / name).stat().st_size > 0
    rows = _rows(out / "exposure.csv")
    assert len(rows) == 8
    # The camera pans, so time matters: one render per (N, t); the ISO 400 settings reuse them.
    assert len({r["render_id"] for r in rows}) == 4
    assert [r["render_reused"] for r in rows] == ["False"] * 4 + ["True"] * 4
    summary = (out / "summary.txt").read_text()
    assert "8 settings, 4 renders" in summary
    # The throughput counts every ray drawn: 4 renders and the statics (one per f-number without motion), 64 spp.
    statics = int(re.search(r"\+ (\d+) without motion", summary).group(1))
    assert statics == 2
    assert _rays(summary) == (4 + statics) * 160 * 120 * 64


def test_exposure_study_physics(exposure_study):
    out, cfg = exposure_study
    rows = _rows(out / "exposure.csv")
    get = lambda n, t, iso: next(r for r in rows if math.isclose(float(r["f_number"]), n, rel_tol=1e-6)  # noqa
                                 and float(r["exposure_time_s"]) == t and float(r["iso"]) == iso)
    # Reciprocity: f/4 at 2 ms and f/5.66 at 4 ms share EV 12.97 and the mean signal (0.5 %).
    a, b = get(4.0, 0.002, 100), get(5.656854, 0.004, 100)
    assert float(a["ev"]) == pytest.approx(float(b["ev"]), abs=1e-5)
    assert float(a["mean_signal_e"]) == pytest.approx(float(b["mean_signal_e"]), rel=5e-3)
    # One stop in t doubles it.
    assert float(get(4.0, 0.004, 100)["mean_signal_e"]) / float(a["mean_signal_e"]) == pytest.approx(2.0, rel=5e-3)
    for r in rows:
        # The pan's blur: w f_x t at the image centre (60 deg/s); the board's centre is off-axis, so allow 2 %.
        fx = 8.10811e-3 / 30e-6
        assert float(r["motion_blur_px"]) == pytest.approx(math.radians(60) * fx * float(r["exposure_time_s"]),
                                                           rel=0.02)
        # The bright patch's blur measured on its edge against a render without motion (centroid shift x 2).
        assert float(r["patch2_motion_blur_measured_px"]) == pytest.approx(float(r["patch2_motion_blur_px"]),
                                                                           abs=0.04)
        for p in (2, 3):
            measured, predicted = float(r[f"patch{p}_snr_measured"]), float(r[f"patch{p}_snr_predicted"])
            if not math.isnan(measured):
                # ~500 pixels: the SNR estimate from n pixels has relative SE 1/sqrt(2 n) = 3.2 %; 4 SE
                assert measured == pytest.approx(predicted, rel=0.12)
    # Depth of field, written out here: the far board's blur circle c = (f / N) d1 |1/s - 1/z| (thin lens, sensor
    # at d1 = f s / (s - f)), in 30 um pixels; at the near and far limits it equals the 15 um circle of confusion
    # (the CSV holds 6 significant digits: 5e-6 relative).
    f, s = 8e-3, 0.6
    d1 = f * s / (s - f)
    for r in rows:
        n, z = float(r["f_number"]), float(r["depth_target_z_m"])
        assert float(r["defocus_blur_px"]) == pytest.approx(f / n * d1 * abs(1 / s - 1 / z) / 30e-6, rel=1e-5)
        for limit in ("dof_near_m", "dof_far_m"):
            assert f / n * d1 * abs(1 / s - 1 / float(r[limit])) == pytest.approx(15e-6, rel=1e-5), limit
    assert 1.9 < float(a["depth_target_z_m"]) < 2.1  # the far board (2 m, seen a little off-axis)


def test_exposure_study_with_spp_auto_measures_the_motion_blur(tmp_path):
    """spp: auto: the moving film is adaptive and the reference without motion draws a square count at or above
    the moving film's mean (it had no samples to draw: an internal error)."""
    from camsim.cli import main

    cfg = _small("exposure_study.yaml", f_numbers=[4.0], exposure_times_s=[0.004], isos=[100])
    cfg["render"] = {**cfg["render"], "spp": "auto", "noise_budget": True, "max_spp": 64}
    out = tmp_path / "out"
    assert main(["study", "exposure", str(write_config(tmp_path / "s.yaml", cfg)), "--serial", "--out", str(out),
                 "--quiet"]) == 0
    r, = _rows(out / "exposure.csv")
    assert float(r["patch2_motion_blur_measured_px"]) == pytest.approx(float(r["patch2_motion_blur_px"]), abs=0.04)


@pytest.mark.parametrize("study, edit", [("dolly", {"frames": 3}),
                                          ("exposure", {"f_numbers": [4.0], "exposure_times_s": [0.004],
                                                        "isos": [100]})])
def test_a_draft_study_says_so(tmp_path, study, edit):
    """render.quality: draft (4 spp, no budget) opens the study's summary and report with the DRAFT mark."""
    from camsim.cli import main

    cfg = _small({"dolly": "dolly_zoom.yaml", "exposure": "exposure_study.yaml"}[study], **edit)
    cfg["render"]["quality"] = "draft"
    out = tmp_path / "out"
    assert main(["study", study, str(write_config(tmp_path / "s.yaml", cfg)), "--serial", "--out", str(out),
                 "--quiet"]) == 0
    assert (out / "summary.txt").read_text().startswith("DRAFT (render.quality: draft")
    assert "<h1>DRAFT (render.quality: draft" in (out / "report.html").read_text()


def test_static_scene_renders_once_per_f_number(tmp_path):
    from camsim.cli import main

    cfg = _small("exposure_study.yaml", f_numbers=[4.0], exposure_times_s=[0.001, 0.002], isos=[100])
    cfg["motion"] = {"camera": {"angular_velocity_deg_per_s": [0, 0, 0]}}
    assert main(["study", "exposure", str(write_config(tmp_path / "s.yaml", cfg)), "--serial", "--out",
                 str(tmp_path / "o"), "--quiet"]) == 0
    rows = _rows(tmp_path / "o" / "exposure.csv")
    assert [r["render_id"] for r in rows] == ["0", "0"]
    # Exactly twice the signal, up to the CSV's 6 significant digits (each value within 5e-6 of itself).
    assert float(rows[1]["mean_signal_e"]) / float(rows[0]["mean_signal_e"]) == pytest.approx(2.0, rel=1e-5)
    # Same config and seed: the same table, plots and contact sheet, byte for byte.
    assert main(["study", "exposure", str(tmp_path / "s.yaml"), "--serial", "--out", str(tmp_path / "o2"),
                 "--quiet"]) == 0
    for name in ("exposure.csv", "exposure.png", "contact_sheet.png"):
        assert (tmp_path / "o" / name).read_bytes() == (tmp_path / "o2" / name).read_bytes(), name


def test_dolly_zoom_keeps_the_subject_size(tmp_path):
    from PIL import Image

    from camsim.cli import main

    cfg = _small("dolly_zoom.yaml", frames=4)
    assert main(["study", "dolly", str(write_config(tmp_path / "d.yaml", cfg)), "--serial", "--out",
                 str(tmp_path / "o"), "--quiet"]) == 0
    rows = _rows(tmp_path / "o" / "dolly.csv")
    subject = np.array([float(r["subject_width_px"]) for r in rows])
    background = np.array([float(r["background_width_px"]) for r in rows])
    np.testing.assert_allclose(subject, subject[0], rtol=0.01)
    np.testing.assert_allclose(background, [float(r["background_width_predicted_px"]) for r in rows], rtol=0.02)
    assert background[-1] / background[0] > 2.0  # the background looms
    for r in rows:
        d1 = float(r["image_distance_mm"]) * 1e-3
        assert float(r["fov_h_deg"]) == pytest.approx(math.degrees(2 * math.atan(160 * 30e-6 / (2 * d1))), rel=1e-5)
        f, D = float(r["focal_length_mm"]) * 1e-3, float(r["camera_distance_m"])
        assert d1 / D == pytest.approx(8e-3 / (0.6 - 8e-3), rel=1e-4)  # image scale f / (D - f) kept
    assert len(list((tmp_path / "o" / "frames").glob("frame_*.png"))) == 4
    assert Image.open(tmp_path / "o" / "dolly.gif").n_frames == 4
    assert (tmp_path / "o" / "dolly.png").stat().st_size > 0
    assert _rays((tmp_path / "o" / "summary.txt").read_text()) == 4 * 160 * 120 * 9  # 4 frames of 9 spp


@pytest.mark.parametrize("study, edit, message", [
    ("exposure", lambda c: c.pop("study"), "a study config needs a 'study:' mapping"),
    ("exposure", lambda c: c["study"].update(f_numbers=[]), "study.f_numbers"),
    ("exposure", lambda c: c["study"].update(flat_patches=[0]), "must be an emitter"),
    ("dolly", lambda c: c["study"].update(focal_lengths_mm=[40, 8]), "shortest, longest"),
    ("dolly", lambda c: c["study"].update(zoom=2), "study.zoom: unknown key"),
])
def test_bad_study_configs_exit_2(tmp_path, capsys, study, edit, message):
    from camsim.cli import main

    cfg = _small({"exposure": "exposure_study.yaml", "dolly": "dolly_zoom.yaml"}[study])
    edit(cfg)
    assert main(["study", study, str(write_config(tmp_path / "x.yaml", cfg)), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("camsim: error: ") and message in err
    assert not (tmp_path / "o").exists()
