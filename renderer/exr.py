"""Spectral radiance cubes as OpenEXR in the layout of Fichet, Pacanowski and Wilkie, "An OpenEXR Layout for
Spectral Images", JCGT 10(3), 2021: one channel per wavelength named ``S0.<wavelength>nm`` (Stokes component
S0, decimal comma because '.' separates layers), attributes ``spectralLayoutVersion`` and ``emissiveUnits``."""
from __future__ import annotations

from pathlib import Path

import numpy as np

EMISSIVE_UNITS = "W.m^-2.sr^-1"


def channel_name(wavelength_nm: float) -> str:
    return f"S0.{f'{wavelength_nm:.6g}'.replace('.', ',')}nm"


def write_spectral(path: Path, cube: np.ndarray, wavelengths_nm) -> None:
    """Write ``cube`` [H, W, N] of spectral radiance (W m^-2 sr^-1 nm^-1) at band centres ``wavelengths_nm``."""
    import OpenEXR

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    channels = {channel_name(w): np.ascontiguousarray(cube[:, :, i], dtype=np.float32)
                for i, w in enumerate(wavelengths_nm)}
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage,
              "spectralLayoutVersion": "1.0", "emissiveUnits": EMISSIVE_UNITS, "polarisationHandedness": "right"}
    OpenEXR.File(header, channels).write(str(path))


def read_spectral(path: Path) -> tuple[np.ndarray, np.ndarray, dict]:
    """(wavelengths_nm, cube [H, W, N], header) of a file written by ``write_spectral``."""
    import OpenEXR

    f = OpenEXR.File(str(path))
    names = [n for n in f.channels() if n.startswith("S0.") and n.endswith("nm")]
    wavelengths = np.array([float(n[3:-2].replace(",", ".")) for n in names])
    order = np.argsort(wavelengths)
    cube = np.stack([f.channels()[names[i]].pixels for i in order], axis=2)
    return wavelengths[order], cube, dict(f.header())
