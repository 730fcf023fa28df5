"""Rendered ColorChecker, the configurable pipeline, and `camsim calibrate colour`."""
from __future__ import annotations

import csv
import json

import numpy as np
import pytest
import rawpy
import yaml

from camsim.cli import main
from conftest import ROOT, write_config


def colorchecker_config(**changes):
    """scenes/colorchecker.yaml as shipped (640x480, 16 spp; the colour targets are stated for it)."""
    cfg = yaml.safe_load((ROOT / "scenes" / "colorchecker.yaml").read_text())
    cfg.update(changes)
    return cfg


@pytest.fixture(scope="module")
def chart_run(tmp_path_factory):
    work = tmp_path_factory.mktemp("chart")
    steps = [{"step": "black_level"}, {"step": "white_balance", "method": "as_shot"},
             {"step": "demosaic", "method": "menon2007"},
             {"step": "colour_correction", "method": "sensitivities", "model": "root_polynomial"},
             {"step": "linear_exr", "colourspace": "ACES2065-1"}, {"step": "tiff16"}, {"step": "srgb_png"}]
    cfg = colorchecker_config(pipeline={"steps": steps})
    assert main(["run", str(write_config(work / "cc.yaml", cfg)), "--out", str(work / "run"), "--quiet"]) == 0
    return work / "run"


def test_run_writes_dng_pipeline_outputs_and_chart_truth(chart_run):
    for name in ("raw/view_000.dng", "images/view_000.png", "images/view_000.exr", "images/view_000.tif",
                 "truth/colorchecker.json"):
        assert (chart_run / name).is_file(), name
    import cv2

    with rawpy.imread(str(chart_run / "raw" / "view_000.dng")) as r:
        png = cv2.imread(str(chart_run / "raw" / "view_000.png"), cv2.IMREAD_UNCHANGED)
        assert np.array_equal(r.raw_image, png)  # the DNG holds exactly the raw mosaic
    truth = json.loads((chart_run / "truth" / "colorchecker.json").read_text())
    assert truth["chart"] == "BabelColor Average" and len(truth["views"]["view_000"]) == 24


def test_chart_from_corners_equals_known_layout(chart_run):
    """The manual option: four outer corners -> the 24 patches through the chart-plane homography."""
    from calibrate import colour as cc

    t = np.array(json.loads((chart_run / "truth" / "colorchecker.json").read_text())["views"]["view_000"])
    polys = cc.layout_polygons(np.array([t[0, 0], t[5, 1], t[23, 2], t[18, 3]]))
    np.testing.assert_allclose(polys, t, atol=1e-3)


def test_mcc_detects_rendered_chart(chart_run):
    import cv2

    from calibrate import colour as cc
    from camsim.commands.calibrate_colour import _develop_raw

    if not hasattr(cv2, "mcc"):
        pytest.skip("this OpenCV has no mcc module")
    rgb, _ = _develop_raw(chart_run / "raw" / "view_000.dng", "menon2007")
    found = cc.detect_polygons(rgb).mean(axis=1)
    truth = np.array(json.loads((chart_run / "truth" / "colorchecker.json").read_text())["views"]["view_000"])
    # every detected patch centre lies on its own patch, in the same order, within a tenth of the patch pitch
    # (~67 px here; cv2.mcc fits its own chart model, measured off by up to 4.2 px)
    pitch = np.linalg.norm(truth[1].mean(axis=0) - truth[0].mean(axis=0))
    assert np.linalg.norm(found - truth.mean(axis=1), axis=1).max() < 0.1 * pitch


@pytest.mark.heavy
def test_calibrate_colour_targets(chart_run, capsys):
    """Nikon 5100 (NPL) at ISO 400: mean Delta E 2000 < 1.5 (3x3) and < 1.0 (root-polynomial); cross-validated
    figures reported; every demosaicing method evaluated against the rendered truth."""
    out = chart_run / "colour"
    assert main(["calibrate", "colour", str(chart_run), "--out", str(out), "--quiet"]) == 0
    summary = json.loads((out / "colour.json").read_text())
    by_model = {m["model"]: m for m in summary["models"]}
    assert by_model["3x3"]["mean"] < 1.5
    assert by_model["root_polynomial"]["mean"] < 1.0
    for m in by_model.values():
        assert len(m["delta_e_2000"]) == 24 and len(m["cv_delta_e_2000"]) == 24
        assert m["cv_mean"] >= m["mean"]  # held-out patches are harder than fitted ones
    rows = list(csv.DictReader((out / "demosaic_quality.csv").open()))
    from sensor.demosaic import METHODS

    assert {r["method"] for r in rows} == set(METHODS)
    q = {r["method"]: r for r in rows}
    for r in rows:
        assert float(r["cpsnr_db_noise_free"]) > float(r["cpsnr_db_noisy"]) > 25
    # edge-directed methods beat bilinear on the chart's sharp patch edges when there is no noise
    assert float(q["menon2007"]["cpsnr_db_noise_free"]) > float(q["bilinear"]["cpsnr_db_noise_free"]) + 3
    for name in ("chart.png", "delta_e.png", "patches.csv", "colour_correction.json"):
        assert (out / name).stat().st_size > 0
    assert "root_polynomial" in capsys.readouterr().out


def test_aces_exr_of_white_is_white(tmp_path):
    import OpenEXR

    from sensor import pipeline

    state = pipeline.PipelineState(image=np.ones((4, 4, 3), np.float32), pattern=None, black_level_dn=0,
                                   white_level_dn=1, out_stem=tmp_path / "w")
    pipeline.linear_exr(state, "ACES2065-1")
    px = OpenEXR.File(str(tmp_path / "w.exr")).channels()
    rgb = px["RGB"].pixels if "RGB" in px else np.stack([px[c].pixels for c in "RGB"], -1)
    np.testing.assert_allclose(rgb, 1.0, atol=2e-3)  # Bradford D65 -> ACES white: the white stays (1, 1, 1)


def test_calibrate_colour_errors(tmp_path, capsys):
    (tmp_path / "x.tif").write_bytes(b"")
    assert main(["calibrate", "colour", str(tmp_path / "missing")]) == 2
    assert main(["calibrate", "colour", str(tmp_path)]) == 2
    assert "not a run of a colorchecker scene" in capsys.readouterr().err


def test_config_errors(tmp_path, capsys):
    cfg = colorchecker_config(pipeline={"steps": [{"step": "sharpen"}]})
    assert main(["validate", str(write_config(tmp_path / "a.yaml", cfg))]) == 2
    assert "unknown step 'sharpen'" in capsys.readouterr().err
    cfg = colorchecker_config(pipeline={"demosaic": "magic"})
    assert main(["validate", str(write_config(tmp_path / "b.yaml", cfg))]) == 2
    assert "menon2007" in capsys.readouterr().err
    cfg = colorchecker_config()
    cfg["camera"]["resolution"] = [20, 20]
    assert main(["validate", str(write_config(tmp_path / "c.yaml", cfg))]) == 2
    assert "22x22" in capsys.readouterr().err
