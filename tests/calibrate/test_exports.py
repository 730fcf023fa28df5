"""Exports read back with each consumer's own convention: the projection each tool would compute from the file
(written out here from the tools' documented formulas, not camsim's) against OpenCV's projection of the same
points, to ~1e-6 px. COLMAP: src/colmap/sensor/models.h (centre of the top-left pixel at (0.5, 0.5)); mrcal:
lensmodels.html (LENSMODEL_OPENCV*); Kalibr: RadialTangentialDistortion / EquidistantDistortion."""
from __future__ import annotations

import ast

import cv2
import numpy as np
import pytest
import yaml

from camsim.calibrate import exports
from camsim.calibrate.camera_model import CameraModel

SIZE = (1280, 960)
K = np.array([[1102.5, 0.0, 652.25], [0.0, 1098.0, 471.75], [0.0, 0.0, 1.0]])
BROWN = {"k1k2p1p2": [-0.21, 0.05, 0.0012, -0.0007, 0.0],
         "opencv5": [-0.26637, -0.03859, 0.00178, -0.00028, 0.23839],
         "rational": [0.3, -0.1, 0.001, 0.0005, 0.02, 0.5, -0.05, 0.01]}
KB = [0.0313, -0.0189, 0.0032, -0.0004]   # a fisheye preset's magnitude (T265-like)
TOL_PX = 1e-6


def _points(n=400, seed=0, max_angle_deg=50.0):
    """Random points in front of the camera within a cone (so the Brown polynomial stays monotonic)."""
    rng = np.random.default_rng(seed)
    theta = np.radians(max_angle_deg) * np.sqrt(rng.uniform(0, 1, n))
    phi = rng.uniform(0, 2 * np.pi, n)
    r = rng.uniform(0.3, 5.0, n)
    return np.stack([r * np.sin(theta) * np.cos(phi), r * np.sin(theta) * np.sin(phi), r * np.cos(theta)], 1)


def _opencv(points, dist):
    return cv2.projectPoints(points, np.zeros(3), np.zeros(3), K, np.asarray(dist, float))[0].reshape(-1, 2)


def _opencv_fisheye(points, dist):
    return cv2.fisheye.projectPoints(points.reshape(-1, 1, 3), np.zeros(3), np.zeros(3), K,
                                     np.asarray(dist, float))[0].reshape(-1, 2)


# --- the consumers' formulas, written from their documentation ----------------------------------------------

def _colmap_project(model, params, points):
    """COLMAP's CameraModel::ImgFromCam: u = X/Z, v = Y/Z, distortion per models.h, x = f (u + du) + c."""
    u, v = points[:, 0] / points[:, 2], points[:, 1] / points[:, 2]
    fx, fy, cx, cy = params[:4]
    e = params[4:]
    if model == "OPENCV":
        k1, k2, p1, p2 = e
        u2, uv, v2 = u * u, u * v, v * v
        r2 = u2 + v2
        radial = k1 * r2 + k2 * r2 * r2
        du = u * radial + 2 * p1 * uv + p2 * (r2 + 2 * u2)
        dv = v * radial + 2 * p2 * uv + p1 * (r2 + 2 * v2)
    elif model == "FULL_OPENCV":
        k1, k2, p1, p2, k3, k4, k5, k6 = e
        u2, uv, v2 = u * u, u * v, v * v
        r2 = u2 + v2
        r4, r6 = r2 * r2, r2 * r2 * r2
        radial = (1 + k1 * r2 + k2 * r4 + k3 * r6) / (1 + k4 * r2 + k5 * r4 + k6 * r6)
        du = u * radial + 2 * p1 * uv + p2 * (r2 + 2 * u2) - u
        dv = v * radial + 2 * p2 * uv + p1 * (r2 + 2 * v2) - v
    elif model == "OPENCV_FISHEYE":
        k1, k2, k3, k4 = e
        r = np.sqrt(u * u + v * v)
        theta = np.arctan(r)
        t2 = theta * theta
        thetad = theta * (1 + k1 * t2 + k2 * t2 ** 2 + k3 * t2 ** 3 + k4 * t2 ** 4)
        du, dv = u * thetad / r - u, v * thetad / r - v
    else:
        raise AssertionError(model)
    return np.stack([fx * (u + du) + cx, fy * (v + dv) + cy], 1)


def _mrcal_project(intrinsics, lensmodel, points):
    """mrcal lensmodels.html, LENSMODEL_OPENCV4/5/8/12: OpenCV's model (12: with the thin-prism terms s1 r^2 + s2
    r^4 added to x'', s3 r^2 + s4 r^4 to y''), pixel (0, 0) the top-left pixel's centre."""
    fx, fy, cx, cy, *d = intrinsics
    d = list(d) + [0.0] * (12 - len(d))
    k1, k2, p1, p2, k3, k4, k5, k6, s1, s2, s3, s4 = d
    x, y = points[:, 0] / points[:, 2], points[:, 1] / points[:, 2]
    r2 = x * x + y * y
    radial = (1 + k1 * r2 + k2 * r2 ** 2 + k3 * r2 ** 3) / (1 + k4 * r2 + k5 * r2 ** 2 + k6 * r2 ** 3)
    xd = x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x) + s1 * r2 + s2 * r2 ** 2
    yd = y * radial + 2 * p2 * x * y + p1 * (r2 + 2 * y * y) + s3 * r2 + s4 * r2 ** 2
    return np.stack([fx * xd + cx, fy * yd + cy], 1)


def _kalibr_project(cam, points):
    """Kalibr PinholeProjection with RadialTangentialDistortion or EquidistantDistortion (fu, fv, pu, pv)."""
    fu, fv, pu, pv = cam["intrinsics"]
    x, y = points[:, 0] / points[:, 2], points[:, 1] / points[:, 2]
    if cam["distortion_model"] == "radtan":
        k1, k2, p1, p2 = cam["distortion_coeffs"]
        mx2, my2, mxy = x * x, y * y, x * y
        rho2 = mx2 + my2
        rad = k1 * rho2 + k2 * rho2 * rho2
        xd = x + x * rad + 2 * p1 * mxy + p2 * (rho2 + 2 * mx2)
        yd = y + y * rad + 2 * p2 * mxy + p1 * (rho2 + 2 * my2)
    else:
        k1, k2, k3, k4 = cam["distortion_coeffs"]
        r = np.sqrt(x * x + y * y)
        theta = np.arctan2(r, 1.0)
        t2 = theta * theta
        thetad = theta * (1 + k1 * t2 + k2 * t2 ** 2 + k3 * t2 ** 3 + k4 * t2 ** 4)
        xd, yd = x * thetad / r, y * thetad / r
    return np.stack([fu * xd + pu, fv * yd + pv], 1)


# --- tests ---------------------------------------------------------------------------------------------------

@pytest.mark.parametrize("name", list(BROWN))
def test_colmap_cameras_txt_projects_like_opencv_with_the_half_pixel_shift(name):
    dist = BROWN[name]
    text = exports.colmap_cameras_txt(K, dist, SIZE)
    (model, w, h, params), = exports.read_colmap_cameras_txt(text).values()
    assert (w, h) == SIZE and model == ("OPENCV" if name == "k1k2p1p2" else "FULL_OPENCV")
    pts = _points()
    colmap_px = _colmap_project(model, params, pts)
    # COLMAP's (0.5, 0.5) is OpenCV's (0, 0): the same image point is 0.5 px further in COLMAP's numbers.
    np.testing.assert_allclose(colmap_px - 0.5, _opencv(pts, dist), atol=TOL_PX, rtol=0)


def test_colmap_fisheye_projects_like_cv2_fisheye():
    (model, _, _, params), = exports.read_colmap_cameras_txt(exports.colmap_cameras_txt(K, KB, SIZE, True)).values()
    assert model == "OPENCV_FISHEYE"
    pts = _points(max_angle_deg=85.0)
    np.testing.assert_allclose(_colmap_project(model, params, pts) - 0.5, _opencv_fisheye(pts, KB), atol=TOL_PX,
                               rtol=0)


@pytest.mark.parametrize("name", list(BROWN))
def test_mrcal_cameramodel_reads_as_a_python_literal_and_projects_like_opencv(name):
    dist = BROWN[name]
    text = exports.mrcal_text(exports.mrcal_cameramodel(K, dist, SIZE))
    m = ast.literal_eval("\n".join(line for line in text.splitlines() if not line.startswith("#")))
    assert m["lensmodel"] == {"k1k2p1p2": "LENSMODEL_OPENCV4", "opencv5": "LENSMODEL_OPENCV5",
                              "rational": "LENSMODEL_OPENCV8"}[name]
    assert m["imagersize"] == list(SIZE) and m["extrinsics"] == [0.0] * 6
    assert len(m["intrinsics"]) == 4 + int(m["lensmodel"][-1])
    pts = _points()
    np.testing.assert_allclose(_mrcal_project(m["intrinsics"], m["lensmodel"], pts), _opencv(pts, dist),
                               atol=TOL_PX, rtol=0)


def test_thin_prism_goes_to_mrcal_opencv12_and_is_refused_where_a_format_has_no_such_terms():
    dist = BROWN["rational"] + [0.002, -0.0004, -0.0015, 0.0003]  # OpenCV's 12: ..., s1, s2, s3, s4
    m = ast.literal_eval("\n".join(line for line in exports.mrcal_text(exports.mrcal_cameramodel(K, dist, SIZE))
                                   .splitlines() if not line.startswith("#")))
    assert m["lensmodel"] == "LENSMODEL_OPENCV12" and len(m["intrinsics"]) == 16
    pts = _points()
    np.testing.assert_allclose(_mrcal_project(m["intrinsics"], m["lensmodel"], pts), _opencv(pts, dist),
                               atol=TOL_PX, rtol=0)
    for write in (exports.ros_camera_info, exports.colmap_camera, exports.kalibr_camchain):
        with pytest.raises(exports.Unrepresentable, match="thin-prism"):
            write(K, dist, SIZE)
    # Thin-prism terms at zero are the rational model: written as such.
    assert exports.ros_camera_info(K, BROWN["rational"] + [0.0] * 4, SIZE)["distortion_model"] == "rational_polynomial"


def _rig_camera(name, R, T, dist=None, f=1100.0):
    return {"name": name, "K": np.array([[f, 0, 640.5], [0, f * 1.001, 479.0], [0, 0, 1]]),
            "dist": [-0.12, 0.05, 0.0004, -0.0002] if dist is None else dist, "image_size": SIZE,
            "R": np.asarray(R, float), "T": np.asarray(T, float)}


def test_kalibr_rig_camchain_chains_each_camera_to_the_one_before():
    rng = np.random.default_rng(3)
    cams = [_rig_camera("a", np.eye(3), np.zeros(3))] + [
        _rig_camera(n, cv2.Rodrigues(rng.normal(0, 0.05, 3))[0], rng.normal(0, 0.1, 3)) for n in ("b", "c")]
    chain = yaml.safe_load(exports.yaml_text(exports.kalibr_rig_camchain(cams)))
    assert list(chain) == ["cam0", "cam1", "cam2"] and "T_cn_cnm1" not in chain["cam0"]
    X0 = rng.normal(0, 1, (20, 3)) + [0, 0, 3]                       # points in camera 0's frame
    frames = [X0 @ c["R"].T + c["T"] for c in cams]                  # the same points in each camera's frame
    for n in (1, 2):
        T = np.array(chain[f"cam{n}"]["T_cn_cnm1"])
        assert T.shape == (4, 4) and T[3].tolist() == [0, 0, 0, 1]
        np.testing.assert_allclose(np.c_[frames[n - 1], np.ones(20)] @ T.T, np.c_[frames[n], np.ones(20)],
                                   atol=1e-12)
        assert chain[f"cam{n}"]["rostopic"] == f"/cam{n}/image_raw"


@pytest.mark.parametrize("side", [1.0, -1.0])
def test_ros_stereo_pair_puts_tx_minus_f_b_on_the_right_camera(side):
    """b 0.12 m to the right (side 1) or left (-1) of a, turned 2 deg: the right camera's P has Tx = -fx' B and
    a point seen by both lands on one rectified row with disparity fx' B / Z (Z in the left's rectified frame)."""
    B = 0.12
    R = cv2.Rodrigues(np.array([0.002, np.radians(2.0), -0.001]))[0]
    a = _rig_camera("a", np.eye(3), np.zeros(3))
    b = _rig_camera("b", R, -R @ [side * B, 0.003, -0.002], dist=[-0.1, 0.04, 0.0, 0.0], f=1090.0)
    pair = exports.ros_stereo_camera_info(a, b, SIZE)
    assert [pair["left"][0], pair["right"][0]] == (["a", "b"] if side > 0 else ["b", "a"])
    P = {k: np.array(v[1]["projection_matrix"]["data"]).reshape(3, 4) for k, v in pair.items()}
    Rr = {k: np.array(v[1]["rectification_matrix"]["data"]).reshape(3, 3) for k, v in pair.items()}
    baseline = float(np.linalg.norm([B, 0.003, -0.002]))
    assert P["left"][0, 3] == 0 and P["right"][0, 3] == pytest.approx(-P["right"][0, 0] * baseline, rel=1e-12)
    assert P["right"][1, 3] == 0 and np.allclose(P["left"][:, :3], P["right"][:, :3])
    cams = {"left": pair["left"][0], "right": pair["right"][0]}
    by_name = {"a": a, "b": b}
    X = np.random.default_rng(4).uniform([-0.3, -0.2, 1.5], [0.3, 0.2, 3.0], (30, 3))  # camera a's frame
    rect = {}
    for k, name in cams.items():
        c = by_name[name]
        uv = cv2.projectPoints(X @ c["R"].T + c["T"], np.zeros(3), np.zeros(3), c["K"], np.asarray(c["dist"]))[0]
        rect[k] = cv2.undistortPoints(uv, c["K"], np.asarray(c["dist"]), R=Rr[k], P=P[k]).reshape(-1, 2)
    left = by_name[cams["left"]]
    Z = ((X @ left["R"].T + left["T"]) @ Rr["left"].T)[:, 2]
    np.testing.assert_allclose(rect["left"][:, 1], rect["right"][:, 1], atol=1e-6)
    np.testing.assert_allclose(rect["left"][:, 0] - rect["right"][:, 0], P["left"][0, 0] * baseline / Z, rtol=1e-7)


def test_ros_stereo_refuses_a_vertical_pair():
    a = _rig_camera("a", np.eye(3), np.zeros(3))
    b = _rig_camera("b", np.eye(3), [0.0, -0.1, 0.0])
    with pytest.raises(exports.Unrepresentable, match="vertical"):
        exports.ros_stereo_camera_info(a, b, SIZE)


def test_mrcal_and_kalibr_refuse_what_they_cannot_hold():
    with pytest.raises(exports.Unrepresentable):
        exports.mrcal_cameramodel(K, KB, SIZE, fisheye=True)
    with pytest.raises(exports.Unrepresentable):
        exports.kalibr_camchain(K, BROWN["opencv5"], SIZE)


@pytest.mark.parametrize("fisheye", [False, True])
def test_kalibr_camchain_projects_like_opencv(fisheye):
    dist = KB if fisheye else BROWN["k1k2p1p2"][:4]
    cam = yaml.safe_load(yaml.safe_dump(exports.kalibr_camchain(K, dist, SIZE, fisheye)))["cam0"]
    assert cam["camera_model"] == "pinhole" and cam["resolution"] == list(SIZE)
    pts = _points(max_angle_deg=85.0 if fisheye else 50.0)
    expect = _opencv_fisheye(pts, dist) if fisheye else _opencv(pts, dist)
    np.testing.assert_allclose(_kalibr_project(cam, pts), expect, atol=TOL_PX, rtol=0)


@pytest.mark.parametrize("name", ["opencv5", "rational", "fisheye"])
def test_ros_camera_info_reads_back_into_opencv(name):
    fisheye = name == "fisheye"
    dist = KB if fisheye else BROWN[name]
    info = yaml.safe_load(yaml.safe_dump(exports.ros_camera_info(K, dist, SIZE, fisheye=fisheye), sort_keys=False))
    assert info["distortion_model"] == {"opencv5": "plumb_bob", "rational": "rational_polynomial",
                                        "fisheye": "equidistant"}[name]
    Kr = np.array(info["camera_matrix"]["data"]).reshape(3, 3)
    D = np.array(info["distortion_coefficients"]["data"])
    np.testing.assert_array_equal(Kr, K)
    np.testing.assert_array_equal(np.array(info["projection_matrix"]["data"]).reshape(3, 4)[:, :3], K)
    pts = _points()
    got = _opencv_fisheye(pts, D) if fisheye else _opencv(pts, D)
    np.testing.assert_allclose(got, _opencv_fisheye(pts, dist) if fisheye else _opencv(pts, dist), atol=0, rtol=0)


def test_ros_yaml_file_reads_back_to_the_camera_info(tmp_path):
    model = CameraModel(SIZE, K, BROWN["opencv5"])
    exports.write_ros_yaml(tmp_path / "camera_ros.yaml", model, "cam")
    assert yaml.safe_load((tmp_path / "camera_ros.yaml").read_text()) == \
        exports.ros_camera_info(K, BROWN["opencv5"], SIZE, "cam")


def test_write_camera_exports_writes_what_fits_and_says_why_not(tmp_path):
    model = CameraModel(SIZE, K, BROWN["opencv5"])
    out = exports.write_camera_exports(tmp_path, model)
    assert set(out["files"]) == {"camera_ros.yaml", "cameras.txt", "camera.cameramodel"}
    assert "radtan" in out["skipped"]["camchain.yaml"]
    fish = exports.write_camera_exports(tmp_path / "f", CameraModel(SIZE, K, KB, distortion_model="kannala_brandt"))
    assert set(fish["files"]) == {"camera_ros.yaml", "cameras.txt", "camchain.yaml"}
    assert "Kannala" in fish["skipped"]["camera.cameramodel"]


def test_corners_json_and_csv_round_trip(tmp_path):
    obj = np.c_[np.random.default_rng(1).uniform(0, 0.2, (12, 2)), np.zeros(12)]
    truth = [np.random.default_rng(2).uniform(-50, 700, (12, 2)), np.full((12, 2), np.nan)]
    truth[1][3] = (10.0, 20.0)
    det = [(np.array([1, 4, 7]), truth[0][[1, 4, 7]] + 0.01), None]
    rec = exports.corner_records(["a", "b"], det, truth, obj, (640, 480), grid=(4, 3))
    files = exports.write_corners(tmp_path, rec)
    import csv
    import json

    back = json.loads(files["corners.json"].read_text())
    inside = [i for i, (u, v) in enumerate(truth[0]) if -0.5 <= u <= 639.5 and -0.5 <= v <= 479.5]
    assert back["views"][0]["true"]["ids"] == inside
    assert back["views"][1]["true"]["ids"] == [3] and back["views"][1]["detected"] is None
    cells = np.array(back["coverage"]["cells"])
    assert cells.shape == (3, 4) and back["coverage"]["fraction"] == cells.mean()
    rows = list(csv.DictReader(files["corners.csv"].open()))
    a4 = next(r for r in rows if r["view"] == "a" and r["id"] == "4")
    assert float(a4["u_detected_px"]) == det[0][1][1, 0] and float(a4["X_m"]) == obj[4, 0]
    assert (a4["u_true_px"] == "") == (4 not in inside)
