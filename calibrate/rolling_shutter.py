"""The line delay of a rolling shutter from a board seen in a sequence of frames while the camera moves steadily.

Model (camsim.optics.motion's): row r integrates over [r t_line, r t_line + T] from its frame's start, frame k
starts at k T_frame; the camera's centre c(t) = c_0 + v t (world, m/s) and its camera-to-world rotation
C(t) = C_0 Exp([w]_x t), w in the camera's own frame (rad/s). A corner seen at row v of frame k was imaged at

    tau = k T_frame + v t_line + T / 2          (its row's mid-exposure; the row from where it was detected)

so it projects as pi(K, dist; C(tau)^T (X - c(tau))). The frames' spacing fixes the motion (v, w) and the rows'
delays within a frame fix t_line: with the camera's intrinsics known, a least-squares fit of the 13 numbers
(C_0 as a rotation vector, c_0, v, w, t_line) to every detected corner, started from each frame's global-shutter
pose (solvePnP), gives t_line; its std is the square root of the diagonal of (J^T J)^-1 s^2 (J the residuals'
Jacobian at the solution, s^2 their variance) [1]. Without the frames' spacing the line delay trades off against
the velocity (only their product skews one image), which is why a single frame cannot give it.

[1] L. Oth, P. Furgale, L. Kneip, R. Siegwart, "Rolling shutter camera calibration", CVPR 2013 (Kalibr's rolling
    shutter model: a continuous-time trajectory with a per-row time offset).
"""
from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from . import models


@dataclass(frozen=True)
class LineDelay:
    """The fit: ``line_time_s`` and its ``std_s``, the motion (``velocity_m_per_s`` world, ``angular_velocity_
    rad_per_s`` camera frame), the first frame's pose (``R0`` camera-to-world, ``c0``), the residuals' RMS and the
    number of corners used."""

    line_time_s: float
    std_s: float
    velocity_m_per_s: np.ndarray
    angular_velocity_rad_per_s: np.ndarray
    R0: np.ndarray
    c0: np.ndarray
    rms_px: float
    corners: int


def _exp(w: np.ndarray) -> np.ndarray:
    return cv2.Rodrigues(np.asarray(w, np.float64).reshape(3, 1))[0]


def _exp_many(r: np.ndarray) -> np.ndarray:
    """(N, 3, 3) rotations of the rotation vectors r (N, 3): Rodrigues' formula, I at r = 0."""
    theta = np.linalg.norm(r, axis=1)
    k = r / np.where(theta > 0, theta, 1.0)[:, None]
    Kx = np.zeros((len(r), 3, 3))
    Kx[:, 0, 1], Kx[:, 0, 2], Kx[:, 1, 2] = -k[:, 2], k[:, 1], -k[:, 0]
    Kx[:, 1, 0], Kx[:, 2, 0], Kx[:, 2, 1] = k[:, 2], -k[:, 1], k[:, 0]
    s, c = np.sin(theta)[:, None, None], np.cos(theta)[:, None, None]
    return np.eye(3) + s * Kx + (1 - c) * Kx @ Kx


def estimate(frames, object_points, K, coefficients, model: str = "k1k2p1p2k3", frame_period_s: float = 0.1,
             exposure_time_s: float = 0.0) -> LineDelay:
    """``frames``: per frame (ids, uv) of the detected corners (None: not found), in frame order, ``frame_period_s``
    apart; ``object_points`` (N, 3) board-frame metres (world = board frame); the camera's K and distortion
    (``model``, calibrate.models) held. Needs the board in at least 3 frames."""
    from scipy.optimize import least_squares

    spec = models.get(model)
    K = np.asarray(K, np.float64)
    coefficients = np.asarray(coefficients, np.float64)
    obj = np.asarray(object_points, np.float64)
    rows = [(k, np.asarray(ids, int), np.asarray(uv, np.float64).reshape(-1, 2))
            for k, f in enumerate(frames) if f is not None for ids, uv in [f] if len(ids) >= 6]
    if len(rows) < 3:
        raise ValueError(f"the line delay needs the board in at least 3 frames; it was found in {len(rows)}")
    # start: each frame's global-shutter pose (the camera centre and rotation at its middle row)
    starts = []
    for k, ids, uv in rows:
        xy = models.unproject(spec, K, coefficients, uv)
        ok, rvec, tvec = cv2.solvePnP(obj[ids], xy, np.eye(3), None)
        R = cv2.Rodrigues(rvec)[0]
        starts.append((k, R.T, -R.T @ tvec.ravel()))
    ks = np.array([s[0] for s in starts], float) * frame_period_s
    centres = np.array([s[2] for s in starts])
    v0 = np.polyfit(ks, centres, 1)[0]
    w0 = cv2.Rodrigues(starts[0][1].T @ starts[-1][1])[0].ravel() / max(ks[-1] - ks[0], 1e-12)
    p0 = np.r_[cv2.Rodrigues(starts[0][1])[0].ravel(), centres[0] - v0 * ks[0], v0, w0, 0.0]
    # every corner: its frame's start time plus half the exposure, its row, its board point, where it was seen
    t0 = np.concatenate([np.full(len(ids), k * frame_period_s + exposure_time_s / 2) for k, ids, _ in rows])
    row = np.concatenate([uv[:, 1] for _, _, uv in rows])
    X = np.concatenate([obj[ids] for _, ids, _ in rows])
    seen = np.concatenate([uv for _, _, uv in rows])
    scale = np.r_[np.ones(12), 1e-5]   # t_line in units of 10 us: a well-scaled problem

    def residual(q):
        p = q * scale
        C0, c0, vel, w, line = _exp(p[:3]), p[3:6], p[6:9], p[9:12], p[12]
        tau = t0 + row * line
        C = C0 @ _exp_many(tau[:, None] * w)                       # (N, 3, 3) camera-to-world at each tau
        d = X - (c0 + tau[:, None] * vel)
        Xc = np.einsum("nji,nj->ni", C, d)                         # C^T (X - c(tau))
        return (models.project(spec, K, coefficients, Xc) - seen).ravel()

    sol = least_squares(residual, p0 / scale, method="lm", xtol=1e-14, ftol=1e-14, gtol=1e-14, max_nfev=400)
    r = sol.fun
    m, n = r.size, sol.x.size
    s2 = float(r @ r) / max(m - n, 1)
    J = sol.jac
    cov = np.linalg.pinv(J.T @ J) * s2
    p = sol.x * scale
    return LineDelay(line_time_s=float(p[12]), std_s=float(np.sqrt(cov[12, 12]) * scale[12]),
                     velocity_m_per_s=p[6:9], angular_velocity_rad_per_s=p[9:12], R0=_exp(p[:3]), c0=p[3:6],
                     rms_px=float(np.sqrt(np.mean(r.reshape(-1, 2) ** 2) * 2)), corners=m // 2)
