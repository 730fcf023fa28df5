"""Checkerboard inner-corner detection with a canonical corner order.

Detectors
- ``"sb"`` (default): cv2.findChessboardCornersSB with EXHAUSTIVE, a localized Radon-transform saddle
  detector [1], whose corners ``refine_saddles`` then refines; only where that finds no board, again with
  NORMALIZE_IMAGE added. SB's own sub-pixel step (ACCURACY) takes 4-6x the time (0.45-0.50 s against
  0.07-0.11 s for a 1.2 MP image) and is superseded by the refinement: with and without it the refined corners
  agree within 1.2e-4 px on the default scene's 20 views and within 6e-5 px on 25 of OpenCV's 26 sample photos
  (0.04 px in one corner of left11.jpg, where the refinement's window differs). It is used when ``sb_refine``
  is off.
  NORMALIZE_IMAGE equalizes the histogram, a strongly non-linear tone map that moves the saddle points of
  blurred, foreshortened corners: on a drawn board it raises the corner error from 0.05 px RMS to
  0.2-1 px RMS (with ACCURACY), and on OpenCV's sample photos the calibration RMS from 0.239 to 0.256 px,
  but it finds boards in some images that the plain call misses (left05.jpg there).
- ``"classic"``: cv2.findChessboardCorners (ADAPTIVE_THRESH | NORMALIZE_IMAGE) followed by cv2.cornerSubPix,
  the pipeline of OpenCV's calibration sample and tutorial, which pass winSize = Size(11, 11) (a half size:
  the window is 23 x 23 px) and stop after 30 iterations or a step below 0.1 px [2]; these are the defaults.
  cornerSubPix solves for the point q where the image gradient g_i at each window pixel p_i is orthogonal to
  p_i - q: sum_i g_i g_i^T (q - p_i) = 0 [3].
  The window must stay inside the board: on a strongly foreshortened board the 23 x 23 px window reaches the
  board's outer edge and pulls the outer corners off (left02.jpg of OpenCV's sample set: up to 7.5 px, which
  makes it the outlier view of OpenCV's published result; subpix_half_window_px=5 avoids that).

16-bit images are mapped linearly to 8 bits for the detectors (0.1th..99.9th percentile -> 0..255, so a dark
linear raw still fills the range); cornerSubPix then refines on the original values as float32, so no
quantisation enters the sub-pixel step.

Canonical order (what every detector's result is converted to): an array (nx * ny, 2) of (x, y) pixels,
row-major with nx corners per row, corner k = (i, j) = (k mod nx, k div nx) matching the board object point
(i * square, j * square, 0). Steps:
1. Layout: a detector may return rows of ny instead of nx corners; the layout whose rows run straight
   (small second differences along each row) is the right one.
2. Handedness: rows run along +x of the board and successive rows along +y with z into the board, so seen
   from the front the image cross product (row direction) x (column direction) is positive (y points down).
3. The remaining 180-degree ambiguity (nx != ny) is resolved by colour when nx + ny is odd: the first corner
   is the one whose diagonally adjacent outer square is black (equivalently the first inner square, between
   corners (0,0) and (1,1), is dark; a 180-degree turn swaps the colours). This gives the same physical
   corner in every view, and it is the order OpenCV's classic detector returned for all 13 sample images.
   When nx + ny is even the board is colour-symmetric and no image can tell the ends apart; then the first
   row is the one higher in the image (smaller mean y). Square boards (nx == ny) take, of the four
   rotations, the one with the highest first row. Both fallbacks depend on the view: prefer a board with
   nx + ny odd (e.g. 9 x 6).

[1] A. Duda, U. Frese, "Accurate Detection and Localization of Checkerboard Corners for Calibration", BMVC 2018.
[2] OpenCV samples/cpp/calibration.cpp; tutorial "Camera calibration With OpenCV".
[3] W. Foerstner, E. Guelch, "A fast operator for detection and precise location of distinct points, corners
    and centres of circular features", ISPRS Intercommission Workshop, 1987.
"""
from __future__ import annotations

import cv2
import numpy as np

SB_FLAGS = cv2.CALIB_CB_EXHAUSTIVE  # with refine_saddles after it
SB_ACCURACY_FLAGS = SB_FLAGS | cv2.CALIB_CB_ACCURACY  # without
NORMALIZE = cv2.CALIB_CB_NORMALIZE_IMAGE
CLASSIC_FLAGS = cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE
METHODS = ("sb", "classic")
REFINE_SIGMA_PX = 1.0


def detect_checkerboard(image: np.ndarray, pattern: tuple[int, int] = (9, 6), method: str = "sb", *,
                        subpix_half_window_px: int = 11, subpix_eps_px: float = 0.1,
                        subpix_max_iter: int = 30, sb_refine: bool = True) -> np.ndarray | None:
    """Inner corners (nx * ny, 2) float64 in canonical order (module docstring), or None if no board is found.

    ``pattern`` = (nx, ny) inner corners per row and per column. The subpix_* arguments apply to "classic":
    cornerSubPix's half window (side 2 h + 1 px) and stopping rule (step below eps px or max_iter iterations).
    """
    nx, ny = _check_pattern(pattern)
    if method not in METHODS:
        raise ValueError(f"detector method {method!r}; allowed: {', '.join(METHODS)}")
    if image.ndim != 2 or image.dtype not in (np.uint8, np.uint16):
        raise ValueError(f"image must be 2-D uint8 or uint16, got {image.dtype} with shape {image.shape}")
    img8 = to_uint8(image)
    if method == "sb":
        flags = SB_FLAGS if sb_refine else SB_ACCURACY_FLAGS
        found, corners = cv2.findChessboardCornersSB(img8, (nx, ny), flags=flags)
        if not found:
            found, corners = cv2.findChessboardCornersSB(img8, (nx, ny), flags=flags | NORMALIZE)
    else:
        found, corners = cv2.findChessboardCorners(img8, (nx, ny), flags=CLASSIC_FLAGS)
    if found and (method == "classic" or sb_refine):
        corners = refine_corners(image, corners, method, subpix_half_window_px=subpix_half_window_px,
                                 subpix_eps_px=subpix_eps_px, subpix_max_iter=subpix_max_iter)
    if not found or corners is None or corners.size != 2 * nx * ny:
        return None
    return canonical_corner_order(corners.reshape(-1, 2).astype(np.float64), (nx, ny), image)


def refine_corners(image: np.ndarray, corners: np.ndarray, method: str = "sb", *, subpix_half_window_px: int = 11,
                   subpix_eps_px: float = 0.1, subpix_max_iter: int = 30) -> np.ndarray:
    """The sub-pixel step of ``detect_checkerboard``'s ``method`` from the corners (N, 2) it starts at, in their
    order: "sb" ``refine_saddles``, "classic" cornerSubPix on the original values (module docstring). Started at
    one image's corners on another image of the same board, it measures how that image's differences move them."""
    if method == "sb":
        return refine_saddles(image, np.asarray(corners).reshape(-1, 2), subpix_half_window_px)
    if subpix_half_window_px < 1:
        raise ValueError(f"subpix_half_window_px must be >= 1, got {subpix_half_window_px}")
    half = int(subpix_half_window_px)
    refine_on = image if image.dtype == np.uint8 else image.astype(np.float32)
    criteria = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_COUNT, subpix_max_iter, subpix_eps_px)
    return cv2.cornerSubPix(refine_on, np.asarray(corners, dtype=np.float32).reshape(-1, 1, 2).copy(),
                            (half, half), (-1, -1), criteria).reshape(-1, 2)


def refine_saddles(image: np.ndarray, corners: np.ndarray, max_half_window_px: int = 11,
                   sigma_px: float = REFINE_SIGMA_PX) -> np.ndarray:
    """cornerSubPix on the image smoothed by a Gaussian of ``sigma_px``, half window a quarter of the smallest
    corner spacing (at most ``max_half_window_px``) so it never reaches a neighbouring corner or the board edge.

    Why: on sharp images (a well-focused lens, box-filtered pixels) both the SB saddle fit and cornerSubPix
    lock to the pixel grid: each edge's gradient lives in one or two pixels, so the estimate snaps towards pixel
    positions. A symmetric blur spreads the gradient over several pixels without moving the saddle point. On
    renders of this project at 1280 x 960 this took the corner error from 0.33 px RMS (SB alone) and 0.08 px
    (cornerSubPix unsmoothed) to 0.04 px RMS.
    """
    pts = np.asarray(corners, dtype=np.float32).reshape(-1, 2)
    gaps = np.linalg.norm(pts[:, None] - pts[None], axis=-1) + np.eye(len(pts), dtype=np.float32) * 1e9
    half = int(np.clip(0.25 * gaps.min(), 2, max_half_window_px))
    smooth = cv2.GaussianBlur(image.astype(np.float32), (0, 0), sigma_px)
    criteria = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_COUNT, 100, 1e-4)
    return cv2.cornerSubPix(smooth, pts.reshape(-1, 1, 2).copy(), (half, half), (-1, -1), criteria).reshape(-1, 2)


def to_uint8(image: np.ndarray) -> np.ndarray:
    """uint8 unchanged; uint16 linearly mapped so its 0.1th..99.9th percentiles span 0..255 (clipped)."""
    if image.dtype == np.uint8:
        return image
    lo, hi = np.percentile(image, (0.1, 99.9))
    scale = 255.0 / max(hi - lo, 1.0)
    return np.clip((image.astype(np.float32) - lo) * scale + 0.5, 0, 255).astype(np.uint8)


def canonical_corner_order(corners: np.ndarray, pattern: tuple[int, int], image: np.ndarray) -> np.ndarray:
    """Reorder detected corners (nx * ny, 2) into the canonical order of the module docstring."""
    nx, ny = _check_pattern(pattern)
    pts = np.asarray(corners, dtype=np.float64).reshape(-1, 2)
    if len(pts) != nx * ny:
        raise ValueError(f"expected {nx * ny} corners for pattern {nx}x{ny}, got {len(pts)}")
    grid = pts.reshape(ny, nx, 2)
    if nx != ny:
        transposed = pts.reshape(nx, ny, 2)  # the detector's rows held ny corners
        if _row_bend(transposed) < _row_bend(grid):
            grid = transposed.transpose(1, 0, 2)
    row_dir, col_dir = grid[0, -1] - grid[0, 0], grid[-1, 0] - grid[0, 0]
    if row_dir[0] * col_dir[1] - row_dir[1] * col_dir[0] < 0:
        grid = grid[:, ::-1]
    if nx == ny:
        grid = min((np.rot90(grid, k) for k in range(4)), key=lambda g: g[0, :, 1].mean())
    elif (nx + ny) % 2 == 1:
        if _first_square_is_bright(grid, image):
            grid = grid[::-1, ::-1]
    elif grid[0, :, 1].mean() > grid[-1, :, 1].mean():
        grid = grid[::-1, ::-1]
    return np.ascontiguousarray(grid.reshape(-1, 2))


def _check_pattern(pattern) -> tuple[int, int]:
    nx, ny = (int(v) for v in pattern)
    if nx < 3 or ny < 3:
        raise ValueError(f"pattern must have at least 3 inner corners each way, got {nx}x{ny}")
    return nx, ny


def _row_bend(grid: np.ndarray) -> float:
    """Largest second difference along rows relative to the median step: ~0 for true rows, ~row length where
    a wrongly shaped row wraps around to the next one."""
    step = np.median(np.linalg.norm(np.diff(grid, axis=1), axis=-1))
    bend = np.linalg.norm(grid[:, 2:] - 2 * grid[:, 1:-1] + grid[:, :-2], axis=-1).max()
    return bend / max(step, 1e-12)


def _first_square_is_bright(grid: np.ndarray, image: np.ndarray) -> bool:
    """Whether inner square (0, 0) is the bright colour: the sign of sum_ab (-1)^(a+b) I_ab over all inner
    squares (squares with a + b even share the colour of square (0, 0)), so shading and a few unreadable
    squares do not matter."""
    quads = np.stack([grid[:-1, :-1], grid[:-1, 1:], grid[1:, 1:], grid[1:, :-1]])  # 4 corners per square
    centre = quads.mean(axis=0)
    # Centre plus points halfway to each corner, averaged: stays inside the square under perspective.
    samples = np.concatenate([centre[None], 0.5 * (quads + centre[None])])
    intensity = _bilinear(image.astype(np.float32), samples.reshape(-1, 2)).reshape(samples.shape[:-1]).mean(0)
    a, b = np.meshgrid(np.arange(intensity.shape[1]), np.arange(intensity.shape[0]))
    return float(np.sum(np.where((a + b) % 2 == 0, 1.0, -1.0) * intensity)) > 0


def _bilinear(image: np.ndarray, xy: np.ndarray) -> np.ndarray:
    """Bilinear samples at (x, y) pixel positions (OpenCV convention), clamped to the image."""
    h, w = image.shape
    x = np.clip(xy[:, 0], 0, w - 1)
    y = np.clip(xy[:, 1], 0, h - 1)
    x0 = np.minimum(np.floor(x).astype(int), w - 2)
    y0 = np.minimum(np.floor(y).astype(int), h - 2)
    fx, fy = x - x0, y - y0
    return ((1 - fy) * ((1 - fx) * image[y0, x0] + fx * image[y0, x0 + 1])
            + fy * ((1 - fx) * image[y0 + 1, x0] + fx * image[y0 + 1, x0 + 1]))
