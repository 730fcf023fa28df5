"""Geometry of camsim's planar targets (no renderer): where the corners, patches and outlines of a checkerboard,
ColorChecker, edge or emitter lie in the target's own frame and in the world.

Target (board) frame: x along the board's columns, y down its rows, z into the board; the printed face looks
towards -z, where the camera is. Inner corner (i, j) of a checkerboard sits at (i s, j s, 0) for square size s,
the convention of OpenCV's object points. A target is placed by ``position_m`` and ``rotation_deg`` (about world
x, then y, then z).
"""
from __future__ import annotations

import numpy as np

from .boards import board_extent_m, object_points, target_object_points
from .poses import rotation_from_euler_deg


def checkerboard_extent_m(inner_corners, square_m: float, margin_squares: int) -> tuple[float, float, float, float]:
    """(x_min, x_max, y_min, y_max) of the printed board in its own frame."""
    nx, ny = inner_corners
    m = margin_squares
    return (-(1 + m) * square_m, (nx + m) * square_m, -(1 + m) * square_m, (ny + m) * square_m)


COLORCHECKER_GRID = (6, 4)  # columns, rows; patch k at row k // 6, column k % 6 (dark skin top-left)


def colorchecker_patch_corners(patch_m: float, gap_m: float) -> np.ndarray:
    """[24, 4, 3] corners of each patch in the chart frame (x right along rows, y down), chart centred on the
    origin, corners in the order top-left, top-right, bottom-right, bottom-left."""
    cols, rows = COLORCHECKER_GRID
    pitch = patch_m + gap_m
    k = np.arange(cols * rows)
    cx = (k % cols - (cols - 1) / 2) * pitch
    cy = (k // cols - (rows - 1) / 2) * pitch
    half = patch_m / 2
    offsets = np.array([[-half, -half], [half, -half], [half, half], [-half, half]])
    xy = np.stack([cx, cy], axis=1)[:, None, :] + offsets[None]
    return np.concatenate([xy, np.zeros(xy.shape[:2] + (1,))], axis=2)


def colorchecker_extent_m(patch_m: float, gap_m: float, border_m: float) -> tuple[float, float, float, float]:
    cols, rows = COLORCHECKER_GRID
    hx = cols / 2 * patch_m + (cols - 1) / 2 * gap_m + border_m
    hy = rows / 2 * patch_m + (rows - 1) / 2 * gap_m + border_m
    return (-hx, hx, -hy, hy)


def target_to_world(target: dict) -> np.ndarray:
    """4x4 placement of a target's own frame in the world (``position_m``, ``rotation_deg`` about x, y, z)."""
    m = np.eye(4)
    m[:3, :3] = rotation_from_euler_deg(*target.get("rotation_deg", (0.0, 0.0, 0.0)))
    m[:3, 3] = target.get("position_m", (0.0, 0.0, 0.0))
    return m


def _to_world(target: dict, points: np.ndarray) -> np.ndarray:
    """Points [..., 3] of the target's own frame in the world."""
    m = target_to_world(target)
    return points @ m[:3, :3].T + m[:3, 3]


def face_normal_world(target: dict) -> np.ndarray:
    """Unit normal of the printed or emitting face in the world: -z of the target frame."""
    return target_to_world(target)[:3, :3] @ np.array([0.0, 0.0, -1.0])


def target_points_world(target: dict) -> np.ndarray | None:
    """World positions of a board's corners in id order (checkerboard inner corners; ChArUco chessboard
    corners and AprilGrid tag corners: ``camsim.optics.boards``); None for targets without corners."""
    if target["type"] == "checkerboard":
        return _to_world(target, object_points(target["inner_corners"], target["square_mm"] * 1e-3))
    if target["type"] in ("charuco", "aprilgrid"):
        return _to_world(target, target_object_points(target))
    return None


def colorchecker_patches_world(target: dict) -> np.ndarray:
    """[24, 4, 3] world positions of each ColorChecker patch's corners (colorchecker_patch_corners)."""
    return _to_world(target, colorchecker_patch_corners(target["patch_mm"] * 1e-3, target["gap_mm"] * 1e-3))


def target_outline_world(target: dict, pattern_only: bool = False) -> np.ndarray:
    """The four corners of a target's printed or emitting area in world coordinates (for visibility checks);
    ``pattern_only``: a checkerboard's squares without the white margin."""
    if target["type"] == "checkerboard":
        x0, x1, y0, y1 = checkerboard_extent_m(target["inner_corners"], target["square_mm"] * 1e-3,
                                                       0 if pattern_only else target["margin_squares"])
    elif target["type"] in ("charuco", "aprilgrid"):
        x0, x1, y0, y1 = board_extent_m(target, pattern_only)
    elif target["type"] == "colorchecker":
        x0, x1, y0, y1 = colorchecker_extent_m(target["patch_mm"] * 1e-3, target["gap_mm"] * 1e-3,
                                                       0.0 if pattern_only else target["border_mm"] * 1e-3)
    else:
        w, h = target["size_m"]
        x0, x1, y0, y1 = -w / 2, w / 2, -h / 2, h / 2
    return _to_world(target, np.array([[x0, y0, 0], [x1, y0, 0], [x1, y1, 0], [x0, y1, 0]], float))
