"""A Kannala-Brandt fisheye in camera.json: the file holds distortion_model kannala_brandt with [k1, k2, k3, k4]
(a file without the key is Brown-Conrady), the reader and the schema check the length, the truth of a fisheye run
projects like cv2.fisheye.projectPoints, the comparison is coefficient by coefficient for like models and by K and
the projection for unlike ones, auto brings in the fisheye model on wide-angle corners only, and a CI-size
checkerboard run with calibration.model fisheye recovers every intrinsic within 4 of camsim's own std."""
from __future__ import annotations

import copy
import json
import math
import re

import cv2
import numpy as np
import pytest
import yaml

from camsim import assemble, config
from camsim.calibrate import compare, covariance, exports, models
from camsim.calibrate.camera_model import CameraModel, View, json_schema
from camsim.calibrate.geometric import calibrate_points
from camsim.optics import lens as L
from camsim.optics import projection
from camsim.optics.boards import object_points
from conftest import write_config

TUM = L.FISHEYE_PRESETS["tum_vi_cam0"]["kb"]
KB = (0.02, -0.01, 0.002, -0.0003)
K = np.array([[150.0, 0, 319.5], [0, 150.0, 239.5], [0, 0, 1]])
SIZE = (640, 480)
BOARD = object_points((9, 6), 0.04)
# Off-axis angles (deg) of the board centres at 0.22 m, seed 1: corners to 72 degrees (cv2.fisheye.calibrate's
# initialisation fails or diverges on many view sets that reach as far; this one it fits).
WIDE = (10, 20, 30, 35, 25, 35, 15, 30)
RUN = {"name": "fisheye_truth_ci", "seed": 7,
       "camera": {"resolution": [320, 240], "pixel_pitch_um": 7.5, "focal_length_mm": 1.0, "f_number": 8,
                  "focus_distance_m": 0.25, "distortion": "tum_vi_cam0"},
       "sensor": {"exposure_time_s": 0.01},
       "targets": [{"type": "checkerboard", "inner_corners": [9, 6], "square_mm": 25}],
       "views": {"generate": {"count": 8, "distance_m": [0.17, 0.26], "coverage": True}},
       "render": {"spp": 8}, "output": {"dng": False}, "calibration": {"model": "fisheye"}}


def _fisheye_model(views=()) -> CameraModel:
    return CameraModel(SIZE, K, KB, list(views), distortion_model="kannala_brandt")


def _cv2_fisheye(points_cam, K_, kb):
    return cv2.fisheye.projectPoints(np.asarray(points_cam, np.float64).reshape(-1, 1, 3), np.zeros(3), np.zeros(3),
                                     K_, np.asarray(kb, np.float64))[0].reshape(-1, 2)


def _facing(direction, distance_m, tilt_rad=0.0, roll_rad=0.0):
    """(R, t) of the board (world = board frame) with its centre at ``distance_m`` along the camera-frame
    ``direction``, its normal along that ray turned by ``tilt_rad`` about the board's x axis, rolled by ``roll_rad``."""
    z = np.asarray(direction, float) / np.linalg.norm(direction)
    x = np.cross([0.0, 1.0, 0.0], z)
    x /= np.linalg.norm(x)
    R = np.c_[x, np.cross(z, x), z] @ cv2.Rodrigues(np.array([tilt_rad, 0.0, roll_rad]))[0]
    centre = BOARD.mean(axis=0)
    return R, z * distance_m - R @ centre


def _views(off_axis_deg, seed=0, noise_px=0.05, distance_m=0.3):
    """Board corners projected by cv2.fisheye (K, KB) with Gaussian noise, one view per off-axis angle."""
    rng = np.random.default_rng(seed)
    out = []
    for k, a in enumerate(np.radians(off_axis_deg)):
        phi = 2 * math.pi * k / len(off_axis_deg) + 0.3
        R, t = _facing([math.sin(a) * math.cos(phi), math.sin(a) * math.sin(phi), math.cos(a)], distance_m,
                       rng.uniform(-0.4, 0.4), rng.uniform(-0.3, 0.3))
        uv = _cv2_fisheye(BOARD @ R.T + t, K, KB)
        assert np.all((uv > 0) & (uv < np.array(SIZE) - 1)), (a, uv.min(0), uv.max(0))
        out.append((R, t, uv + rng.normal(0, noise_px, uv.shape)))
    return out


def test_camera_json_round_trips_both_models(tmp_path):
    views = [View("a", *_facing([0.1, 0.0, 1.0], 0.4))]
    fish = _fisheye_model(views)
    fish.write_json(tmp_path / "fish.json")
    back = CameraModel.read_json(tmp_path / "fish.json")
    assert back.distortion_model == "kannala_brandt" and back.fisheye
    assert np.array_equal(back.dist, KB) and np.array_equal(back.K, K) and np.array_equal(back.views[0].R, views[0].R)
    back.write_json(tmp_path / "again.json")
    assert (tmp_path / "again.json").read_bytes() == (tmp_path / "fish.json").read_bytes()
    brown = CameraModel(SIZE, K, [-0.1, 0.01, 0.001, -0.002, 0.0], views)
    brown.write_json(tmp_path / "brown.json")
    data = json.loads((tmp_path / "brown.json").read_text())
    assert "distortion_model" not in data   # a Brown-Conrady file is what it was before the key
    assert CameraModel.read_json(tmp_path / "brown.json").distortion_model == "brown_conrady"
    assert CameraModel.from_dict({**data, "distortion_model": "brown_conrady"}).dist.shape == (5,)


def test_reader_and_schema_check_the_coefficients_per_model():
    jsonschema = pytest.importorskip("jsonschema")
    validator = jsonschema.Draft202012Validator(json_schema())
    fish = json.loads(json.dumps(_fisheye_model().to_dict()))
    brown = {**fish, "dist": [0.1, 0.0, 0.0, 0.0, 0.0]}
    del brown["distortion_model"]
    assert not list(validator.iter_errors(fish)) and not list(validator.iter_errors(brown))
    broken = {"fisheye with 5": ({**fish, "dist": [0.1, 0.0, 0.0, 0.0, 0.0]}, "dist [k1, k2, k3, k4] (kannala_brandt)"),
              "brown with 4": ({**brown, "dist": KB}, "dist [k1, k2, p1, p2, k3] (brown_conrady)"),
              "unknown model": ({**fish, "distortion_model": "equidistant"}, "distortion_model must be one of")}
    for name, (d, words) in broken.items():
        assert list(validator.iter_errors(d)), name
        with pytest.raises(ValueError, match=re.escape(words)):
            CameraModel.from_dict(copy.deepcopy(d))


def test_a_fisheye_runs_truth_projects_like_cv2_fisheye():
    cfg = config.parse(copy.deepcopy(RUN))
    asm = assemble.assemble(cfg)
    truth = asm.truth
    assert truth.distortion_model == "kannala_brandt" and np.array_equal(truth.dist, TUM)
    assert truth.fov_deg["diagonal"] == pytest.approx(2 * math.degrees(L.kb_theta(
        math.hypot(320, 240) / 2 / truth.K[0, 0], TUM)), rel=1e-12)
    pts = BOARD * (25 / 40)
    for k, v in enumerate(truth.views):
        rvec = cv2.Rodrigues(v.R)[0]
        theirs = cv2.fisheye.projectPoints(pts.reshape(-1, 1, 3), rvec, v.t, truth.K, truth.dist)[0].reshape(-1, 2)
        np.testing.assert_allclose(truth.project(pts, k), theirs, atol=1e-9, rtol=0)
        np.testing.assert_allclose(projection.project_lens(asm.lens, v.R, v.t, pts)[0], theirs, atol=1e-9, rtol=0)
    rays = np.c_[np.random.default_rng(1).uniform(-2, 2, (200, 2)), np.ones(200)]
    np.testing.assert_allclose(truth.project_camera(rays), _cv2_fisheye(rays, truth.K, TUM), atol=1e-9, rtol=0)
    # a ray (x, y, 1) exists below 90 degrees off axis, not past it
    td = L.kb_theta_d(np.radians([80.0, 95.0]), TUM)
    xy = truth.unproject(np.c_[truth.K[0, 2] + truth.K[0, 0] * td, [truth.K[1, 2]] * 2])
    assert math.degrees(math.atan(xy[0, 0])) == pytest.approx(80.0, abs=1e-9) and np.isnan(xy[1]).all()


def test_fisheye_covariance_jacobian_is_the_projection_derivative():
    """The Jacobian camsim's covariance uses for k1..k4 (cv2.fisheye's, rearranged) against central differences."""
    R, t = _facing([0.3, 0.2, 1.0], 0.3, 0.2)
    rvec = cv2.Rodrigues(R)[0].reshape(3)
    spec = models.get("fisheye")
    free = covariance.free_intrinsics(spec, set(), False)
    assert free == ["fx", "fy", "cx", "cy", "k1", "k2", "k3", "k4"]
    _, J = covariance.residual_jacobian(spec, K, np.array(KB), rvec[None], t[None], [BOARD], [np.zeros((54, 2))],
                                        free)
    theta = np.r_[K[0, 0], K[1, 1], K[0, 2], K[1, 2], KB, rvec, t]

    def uv(p):
        K_ = np.array([[p[0], 0, p[2]], [0, p[1], p[3]], [0, 0, 1]])
        return _cv2_fisheye(BOARD @ cv2.Rodrigues(p[8:11])[0].T + p[11:], K_, p[4:8]).reshape(-1)

    for j in range(len(theta)):
        h = 1e-6 * max(1.0, abs(theta[j]))
        a, b = theta.copy(), theta.copy()
        a[j] += h
        b[j] -= h
        np.testing.assert_allclose(J[:, j], (uv(a) - uv(b)) / (2 * h), atol=1e-5 * max(1, np.abs(J[:, j]).max()))


def test_compare_by_coefficient_for_like_models_and_by_projection_for_unlike():
    data = _views(WIDE, seed=1, distance_m=0.22)
    names = [f"v{k}" for k in range(len(data))]
    truth = _fisheye_model([View(n, R, t) for n, (R, t, _) in zip(names, data)])
    obj = [BOARD] * len(data)
    fish = calibrate_points(obj, [uv for *_, uv in data], SIZE, names=names, model="fisheye")
    rows = {r.parameter: r for r in compare.compare(fish, truth)}
    for i, n in enumerate(("k1", "k2", "k3", "k4")):
        assert rows[n].truth == KB[i] and rows[n].estimate == fish.coefficients[i]
        assert rows[n].std == fish.std[n] > 0 and abs(rows[n].error_over_std) < 4, rows[n]
    assert compare.comparison_note(fish, truth) is None
    assert compare.projection_rms(truth, truth) == 0.0
    assert compare.projection_rms(fish, truth) < 2.0   # rays to 90 degrees, corners to 72: it extrapolates
    # a Brown-Conrady fit of narrower views (to 35 degrees; it diverges on these) against the fisheye truth
    narrow = _views([0, 8, 12, 10, 5, 14], seed=3, distance_m=0.6)
    brown = calibrate_points([BOARD] * len(narrow), [uv for *_, uv in narrow], SIZE, names=names[:len(narrow)],
                             model="k1k2p1p2k3")
    truth = _fisheye_model([View(n, R, t) for n, (R, t, _) in zip(names, narrow)])
    rows = [r.parameter for r in compare.compare(brown, truth)]
    assert rows[:4] == ["fx", "fy", "cx", "cy"] and not {"k1", "p1", "k4"} & set(rows)
    assert "not comparable" in compare.comparison_note(brown, truth)
    assert np.isfinite(compare.projection_rms(brown, truth))
    # and the reverse: a fisheye estimate against a Brown-Conrady truth
    brown_truth = brown.to_camera_model()
    assert [r.parameter for r in compare.compare(fish, brown_truth)][:5] == ["fx", "fy", "cx", "cy",
                                                                            "rotation error mean (6 views)"]
    assert np.isfinite(compare.projection_rms(fish, brown_truth))


def test_auto_brings_in_the_fisheye_model_on_wide_angle_corners_only():
    wide = _views(WIDE, seed=1, distance_m=0.22)
    fit = calibrate_points([BOARD] * len(wide), [uv for *_, uv in wide], SIZE, model="auto")
    assert "fisheye" in [c["model"] for c in fit.selection] and fit.model == "fisheye"
    # narrow: every corner within 35 degrees of the axis
    narrow = _views([0, 8, 12, 10, 5, 14], seed=3, distance_m=0.6)
    fit = calibrate_points([BOARD] * len(narrow), [uv for *_, uv in narrow], SIZE, model="auto")
    assert "fisheye" not in [c["model"] for c in fit.selection]


def test_exports_take_the_fisheye_from_camera_json(tmp_path):
    out = exports.write_camera_exports(tmp_path, _fisheye_model())
    cam = yaml.safe_load((tmp_path / "camchain.yaml").read_text())["cam0"]
    assert cam["distortion_model"] == "equidistant" and cam["distortion_coeffs"] == list(KB)
    (_, (name, *_)), = exports.read_colmap_cameras_txt((tmp_path / "cameras.txt").read_text()).items()
    assert name == "OPENCV_FISHEYE" and "camera.cameramodel" in out["skipped"]
    assert yaml.safe_load((tmp_path / "camera_ros.yaml").read_text())["distortion_model"] == "equidistant"


def test_fisheye_checkerboard_run_recovers_every_intrinsic_within_4_std(tmp_path):
    """The errors from the files (calibration/camera.json minus truth/camera.json, both kannala_brandt) over
    geometric.json's std (camsim's covariance), not from calibrate.compare's rows."""
    from camsim.cli import main

    out = tmp_path / "run"
    assert main(["run", str(write_config(tmp_path / "c.yaml", RUN)), "--out", str(out), "--quiet",
                 "--no-cache"]) == 0
    truth = CameraModel.read_json(out / "truth" / "camera.json")
    est = CameraModel.read_json(out / "calibration" / "camera.json")
    assert truth.distortion_model == est.distortion_model == "kannala_brandt"
    geo = json.loads((out / "calibration" / "geometric.json").read_text())
    names = ("fx", "fy", "cx", "cy", "k1", "k2", "k3", "k4")
    error = np.r_[np.diag(est.K)[:2] - np.diag(truth.K)[:2], est.K[:2, 2] - truth.K[:2, 2], est.dist - truth.dist]
    std = np.array([geo["std"][n] for n in names])
    assert np.all(std > 0) and np.all(np.abs(error) < 4 * std), dict(zip(names, error / std))
    rows = {r["parameter"]: r for r in geo["comparison"]}
    for n, e in zip(names, error):
        assert rows[n]["error"] == pytest.approx(e, rel=1e-12, abs=1e-15), rows[n]
    fs = cv2.FileStorage(str(out / "truth" / "camera.yml"), cv2.FILE_STORAGE_READ)
    try:
        assert fs.getNode("fisheye_model").real() == 1
        np.testing.assert_array_equal(fs.getNode("distortion_coefficients").mat().reshape(-1), truth.dist)
    finally:
        fs.release()
    assert yaml.safe_load((out / "calibration" / "camchain.yaml").read_text())["cam0"]["distortion_model"] == \
        "equidistant"
