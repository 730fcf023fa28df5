"""Spectra as Mitsuba spectrum dictionaries (the spectra themselves are in ``camsim.optics.spectra``)."""
from __future__ import annotations

import numpy as np


def to_mitsuba(wavelengths_nm: np.ndarray, values) -> dict:
    """A Mitsuba ``irregular`` spectrum; a scalar gives a flat (``uniform``) one."""
    if np.ndim(values) == 0:
        return {"type": "uniform", "value": float(values)}
    values = np.asarray(values, dtype=np.float64)
    return {"type": "irregular", "wavelengths": ", ".join(f"{w:.6g}" for w in wavelengths_nm),
            "values": ", ".join(f"{v:.9g}" for v in values)}
