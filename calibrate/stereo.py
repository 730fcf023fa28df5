"""Stereo extrinsics from views of one board seen by two calibrated cameras, their covariance, rectification and
a depth check.

Model (OpenCV's): camera a sees board view v at pose (R_v, t_v) (board -> camera a); camera b sees the point X_a
of camera a's frame at X_b = R X_a + T. The baseline is |T| (the distance between the lens centres) and camera b's
centre is at -R^T T in camera a's frame.

Estimate: a joint bundle adjustment of both cameras. Each camera's own calibration and cv2.stereoCalibrate (with
those intrinsics held, CALIB_FIX_INTRINSIC) give the start; then Levenberg-Marquardt over theta = (both cameras'
fx, fy, cx, cy and distortion coefficients, r, T, and r_v, t_v for every view; r: Rodrigues vectors) minimises
the reprojection residuals of both cameras (a coefficient a camera's own calibration held at 0 stays 0). The
intrinsics must be free: held at their estimates, their errors (a fraction of a pixel in cx) bias the rotation by
more than its own std. Covariance: Sigma = sigma^2 (J^T J)^-1 with J the residuals' Jacobian at the solution
(central differences), sigma^2 = RSS / (2 N - n_theta); J's columns are scaled to unit norm before the full
inverse (its condition number is reported) [1, sec. 5.1.3]; the (r, T) block is the extrinsics' covariance.

Rectification: cv2.stereoRectify (Bouguet's method) turns both cameras to a common orientation with rows
aligned; a board corner then lies on one row in both images (the row residual checks R and T) and its
disparity d = x_a - x_b gives the depth along the rectified axis, Z = f B / d = -P2[0, 3] / d [1, sec. 11.12].

[1] R. Hartley, A. Zisserman, "Multiple View Geometry in Computer Vision", 2nd ed., Cambridge, 2003.
"""
from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np


@dataclass
class StereoResult:
    """Extrinsics of camera b relative to camera a (X_b = R X_a + T, metres) with their std."""

    R: np.ndarray             # 3x3
    rvec: np.ndarray          # (3,) rad
    T: np.ndarray             # (3,) m
    cov: np.ndarray           # 6x6 of (rvec, T)
    rms_px: float             # per-coordinate RMS of both cameras' residuals
    condition: float          # of the column-equilibrated J^T J
    views: list[str]
    rvec_opencv: np.ndarray   # cv2.stereoCalibrate's estimate with the intrinsics held (the start)
    T_opencv: np.ndarray
    intrinsics: list          # [(K, dist)] of both cameras, refined by the joint solve

    @property
    def std_rvec(self) -> np.ndarray:
        return np.sqrt(np.diag(self.cov)[:3])

    @property
    def std_T(self) -> np.ndarray:
        return np.sqrt(np.diag(self.cov)[3:])

    @property
    def baseline_m(self) -> float:
        return float(np.linalg.norm(self.T))

    @property
    def std_baseline_m(self) -> float:
        """First-order std of |T|: g^T Sigma_T g with g = T / |T|."""
        g = self.T / np.linalg.norm(self.T)
        return float(np.sqrt(g @ self.cov[3:, 3:] @ g))


def _project(points, rvec, tvec, K, dist):
    return cv2.projectPoints(points, rvec, tvec, K, dist)[0].reshape(-1, 2)


@dataclass(frozen=True)
class _Layout:
    """Where each part of theta sits: per camera (fx, fy, cx, cy, its free distortion coefficients), then
    (r, T), then (r_v, t_v) per view. A distortion coefficient the camera's own calibration held at 0 stays 0."""

    dist: tuple[np.ndarray, np.ndarray]      # each camera's full distortion vector (the fixed values)
    free: tuple[np.ndarray, np.ndarray]      # indices of its free coefficients

    def sizes(self):
        return [4 + len(self.free[0]), 4 + len(self.free[1])]

    @property
    def extrinsics(self) -> slice:
        a, b = self.sizes()
        return slice(a + b, a + b + 6)

    def unpack(self, theta):
        out, at = [], 0
        for cam, n in enumerate(self.sizes()):
            fx, fy, cx, cy = theta[at:at + 4]
            d = self.dist[cam].copy()
            d[self.free[cam]] = theta[at + 4:at + n]
            out.append((np.array([[fx, 0, cx], [0, fy, cy], [0, 0, 1.0]]), d))
            at += n
        return out, theta[at:at + 3], theta[at + 3:at + 6], theta[at + 6:].reshape(-1, 6)


def _residuals_and_jacobian(theta, layout, obj, corners_a, corners_b, want_jacobian=True):
    """Residuals (per view: camera a's 2N, then camera b's 2N, x and y interleaved) and their analytic Jacobian:
    cv2.projectPoints' derivatives (pose, focal lengths, principal point, distortion) and, for camera b, whose pose
    is the view's composed with (r, T), cv2.composeRT's chain-rule factors."""
    ((Ka, da), (Kb, db)), r, T, views = layout.unpack(theta)
    off_b, off_ext = layout.sizes()[0], layout.extrinsics.start
    off_views = layout.extrinsics.stop
    n_pts = len(obj)
    res = np.empty(4 * n_pts * len(views))
    J = np.zeros((res.size, theta.size)) if want_jacobian else None
    for k, ((rv, tv), ua, ub) in enumerate(zip(views.reshape(-1, 2, 3), corners_a, corners_b)):
        rows_a = slice(4 * n_pts * k, 4 * n_pts * k + 2 * n_pts)
        rows_b = slice(rows_a.stop, rows_a.stop + 2 * n_pts)
        pa, ja = cv2.projectPoints(obj, rv, tv, Ka, da)
        rb, tb, dr3dr1, dr3dt1, dr3dr2, dr3dt2, dt3dr1, dt3dt1, dt3dr2, dt3dt2 = cv2.composeRT(rv, tv, r, T)
        pb, jb = cv2.projectPoints(obj, rb, tb, Kb, db)
        res[rows_a] = (pa.reshape(-1, 2) - ua).ravel()
        res[rows_b] = (pb.reshape(-1, 2) - ub).ravel()
        if not want_jacobian:
            continue
        view = off_views + 6 * k
        for rows, jac, start, free in ((rows_a, ja, 0, layout.free[0]), (rows_b, jb, off_b, layout.free[1])):
            J[rows, start:start + 4] = jac[:, 6:10]                     # fx, fy, cx, cy
            J[rows, start + 4:start + 4 + len(free)] = jac[:, 10 + free]
        J[rows_a, view:view + 6] = ja[:, :6]
        jr, jt = jb[:, :3], jb[:, 3:6]
        J[rows_b, off_ext:off_ext + 3] = jr @ dr3dr2 + jt @ dt3dr2
        J[rows_b, off_ext + 3:off_ext + 6] = jr @ dr3dt2 + jt @ dt3dt2
        J[rows_b, view:view + 3] = jr @ dr3dr1 + jt @ dt3dr1
        J[rows_b, view + 3:view + 6] = jr @ dr3dt1 + jt @ dt3dt1
    return res, J


def residuals(theta, layout, obj, corners_a, corners_b) -> np.ndarray:
    """The joint solve's residuals at ``theta`` (px)."""
    return _residuals_and_jacobian(theta, layout, obj, corners_a, corners_b, want_jacobian=False)[0]


def stereo_calibrate(object_points, corners_a, corners_b, Ka, da, Kb, db, image_size, names=None) -> StereoResult:
    """Extrinsics of camera b relative to camera a from the same views of one board (module docstring).
    ``object_points`` (N, 3) board frame, metres; ``corners_a``, ``corners_b``: per view (N, 2) px, same order;
    (Ka, da), (Kb, db): each camera's own calibration (OpenCV's distortion vector, any length it takes), the
    start of the joint solve."""
    from scipy.optimize import least_squares

    obj = np.asarray(object_points, np.float64).reshape(-1, 3)
    ca = [np.asarray(c, np.float64).reshape(-1, 2) for c in corners_a]
    cb = [np.asarray(c, np.float64).reshape(-1, 2) for c in corners_b]
    if len(ca) != len(cb) or len(ca) < 2:
        raise ValueError(f"stereo calibration needs at least 2 views seen by both cameras; got {len(ca)}")
    Ka, Kb = np.asarray(Ka, np.float64), np.asarray(Kb, np.float64)
    da, db = np.asarray(da, np.float64).ravel(), np.asarray(db, np.float64).ravel()
    f32 = [obj.astype(np.float32)] * len(ca)
    _, _, _, _, _, R0, T0, _, _ = cv2.stereoCalibrate(
        f32, [c.astype(np.float32) for c in ca], [c.astype(np.float32) for c in cb], Ka, da, Kb, db,
        tuple(int(v) for v in image_size), flags=cv2.CALIB_FIX_INTRINSIC,
        criteria=(cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 200, 1e-12))
    layout = _Layout((da, db), (np.flatnonzero(da), np.flatnonzero(db)))
    theta0 = []
    for K, d, free in ((Ka, da, layout.free[0]), (Kb, db, layout.free[1])):
        theta0 += [np.array([K[0, 0], K[1, 1], K[0, 2], K[1, 2]]), d[free]]
    theta0 += [cv2.Rodrigues(R0)[0].ravel(), T0.ravel()]
    for c in ca:
        _, rv, tv = cv2.solvePnP(obj, c, Ka, da, flags=cv2.SOLVEPNP_ITERATIVE)
        theta0 += [rv.ravel(), tv.ravel()]
    theta0 = np.concatenate(theta0)
    args = (layout, obj, ca, cb)
    fit = least_squares(residuals, theta0, jac=lambda th, *a: _residuals_and_jacobian(th, *a)[1], args=args,
                        method="lm", xtol=1e-15, ftol=1e-15, gtol=1e-15, max_nfev=100 * len(theta0))
    theta = fit.x
    res, J = _residuals_and_jacobian(theta, *args)
    scale = np.linalg.norm(J, axis=0)
    Js = J / scale
    JTJ = Js.T @ Js
    eig = np.linalg.eigvalsh(JTJ)
    sigma2 = float(res @ res) / (res.size - theta.size)
    cov = sigma2 * np.linalg.inv(JTJ) / np.outer(scale, scale)
    ext = layout.extrinsics
    r, T = theta[ext][:3], theta[ext][3:]
    return StereoResult(R=cv2.Rodrigues(r)[0], rvec=r.copy(), T=T.copy(), cov=cov[ext, ext],
                        rms_px=float(np.sqrt(np.mean(res ** 2))), condition=float(eig[-1] / eig[0]),
                        views=list(names) if names is not None else [f"view_{k:03d}" for k in range(len(ca))],
                        rvec_opencv=cv2.Rodrigues(R0)[0].ravel(), T_opencv=T0.ravel(),
                        intrinsics=layout.unpack(theta)[0])


def rotation_angle_deg(R_est, R_true) -> float:
    """Angle of the rotation R_est R_true^T, degrees."""
    return float(np.degrees(np.linalg.norm(cv2.Rodrigues(np.asarray(R_est) @ np.asarray(R_true).T)[0])))


def rectified_depth(result: StereoResult, Ka, da, Kb, db, image_size, corners_a, corners_b, points_a) -> dict:
    """Rectify with the estimated extrinsics and check the rows and the depth from disparity against the truth.
    ``points_a``: per view (N, 3) the true corner positions in camera a's frame (metres). Returns the row
    residual RMS (px), the relative depth error's RMS and median over all corners, and the RMS expected from the
    corners' noise alone (sigma_Z / Z = sigma_d / d, sigma_d = sqrt(2) x the calibration's residual RMS)."""
    size = tuple(int(v) for v in image_size)
    R1, R2, P1, P2, _, _, _ = cv2.stereoRectify(np.asarray(Ka, float), np.asarray(da, float), np.asarray(Kb, float),
                                                 np.asarray(db, float), size, result.R, result.T.reshape(3, 1), alpha=0)
    horizontal = abs(P2[0, 3]) >= abs(P2[1, 3])
    rows, rel, expected = [], [], []
    for ua, ub, X in zip(corners_a, corners_b, points_a):
        ra = cv2.undistortPoints(np.asarray(ua, float).reshape(-1, 1, 2), Ka, da, R=R1, P=P1).reshape(-1, 2)
        rb = cv2.undistortPoints(np.asarray(ub, float).reshape(-1, 1, 2), Kb, db, R=R2, P=P2).reshape(-1, 2)
        along, across = (0, 1) if horizontal else (1, 0)
        d = ra[:, along] - rb[:, along]
        Z = -(P2[0, 3] if horizontal else P2[1, 3]) / d
        Z_true = (np.asarray(X, float) @ R1.T)[:, 2]
        rows.append(ra[:, across] - rb[:, across])
        rel.append(Z / Z_true - 1.0)
        expected.append(np.sqrt(2.0) * result.rms_px / np.abs(d))
    rows, rel, expected = (np.concatenate(a) for a in (rows, rel, expected))
    return {"rectified_row_rms_px": float(np.sqrt(np.mean(rows ** 2))),
            "depth_rel_error_rms": float(np.sqrt(np.mean(rel ** 2))),
            "depth_rel_error_median": float(np.median(rel)),
            "depth_rel_error_expected_rms": float(np.sqrt(np.mean(expected ** 2))),
            "disparity_axis": "x" if horizontal else "y"}
