"""Per-channel geometric calibration: lateral chromatic aberration as the relative magnification of colour planes.

A lens with lateral CA images each wavelength at its own scale m(lambda) about the principal point, so the R, G
and B planes of one photo are the same picture at slightly different magnifications. Each plane is calibrated on
its own (same detector, same board, calibrate_camera); their focal lengths then differ by the magnification:

    relative magnification of channel c against the reference r:  M_c = (f_x,c + f_y,c) / (f_x,r + f_y,r) - 1

and, better conditioned because it uses every corner directly rather than the focal length (which trades off
against the poses in each fit: holding the reference's principal point and distortion fixed does not help, the
board distance absorbs the scale; measured 3.6e-3 instead of 2.7e-3 for R either way), the least-squares scale about the reference's principal point between
the corner sets of the two planes, sum_i (q_i . p_i) / sum_i |p_i|^2 - 1 with p, q the reference and channel
corners relative to that point (a magnification about the principal point scales those vectors exactly).
Planes come from a demosaiced photo or, in a simulation, the renderer's channel integrals.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .detect import detect_checkerboard
from .geometric import GeometricResult, calibrate_camera


@dataclass
class ChannelCalibration:
    """Per-channel calibrations and the magnification of each channel relative to ``reference``."""

    channels: tuple[str, ...]
    reference: str
    results: dict[str, GeometricResult]
    magnification_from_focal_length: dict[str, float]   # M_c from (fx + fy), dimensionless
    magnification_from_corners: dict[str, float]        # M_c from the corner scale fit, dimensionless

    def summary(self, expected: dict[str, float] | None = None) -> str:
        """Table: channel, fx, fy, cx, cy (px), M_c from focal lengths and from corners, and the expected M_c."""
        head = f"{'channel':>7} | {'fx [px]':>10} | {'fy [px]':>10} | {'cx [px]':>8} | {'cy [px]':>8} | " \
               f"{'M (focal)':>10} | {'M (corners)':>11}" + (f" | {'M expected':>10}" if expected else "")
        lines = [f"relative magnification against {self.reference} (per-channel calibration)", head]
        for c in self.channels:
            K = self.results[c].K
            line = (f"{c:>7} | {K[0, 0]:10.4f} | {K[1, 1]:10.4f} | {K[0, 2]:8.3f} | {K[1, 2]:8.3f} | "
                    f"{self.magnification_from_focal_length[c]:10.3e} | {self.magnification_from_corners[c]:11.3e}")
            if expected:
                line += f" | {expected[c]:10.3e}"
            lines.append(line)
        return "\n".join(lines)


def planes_to_uint16(image: np.ndarray) -> np.ndarray:
    """A float plane scaled to its own maximum as 16-bit gray (the detector's input)."""
    image = np.asarray(image, dtype=np.float64)
    return np.clip(image / max(image.max(), 1e-30) * 65535.0 + 0.5, 0, 65535).astype(np.uint16)


def detect_channels(image: np.ndarray, pattern: tuple[int, int], detector: str = "sb") -> list | None:
    """Board corners in each plane of an [H, W, C] image, or None unless the board is found in every plane."""
    corners = [detect_checkerboard(planes_to_uint16(image[..., k]), pattern, detector) for k in range(image.shape[2])]
    return corners if all(c is not None for c in corners) else None


def calibrate_channels(corners_per_view: list[list | None], image_size: tuple[int, int], channels: tuple[str, ...],
                       pattern: tuple[int, int], square_mm: float, reference: str = "G",
                       names: list[str] | None = None) -> ChannelCalibration:
    """Calibrate each channel separately from ``corners_per_view`` (per view: one (N, 2) corner array per
    channel as ``detect_channels`` gives, or None), and measure each channel's magnification against
    ``reference``."""
    if reference not in channels:
        raise ValueError(f"reference channel {reference!r} is not among {channels}")
    names = list(names) if names is not None else [f"view_{k:03d}" for k in range(len(corners_per_view))]
    used = [(n, c) for n, c in zip(names, corners_per_view) if c is not None]
    if len(used) < 3:
        raise ValueError(f"the board was found in every channel of {len(used)} views; need at least 3")
    found = {c: [corners[k] for _, corners in used] for k, c in enumerate(channels)}
    results = {c: calibrate_camera(found[c], image_size, pattern, square_mm * 1e-3, names=[n for n, _ in used])
               for c in channels}
    ref = results[reference]
    focal = {c: float((r.K[0, 0] + r.K[1, 1]) / (ref.K[0, 0] + ref.K[1, 1]) - 1.0) for c, r in results.items()}
    centre = ref.K[:2, 2]
    p = np.concatenate(found[reference]) - centre
    scale = {c: float(np.sum((np.concatenate(found[c]) - centre) * p) / np.sum(p * p) - 1.0) for c in channels}
    return ChannelCalibration(tuple(channels), reference, results, focal, scale)
