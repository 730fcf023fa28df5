"""Spectral radiance cubes as OpenEXR in the layout of Fichet, Pacanowski and Wilkie, "An OpenEXR Layout for
Spectral Images", JCGT 10(3), 2021: one channel per wavelength named ``S0.<wavelength>nm`` (Stokes component
S0, decimal comma because '.' separates layers), attributes ``spectralLayoutVersion`` and ``emissiveUnits``, and
the RGB preview the layout recommends for viewers that do not read spectra (channels R, G, B, see
``preview_matrix``)."""
from __future__ import annotations

from pathlib import Path

import numpy as np

EMISSIVE_UNITS = "W.m^-2.sr^-1"
PREVIEW_CMFS = "CIE 1931 2 Degree Standard Observer"
K_M = 683.0  # lm W^-1, maximum luminous efficacy of photopic vision (the definition of the candela)
PREVIEW_DESCRIPTION = ("R, G, B: linear sRGB (Rec. 709 primaries, D65) of the spectral radiance, XYZ = 683 lm/W "
                       "x sum over bands of L_i xyz_bar(lambda_i) dlambda_i (CIE 1931 2 deg at the band centres, "
                       "band widths from the centres); Y in cd m^-2, so RGB (1, 1, 1) is 1 cd m^-2 of D65 white")


def channel_name(wavelength_nm: float) -> str:
    return f"S0.{f'{wavelength_nm:.6g}'.replace('.', ',')}nm"


def band_widths_nm(wavelengths_nm) -> np.ndarray:
    """Widths of contiguous bands with centres ``wavelengths_nm`` (any order): edges halfway between neighbouring
    centres, the outer edges as far out as the inner ones (exact for equal bands, render.spectral_cube_bands)."""
    centres = np.asarray(wavelengths_nm, dtype=np.float64)
    if centres.size < 2:
        raise ValueError("band_widths_nm: one band's width does not follow from its centre")
    order = np.argsort(centres)
    c = centres[order]
    mid = 0.5 * (c[1:] + c[:-1])
    edges = np.concatenate([[2 * c[0] - mid[0]], mid, [2 * c[-1] - mid[-1]]])
    widths = np.empty_like(centres)
    widths[order] = np.diff(edges)
    return widths


def preview_matrix(wavelengths_nm, widths_nm=None) -> np.ndarray:
    """M [N, 3] with linear sRGB = cube @ M for a cube of band-mean spectral radiance (W m^-2 sr^-1 nm^-1):
    XYZ = K_m sum_i L_i cmf(lambda_i) dlambda_i with colour-science's CIE 1931 2 deg CMFs at the band centres
    lambda_i (zero outside their 360-830 nm), then sRGB's XYZ -> RGB matrix. Y is luminance in cd m^-2."""
    import colour

    centres = np.asarray(wavelengths_nm, dtype=np.float64)
    widths = band_widths_nm(centres) if widths_nm is None else np.broadcast_to(widths_nm, centres.shape)
    cmfs = colour.MSDS_CMFS[PREVIEW_CMFS]
    inside = (centres >= cmfs.domain[0]) & (centres <= cmfs.domain[-1])
    xyz_bar = np.where(inside[:, None], cmfs[np.clip(centres, cmfs.domain[0], cmfs.domain[-1])], 0.0)
    return (K_M * xyz_bar * widths[:, None]) @ colour.RGB_COLOURSPACES["sRGB"].matrix_XYZ_to_RGB.T


def write_spectral(path: Path, cube: np.ndarray, wavelengths_nm, widths_nm=None) -> None:
    """Write ``cube`` [H, W, N] of spectral radiance (W m^-2 sr^-1 nm^-1) at band centres ``wavelengths_nm``, with
    the RGB preview (channels R, G, B by ``preview_matrix``; ``widths_nm`` the bands' widths, by default from the
    centres; a single band of unknown width gets no preview), its ``chromaticities`` (sRGB) and
    ``whiteLuminance`` 1 cd m^-2 (what RGB (1, 1, 1) is)."""
    import OpenEXR
    import colour

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    channels = {channel_name(w): np.ascontiguousarray(cube[:, :, i], dtype=np.float32)
                for i, w in enumerate(wavelengths_nm)}
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage,
              "spectralLayoutVersion": "1.0", "emissiveUnits": EMISSIVE_UNITS, "polarisationHandedness": "right"}
    if len(channels) > 1 or widths_nm is not None:
        # einsum's own loop, not BLAS: the same bytes whatever the thread count
        rgb = np.einsum("hwn,nc->hwc", np.asarray(cube, dtype=np.float32),
                        preview_matrix(wavelengths_nm, widths_nm).astype(np.float32))
        channels.update({c: np.ascontiguousarray(rgb[:, :, k], dtype=np.float32) for k, c in enumerate("RGB")})
        srgb = colour.RGB_COLOURSPACES["sRGB"]
        header.update({"chromaticities": tuple(float(v) for v in (*np.ravel(srgb.primaries), *srgb.whitepoint)),
                       "whiteLuminance": 1.0, "rgbPreview": PREVIEW_DESCRIPTION})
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
