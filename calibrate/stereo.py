"""Rig extrinsics from views of one board seen by two or more calibrated cameras, their covariance, rectification
and a depth check.

Model (OpenCV's): camera 0 (the reference, camera a) sees board view v at pose (R_v, t_v) (board -> camera 0);
camera c sees the point X_0 of camera 0's frame at X_c = R_c X_0 + T_c, so it sees the board at the composed pose
(R_c R_v, R_c t_v + T_c). The baseline is |T_c| (the distance between the lens centres) and camera c's centre is
at -R_c^T T_c in camera 0's frame. Between two cameras j, k: R_kj = R_k R_j^T, T_kj = T_k - R_kj T_j.

Estimate: a joint bundle adjustment of all M cameras. Each camera's own calibration, then cv2.stereoCalibrate
(those intrinsics held, CALIB_FIX_INTRINSIC) of each other camera against the camera it shares most views with
(camera 0 on a tie), composed back to camera 0, and each view's pose from cv2.solvePnP in the first camera that
sees enough of it, give the start; then Levenberg-Marquardt over theta = (every camera's fx, fy, cx, cy and
distortion coefficients, (r_c, T_c) for c = 1..M-1, and (r_v, t_v) for every view; r: Rodrigues vectors)
minimises the reprojection residuals of every corner every camera detected (a view some camera missed, or a
corner it missed, simply has no residual there; a coefficient a camera's own calibration held at 0 stays 0).
The intrinsics must be free: held at their estimates, their errors (a fraction of a pixel in cx) bias the rotation
by more than its own std. The Jacobian is analytic: cv2.projectPoints' derivatives and, for cameras c >= 1,
cv2.composeRT's chain-rule factors. Covariance: Sigma = sigma^2 (J^T J)^-1 at the solution, sigma^2 =
RSS / (n_residuals - n_theta); J's columns are scaled to unit norm before the full inverse (its condition number
is reported) [1, sec. 5.1.3]. Camera k relative to camera j is a function g of (r_j, T_j, r_k, T_k); its covariance
is G Sigma G^T with G = dg / d(r_j, T_j, r_k, T_k) (cv2.composeRT's derivatives again). With two cameras this is
the stereo solve of ``stereo_calibrate``.

Rectification: cv2.stereoRectify (Bouguet's method) turns both cameras to a common orientation with rows
aligned; a board corner then lies on one row in both images (the row residual checks R and T) and its
disparity d = x_a - x_b gives the depth along the rectified axis, Z = f B / d = -P2[0, 3] / d [1, sec. 11.12].

[1] R. Hartley, A. Zisserman, "Multiple View Geometry in Computer Vision", 2nd ed., Cambridge, 2003.
"""
from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from .covariance import POSE_PARAMETERS

MIN_POINTS = 4     # corners of a view a camera needs for its own pose (solvePnP, the homography of stereoCalibrate)
DIST_NAMES = ("k1", "k2", "p1", "p2", "k3", "k4", "k5", "k6", "s1", "s2", "s3", "s4", "tx", "ty")  # OpenCV order


@dataclass
class StereoResult:
    """Extrinsics of camera b relative to camera a (X_b = R X_a + T, metres) with their std."""

    R: np.ndarray             # 3x3
    rvec: np.ndarray          # (3,) rad
    T: np.ndarray             # (3,) m
    cov: np.ndarray           # 6x6 of (rvec, T)
    rms_px: float             # per-coordinate RMS of the joint solve's residuals (all its cameras)
    condition: float          # of the column-equilibrated J^T J
    views: list[str]          # the views both cameras detected the board in
    rvec_opencv: np.ndarray   # the start: cv2.stereoCalibrate's estimate with the intrinsics held (composed
    T_opencv: np.ndarray      # through camera 0 for two cameras neither of which is camera 0)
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


@dataclass
class RigCalibration:
    """The joint solve of M cameras: camera c's extrinsics relative to camera 0 (rvecs[c], T[c]; row 0 is 0),
    its intrinsics, every view's pose in camera 0, and the covariance of all of theta (``parameter_names``)."""

    cameras: list[str]
    views: list[str]
    rvecs: np.ndarray         # (M, 3) rad
    T: np.ndarray             # (M, 3) m
    intrinsics: list          # [(K, dist)] per camera
    poses: np.ndarray         # (V, 6): camera 0's (r_v, t_v) of each view
    seen: np.ndarray          # (M, V) bool: camera c detected the board in view v
    theta: np.ndarray
    cov: np.ndarray
    parameter_names: list[str]
    sigma2: float             # residual variance per coordinate, px^2
    rms_px: float
    condition: float
    rvecs_start: np.ndarray   # (M, 3): the start, from the pairwise cv2.stereoCalibrate
    T_start: np.ndarray       # (M, 3)
    extrinsics_start: int     # theta index of (r_1, T_1)

    def _block(self, c: int) -> np.ndarray:
        return self.extrinsics_start + 6 * (c - 1) + np.arange(6)

    def pair(self, j: int, k: int) -> StereoResult:
        """Camera k relative to camera j (X_k = R X_j + T): R = R_k R_j^T, T = T_k - R T_j, with the covariance
        G Sigma G^T propagated from the joint one (G = d(r, T) / d(r_j, T_j, r_k, T_k); camera 0's are not
        parameters)."""
        if j == k:
            raise ValueError(f"a camera pair needs two cameras; got {j} twice")
        if j == 0:  # the parameters themselves (not a composition with the identity, which rounds)
            r, T, G_j, G_k = self.rvecs[k], self.T[k], None, np.eye(6)
            start_r, start_T = self.rvecs_start[k], self.T_start[k]
        else:
            r, T, G_j, G_k = _relative(self.rvecs[j], self.T[j], self.rvecs[k], self.T[k])
            start_r, start_T = _relative(self.rvecs_start[j], self.T_start[j], self.rvecs_start[k],
                                         self.T_start[k])[:2]
        blocks = [(self._block(c), G_c) for c, G_c in ((j, G_j), (k, G_k)) if c > 0]
        cols = np.concatenate([b for b, _ in blocks])
        G = np.hstack([G_c for _, G_c in blocks])
        cov = G @ self.cov[np.ix_(cols, cols)] @ G.T
        both = self.seen[j] & self.seen[k]
        return StereoResult(R=cv2.Rodrigues(r)[0], rvec=r.copy(), T=T.copy(), cov=cov, rms_px=self.rms_px,
                            condition=self.condition, views=[n for n, s in zip(self.views, both) if s],
                            rvec_opencv=np.asarray(start_r).ravel(), T_opencv=np.asarray(start_T).ravel(),
                            intrinsics=[self.intrinsics[j], self.intrinsics[k]])


def _relative(r_j, T_j, r_k, T_k):
    """(r, T) of camera k relative to camera j from both relative to camera 0, and d(r, T)/d(r_j, T_j),
    d(r, T)/d(r_k, T_k) (6x6 each). The inverse of (r_j, T_j) is (-r_j, -R(-r_j) T_j); d(R(w) T_j)/dw is
    composeRT's dt3/dr2 of ((0, T_j), (w, 0))."""
    zero = np.zeros(3)
    rot = cv2.composeRT(zero, np.asarray(T_j, float), -np.asarray(r_j, float), zero)
    t_inv, dRT_dw = -rot[1].ravel(), rot[8]
    d_inv = np.block([[-np.eye(3), np.zeros((3, 3))], [dRT_dw, -cv2.Rodrigues(-np.asarray(r_j, float))[0]]])
    out = cv2.composeRT(-np.asarray(r_j, float), t_inv, np.asarray(r_k, float), np.asarray(T_k, float))
    dr3dr1, dr3dt1, dr3dr2, dr3dt2, dt3dr1, dt3dt1, dt3dr2, dt3dt2 = out[2:]
    G_j = np.block([[dr3dr1, dr3dt1], [dt3dr1, dt3dt1]]) @ d_inv
    G_k = np.block([[dr3dr2, dr3dt2], [dt3dr2, dt3dt2]])
    return out[0].ravel(), out[1].ravel(), G_j, G_k


@dataclass(frozen=True)
class _Layout:
    """Where each part of theta sits: per camera (fx, fy, cx, cy, its free distortion coefficients), then
    (r_c, T_c) for c = 1..M-1, then (r_v, t_v) per view. A distortion coefficient the camera's own calibration held
    at 0 stays 0."""

    dist: tuple[np.ndarray, ...]      # each camera's full distortion vector (the fixed values)
    free: tuple[np.ndarray, ...]      # indices of its free coefficients

    def sizes(self) -> list[int]:
        return [4 + len(f) for f in self.free]

    @property
    def extrinsics(self) -> slice:
        start = sum(self.sizes())
        return slice(start, start + 6 * (len(self.free) - 1))

    def unpack(self, theta):
        """([(K, dist)] per camera, (M-1, 6) extrinsics, (V, 6) view poses)."""
        out, at = [], 0
        for cam, n in enumerate(self.sizes()):
            fx, fy, cx, cy = theta[at:at + 4]
            d = self.dist[cam].copy()
            d[self.free[cam]] = theta[at + 4:at + n]
            out.append((np.array([[fx, 0, cx], [0, fy, cy], [0, 0, 1.0]]), d))
            at += n
        ext = self.extrinsics
        return out, theta[ext].reshape(-1, 6), theta[ext.stop:].reshape(-1, 6)


def _residuals_and_jacobian(theta, layout, observations, want_jacobian=True):
    """Residuals (per view, per camera that saw it: its 2n, x and y interleaved) and their analytic Jacobian:
    cv2.projectPoints' derivatives (pose, focal lengths, principal point, distortion) and, for a camera c >= 1,
    whose pose is the view's composed with (r_c, T_c), cv2.composeRT's chain-rule factors.
    ``observations[v]``: [(camera, object points (n, 3), corners (n, 2))] of view v."""
    intrinsics, extrinsics, views = layout.unpack(theta)
    starts = np.cumsum([0] + layout.sizes())
    n_rows = sum(2 * len(uv) for seen in observations for _, _, uv in seen)
    res = np.empty(n_rows)
    J = np.zeros((n_rows, theta.size)) if want_jacobian else None
    row = 0
    for k, ((rv, tv), seen) in enumerate(zip(views.reshape(-1, 2, 3), observations)):
        view = layout.extrinsics.stop + 6 * k
        for cam, obj, uv in seen:
            rows = slice(row, row + 2 * len(uv))
            row = rows.stop
            K, d = intrinsics[cam]
            if cam == 0:
                p, jac = cv2.projectPoints(obj, rv, tv, K, d)
            else:
                r, T = extrinsics[cam - 1, :3], extrinsics[cam - 1, 3:]
                rc, tc, dr3dr1, dr3dt1, dr3dr2, dr3dt2, dt3dr1, dt3dt1, dt3dr2, dt3dt2 = cv2.composeRT(rv, tv, r, T)
                p, jac = cv2.projectPoints(obj, rc, tc, K, d)
            res[rows] = (p.reshape(-1, 2) - uv).ravel()
            if not want_jacobian:
                continue
            start, free = starts[cam], layout.free[cam]
            J[rows, start:start + 4] = jac[:, 6:10]                     # fx, fy, cx, cy
            J[rows, start + 4:start + 4 + len(free)] = jac[:, 10 + free]
            if cam == 0:
                J[rows, view:view + 6] = jac[:, :6]
                continue
            jr, jt = jac[:, :3], jac[:, 3:6]
            ext = layout.extrinsics.start + 6 * (cam - 1)
            J[rows, ext:ext + 3] = jr @ dr3dr2 + jt @ dt3dr2
            J[rows, ext + 3:ext + 6] = jr @ dr3dt2 + jt @ dt3dt2
            J[rows, view:view + 3] = jr @ dr3dr1 + jt @ dt3dr1
            J[rows, view + 3:view + 6] = jr @ dr3dt1 + jt @ dt3dt1
    return res, J


def residuals(theta, layout, observations) -> np.ndarray:
    """The joint solve's residuals at ``theta`` (px)."""
    return _residuals_and_jacobian(theta, layout, observations, want_jacobian=False)[0]


def _masks(corners, n_points: int, n_views: int) -> np.ndarray:
    """(M, V, N) bool: which corners each camera detected in each view (finite rows; None: none)."""
    out = np.zeros((len(corners), n_views, n_points), bool)
    for c, per_view in enumerate(corners):
        if len(per_view) != n_views:
            raise ValueError(f"camera {c}: corners for {len(per_view)} views, camera 0 has {n_views}")
        for v, uv in enumerate(per_view):
            if uv is None:
                continue
            uv = np.asarray(uv, np.float64).reshape(-1, 2)
            if len(uv) != n_points:
                raise ValueError(f"camera {c}, view {v}: {len(uv)} corner rows for a board of {n_points} "
                                 "(mark an undetected corner with NaN)")
            out[c, v] = np.isfinite(uv).all(axis=1)
    return out


def _pairwise_start(obj, uv, mask, intrinsics, image_size):
    """Every camera's (R_c, T_c) relative to camera 0 from cv2.stereoCalibrate (intrinsics held) against the
    already placed camera it shares most views with (at least MIN_POINTS common corners), composed to camera 0."""
    n_cams = len(intrinsics)
    placed = {0: (np.eye(3), np.zeros(3))}
    while len(placed) < n_cams:
        best = None
        for k in (k for k in range(n_cams) if k not in placed):
            for j in sorted(placed):
                shared = [v for v in range(mask.shape[1]) if (mask[j, v] & mask[k, v]).sum() >= MIN_POINTS]
                if best is None or len(shared) > len(best[2]):
                    best = (j, k, shared)
        j, k, shared = best
        if len(shared) < 2:
            raise ValueError(f"camera {k} shares fewer than 2 views (with {MIN_POINTS}+ common corners) with the "
                             "other cameras: its extrinsics have no start")
        common = [mask[j, v] & mask[k, v] for v in shared]
        _, _, _, _, _, R, T, _, _ = cv2.stereoCalibrate(
            [obj[m].astype(np.float32) for m in common],
            [uv[j][v][m].astype(np.float32) for v, m in zip(shared, common)],
            [uv[k][v][m].astype(np.float32) for v, m in zip(shared, common)],
            *intrinsics[j], *intrinsics[k], tuple(int(s) for s in image_size), flags=cv2.CALIB_FIX_INTRINSIC,
            criteria=(cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 200, 1e-12))
        R_j, T_j = placed[j]
        placed[k] = (R @ R_j, R @ T_j + T.ravel())
    return [placed[c] for c in range(n_cams)]


def rig_calibrate(object_points, corners, intrinsics, image_size, names=None, cameras=None) -> RigCalibration:
    """The joint solve of M >= 2 cameras (module docstring). ``object_points`` (N, 3) board frame, metres;
    ``corners[c][v]``: camera c's detections in view v, (N, 2) px in object_points' order with NaN rows for the
    corners it did not detect, or None where it did not see the board; ``intrinsics[c]``: (K, dist) of camera c's
    own calibration (OpenCV's distortion vector, any length it takes), the start; ``image_size`` (W, H)."""
    from scipy.optimize import least_squares

    obj = np.asarray(object_points, np.float64).reshape(-1, 3)
    if len(corners) < 2 or len(corners) != len(intrinsics):
        raise ValueError(f"a rig solve needs corners and intrinsics of 2 or more cameras; got {len(corners)} and "
                         f"{len(intrinsics)}")
    n_views = len(corners[0])
    mask = _masks(corners, len(obj), n_views)
    uv = [[np.asarray(c, np.float64).reshape(-1, 2) if c is not None else None for c in per_view]
          for per_view in corners]
    intr = [(np.asarray(K, np.float64), np.asarray(d, np.float64).ravel()) for K, d in intrinsics]
    names = list(names) if names is not None else [f"view_{k:03d}" for k in range(n_views)]
    cameras = list(cameras) if cameras is not None else [f"camera_{c}" for c in range(len(corners))]
    if len(names) != n_views or len(cameras) != len(corners):
        raise ValueError(f"{len(names)} view names for {n_views} views, {len(cameras)} camera names for "
                         f"{len(corners)} cameras")
    start = _pairwise_start(obj, uv, mask, intr, image_size)
    layout = _Layout(tuple(d for _, d in intr), tuple(np.flatnonzero(d) for _, d in intr))
    theta0 = []
    for (K, d), free in zip(intr, layout.free):
        theta0 += [np.array([K[0, 0], K[1, 1], K[0, 2], K[1, 2]]), d[free]]
    for R, T in start[1:]:
        theta0 += [cv2.Rodrigues(R)[0].ravel(), T]
    observations = []
    for v in range(n_views):
        observations.append([(c, obj[mask[c, v]], uv[c][v][mask[c, v]]) for c in range(len(intr))
                             if mask[c, v].any()])
        c = next((c for c in range(len(intr)) if mask[c, v].sum() >= MIN_POINTS), None)
        if c is None:
            raise ValueError(f"view {names[v]!r}: no camera detected {MIN_POINTS} or more corners")
        _, rv, tv = cv2.solvePnP(obj[mask[c, v]], uv[c][v][mask[c, v]], *intr[c], flags=cv2.SOLVEPNP_ITERATIVE)
        if c > 0:  # camera c's pose of the board, moved to camera 0: R_v = R_c^T R_cv, t_v = R_c^T (t_cv - T_c)
            R_c, T_c = start[c]
            rv = cv2.Rodrigues(R_c.T @ cv2.Rodrigues(rv)[0])[0]
            tv = R_c.T @ (tv.ravel() - T_c)
        theta0 += [rv.ravel(), tv.ravel()]
    theta0 = np.concatenate(theta0)
    args = (layout, observations)
    fit = least_squares(residuals, theta0, jac=lambda th, *a: _residuals_and_jacobian(th, *a)[1], args=args,
                        method="lm", xtol=1e-15, ftol=1e-15, gtol=1e-15, max_nfev=100 * len(theta0))
    theta = fit.x
    res, J = _residuals_and_jacobian(theta, *args)
    if res.size <= theta.size:
        raise ValueError(f"a rig solve needs more corner coordinates ({res.size}) than parameters ({theta.size})")
    scale = np.linalg.norm(J, axis=0)
    Js = J / scale
    JTJ = Js.T @ Js
    eig = np.linalg.eigvalsh(JTJ)
    sigma2 = float(res @ res) / (res.size - theta.size)
    cov = sigma2 * np.linalg.inv(JTJ) / np.outer(scale, scale)
    fitted, ext, poses = layout.unpack(theta)
    pnames = []
    for cam, free in zip(cameras, layout.free):
        pnames += [f"{cam}.{p}" for p in ("fx", "fy", "cx", "cy")] + [f"{cam}.{DIST_NAMES[i]}" for i in free]
    for cam in cameras[1:]:
        pnames += [f"{cam}.{p}" for p in POSE_PARAMETERS]
    for view in names:
        pnames += [f"{view}.{p}" for p in POSE_PARAMETERS]
    return RigCalibration(cameras=cameras, views=names, rvecs=np.vstack([np.zeros(3), ext[:, :3]]),
                     T=np.vstack([np.zeros(3), ext[:, 3:]]), intrinsics=fitted, poses=poses,
                     seen=mask.any(axis=2), theta=theta, cov=cov, parameter_names=pnames, sigma2=sigma2,
                     rms_px=float(np.sqrt(np.mean(res ** 2))), condition=float(eig[-1] / eig[0]),
                     rvecs_start=np.array([cv2.Rodrigues(R)[0].ravel() for R, _ in start]),
                     T_start=np.array([T for _, T in start]), extrinsics_start=layout.extrinsics.start)


def stereo_calibrate(object_points, corners_a, corners_b, Ka, da, Kb, db, image_size, names=None) -> StereoResult:
    """Extrinsics of camera b relative to camera a from the same views of one board: the joint solve of the two
    (rig_calibrate). ``object_points`` (N, 3) board frame, metres; ``corners_a``, ``corners_b``: per view (N, 2)
    px, same order; (Ka, da), (Kb, db): each camera's own calibration (OpenCV's distortion vector, any length it
    takes), the start of the joint solve."""
    if len(corners_a) != len(corners_b) or len(corners_a) < 2:
        raise ValueError(f"stereo calibration needs at least 2 views seen by both cameras; got {len(corners_a)}")
    return rig_calibrate(object_points, [corners_a, corners_b], [(Ka, da), (Kb, db)], image_size,
                         names=names).pair(0, 1)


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
