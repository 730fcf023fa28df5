"""``calibration.model: auto_pinhole`` (geometric.choose_model) on random cameras with small tangential and higher-order
terms, the board seen only near the image centre (0.6-1 m, 20 views): where BIC's choice leaves the principal
point or focal length biased beyond 3 std (``auto``), auto_pinhole keeps p1, p2 and stays honest.

Cameras as the docstring of choose_model measures them: fx 900-1400 px (fy within 0.2 %), the principal point
within 15 px of the centre, k1 -0.35..0.05, k2 -0.05..0.15, p1, p2 within 1e-3, k3 within 0.05; the corners exact
projections (cv2.projectPoints) plus 0.05 px of Gaussian noise. An honest, unbiased estimate puts one of the four
pinhole parameters beyond 3 std in at most 4 x 0.27 % = 1.1 % of the cameras (less: fx and fy correlate), so 24
cameras show it more than twice with probability below 1e-3; BIC did so in about a third of them (measured on 30
cameras x 8 noise draws: 34 %, auto 1.7 %)."""
from __future__ import annotations

import cv2
import numpy as np

from camsim.calibrate import compare
from camsim.calibrate.camera_model import CameraModel
from camsim.calibrate.geometric import board_object_points, calibrate_camera
from camsim.optics import poses

W, H = 1280, 960
PATTERN, SQUARE_M = (9, 6), 0.025
BOARD = board_object_points(PATTERN, SQUARE_M).astype(np.float64)
CAMERAS = 24


def _camera(rng):
    f = rng.uniform(900, 1400)
    K = np.array([[f, 0, (W - 1) / 2 + rng.uniform(-15, 15)], [0, f * rng.uniform(0.998, 1.002),
                                                                (H - 1) / 2 + rng.uniform(-15, 15)], [0, 0, 1.0]])
    dist = np.array([rng.uniform(-0.35, 0.05), rng.uniform(-0.05, 0.15), rng.uniform(-1e-3, 1e-3),
                     rng.uniform(-1e-3, 1e-3), rng.uniform(-0.05, 0.05)])
    return K, dist


def _corners(K, dist, rng, n=20, distance_m=(0.6, 1.0)):
    def inside(R, t):
        uv = cv2.projectPoints(BOARD, cv2.Rodrigues(R)[0], t, K, dist)[0].reshape(-1, 2)
        return np.all((BOARD @ R.T + t)[:, 2] > 0) and np.all((uv > 20) & (uv < np.array([W, H]) - 21))

    views = poses.generate_views(n, BOARD.mean(axis=0), distance_m, 40.0, 15.0, 0.02, rng, accept=inside)
    return [cv2.projectPoints(BOARD, cv2.Rodrigues(R)[0], t, K, dist)[0].reshape(-1, 2)
            + rng.normal(0, 0.05, (len(BOARD), 2)) for R, t in views]


def _pinhole_z(result, truth) -> float:
    return max(abs(r.error_over_std) for r in compare.compare(result, truth) if r.parameter in ("fx", "fy", "cx", "cy"))


def test_auto_keeps_the_terms_that_would_bias_the_pinhole():
    auto_fails = bic_fails = 0
    for k in range(CAMERAS):
        rng = np.random.default_rng(1000 + k)
        K, dist = _camera(rng)
        corners = _corners(K, dist, rng)
        truth = CameraModel((W, H), K, dist)
        auto = calibrate_camera(corners, (W, H), PATTERN, SQUARE_M, model="auto_pinhole")
        auto_fails += _pinhole_z(auto, truth) > 3
        by_bic = calibrate_camera(corners, (W, H), PATTERN, SQUARE_M, model="auto")
        bic_fails += _pinhole_z(by_bic, truth) > 3
        # the same fits: BIC's choice is the least BIC of auto_pinhole's table
        assert by_bic.model == min((r for r in auto.selection if r["usable"]), key=lambda r: r["bic"])["model"]
        if auto.model == "k1k2":   # kept the smaller model: its step to k1k2p1p2 moved no pinhole parameter
            assert next(r for r in auto.selection if r["model"] == "k1k2")["pinhole_shift_std"] < 1
    print(f"pinhole beyond 3 std: auto_pinhole {auto_fails}, auto (BIC) {bic_fails} of {CAMERAS} cameras")
    assert auto_fails <= 2, (auto_fails, bic_fails)
    assert bic_fails >= 3, bic_fails   # the cameras expose BIC's choice (an honest estimate: P < 1e-3)
