"""Depth edges of a scene where the defocus blur can be measured, and the measurement against the c map.

At an occlusion edge between a near surface F (depth z_F) and a far one B, the thin lens forms (ray optics, both
surfaces of uniform radiance L_F, L_B near the edge)

    I(x) = L_B + (L_F - L_B) P_F(x),

where P_F(x) is the fraction of the aperture whose rays through pixel x hit F: F's edge, seen through the
aperture, is a straight line, and the rays of pixel x meet F's plane in a disc (the aperture's image) whose
projection onto the sensor is the blur circle of depth z_F, of diameter c_F = A d1 |1/z_F - 1/s| (exact off the
axis too: the aperture and the sensor are parallel planes). So P_F is the disc ESF of diameter c_F, whatever B's
depth, and the disc-ESF fit of ``calibrate.blur`` measures c_F: the c map at the NEAR side of the edge. (B's own
blur only spreads B's uniform radiance; an edge with non-uniform surfaces near it breaks this, and is rejected.)

``find`` takes the per-pixel truth of a view (chief-ray depth and shape index, ``renderer.truth_maps``) and a
sharp image of it (a render through a near-pinhole aperture) and returns the regions that qualify:

* one straight depth jump (depth ratio >= ``MIN_DEPTH_RATIO``) crossing each of ``length`` rows (or columns, for
  a near-horizontal edge) of a window, at most ``MAX_SLOPE`` from the column (row) axis, within 1 px of a line;
* the near side is one shape at nearly constant depth (relative spread <= ``MAX_DEPTH_SPREAD``, so one c holds),
  the far side one shape, and nothing else in the window (twice as wide as the region measured, so that the far
  side's blur brings in nothing new);
* in the sharp image both sides are uniform (3x3-smoothed std <= ``MAX_NONUNIFORMITY`` of the edge's contrast)
  and the contrast is at least ``MIN_CONTRAST`` of the brighter side.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

MIN_DEPTH_RATIO = 1.15
MAX_DEPTH_SPREAD = 0.01
MAX_SLOPE = 0.4              # tan of the largest angle from the axis (22 deg)
MAX_NONUNIFORMITY = 0.08
MIN_CONTRAST = 0.15
LENGTH_PX = 32
MIN_RATIO_BLUR_PX = 2.0      # measured / predicted is reported from this blur up (below, pixel and noise rule)


@dataclass(frozen=True)
class DepthEdge:
    """A measurable depth edge: ``rows``, ``cols`` the region to fit (pixel slices), the near side's median
    chief-ray depth ``near_m`` and shape ``near_shape``, the far side's ``far_m`` and ``far_shape``; ``centre_px``
    (u, v) of the region; ``horizontal`` for an edge along the rows."""

    rows: slice
    cols: slice
    near_m: float
    far_m: float
    near_shape: int
    far_shape: int
    centre_px: tuple[float, float]
    horizontal: bool


def _smooth3(img):
    import cv2

    return cv2.blur(np.asarray(img, np.float64), (3, 3), borderType=cv2.BORDER_REFLECT)


def _windows(depth, shape, sharp, half, length, horizontal):
    """Candidate edges crossing every row of (length x 4 half + 2) windows of the (transposed) maps."""
    h, w = depth.shape
    logz = np.log(np.where(np.isfinite(depth), depth, 1e30))
    jump = np.abs(np.diff(logz, axis=1)) > math.log(MIN_DEPTH_RATIO)     # between columns x and x + 1
    smooth = _smooth3(sharp)
    wide = 4 * half + 2                       # the checked window; the fitted region is its middle 2 half + 2
    found = []
    rows_idx = np.arange(length, dtype=np.float64)
    for y0 in range(0, h - length + 1, length):
        rs = slice(y0, y0 + length)
        best = {}
        for x0 in range(0, w - wide + 1, max(half // 2, 1)):
            J = jump[rs, x0:x0 + wide - 1]
            if not np.all(J.sum(axis=1) == 1):
                continue
            g = np.argmax(J, axis=1)                                      # gap g: columns x0 + g | x0 + g + 1
            if np.any(np.abs(g - (2 * half)) > half // 2):
                continue
            slope, offset = np.polyfit(rows_idx, g.astype(np.float64), 1)
            if abs(slope) > MAX_SLOPE or np.max(np.abs(g - offset - slope * rows_idx)) > 1.0:
                continue
            zr = depth[rs, x0:x0 + wide]
            rr = np.arange(length)
            left, right = zr[rr, g], zr[rr, g + 1]
            near_left = left < right
            if not (near_left.all() or (~near_left).all()):
                continue
            near_left = bool(near_left[0])
            cols = np.arange(wide)[None, :]
            left_mask = cols <= g[:, None]
            near_mask = left_mask if near_left else ~left_mask
            sr = shape[rs, x0:x0 + wide]
            near_shapes, far_shapes = np.unique(sr[near_mask]), np.unique(sr[~near_mask])
            if len(near_shapes) != 1 or len(far_shapes) != 1:
                continue
            near_z = zr[near_mask]
            if not np.all(np.isfinite(near_z)) or near_z.max() > (1 + MAX_DEPTH_SPREAD) * near_z.min():
                continue
            # Uniformity in the sharp image, 2 px clear of the edge on each side.
            dist = cols - g[:, None] - 0.5
            img = smooth[rs, x0:x0 + wide]
            sides = [img[near_mask & (np.abs(dist) >= 2)], img[~near_mask & (np.abs(dist) >= 2)]]
            if min(s.size for s in sides) < 4 * length:
                continue
            levels = [float(s.mean()) for s in sides]
            contrast = abs(levels[0] - levels[1])
            if contrast < MIN_CONTRAST * max(levels) or max(s.std() for s in sides) > MAX_NONUNIFORMITY * contrast:
                continue
            score = float(np.abs(g - 2 * half).mean())
            # One region per stretch of edge: the most central window of the overlapping ones.
            key = int(round((x0 + offset + slope * length / 2) / (2 * half)))
            if key in best and best[key][0] <= score:
                continue
            far_z = zr[~near_mask]
            best[key] = (score, DepthEdge(
                rows=rs, cols=slice(x0 + half, x0 + 3 * half + 2), near_m=float(np.median(near_z)),
                far_m=float(np.median(far_z[np.isfinite(far_z)])) if np.isfinite(far_z).any() else math.inf,
                near_shape=int(near_shapes[0]), far_shape=int(far_shapes[0]),
                centre_px=(float(x0 + 2 * half + 0.5), float(y0 + 0.5 * (length - 1))), horizontal=horizontal))
        found += [edge for _, edge in sorted(best.values(), key=lambda e: e[1].cols.start)]
    return found


def find(depth_m, shape_index, sharp, half_width_px: int, length_px: int = LENGTH_PX) -> list[DepthEdge]:
    """Measurable depth edges (module docstring) in a view's chief-ray ``depth_m`` and ``shape_index`` maps [H, W]
    and ``sharp`` gray image [H, W]: regions ``length_px`` long across the edge and 2 ``half_width_px`` + 2 wide
    (choose half_width >= half the largest blur to measure plus a few pixels)."""
    depth, shape, sharp = (np.asarray(a, np.float64) for a in (depth_m, shape_index, sharp))
    half = int(half_width_px)
    edges = _windows(depth, shape, sharp, half, length_px, horizontal=False)
    for e in _windows(depth.T, shape.T, sharp.T, half, length_px, horizontal=True):
        edges.append(DepthEdge(rows=e.cols, cols=e.rows, near_m=e.near_m, far_m=e.far_m, near_shape=e.near_shape,
                               far_shape=e.far_shape, centre_px=e.centre_px[::-1], horizontal=True))
    return edges


def measure(gray, edge: DepthEdge) -> dict | None:
    """Blur-circle diameter (disc-ESF fit, px) and slanted-edge MTF50 at ``edge`` in a gray image; None when the
    fit fails."""
    from camsim.calibrate import blur, mtf

    region = np.asarray(gray, np.float64)[edge.rows, edge.cols]
    try:
        b = blur.blur_diameter(region)
        m = mtf.slanted_edge_mtf(region)
    except ValueError:
        return None
    contrast = abs(b.high - b.low)
    return {"blur_px": b.diameter_px, "fit_rms_of_contrast": b.rms_residual / contrast if contrast > 0 else math.nan,
            "mtf50_cy_px": m.mtf50_cy_px}
