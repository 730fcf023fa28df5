"""Geometry of the coded calibration boards (no renderer, no OpenCV): ChArUco and Kalibr's AprilGrid.

Every board lives in camsim's target frame (``camsim.optics.targets``): x along the board's columns, y down its
rows, z into the board, the printed face towards -z. The texture the renderer draws (``renderer.targets``) and
the object points below come from the same numbers, so every marker and corner is where its object point says.

ChArUco (OpenCV's ``cv2.aruco.CharucoBoard``, non-legacy layout of OpenCV >= 4.6 [1]): ``squares`` = (X, Y)
squares of side s; square (a, b) (column a, row b, from the top-left) is black when a + b is even; the white
squares hold ArUco markers of side m centred in them, marker k in the k-th white square in row-major order
(ids ``first_id`` + k). Origin at the board's top-left outer corner, so

    chessboard corner k = (i, j), i = k mod (X - 1), j = k div (X - 1):  ((i + 1) s, (j + 1) s, 0)
    marker k in square (a, b):  corners (a s + (s -/+ m)/2, b s + (s -/+ m)/2, 0) clockwise from top-left

as ``CharucoBoard.getChessboardCorners()`` and ``getObjPoints()`` return them (tests/optics/test_boards.py checks).

AprilGrid (Kalibr's ``GridCalibrationTargetAprilgrid`` [2]): ``tags`` = (C, R) AprilTag 36h11 tags of side T
(edge to edge of the black border: 8 cells of T/8, 6 x 6 data bits inside a one-cell black border), spacing
g = ``tag_spacing`` T between tags. Kalibr numbers the 4 C R corners row by row from the bottom-left, in its
frame with y up:

    point r (2 C) + c:  X = (c div 2)(1 + tag_spacing) T + (c mod 2) T,  Y = (r div 2)(1 + tag_spacing) T + (r mod 2) T

and tag id i (``first_id`` + i) sits at tag column i mod C, tag row i div C from the bottom; its corners, as
Kalibr's detector stores them, are points base, base + 1, base + 2 C + 1, base + 2 C (bottom-left, bottom-right,
top-right, top-left) with base = (i div C) 4 C + (i mod C) 2. camsim's frame is Kalibr's turned 180 degrees
about x (y down, z into the board): (x, y, z) = (X, -Y, 0), so the grid occupies y in [-H, 0] with
H = R T + (R - 1) g and tag 0 is printed at the bottom-left, as in Kalibr's PDFs. A Kalibr pose of the target
is camsim's times that turn: R_kalibr = R_camsim diag(1, -1, -1).

Exact drawing: the texture has square texels and nearest lookup, so every edge must fall on a texel boundary:
``texels_per_unit`` finds the smallest whole number of texels per square (ChArUco) or per tag cell (AprilGrid)
that puts the marker cells and the gaps on whole texels, or says why none up to MAX_TEXELS does.

[1] OpenCV, objdetect module, "Detection of ChArUco Boards" and cv::aruco::CharucoBoard (4.6+ layout).
[2] Kalibr, aslam_cv/aslam_cameras_april/src/GridCalibrationTargetAprilgrid.cpp (createGridPoints,
    computeObservation); wiki "Calibration targets" (tagSize edge to edge, tagSpacing a ratio of tagSize).
"""
from __future__ import annotations

import numpy as np

# OpenCV's predefined dictionaries: name -> (data bits per side, number of markers) (checked against cv2.aruco).
ARUCO_DICTIONARIES: dict[str, tuple[int, int]] = {
    **{f"DICT_{b}X{b}_{n}": (b, n) for b in (4, 5, 6, 7) for n in (50, 100, 250, 1000)},
    "DICT_ARUCO_ORIGINAL": (5, 1024), "DICT_APRILTAG_16h5": (4, 30), "DICT_APRILTAG_25h9": (5, 35),
    "DICT_APRILTAG_36h10": (6, 2320), "DICT_APRILTAG_36h11": (6, 587), "DICT_ARUCO_MIP_36h12": (6, 250),
}
APRILGRID_DICTIONARY = "DICT_APRILTAG_36h11"
APRILTAG_CELLS = 8          # 6 data bits + a one-cell black border each side
MAX_TEXELS = 64             # per square / per cell: keeps the texture small (a 10 x 7 board at 64: 640 x 448)
_TOL = 1e-7


def texels_per_unit(fractions, max_texels: int = MAX_TEXELS) -> int | None:
    """Smallest k in 1..max_texels with k f a whole number (within 1e-7) for every f in ``fractions``, else None."""
    f = np.asarray(fractions, dtype=np.float64)
    for k in range(1, max_texels + 1):
        if np.all(np.abs(k * f - np.round(k * f)) < _TOL * max(1.0, k)):
            return k
    return None


# --- ChArUco ----------------------------------------------------------------------------------------------------

def charuco_marker_count(squares) -> int:
    """Markers on a ChArUco board of (X, Y) squares: the white squares, floor(X Y / 2)."""
    return (int(squares[0]) * int(squares[1])) // 2


def charuco_white_squares(squares) -> np.ndarray:
    """(n_markers, 2) [column, row] of the white squares (a + b odd) in row-major order: marker k's square."""
    nx, ny = (int(v) for v in squares)
    b, a = np.mgrid[0:ny, 0:nx]
    white = (a + b) % 2 == 1
    return np.stack([a[white], b[white]], axis=1)


def charuco_corner_points(squares, square_m: float) -> np.ndarray:
    """( (X-1)(Y-1), 3) chessboard corners, id order (row-major, x fastest), metres in the board frame."""
    nx, ny = (int(v) for v in squares)
    j, i = np.mgrid[0:ny - 1, 0:nx - 1]
    return np.stack([(i.ravel() + 1) * square_m, (j.ravel() + 1) * square_m, np.zeros(i.size)], axis=1)


def charuco_marker_corners(squares, square_m: float, marker_m: float) -> np.ndarray:
    """(n_markers, 4, 3) marker corners clockwise from top-left (OpenCV's order), board frame, metres."""
    sq = charuco_white_squares(squares).astype(np.float64)
    lo = (square_m - marker_m) / 2
    offsets = np.array([[lo, lo], [lo + marker_m, lo], [lo + marker_m, lo + marker_m], [lo, lo + marker_m]])
    xy = sq[:, None, :] * square_m + offsets[None]
    return np.concatenate([xy, np.zeros(xy.shape[:2] + (1,))], axis=2)


def charuco_extent_m(squares, square_m: float, margin_m: float = 0.0) -> tuple[float, float, float, float]:
    """(x_min, x_max, y_min, y_max) of the printed board (squares plus a white margin) in its frame."""
    return (-margin_m, squares[0] * square_m + margin_m, -margin_m, squares[1] * square_m + margin_m)


def charuco_texels_per_square(square_m: float, marker_m: float, bits: int) -> int | None:
    """Texels per square that put the marker's (bits + 2) cells and its offset in the square on whole texels."""
    r = marker_m / square_m
    return texels_per_unit([r / (bits + 2), (1.0 - r) / 2])


# --- AprilGrid --------------------------------------------------------------------------------------------------

def aprilgrid_size_m(tags, tag_m: float, spacing_ratio: float) -> tuple[float, float]:
    """(width, height) of the tag grid: C T + (C - 1) g, R T + (R - 1) g."""
    g = spacing_ratio * tag_m
    return (tags[0] * tag_m + (tags[0] - 1) * g, tags[1] * tag_m + (tags[1] - 1) * g)


def aprilgrid_points_kalibr(tags, tag_m: float, spacing_ratio: float) -> np.ndarray:
    """(4 C R, 3) Kalibr's target points in Kalibr's frame (y up), in Kalibr's order (module docstring)."""
    cols, rows = 2 * int(tags[0]), 2 * int(tags[1])
    r, c = np.mgrid[0:rows, 0:cols]
    r, c = r.ravel(), c.ravel()
    x = (c // 2) * (1 + spacing_ratio) * tag_m + (c % 2) * tag_m
    y = (r // 2) * (1 + spacing_ratio) * tag_m + (r % 2) * tag_m
    return np.stack([x, y, np.zeros_like(x, dtype=np.float64)], axis=1).astype(np.float64)


def aprilgrid_points(tags, tag_m: float, spacing_ratio: float) -> np.ndarray:
    """Kalibr's points in camsim's board frame: (X, -Y, 0), same order."""
    p = aprilgrid_points_kalibr(tags, tag_m, spacing_ratio)
    return p * np.array([1.0, -1.0, 1.0]) + 0.0  # + 0.0 turns -0.0 into 0.0


def aprilgrid_tag_point_indices(tags) -> np.ndarray:
    """(C R, 4) indices into the points of each tag's corners in OpenCV's detected order: the marker's top-left,
    top-right, bottom-right, bottom-left as printed (upright: row 0 of the tag image at the board's top, -y).
    In Kalibr's order these are base + 2C, base + 2C + 1, base + 1, base (its p[3], p[2], p[1], p[0])."""
    ncol = int(tags[0])
    i = np.arange(ncol * int(tags[1]))
    base = (i // ncol) * 4 * ncol + (i % ncol) * 2
    return np.stack([base + 2 * ncol, base + 2 * ncol + 1, base + 1, base], axis=1)


def aprilgrid_extent_m(tags, tag_m: float, spacing_ratio: float, margin_m: float = 0.0,
                       corner_squares: bool = False) -> tuple[float, float, float, float]:
    """(x_min, x_max, y_min, y_max) of the printed grid plus a white margin (the corner squares, when drawn,
    stick out by one spacing around the tags)."""
    w, h = aprilgrid_size_m(tags, tag_m, spacing_ratio)
    pad = margin_m + (spacing_ratio * tag_m if corner_squares else 0.0)
    return (-pad, w + pad, -h - pad, pad)


def aprilgrid_texels_per_cell(spacing_ratio: float) -> int | None:
    """Texels per tag cell (T/8) that put the spacing g = ratio T on whole texels."""
    return texels_per_unit([spacing_ratio * APRILTAG_CELLS])


# --- any coded or plain board ----------------------------------------------------------------------------------

def object_points(inner_corners, square_m: float) -> np.ndarray:
    """A checkerboard's inner corners in the board frame, row-major (x fastest), shape (nx*ny, 3)."""
    nx, ny = inner_corners
    j, i = np.mgrid[0:ny, 0:nx]
    return np.stack([i.ravel() * square_m, j.ravel() * square_m, np.zeros(nx * ny)], axis=1)


def target_object_points(target: dict) -> np.ndarray | None:
    """Object points of a corner target in its own frame, id order (checkerboard: row-major inner corners;
    charuco: chessboard corners; aprilgrid: Kalibr's points); None for targets without corners."""
    kind = target["type"]
    if kind == "charuco":
        return charuco_corner_points(target["squares"], target["square_mm"] * 1e-3)
    if kind == "aprilgrid":
        return aprilgrid_points(target["tags"], target["tag_size_mm"] * 1e-3, target["tag_spacing"])
    if kind == "checkerboard":
        return object_points(target["inner_corners"], target["square_mm"] * 1e-3)
    return None


def board_texel_m(target: dict) -> float:
    """Side of one texture texel of a coded board, metres (ValueError when no exact drawing exists)."""
    if target["type"] == "charuco":
        bits = ARUCO_DICTIONARIES[target["dictionary"]][0]
        k = charuco_texels_per_square(target["square_mm"], target["marker_mm"], bits)
        unit = target["square_mm"] * 1e-3
    else:
        k = aprilgrid_texels_per_cell(target["tag_spacing"])
        unit = target["tag_size_mm"] * 1e-3 / APRILTAG_CELLS
    if k is None:
        raise ValueError("the marker cells and gaps cannot all be drawn on whole texels (at most "
                         f"{MAX_TEXELS} per {'square' if target['type'] == 'charuco' else 'cell'})")
    return unit / k


def drawn_margin_texels(target: dict) -> int:
    """The white margin in whole texels (margin_mm rounded to the nearest texel; the drawing is exact)."""
    return int(round(target["margin_mm"] * 1e-3 / board_texel_m(target)))


def board_extent_m(target: dict, pattern_only: bool = False) -> tuple[float, float, float, float]:
    """Printed extent of a coded board in its frame (the texture's exact extent, the white margin rounded to
    whole texels); ``pattern_only`` leaves out the white margin."""
    margin = 0.0 if pattern_only else drawn_margin_texels(target) * board_texel_m(target)
    if target["type"] == "charuco":
        return charuco_extent_m(target["squares"], target["square_mm"] * 1e-3, margin)
    return aprilgrid_extent_m(target["tags"], target["tag_size_mm"] * 1e-3, target["tag_spacing"], margin,
                              target.get("corner_squares", False))


def coverage_map(points_uv, image_size, grid=(8, 6)) -> np.ndarray:
    """(rows, cols) boolean grid over the image: cell (r, c) covers u in [c W/cols, (c+1) W/cols) (and v alike,
    OpenCV pixels measured from the image's outer edge at -0.5); True where any of the points (list of (N, 2)
    arrays, or one) falls. ``coverage_map(...).mean()`` is the fraction of the image with corners."""
    w, h = image_size
    cols, rows = grid
    pts = np.concatenate([np.asarray(p, float).reshape(-1, 2) for p in
                          (points_uv if isinstance(points_uv, (list, tuple)) else [points_uv])] or [np.zeros((0, 2))])
    u, v = pts[:, 0] + 0.5, pts[:, 1] + 0.5
    keep = (u >= 0) & (u < w) & (v >= 0) & (v < h)
    covered = np.zeros((rows, cols), dtype=bool)
    covered[np.floor(v[keep] * rows / h).astype(int), np.floor(u[keep] * cols / w).astype(int)] = True
    return covered
