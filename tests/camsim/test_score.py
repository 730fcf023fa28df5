"""camsim score: a camera estimate against a run's truth (camsim.score), checked against errors computed here
from the pinhole equations, a truth given by a ray map, a rig's camchain with a known pose error, and the
command's files and refusals."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest

from camsim import score
from camsim.calibrate import exports
from camsim.calibrate.camera_model import CameraModel, View
from conftest import refused

SIZE = (640, 480)
K = np.array([[1000.0, 0.0, 319.5], [0.0, 1000.0, 239.5], [0.0, 0.0, 1.0]])
VIEWS = [View("view_000", np.eye(3), np.array([0.01, -0.02, 0.5])),
         View("view_001", np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]]), np.array([0.0, 0.0, 0.7]))]


def _run(tmp_path, model: CameraModel, name="run"):
    (tmp_path / name / "truth").mkdir(parents=True)
    model.write_json(tmp_path / name / "truth" / "camera.json")
    return tmp_path / name


def _grid_pixels():
    w, h = SIZE
    nu, nv = score.GRID, round(score.GRID * h / w)
    u, v = np.meshgrid(np.round(np.linspace(0, w - 1, nu)), np.round(np.linspace(0, h - 1, nv)))
    return u.ravel(), v.ravel()


def test_a_focal_length_and_principal_point_error_against_the_pinhole_equations(tmp_path):
    """Truth: a pinhole. Estimate: fx + 2 px, cx + 0.5 px. A truth ray x = (u - cx) / fx lands at
    (fx + 2) x + cx + 0.5: du = 2 (u - cx) / fx + 0.5, dv = 0, over the grid; the parameter rows are the
    differences, in units of the std the estimate's file holds."""
    run = _run(tmp_path, CameraModel(SIZE, K, np.zeros(5), views=VIEWS))
    est = K.copy()
    est[0, 0] += 2.0
    est[0, 2] += 0.5
    CameraModel(SIZE, est, np.zeros(5), views=VIEWS).write_json(tmp_path / "est.json")
    json.dump({"K": est.tolist(), "model": "k1k2p1p2k3", "coefficient_names": ["k1", "k2", "p1", "p2", "k3"],
               "coefficients": [0.0] * 5, "std": {"fx": 0.5, "cx": 0.25}}, open(tmp_path / "geometric.json", "w"))
    (cam,) = score.score_file(tmp_path / "est.json", run)["cameras"]
    u, v = _grid_pixels()
    du = 2.0 * (u - 319.5) / 1000.0 + 0.5
    f = cam["projection_error"]["same_camera_ray"]
    assert f["rms_px"] == pytest.approx(math.sqrt(np.mean(du ** 2)), rel=1e-9)
    assert f["max_px"] == pytest.approx(np.abs(du).max(), rel=1e-9)
    centre = np.argmin((u - 319.5) ** 2 + (v - 239.5) ** 2)         # the grid point nearest the centre
    assert f["centre_px"] == pytest.approx(abs(du[centre]), rel=1e-9)
    rows = {r["parameter"]: r for r in cam["parameters"]}
    assert rows["fx"]["error"] == pytest.approx(2.0) and rows["fx"]["error_over_std"] == pytest.approx(4.0)
    assert rows["cx"]["error_over_std"] == pytest.approx(2.0) and math.isnan(rows["fy"]["error_over_std"])


def test_the_truth_itself_scores_zero_through_the_same_ray_and_the_board_frames(tmp_path):
    dist = np.array([-0.2, 0.05, 1e-4, -2e-4, 0.01])
    truth = CameraModel(SIZE, K, dist, views=VIEWS)
    run = _run(tmp_path, truth)
    (cam,) = score.score_file(run / "truth" / "camera.json", run)["cameras"]
    errs = cam["projection_error"]
    assert len(errs) == 3 and "board_frames_at_infinity" in errs   # the views are named as the truth's
    assert all(e["max_px"] < 1e-6 for e in errs.values()), errs
    assert all(abs(r["error"]) < 1e-12 for r in cam["parameters"])


def test_a_real_lens_truth_is_its_ray_map(tmp_path):
    """With truth/ray_map.exr beside camera.json the rays come from the map: a map 0.1 % wider than the camera.json
    model gives an estimate equal to that model an error of 0.1 % of each pixel's distance from the centre, and
    its map from infinity (a real lens's), 0.2 % wider, twice that."""
    import OpenEXR

    truth = CameraModel(SIZE, K, np.zeros(5))
    run = _run(tmp_path, truth)
    v, u = np.mgrid[0:SIZE[1], 0:SIZE[0]].astype(np.float64)
    x, y = (u - 319.5) / 1000 * 1.001, (v - 239.5) / 1000 * 1.001
    OpenEXR.File({"compression": OpenEXR.ZIP_COMPRESSION}, {
        "ray.X": x.astype(np.float32), "ray.Y": y.astype(np.float32),
        "infinity.ray.X": (x * 1.002 / 1.001).astype(np.float32),       # from infinity: 0.2 % wider
        "infinity.ray.Y": (y * 1.002 / 1.001).astype(np.float32)}).write(str(run / "truth" / "ray_map.exr"))
    (cam,) = score.score_file(run / "truth" / "camera.json", run)["cameras"]
    gu, gv = _grid_pixels()
    expected = 1e-3 * np.hypot(gu - 319.5, gv - 239.5)
    errs = cam["projection_error"]
    assert errs["same_camera_ray"]["max_px"] == pytest.approx(expected.max(), rel=1e-4)
    assert errs["same_camera_ray_from_infinity"]["max_px"] == pytest.approx(2 * expected.max(), rel=1e-4)
    assert "ray map" in cam["truth_rays"]


def test_a_rigs_camchain_against_the_rig_run(tmp_path):
    """A two-camera rig (right 0.12 m beside the left, turned 2 deg): the estimate's camchain with the right's
    T_cn_cnm1 moved 1 mm and turned 0.1 deg more scores each camera's intrinsics 0 and the pose 1 mm, 0.1 deg."""
    import cv2

    rig = tmp_path / "rig"
    R_r = cv2.Rodrigues(np.array([0.0, math.radians(2.0), 0.0]))[0]
    cams = [{"name": "left", "R": np.eye(3), "T": np.zeros(3)},
            {"name": "right", "R": R_r, "T": np.array([-0.12, 0.0, 0.0])}]
    for c in cams:
        _run(rig, CameraModel(SIZE, K, np.zeros(5)), c["name"])
    (rig / "truth").mkdir()
    (rig / "rig.json").write_text(json.dumps({"solve": {"cameras": ["left", "right"]}}))
    chain = [{**c, "K": K, "dist": np.zeros(5), "image_size": SIZE} for c in cams]
    (rig / "truth" / "camchain.yaml").write_text(exports.yaml_text(exports.kalibr_rig_camchain(chain)))
    turned = cv2.Rodrigues(np.array([0.0, math.radians(2.1), 0.0]))[0]
    chain[1] = {**chain[1], "R": turned, "T": np.array([-0.121, 0.0, 0.0])}
    (tmp_path / "est.yaml").write_text(exports.yaml_text(exports.kalibr_rig_camchain(chain)))
    result = score.score_file(tmp_path / "est.yaml", rig)
    assert [c["estimate"]["name"] for c in result["cameras"]] == ["left", "right"]
    assert all(c["projection_error"]["same_camera_ray"]["max_px"] < 1e-9 for c in result["cameras"])
    (x,) = result["extrinsics"]
    assert x["rotation_error_deg"] == pytest.approx(0.1, rel=1e-6)
    assert x["translation_error_mm"] == pytest.approx(1.0, rel=1e-6) and x["baseline_error_mm"] == pytest.approx(1.0)


def test_the_command_writes_its_files_and_prints_json(tmp_path, capsys):
    from camsim.cli import main

    run = _run(tmp_path, CameraModel(SIZE, K, np.zeros(5)))
    est = tmp_path / "est.yml"
    CameraModel(SIZE, K * np.array([[1.001], [1.0], [1.0]]), np.zeros(5)).write_opencv_yaml(est)
    assert main(["score", str(est), "--truth", str(run), "--out", str(tmp_path / "out")]) == 0
    assert "OpenCV FileStorage" in capsys.readouterr().out
    doc = json.loads((tmp_path / "out" / "score.json").read_text())
    assert doc["cameras"][0]["projection_error"]["same_camera_ray"]["rms_px"] > 0
    assert (tmp_path / "out" / "projection_error.png").stat().st_size > 5000
    assert len((tmp_path / "out" / "projection_error.csv").read_text().splitlines()) == 1 + score.GRID * 36
    assert main(["score", str(est), "--truth", str(run), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["cameras"][0]["estimate"]["source"] == "OpenCV FileStorage"


def test_bad_input_is_one_line_and_exit_2(tmp_path, capsys):
    run = _run(tmp_path, CameraModel(SIZE, K, np.zeros(5)))
    small = tmp_path / "small.yml"
    CameraModel((320, 240), K * np.array([[0.5], [0.5], [1.0]]), np.zeros(5)).write_opencv_yaml(small)
    refused(["score", small, "--truth", run], capsys, "differs from the truth's 640x480")
    refused(["score", small, "--truth", tmp_path / "nowhere"], capsys, "no truth here")
    (tmp_path / "bin.yml").write_bytes(b"\0" * 64)
    refused(["score", tmp_path / "bin.yml", "--truth", run], capsys, "a binary file")
    chain = [{"K": K, "dist": np.zeros(5), "image_size": SIZE, "R": np.eye(3), "T": np.zeros(3)}] * 2
    (tmp_path / "two.yaml").write_text(exports.yaml_text(exports.kalibr_rig_camchain(chain)))
    refused(["score", tmp_path / "two.yaml", "--truth", run], capsys, "give --camera NAME")
    refused(["score", tmp_path / "two.yaml", "--truth", run, "--camera", "cam7"], capsys, "no camera 'cam7'")
    refused(["score", small], capsys, "--truth")
