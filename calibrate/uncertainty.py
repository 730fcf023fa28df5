"""Projection uncertainty of a calibration, in the manner of mrcal [1], and the actual projection error against a
known truth over the image.

Take a pixel q, its ray through the estimated model, and the point p at distance d along it in the camera frame
(d = infinity: the direction alone). Where does that point project when the calibration is perturbed within its
uncertainty? The camera frame is not observable by itself: it is fixed only through the boards, so (mrcal's
"mean-frames" definition) the point is carried into every view's board frame with the estimated poses,
p_b,i = R_i^T (p - t_i), and back with the perturbed poses, averaged over the V views, then projected with the
perturbed intrinsics:

    q'(theta) = pi(intrinsics; (1/V) sum_i (R_i(r_i) p_b,i + t_i))          (at infinity: t_i dropped)

To first order its covariance is Sigma_q = J_q Cov(theta) J_q^T with J_q = dq'/dtheta over the intrinsics and
every pose (calibrate.covariance), dq'/d t_i = (1/V) dpi/dp, dq'/d r_i = (1/V) dpi/dp dR_i/dr_i p_b,i. A pose
perturbation that tilts every view alike cancels a principal-point error, which is why this is smaller than the
intrinsics-only propagation Sigma_q = J_int C_int J_int^T (the marginal intrinsics covariance, the same ray in
the camera frame), also given. Both hold for the corner noise the covariance is scaled by, nothing else.

The map reported is the RMS length of the 2-D error, sqrt(trace Sigma_q) (mrcal plots the worst direction,
sqrt(lambda_max); trace is what an RMS of actual errors estimates). The actual error uses the same definitions
with the truth: q is projected through the truth's model and poses into the truth's board frames, carried into
the estimate's camera frame by the estimated poses, averaged, projected by the estimate, and the error is
q' - q; the camera-frame version projects the truth's ray through the estimate (compare.projection_rms).

[1] mrcal documentation, "Projection uncertainty" (https://mrcal.secretsauce.net/uncertainty.html), and
    "Differencing" for comparing two models through the frames they share.
[2] R. Hartley, A. Zisserman, "Multiple View Geometry in Computer Vision", 2nd ed., 2004, sec. 5.2 (forward
    propagation of covariance).
"""
from __future__ import annotations

import cv2
import numpy as np

from . import models
from .camera_model import CameraModel

INFINITY = float("inf")


def grid(image_size, n_x: int = 32) -> tuple[np.ndarray, tuple[int, int]]:
    """(pixels (G, 2), (n_y, n_x)): an n_x x n_y grid spanning the image, corner pixels included, n_y in the image's
    aspect ratio; the grid is row-major (index = row * n_x + column)."""
    w, h = image_size
    n_y = max(2, int(round(n_x * h / w)))
    u, v = np.meshgrid(np.linspace(0, w - 1, n_x), np.linspace(0, h - 1, n_y))
    return np.stack([u.ravel(), v.ravel()], axis=1), (n_y, n_x)


def _rotation_derivatives(rvecs: np.ndarray) -> np.ndarray:
    """(V, 3, 3, 3): dR/dr_k [row, col] of each view's Rodrigues vector (cv2.Rodrigues' Jacobian)."""
    return np.array([cv2.Rodrigues(np.asarray(r, dtype=np.float64).reshape(3))[1].reshape(3, 3, 3) for r in rvecs])


def working_distance(result) -> float:
    """Median distance (m) from the camera centre to the centre of the target over the views."""
    centre = np.mean(result.object_points[0], axis=0) if result.object_points else np.zeros(3)
    return float(np.median(np.linalg.norm(result.R @ centre + result.t, axis=1)))


def _intrinsic_columns(result, J: np.ndarray) -> np.ndarray:
    """The projection Jacobian's columns (layout of models.project) for the result's free intrinsics."""
    spec = result.model_spec
    layout = {n: 6 + k for k, n in enumerate(models.K_NAMES)}
    layout.update({c: 10 + k for k, c in enumerate(spec.coefficients)})
    names = result.covariance.intrinsic_names
    aspect = "fx" not in names and "fx" not in result.fixed
    ratio = result.K[0, 0] / result.K[1, 1]
    cols = []
    for n in names:
        col = J[:, layout[n]]
        if aspect and n == "fy":
            col = ratio * J[:, layout["fx"]] + col
        cols.append(col)
    return np.stack(cols, axis=1)


def projection_covariance(result, pixels: np.ndarray, distance_m: float = INFINITY,
                          poses: bool = True) -> np.ndarray:
    """Sigma_q (G, 2, 2) px^2 of the projection of the points at ``distance_m`` along the rays of ``pixels``
    (the estimate's model), by the module's first-order propagation: with ``poses`` mrcal's mean-frames
    definition over the full covariance, else the intrinsics alone."""
    cov = result.covariance
    spec = result.model_spec
    xy = result.unproject(pixels)
    v = np.c_[xy, np.ones(len(xy))]
    p = v if not np.isfinite(distance_m) else v / np.linalg.norm(v, axis=1, keepdims=True) * distance_m
    _, J = models.project(spec, result.K, result.coefficients, p, jacobian=True)
    G = len(p)
    J_int = _intrinsic_columns(result, J).reshape(G, 2, -1)
    n_int = cov.n_intrinsics
    if not poses:
        C = cov.intrinsics_cov
        return np.einsum("gan,nm,gbm->gab", J_int, C, J_int)
    dq_dp = J[:, 3:6].reshape(G, 2, 3)
    n_views = len(result.rvecs)
    rel = p[:, None, :] - (result.t[None] if np.isfinite(distance_m) else np.zeros((1, n_views, 3)))
    p_board = np.einsum("vji,gvj->gvi", result.R, rel)
    dR = _rotation_derivatives(result.rvecs)                     # (V, k, row, col)
    dp_dr = np.einsum("vkrc,gvc->gvrk", dR, p_board) / n_views    # (G, V, 3, 3): d p' / d r_v
    J_q = np.zeros((G, 2, n_int + 6 * n_views))
    J_q[:, :, :n_int] = J_int
    pose = np.zeros((G, n_views, 2, 6))
    pose[:, :, :, :3] = np.einsum("gap,gvpk->gvak", dq_dp, dp_dr)
    if np.isfinite(distance_m):
        pose[:, :, :, 3:] = dq_dp[:, None] / n_views
    J_q[:, :, n_int:] = pose.transpose(0, 2, 1, 3).reshape(G, 2, 6 * n_views)
    return np.einsum("gan,nm,gbm->gab", J_q, cov.cov, J_q)


def actual_error(result, truth: CameraModel, pixels: np.ndarray, distance_m: float = INFINITY,
                 frames: bool = True) -> np.ndarray:
    """Errors (G, 2) px of the estimate against ``truth`` at ``pixels`` of the truth's image (module docstring):
    with ``frames`` through the board frames of the views both share (matched by name), else the same
    camera-frame ray. The truth's ray of a pixel is its own model's (Brown-Conrady or Kannala-Brandt). NaN rows
    where no view is shared, and where the truth has no ray (x, y, 1) (a fisheye past 90 degrees)."""
    xy = truth.unproject(pixels)
    v = np.c_[xy, np.ones(len(xy))]
    finite = np.isfinite(distance_m)
    p = v / np.linalg.norm(v, axis=1, keepdims=True) * distance_m if finite else v
    if frames:
        truth_views = {view.name: view for view in truth.views}
        shared = [(k, truth_views[n]) for k, n in enumerate(result.names) if n in truth_views]
        if not shared:
            return np.full((len(pixels), 2), np.nan)
        acc = np.zeros_like(p)
        for k, tv in shared:
            p_board = (p - (tv.t if finite else 0)) @ tv.R          # R^T (p - t), row vectors
            acc += p_board @ result.R[k].T + (result.t[k] if finite else 0)
        p = acc / len(shared)
    return result.project_camera(p) - np.asarray(pixels, dtype=np.float64)


def map_figures(values: np.ndarray, centre_value: float, corner_values: np.ndarray) -> dict:
    """Centre, mean, RMS, worst corner and max of a map, over its finite values (a fisheye's pixels past 90
    degrees have no ray (x, y, 1)); NaN where none is finite."""
    v, c = values[np.isfinite(values)], corner_values[np.isfinite(corner_values)]
    nan = float("nan")
    return {"centre_px": float(centre_value), "mean_px": float(np.mean(v)) if v.size else nan,
            "rms_px": float(np.sqrt(np.mean(v ** 2))) if v.size else nan,
            "worst_corner_px": float(np.max(c)) if c.size else nan, "max_px": float(np.max(v)) if v.size else nan}


def summary(result, truth: CameraModel | None = None, n_x: int = 32) -> dict:
    """Predicted projection uncertainty (sqrt(trace Sigma_q), px) at the working distance and at infinity, mean-
    frames and intrinsics-only, as maps over ``grid`` and as figures (centre, mean, RMS, worst corner); with a
    truth the actual errors |q' - q| by the same definitions and the ratio actual RMS / predicted RMS."""
    w, h = result.image_size
    pixels, shape = grid(result.image_size, n_x)
    centre = np.array([[(w - 1) / 2, (h - 1) / 2]])
    corners = np.array([[0, 0], [w - 1, 0], [0, h - 1], [w - 1, h - 1]], dtype=np.float64)
    every = np.concatenate([pixels, centre, corners])
    G = len(pixels)
    d = working_distance(result)
    out = {"working_distance_m": d, "grid": list(shape), "maps": {}, "predicted": {}, "actual": {}, "ratio": {}}
    cases = {"working": (d, True), "infinity": (INFINITY, True), "intrinsics_only": (INFINITY, False)}
    for key, (dist, poses) in cases.items():
        with np.errstate(invalid="ignore"):
            s = np.sqrt(np.trace(projection_covariance(result, every, dist, poses), axis1=1, axis2=2))
        out["maps"][f"predicted_{key}"] = s[:G].reshape(shape)
        out["predicted"][key] = map_figures(s[:G], s[G], s[G + 1:])
    if truth is not None:
        for key, (dist, poses) in cases.items():
            e = np.linalg.norm(actual_error(result, truth, every, dist, frames=poses), axis=1)
            if not np.any(np.isfinite(e)):   # no view shared with the truth
                continue
            out["maps"][f"actual_{key}"] = e[:G].reshape(shape)
            out["actual"][key] = map_figures(e[:G], e[G], e[G + 1:])
            pred = out["predicted"][key]["rms_px"]
            out["ratio"][key] = out["actual"][key]["rms_px"] / pred if pred > 0 else float("nan")
    return out


def figures_dict(s: dict) -> dict:
    """``summary`` without its maps (what geometric.json holds)."""
    return {k: v for k, v in s.items() if k != "maps"}
