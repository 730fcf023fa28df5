"""Spectra as Mitsuba spectrum dictionaries (the spectra themselves are in ``camsim.optics.spectra``)."""
from __future__ import annotations

import numpy as np


def to_mitsuba(wavelengths_nm: np.ndarray, values) -> dict:
    """A Mitsuba ``regular`` spectrum when the wavelengths are evenly spaced (evaluated in O(1), where
    ``irregular`` searches its table on every lookup), else an ``irregular`` one; a scalar gives a flat
    (``uniform``) one."""
    if np.ndim(values) == 0:
        return {"type": "uniform", "value": float(values)}
    values = np.asarray(values, dtype=np.float64)
    wavelengths_nm = np.asarray(wavelengths_nm, dtype=np.float64)
    steps = np.diff(wavelengths_nm)
    if len(steps) > 1 and np.allclose(steps, steps[0], rtol=1e-9, atol=0.0):
        return {"type": "regular", "wavelength_min": float(wavelengths_nm[0]),
                "wavelength_max": float(wavelengths_nm[-1]), "values": ", ".join(f"{v:.9g}" for v in values)}
    return {"type": "irregular", "wavelengths": ", ".join(f"{w:.6g}" for w in wavelengths_nm),
            "values": ", ".join(f"{v:.9g}" for v in values)}
