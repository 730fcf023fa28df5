"""Real photos with camsim's own covariance: Zhang's five images (his corner files) reproduce his published
result, and OpenCV's left*.jpg keep OpenCV's published one, with the new std reported; model choice on them."""
import json

import numpy as np
import pytest

from camsim.calibrate.geometric import calibrate_points
from camsim.calibrate.pipeline import calibrate_images
from conftest import reference_data

ZHANG = reference_data("zhang_msr", expect="data1.txt")
LEFT = reference_data("opencv_stereo", expect="left01.jpg")
# calibration-result-zhang-withdistortion.txt: alpha, skew, beta, u0, v0, then k1, k2 (his model has a skew term)
ZHANG_PUBLISHED = {"fx": 832.5, "fy": 832.53, "cx": 303.959, "cy": 206.585, "k1": -0.228601, "k2": 0.190353}


def zhang_points():
    model = np.loadtxt(ZHANG / "Model.txt").reshape(-1, 2)        # 64 squares x 4 corners, inches
    obj = np.c_[model, np.zeros(len(model))]
    images = [np.loadtxt(ZHANG / f"data{k}.txt").reshape(-1, 2) for k in range(1, 6)]
    return [obj] * 5, images


def test_zhang_published_result_within_one_reported_sigma():
    obj, images = zhang_points()
    res = calibrate_points(obj, images, (640, 480), model="k1k2", names=[f"CalibIm{k}" for k in range(1, 6)])
    assert not res.warnings
    for name, published in ZHANG_PUBLISHED.items():
        # the same corners, so only his skew term (0.2 px) and the optimiser separate the two: well within 1 sigma
        assert abs(res.values[name] - published) < res.std[name], (name, res.values[name], res.std[name])
    # well conditioned: camsim's std and OpenCV's agree (to the last digits OpenCV's numeric Jacobian gives)
    own = np.array([res.std[n] for n in ("fx", "fy", "cx", "cy", "k1", "k2")])
    np.testing.assert_allclose(own, res.std_opencv[:6], rtol=1e-3)
    assert 1.0 < res.std["fx"] < 2.0 and res.rms_px == pytest.approx(0.337, abs=0.002)
    # auto stays in the nested chain and finds the tangential terms worth their BIC
    auto = calibrate_points(obj, images, (640, 480), model="auto")
    assert auto.model == "k1k2p1p2" and not auto.warnings
    assert abs(auto.values["fx"] - ZHANG_PUBLISHED["fx"]) < 2 * auto.std["fx"]


def test_opencv_left_images_auto_model_and_files(tmp_path):
    paths = sorted(LEFT.glob("left*.jpg"))
    run = calibrate_images(paths, (9, 6), 25.0, out_dir=tmp_path, fix_aspect_ratio=True, detector="classic",
                           progress=False, model="auto", plots_out=True)
    res = run.result
    assert res.model == "k1k2p1p2" and not run.warnings and "k3" in res.fixed
    assert {"residuals.png", "uncertainty.png"} <= set(run.files) and "error_vs_truth.png" not in run.files
    g = json.loads((tmp_path / "geometric.json").read_text())
    assert g["model"] == "k1k2p1p2" and g["std"]["k3"] == 0 and g["std_opencv"]["fx"] > 0
    assert g["model_selection"]["criterion"] == "BIC" and g["covariance"]["condition_number"] > 1
    # the aspect ratio held: fx's std is fy's times fx / fy (1 to the last bits: compared to 1e-15)
    assert g["std"]["fx"] == pytest.approx(g["std"]["fy"] * g["K"][0][0] / g["K"][1][1], rel=1e-15)
    assert g["K"][0][0] == pytest.approx(g["K"][1][1], rel=1e-15) and g["dist"][4] == 0
    u = g["uncertainty"]["predicted"]["working"]
    assert 0 < u["centre_px"] < u["rms_px"] < u["worst_corner_px"]
    assert "distortion model: k1k2p1p2" in run.summary() and "OpenCV's stdDeviationsIntrinsics" in run.summary()
