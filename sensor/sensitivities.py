"""Channel spectral sensitivities from three sources: colour-science's measured cameras, CSV files, or a model
built from silicon quantum efficiency x colour filter x IR-cut filter.

``quantum_efficiency(wavelengths_nm, source, peak_qe, extra_channels)`` dispatches on ``source``:

- a key of ``colour.MSDS_CAMERA_SENSITIVITIES`` ("Nikon 5100 (NPL)"; "Sigma SDMerill (NPL)", the layers of a
  stacked Foveon-type sensor) or "mono": ``sensor.spectral.quantum_efficiency`` (unchanged behaviour);
- a path ending in ``.csv``: first column wavelength in nm, one column per channel, a header row naming the
  channels (their first letter, upper-cased, is the channel letter); relative values, scaled so the most
  sensitive channel peaks at ``peak_qe``, linear interpolation inside the table, zero outside;
- "silicon": QE_c(lambda) = peak_qe * Q_Si(lambda) T_c(lambda) T_IR(lambda) / max over lambda and c, with
  Q_Si = 1 - exp(-alpha(lambda) d) the fraction of photons absorbed in a collection depth d = 3 um (alpha:
  absorption coefficient of crystalline silicon at 300 K, Green 2008, values rounded), dye filters T_c
  (Gaussian transmission bands for G and B, a logistic long-pass for R, 1 for W / C), and an IR-cut filter
  T_IR(lambda) = 1 / (1 + exp((lambda - 650 nm) / 8 nm)).

Clear channels ("W" in RGBW, "C" in RCCC) of the measured and silicon sources: the colour filter removed,
i.e. the same silicon and IR cut. For a measured set that is the "mono" curve of ``sensor.spectral``
(S_R + S_G + S_B of the Nikon 5100 (NPL) set, the only measured set with an IR cut over 380-780 nm), scaled so
its peak QE is ``peak_qe``.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from . import spectral

CLEAR = ("W", "C")
# Absorption coefficient of crystalline silicon at 300 K [1/cm]: M. A. Green, "Self-consistent optical
# parameters of intrinsic silicon at 300 K including temperature coefficients", Solar Energy Materials and Solar
# Cells 92 (2008) 1305-1310, Table 1, rounded to 2-3 significant figures.
SILICON_ALPHA_PER_CM = (
    (350, 1.04e6), (400, 9.52e4), (450, 2.55e4), (500, 1.11e4), (550, 6.39e3), (600, 4.14e3), (650, 2.81e3),
    (700, 1.90e3), (750, 1.30e3), (800, 8.50e2), (850, 5.35e2), (900, 3.06e2), (950, 1.57e2), (1000, 6.40e1),
    (1050, 1.63e1), (1100, 3.50e0))
SILICON_DEPTH_UM = 3.0


def silicon_qe(wavelengths_nm, depth_um=SILICON_DEPTH_UM):
    """Q_Si = 1 - exp(-alpha(lambda) d): absorbed fraction in depth d (log-linear interpolation of alpha)."""
    wl, alpha = np.array(SILICON_ALPHA_PER_CM, dtype=np.float64).T
    log_alpha = np.interp(np.asarray(wavelengths_nm, dtype=np.float64), wl, np.log(alpha))
    return 1.0 - np.exp(-np.exp(log_alpha) * depth_um * 1e-4)


def ir_cut(wavelengths_nm, edge_nm=650.0, width_nm=8.0):
    """T_IR = 1 / (1 + exp((lambda - edge) / width))."""
    return 1.0 / (1.0 + np.exp((np.asarray(wavelengths_nm, dtype=np.float64) - edge_nm) / width_nm))


def dye_filter(wavelengths_nm, channel):
    """Model colour-filter transmission: G and B Gaussian (centre 535 / 460 nm, sigma 40 / 35 nm), R a logistic
    long-pass at 590 nm (width 12 nm), clear channels 1."""
    wl = np.asarray(wavelengths_nm, dtype=np.float64)
    if channel == "R":
        return 1.0 / (1.0 + np.exp(-(wl - 590.0) / 12.0))
    if channel == "G":
        return np.exp(-0.5 * ((wl - 535.0) / 40.0) ** 2)
    if channel == "B":
        return np.exp(-0.5 * ((wl - 460.0) / 35.0) ** 2)
    if channel in CLEAR:
        return np.ones_like(wl)
    raise ValueError(f"silicon sensitivities: no model filter for channel {channel!r}; allowed: R, G, B, W, C")


def _csv(path, wavelengths_nm):
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"sensitivities: CSV file {path} not found")
    header = path.read_text().splitlines()[0].split(",")
    table = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    if table.shape[1] < 2 or len(header) != table.shape[1]:
        raise ValueError(f"sensitivities: {path} must have a header and columns wavelength_nm, channel...")
    wl = np.asarray(wavelengths_nm, dtype=np.float64)
    values = np.stack([np.interp(wl, table[:, 0], table[:, c], left=0.0, right=0.0)
                       for c in range(1, table.shape[1])], axis=1)
    return values / table[:, 1:].max(), tuple(h.strip()[0].upper() for h in header[1:])


def quantum_efficiency(wavelengths_nm, source="Nikon 5100 (NPL)", peak_qe=0.5, extra_channels=()):
    """(QE float64 [n_wl, C] electrons per photon, channel letters) of ``source``; ``extra_channels``: clear
    channels ("W", "C") to append when a CFA asks for them (see the module docstring)."""
    wl = np.asarray(wavelengths_nm, dtype=np.float64)
    extra = tuple(c for c in extra_channels if c in CLEAR)
    if isinstance(source, str) and source.lower().endswith(".csv"):
        qe, names = _csv(source, wl)
        return peak_qe * qe, names
    if source == "silicon":
        names = ("R", "G", "B", *extra)
        grid = np.arange(350.0, 1101.0, 1.0)
        norm = max((silicon_qe(grid) * dye_filter(grid, c) * ir_cut(grid)).max() for c in "RGB")
        qe = np.stack([silicon_qe(wl) * dye_filter(wl, c) * ir_cut(wl) for c in names], axis=1)
        return peak_qe * qe / norm, names
    qe, names = spectral.quantum_efficiency(wl, source, peak_qe)
    if extra and source != spectral.MONO:
        clear = spectral.quantum_efficiency(wl, spectral.MONO, peak_qe)[0]
        qe = np.concatenate([qe] + [clear] * len(extra), axis=1)
        names = names + extra
    return qe, names
