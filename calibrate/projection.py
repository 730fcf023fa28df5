"""Inverse projection: pixels -> rays (camera and world frame) -> points on a known plane, and distances.

Pinhole camera with OpenCV's Brown-Conrady distortion (calibrate.camera_model). A pixel (u, v) (OpenCV
convention: (0, 0) is the centre of the top-left pixel) is undistorted to the normalized image point (x, y) by
inverting

    u = fx x'(x, y) + cx,  v = fy y'(x, y) + cy

iteratively (cv2.undistortPoints, run to convergence). Its ray, in the camera frame (x right, y down, z forward),
is d_c = (x, y, 1) / |(x, y, 1)|; with X_c = R X_w + t the ray starts at the camera centre C = -R^T t and has
the world direction d_w = R^T d_c. A plane n . (X - P) = 0 is met at X = C + lambda d_w with

    lambda = n . (P - C) / (n . d_w)                                            (lambda > 0: in front)

which is the distance from the camera centre to the point along the ray, in metres.

[1] R. Hartley, A. Zisserman, "Multiple View Geometry in Computer Vision", 2nd ed., 2004, sec. 6.2 and 8.1.
[2] OpenCV calib3d documentation, undistortPoints.
"""
from __future__ import annotations

import re
from dataclasses import dataclass

import cv2
import numpy as np

from camsim.optics.poses import camera_center

from .camera_model import CameraModel, View

# Iterate the undistortion to convergence (OpenCV's default is a fixed 5 steps, inexact for strong distortion);
# with EPS OpenCV stops when the undistorted point reprojects within eps px of the input.
UNDISTORT_CRITERIA = (cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 100, 1e-12)


def undistort_pixels(model: CameraModel, pixels: np.ndarray, K_new: np.ndarray | None = None) -> np.ndarray:
    """Distorted pixels (N, 2) -> normalized image points (x, y) (N, 2), or ideal pixels of the pinhole camera
    ``K_new`` (3x3) when given: u' = K_new (x, y, 1). A kannala_brandt camera's pixels past 90 degrees off axis
    are NaN (CameraModel.unproject)."""
    pts = np.asarray(pixels, dtype=np.float64).reshape(-1, 1, 2)
    if model.fisheye:
        xy = model.unproject(pts.reshape(-1, 2))
        return xy if K_new is None else xy @ np.asarray(K_new, np.float64)[:2, :2].T + np.asarray(K_new)[:2, 2]
    out = cv2.undistortPoints(pts, model.K, model.dist, P=K_new, criteria=UNDISTORT_CRITERIA)
    return out.reshape(-1, 2)


def pixels_to_rays_camera(model: CameraModel, pixels: np.ndarray) -> np.ndarray:
    """Unit ray directions (N, 3) in the camera frame (x right, y down, z forward) through ``pixels`` (N, 2)."""
    xy = undistort_pixels(model, pixels)
    rays = np.concatenate([xy, np.ones((len(xy), 1))], axis=1)
    return rays / np.linalg.norm(rays, axis=1, keepdims=True)


def find_view(model: CameraModel, name: str) -> View:
    for v in model.views:
        if v.name == name:
            return v
    names = ", ".join(v.name for v in model.views) or "none"
    raise ValueError(f"view {name!r} is not in the camera model; views: {names}")


def pixels_to_rays_world(model: CameraModel, view: View | str, pixels: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(origin (3,), unit directions (N, 3)) in the world frame: C = -R^T t and d_w = R^T d_c."""
    view = find_view(model, view) if isinstance(view, str) else view
    return camera_center(view.R, view.t), pixels_to_rays_camera(model, pixels) @ view.R


@dataclass(frozen=True)
class Plane:
    """The plane n . (X - point) = 0 in the world frame (metres); ``normal`` need not be unit length."""

    point: tuple[float, float, float]
    normal: tuple[float, float, float]

    def __post_init__(self):
        if np.shape(self.point) != (3,) or np.shape(self.normal) != (3,):
            raise ValueError("plane: point and normal must have 3 values each")
        if not np.linalg.norm(self.normal) > 0:
            raise ValueError("plane: the normal must not be zero")

    @classmethod
    def parse(cls, text: str) -> "Plane":
        """'z=0' (also 'x=1.5', 'y=-2', metres: an axis-aligned plane) or 'PX,PY,PZ:NX,NY,NZ' (point:normal)."""
        s = text.replace(" ", "")
        m = re.fullmatch(r"([xyz])=(.+)", s)
        try:
            if m:
                point, normal = np.zeros(3), np.zeros(3)
                axis = "xyz".index(m.group(1))
                point[axis], normal[axis] = float(m.group(2)), 1.0
            else:
                point, normal = ([float(v) for v in part.split(",")] for part in s.split(":"))
        except ValueError:
            point = normal = [np.nan]
        if len(point) != 3 or len(normal) != 3 or not np.all(np.isfinite(np.r_[point, normal])) or \
                np.abs(np.r_[point, normal]).max() > 1e9:
            raise ValueError(f"--plane must be 'x=A', 'y=A' or 'z=A' (metres), or 'PX,PY,PZ:NX,NY,NZ' "
                             f"(a point and the normal), finite numbers; got {text!r}")
        return cls(tuple(point), tuple(normal))


def intersect_plane(origin: np.ndarray, directions: np.ndarray, plane: Plane) -> tuple[np.ndarray, np.ndarray]:
    """(points (N, 3), lambda (N,)): X = origin + lambda d with lambda = n . (P - origin) / (n . d).

    Rays parallel to the plane or meeting it behind the origin (lambda <= 0) give NaN points and lambdas."""
    n = np.asarray(plane.normal, dtype=np.float64)
    d = np.asarray(directions, dtype=np.float64).reshape(-1, 3)
    denom = d @ n
    with np.errstate(divide="ignore", invalid="ignore"):
        lam = (n @ (np.asarray(plane.point, dtype=np.float64) - origin)) / denom
    lam = np.where(np.isfinite(lam) & (lam > 0), lam, np.nan)
    return origin + lam[:, None] * d, lam


def pixels_to_plane(model: CameraModel, view: View | str, pixels: np.ndarray,
                    plane: Plane = Plane((0.0, 0.0, 0.0), (0.0, 0.0, 1.0))) -> tuple[np.ndarray, np.ndarray]:
    """World points (N, 3, metres) where the rays of ``pixels`` meet ``plane`` (default: the ground z = 0), and
    their distances from the camera centre (N,, metres); NaN where a ray misses the plane."""
    origin, directions = pixels_to_rays_world(model, view, pixels)
    return intersect_plane(origin, directions, plane)


def pairwise_distances(points: np.ndarray) -> np.ndarray:
    """Euclidean distances (N, N) between points (N, 3)."""
    p = np.asarray(points, dtype=np.float64)
    return np.linalg.norm(p[:, None, :] - p[None, :, :], axis=-1)
