"""Adaptive sampling (``render.spp: auto``): each pixel gets the samples its own photon shot noise asks for.

Target. A pixel expecting mu_e electrons in a channel has shot-noise variance mu_e; the render's Monte Carlo
variance of that pixel, in electrons, must stay below alpha^2 mu_e, alpha^2 = ``render.noise_budget`` (0.1: the
render's noise at most 0.32x the shot noise, raising the total by at most sqrt(1.1) - 1 = 4.9 %). With k_c the
electrons per unit of film value in channel c (the camera equation, QE and the exposure:
``capture.channel_rate_e_per_s`` x t) and V_c the variance of one pass of n_0 samples, the ratio is
r_c = k_c V_c / B_c (B_c the film value), and a pixel needs N >= n_0 r_c / alpha^2 samples (variance falling at
least as 1 / N), c the channel it records through the CFA (every channel, the largest, without one).

1. Pilot (decides, is not kept). Every ``PILOT_STRIDE``-th pixel in x and y renders two independent passes of
   n_0 samples, A and B; per channel V = (A - B)^2 / 2, an unbiased estimate of one pass's variance but chi^2
   with one degree of freedom (it scatters by 100 %). It is pooled, as the ratio of the sums of k V and of B,
   over the 3 x 3 pilot neighbours whose signal its noise or 10 % explains (``_similar_pooled_ratio``: a flat
   region pools nine, an edge the pixels of the same coverage along it), and each pixel takes the largest need
   of the four pilot pixels at its cell's corners (``_corner_max``: the dilation that catches a blurred edge
   between pilot pixels). An in-focus edge is one pixel wide and can lie between the pilot pixels, which then both
   see flat regions: a cell whose corners hold a sharp step gets the bound of a pixel straddling it
   (``step_need``). That costs 2 n_0 / PILOT_STRIDE^2 samples per pixel (8 for n_0 = 16). Without the bound, on
   every third pixel, 40 % of the default scene's edge pixels got 16 spp and the corners lost 0.004-0.01 px.
2. Final (the estimate). Each pixel takes the smallest tier of ``ladder`` that meets its need, up to its cap
   (``render.max_spp``; with ``cap_map``, its own: ``render.corner_max_spp`` near a calibration board's corners,
   ``corner_caps``): single passes of n_0 to 4 n_0 (flat regions, whose variance stratification lowers faster than
   1 / n: x1.8 per doubling measured on the default scene's white squares), then two independent passes of a^2
   (edges, whose variance falls as 1 / n; the halves measure it). Each tier is one wavefront of only its pixels
   (``renderer.wavefront``), so converged pixels cost nothing.

Unbiased by construction: the allocation is a function of the pilot's samples only and the final passes are
independent of them, so E[value | allocation] is the pixel's integral for every allocation (a stopping rule that
looks at the samples it keeps is biased: tests/camsim/test_adaptive.py and test_adaptive_render.py catch one).
Same config and seed, the same bytes: every pass has its own derived seed, every wavefront is laid out in pixel
order, and the per-pixel sums run one thread per pixel.

What is reported (``record``): the samples per pixel (``spp_map``, in the estimate; the pilot's are counted
apart), and the achieved ratio per pixel (``ratio_map``): measured where the pixel has two passes ((A - B)^2 / 4
for their mean), for one pass of n the pilot's estimate x n_0 / n (independent of the value it describes, but the
one that chose the tier: a prediction, low where a pixel's need is near its tier's limit, by 17 % on a synthetic
flat field whose need was 0.6 of a pass: tests/camsim/test_adaptive.py), pooled over REPORT_WINDOW x REPORT_WINDOW
pixels. A pixel meets the budget when its pooled ratio is <= alpha^2; those at
their cap that do not are counted. The two halves (``half_a``, ``half_b``; a single pass in both) let a
calibration measure how much of its corner noise is the render's (``camsim.corner_noise``).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy import ndimage

PILOT_STRIDE = 2
CHI2_1_MEDIAN = 0.454936  # median of chi^2 with one degree of freedom
SIMILAR = 0.1       # pilot neighbours pool when their signals differ by at most this fraction
REPORT_WINDOW = 5   # pooling window of the achieved ratio (pixels)
METHOD = "pilot-v1"  # the allocation's version, part of the render cache's key


@dataclass
class AdaptiveFilm:
    film: np.ndarray        # [H, W, C] float32, the estimate
    half_a: np.ndarray      # [H, W, C] the first pass of each pixel (a one-pass tier: its only pass)
    half_b: np.ndarray      # [H, W, C] the second (a one-pass tier: the same pass)
    spp_map: np.ndarray     # [H, W] uint32, samples in the estimate
    ratio_map: np.ndarray   # [H, W] float32, pooled render variance / shot-noise variance achieved (max channel)
    record: dict = field(default_factory=dict)


def base_pass(sampler: str, least: int, min_spp: int) -> int:
    """n_0: the smallest square count >= ``min_spp`` and >= ``least`` (the fewest samples per pass from which
    the sampler's dimensions that the render reads are independent; 1 for the independent sampler)."""
    a = math.isqrt(max(min_spp, least) - 1) + 1
    return a * a if sampler != "independent" else max(min_spp, 1)


def ladder(n0: int, max_spp: int, square: bool = True) -> list[tuple[int, int]]:
    """The tiers up to ``max_spp`` (at least tier 0), each (passes, samples per pass), in increasing samples:
    single passes from n_0 to 4 n_0 (flat regions: stratification lowers their variance faster than 1 / n,
    measured x1.8 per doubling on the default scene), then two independent passes (edges, whose variance falls
    as 1 / n: their halves measure it). Square passes a^2, a growing by about 12 % (multijitter's a x a strata);
    ``square`` False (the independent sampler) the same counts."""
    counts = (lambda a: int(round(a)) ** 2) if square else (lambda a: max(1, int(round(a * a))))
    singles = sorted({counts(a) for a in _sides(math.sqrt(n0), 2 * math.sqrt(n0), square)})
    doubles = sorted({counts(a) for a in _sides(math.sqrt(2 * n0) + 1e-9, math.sqrt(max_spp / 2), square)})
    tiers = [(1, n) for n in singles if n <= max(max_spp, n0)]
    tiers += [(2, n) for n in doubles if 2 * n > tiers[-1][1] and 2 * n <= max_spp]
    return tiers


def _sides(lo, hi, square):
    """Sides from ``lo`` to ``hi`` growing by at least 12 % (and by at least one for square counts)."""
    a = math.ceil(lo - 1e-9) if square else lo
    while a <= hi + 1e-9:
        yield a
        a = max(a + 1, round(a * 1.12)) if square else a * 1.12


def _pooled_ratio(var_e, signal, size):
    """Per channel (window sum of var_e) / (window sum of signal) (both [h, w, C]): render variance over
    shot-noise variance, 0 where nothing is lit."""
    num = ndimage.uniform_filter(var_e, size=(size, size, 1), mode="nearest")
    den = ndimage.uniform_filter(signal, size=(size, size, 1), mode="nearest")
    # a window sum's rounding leaves a residue of the peak (float32: ~1e-7) where nothing is lit: unlit
    lit = den > 1e-5 * max(float(den.max()), 1e-30)
    return np.where(lit, num / np.where(lit, den, 1.0), 0.0)


def _recorded(ratio, channel_map):
    """[H, W] the ratio of the channel each pixel records (``channel_map``, the CFA's), or the largest of the
    channels (no CFA: a pixel records them all)."""
    if channel_map is None:
        return ratio.max(axis=-1)
    return np.take_along_axis(ratio, channel_map[..., None], axis=-1)[..., 0]


def _similar_pooled_ratio(var_e, signal, tolerance=SIMILAR):
    """Per channel the pooled ratio sum var_e / sum signal over the 3 x 3 grid neighbours whose signal (all
    channels; electrons of the pilot's mean, whose variance is var_e / 2) differs from the centre's by at most
    ``tolerance`` of the larger or three standard deviations of the difference (the variance from the median of
    the 3 x 3 neighbours' estimates over chi^2_1's median 0.455: one estimate alone scatters by 100 % and would
    shut out its own neighbours): flat regions pool nine pixels (a
    chi^2 of about nine degrees of freedom instead of one); at an edge, the pixels of the same coverage along
    it, not the flat pixels beside it (whose low ratio would dilute the edge's and whose own need would rise to
    it)."""
    total = signal.sum(axis=-1)
    spread = ndimage.median_filter(var_e.sum(axis=-1) / 2, size=3, mode="nearest") / CHI2_1_MEDIAN
    def pad(a, value=0.0):  # outside the image: no neighbour (NaN compares false)
        return np.pad(a, [(1, 1), (1, 1)] + [(0, 0)] * (a.ndim - 2), constant_values=value)

    pv, ps, pt, pd = pad(var_e), pad(signal), pad(total, np.nan), pad(spread)
    h, w = total.shape
    num, den = np.zeros_like(var_e), np.zeros_like(signal)
    for dy in range(3):
        for dx in range(3):
            t = pt[dy:dy + h, dx:dx + w]
            bound = tolerance * np.maximum(t, total) + 3 * np.sqrt(2 * np.maximum(pd[dy:dy + h, dx:dx + w], spread))
            near = (np.abs(t - total) <= bound)[..., None]
            num += np.where(near, pv[dy:dy + h, dx:dx + w], 0.0)
            den += np.where(near, ps[dy:dy + h, dx:dx + w], 0.0)
    return np.where(den > 0, num / np.where(den > 0, den, 1.0), 0.0)


def _cell_range(grid, span):
    """Per cell (the pixels between grid points i..i+1, j..j+1) the range max - min of ``grid`` [h, w] over the
    span x span grid points from (i - (span - 2) / 2, j - ...) (span 2: the cell's four corners; 4: and the ring
    of grid points around them), the image's edge repeated."""
    lo = (span - 2) // 2
    pad = np.pad(grid, ((lo, span - 1 - lo), (lo, span - 1 - lo)), mode="edge")
    win = np.lib.stride_tricks.sliding_window_view(pad, (span, span))
    return win.max(axis=(-1, -2)) - win.min(axis=(-1, -2))


def step_need(mean_e, var_e, n0: int, alpha2: float):
    """[h, w, C] the need, in passes of n_0, of a pixel that a sharp edge between pilot pixels crosses (an
    in-focus edge is one pixel wide: it can lie between the grid points, which then both see flat regions).
    A pixel straddling a step of S electrons has per-sample variance at most S^2 / 4 (a coverage p, p (1 - p) <=
    1/4), so one pass of n_0 has ratio r <= S^2 / (4 n_0 B), B the cell's mean signal. A step is sharp when the
    cell's four corners hold at least half the range of the 4 x 4 grid points around it (a defocused ramp spreads
    its range over many cells, and its grid points measure its variance themselves); S is the corners' range less
    three standard deviations of the pilot's noise."""
    total = mean_e.sum(axis=-1)
    sharp = _cell_range(total, 2) >= 0.5 * _cell_range(total, 4)
    noise = 3 * np.sqrt(np.sum(var_e, axis=-1))  # the pilot mean's variance is var / 2: two corners' difference
    need = np.zeros_like(mean_e)
    for c in range(mean_e.shape[-1]):
        s_e = np.maximum(_cell_range(mean_e[..., c], 2) - noise, 0.0)
        corners = np.stack([np.pad(mean_e[..., c], ((0, 1), (0, 1)), mode="edge")[dy:dy + total.shape[0],
                                                                                    dx:dx + total.shape[1]]
                            for dy in (0, 1) for dx in (0, 1)])
        b = corners.mean(axis=0)
        need[..., c] = np.where(sharp & (b > 0), np.square(s_e) / (4 * n0 * np.where(b > 0, b, 1.0)), 0.0) / alpha2
    return need


def _corner_max(grid):
    """Each grid point's value raised to the largest of it and its neighbours right, below and diagonally: the
    pixels between grid points (PILOT_STRIDE = 2) then take the largest of the pilot pixels at their corners."""
    out = grid.copy()
    out[:, :-1] = np.maximum(out[:, :-1], grid[:, 1:])
    out[:-1, :] = np.maximum(out[:-1, :], np.maximum(grid[1:, :], np.pad(grid[1:, 1:], ((0, 0), (0, 1)), mode="edge")))
    return out


def corner_caps(shape, corners_px, radius_px: float, max_spp: int, corner_max_spp: int) -> np.ndarray:
    """[H, W] each pixel's most samples: ``corner_max_spp`` within ``radius_px`` of a corner (where its detection
    reads), ``max_spp`` elsewhere."""
    h, w = shape
    caps = np.full((h, w), max_spp, dtype=np.int64)
    r = int(math.ceil(radius_px))
    dy, dx = np.mgrid[-r:r + 1, -r:r + 1]
    for x, y in np.asarray(corners_px, dtype=np.float64).reshape(-1, 2):
        if not (np.isfinite(x) and np.isfinite(y)):
            continue
        cx, cy = int(round(x)), int(round(y))
        ys, xs = cy + dy, cx + dx
        inside = (np.square(xs - x) + np.square(ys - y) <= radius_px ** 2) & (ys >= 0) & (ys < h) & (xs >= 0) & (xs < w)
        caps[ys[inside], xs[inside]] = corner_max_spp
    return caps


def _upsample(grid, shape):
    h, w = shape
    return grid.repeat(PILOT_STRIDE, 0).repeat(PILOT_STRIDE, 1)[:h, :w]


def render(render_pixels, shape, electrons_per_unit, alpha2: float, n0: int, max_spp: int, seeds,
           channel_map=None, square: bool = True, cap_map=None) -> AdaptiveFilm:
    """Adaptive film of one view (module docstring). ``render_pixels(pixels, spp, seed)`` -> [len(pixels), C]
    renders flat pixel indices; ``shape`` (H, W); ``electrons_per_unit(pilot_mean [h, w, C])`` -> k [C]
    (electrons per film unit, after any exposure the pilot decides); ``seeds(name)`` -> a sampler seed per
    pass; ``channel_map`` [H, W] the channel each pixel records (a CFA), None for all; ``square``: passes of
    square counts (multijitter); ``cap_map`` [H, W] each pixel's own most samples (None: ``max_spp`` for all).
    """
    h, w = shape
    gy, gx = np.mgrid[0:h:PILOT_STRIDE, 0:w:PILOT_STRIDE]
    grid = (gy * w + gx).ravel().astype(np.uint32)
    a = render_pixels(grid, n0, seeds("pilot_a")).astype(np.float64)
    b = render_pixels(grid, n0, seeds("pilot_b")).astype(np.float64)
    gshape = gy.shape + (a.shape[-1],)
    mean, var_pass = ((a + b) / 2).reshape(gshape), (np.square(a - b) / 2).reshape(gshape)
    k = np.asarray(electrons_per_unit(mean), dtype=np.float64)
    need_c = _similar_pooled_ratio(var_pass * k * k, mean * k) / alpha2
    need_c = np.maximum(np.stack([_corner_max(need_c[..., c]) for c in range(gshape[-1])], -1),
                        step_need(mean * k, var_pass * k * k, n0, alpha2))
    need = _recorded(_upsample(need_c, shape), channel_map)
    tiers = ladder(n0, max_spp if cap_map is None else max(max_spp, int(cap_map.max())), square)
    totals = np.array([p * n for p, n in tiers], dtype=np.float64)
    top_of = np.full(h * w, len(tiers) - 1) if cap_map is None else \
        np.maximum(np.searchsorted(totals, cap_map.ravel(), side="right") - 1, 0)
    tier_of = np.minimum(np.searchsorted(totals / n0, need.ravel(), side="left"), top_of)

    channels = gshape[-1]
    half_a = np.zeros((h * w, channels), np.float32)
    half_b = np.zeros((h * w, channels), np.float32)
    spp_map = np.zeros(h * w, np.uint32)
    samples = 0
    for j, (passes, per) in enumerate(tiers):
        pixels = np.flatnonzero(tier_of == j).astype(np.uint32)
        if not len(pixels):
            continue
        first = render_pixels(pixels, per, seeds(f"tier{j}_a"))
        half_a[pixels] = first
        half_b[pixels] = render_pixels(pixels, per, seeds(f"tier{j}_b")) if passes == 2 else first
        spp_map[pixels] = passes * per
        samples += len(pixels) * passes * per
    film = half_a + half_b
    film *= np.float32(0.5)
    shape3 = (h, w, channels)
    half_a, half_b, film = half_a.reshape(shape3), half_b.reshape(shape3), film.reshape(shape3)
    spp_map, two = spp_map.reshape(h, w), (np.array([p for p, _ in tiers]) == 2)[tier_of].reshape(h, w)

    # Achieved: two passes measure their mean's variance; one pass of n takes the pilot's of n_0 x n_0 / n.
    achieved = np.square(half_a - half_b) * np.float32(0.25)
    achieved[~two] = (_upsample(var_pass.astype(np.float32), shape) *
                      (np.float32(n0) / np.maximum(spp_map, 1).astype(np.float32))[..., None])[~two]
    k32 = k.astype(np.float32)
    ratio = _recorded(_pooled_ratio(achieved * (k32 * k32), film * k32, REPORT_WINDOW), channel_map).astype(np.float32)
    met = ratio <= alpha2
    unmet = (tier_of.reshape(h, w) == top_of.reshape(h, w)) & ~met
    record = {"alpha2": alpha2, "base_pass_spp": n0, "pixels": int(h * w), "tiers_spp": [p * n for p, n in tiers],
              "cap_spp": sorted({int(v) for v in np.unique(totals[top_of])}),
              "spp_mean": float(spp_map.mean()), "spp_max": int(spp_map.max()),
              "samples": int(samples), "pilot_samples": int(2 * n0 * len(grid)),
              "fraction_met": float(met.mean()), "worst_ratio": float(ratio.max()),
              "hit_max_unmet": int(unmet.sum()),
              "unmet_ratio_median": float(np.median(ratio[unmet])) if unmet.any() else 0.0,
              "ratio_median": float(np.median(ratio[film.max(axis=-1) > 0])) if film.max() > 0 else 0.0}
    return AdaptiveFilm(film, half_a, half_b, spp_map, ratio, record)
