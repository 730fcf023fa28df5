"""Synthetic calibration data shared by the calibrate tests: a known camera, board poses that keep the board
inside the image, and a camera model with every optional field set."""
import cv2
import numpy as np

from camsim.calibrate.camera_model import CameraModel, View
from camsim.calibrate.geometric import board_object_points

PATTERN = (9, 6)
SQUARE_M = 0.025
SIZE = (1280, 960)
K_TRUE = np.array([[1000.0, 0, 655.0], [0, 1004.0, 470.0], [0, 0, 1]])
DIST_TRUE = np.array([-0.21, 0.09, 0.0008, -0.0005, -0.02])


def synthetic_views(n_views=16, seed=0):
    """Board poses 0.35-0.6 m away, tilted up to 40 degrees, anywhere in the image but fully inside it."""
    rng = np.random.default_rng(seed)
    obj = board_object_points(PATTERN, SQUARE_M).astype(np.float64)
    centre = obj.mean(axis=0)
    views, corners = [], []
    while len(views) < n_views:
        R = cv2.Rodrigues(np.r_[rng.uniform(-0.7, 0.7, 2), rng.uniform(-np.pi, np.pi)])[0]
        z = rng.uniform(0.35, 0.6)
        target = np.r_[rng.uniform(-0.6, 0.6, 2) * z, z]
        t = target - R @ centre                     # board centre lands at ``target`` in the camera frame
        uv = cv2.projectPoints(obj, cv2.Rodrigues(R)[0], t, K_TRUE, DIST_TRUE)[0].reshape(-1, 2)
        if uv.min() < 10 or uv[:, 0].max() > SIZE[0] - 10 or uv[:, 1].max() > SIZE[1] - 10:
            continue
        views.append(View(f"view_{len(views):03d}", R, t))
        corners.append(uv)
    return CameraModel(SIZE, K_TRUE, DIST_TRUE, views), corners


def model_with_everything() -> CameraModel:
    truth, _ = synthetic_views(2)
    truth.lens = {"focal_length_mm": 8.0, "f_number": 2.8, "focus_distance_m": 0.5, "image_distance_mm": 8.13,
                  "aperture_diameter_mm": 8.0 / 2.8, "pinhole": False}
    truth.pixel_pitch_um = [3.45, 3.45]
    truth.board = {"inner_corners": [9, 6], "square_mm": 25.0}
    return truth
