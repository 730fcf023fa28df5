"""Lens distortion models a geometric calibration can fit, and the one projection they share.

Every model is a pinhole camera K = [[fx, 0, cx], [0, fy, cy], [0, 0, 1]] (OpenCV's pixel convention) with one of
these maps from the normalized image point (x, y) = (X_c / Z_c, Y_c / Z_c) to the distorted point (x', y') [1, 2]:

    k1k2, k1k2p1p2, k1k2p1p2k3   Brown-Conrady with the named coefficients free (the others 0):
        x' = x (1 + k1 r^2 + k2 r^4 + k3 r^6) + 2 p1 x y + p2 (r^2 + 2 x^2),  y' likewise (camera_model)
    rational                     OpenCV's rational model: the radial factor becomes
        (1 + k1 r^2 + k2 r^4 + k3 r^6) / (1 + k4 r^2 + k5 r^4 + k6 r^6)
    thin_prism                   Brown-Conrady k1, k2, p1, p2, k3 plus the thin-prism terms
        x' += s1 r^2 + s2 r^4,  y' += s3 r^2 + s4 r^4   (k4..k6 held at 0)
    fisheye                      Kannala-Brandt [3] (cv2.fisheye): theta = atan(r),
        theta_d = theta (1 + k1 theta^2 + k2 theta^4 + k3 theta^6 + k4 theta^8),  (x', y') = theta_d / r (x, y)

The coefficient vector of each model is in OpenCV's order: 4 (k1, k2, p1, p2), 5 (.., k3), 8 (.., k4, k5, k6) or
12 (.., s1, s2, s3, s4) values for cv2.projectPoints, 4 (k1..k4) for cv2.fisheye. ``project`` is the one place
that projects with a model's coefficients, with the Jacobian OpenCV returns.

[1] D. C. Brown, "Decentering distortion of lenses", Photogrammetric Engineering 32(3), 444-462, 1966.
[2] OpenCV calib3d documentation, "Camera Calibration and 3D Reconstruction" (distortion models, flags).
[3] J. Kannala, S. S. Brandt, "A generic camera model and calibration method for conventional, wide-angle, and
    fish-eye lenses", IEEE TPAMI 28(8), 1335-1340, 2006.
"""
from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

# Coefficient names of OpenCV's full vectors.
BROWN_ORDER = ("k1", "k2", "p1", "p2", "k3", "k4", "k5", "k6", "s1", "s2", "s3", "s4")
FISHEYE_ORDER = ("k1", "k2", "k3", "k4")
K_NAMES = ("fx", "fy", "cx", "cy")


@dataclass(frozen=True)
class Model:
    """A distortion model: its coefficient names (OpenCV's order, the length of the vector OpenCV takes) and the
    names free by default (the others of ``coefficients`` held at 0)."""

    name: str
    coefficients: tuple[str, ...]
    free: tuple[str, ...]
    fisheye: bool = False
    description: str = ""

    @property
    def n_coefficients(self) -> int:
        return len(self.coefficients)


MODELS: dict[str, Model] = {m.name: m for m in (
    Model("k1k2", BROWN_ORDER[:5], ("k1", "k2"), description="radial k1, k2"),
    Model("k1k2p1p2", BROWN_ORDER[:5], ("k1", "k2", "p1", "p2"), description="radial k1, k2; tangential p1, p2"),
    Model("k1k2p1p2k3", BROWN_ORDER[:5], BROWN_ORDER[:5], description="OpenCV's 5 coefficients"),
    Model("rational", BROWN_ORDER[:8], BROWN_ORDER[:8], description="OpenCV's rational model k1-k6, p1, p2"),
    Model("thin_prism", BROWN_ORDER, BROWN_ORDER[:5] + BROWN_ORDER[8:],
          description="5 coefficients plus thin prism s1-s4"),
    Model("fisheye", FISHEYE_ORDER, FISHEYE_ORDER, fisheye=True, description="Kannala-Brandt k1-k4 (cv2.fisheye)"),
)}
# ``auto``'s ways of choosing among the candidates (geometric.choose_model): by BIC, or keeping every term whose
# omission could move the pinhole parameters (geometric.omitted_shift)
AUTO_CHOICES = {"auto": "bic", "auto_pinhole": "pinhole_shift"}
MODEL_CHOICES = (*MODELS, *AUTO_CHOICES)
# What ``auto`` chooses among: the nested Brown-Conrady chain k1k2 < k1k2p1p2 < k1k2p1p2k3 < rational. Chosen
# explicitly only: thin_prism (its s1, s3 trade against the principal point and p1, p2: on Zhang's five images BIC
# prefers it by 5 while it moves cx by 30 px, 6 of its sigma).
AUTO_CANDIDATES = ("k1k2", "k1k2p1p2", "k1k2p1p2k3", "rational")
# fisheye (another projection, not nested; BIC compares non-nested fits as well) joins auto's candidates only on
# wide-angle data: a corner whose ray is this far or farther from the optical axis under the fisheye fit (a field
# of view of 120 degrees or more, where the rectilinear r = tan(theta) the Brown models distort grows fast). On
# narrower data a KB polynomial mimics a distorted rectilinear lens well enough to win BIC for a lens that is
# none. The rule looks at the corners only, never at a truth.
AUTO_FISHEYE_MIN_ANGLE_DEG = 60.0
# Names ``fix`` takes per model: OpenCV fixes the principal point, p1/p2 and s1..s4 only together.
FIX_GROUPS = {"cx": ("cx", "cy"), "cy": ("cx", "cy"), "p1": ("p1", "p2"), "p2": ("p1", "p2"),
              "s1": ("s1", "s2", "s3", "s4"), "s2": ("s1", "s2", "s3", "s4"), "s3": ("s1", "s2", "s3", "s4"),
              "s4": ("s1", "s2", "s3", "s4")}


def get(name: str) -> Model:
    if name not in MODELS:
        raise ValueError(f"unknown distortion model {name!r}; choose one of {', '.join(MODEL_CHOICES)}")
    return MODELS[name]


def fixable(model: Model) -> tuple[str, ...]:
    """The names ``fix`` accepts for ``model``: cx, cy and its free coefficients."""
    return ("cx", "cy", *model.free)


def check_fix(model: Model, fix) -> tuple[str, ...]:
    """``fix`` (names) as a tuple in canonical order, or ValueError naming what is wrong: a name not free in the
    model, or half of a group OpenCV fixes only together (cx with cy, p1 with p2, s1..s4)."""
    fix = tuple(fix or ())
    allowed = fixable(model)
    bad = [n for n in fix if n not in allowed]
    if bad:
        raise ValueError(f"cannot fix {', '.join(map(repr, bad))} in model {model.name!r}; it can fix "
                         f"{', '.join(allowed)}")
    for n in fix:
        missing = [m for m in FIX_GROUPS.get(n, ()) if m not in fix]
        if missing:
            raise ValueError(f"{n} can only be fixed together with {', '.join(missing)} (OpenCV fixes "
                             f"{'/'.join(FIX_GROUPS[n])} together)")
    order = ("cx", "cy", *model.coefficients)
    return tuple(n for n in order if n in fix)


def opencv_flags(model: Model, fix=()) -> int:
    """cv2.CALIB_* (or cv2.fisheye.CALIB_*) flags that fit ``model`` with ``fix`` held: for Brown models the model
    flags plus FIX_K*, FIX_TANGENT_DIST (p1 = p2 = 0: ZERO_TANGENT_DIST), FIX_S1_S2_S3_S4, FIX_PRINCIPAL_POINT
    for every coefficient the model or ``fix`` holds."""
    held = set(model.coefficients) - set(model.free) | set(fix)
    if model.fisheye:
        flags = cv2.fisheye.CALIB_RECOMPUTE_EXTRINSIC | cv2.fisheye.CALIB_FIX_SKEW
        for k in range(1, 5):
            if f"k{k}" in held:
                flags |= getattr(cv2.fisheye, f"CALIB_FIX_K{k}")
        if "cx" in held:
            flags |= cv2.fisheye.CALIB_FIX_PRINCIPAL_POINT
        return flags
    flags = 0
    if model.n_coefficients >= 8:
        flags |= cv2.CALIB_RATIONAL_MODEL
    if model.n_coefficients >= 12:
        flags |= cv2.CALIB_THIN_PRISM_MODEL
    for k in range(1, 7):
        if f"k{k}" in held:
            flags |= getattr(cv2, f"CALIB_FIX_K{k}")
    if "p1" in held:
        flags |= cv2.CALIB_ZERO_TANGENT_DIST
    if "s1" in held and model.n_coefficients >= 12:
        flags |= cv2.CALIB_FIX_S1_S2_S3_S4
    if "cx" in held:
        flags |= cv2.CALIB_FIX_PRINCIPAL_POINT
    return flags


def held_by_flags(model: Model, flags: int) -> set[str]:
    """The intrinsic names (fx, fy, cx, cy and coefficients) that cv2.calibrateCamera's ``flags`` hold fixed in
    ``model`` (fx and fy are never held: CALIB_FIX_FOCAL_LENGTH needs an initial K; an aspect ratio ties them)."""
    held = set(model.coefficients) - set(model.free)
    if model.fisheye:
        return held
    for k in range(1, 7):
        if flags & getattr(cv2, f"CALIB_FIX_K{k}"):
            held.add(f"k{k}")
    if flags & cv2.CALIB_ZERO_TANGENT_DIST:
        held |= {"p1", "p2"}
    if flags & cv2.CALIB_FIX_S1_S2_S3_S4:
        held |= {"s1", "s2", "s3", "s4"}
    if flags & cv2.CALIB_FIX_PRINCIPAL_POINT:
        held |= {"cx", "cy"}
    return held & ({"cx", "cy"} | set(model.coefficients))


def to_brown5(model: Model, coefficients: np.ndarray) -> np.ndarray | None:
    """[k1, k2, p1, p2, k3] of the coefficients when the model is a 5-coefficient Brown-Conrady one (or its other
    coefficients are 0), else None."""
    c = np.asarray(coefficients, dtype=np.float64).reshape(-1)
    if model.fisheye:
        return None
    if np.any(c[5:] != 0):
        return None
    return c[:5].copy()


def project(model: Model, K: np.ndarray, coefficients: np.ndarray, points: np.ndarray, rvec=None, tvec=None,
            jacobian: bool = False):
    """Pixels (N, 2) of ``points`` (N, 3) in the board/world frame (camera frame when rvec, tvec are None), and
    with ``jacobian`` the (2N, 6 + 4 + n) Jacobian in the column order [rvec(3), tvec(3), fx, fy, cx, cy,
    coefficients(n)], rows (u_0, v_0, u_1, ...): cv2.projectPoints's order; cv2.fisheye's is rearranged to it."""
    pts = np.ascontiguousarray(np.asarray(points, dtype=np.float64).reshape(-1, 1, 3))
    rvec = np.zeros(3) if rvec is None else np.asarray(rvec, dtype=np.float64).reshape(3)
    tvec = np.zeros(3) if tvec is None else np.asarray(tvec, dtype=np.float64).reshape(3)
    K = np.asarray(K, dtype=np.float64)
    c = np.asarray(coefficients, dtype=np.float64).reshape(-1)
    if model.fisheye:
        uv, J = cv2.fisheye.projectPoints(pts, rvec, tvec, K, c, alpha=0.0)
        uv = uv.reshape(-1, 2)
        if jacobian:   # fisheye order: fx, fy, cx, cy, k1..k4, rvec, tvec, alpha
            J = np.concatenate([J[:, 8:14], J[:, 0:4], J[:, 4:8]], axis=1)
    else:
        uv, J = cv2.projectPoints(pts, rvec, tvec, K, c)
        uv = uv.reshape(-1, 2)
    return (uv, np.asarray(J, dtype=np.float64)) if jacobian else uv


UNDISTORT_CRITERIA = (cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 100, 1e-12)
FISHEYE_ROUND_TRIP_PX = 1e-3


def unproject(model: Model, K: np.ndarray, coefficients: np.ndarray, pixels: np.ndarray) -> np.ndarray:
    """Normalized image points (N, 2) (x, y), the ray (x, y, 1) in the camera frame, of ``pixels`` (N, 2):
    the model's distortion inverted iteratively to convergence (cv2.undistortPoints / cv2.fisheye.undistortPoints).
    A fisheye pixel whose ray is not in front of the lens plane (theta >= 90 degrees: no (x, y, 1) exists; OpenCV
    returns the mirrored point) or that does not invert is NaN: kept are those whose (x, y, 1) projects back
    within FISHEYE_ROUND_TRIP_PX."""
    pts = np.asarray(pixels, dtype=np.float64).reshape(-1, 1, 2)
    K = np.asarray(K, dtype=np.float64)
    c = np.asarray(coefficients, dtype=np.float64).reshape(-1)
    if not model.fisheye:
        return cv2.undistortPoints(pts, K, c, criteria=UNDISTORT_CRITERIA).reshape(-1, 2)
    xy = cv2.fisheye.undistortPoints(pts, K, c, criteria=UNDISTORT_CRITERIA).reshape(-1, 2)
    with np.errstate(invalid="ignore", over="ignore"):
        back = project(model, K, c, np.c_[xy, np.ones(len(xy))])
        ok = np.linalg.norm(back - pts.reshape(-1, 2), axis=1) <= FISHEYE_ROUND_TRIP_PX
    return np.where(ok[:, None], xy, np.nan)
