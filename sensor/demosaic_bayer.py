"""Bayer demosaicing by Malvar-He-Cutler (2004) and Menon et al. (2007, DDFAPD), float32 on OpenCV filters.

Both follow colour-demosaicing's reference implementations (same kernels, the same border handling, the same
order of updates) so their outputs agree with it to float32 rounding (tests/sensor/test_dng_demosaic.py); they are faster
because every filter is an OpenCV float32 convolution and each result is written only to the photosites of the
2x2 phase that needs it (strided slices) instead of masked ``np.where`` over whole float64 planes
(``benchmarks/demosaic.py`` prints the ratio).

A Bayer tile has four phases: R, B, "Gr" (green in a red row) and "Gb" (green in a blue row).
"""

import cv2
import numpy as np

from .cfa import BAYER_PATTERNS, pattern_array

REFLECT = cv2.BORDER_REFLECT  # scipy.ndimage mode "reflect": d c b a | a b c d
MIRROR = cv2.BORDER_REFLECT_101  # scipy.ndimage mode "mirror": d c b | a b c d

# Malvar, He & Cutler (2004), "High-quality linear interpolation for demosaicing of Bayer-patterned color images",
# ICASSP, Fig. 2 (the gain-optimised 5x5 filters, scaled by 1/8).
_G_AT_RB = np.array([[0, 0, -1, 0, 0], [0, 0, 2, 0, 0], [-1, 2, 4, 2, -1], [0, 0, 2, 0, 0], [0, 0, -1, 0, 0]],
                    np.float32) / 8
_RB_AT_G_ROW = np.array([[0, 0, 0.5, 0, 0], [0, -1, 0, -1, 0], [-1, 4, 5, 4, -1], [0, -1, 0, -1, 0],
                         [0, 0, 0.5, 0, 0]], np.float32) / 8  # the missing colour's samples left and right
_RB_AT_G_COL = np.ascontiguousarray(_RB_AT_G_ROW.T)  # ... above and below
_RB_AT_BR = np.array([[0, 0, -1.5, 0, 0], [0, 2, 0, 2, 0], [-1.5, 0, 6, 0, -1.5], [0, 2, 0, 2, 0],
                      [0, 0, -1.5, 0, 0]], np.float32) / 8

# Menon, Andriani & Calvagno (2007), "Demosaicing with directional filtering and a posteriori decision",
# IEEE TIP 16(1): green filter h0 + h1 (eq. 4), classifier window (Sec. III-B), bilinear colour-difference kernel.
_H_GREEN = np.array([[-0.25, 0.5, 0.5, 0.5, -0.25]], np.float32)
_K_CLASSIFY = np.array([[0, 0, 1, 0, 1], [0, 0, 0, 1, 0], [0, 0, 3, 0, 3], [0, 0, 0, 1, 0], [0, 0, 1, 0, 1]],
                       np.float32)
_K_PAIR = np.array([[0.5, 0, 0.5]], np.float32)
_K_MEAN3 = np.full((1, 3), 1 / 3, np.float32)


def bayer_phases(pattern, method):
    """{"R": (y, x), "B": ..., "Gr": ..., "Gb": ...}: the offset of each phase in the 2x2 tile.

    Raises ValueError naming ``method`` when ``pattern`` is not one of the four Bayer tiles."""
    tile = pattern_array(pattern)
    if not any(tile.shape == (2, 2) and np.array_equal(tile, t) for t in BAYER_PATTERNS.values()):
        raise ValueError(f"demosaic method {method!r} handles the Bayer tiles {list(BAYER_PATTERNS)} only; "
                         f"got {tile.tolist()} (use 'bilinear' for other CFAs)")
    where = {c: [(y, x) for y in range(2) for x in range(2) if tile[y, x] == c] for c in "RGB"}
    (ry, rx), (by, bx) = where["R"][0], where["B"][0]
    return {"R": (ry, rx), "B": (by, bx), "Gr": (ry, 1 - rx), "Gb": (by, 1 - bx)}


def _at(image, phase):
    """Strided view of the photosites of one phase."""
    y, x = phase
    return image[y::2, x::2]


def _h(image, kernel, border=MIRROR):
    return cv2.filter2D(image, -1, kernel, borderType=border)


def _v(image, kernel, border=MIRROR):
    return cv2.filter2D(image, -1, kernel.T, borderType=border)


def malvar2004(raw, pattern):
    """Malvar-He-Cutler: bilinear interpolation corrected by the Laplacian of the sampled channel,
    e.g. G(R site) = G_bilinear + alpha (R - R_neighbours), as the four fixed 5x5 filters of Fig. 2."""
    phases = bayer_phases(pattern, "malvar2004")
    cfa = np.ascontiguousarray(raw, dtype=np.float32)
    g = _h(cfa, _G_AT_RB, REFLECT)  # green everywhere, then the green sites overwritten by their samples
    at_g_row = _h(cfa, _RB_AT_G_ROW, REFLECT)
    at_g_col = _h(cfa, _RB_AT_G_COL, REFLECT)
    at_br = _h(cfa, _RB_AT_BR, REFLECT)
    planes = []
    for own, other, own_row, other_row in (("R", "B", "Gr", "Gb"), ("B", "R", "Gb", "Gr")):
        plane = np.empty_like(cfa)  # contiguous planes: strided writes within one plane, merged at the end
        _at(plane, phases[own])[...] = _at(cfa, phases[own])
        _at(plane, phases[other])[...] = _at(at_br, phases[other])
        _at(plane, phases[own_row])[...] = _at(at_g_row, phases[own_row])
        _at(plane, phases[other_row])[...] = _at(at_g_col, phases[other_row])
        planes.append(plane)
    for p in ("Gr", "Gb"):
        _at(g, phases[p])[...] = _at(cfa, phases[p])
    return cv2.merge([planes[0], g, planes[1]])


def menon2007(raw, pattern, refining_step=True):
    """DDFAPD: green interpolated horizontally and vertically (h0 + h1), the direction with the smaller
    colour-difference gradient in a 5x5 window chosen per pixel (the a posteriori decision), red and blue from
    bilinear colour differences along it; then the refining step of Sec. IV."""
    ph = bayer_phases(pattern, "menon2007")
    cfa = np.ascontiguousarray(raw, dtype=np.float32)
    shape = cfa.shape
    green_h, green_v = _h(cfa, _H_GREEN), _v(cfa, _H_GREEN)
    diff_h = np.zeros(shape, np.float32)
    diff_v = np.zeros(shape, np.float32)
    for p in ("R", "B"):
        _at(diff_h, ph[p])[...] = _at(cfa, ph[p]) - _at(green_h, ph[p])
        _at(diff_v, ph[p])[...] = _at(cfa, ph[p]) - _at(green_v, ph[p])
    # D_H(x) = |C_H(x) - C_H(x + 2)| with the image mirrored at the far edge (np.pad "reflect").
    pad_h = cv2.copyMakeBorder(diff_h, 0, 0, 0, 2, MIRROR)
    pad_v = cv2.copyMakeBorder(diff_v, 0, 2, 0, 0, MIRROR)
    grad_h = np.abs(diff_h - pad_h[:, 2:])
    grad_v = np.abs(diff_v - pad_v[2:, :])
    # scipy's convolve flips the kernel; filter2D correlates: pass the flipped kernel, zero outside the image.
    score_h = cv2.filter2D(grad_h, -1, _K_CLASSIFY[::-1, ::-1].copy(), borderType=cv2.BORDER_CONSTANT)
    score_v = cv2.filter2D(grad_v, -1, _K_CLASSIFY.T[::-1, ::-1].copy(), borderType=cv2.BORDER_CONSTANT)
    horizontal = score_v >= score_h
    g = np.where(horizontal, green_h, green_v)
    for p in ("Gr", "Gb"):
        _at(g, ph[p])[...] = _at(cfa, ph[p])
    r = np.zeros(shape, np.float32)
    b = np.zeros(shape, np.float32)
    _at(r, ph["R"])[...] = _at(cfa, ph["R"])
    _at(b, ph["B"])[...] = _at(cfa, ph["B"])
    g_h, g_v = _h(g, _K_PAIR), _v(g, _K_PAIR)
    # Red and blue at green sites: the colour difference to green, averaged over the two samples of the row/column.
    r_h, r_v = _h(r, _K_PAIR), _v(r, _K_PAIR)
    _at(r, ph["Gr"])[...] = _at(g, ph["Gr"]) + _at(r_h, ph["Gr"]) - _at(g_h, ph["Gr"])
    _at(r, ph["Gb"])[...] = _at(g, ph["Gb"]) + _at(r_v, ph["Gb"]) - _at(g_v, ph["Gb"])
    b_h, b_v = _h(b, _K_PAIR), _v(b, _K_PAIR)
    _at(b, ph["Gb"])[...] = _at(g, ph["Gb"]) + _at(b_h, ph["Gb"]) - _at(g_h, ph["Gb"])
    _at(b, ph["Gr"])[...] = _at(g, ph["Gr"]) + _at(b_v, ph["Gr"]) - _at(g_v, ph["Gr"])
    # Red at blue sites and blue at red sites, along the chosen direction.
    for own, other, src in (("B", "R", r), ("R", "B", b)):
        own_plane = b if own == "B" else r
        src_h, src_v = _h(src, _K_PAIR), _v(src, _K_PAIR)
        own_h, own_v = _h(own_plane, _K_PAIR), _v(own_plane, _K_PAIR)
        site = ph[own]
        _at(src, site)[...] = _at(own_plane, site) + np.where(
            _at(horizontal, site), _at(src_h, site) - _at(own_h, site), _at(src_v, site) - _at(own_v, site))
    if refining_step:
        r, g, b = _menon_refine(r, g, b, ph, horizontal)
    return cv2.merge([r, g, b])


def _directional(image, horizontal, site, kernel):
    """The image filtered along the chosen direction, at one phase."""
    return np.where(_at(horizontal, site), _at(_h(image, kernel), site), _at(_v(image, kernel), site))


def _menon_refine(r, g, b, ph, horizontal):
    """Menon 2007 Sec. IV: green at R/B sites from the directionally smoothed colour difference; red/blue at green
    sites from the bilinear colour difference to the new green; red (blue) at blue (red) sites from R - B."""
    r_g, b_g = r - g, b - g
    _at(g, ph["R"])[...] = _at(r, ph["R"]) - _directional(r_g, horizontal, ph["R"], _K_MEAN3)
    _at(g, ph["B"])[...] = _at(b, ph["B"]) - _directional(b_g, horizontal, ph["B"], _K_MEAN3)
    r_g, b_g = r - g, b - g
    _at(r, ph["Gb"])[...] = _at(g, ph["Gb"]) + _at(_v(r_g, _K_PAIR), ph["Gb"])
    _at(r, ph["Gr"])[...] = _at(g, ph["Gr"]) + _at(_h(r_g, _K_PAIR), ph["Gr"])
    _at(b, ph["Gr"])[...] = _at(g, ph["Gr"]) + _at(_v(b_g, _K_PAIR), ph["Gr"])
    _at(b, ph["Gb"])[...] = _at(g, ph["Gb"]) + _at(_h(b_g, _K_PAIR), ph["Gb"])
    r_b = r - b
    _at(r, ph["B"])[...] = _at(b, ph["B"]) + _directional(r_b, horizontal, ph["B"], _K_MEAN3)
    _at(b, ph["R"])[...] = _at(r, ph["R"]) - _directional(r_b, horizontal, ph["R"], _K_MEAN3)
    return r, g, b
