"""A straight edge in an image: its sub-pixel position and angle, and the edge spread function (ESF) sampled
along the edge normal, the common first step of the slanted-edge MTF (ISO 12233) and of the blur-circle fit.

Method (ISO 12233:2017 Annex D, after Burns' sfrmat3): each row's derivative centroid locates the edge in that
row; a straight line x_e(y) = a + b y is fitted through the centroids, then refitted twice with each row's signed
derivative under a Hamming window centred on the previous fit (half the region wide, then four times the LSF's
rms width), which keeps the noise far from the edge out of the centroids without biasing them. Every pixel
then has a signed distance to the edge along its normal, d = (x - a - b y) cos(theta), tan(theta) = b, in pixels,
so the pixels of all rows together sample the ESF at many sub-pixel phases.

Pixel convention: OpenCV's (pixel (0, 0) is centred at x = y = 0). Near-horizontal edges are handled by
transposing; the ESF always rises from the dark to the bright side (d > 0 bright).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Edge:
    """A fitted edge. ``d``: distance of every pixel to the edge along its normal (pixels, > 0 on the bright
    side), ``values``: the pixels' values (same order); ``angle_deg``: edge angle from the image column axis
    (vertical edges) or row axis (``transposed``); ``offset_px``, ``slope``: the line x_e(y) = offset + slope y
    in the (possibly transposed) ROI; ``sign``: +1 when the bright side is at larger x."""

    d: np.ndarray
    values: np.ndarray
    angle_deg: float
    offset_px: float
    slope: float
    transposed: bool
    sign: int
    shape: tuple[int, int]

    @property
    def cos_theta(self) -> float:
        return float(np.cos(np.arctan(self.slope)))

    @property
    def sin_theta(self) -> float:
        return float(np.sin(np.arctan(self.slope)))


def _centroids(deriv: np.ndarray, window_centre: np.ndarray | None, half_width: float) -> np.ndarray:
    """Per-row centroid of the derivative (x of derivative sample k is k + 0.5), optionally Hamming-windowed."""
    x = np.arange(deriv.shape[1]) + 0.5
    weights = deriv
    if window_centre is not None:
        u = np.clip((x[None, :] - window_centre[:, None]) / half_width, -1.0, 1.0)
        weights = deriv * (0.54 + 0.46 * np.cos(np.pi * u))
    total = weights.sum(axis=1)
    if np.any(total <= 0):
        raise ValueError("edge: a row of the region has no dark-to-bright transition; crop the region to one edge")
    return (weights * x[None, :]).sum(axis=1) / total


def find_edge(image: np.ndarray) -> Edge:
    """Fit the one straight edge in ``image`` (2-D float, a region containing a single edge that crosses every
    row, or every column for a near-horizontal edge)."""
    img = np.asarray(image, dtype=np.float64)
    if img.ndim != 2 or min(img.shape) < 8:
        raise ValueError(f"edge: need a 2-D region of at least 8x8 pixels; got shape {img.shape}")
    gx = np.abs(np.diff(img, axis=1)).sum()
    gy = np.abs(np.diff(img, axis=0)).sum()
    transposed = bool(gy > gx)
    if transposed:
        img = img.T
    sign = 1 if img[:, -1].mean() >= img[:, 0].mean() else -1
    # Signed differences: noise averages out of the centroid (clipping it would bias the edge to the middle).
    deriv = np.diff(img, axis=1) * sign
    rows = np.arange(img.shape[0], dtype=np.float64)
    centre = _centroids(deriv, None, 1.0)
    slope, offset = np.polyfit(rows, centre, 1)
    # Then windowed passes: half the region, then a few times the mean LSF's rms width, centred on the last fit.
    half = 0.5 * img.shape[1]
    for _ in range(2):
        centre = _centroids(deriv, offset + slope * rows, half)
        slope, offset = np.polyfit(rows, centre, 1)
        x = np.arange(deriv.shape[1]) + 0.5 - (offset + slope * rows)[:, None]
        w = np.clip(deriv, 0, None) * (np.abs(x) < half)
        rms = np.sqrt((w * x * x).sum() / w.sum())
        half = float(np.clip(4.0 * rms, 6.0, 0.5 * img.shape[1]))
    cols = np.arange(img.shape[1], dtype=np.float64)
    cos_t = 1.0 / np.hypot(1.0, slope)
    d = (cols[None, :] - offset - slope * rows[:, None]) * cos_t * sign
    return Edge(d=d.ravel(), values=img.ravel(), angle_deg=float(np.degrees(np.arctan(slope))), offset_px=float(offset),
                slope=float(slope), transposed=transposed, sign=sign, shape=img.shape)


def binned_esf(edge: Edge, bin_px: float = 0.25) -> tuple[np.ndarray, np.ndarray]:
    """The ESF averaged in bins of ``bin_px`` along the normal (ISO 12233: 4x oversampling), over the distance
    range every row covers. Empty bins (an edge angle that is a ratio of small integers) are interpolated.
    Returns (bin centres in pixels, ESF)."""
    d = edge.d.reshape(edge.shape)
    lo, hi = d.min(axis=1).max(), d.max(axis=1).min()  # the range that every row reaches
    n_bins = int(np.floor((hi - lo) / bin_px))
    if n_bins < 16:
        raise ValueError("edge: the region is too narrow across the edge for an oversampled ESF")
    idx = np.floor((edge.d - lo) / bin_px).astype(np.int64)
    keep = (idx >= 0) & (idx < n_bins)
    counts = np.bincount(idx[keep], minlength=n_bins)
    sums = np.bincount(idx[keep], weights=edge.values[keep], minlength=n_bins)
    centres = lo + (np.arange(n_bins) + 0.5) * bin_px
    filled = counts > 0
    esf = np.interp(centres, centres[filled], sums[filled] / counts[filled])
    return centres, esf
