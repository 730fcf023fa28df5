"""Straightness of the lines in an image: sub-pixel line points (Steger's detector), grouped into lines, each
fitted with a straight line; the deviation from that fit measures residual distortion.

Steger's detector [1]: smooth the image with a Gaussian of sigma (at least w / (2 sqrt 3) for a line of width
w, so a bar gives one maximum) and take its gradient g and Hessian H. Across a line the profile has an extremum:
with n the unit eigenvector of H of the eigenvalue lambda of largest magnitude (the line normal), the second-order
Taylor expansion along n has its extremum at

    p = p_0 + t n,   t = -(n . g) / lambda,

accepted when the extremum lies inside the pixel (|t n_x|, |t n_y| <= 1/2) and |lambda| is a fraction
``min_strength`` of the strongest response. For a symmetric line profile p is unbiased; where a line crosses
another at right angles the image of dark ink, I = (1 - a h(y)) (1 - a v(x)), stays separable after the
(separable) Gaussian, so the crossing does not shift the points either. Points of lines running closer to the
image's x axis (|n_y| > |n_x|) and to its y axis are grouped separately, each into connected chains bridged
across small gaps (crossings, where |lambda| of both directions is large).

Deviation: each line is fitted by orthogonal regression (the principal axis of its points); the deviation of a
point is its signed distance from that line, pixels.

[1] C. Steger, "An unbiased detector of curvilinear structures", IEEE TPAMI 20(2), 113-125, 1998.
"""
from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from scipy import ndimage

POLARITIES = ("dark", "bright")


@dataclass(frozen=True)
class Line:
    """Points (N, 2) px of one line, its fitted straight line (``centre`` + s ``direction``, unit) and the
    signed distances of the points from it, px."""

    points: np.ndarray
    centre: np.ndarray
    direction: np.ndarray
    deviations: np.ndarray

    @property
    def max_deviation_px(self) -> float:
        return float(np.abs(self.deviations).max())


@dataclass(frozen=True)
class Straightness:
    lines: list[Line]

    @property
    def max_deviation_px(self) -> float:
        """Largest distance of any line point from its line's straight fit, px."""
        return max(line.max_deviation_px for line in self.lines)

    @property
    def rms_deviation_px(self) -> float:
        d = np.concatenate([line.deviations for line in self.lines])
        return float(np.sqrt(np.mean(d ** 2)))


def line_points(image: np.ndarray, sigma_px: float = 1.5, polarity: str = "dark", mask: np.ndarray | None = None,
                min_strength: float = 0.3) -> tuple[np.ndarray, np.ndarray]:
    """Sub-pixel centre points (N, 2) of the lines in a 2-D image and their unit normals (N, 2), in OpenCV pixel
    coordinates. ``mask`` (bool, image shape) limits the search, e.g. to the valid part of an undistorted image;
    keep it 3 sigma inside any border the lines do not cross (the image's own border is excluded here)."""
    if polarity not in POLARITIES:
        raise ValueError(f"polarity {polarity!r}; allowed: {', '.join(POLARITIES)}")
    img = np.asarray(image, dtype=np.float64)
    if img.ndim != 2:
        raise ValueError(f"line detection needs a 2-D image; got shape {img.shape}")
    f = img if polarity == "bright" else -img  # lines are maxima of f
    d = {o: ndimage.gaussian_filter(f, sigma_px, order=o, mode="nearest")
         for o in ((0, 1), (1, 0), (0, 2), (2, 0), (1, 1))}
    gx, gy, hxx, hyy, hxy = d[(0, 1)], d[(1, 0)], d[(0, 2)], d[(2, 0)], d[(1, 1)]
    # Most negative eigenvalue of [[hxx, hxy], [hxy, hyy]] and its eigenvector (the normal across a maximum).
    half_trace, root = 0.5 * (hxx + hyy), np.sqrt(0.25 * (hxx - hyy) ** 2 + hxy ** 2)
    lam = half_trace - root
    nx, ny = hxy, lam - hxx                     # (H - lam I) n = 0, first row
    alt = np.abs(nx) + np.abs(ny) < 1e-12 * (np.abs(hxx) + np.abs(hyy) + 1e-300)
    nx, ny = np.where(alt, lam - hyy, nx), np.where(alt, hxy, ny)   # second row when the first vanishes
    norm = np.hypot(nx, ny)
    norm[norm == 0] = 1.0
    nx, ny = nx / norm, ny / norm
    with np.errstate(divide="ignore", invalid="ignore"):
        t = -(nx * gx + ny * gy) / lam
    ox, oy = t * nx, t * ny
    strength = -lam
    ok = (lam < 0) & (np.abs(ox) <= 0.5) & (np.abs(oy) <= 0.5)
    # A broad line centred near a pixel boundary: the quadratic model of both neighbours overshoots past the
    # boundary (|t| slightly above 1/2 in each), so neither passes the test. Keep the pixel whose offset is the
    # smaller of the pair (both on a tie, symmetric about the line).
    near = (lam < 0) & ~ok & (np.abs(ox) <= 1) & (np.abs(oy) <= 1)
    h, w = f.shape
    v0, u0 = np.nonzero(near)
    v1 = np.clip(v0 + np.rint(oy[near]).astype(int), 0, h - 1)
    u1 = np.clip(u0 + np.rint(ox[near]).astype(int), 0, w - 1)
    nb_off = np.maximum(np.abs(ox[v1, u1]), np.abs(oy[v1, u1]))
    off = np.maximum(np.abs(ox[near]), np.abs(oy[near]))
    ok[v0, u0] = ~ok[v1, u1] & (lam[v1, u1] < 0) & (nb_off <= 1) & (off <= nb_off)
    edge = int(np.ceil(3 * sigma_px))  # the smoothing replicates the border there: no measurement
    ok[:edge], ok[-edge:], ok[:, :edge], ok[:, -edge:] = False, False, False, False
    if mask is not None:
        ok &= np.asarray(mask, dtype=bool)
    if not ok.any():
        return np.zeros((0, 2)), np.zeros((0, 2))
    ok &= strength >= min_strength * strength[ok].max()
    v, u = np.nonzero(ok)
    points = np.stack([u + ox[ok], v + oy[ok]], axis=1)
    return points, np.stack([nx[ok], ny[ok]], axis=1)


def group_lines(points: np.ndarray, normals: np.ndarray, shape: tuple[int, int], bridge_px: int = 8,
                min_points: int = 20, crossing_px: float = 4.0) -> list[np.ndarray]:
    """Points (N, 2) grouped into lines: near-horizontal (|n_y| > |n_x|) and near-vertical points separately,
    each group split into chains of neighbouring pixels, gaps up to ``bridge_px`` along the line bridged;
    points closer than ``crossing_px`` to a line of the other group (a crossing, where the two profiles overlap
    within the smoothing kernel; about 2 sigma + half the line width) and chains with fewer than ``min_points`` points are dropped."""
    h, w = shape
    pix = np.rint(points).astype(int)
    pix[:, 0] = np.clip(pix[:, 0], 0, w - 1)
    pix[:, 1] = np.clip(pix[:, 1], 0, h - 1)
    horizontal = np.abs(normals[:, 1]) > np.abs(normals[:, 0])
    rasters = []
    for sel in (horizontal, ~horizontal):
        raster = np.zeros((h, w), np.uint8)
        raster[pix[sel, 1], pix[sel, 0]] = 1
        rasters.append(raster)
    lines = []
    for sel, raster, other, kernel in ((horizontal, rasters[0], rasters[1], (3, 2 * bridge_px + 1)),
                                       (~horizontal, rasters[1], rasters[0], (2 * bridge_px + 1, 3))):
        far = cv2.distanceTransform(1 - other, cv2.DIST_L2, cv2.DIST_MASK_PRECISE)[pix[:, 1], pix[:, 0]]
        n_labels, labels = cv2.connectedComponents(cv2.dilate(raster, np.ones(kernel, np.uint8)), connectivity=8)
        lab = np.where(sel & (far >= crossing_px), labels[pix[:, 1], pix[:, 0]], 0)
        for k in range(1, n_labels):
            chain = points[lab == k]
            if len(chain) >= min_points:
                lines.append(chain)
    return lines


def fit_line(points: np.ndarray) -> Line:
    """Orthogonal-regression line through points (N, 2) and the signed point distances from it."""
    centre = points.mean(axis=0)
    _, _, vt = np.linalg.svd(points - centre, full_matrices=False)
    direction, normal = vt[0], vt[1]
    return Line(points, centre, direction, (points - centre) @ normal)


def straightness(image: np.ndarray, sigma_px: float = 1.5, polarity: str = "dark", mask: np.ndarray | None = None,
                 min_strength: float = 0.3, bridge_px: int = 8, min_points: int = 20,
                 crossing_px: float = 4.0) -> Straightness:
    """Detect the lines of ``image`` (a grid of straight lines in the world, imaged by the camera) and fit each
    with a straight line; ``max_deviation_px`` is the residual bending (0 for an ideal pinhole image)."""
    points, normals = line_points(image, sigma_px, polarity, mask, min_strength)
    chains = group_lines(points, normals, np.shape(image)[:2], bridge_px, min_points, crossing_px)
    if not chains:
        raise ValueError("no lines found in the image (check polarity, sigma_px and mask)")
    return Straightness([fit_line(c) for c in chains])


def grid_straightness(corners: np.ndarray, pattern: tuple[int, int]) -> Straightness:
    """Straightness of the rows and columns of a detected checkerboard: ``corners`` (nx * ny, 2) px in the
    canonical order of calibrate.detect (row-major, nx per row); each of the ny rows and nx columns of corners
    is fitted with a straight line. Works on any image where the board is found, e.g. real photos."""
    nx, ny = pattern
    grid = np.asarray(corners, dtype=np.float64).reshape(ny, nx, 2)
    return Straightness([fit_line(row) for row in grid] + [fit_line(grid[:, i]) for i in range(nx)])
