"""Spectra for the scene: illuminants from colour-science scaled to a photometric level, and band layouts.

Photometry (CIE 15): illuminance E_v = K_m integral E_e(lambda) V(lambda) dlambda with K_m = 683 lm/W; luminance
L_v likewise from spectral radiance. A diffuse (Lambertian) surface of reflectance rho under spectral irradiance
E_e(lambda) has radiance L_e = rho E_e / pi.
"""
from __future__ import annotations

import functools

import numpy as np

K_M_LM_PER_W = 683.002  # maximum luminous efficacy, CIE 15:2018 (the value colour-science uses)


def wavelength_grid(step_nm: float = 5.0, range_nm: tuple[float, float] = (360.0, 830.0)) -> np.ndarray:
    """Wavelengths (nm) at which scene spectra are tabulated; Mitsuba's spectral range is 360-830 nm."""
    return np.arange(range_nm[0], range_nm[1] + 0.5 * step_nm, step_nm)


def _resample(sd, wavelengths_nm: np.ndarray) -> np.ndarray:
    return _resampled(sd, np.asarray(wavelengths_nm, dtype=np.float64).tobytes()).copy()


@functools.lru_cache(maxsize=64)
def _resampled(sd, wavelengths: bytes) -> np.ndarray:
    """``sd`` (one of colour-science's own datasets: they do not change) on the grid of ``wavelengths`` (float64
    bytes), computed once per (dataset, grid): the interpolation is the slow part of assembling a config."""
    import colour

    wavelengths_nm = np.frombuffer(wavelengths, dtype=np.float64)
    sd = sd.copy()
    shape = colour.SpectralShape(wavelengths_nm[0], wavelengths_nm[-1], wavelengths_nm[1] - wavelengths_nm[0])
    sd.interpolator = colour.LinearInterpolator
    # Beyond its table a spectrum keeps its end value (CIE D65 is tabulated to 780 nm by colour-science; the
    # CIE's own table runs on to 830 nm at about that level, so holding it is nearer the truth than zero).
    return sd.align(shape, extrapolator_kwargs={"method": "Constant"}).values.astype(np.float64)


def photopic_efficiency(wavelengths_nm: np.ndarray) -> np.ndarray:
    """CIE 1924 photopic luminous efficiency V(lambda) on the given wavelengths."""
    import colour

    return _resample(colour.colorimetry.SDS_LEFS_PHOTOPIC["CIE 1924 Photopic Standard Observer"], wavelengths_nm)


def photometric(wavelengths_nm: np.ndarray, spectral_values: np.ndarray) -> float:
    """K_m integral X(lambda) V(lambda) dlambda: lux for spectral irradiance, cd/m^2 for spectral radiance."""
    return float(K_M_LM_PER_W * np.trapezoid(spectral_values * photopic_efficiency(wavelengths_nm), wavelengths_nm))


def illuminant_spd(name: str, wavelengths_nm: np.ndarray, photometric_level: float) -> np.ndarray:
    """The named colour-science illuminant scaled so that its photometric value equals ``photometric_level``:
    spectral irradiance in W m^-2 nm^-1 for a level in lux, or spectral radiance in W m^-2 sr^-1 nm^-1 for cd/m^2."""
    import colour

    if name not in colour.SDS_ILLUMINANTS:
        raise KeyError(name)
    relative = _resample(colour.SDS_ILLUMINANTS[name], wavelengths_nm)
    return relative * (photometric_level / photometric(wavelengths_nm, relative))


def box_bands(range_nm: tuple[float, float], count: int) -> tuple[np.ndarray, np.ndarray]:
    """Centres and edges of ``count`` equal bands covering ``range_nm`` (for a spectral cube)."""
    edges = np.linspace(range_nm[0], range_nm[1], count + 1)
    return 0.5 * (edges[1:] + edges[:-1]), edges
