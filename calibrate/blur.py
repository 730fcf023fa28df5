"""Blur-circle (circle of confusion) diameter measured on an image, to compare with the thin lens'
c = A d_1 |1/z - 1/s| (``camsim.optics.thin_lens``).

Two estimators, both unbiased for a defocus point spread function that is a uniform disc of diameter c:

* ``"edge_disc"`` (a straight edge): the edge spread function of a uniform disc of radius r = c/2 is the fraction
  of the disc on one side of a line at distance x from its centre,
      F(x) = 1/2 + (x sqrt(r^2 - x^2) + r^2 asin(x / r)) / (pi r^2),   |x| < r   (0 below -r, 1 above r).
  Each pixel integrates that over its square: along the edge normal the square projects onto a box of width
  cos(theta) convolved with one of width sin(theta), theta the edge angle. The model
      I(d) = lo + (hi - lo) <F(d - d_0)>_pixel
  is fitted by least squares to every pixel's (distance to the edge, value) from ``calibrate.edge``; the box
  average along cos(theta) uses the exact antiderivative of F, the sin(theta) one a 4-point Gauss-Legendre rule.
* ``"second_moment"`` (the image of a point): a uniform disc of diameter c has variance c^2/16 per axis, a
  pixel box adds 1/12 px^2, so c = 4 sqrt(var - 1/12) (var in px^2, about the intensity centroid).

Diameters are in pixels (multiply by the pitch for metres on the sensor).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .edge import Edge, find_edge

BLUR_METHODS = ("edge_disc", "second_moment")


def disc_esf(x, radius):
    """ESF of a uniform disc of ``radius`` (same units as x): the disc's area fraction at abscissa < x."""
    x = np.asarray(x, dtype=float)
    if radius <= 0:
        return (x >= 0).astype(float)
    u = np.clip(x, -radius, radius)
    return 0.5 + (u * np.sqrt(radius * radius - u * u) + radius * radius * np.arcsin(u / radius)) / (
        np.pi * radius * radius)


def disc_esf_integral(x, radius):
    """Antiderivative G(x) = integral_{-inf}^{x} F(t) dt of ``disc_esf`` (G = 0 below -r, G = x above r)."""
    x = np.asarray(x, dtype=float)
    if radius <= 0:
        return np.maximum(x, 0.0)
    r2 = radius * radius
    u = np.clip(x, -radius, radius)
    root = np.sqrt(r2 - u * u)
    inside = 0.5 * u + (r2 * u * np.arcsin(u / radius) + r2 * root - root ** 3 / 3.0) / (np.pi * r2)
    return np.where(x <= -radius, 0.0, np.where(x >= radius, x, inside))


def pixel_disc_esf(d, radius, cos_theta=1.0, sin_theta=0.0):
    """The disc ESF averaged over a unit pixel whose square projects onto the edge normal as
    box(cos_theta) * box(sin_theta) (pixel units)."""
    d = np.asarray(d, dtype=float)
    nodes, weights = np.polynomial.legendre.leggauss(4)
    out = np.zeros_like(d)
    half = 0.5 * cos_theta
    for node, weight in zip(nodes, weights):
        shift = 0.5 * node * sin_theta
        out += 0.5 * weight * (disc_esf_integral(d + shift + half, radius)
                               - disc_esf_integral(d + shift - half, radius)) / cos_theta
    return out


@dataclass(frozen=True)
class BlurMeasurement:
    """Measured blur-circle diameter (pixels) with the fitted levels and edge offset; ``rms_residual`` is the fit's
    root-mean-square residual in image units."""

    diameter_px: float
    method: str
    low: float = float("nan")
    high: float = float("nan")
    offset_px: float = float("nan")
    rms_residual: float = float("nan")
    edge: Edge | None = None


def _edge_disc(image) -> BlurMeasurement:
    from scipy.optimize import least_squares

    edge = find_edge(image)
    d, v = edge.d, edge.values
    cos_t, sin_t = abs(edge.cos_theta), abs(edge.sin_theta)
    low, high = np.percentile(v, 1), np.percentile(v, 99)
    # Initial width: the 10-90 % rise distance of a disc ESF is about 0.61 c.
    order = np.argsort(d)
    frac = np.clip((v[order] - low) / max(high - low, 1e-30), 0, 1)
    cum = np.maximum.accumulate(frac)
    rise = np.interp(0.9, cum, d[order]) - np.interp(0.1, cum, d[order])
    c0 = max(rise / 0.61, 0.5)

    def residual(p):
        lo, hi, d0, c = p
        return lo + (hi - lo) * pixel_disc_esf(d - d0, 0.5 * c, cos_t, sin_t) - v

    fit = least_squares(residual, [low, high, 0.0, c0], bounds=([-np.inf, -np.inf, -np.inf, 0.0], np.inf),
                        x_scale=[max(high - low, 1e-30)] * 2 + [1.0, 1.0])
    lo, hi, d0, c = fit.x
    return BlurMeasurement(diameter_px=float(c), method="edge_disc", low=float(lo), high=float(hi),
                           offset_px=float(d0), rms_residual=float(np.sqrt(np.mean(fit.fun ** 2))), edge=edge)


def _second_moment(image) -> BlurMeasurement:
    img = np.asarray(image, dtype=float)
    total = img.sum()
    if total <= 0:
        raise ValueError("blur: the point image has no positive signal")
    y, x = np.indices(img.shape, dtype=float)
    cx, cy = (img * x).sum() / total, (img * y).sum() / total
    var = 0.5 * ((img * (x - cx) ** 2).sum() + (img * (y - cy) ** 2).sum()) / total
    return BlurMeasurement(diameter_px=float(4.0 * np.sqrt(max(var - 1.0 / 12.0, 0.0))), method="second_moment")


def blur_diameter(image: np.ndarray, method: str = "edge_disc") -> BlurMeasurement:
    """Blur-circle diameter in pixels of a region with one straight edge (``"edge_disc"``) or with the
    background-subtracted image of one point (``"second_moment"``)."""
    if method == "edge_disc":
        return _edge_disc(image)
    if method == "second_moment":
        return _second_moment(image)
    raise ValueError(f"blur method: unknown {method!r}; allowed: {', '.join(BLUR_METHODS)}")
