"""The camera as YAML in both node conventions readers expect: OpenCV FileStorage with the calibration sample's node
names (camera.yml, read back by cv2.FileStorage) and ROS's camera_info YAML as camera_calibration_parsers writes
and reads it (camera_ros.yaml); both written by a calibration (report, ``camsim calibrate geometric --yaml``, a
run)."""
from __future__ import annotations

import json

import cv2
import numpy as np
import pytest
import yaml

from camsim.calibrate import exports
from camsim.calibrate.camera_model import CameraModel, View
from camsim.calibrate.pipeline import calibrate_detections
from camsim.calibrate.report import YAML_FILES, write_report
from camsim.cli import main
from calibration_support import PATTERN, SIZE, SQUARE_M, synthetic_views

# Floats that a short printed form would not give back exactly.
K_ODD = np.array([[1000.0 / 3.0, 0.0, 655.1], [0.0, 1004.0 + 1e-9, 470.0 + 2.0 / 7.0], [0.0, 0.0, 1.0]])
DIST_ODD = np.array([-0.21, 1.0 / 3.0, 8e-7, -5.000000000000001e-4, 1e-300])

# The layout of camera_calibration_parsers' YAML (ROS's camera_info files: ros-perception/image_common,
# camera_calibration_parsers/src/parse_yml.cpp, writeCalibrationYml): the keys in the order it writes them,
# {rows, cols, data} matrices with data row-major in flow style. The numbers here are made up.
ROS_DOCUMENTED = """\
image_width: 640
image_height: 480
camera_name: narrow_stereo
camera_matrix:
  rows: 3
  cols: 3
  data: [520.5, 0, 320.25, 0, 521.75, 240.5, 0, 0, 1]
distortion_model: plumb_bob
distortion_coefficients:
  rows: 1
  cols: 5
  data: [-0.25, 0.125, 0.001, -0.0005, 0]
rectification_matrix:
  rows: 3
  cols: 3
  data: [1, 0, 0, 0, 1, 0, 0, 0, 1]
projection_matrix:
  rows: 3
  cols: 4
  data: [520.5, 0, 320.25, 0, 0, 521.75, 240.5, 0, 0, 0, 1, 0]
"""
ROS_KEYS = ["image_width", "image_height", "camera_name", "camera_matrix", "distortion_model",
            "distortion_coefficients", "rectification_matrix", "projection_matrix"]


def odd_model() -> CameraModel:
    return CameraModel(SIZE, K_ODD, DIST_ODD, [View("view_000", np.diag([1.0, -1.0, -1.0]), [0.1, -0.05, 0.5])],
                       board={"inner_corners": [9, 6], "square_mm": 25.0})


def read_like_camera_calibration_parsers(doc: dict) -> dict:
    """What readCalibrationYml takes from a document (and the sizes it asserts): camera_name (optional), width,
    height, K (3x3), R (3x3), P (3x4), distortion_model (optional, plumb_bob assumed), D (rows x cols)."""
    def fixed(node, rows, cols):
        assert node["rows"] == rows and node["cols"] == cols
        return np.array([float(x) for x in node["data"][:rows * cols]]).reshape(rows, cols)

    d = doc["distortion_coefficients"]
    return {"camera_name": doc.get("camera_name", "unknown"), "width": int(doc["image_width"]),
            "height": int(doc["image_height"]), "K": fixed(doc["camera_matrix"], 3, 3),
            "R": fixed(doc["rectification_matrix"], 3, 3), "P": fixed(doc["projection_matrix"], 3, 4),
            "distortion_model": doc.get("distortion_model", "plumb_bob"),
            "D": np.array([float(x) for x in d["data"][:d["rows"] * d["cols"]]])}


def skeleton(node):
    """Keys in order, value types and list lengths: the structure without the numbers."""
    if isinstance(node, dict):
        return [(k, skeleton(v)) for k, v in node.items()]
    if isinstance(node, list):
        return ("list", len(node))
    return "number" if isinstance(node, (int, float)) and not isinstance(node, bool) else type(node).__name__


def test_opencv_yaml_gives_K_and_dist_exactly(tmp_path):
    model = odd_model()
    path = tmp_path / "camera.yml"
    model.write_opencv_yaml(path)
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
    try:
        np.testing.assert_array_equal(fs.getNode("camera_matrix").mat(), K_ODD)
        assert fs.getNode("distortion_coefficients").mat().shape == (5, 1)
        np.testing.assert_array_equal(fs.getNode("distortion_coefficients").mat().reshape(-1), DIST_ODD)
        assert (fs.getNode("image_width").real(), fs.getNode("image_height").real()) == SIZE
        assert fs.getNode("board_width").real() == 9 and fs.getNode("square_size").real() == 0.025
    finally:
        fs.release()
    text = path.read_text()
    assert "camera_matrix: !!opencv-matrix" in text and "distortion_coefficients: !!opencv-matrix" in text


def test_ros_yaml_has_the_camera_info_structure(tmp_path):
    model = odd_model()
    path = tmp_path / "camera_ros.yaml"
    exports.write_ros_yaml(path, model, camera_name="left_cam")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["camera_ros.yaml"]  # no temporary left behind
    doc = yaml.safe_load(path.read_text())
    assert list(doc) == ROS_KEYS
    expected = {
        "image_width": SIZE[0],
        "image_height": SIZE[1],
        "camera_name": "left_cam",
        "camera_matrix": {"rows": 3, "cols": 3, "data": K_ODD.reshape(-1).tolist()},
        "distortion_model": "plumb_bob",
        "distortion_coefficients": {"rows": 1, "cols": 5, "data": DIST_ODD.tolist()},
        "rectification_matrix": {"rows": 3, "cols": 3, "data": np.eye(3).reshape(-1).tolist()},
        "projection_matrix": {"rows": 3, "cols": 4, "data": np.c_[K_ODD, np.zeros(3)].reshape(-1).tolist()},
    }
    assert doc == expected      # K and D bit for bit: Python's float repr reads back to the same float64
    for name in ("camera_matrix", "distortion_coefficients", "rectification_matrix", "projection_matrix"):
        assert list(doc[name]) == ["rows", "cols", "data"]
    assert isinstance(doc["image_width"], int) and isinstance(doc["camera_matrix"]["rows"], int)
    info = read_like_camera_calibration_parsers(doc)
    np.testing.assert_array_equal(info["K"], K_ODD)
    np.testing.assert_array_equal(info["D"], DIST_ODD)
    np.testing.assert_array_equal(info["R"], np.eye(3))
    np.testing.assert_array_equal(info["P"], np.c_[K_ODD, np.zeros(3)])   # monocular: P = [K | 0]
    assert (info["width"], info["height"]) == SIZE and info["distortion_model"] == "plumb_bob"


def test_ros_yaml_matches_the_layout_camera_calibration_parsers_writes(tmp_path):
    documented = yaml.safe_load(ROS_DOCUMENTED)
    path = tmp_path / "camera_ros.yaml"
    exports.write_ros_yaml(path, CameraModel((640, 480), [[520.5, 0, 320.25], [0, 521.75, 240.5], [0, 0, 1]],
                                             [-0.25, 0.125, 0.001, -0.0005, 0]), camera_name="narrow_stereo")
    ours = yaml.safe_load(path.read_text())
    assert skeleton(ours) == skeleton(documented)
    assert ours == documented          # the same numbers (YAML's 0 and 0.0 are equal numbers)
    for key, a in read_like_camera_calibration_parsers(ours).items():
        np.testing.assert_array_equal(a, read_like_camera_calibration_parsers(documented)[key], err_msg=key)
    # Text as yaml-cpp emits it: plain block maps, each data list on one line in flow style, no tags, no header.
    lines = path.read_text().splitlines()
    assert lines[:4] == ["image_width: 640", "image_height: 480", "camera_name: narrow_stereo", "camera_matrix:"]
    assert [line for line in lines if line.lstrip().startswith("data:")] == [
        line for line in lines if "[" in line or "]" in line]
    assert all(line.endswith("]") for line in lines if line.lstrip().startswith("data: ["))
    assert "!!" not in path.read_text() and not path.read_text().startswith("%")


@pytest.mark.parametrize("given, written", [("camsim", "camsim"), ("my-cam.v2", "my_cam_v2"), ("", "camera")])
def test_ros_camera_name_keeps_what_camera_info_manager_allows(given, written):
    model = odd_model()
    assert exports.ros_camera_info(model.K, model.dist, model.image_size, given)["camera_name"] == written


def test_report_writes_both_conventions_or_the_one_asked_for(tmp_path):
    truth, corners = synthetic_views(5)
    run = calibrate_detections(corners, SIZE, PATTERN, SQUARE_M * 1e3, names=[v.name for v in truth.views],
                               out_dir=tmp_path / "both")
    assert set(run.files) == {"geometric.json", "camera.yml", "camera_ros.yaml", "camera.json"}
    assert sorted(p.name for p in (tmp_path / "both").iterdir()) == sorted(run.files)
    doc = yaml.safe_load(run.files["camera_ros.yaml"].read_text())
    assert doc["camera_matrix"]["data"] == run.result.K.reshape(-1).tolist()
    assert doc["distortion_coefficients"]["data"] == run.result.dist.reshape(-1).tolist()
    fs = cv2.FileStorage(str(run.files["camera.yml"]), cv2.FILE_STORAGE_READ)
    np.testing.assert_array_equal(fs.getNode("camera_matrix").mat(), run.result.K)
    np.testing.assert_array_equal(fs.getNode("distortion_coefficients").mat().reshape(-1), run.result.dist)
    fs.release()
    for kind in ("opencv", "ros"):
        paths = write_report(tmp_path / kind, run.result, yaml=kind)
        assert set(paths) == {"geometric.json", YAML_FILES[kind]}
        assert sorted(p.name for p in (tmp_path / kind).iterdir()) == sorted(paths)
    with pytest.raises(ValueError, match="yaml must be one of opencv, ros, both"):
        write_report(tmp_path / "bad", run.result, yaml="matlab")


def board_images(folder) -> list:
    """Four 640x480 views of a 9x6 board, 25 mm squares, warped from a texture by K [r1 r2 t] (no distortion)."""
    K = np.array([[800.0, 0, 319.5], [0, 800.0, 239.5], [0, 0, 1]])
    s, m = 40, 40                                   # texture px per square, white margin px
    (nx, ny), tex = PATTERN, np.full(((PATTERN[1] + 1) * s + 2 * m, (PATTERN[0] + 1) * s + 2 * m), 255, np.uint8)
    for j in range(ny + 1):
        for i in range(nx + 1):
            if (i + j) % 2 == 0:
                tex[m + j * s:m + (j + 1) * s, m + i * s:m + (i + 1) * s] = 0
    x0 = m + s - 0.5                                # texture pixel of inner corner (0, 0) (pixel centres at k)
    board_of_tex = np.array([[SQUARE_M / s, 0, -x0 * SQUARE_M / s], [0, SQUARE_M / s, -x0 * SQUARE_M / s], [0, 0, 1]])
    centre = np.array([(nx - 1) * SQUARE_M / 2, (ny - 1) * SQUARE_M / 2, 0])
    paths = []
    for k, rvec in enumerate([(0.3, 0, 0), (-0.3, 0.2, 0.1), (0, -0.35, -0.1), (0.2, 0.3, 0.2)]):
        R = cv2.Rodrigues(np.array(rvec, dtype=float))[0]
        t = np.array([0, 0, 0.45]) - R @ centre
        H = K @ np.c_[R[:, 0], R[:, 1], t] @ board_of_tex
        paths.append(folder / f"board_{k}.png")
        cv2.imwrite(str(paths[-1]), cv2.warpPerspective(tex, H, (640, 480), borderValue=255))
    return paths


@pytest.mark.parametrize("choice, files", [(None, {"camera.yml", "camera_ros.yaml"}), ("both", {"camera.yml",
                                           "camera_ros.yaml"}), ("opencv", {"camera.yml"}), ("ros", {"camera_ros.yaml"})])
def test_calibrate_geometric_writes_the_yaml_asked_for(tmp_path, choice, files, capsys):
    (tmp_path / "img").mkdir()
    images = board_images(tmp_path / "img")
    out = tmp_path / "cal"
    argv = ["calibrate", "geometric", *map(str, images), "--out", str(out), "--quiet"]
    assert main(argv + ([] if choice is None else ["--yaml", choice])) == 0
    written = {p.name for p in out.iterdir()}
    assert written == {"geometric.json", "camera.json", ".camsim.json", "status.json"} | files
    assert sorted(json.loads((out / ".camsim.json").read_text())["files"]) == sorted(
        p.name for p in out.iterdir() if p.name != ".camsim.json")
    model = CameraModel.read_json(out / "camera.json")
    if "camera_ros.yaml" in files:
        doc = yaml.safe_load((out / "camera_ros.yaml").read_text())
        assert doc["camera_matrix"]["data"] == model.K.reshape(-1).tolist()
        assert doc["projection_matrix"]["data"] == np.c_[model.K, np.zeros(3)].reshape(-1).tolist()
    if "camera.yml" in files:
        fs = cv2.FileStorage(str(out / "camera.yml"), cv2.FILE_STORAGE_READ)
        np.testing.assert_array_equal(fs.getNode("camera_matrix").mat(), model.K)
        fs.release()


def test_calibrate_geometric_refuses_an_unknown_yaml(tmp_path, capsys):
    from conftest import refused

    refused(["calibrate", "geometric", str(tmp_path / "a.png"), "--yaml", "matlab"], capsys, "--yaml")


def test_a_run_writes_both_yaml_files_of_its_estimate(small_run):
    cal = small_run / "out" / "calibration"
    model = CameraModel.read_json(cal / "camera.json")
    doc = yaml.safe_load((cal / "camera_ros.yaml").read_text())
    assert list(doc) == ROS_KEYS and (doc["image_width"], doc["image_height"]) == model.image_size
    assert doc["camera_matrix"]["data"] == model.K.reshape(-1).tolist()
    assert doc["distortion_coefficients"]["data"] == model.dist.tolist()
    fs = cv2.FileStorage(str(cal / "camera.yml"), cv2.FILE_STORAGE_READ)
    np.testing.assert_array_equal(fs.getNode("camera_matrix").mat(), model.K)
    np.testing.assert_array_equal(fs.getNode("distortion_coefficients").mat().reshape(-1), model.dist)
    fs.release()


@pytest.mark.parametrize("model", ["rational", "thin_prism"])
def test_a_fit_beyond_five_coefficients_is_written_as_itself_not_its_approximation(tmp_path, model):
    """camera.yml and camera_ros.yaml hold the fit's own coefficients: OpenCV's projection with the file's numbers
    is the fit's own projection (calibrate.models), to rounding. camera.json keeps the nearest 5-coefficient
    model, which differs from the fit; ROS has no thin-prism terms, so that fit's camera_ros.yaml is not written
    and the summary says why."""
    from camsim.calibrate import models

    truth, corners = synthetic_views(12)
    run = calibrate_detections(corners, SIZE, PATTERN, SQUARE_M * 1e3, names=[v.name for v in truth.views],
                               out_dir=tmp_path, model=model, camera_name="bench_cam")
    r = run.result
    own = r.opencv_dist
    assert own.size == {"rational": 8, "thin_prism": 12}[model]
    rng = np.random.default_rng(5)
    points = np.c_[rng.uniform(-0.35, 0.35, (200, 2)), np.ones(200)]  # rays inside the image's field
    fit_px = models.project(r.model_spec, r.K, r.coefficients, points)
    fs = cv2.FileStorage(str(tmp_path / "camera.yml"), cv2.FILE_STORAGE_READ)
    D_yml = fs.getNode("distortion_coefficients").mat().reshape(-1)
    fs.release()
    files = {"camera.yml": D_yml}
    if model == "rational":
        doc = yaml.safe_load((tmp_path / "camera_ros.yaml").read_text())
        assert doc["distortion_model"] == "rational_polynomial" and doc["camera_name"] == "bench_cam"
        files["camera_ros.yaml"] = np.array(doc["distortion_coefficients"]["data"])
    else:
        assert not (tmp_path / "camera_ros.yaml").exists() and "camera_ros.yaml" not in run.files
        assert "camera_ros.yaml not written: ROS camera_info: the format has no thin-prism terms" in run.summary()
    for name, D in files.items():
        np.testing.assert_array_equal(D, own, err_msg=name)
        got = cv2.projectPoints(points, np.zeros(3), np.zeros(3), r.K, D)[0].reshape(-1, 2)
        np.testing.assert_allclose(got, fit_px, atol=1e-9, rtol=0, err_msg=name)
    approx = cv2.projectPoints(points, np.zeros(3), np.zeros(3), r.K, r.dist)[0].reshape(-1, 2)
    assert np.abs(approx - fit_px).max() > 1e-6  # camera.json's 5 coefficients are not the fit
