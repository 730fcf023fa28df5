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
    from camsim.calibrate import colour as cc

    t = np.array(json.loads((chart_run / "truth" / "colorchecker.json").read_text())["views"]["view_000"])
    polys = cc.layout_polygons(np.array([t[0, 0], t[5, 1], t[23, 2], t[18, 3]]))
    np.testing.assert_allclose(polys, t, atol=1e-3)


def test_mcc_detects_rendered_chart(chart_run):
    import cv2

    from camsim.calibrate import colour as cc
    from camsim.colour_run import develop_raw

    if not hasattr(cv2, "mcc"):
        pytest.skip("this OpenCV has no mcc module")
    rgb, _ = develop_raw(chart_run / "raw" / "view_000.dng", "menon2007")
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
    from camsim.sensor.demosaic import METHODS

    assert {r["method"] for r in rows} == set(METHODS)
    q = {r["method"]: r for r in rows}
    for r in rows:
        assert float(r["cpsnr_db_noise_free"]) > float(r["cpsnr_db_noisy"]) > 25
    # edge-directed methods beat bilinear on the chart's sharp patch edges when there is no noise
    assert float(q["menon2007"]["cpsnr_db_noise_free"]) > float(q["bilinear"]["cpsnr_db_noise_free"]) + 3
    for name in ("chart.png", "delta_e.png", "patches.csv", "colour_correction.json"):
        assert (out / name).stat().st_size > 0
    assert "root_polynomial" in capsys.readouterr().out


def ideal_chart_delta_e(model):
    """The same calibration done by direct spectral integration (no rendering, demosaicing or noise):
    camera R_kc = integral E_D50 rho_k w_c dlambda, white-balanced, fitted to the same references."""
    import colour

    from camsim.calibrate import colour as cc
    from camsim.sensor import isp
    from camsim.sensor.spectral import channel_response, illuminant_spd

    wl = np.arange(360.0, 831.0, 5.0)
    from camsim.sensor.model import SensorModel

    qe = SensorModel().quantum_efficiency(wl)[0]
    ill = illuminant_spd("D50", wl)
    patches = colour.SDS_COLOURCHECKERS["BabelColor Average"]
    refl = np.stack([np.interp(wl, patches[n].wavelengths, patches[n].values) for n in patches], axis=1)
    cam = channel_response(wl, qe, ill[:, None] * refl) * isp.illuminant_white_balance_gains(wl, qe, ill)
    return cc.evaluate(cam / cam.max(), cc.reference_xyz()[0], model)


@pytest.mark.heavy
def test_rendered_chart_matches_spectral_integration(chart_run):
    """What the renderer + sensor + pipeline measure on the chart equals the direct spectral computation: with
    the cos^4 falloff corrected, the fitted mean Delta E agrees with the noise-free spectral fit (1.253 for 3x3,
    0.712 root-polynomial) within the spread the sensor's noise gives it, i.e. the remaining error is the sensor's
    metamerism, not the simulation. That spread, measured over 10 seeds of this run (1-9 and 11, render and
    noise drawn anew): mean 1.273 and 0.749, SD 0.039 and 0.060 (the root-polynomial fit follows the noise more);
    seed 11 gives 1.316 and 0.829. Tolerance: 4.5 SD (a normal spread leaves it with chance 7e-6)."""
    out = chart_run / "colour_ideal"
    assert main(["calibrate", "colour", str(chart_run), "--out", str(out), "--quiet", "--no-demosaic-study"]) == 0
    summary = json.loads((out / "colour.json").read_text())
    spread = {"3x3": 0.039, "root_polynomial": 0.060}
    for m in summary["models"]:
        assert abs(m["mean"] - ideal_chart_delta_e(m["model"])["mean"]) < 4.5 * spread[m["model"]], m["model"]


def test_photo_path_corners_and_detection(chart_run, tmp_path):
    """A linear 16-bit TIFF of the chart (as from a real camera): --corners and --detect both find the patches;
    the manual corners give the same patch colours as the known layout (Delta E results equal to 0.05)."""
    import cv2

    from camsim.colour_run import develop_raw

    rgb, _ = develop_raw(chart_run / "raw" / "view_000.dng", "menon2007")
    tif = tmp_path / "chart.tif"
    cv2.imwrite(str(tif), cv2.cvtColor(np.clip(rgb * 65535 + 0.5, 0, 65535).astype(np.uint16), cv2.COLOR_RGB2BGR))
    t = np.array(json.loads((chart_run / "truth" / "colorchecker.json").read_text())["views"]["view_000"])
    corners = ",".join(f"{v:.3f}" for v in np.array([t[0, 0], t[5, 1], t[23, 2], t[18, 3]]).ravel())
    assert main(["calibrate", "colour", str(tif), "--corners", corners, "--out", str(tmp_path / "c"),
                 "--quiet"]) == 0
    assert main(["calibrate", "colour", str(chart_run), "--shading", "none", "--no-demosaic-study",
                 "--out", str(tmp_path / "r"), "--quiet"]) == 0
    manual = json.loads((tmp_path / "c" / "colour.json").read_text())["models"]
    layout = json.loads((tmp_path / "r" / "colour.json").read_text())["models"]
    for a, b in zip(manual, layout):
        assert abs(a["mean"] - b["mean"]) < 0.05
    if hasattr(cv2, "mcc"):
        assert main(["calibrate", "colour", str(tif), "--detect", "--out", str(tmp_path / "d"), "--quiet"]) == 0
        detected = json.loads((tmp_path / "d" / "colour.json").read_text())["models"]
        assert detected[0]["mean"] < 2.0


def test_aces_exr_of_white_is_white(tmp_path):
    import OpenEXR

    from camsim.sensor import pipeline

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
    assert main(["calibrate", "colour", str(tmp_path / "x.tif"), "--corners", "0,0,1,0,1,1,0,1"]) == 2
    assert "16-bit linear RGB" in capsys.readouterr().err
    assert main(["calibrate", "colour", str(tmp_path / "x.tif"), "--corners", "1,2,3"]) == 2
    assert "--corners: must be 8 finite numbers" in capsys.readouterr().err


def test_config_errors(tmp_path, capsys):
    cfg = colorchecker_config(pipeline={"steps": [{"step": "sharpen"}]})
    assert main(["validate", str(write_config(tmp_path / "a.yaml", cfg))]) == 2
    assert "unknown step 'sharpen'" in capsys.readouterr().err
    cfg = colorchecker_config(pipeline={"demosaic": "magic"})
    assert main(["validate", str(write_config(tmp_path / "b.yaml", cfg))]) == 2
    assert "menon2007" in capsys.readouterr().err
    cfg = colorchecker_config(pipeline={"steps": [{"step": "black_level"}, {"step": "demosaic"},
                                                  {"step": "colour_correction", "method": "chart"}]})
    assert main(["validate", str(write_config(tmp_path / "d.yaml", cfg))]) == 2
    assert "pipeline.chart_correction" in capsys.readouterr().err
    cfg = colorchecker_config()
    cfg["camera"]["resolution"] = [20, 20]
    assert main(["validate", str(write_config(tmp_path / "c.yaml", cfg))]) == 2
    assert "22x22" in capsys.readouterr().err
