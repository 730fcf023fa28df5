"""Demosaicing any CFA tile (RGBW, RCCC, X-Trans, custom), and mapping any channel set to camera RGB.

- ``demosaic_channels``: normalised convolution (Knutsson & Westin 1993) of every channel's samples with a
  separable tent kernel whose half-width h = max(tile height, tile width) // 2 + 1 pixels is large enough that
  every pixel sees a sample of every channel of the tile: out_c = (k * (m_c raw)) / (k * m_c) where there is no
  sample of c, the sample itself where there is (m_c the mask of channel c, k the tent).
- ``channels_to_rgb_matrix``: M [3, C] minimising sum_lambda ||M q(lambda) - q_RGB(lambda)||^2 (linear least
  squares on the spectral sensitivities), so camera RGB = M x. A channel set that contains R, G and B gets
  exactly the identity on them; clear channels then only help where the colour channels are missing (RCCC).
- Registered in ``sensor.demosaic.METHODS`` as "generic" (Bayer tiles work too: there it is bilinear-like).
"""
from __future__ import annotations

import cv2
import numpy as np

from .cfa import pattern_array, pattern_mask

RGB = ("R", "G", "B")


def pattern_channels(pattern):
    """The tile's channel letters, R, G, B first (in that order), then the others alphabetically."""
    letters = set(pattern_array(pattern).ravel())
    return tuple(c for c in RGB if c in letters) + tuple(sorted(letters - set(RGB)))


def tent_kernel(pattern):
    """1-D tent weights (h - |d|) for |d| < h, h = max(tile shape) // 2 + 1, normalised to sum 1."""
    h = max(pattern_array(pattern).shape) // 2 + 1
    k = np.array([h - abs(d) for d in range(-h + 1, h)], dtype=np.float32)
    return k / k.sum()


def demosaic_channels(raw, pattern, channel_names=None):
    """raw [H, W] -> [H, W, C] float32, one plane per channel of ``channel_names`` (default: the tile's)."""
    raw = np.asarray(raw, dtype=np.float32)
    names = pattern_channels(pattern) if channel_names is None else tuple(channel_names)
    mask = pattern_mask(pattern, raw.shape, names)
    k = tent_kernel(pattern)
    out = np.empty(raw.shape + (len(names),), dtype=np.float32)
    for c in range(len(names)):  # one whole-image separable convolution per channel
        m = mask[..., c].astype(np.float32)
        num = cv2.sepFilter2D(raw * m, -1, k, k, borderType=cv2.BORDER_REFLECT_101)
        den = cv2.sepFilter2D(m, -1, k, k, borderType=cv2.BORDER_REFLECT_101)
        out[..., c] = np.where(mask[..., c], raw, num / np.maximum(den, np.finfo(np.float32).tiny))
    return out


def channels_to_rgb_matrix(qe, channel_names, target_qe):
    """M [3, C]: least-squares fit of the RGB sensitivities ``target_qe`` [n_wl, 3] by ``qe`` [n_wl, C]."""
    qe = np.asarray(qe, dtype=np.float64)
    if all(c in channel_names for c in RGB):
        m = np.zeros((3, len(channel_names)))
        for i, c in enumerate(RGB):
            m[i, channel_names.index(c)] = 1.0
        return m
    return np.linalg.lstsq(qe, np.asarray(target_qe, dtype=np.float64), rcond=None)[0].T


def default_rgb_matrix(pattern, channel_names=None):
    """M for the tile's channels with the Nikon 5100 (NPL) sensitivities (clear channels: their sum)."""
    from .sensitivities import quantum_efficiency

    names = pattern_channels(pattern) if channel_names is None else tuple(channel_names)
    wl = np.arange(380.0, 781.0, 5.0)
    extra = tuple(c for c in names if c not in RGB)
    qe_all, all_names = quantum_efficiency(wl, "Nikon 5100 (NPL)", 1.0, extra)
    qe = qe_all[:, [all_names.index(c) for c in names]]
    return channels_to_rgb_matrix(qe, names, qe_all[:, :3])


def generic(raw, pattern):
    """Any tile -> camera RGB [H, W, 3]: ``demosaic_channels`` then ``default_rgb_matrix``."""
    names = pattern_channels(pattern)
    planes = demosaic_channels(raw, pattern, names)
    if names == RGB:
        return planes
    return planes @ default_rgb_matrix(pattern, names).T.astype(np.float32)


def mosaic_to_rgb_dn(dn, pattern, black_level_dn, channel_names, to_rgb):
    """Raw mosaic of any tile -> a camera-RGB raw without mosaic, float32 [H, W, 3] in DN:
    black + M (demosaic_channels(DN - black)), M = ``to_rgb`` [3, C]. Linear, so the black level stays where it
    was and the usual no-mosaic development (black level, white balance, colour correction) applies unchanged."""
    black = np.float32(black_level_dn)
    planes = demosaic_channels(np.asarray(dn, dtype=np.float32) - black, pattern, channel_names)
    return planes @ np.asarray(to_rgb, dtype=np.float32).T + black
