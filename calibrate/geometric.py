"""Geometric calibration from views of a planar checkerboard (Zhang's method [1] as implemented by OpenCV).

cv2.calibrateCameraExtended initialises K from the plane homographies, then minimises with Levenberg-Marquardt
the reprojection error sum_v sum_i || u_vi - pi(K, dist, R_v, t_v; X_i) ||^2 over K, the 5 distortion
coefficients (camera_model) and the per-view poses. The standard deviations it returns are the square roots of
the diagonal of sigma^2 (J^T J)^-1 with sigma^2 = (residual sum of squares) / (2 N - n_params): they assume
independent, equal corner noise and say nothing about detector bias.

RMS errors are per corner: sqrt(sum ||residual||^2 / N), overall and per view (OpenCV's convention).

[1] Z. Zhang, "A flexible new technique for camera calibration", IEEE TPAMI 22(11), 1330-1334, 2000.
"""
from __future__ import annotations

import contextlib
from dataclasses import dataclass

import cv2
import numpy as np

from camsim.optics.targets import object_points

from .camera_model import CameraModel, View

INTRINSIC_NAMES = ("fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2", "k3")
CRITERIA = (cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 100, 1e-12)
# Flags that leave the 5-coefficient model or need an initial K that this interface does not take.
_REJECTED_FLAGS = {
    "CALIB_RATIONAL_MODEL": cv2.CALIB_RATIONAL_MODEL,
    "CALIB_THIN_PRISM_MODEL": cv2.CALIB_THIN_PRISM_MODEL,
    "CALIB_TILTED_MODEL": cv2.CALIB_TILTED_MODEL,
    "CALIB_USE_INTRINSIC_GUESS": cv2.CALIB_USE_INTRINSIC_GUESS,
}


@dataclass
class GeometricResult:
    """Calibration estimate with OpenCV's standard deviations. Per-view arrays are indexed like ``names``."""

    image_size: tuple[int, int]
    pattern: tuple[int, int]
    square_m: float
    flags: int
    names: list[str]
    K: np.ndarray                 # 3x3, px
    dist: np.ndarray              # [k1, k2, p1, p2, k3]
    std_intrinsics: np.ndarray    # std of INTRINSIC_NAMES (px, then dimensionless)
    rvecs: np.ndarray             # (n, 3) Rodrigues vectors, rad
    R: np.ndarray                 # (n, 3, 3) world -> camera
    t: np.ndarray                 # (n, 3) m
    std_rvecs: np.ndarray         # (n, 3) rad
    std_t: np.ndarray             # (n, 3) m
    per_view_rms_px: np.ndarray   # (n,)
    rms_px: float
    outliers: np.ndarray          # (n,) bool, flag_outliers(per_view_rms_px)
    corners: list[np.ndarray]     # the (N, 2) detections used, px

    @property
    def std(self) -> dict[str, float]:
        return dict(zip(INTRINSIC_NAMES, map(float, self.std_intrinsics)))

    @property
    def values(self) -> dict[str, float]:
        return dict(zip(INTRINSIC_NAMES, map(float, intrinsic_vector(self.K, self.dist))))

    def to_camera_model(self) -> CameraModel:
        return CameraModel(
            self.image_size, self.K, self.dist,
            [View(n, R, t) for n, R, t in zip(self.names, self.R, self.t)],
            board={"inner_corners": list(self.pattern), "square_mm": self.square_m * 1e3},
        )


def intrinsic_vector(K: np.ndarray, dist: np.ndarray) -> np.ndarray:
    """[fx, fy, cx, cy, k1, k2, p1, p2, k3] (the order of INTRINSIC_NAMES and of OpenCV's std output)."""
    return np.r_[K[0, 0], K[1, 1], K[0, 2], K[1, 2], np.asarray(dist).reshape(-1)[:5]]


def board_object_points(pattern: tuple[int, int], square_m: float) -> np.ndarray:
    """Inner corner (i, j) at (i * square, j * square, 0) m, row-major: index k = j * nx + i (float32, N x 3;
    camsim.optics.targets.object_points)."""
    return object_points(pattern, square_m).astype(np.float32)


@contextlib.contextmanager
def single_threaded():
    """One thread for BLAS (threadpoolctl) and OpenCV while estimating: the sums of the solver then run in one
    order, so the same corners give the same bits on any number of cores."""
    from threadpoolctl import threadpool_limits

    threads = cv2.getNumThreads()
    cv2.setNumThreads(1)
    try:
        with threadpool_limits(limits=1):
            yield
    finally:
        cv2.setNumThreads(threads)


def flag_outliers(per_view_rms_px: np.ndarray, factor: float = 3.0, z: float = 5.0) -> np.ndarray:
    """Views whose RMS error exceeds max(factor * median, median + z * 1.4826 * MAD).

    1.4826 * MAD estimates the standard deviation of Gaussian data robustly [2]. The factor of the median sets
    the floor: well-detected views differ in blur and scale, so their RMS errors spread by up to about 2x
    (0.16-0.46 px in OpenCV's sample set), while a failed detection or a model breakdown gives several times
    the median (left02.jpg there: 6x).

    [2] P. J. Rousseeuw, C. Croux, "Alternatives to the median absolute deviation", JASA 88(424), 1993.
    """
    e = np.asarray(per_view_rms_px, dtype=np.float64)
    med = np.median(e)
    mad = np.median(np.abs(e - med))
    return e > max(factor * med, med + z * 1.4826 * mad)


def calibrate_camera(corners_per_view: list[np.ndarray], image_size: tuple[int, int], pattern: tuple[int, int],
                     square_m: float, flags: int = 0, fix_aspect_ratio: bool = False,
                     names: list[str] | None = None) -> GeometricResult:
    """Calibrate K, the 5 distortion coefficients and one pose per view from canonical-order corners.

    ``image_size`` (W, H) px; ``pattern`` (nx, ny) inner corners; ``square_m`` square side in metres;
    ``flags`` cv2.CALIB_* (FIX_PRINCIPAL_POINT, ZERO_TANGENT_DIST, FIX_K1..3, ...). ``fix_aspect_ratio``
    adds CALIB_FIX_ASPECT_RATIO with fx / fy = 1: OpenCV then estimates fy and sets fx = fy, so the std of
    fx is that of fy (times the ratio) rather than the 0 OpenCV reports for the tied parameter.
    """
    nx, ny = pattern
    n_views = len(corners_per_view)
    names = list(names) if names is not None else [f"view_{k:03d}" for k in range(n_views)]
    if len(names) != n_views:
        raise ValueError(f"{len(names)} names for {n_views} views")
    if n_views < 3:
        raise ValueError(f"calibration needs at least 3 views of the board, got {n_views}")
    bad = [name for name, value in _REJECTED_FLAGS.items() if flags & value]
    if bad:
        raise ValueError(f"flags {bad} are not supported: the model is [k1, k2, p1, p2, k3] and K is "
                         "initialised from the homographies")
    if fix_aspect_ratio:
        flags |= cv2.CALIB_FIX_ASPECT_RATIO
    image_points = []
    for name, c in zip(names, corners_per_view):
        c = np.asarray(c, dtype=np.float32).reshape(-1, 1, 2)
        if len(c) != nx * ny:
            raise ValueError(f"view {name!r}: {len(c)} corners, pattern {nx}x{ny} needs {nx * ny}")
        image_points.append(c)
    obj = board_object_points(pattern, square_m)

    K0 = np.eye(3)  # with FIX_ASPECT_RATIO OpenCV keeps fx / fy of this matrix: 1
    with single_threaded():
        rms, K, dist, rvecs, tvecs, std_int, std_ext, per_view = cv2.calibrateCameraExtended(
            [obj] * n_views, image_points, tuple(int(v) for v in image_size), K0, np.zeros(5),
            flags=flags, criteria=CRITERIA)

    std_int = std_int.reshape(-1)[:9].copy()
    if flags & cv2.CALIB_FIX_ASPECT_RATIO:
        std_int[0] = std_int[1] * K[0, 0] / K[1, 1]
    std_ext = std_ext.reshape(n_views, 6)
    rvecs = np.array([r.reshape(3) for r in rvecs])
    per_view = per_view.reshape(-1).astype(np.float64)
    return GeometricResult(
        image_size=tuple(int(v) for v in image_size), pattern=(nx, ny), square_m=float(square_m),
        flags=int(flags), names=names, K=K, dist=dist.reshape(-1)[:5], std_intrinsics=std_int,
        rvecs=rvecs, R=np.array([cv2.Rodrigues(r)[0] for r in rvecs]),
        t=np.array([t.reshape(3) for t in tvecs]), std_rvecs=std_ext[:, :3].copy(), std_t=std_ext[:, 3:].copy(),
        per_view_rms_px=per_view, rms_px=float(rms), outliers=flag_outliers(per_view),
        corners=[c.reshape(-1, 2).astype(np.float64) for c in image_points],
    )
