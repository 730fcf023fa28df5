"""Stereo rigs (config ``rig:``, camsim.rig, calibrate.stereo): the joint solve's Jacobian against finite
differences, its predicted std against a Monte Carlo over noisy corners, a rendered rig against the truth, and
bad rig blocks.

The Monte Carlo projects a known rig's board corners with OpenCV's camera model, adds Gaussian noise of 0.1 px and
solves TRIALS times; the errors over the predicted std must fall within 1, 2, 3 std as often as a normal
variable's (68.3, 95.4, 99.7 %), within four binomial standard errors of the pooled count.
"""
from __future__ import annotations

import json
import math
import re

import cv2
import numpy as np
import pytest
import yaml

from camsim.calibrate import stereo
from camsim.cli import main
from camsim.optics import poses
from conftest import ROOT, refused, write_config
from stereo_support import central_differences, rig_views

OBJ = np.array([[i * 0.025, j * 0.025, 0.0] for j in range(6) for i in range(9)])
KA = np.array([[1070.0, 0, 322], [0, 1068, 238], [0, 0, 1]])
DA = np.array([-0.1, 0.05, 0.0, 0.0, 0.0])
KB = np.array([[1095.0, 0, 318], [0, 1096, 243], [0, 0, 1]])
DB = np.array([-0.08, 0.03, 0.0, 0.0, 0.0])
RIG_R, RIG_T = poses.yaw_pitch_roll([0.08, 0.0, 0.0], [-3.0, 0.5, 0.2])
TRIALS = 40


def _project(K, d, R, t):
    return cv2.projectPoints(OBJ, cv2.Rodrigues(R)[0], t, K, d)[0].reshape(-1, 2)


def _corners(rng, views, sigma=0.1):
    ca = [_project(KA, DA, R, t) + rng.normal(0, sigma, (len(OBJ), 2)) for R, t in views]
    cb = [_project(KB, DB, RIG_R @ R, RIG_R @ t + RIG_T) + rng.normal(0, sigma, (len(OBJ), 2)) for R, t in views]
    return ca, cb


def test_joint_jacobian_matches_finite_differences():
    rng = np.random.default_rng(3)
    views = rig_views(rng, 3)
    ca, cb = _corners(rng, views)
    layout = stereo._Layout((DA, DB), (np.flatnonzero(DA), np.flatnonzero(DB)))
    theta = [np.array([KA[0, 0], KA[1, 1], KA[0, 2], KA[1, 2]]), DA[:2], np.array([KB[0, 0], KB[1, 1], KB[0, 2],
             KB[1, 2]]), DB[:2], cv2.Rodrigues(RIG_R)[0].ravel(), RIG_T]
    theta += [np.r_[cv2.Rodrigues(R)[0].ravel(), t] for R, t in views]
    theta = np.concatenate(theta)
    args = (layout, [[(0, OBJ, a), (1, OBJ, b)] for a, b in zip(ca, cb)])
    _, J = stereo._residuals_and_jacobian(theta, *args)
    fd = central_differences(lambda x: stereo.residuals(x, *args), theta)
    scale = np.abs(fd).max(axis=0)
    assert np.max(np.abs(J - fd) / scale) < 1e-5


def test_extrinsic_std_matches_monte_carlo():
    rng = np.random.default_rng(11)
    views = rig_views(rng)
    truth = np.r_[cv2.Rodrigues(RIG_R)[0].ravel(), RIG_T]
    z, baseline_z = [], []
    for _ in range(TRIALS):
        ca, cb = _corners(rng, views)
        # Each camera's own calibration is the start; here the truth, a little off.
        res = stereo.stereo_calibrate(OBJ, ca, cb, KA * [[1.002, 1, 1], [1, 0.998, 1], [1, 1, 1]], DA, KB, DB,
                                      (640, 480))
        z.append((np.r_[res.rvec, res.T] - truth) / np.r_[res.std_rvec, res.std_T])
        baseline_z.append((res.baseline_m - np.linalg.norm(RIG_T)) / res.std_baseline_m)
    z = np.abs(np.concatenate(z + [np.array(baseline_z)]))
    n = z.size
    for k, p in ((1, 0.6827), (2, 0.9545), (3, 0.9973)):
        frac = float(np.mean(z <= k))
        se = math.sqrt(p * (1 - p) / TRIALS)  # per trial the 7 errors are correlated: count trials, not errors
        print(f"\n within {k} std: {100 * frac:.1f} % of {n} (expected {100 * p:.1f} +- {100 * se:.1f} %)")
        assert abs(frac - p) < 4 * se + 1e-9


def _rig_config(tmp_path, **changes):
    cfg = yaml.safe_load((ROOT / "scenes" / "stereo_rig.yaml").read_text())
    cfg["camera"]["resolution"], cfg["camera"]["pixel_pitch_um"] = [640, 480], 7.5   # same field of view
    cfg["sensor"]["exposure_time_s"] /= 4
    cfg["views"]["generate"]["count"] = 8
    cfg["render"]["spp"] = 8
    cfg["output"] = {"dng": False}
    for dotted, value in changes.items():
        node = cfg
        *head, last = dotted.split(".")
        for key in head:
            node = node[int(key)] if key.isdigit() else node[key]
        node[last] = value
    return write_config(tmp_path / "rig.yaml", cfg)


def test_rendered_rig_recovers_the_extrinsics(tmp_path, capsys):
    out = tmp_path / "rig"
    assert main(["run", str(_rig_config(tmp_path)), "--out", str(out), "--quiet"]) == 0, capsys.readouterr().err
    text = capsys.readouterr()
    assert "board" not in text.err, text.err  # the generated views show the whole board to both cameras
    for name in ("left/calibration/camera.json", "right/calibration/camera.json", "rig.json", "summary.txt",
                 "left/truth/camera.json"):
        assert (out / name).is_file(), name
    pair = json.loads((out / "rig.json").read_text())["pairs"]["right"]
    # The truth from the config, independently: 100 mm along x, turned -4 deg about y.
    yaw = math.radians(-4.0)
    c2w = np.array([[math.cos(yaw), 0, math.sin(yaw)], [0, 1, 0], [-math.sin(yaw), 0, math.cos(yaw)]])
    np.testing.assert_allclose(pair["truth"]["T_m"], -c2w.T @ [0.1, 0, 0], atol=1e-12)
    np.testing.assert_allclose(pair["truth"]["rvec_rad"], [0, -yaw, 0], atol=1e-12)  # R = c2w^T
    est, std = pair["estimate"], pair["std"]
    z = np.r_[(np.subtract(est["rvec_rad"], pair["truth"]["rvec_rad"])) / std["rvec_rad"],
              (np.subtract(est["T_m"], pair["truth"]["T_m"])) / std["T_m"],
              (est["baseline_m"] - 0.1) / std["baseline_m"]]
    print(f"\n rig: baseline {est['baseline_m'] * 1e3:.3f} mm +- {std['baseline_m'] * 1e3:.3f}, errors / std "
          f"{np.round(z, 2).tolist()}, rectification {pair['rectification']}")
    assert len(pair["views"]) == 8 and np.all(np.abs(z) < 4)
    rect = pair["rectification"]
    # Rows agree to the corners' noise; depth from disparity within 4 x what noise and the baseline's std allow.
    assert rect["rectified_row_rms_px"] < 4 * math.sqrt(2) * pair["rms_px"]
    allowed = math.hypot(rect["depth_rel_error_expected_rms"], std["baseline_m"] / 0.1)
    assert rect["depth_rel_error_rms"] < 4 * allowed
    # The rig in the formats that hold more than one camera. Kalibr's chain: cam1's T_cn_cnm1 takes camera a's
    # coordinates to b's, the truth's from the config (as above), the estimate's from rig.json.
    for folder, R, T in (("truth", c2w.T, -c2w.T @ [0.1, 0, 0]),
                         ("calibration", cv2.Rodrigues(np.array(est["rvec_rad"]))[0], est["T_m"])):
        chain = yaml.safe_load((out / folder / "camchain.yaml").read_text())
        assert list(chain) == ["cam0", "cam1"]
        T_cn = np.array(chain["cam1"]["T_cn_cnm1"])
        np.testing.assert_allclose(T_cn[:3, :3], R, atol=1e-12)
        np.testing.assert_allclose(T_cn[:3, 3], T, atol=1e-12)
        # ROS's stereo pair: the right camera's Tx = -fx' B (B: the pair's baseline), the left's 0.
        pair_dir = out / folder / "ros_stereo_left_right"
        P = {side: np.array(yaml.safe_load((pair_dir / f"{side}.yaml").read_text())["projection_matrix"]["data"])
             .reshape(3, 4) for side in ("left", "right")}
        assert P["left"][0, 3] == 0
        assert P["right"][0, 3] == pytest.approx(-P["right"][0, 0] * np.linalg.norm(T), rel=1e-9)
    assert "rig files: calibration/camchain.yaml" in (out / "summary.txt").read_text()
    # The render time with its throughput, over both cameras (8 views of 640 x 480 pixels at 8 spp each), on the
    # terminal only: summary.txt keeps the same bytes.
    m = re.search(r"time: render [0-9.]+ s at [0-9.e+]+ Mrays/s \(([0-9.e+]+) M camera rays\) for the 2 cameras",
                  text.out)
    assert m and float(m.group(1)) * 1e6 == pytest.approx(2 * 8 * 640 * 480 * 8, rel=5e-4), text.out
    assert "time:" not in (out / "summary.txt").read_text()


@pytest.mark.parametrize("changes, words", [
    ({"rig.cameras.1.name": "left"}, ["rig.cameras[1].name", "used twice"]),
    ({"rig.cameras.0.position_m": [0.01, 0, 0]}, ["rig.cameras[0]", "must be 0"]),
    ({"rig.cameras.1.camera": {"focal_length_mm": -8}}, ["rig.cameras[1].camera.focal_length_mm"]),
    ({"rig.cameras.1.camera": {"zoom": 2}}, ["rig.cameras[1].camera.zoom"]),
    ({"rig.cameras": [{"name": "solo"}]}, ["rig.cameras", "at least 2"]),
])
def test_bad_rig_block(tmp_path, capsys, changes, words):
    config = _rig_config(tmp_path, **changes)
    line = refused(["run", str(config), "--out", str(tmp_path / "o")], capsys)
    assert all(w in line for w in words), line
    assert not (tmp_path / "o").exists()
