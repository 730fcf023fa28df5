"""calibrate.estimate: every format camsim writes reads back as the camera it holds (K, model, coefficients, image
size), the other tools' conventions converted (COLMAP's half-pixel), and what is not an estimate is refused with
the file named."""
from __future__ import annotations

import json

import numpy as np
import pytest

from camsim.calibrate import estimate as E
from camsim.calibrate import exports
from camsim.calibrate.camera_model import CameraModel, View

K = np.array([[1081.0, 0.0, 319.4], [0.0, 1080.5, 239.7], [0.0, 0.0, 1.0]])
BROWN5 = np.array([-0.21, 0.08, 4e-4, -2e-4, -0.01])
RATIONAL = np.array([-0.21, 0.08, 4e-4, -2e-4, -0.01, 0.02, -0.03, 0.004])
KB = np.array([0.01, -0.002, 3e-4, -1e-5])
SIZE = (640, 480)


def _write(tmp_path, name, text):
    p = tmp_path / name
    p.write_text(text)
    return p


@pytest.mark.parametrize("fisheye", [False, True], ids=["brown", "kannala_brandt"])
def test_every_format_camsim_writes_reads_back(tmp_path, fisheye):
    dist = KB if fisheye else BROWN5
    model = CameraModel(SIZE, K, dist, views=[View("view_000", np.eye(3), np.array([0.0, 0.0, 0.5]))],
                        distortion_model="kannala_brandt" if fisheye else "brown_conrady")
    model.write_json(tmp_path / "camera.json")
    model.write_opencv_yaml(tmp_path / "camera.yml")
    exports.write_ros_yaml(tmp_path / "camera_ros.yaml", model, camera_name="lab cam")
    _write(tmp_path, "cameras.txt", exports.colmap_cameras_txt(K, dist, SIZE, fisheye))
    if fisheye:
        _write(tmp_path, "camchain.yaml", exports.yaml_text(exports.kalibr_camchain(K, dist, SIZE, fisheye)))
    files = ["camera.json", "camera.yml", "camera_ros.yaml", "cameras.txt"]
    if not fisheye:   # mrcal has no Kannala-Brandt; Kalibr's radtan has no k3
        _write(tmp_path, "camera.cameramodel", exports.mrcal_text(exports.mrcal_cameramodel(K, dist, SIZE)))
        files.append("camera.cameramodel")
        _write(tmp_path, "camchain.yaml", exports.yaml_text(exports.kalibr_camchain(K, np.r_[dist[:4], 0.0], SIZE)))
    files.append("camchain.yaml")
    for name in files:
        (e,) = E.read_all(tmp_path / name)
        want = (np.r_[dist[:4], 0.0] if name == "camchain.yaml" and not fisheye else dist)
        np.testing.assert_allclose(e.K, K, rtol=0, atol=1e-9, err_msg=name)   # COLMAP's +0.5 undone
        np.testing.assert_allclose(e.coefficients[:len(want)], want, rtol=0, atol=1e-15, err_msg=name)
        assert e.model.fisheye == fisheye and e.image_size == SIZE, name
    assert E.read_all(tmp_path / "camera.json")[0].names == ["view_000"]
    assert E.read_all(tmp_path / "camera_ros.yaml")[0].name == "lab_cam"


def test_rational_and_opencv_std(tmp_path):
    """An 8-coefficient camera stays rational in every format that holds it; OpenCV's stdDeviationsIntrinsics
    (fx fy cx cy k1 ... order) gives the std per parameter."""
    model = CameraModel(SIZE, K, BROWN5)
    exports.write_ros_yaml(tmp_path / "ros.yaml", model, dist=RATIONAL)
    _write(tmp_path, "m.cameramodel", exports.mrcal_text(exports.mrcal_cameramodel(K, RATIONAL, SIZE)))
    for name in ("ros.yaml", "m.cameramodel"):
        (e,) = E.read_all(tmp_path / name)
        assert e.model.name == "rational"
        np.testing.assert_allclose(e.coefficients, RATIONAL, rtol=0, atol=1e-15)
    import cv2

    fs = cv2.FileStorage(str(tmp_path / "cv.yml"), cv2.FILE_STORAGE_WRITE)
    fs.write("image_width", 640)
    fs.write("image_height", 480)
    fs.write("camera_matrix", K)
    fs.write("distortion_coefficients", BROWN5.reshape(-1, 1))
    fs.write("std_deviations_intrinsics", np.arange(1.0, 19.0).reshape(-1, 1))
    fs.release()
    (e,) = E.read_all(tmp_path / "cv.yml")
    assert e.std == {"fx": 1.0, "fy": 2.0, "cx": 3.0, "cy": 4.0, "k1": 5.0, "k2": 6.0, "p1": 7.0, "p2": 8.0,
                     "k3": 9.0}


def test_a_rigs_camchain_reads_every_camera_with_its_pose(tmp_path):
    R1 = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])
    cams = [{"K": K, "dist": np.r_[BROWN5[:4], 0.0], "image_size": SIZE, "R": np.eye(3), "T": np.zeros(3)},
            {"K": K, "dist": np.r_[BROWN5[:4], 0.0], "image_size": SIZE, "R": R1, "T": np.array([-0.1, 0.0, 0.0])}]
    p = _write(tmp_path, "chain.yaml", exports.yaml_text(exports.kalibr_rig_camchain(cams)))
    a, b = E.read_all(p)
    assert a.T_cn_cnm1 is None and (a.name, b.name) == ("cam0", "cam1")
    np.testing.assert_allclose(b.T_cn_cnm1[:3, :3], R1)
    np.testing.assert_allclose(b.T_cn_cnm1[:3, 3], [-0.1, 0.0, 0.0])


@pytest.mark.parametrize("name,text,message", [
    ("x.yaml", "image_width: 640\nimage_width: 641\ncamera_matrix: {rows: 3, cols: 3, data: [1,0,0,0,1,0,0,0,1]}\n"
               "distortion_model: plumb_bob\n", "duplicate key 'image_width'"),
    ("x.yaml", "cam0: {camera_model: omni, intrinsics: [1, 2, 3, 4]}\n", "camsim scores Kalibr's pinhole cameras"),
    ("x.cameramodel", "{'lensmodel': 'LENSMODEL_SPLINED_STEREOGRAPHIC_order=3', 'intrinsics': [], 'imagersize': "
                      "[640, 480]}", "cannot be scored"),
    ("cameras.txt", "1 THIN_PRISM_FISHEYE 640 480 1 1 1 1 1 1 1 1 1 1 1 1\n", "camsim scores SIMPLE_PINHOLE"),
    ("x.yaml", "image_width: 640\nimage_height: 480\ncamera_matrix: {rows: 3, cols: 3, data: [.nan,0,0,0,1,0,0,0,"
               "1]}\ndistortion_model: plumb_bob\ndistortion_coefficients: {rows: 1, cols: 5, data: [0,0,0,0,0]}\n",
     "must be finite"),
    ("x.yaml", "hello: world\n", "not a camera estimate camsim reads"),
    ("x.yaml", "[" * 100 + "]" * 100, "nests deeper"),
    ("x.json", json.dumps({"K": 1, "dist": [], "image_size": [1, 1]}), "x.json"),
])
def test_what_is_not_an_estimate_is_refused_with_the_file_named(tmp_path, name, text, message):
    p = _write(tmp_path, name, text)
    with pytest.raises(ValueError) as info:
        E.read_all(p)
    assert message in str(info.value) and str(p) in str(info.value), str(info.value)


def test_binary_huge_and_missing_files(tmp_path):
    (tmp_path / "b.yml").write_bytes(b"\x00\x01" * 100)
    with pytest.raises(ValueError, match="a binary file"):
        E.read_all(tmp_path / "b.yml")
    with open(tmp_path / "h.yml", "wb") as f:
        f.truncate(E.MAX_BYTES + 1)
    with pytest.raises(ValueError, match="larger than a camera estimate"):
        E.read_all(tmp_path / "h.yml")
    with pytest.raises(ValueError, match="no such file"):
        E.read_all(tmp_path / "none.yml")
