"""World -> pixel projection through the camera model (pinhole geometry + Brown-Conrady distortion, or the
Kannala-Brandt fisheye), the one implementation every stage uses (truth, view generation, study regions,
calibration comparison).

    X_c = R X_w + t,  x = X_c / Z_c, y = Y_c / Z_c,  (x_d, y_d) = D(x, y)  (``lens.distort``, OpenCV's model),
    u = f_x x_d + c_x,  v = f_y y_d + c_y      (OpenCV's pixel convention: (0, 0) is the top-left pixel's centre)

Fisheye (``lens.kb_project``, cv2.fisheye's model): theta = angle of X_c from the optical axis,
(x_d, y_d) = theta_d(theta) (X_c, Y_c) / sqrt(X_c^2 + Y_c^2), theta_d = theta (1 + k1 theta^2 + ... + k4 theta^8).

[1] R. Hartley, A. Zisserman, "Multiple View Geometry in Computer Vision", 2nd ed., 2004, sec. 6.1.
[2] OpenCV calib3d documentation, "Camera Calibration and 3D Reconstruction" (projectPoints).
"""
from __future__ import annotations

import numpy as np

from .lens import distort, kb_project


def project(K, dist, R, t, points_world, fisheye: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """(pixels [N, 2], depth Z_c [N] in metres) of world points [N, 3] (metres) for intrinsics ``K`` (3x3, no skew),
    ``dist`` [k1, k2, p1, p2, k3] (with ``fisheye``: Kannala-Brandt [k1, k2, k3, k4]) and extrinsics ``R``
    (world -> camera), ``t`` (m). Brown-Conrady projects points behind the camera (Z_c <= 0) through the centre
    like any other, the fisheye any point off the negative axis; test the depth."""
    if fisheye:
        return kb_project(K, dist, R, t, points_world)
    K = np.asarray(K, dtype=np.float64)
    cam = np.asarray(points_world, dtype=np.float64).reshape(-1, 3) @ np.asarray(R, dtype=np.float64).T
    cam = cam + np.asarray(t, dtype=np.float64).reshape(3)
    with np.errstate(divide="ignore", invalid="ignore"):
        xd, yd = distort(cam[:, 0] / cam[:, 2], cam[:, 1] / cam[:, 2], np.asarray(dist, dtype=np.float64))
    return np.stack([K[0, 0] * xd + K[0, 2], K[1, 1] * yd + K[1, 2]], axis=1), cam[:, 2]


def project_lens(lens, R, t, points_world) -> tuple[np.ndarray, np.ndarray]:
    """``project`` through a ``ThinLensCamera``'s own model: its K and Brown-Conrady ``distortion``, or with
    ``lens.fisheye`` the Kannala-Brandt projection (``lens.kb_project``, any angle below 180 degrees). The second
    value is the depth Z_c for the rectilinear lens and the distance from the lens for the fisheye (which sees
    points beside and behind the lens plane): either way positive for a point the camera can see."""
    if getattr(lens, "fisheye", None) is None:
        return project(lens.K, lens.distortion, R, t, points_world)
    uv, _ = project(lens.K, lens.fisheye, R, t, points_world, fisheye=True)
    cam = np.asarray(points_world, dtype=np.float64).reshape(-1, 3) @ np.asarray(R, np.float64).T + np.reshape(t, 3)
    return uv, np.linalg.norm(cam, axis=1)
