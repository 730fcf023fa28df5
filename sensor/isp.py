"""Image signal processing: raw DN -> linear sRGB -> encoded sRGB. Each step is a small function; ``develop``
chains them.

Order (Ramanath et al., "Color image processing pipeline", IEEE Signal Processing Magazine 22(1), 2005):
black-level subtraction and normalisation, white balance on the mosaic, demosaicing, colour correction
(camera RGB -> linear sRGB), brightness, sRGB encoding (IEC 61966-2-1).
"""

import functools

import colour
import numpy as np

from .cfa import channel_index_map
from .demosaic import RGB, demosaic
from .spectral import channel_response

SRGB = colour.RGB_COLOURSPACES["sRGB"]
D65_XYZ = colour.xy_to_XYZ(SRGB.whitepoint)  # Y = 1
CMFS = "CIE 1931 2 Degree Standard Observer"
MIDDLE_GREY = 0.18


def normalise_raw(dn, black_level_dn, white_level_dn):
    """x = (DN - black) / (white - black), float32. Negatives (read noise below black) are kept: clipping them
    would bias dark means."""
    return ((np.asarray(dn, dtype=np.float32) - np.float32(black_level_dn))
            / np.float32(white_level_dn - black_level_dn))


def illuminant_white_balance_gains(wavelengths_nm, qe, illuminant, channel_names=RGB):
    """g_c = R_G / R_c with R_c = integral E(lambda) w_c(lambda) dlambda: a white lit by E becomes R = G = B."""
    response = channel_response(wavelengths_nm, qe, illuminant)
    return (response[channel_names.index("G")] / response).astype(np.float32)


def gray_world_gains(raw, pattern=None, channel_names=RGB):
    """g_c = mean_G / mean_c over the frame (Buchsbaum 1980, "A spatial processor model for object colour
    perception"); on a mosaic each mean is over that channel's photosites."""
    raw = np.asarray(raw, dtype=np.float32)
    if pattern is None:
        means = raw.reshape(-1, raw.shape[-1]).mean(axis=0, dtype=np.float64)
    else:
        index = channel_index_map(pattern, raw.shape, channel_names).ravel()
        means = (np.bincount(index, weights=raw.ravel(), minlength=len(channel_names))
                 / np.bincount(index, minlength=len(channel_names)))
    return (means[channel_names.index("G")] / means).astype(np.float32)


def apply_white_balance(raw, gains, pattern=None, channel_names=RGB):
    """x'_c = g_c x_c: per photosite on a mosaic (``pattern`` given), per channel on a [H, W, C] image."""
    gains = np.asarray(gains, dtype=np.float32)
    if pattern is None:
        return raw * gains
    return raw * gains[channel_index_map(pattern, raw.shape, channel_names)]


def clip_highlights(image, level):
    """min(x, L) (float32) for every value, L = min_c S_c the smallest white-balanced saturation level: dcraw's
    -H 0 (it scales so that the least amplified channel's saturation is full scale and clips there). A pixel
    saturated in every channel becomes (L, L, L), neutral; values below L are returned as they are, bit for
    bit."""
    return np.minimum(image, np.float32(level))


def blend_highlights(rgb, level):
    """dcraw's -H 2 (blend_highlights) on white-balanced camera RGB [H, W, 3]: for each pixel with a channel above
    the clip level L (``clip_highlights``), both its values c0 and the clipped c1 = min(c0, L) go to the opponent
    space (R + G + B, sqrt(3) (R - G), 2B - R - G); the pixel keeps c0's lightness R + G + B and the hue of c0's
    chroma, with the chroma magnitude of c1, then comes back. A pixel clipped in every channel has c1 = (L, L, L),
    no chroma, so it becomes neutral at its mean (R + G + B) / 3; pixels with every value at or below L are
    unchanged (the blend is continuous there: c1 = c0)."""
    rgb = np.asarray(rgb, dtype=np.float32)
    over = np.any(rgb > np.float32(level), axis=-1)
    if not over.any():
        return rgb
    forward = np.array([[1.0, 1.0, 1.0], [np.sqrt(3.0), -np.sqrt(3.0), 0.0], [-1.0, -1.0, 2.0]])
    c0 = rgb[over].astype(np.float64)
    lab0, lab1 = c0 @ forward.T, np.minimum(c0, level) @ forward.T
    chroma0, chroma1 = (lab0[:, 1:] ** 2).sum(axis=1), (lab1[:, 1:] ** 2).sum(axis=1)
    ratio = np.sqrt(np.divide(chroma1, chroma0, out=np.zeros_like(chroma0), where=chroma0 > 0))
    lab0[:, 1:] *= ratio[:, None]
    out = rgb.copy()
    out[over] = lab0 @ np.linalg.inv(forward).T
    return out


def _push_pull(weighted, weight, fill):
    """Fill a sparse field (pull-push, Gortler et al. 1996, "The Lumigraph"): ``weighted`` [H, W, C] = w v and
    ``weight`` [H, W] = w >= 0; returns [H, W, C], at each pixel the weighted mean of v over the finest
    neighbourhood (2x2 sums, level by level) that holds weight 1, blended with the coarser level's estimate
    (bilinear) where it holds less; ``fill`` [C] where no pixel has weight."""
    import cv2

    levels = [(weighted.astype(np.float64), weight.astype(np.float64))]
    while max(levels[-1][1].shape) > 1:
        v, w = levels[-1]
        h, wd = w.shape
        pad = ((0, h % 2), (0, wd % 2))
        v, w = np.pad(v, pad + ((0, 0),)), np.pad(w, pad)
        levels.append((v.reshape(v.shape[0] // 2, 2, v.shape[1] // 2, 2, -1).sum(axis=(1, 3)),
                       w.reshape(w.shape[0] // 2, 2, w.shape[1] // 2, 2).sum(axis=(1, 3))))
    v, w = levels[-1]
    estimate = np.where(w[..., None] > 0, v / np.maximum(w, 1e-300)[..., None], np.asarray(fill, np.float64))
    for v, w in reversed(levels[:-1]):
        h, wd = w.shape
        up = cv2.resize(estimate, (2 * estimate.shape[1], 2 * estimate.shape[0]), interpolation=cv2.INTER_LINEAR)
        up = up.reshape(up.shape[0], up.shape[1], -1)[:h, :wd]
        alpha = np.minimum(w, 1.0)[..., None]
        estimate = alpha * (v / np.maximum(w, 1e-300)[..., None]) + (1.0 - alpha) * up
    return estimate


def reconstruct_highlights(rgb, levels, threshold=0.99, guard_px=2):
    """Rebuild clipped channels of white-balanced camera RGB [H, W, 3] (in the manner of dcraw's -H 3+ and
    LibRaw's highlight recovery: the clipped channel from the unclipped ones and the colour ratios of the
    neighbourhood). ``levels`` [3]: each channel's white-balanced saturation level S_c; a value at or above
    ``threshold`` S_c counts as clipped.

    1. Sources: pixels with no clipped channel within ``guard_px`` (demosaicing blends a clipped neighbour into
       them) and positive; their chromaticity k = rgb / (R + G + B), weighted by brightness (R + G + B) / sum S_c
       (at most 1: the light nearest the highlight is the most like it).
    2. That chromaticity is spread into the clipped areas by pull-push (``_push_pull``): each clipped pixel gets
       the weighted mean chromaticity k^ of the nearest neighbourhood that holds sources (neutral if none has).
    3. A pixel with some channels clipped: scale t = sum of its unclipped values / sum of k^ over those channels
       (neutral k^ where that sum is under 0.05), clipped channel c -> max(value, t k^_c), never below what
       was recorded.
    4. A pixel clipped in every channel holds no colour: neutral, at its brightest channel (each channel is at
       least its S_c, so a neutral is at least max_c S_c) or, where brighter, at the mean channel value of the
       rebuilt pixels of step 3 around it (pull-push again), so the core of a coloured highlight is no darker
       than its rim.
    Pixels with no clipped channel are unchanged (bit for bit)."""
    import cv2

    rgb = np.asarray(rgb, dtype=np.float32)
    levels = np.asarray(levels, dtype=np.float32)
    clipped = rgb >= np.float32(threshold) * levels
    partial = clipped.any(axis=-1)
    if not partial.any():
        return rgb
    every = clipped.all(axis=-1)
    partial &= ~every
    size = 2 * guard_px + 1
    near = cv2.dilate(clipped.any(axis=-1).astype(np.uint8), np.ones((size, size), np.uint8)) > 0
    positive = np.maximum(rgb, 0).astype(np.float64)
    total = positive.sum(axis=-1)
    weight = np.where(~near & (total > 0), np.minimum(total / float(levels.sum()), 1.0), 0.0)
    chroma = positive / np.maximum(total, 1e-300)[..., None]
    neutral = np.full(3, 1.0 / 3.0)
    estimate = _push_pull(chroma * weight[..., None], weight, neutral)
    out = rgb.copy()
    if partial.any():
        k = estimate[partial]
        values, mask = rgb[partial].astype(np.float64), clipped[partial]
        known = (k * ~mask).sum(axis=1)
        k = np.where((known >= 0.05)[:, None], k, neutral)
        scale = (values * ~mask).sum(axis=1) / (k * ~mask).sum(axis=1)
        rebuilt = np.where(mask, np.maximum(values, scale[:, None] * k), values)
        out[partial] = rebuilt.astype(np.float32)
    if every.any():
        level = rgb[every].max(axis=1).astype(np.float64)
        if partial.any():
            rim = np.zeros(rgb.shape[:2] + (1,))
            rim[partial, 0] = out[partial].mean(axis=1)
            level = np.maximum(level, _push_pull(rim, partial.astype(np.float64), [0.0])[every, 0])
        out[every] = level.astype(np.float32)[:, None]
    return out


def chart_colours(wavelengths_nm, qe, illuminant, chart="ColorChecker N Ohta", cat="Bradford"):
    """Camera RGB and linear-sRGB targets of a colour chart's patches under ``illuminant``.

    Camera: R_kc = integral E rho_k w_c dlambda, white-balanced by ``illuminant_white_balance_gains`` and divided
    by the perfect white's response, so a perfect white reads (1, 1, 1).
    Target: X_k = integral E rho_k xbar dlambda / integral E ybar dlambda (CIE 1931 2 deg, so the perfect white
    has Y = 1), adapted from the illuminant's white to D65 with a von Kries transform in the ``cat`` cone space
    (Bradford, as ICC profiles do), then XYZ -> linear sRGB. White-balancing the camera and adapting the targets
    to D65 together make the CCM a pure colour transform that sends the perfect white to sRGB (1, 1, 1).
    Spectra are integrated with the trapezoid rule on ``wavelengths_nm`` (the renderer's grid).

    Returns (camera_rgb [K, 3], target_linear_srgb [K, 3], target_XYZ_D65 [K, 3], patch names).
    """
    wavelengths_nm = np.asarray(wavelengths_nm, dtype=np.float64)
    patches = colour.SDS_COLOURCHECKERS[chart]
    reflectance = np.stack([patches[name][wavelengths_nm] for name in patches], axis=1)  # [n_wl, K]
    radiance = illuminant[:, None] * reflectance
    gains = illuminant_white_balance_gains(wavelengths_nm, qe, illuminant).astype(np.float64)
    camera = channel_response(wavelengths_nm, qe, radiance) * gains
    camera /= channel_response(wavelengths_nm, qe, illuminant)[RGB.index("G")]
    cmfs = colour.MSDS_CMFS[CMFS][wavelengths_nm]  # [n_wl, 3]
    y_white = np.trapezoid(illuminant * cmfs[:, 1], wavelengths_nm)
    xyz = np.trapezoid(radiance[:, :, None] * cmfs[:, None, :], wavelengths_nm, axis=0) / y_white
    xyz_white = np.trapezoid(illuminant[:, None] * cmfs, wavelengths_nm, axis=0) / y_white
    xyz_d65 = colour.adaptation.chromatic_adaptation_VonKries(xyz, xyz_white, D65_XYZ, transform=cat)
    return camera, colour.XYZ_to_RGB(xyz_d65, SRGB), xyz_d65, tuple(patches)


def fit_ccm(camera_rgb, target_rgb, preserve_white=True):
    """3x3 M minimising sum_k ||M cam_k - target_k||^2 (linear least squares), so rgb_out = rgb_cam @ M.T.

    ``preserve_white``: subject to M (1, 1, 1)^T = (1, 1, 1)^T (each row sums to 1; Finlayson & Drew 1996,
    "Constrained least-squares regression in color spaces"), so white-balanced neutrals stay exactly neutral.
    Solved in closed form from the KKT system [[A^T A, 1], [1^T, 0]] [m; l] = [A^T t; 1].
    """
    a = np.asarray(camera_rgb, dtype=np.float64)
    t = np.asarray(target_rgb, dtype=np.float64)
    if not preserve_white:
        return np.linalg.lstsq(a, t, rcond=None)[0].T
    kkt = np.block([[a.T @ a, np.ones((3, 1))], [np.ones((1, 3)), np.zeros((1, 1))]])
    rhs = np.vstack([a.T @ t, np.ones((1, 3))])
    return np.linalg.solve(kkt, rhs)[:3].T


def apply_ccm(rgb, ccm):
    """rgb_out = rgb @ M.T per pixel (float32)."""
    return rgb @ np.asarray(ccm, dtype=np.float32).T


def to_gray_linear(linear_rgb):
    """Relative luminance Y = 0.2126 R + 0.7152 G + 0.0722 B of linear sRGB (the Y row of sRGB's RGB -> XYZ)."""
    return linear_rgb @ SRGB.matrix_RGB_to_XYZ[1].astype(np.float32)


def brightness_scale(linear, method="none"):
    """Scalar exposure normalisation s (multiply the image by it).

    "none": 1; "mean": the mean luminance becomes middle grey 0.18 (the photographic key, ISO 2720's K = 12.5
    calibration); "percentile": the 99th percentile of luminance becomes 1 (whites just below clipping).
    """
    if method == "none":
        return 1.0
    luminance = linear if linear.ndim == 2 else to_gray_linear(linear)
    if method == "mean":
        level, target = float(np.mean(luminance)), MIDDLE_GREY
    elif method == "percentile":
        level, target = float(np.percentile(luminance, 99)), 1.0
    else:
        raise ValueError(f"brightness: unknown method {method!r}; allowed: 'none', 'mean', 'percentile'")
    return target / level if level > 0 else 1.0


def encode_srgb(linear):
    """sRGB encoding of values clipped to [0, 1] (IEC 61966-2-1 via colour.cctf_encoding), float32."""
    return colour.cctf_encoding(np.clip(linear, 0.0, 1.0), function="sRGB").astype(np.float32)


def to_srgb8_reference(linear):
    """Linear sRGB -> 8-bit encoded sRGB, uint8: round(255 x encode_srgb(x)) through colour-science, float64."""
    return np.rint(encode_srgb(linear) * 255).astype(np.uint8)


@functools.lru_cache(maxsize=1)
def _srgb8_tables():
    """The exact decision points of ``to_srgb8_reference`` on float32 inputs, as two tables indexed by the top 16
    bits of a float32 in [0, 1] (sign, exponent, 7 mantissa bits): the code at the bin's start and the float32
    at which the next code begins (NaN if none: no input compares >= to it, inf included). Found by bisection
    over float32 bit patterns (ordered like the values for x >= 0), so the fast path reproduces the reference bit
    for bit; every bin holds at most one decision point (the smallest code step, 1 / (255 x 12.92) near black,
    spans more than a bin)."""
    bits = np.arange(256, dtype=np.int64)
    # threshold[k]: smallest x >= 0 with code(x) >= k, by bisection on bit patterns in [0, bits(1.0)].
    lo, hi = np.zeros(256, np.int64), np.full(256, np.float32(1.0).view(np.int32), np.int64)
    code = lambda b: to_srgb8_reference(b.astype(np.int32).view(np.float32)).astype(np.int64)
    for _ in range(31):
        mid = (lo + hi) // 2
        above = code(mid) >= bits
        hi, lo = np.where(above, mid, hi), np.where(above, lo, mid + 1)
    threshold = lo.astype(np.int32).view(np.float32)
    starts = (np.arange(0x3F81, dtype=np.int64) << 16).astype(np.int32).view(np.float32)
    start_code = to_srgb8_reference(starts)
    next_threshold = np.append(threshold, np.float32(np.nan))[start_code.astype(np.int64) + 1]
    ends = np.append(starts[1:], np.float32(1.0))
    assert np.all(to_srgb8_reference(ends).astype(int) - start_code <= 1), "a bin holds two decision points"
    return start_code, next_threshold.astype(np.float32)


def to_srgb8(linear_rgb):
    """Linear sRGB -> 8-bit encoded sRGB, uint8 (round to nearest): equal to ``to_srgb8_reference`` for every
    float32 input (NaN gives 0), by table lookup on the float's bits (4-5x faster; benchmarks/srgb_encode.py)."""
    x = np.asarray(linear_rgb, dtype=np.float32)
    start_code, next_threshold = _srgb8_tables()
    # Negatives -> bin 0 (code 0); above 1 (and inf, NaN) -> the bin of 1.0 (code 255, no next threshold).
    index = np.clip(x.view(np.int32) >> 16, 0, 0x3F80)
    out = start_code[index]
    out += x >= next_threshold[index]
    out[np.isnan(x)] = 0
    return out


def develop(dn, pattern, black_level_dn, white_level_dn, *, wb_gains=None, ccm=None, demosaic_method="opencv",
            brightness="none", channel_names=RGB):
    """Raw DN -> linear image, float32: [H, W, 3] linear sRGB (colour) or [H, W] relative luminance (mono).

    dn: [H, W] mosaic (``pattern`` a CFA tile) or [H, W, C] without a CFA (``pattern=None``; C = 1 is mono).
    wb_gains: per-channel gains, "gray_world", or None (no white balance). ccm: 3x3 camera RGB -> linear sRGB
    (e.g. ``fit_ccm(*chart_colours(...)[:2])``) or None (camera RGB passes through). Values are not clipped:
    ``to_srgb8`` clips when encoding.
    """
    raw = normalise_raw(dn, black_level_dn, white_level_dn)
    if raw.ndim == 3 and raw.shape[2] == 1:
        mono = raw[..., 0]
        return mono * np.float32(brightness_scale(mono, brightness))
    if isinstance(wb_gains, str):
        if wb_gains != "gray_world":
            raise ValueError(f"wb_gains: unknown {wb_gains!r}; allowed: gains array, 'gray_world', None")
        wb_gains = gray_world_gains(raw, pattern, channel_names)
    if wb_gains is not None:
        raw = apply_white_balance(raw, wb_gains, pattern, channel_names)
    rgb = raw if pattern is None else demosaic(raw, pattern, demosaic_method)
    if ccm is not None:
        rgb = apply_ccm(rgb, ccm)
    return rgb * np.float32(brightness_scale(rgb, brightness))
