"""Sharpness: the slanted-edge modulation transfer function (MTF) in the manner of ISO 12233, and MTF50.

Steps (ISO 12233:2017 Annex D; P. D. Burns, "Slanted-edge MTF for digital camera and scanner analysis", PICS 2000,
and his sfrmat3): edge detection and a straight-line fit of its position per row (``calibrate.edge``); the pixels
projected onto the edge normal and averaged in 1/4-pixel bins, a 4x oversampled edge spread function (ESF); its
derivative, the line spread function (LSF), by the central difference; a Hamming window centred on the LSF's
centroid; the magnitude of the (zero-padded) FFT normalised to 1 at zero frequency. The two filters the estimator
itself applies are divided out, so the result is the system's MTF (optics x pixel aperture x whatever processing
the image had):

* 1/4-pixel binning averages the ESF over a box of width Delta = 1/4 px:  H_bin(f) = sinc(f Delta);
* the central difference over +-Delta:  H_diff(f) = sin(2 pi f Delta) / (2 pi f Delta).

Frequencies are in cycles per pixel along the edge normal (Nyquist = 0.5); cycles per pixel / pitch (mm) gives
line pairs per mm. MTF50 is the lowest frequency at which the MTF falls to 0.5 (linear interpolation).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .edge import Edge, binned_esf, find_edge

NYQUIST_CY_PX = 0.5


@dataclass(frozen=True)
class MTFResult:
    """Slanted-edge MTF. ``frequency_cy_px`` and ``mtf`` up to ``max_frequency`` (1 cycle/pixel by default);
    ``pixel_pitch_mm`` (along the edge normal) converts to lp/mm when given."""

    frequency_cy_px: np.ndarray
    mtf: np.ndarray
    esf_x_px: np.ndarray
    esf: np.ndarray
    lsf: np.ndarray
    edge: Edge
    pixel_pitch_mm: float | None = None

    @property
    def angle_deg(self) -> float:
        return self.edge.angle_deg

    def at(self, frequency_cy_px: float) -> float:
        """MTF at a frequency in cycles per pixel (linear interpolation)."""
        return float(np.interp(frequency_cy_px, self.frequency_cy_px, self.mtf))

    def frequency_at(self, level: float) -> float:
        """Lowest frequency (cycles/pixel) where the MTF falls to ``level``; nan if it stays above it."""
        return frequency_at(self.frequency_cy_px, self.mtf, level)

    @property
    def mtf50_cy_px(self) -> float:
        return self.frequency_at(0.5)

    @property
    def mtf_half_nyquist(self) -> float:
        """MTF at Nyquist/2 = 0.25 cycles/pixel."""
        return self.at(0.5 * NYQUIST_CY_PX)

    def to_lp_mm(self, frequency_cy_px: float) -> float:
        if self.pixel_pitch_mm is None:
            raise ValueError("pixel_pitch_mm: not given; needed for line pairs per mm")
        return frequency_cy_px / self.pixel_pitch_mm

    @property
    def mtf50_lp_mm(self) -> float:
        return self.to_lp_mm(self.mtf50_cy_px)


def slanted_edge_mtf(image: np.ndarray, pixel_pitch_um: float | None = None, bin_px: float = 0.25,
                     max_frequency_cy_px: float = 1.0, pad_factor: int = 4) -> MTFResult:
    """MTF of the one slanted edge in ``image`` (2-D, linear values; a region with a single straight edge at a
    few degrees from a pixel axis). ``pixel_pitch_um`` (along the edge normal) gives line pairs per mm.
    ``pad_factor`` zero-pads the windowed LSF (a finer frequency grid; the DTFT itself is unchanged)."""
    edge = find_edge(image)
    x, esf = binned_esf(edge, bin_px)
    lsf = np.gradient(esf, bin_px)
    centre = float(np.sum(x * lsf) / np.sum(lsf))
    half = max(centre - x[0], x[-1] - centre)
    window = 0.54 + 0.46 * np.cos(np.pi * np.clip((x - centre) / half, -1.0, 1.0))
    n = pad_factor * x.size
    spectrum = np.abs(np.fft.rfft(lsf * window, n=n))
    freq = np.fft.rfftfreq(n, d=bin_px)
    keep = freq <= max_frequency_cy_px
    freq, spectrum = freq[keep], spectrum[keep]
    arg = 2.0 * np.pi * freq * bin_px
    h_diff = np.where(arg > 0, np.sin(arg) / np.where(arg > 0, arg, 1.0), 1.0)
    mtf = spectrum / spectrum[0] / (np.sinc(freq * bin_px) * h_diff)
    return MTFResult(frequency_cy_px=freq, mtf=mtf, esf_x_px=x, esf=esf, lsf=lsf, edge=edge,
                     pixel_pitch_mm=None if pixel_pitch_um is None else pixel_pitch_um * 1e-3)


# Analytic MTFs the measurements are compared with (frequency in cycles per unit of the length given); the
# diffraction-limited one is camsim.optics.diffraction.diffraction_otf.

def pixel_aperture_mtf(frequency_cy_px):
    """A square pixel of full fill factor along a pixel axis: |sinc(f)| (f in cycles/pixel)."""
    return np.abs(np.sinc(np.asarray(frequency_cy_px, dtype=float)))


def defocus_mtf(frequency, blur_diameter):
    """Geometric-optics MTF of a uniform disc of diameter c: |2 J1(pi c f) / (pi c f)| (f in cycles per the unit
    of ``blur_diameter``)."""
    from scipy.special import j1

    v = np.pi * blur_diameter * np.asarray(frequency, dtype=float)
    return np.abs(np.where(v > 1e-12, 2.0 * j1(v) / np.where(v > 1e-12, v, 1.0), 1.0))


def frequency_at(frequency, mtf, level: float = 0.5) -> float:
    """Lowest frequency at which a sampled MTF curve falls to ``level`` (linear interpolation; nan if never)."""
    frequency, mtf = np.asarray(frequency, float), np.asarray(mtf, float)
    below = np.nonzero(mtf < level)[0]
    if below.size == 0:
        return float("nan")
    k = below[0]
    if k == 0:
        return float(frequency[0])
    return float(frequency[k - 1] + (mtf[k - 1] - level) * (frequency[k] - frequency[k - 1]) / (mtf[k - 1] - mtf[k]))
