"""Demosaicing: a CFA mosaic [H, W] -> an RGB image [H, W, 3] (float32, channels in R, G, B order).

Methods live in a registry (``METHODS``); a later method registers itself with ``@register("name")``.

- "bilinear": normalised convolution (Knutsson & Westin 1993) with the 3x3 tent kernel, sampled values kept.
  For a Bayer tile this is exactly classic bilinear interpolation (missing green = mean of the 4 neighbours,
  missing red/blue = mean of the 2 or 4 nearest samples), and it stays defined for other tiles and at borders.
- "opencv": OpenCV's bilinear Bayer conversion; "opencv_ea": OpenCV's edge-aware variant (_EA codes);
  both take 8- or 16-bit input. "opencv_vng": variable number of gradients (Chang et al. 1999; _VNG codes),
  which OpenCV implements for 8-bit input only, so the data are quantised to 256 levels: lossy on purpose.

OpenCV's two-letter Bayer codes name the pattern by the second row's second and third pixels, not by the top-left
2x2 block, so sensor RGGB is OpenCV "BG" (found empirically and checked in tests/sensor/test_model.py).
Float input goes to OpenCV as integers through an affine map of its range, which is undone afterwards.
"""

import cv2
import numpy as np

from .cfa import BAYER_PATTERNS, pattern_array, pattern_mask
from .demosaic_generic import generic

RGB = ("R", "G", "B")
OPENCV_BAYER_CODES = {"RGGB": "BG", "BGGR": "RG", "GRBG": "GB", "GBRG": "GR"}
_TENT = np.array([[1, 2, 1], [2, 4, 2], [1, 2, 1]], dtype=np.float32) / 16
METHODS = {}


def register(name):
    """Decorator adding f(raw float32/uint16 [H, W], pattern) -> float32 [H, W, 3] to ``METHODS``."""
    def add(method):
        METHODS[name] = method
        return method
    return add


def demosaic(raw, pattern="RGGB", method="opencv"):
    """Interpolate the two missing channels at every pixel. raw: float32 or uint16 [H, W] (DN or normalised)."""
    if method not in METHODS:
        raise ValueError(f"demosaic method: unknown {method!r}; allowed: {sorted(METHODS)}")
    return METHODS[method](np.asarray(raw), pattern)


@register("bilinear")
def bilinear(raw, pattern):
    """out_c = (k * (m_c raw)) / (k * m_c) off the samples of c, raw on them; k the tent kernel, m_c the c mask."""
    raw = raw.astype(np.float32)
    mask = pattern_mask(pattern, raw.shape, RGB)
    out = np.empty(raw.shape + (3,), dtype=np.float32)
    for c in range(3):  # three channels, each a whole-image convolution
        m = mask[..., c].astype(np.float32)
        # BORDER_REFLECT_101 mirrors about the edge pixel, which keeps any even-period tile in phase.
        num = cv2.filter2D(raw * m, -1, _TENT, borderType=cv2.BORDER_REFLECT_101)
        den = cv2.filter2D(m, -1, _TENT, borderType=cv2.BORDER_REFLECT_101)
        out[..., c] = np.where(mask[..., c], raw, num / np.maximum(den, np.finfo(np.float32).tiny))
    return out


def _opencv_code(pattern, suffix):
    tile = pattern_array(pattern)
    name = next((n for n, t in BAYER_PATTERNS.items() if np.array_equal(tile, t)), None)
    if name is None:
        raise ValueError(f"OpenCV demosaicing supports the Bayer tiles {list(BAYER_PATTERNS)} only, got {tile}")
    return getattr(cv2, f"COLOR_Bayer{OPENCV_BAYER_CODES[name]}2RGB{suffix}")


def _opencv(raw, pattern, suffix, dtype):
    """cv2.cvtColor with the Bayer code for ``pattern``; non-``dtype`` input is mapped affinely onto its range."""
    code = _opencv_code(pattern, suffix)
    if raw.dtype == dtype:
        return cv2.cvtColor(raw, code).astype(np.float32)
    top = np.iinfo(dtype).max
    low, high = float(raw.min()), float(raw.max())
    span = (high - low) or 1.0
    quantised = np.rint((raw.astype(np.float32) - low) * np.float32(top / span)).astype(dtype)
    return cv2.cvtColor(quantised, code).astype(np.float32) * np.float32(span / top) + np.float32(low)


@register("opencv")
def opencv_bilinear(raw, pattern):
    """OpenCV bilinear (COLOR_Bayer??2RGB), 8/16-bit."""
    return _opencv(raw, pattern, "", np.uint8 if raw.dtype == np.uint8 else np.uint16)


@register("opencv_ea")
def opencv_edge_aware(raw, pattern):
    """OpenCV edge-aware (COLOR_Bayer??2RGB_EA), 8/16-bit."""
    return _opencv(raw, pattern, "_EA", np.uint8 if raw.dtype == np.uint8 else np.uint16)


@register("opencv_vng")
def opencv_vng(raw, pattern):
    """OpenCV VNG (COLOR_Bayer??2RGB_VNG), 8-bit only: other input is quantised to 256 levels of its range."""
    return _opencv(raw, pattern, "_VNG", np.uint8)


@register("malvar2004")
def _malvar2004(raw, pattern):
    """Malvar-He-Cutler 2004 gradient-corrected linear interpolation (sensor/demosaic_bayer.py)."""
    from .demosaic_bayer import malvar2004

    return malvar2004(raw, pattern)


@register("menon2007")
def _menon2007(raw, pattern):
    """Menon et al. 2007 DDFAPD with the refining step (sensor/demosaic_bayer.py)."""
    from .demosaic_bayer import menon2007

    return menon2007(raw, pattern)


def _libraw_method(name):
    def method(raw, pattern):
        from .demosaic_libraw import libraw_demosaic

        return libraw_demosaic(raw, pattern, name)

    method.__doc__ = f"LibRaw's {name.split('_', 1)[1].upper()} through rawpy on an in-memory DNG."
    return method


for _name in ("libraw_ahd", "libraw_dcb", "libraw_dht", "libraw_aahd", "libraw_vng", "libraw_ppg"):
    register(_name)(_libraw_method(_name))

register("generic")(generic)  # any CFA tile: RGBW, RCCC, X-Trans
