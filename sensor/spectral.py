"""Spectral response of the sensor: quantum efficiency and its electrons-per-joule band weights.

QE(lambda) [electrons per photon] comes from colour-science's measured camera sensitivities
(``colour.MSDS_CAMERA_SENSITIVITIES``, relative curves; NPL measurements, Darrodi et al. 2015,
"Reference data set for camera spectral sensitivity estimation", JOSA A 32(3)). A photon of wavelength
lambda carries h c / lambda joules, so the response to radiant energy is w(lambda) = QE(lambda) lambda / (h c)
[electrons per joule] (DESIGN.md, camera equation).
"""

import functools

import colour
import numpy as np
from scipy.constants import c as SPEED_OF_LIGHT_M_PER_S
from scipy.constants import h as PLANCK_J_S

MONO = "mono"
# The mono sensor is the Nikon set with its dyes summed: a broad panchromatic curve of the same silicon and IR cut.
_MONO_SOURCE = "Nikon 5100 (NPL)"


def quantum_efficiency(wavelengths_nm, sensitivities="Nikon 5100 (NPL)", peak_qe=0.5):
    """QE(lambda) per channel, in electrons per photon.

    QE_c(lambda) = peak_qe * S_c(lambda) / max_{c, lambda_k} S_c(lambda_k), with S_c the tabulated relative
    sensitivities (any key of ``colour.MSDS_CAMERA_SENSITIVITIES``), linearly interpolated onto
    ``wavelengths_nm`` and zero outside the tabulated range. The peak is taken over the table, not over the
    requested grid, so QE(lambda) does not depend on how it is sampled; linear interpolation neither
    overshoots nor goes negative, so max QE <= peak_qe with equality where the grid hits the tabulated peak.

    ``sensitivities="mono"``: one channel "Y", S = S_R + S_G + S_B of the Nikon 5100 (NPL) set, i.e. the same
    silicon and IR-cut filter with the colour dyes summed (an approximation of a monochrome variant).

    Returns (qe float64 [n_wl, C], channel_names tuple of str), channel names being the first letter of the
    tabulated labels ("R", "G", "B").
    """
    wavelengths_nm = np.asarray(wavelengths_nm, dtype=np.float64)
    source = _MONO_SOURCE if sensitivities == MONO else sensitivities
    if source not in colour.MSDS_CAMERA_SENSITIVITIES:
        allowed = [MONO, *colour.MSDS_CAMERA_SENSITIVITIES]
        raise ValueError(f"sensitivities: unknown set {sensitivities!r}; allowed: {allowed}")
    relative, names = _relative(wavelengths_nm.tobytes(), sensitivities)
    return peak_qe * relative, names


@functools.lru_cache(maxsize=64)
def _relative(wavelengths: bytes, sensitivities: str) -> tuple[np.ndarray, tuple]:
    """(S_c / max S on the grid of ``wavelengths`` (float64 bytes), names): colour-science's interpolation is the
    slow part of assembling a config, and its tables do not change, so each (grid, set) is computed once (a
    read-only array)."""
    wavelengths_nm = np.frombuffer(wavelengths, dtype=np.float64)
    source = _MONO_SOURCE if sensitivities == MONO else sensitivities
    msds = colour.MSDS_CAMERA_SENSITIVITIES[source].copy()
    msds.interpolator = colour.LinearInterpolator
    msds.extrapolator_kwargs = {"method": "Constant", "left": 0.0, "right": 0.0}
    relative = np.atleast_2d(msds[wavelengths_nm]).reshape(wavelengths_nm.size, -1)
    table = msds.values
    names = tuple(label[0].upper() for label in msds.labels)
    if sensitivities == MONO:
        relative = relative.sum(axis=1, keepdims=True)
        table = table.sum(axis=1)
        names = ("Y",)
    relative = relative / table.max()
    relative.flags.writeable = False
    return relative, names


def electrons_per_joule(wavelengths_nm, qe):
    """Energy response w_c(lambda) = QE_c(lambda) * lambda / (h c) [electrons per joule], lambda in metres.

    ``qe`` is [n_wl, C] (or [n_wl]); h and c from scipy.constants (CODATA).
    """
    wavelengths_m = np.asarray(wavelengths_nm, dtype=np.float64) * 1e-9
    qe = np.asarray(qe, dtype=np.float64)
    photons_per_joule = wavelengths_m / (PLANCK_J_S * SPEED_OF_LIGHT_M_PER_S)
    return qe * photons_per_joule.reshape((-1,) + (1,) * (qe.ndim - 1))


def channel_response(wavelengths_nm, qe, spd):
    """Channel responses R_c = integral spd(lambda) w_c(lambda) dlambda (trapezoid rule over ``wavelengths_nm``).

    w_c is ``electrons_per_joule(wavelengths_nm, qe)``; ``spd`` is a spectral power quantity per nm on the
    same grid, [n_wl] or [n_wl, K] (K spectra, e.g. illuminant x reflectance of each chart patch).
    Returns [C] or [K, C]: electrons per (unit of spd x nm), e.g. electrons s^-1 m^-2 sr^-1 for radiance.
    """
    wavelengths_nm = np.asarray(wavelengths_nm, dtype=np.float64)
    weights = electrons_per_joule(wavelengths_nm, np.reshape(qe, (wavelengths_nm.size, -1)))  # [n_wl, C]
    spd = np.asarray(spd, dtype=np.float64)
    integrand = spd[:, :, None] * weights[:, None, :] if spd.ndim == 2 else spd[:, None] * weights
    return np.trapezoid(integrand, wavelengths_nm, axis=0)


def illuminant_spd(name, wavelengths_nm):
    """Relative SPD of a CIE illuminant from ``colour.SDS_ILLUMINANTS`` ("D65", "A", "FL2", ...) on the grid.

    colour's own interpolation inside the table (CIE 015:2018 tables, 5 nm), zero outside it: light the table
    does not describe is not assumed to exist.
    """
    if name not in colour.SDS_ILLUMINANTS:
        raise ValueError(f"illuminant: unknown {name!r}; allowed: {sorted(colour.SDS_ILLUMINANTS)}")
    sd = colour.SDS_ILLUMINANTS[name].copy()
    sd.extrapolator_kwargs = {"method": "Constant", "left": 0.0, "right": 0.0}
    return np.asarray(sd[np.asarray(wavelengths_nm, dtype=np.float64)], dtype=np.float64)
