"""Adaptive sampling (``render.spp: auto``): each pixel gets the samples its own photon shot noise asks for.

Target. A pixel expecting mu_e electrons in a channel has shot-noise variance mu_e; the render's Monte Carlo
variance of that pixel, in electrons, must stay below alpha^2 mu_e, alpha^2 = ``render.noise_budget`` (0.1: the
render's noise at most 0.32x the shot noise, raising the total by at most sqrt(1.1) - 1 = 4.9 %). With k_c the
electrons per unit of film value in channel c (the camera equation, QE and the exposure:
``capture.channel_rate_e_per_s`` x t) and V_c the variance of one pass of n_0 samples, the ratio is
r_c = k_c V_c / B_c (B_c the film value), and a pixel needs N >= n_0 r_c / alpha^2 samples (variance falling at
least as 1 / N), c the channel it records through the CFA (every channel, the largest, without one).

1. Pilot (decides, is not kept). Pilot pixels render two independent passes of n_0 samples, A and B; per channel V
   = (A - B)^2 / 2, an unbiased estimate of one pass's variance but chi^2 with one degree of freedom (it scatters
   by 100 %; in the red and blue channels of the default scene's white squares the estimates of four passes have
   long tails besides: 1 % above 9x the mean, against 3.8x for chi^2 with three degrees of freedom). First every
   ``COARSE``-th pixel in x and y, then the pixels of the ``PILOT_STRIDE`` grid between them only where the coarse
   points of the 3 x 3 around are not alike (an edge, a ramp; ``_pilot``); elsewhere the coarse points stand for
   the grid. V is pooled, as the ratio of the sums of k V and of B: over all FLAT_WINDOW x FLAT_WINDOW grid points
   where they are alike (a flat region, 25 degrees of freedom), else over the 3 x 3 neighbours whose signal its
   noise or 10 % explains (``_similar_pooled_ratio``: an edge pools the pixels of the same coverage along it). Each
   pixel takes the largest need of the four grid points at its cell's corners (``_corner_max``: the dilation that
   catches a blurred edge between them). An in-focus edge is one pixel wide and can lie between grid points, which
   then both see flat regions: a cell whose corners hold a sharp step gets the bound of a pixel straddling it
   (``step_need``). A feature narrower than the coarse grid's spacing that lies wholly between its points (a thin
   line in a flat region) is not seen: 16 spp and reported as its surroundings. The pilot costs 2 n_0 / COARSE^2
   samples per pixel (2 for n_0 = 16), and 2 n_0 / PILOT_STRIDE^2 (8) near edges. Without the step bound, on every
   third pixel, 40 % of the default scene's edge pixels got 16 spp and the corners lost 0.004-0.01 px.
2. Final (the estimate). Each pixel takes the smallest tier of ``ladder`` that meets its need, up to its cap
   (``render.max_spp``; with ``cap_map``, its own: ``render.corner_max_spp`` near a calibration board's corners,
   ``corner_caps``): single passes of n_0 to 4 n_0 (flat regions, whose variance stratification lowers faster than
   1 / n: x1.8 per doubling measured on the default scene's white squares), then two independent passes of a^2
   (edges, whose variance falls as 1 / n; the halves measure it). Each tier is one wavefront of only its pixels
   (``renderer.wavefront``), so converged pixels cost nothing.

3. Previews. Pixels nothing is measured on (``preview``: a depth-of-field study's image outside the depth edges
   it measures) take ``preview_spp`` samples per pixel and no pilot: one pixel of each PREVIEW_BLOCK^2 block (its
   top left) renders PREVIEW_BLOCK^2 x ``preview_spp`` samples in one pass and the block's preview pixels take
   its value (a half-resolution image: 64 samples a pixel stratify the wavelengths with multijitter where 16
   independent ones leave colour noise four times the variance and more), unless the top left is measured,
   whose estimate they then take. The pilot runs only within PREVIEW_MARGIN of
   the other pixels, as far as a pixel's need reads pilot points (their pooling and the cells' corners), so the
   measured pixels get the samples the full pilot gives them (tests/camsim/test_adaptive.py). Their ratio is not
   estimated (NaN) and the record counts only the measured pixels.

Unbiased by construction: the allocation is a function of the pilot's samples only and the final passes are
independent of them, so E[value | allocation] is the pixel's integral for every allocation (a stopping rule that
looks at the samples it keeps is biased: tests/camsim/test_adaptive.py and test_adaptive_render.py catch one).
Same config and seed, the same bytes: every pass has its own derived seed, every wavefront is laid out in pixel
order, and the per-pixel sums run one thread per pixel.

What is reported (``record``): the samples per pixel (``spp_map``, in the estimate; the pilot's are counted apart),
and the achieved ratio per pixel in the channel it records (``ratio_map``): measured where the pixel has two passes
((A - B)^2 / 4 for their mean), for one pass of n the pilot's pooled estimate of its cell x n_0 / n (independent of
the value it describes, but the one that chose the tier: a prediction, low where a pixel's need is near its tier's
limit, by 17 % on a synthetic flat field whose need was 0.6 of a pass: tests/camsim/test_adaptive.py), pooled over
the pixels of a REPORT_WINDOW x REPORT_WINDOW window that record the same channel. A pixel meets the budget when
its pooled ratio is <= alpha^2; those at their cap that do not are counted. The two halves (``half_a``, ``half_b``;
a single pass in both) let a calibration measure how much of its corner noise is the render's
(``camsim.corner_noise``).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import cv2
import numpy as np
from scipy import ndimage

PILOT_STRIDE = 2
COARSE = 4          # the pilot's first grid: every COARSE-th pixel (the PILOT_STRIDE grid only where it is needed)
CHI2_1_MEDIAN = 0.454936  # median of chi^2 with one degree of freedom
SIMILAR = 0.1       # pilot neighbours pool when their signals differ by at most this fraction
FLAT_WINDOW = 5     # pilot points pooled where all of them are alike (a flat region)
REPORT_WINDOW = 5   # pooling window of the achieved ratio (pixels)
# How far a pixel's need reads the pilot (px): its cells' corners and the step bound (4), a coarse point's pooling
# and likeness test with its spread (12), the coarse point it is upsampled from and the busy test (8)
PREVIEW_MARGIN = 24
PREVIEW_BLOCK = 2   # a preview renders one pixel of each 2 x 2 block (module docstring, step 3)
METHOD = "pilot-v2"  # the allocation's version, part of the render cache's key (v2: the two-level pilot)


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


def _box_mean(a, size: int, mode: str):
    """[h, w, C] float32 the mean over size x size windows of each channel (scipy.ndimage.uniform_filter's,
    ``mode`` "nearest" or "constant", to 4e-8 of the peak; OpenCV's box filter: it did not measurably change
    the allocation's ~1 s a view, which the neighbour pooling and the full-resolution report dominate)."""
    border = cv2.BORDER_REPLICATE if mode == "nearest" else cv2.BORDER_CONSTANT
    a = np.ascontiguousarray(a, dtype=np.float32)
    box = lambda x: cv2.boxFilter(x, -1, (size, size), normalize=True, borderType=border)
    if a.shape[-1] <= 4:
        return box(a).reshape(a.shape)
    return np.stack([box(a[..., c]) for c in range(a.shape[-1])], axis=-1)


def _pooled_ratio(var_e, signal, size, mode="nearest"):
    """Per channel (window sum of var_e) / (window sum of signal) (both [h, w, C]): render variance over
    shot-noise variance, 0 where nothing is lit (``mode``: scipy's, outside the image)."""
    num, den = _box_mean(var_e, size, mode), _box_mean(signal, size, mode)
    # a window sum's rounding leaves a residue of the peak (float32: ~1e-7) where nothing is lit: unlit
    lit = den > 1e-5 * max(float(den.max()), 1e-30)
    return np.where(lit, num / np.where(lit, den, 1.0), 0.0)


def _recorded(ratio, channel_map):
    """[H, W] the ratio of the channel each pixel records (``channel_map``, the CFA's), or the largest of the
    channels (no CFA: a pixel records them all)."""
    if channel_map is None:
        return ratio.max(axis=-1)
    return np.take_along_axis(ratio, channel_map[..., None], axis=-1)[..., 0]


def _similar_pooled_ratio(var_e, signal, tolerance=SIMILAR, where=None):
    """Per channel the pooled ratio sum var_e / sum signal over the 3 x 3 grid neighbours whose signal (all
    channels; electrons of the pilot's mean, whose variance is var_e / 2) differs from the centre's by at most
    ``tolerance`` of the larger or three standard deviations of the difference (the variance from the median of
    the 3 x 3 neighbours' estimates over chi^2_1's median 0.455: one estimate alone scatters by 100 % and would
    shut out its own neighbours): flat regions pool nine pixels (a
    chi^2 of about nine degrees of freedom instead of one); at an edge, the pixels of the same coverage along
    it, not the flat pixels beside it (whose low ratio would dilute the edge's and whose own need would rise to
    it). ``where`` [h, w]: the grid points whose ratio is wanted (None: all; the others hold the flat pooling)."""
    total, spread = signal.sum(axis=-1), _spread(var_e)
    # Where all FLAT_WINDOW^2 neighbours are alike, pool them all: 25 degrees of freedom, not 9 (a flat region's
    # estimates have long tails: module docstring)
    alike = _alike(total, spread, FLAT_WINDOW, tolerance)
    out = _pooled_ratio(var_e, signal, FLAT_WINDOW, mode="constant")
    # the others: their similar 3 x 3 neighbours (outside the image none)
    iy, ix = np.nonzero(~alike if where is None else ~alike & where)

    def pad(a, value=0.0):
        return np.pad(a, [(1, 1), (1, 1)] + [(0, 0)] * (a.ndim - 2), constant_values=value)

    pv, ps, pt, pd = pad(var_e), pad(signal), pad(total, np.nan), pad(spread)  # NaN compares false
    centre, centre_spread = total[iy, ix], spread[iy, ix]
    num = np.zeros((len(iy), var_e.shape[-1]), var_e.dtype)
    den = np.zeros_like(num)
    for dy in range(3):
        for dx in range(3):
            y, x = iy + dy, ix + dx
            t = pt[y, x]
            bound = tolerance * np.maximum(t, centre) + 3 * np.sqrt(2 * np.maximum(pd[y, x], centre_spread))
            near = (np.abs(t - centre) <= bound)[:, None]
            num += pv[y, x] * near
            den += ps[y, x] * near
    out[iy, ix] = np.where(den > 0, num / np.where(den > 0, den, 1), 0)
    return out


def _spread(var_e):
    """[h, w] the variance of the pilot's mean signal (all channels: var_e / 2), robustly: the 3 x 3 median of
    the estimates over chi^2_1's median."""
    return ndimage.median_filter(var_e.sum(axis=-1) / 2, size=3, mode="nearest") / CHI2_1_MEDIAN


def _alike(total, spread, size: int, tolerance=SIMILAR):
    """[h, w] whether the size x size grid points around each hold one signal: their range within ``tolerance``
    of the largest or three standard deviations of a difference (``_similar_pooled_ratio``'s test)."""
    hi, lo = ndimage.maximum_filter(total, size, mode="nearest"), ndimage.minimum_filter(total, size, mode="nearest")
    return hi - lo <= tolerance * hi + 3 * np.sqrt(2 * ndimage.maximum_filter(spread, size, mode="nearest"))


def _cell_range(grid, span):
    """Per cell (the pixels between grid points i..i+1, j..j+1) the range max - min of ``grid`` [h, w] over the
    span x span grid points from (i - (span - 2) / 2, j - ...) (span 2: the cell's four corners; 4: and the ring
    of grid points around them), the image's edge repeated."""
    # scipy's even window of origin -1 reaches from -(span - 2) / 2 to span / 2 (checked against the windows)
    return (ndimage.maximum_filter(grid, size=span, mode="nearest", origin=-1) -
            ndimage.minimum_filter(grid, size=span, mode="nearest", origin=-1))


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
        b = ndimage.uniform_filter(mean_e[..., c], size=2, mode="nearest", origin=-1)  # the cell's corners' mean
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


def _upsample(grid, shape, factor=PILOT_STRIDE):
    h, w = shape
    return grid.repeat(factor, 0).repeat(factor, 1)[:h, :w]


def _pilot(render_pixels, shape, n0: int, seeds, electrons_per_unit, wanted=None):
    """The pilot on the grid of every PILOT_STRIDE-th pixel (module docstring, step 1): (mean [h, w, C], one
    pass's variance [h, w, C], its pooled ratio [h, w, C], k [C], pilot samples). Two passes of n_0 on every
    COARSE-th pixel first; the grid points between them only where the coarse points around are not alike (3 x
    3): elsewhere the coarse points' values stand for them and their flat pooling (FLAT_WINDOW^2 coarse points)
    gives the ratio. ``wanted`` [H, W]: the pixels whose pilot is rendered (None: all; the others read 0, and
    with auto exposure the meter reads only the wanted ones)."""
    h, w = shape

    def passes(ys, xs, name):
        keep = np.ones(ys.shape, bool) if wanted is None else wanted[ys, xs]
        pixels = (ys * w + xs)[keep].astype(np.uint32)
        mean, var = np.zeros(ys.shape + (0,), np.float32), np.zeros(ys.shape + (0,), np.float32)
        if len(pixels):
            a, b = render_pixels(pixels, n0, seeds(f"{name}_a")), render_pixels(pixels, n0, seeds(f"{name}_b"))
            mean, var = (np.zeros(ys.shape + a.shape[-1:], np.float32) for _ in range(2))
            mean[keep], var[keep] = (a + b) * np.float32(0.5), np.square(a - b) * np.float32(0.5)
        return mean, var, keep, len(pixels)

    cy, cx = np.mgrid[0:h:COARSE, 0:w:COARSE]
    mean_c, var_c, keep_c, n_coarse = passes(cy, cx, "pilot")
    k = np.asarray(electrons_per_unit(mean_c if wanted is None else mean_c[keep_c][None]), dtype=np.float32)
    busy_c = ~_alike((mean_c * k).sum(axis=-1), _spread(var_c * k * k), 3)
    fine = (-(-h // PILOT_STRIDE), -(-w // PILOT_STRIDE))
    up = COARSE // PILOT_STRIDE
    busy = _upsample(_corner_max(busy_c.astype(np.uint8)), fine, up).astype(bool)
    mean, var = _upsample(mean_c, fine, up).copy(), _upsample(var_c, fine, up).copy()
    gy, gx = np.mgrid[0:fine[0], 0:fine[1]]
    todo = busy & ((gy % up != 0) | (gx % up != 0))
    m, v, keep, n_fine = passes(PILOT_STRIDE * gy[todo], PILOT_STRIDE * gx[todo], "pilot_fine")
    if n_fine:
        mean[todo], var[todo] = m, v
    pooled = np.where(busy[..., None], _similar_pooled_ratio(var * k * k, mean * k, where=busy),
                      _upsample(_similar_pooled_ratio(var_c * k * k, mean_c * k), fine, up))
    return mean, var, pooled, k, 2 * n0 * (n_coarse + n_fine)


def _achieved_ratio(half_a, half_b, film, pooled, spp_map, two, k, n0: int, channel_map, measured):
    """[H, W] float32 the render variance / shot-noise variance each pixel achieved in the channel it records
    (module docstring, "What is reported"), pooled over REPORT_WINDOW^2 pixels that record the same channel
    (their tiers were its need). Two passes measure their mean's variance, (A - B)^2 / 4; one pass of n takes the
    pilot's pooled ratio of its cell (``pooled`` [H, W, C]) x n_0 / n, as a variance ratio x film / k. Only the
    ``measured`` pixels [H, W] pool (the others: NaN)."""
    if channel_map is None:
        pick, k = (lambda a: a), k.astype(np.float32)
    else:  # only the recorded channel: [H, W, 1]
        pick, k = (lambda a: np.take_along_axis(a, channel_map[..., None], axis=-1)), \
            k.astype(np.float32)[channel_map][..., None]
    a, b, f = pick(half_a), pick(half_b), pick(film)
    per_k = np.float32(n0) / np.maximum(spp_map, 1).astype(np.float32)[..., None] / np.where(k > 0, k, 1)
    achieved = np.where(two[..., None], np.square(a - b) * np.float32(0.25), pick(pooled) * per_k * f)
    var_e, signal = achieved * (k * k) * measured[..., None], f * k * measured[..., None]
    if channel_map is None:
        ratio = _pooled_ratio(var_e, signal, REPORT_WINDOW).max(axis=-1).astype(np.float32)
    else:
        ratio = np.zeros(channel_map.shape, np.float32)
        for c in range(film.shape[-1]):
            mine = (channel_map == c)[..., None]
            ratio = np.where(mine[..., 0], _pooled_ratio(var_e * mine, signal * mine, REPORT_WINDOW)[..., 0], ratio)
    return np.where(measured, ratio, np.float32(np.nan))


def render(render_pixels, shape, electrons_per_unit, alpha2: float, n0: int, max_spp: int, seeds,
           channel_map=None, square: bool = True, cap_map=None, preview=None, preview_spp: int = 1) -> AdaptiveFilm:
    """Adaptive film of one view (module docstring). ``render_pixels(pixels, spp, seed)`` -> [len(pixels), C]
    renders flat pixel indices; ``shape`` (H, W); ``electrons_per_unit(pilot_mean [h, w, C])`` -> k [C]
    (electrons per film unit, after any exposure the pilot decides); ``seeds(name)`` -> a sampler seed per
    pass; ``channel_map`` [H, W] the channel each pixel records (a CFA), None for all; ``square``: passes of
    square counts (multijitter); ``cap_map`` [H, W] each pixel's own most samples (None: ``max_spp`` for all);
    ``preview`` [H, W] bool: pixels nothing is measured on, ``preview_spp`` samples per pixel in blocks without a
    pilot (module docstring, step 3), their ratio not estimated (NaN) and left out of what the record counts.
    """
    h, w = shape
    if preview is not None and preview.all():
        return _preview_only(render_pixels, shape, preview_spp, seeds, alpha2, n0)
    wanted = None if preview is None else preview_pilot(preview)
    mean, var_pass, pooled, k, pilot_samples = _pilot(render_pixels, shape, n0, seeds, electrons_per_unit, wanted)
    channels = mean.shape[-1]
    need_c = np.maximum(np.stack([_corner_max(pooled[..., c] / alpha2) for c in range(channels)], -1),
                        step_need(mean * k, var_pass * k * k, n0, alpha2))
    need = _recorded(_upsample(need_c.astype(np.float32), shape), channel_map)
    tiers = ladder(n0, max_spp if cap_map is None else max(max_spp, int(cap_map.max())), square)
    totals = np.array([p * n for p, n in tiers], dtype=np.float64)
    top_of = np.full(h * w, len(tiers) - 1) if cap_map is None else \
        np.maximum(np.searchsorted(totals, cap_map.ravel(), side="right") - 1, 0)
    tier_of = np.minimum(np.searchsorted(totals / n0, need.ravel(), side="left"), top_of)
    if preview is not None:
        tier_of[preview.ravel()] = -1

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
    if preview is not None:
        samples += _preview_blocks(render_pixels, preview, preview_spp, seeds, (half_a, half_b, spp_map))[-1]
    film = half_a + half_b
    film *= np.float32(0.5)
    shape3 = (h, w, channels)
    half_a, half_b, film = half_a.reshape(shape3), half_b.reshape(shape3), film.reshape(shape3)
    spp_map, two = spp_map.reshape(h, w), (np.array([p for p, _ in tiers]) == 2)[tier_of].reshape(h, w)

    measured = np.ones((h, w), bool) if preview is None else ~preview
    ratio = _achieved_ratio(half_a, half_b, film, _upsample(pooled, shape), spp_map, two, k, n0, channel_map,
                            measured)
    met = ratio[measured] <= alpha2
    unmet = ((tier_of.reshape(h, w) == top_of.reshape(h, w)) & ~(ratio <= alpha2))[measured]
    lit = (film.max(axis=-1) > 0)[measured]
    record = {"alpha2": alpha2, "base_pass_spp": n0, "pixels": int(h * w), "tiers_spp": [p * n for p, n in tiers],
              "cap_spp": [int(totals[j]) for j in np.flatnonzero(np.bincount(top_of[measured.ravel()],
                                                                              minlength=len(tiers)))],
              "spp_mean": float(spp_map.mean()), "spp_max": int(spp_map.max()),
              "samples": int(samples), "pilot_samples": int(pilot_samples),
              "fraction_met": float(met.mean()), "worst_ratio": float(ratio[measured].max()),
              "hit_max_unmet": int(unmet.sum()),
              "unmet_ratio_median": float(np.median(ratio[measured][unmet])) if unmet.any() else 0.0,
              "ratio_median": float(np.median(ratio[measured][lit])) if lit.any() else 0.0}
    if preview is not None:
        record.update(preview_pixels=int(preview.sum()), preview_spp=int(preview_spp))
    return AdaptiveFilm(film, half_a, half_b, spp_map, ratio, record)


def preview_pilot(preview):
    """[H, W] the pixels whose pilot a film with ``preview`` pixels renders: the others dilated by PREVIEW_MARGIN,
    so that every measured pixel's need comes from pilot points that were rendered."""
    size = 2 * PREVIEW_MARGIN + 1
    return cv2.dilate((~preview).astype(np.uint8), np.ones((size, size), np.uint8)).astype(bool)


def _preview_blocks(render_pixels, preview, spp: int, seeds, halves=None):
    """The ``preview`` pixels (module docstring, step 3) filled into ``halves`` (half_a, half_b [H W, C], spp_map
    [H W], flat, the measured pixels already in them), or, None, into new ones (a film of only preview pixels,
    both halves one array): (half_a, half_b, spp_map, samples drawn)."""
    w, b = preview.shape[1], PREVIEW_BLOCK
    ys, xs = np.nonzero(preview)
    pixels, top_left = ys * w + xs, (ys - ys % b) * w + (xs - xs % b)
    render = np.unique(top_left[preview.ravel()[top_left]]).astype(np.uint32)
    values = render_pixels(render, b * b * spp, seeds("preview")) if len(render) else None
    if halves is None:
        half = np.zeros((preview.size, values.shape[-1]), np.float32)
        halves = (half, half, np.zeros(preview.size, np.uint32))
    half_a, half_b, spp_map = halves
    if len(render):
        half_a[render] = half_b[render] = values
        spp_map[render] = b * b * spp
    copies = pixels != top_left
    half_a[pixels[copies]], half_b[pixels[copies]] = half_a[top_left[copies]], half_b[top_left[copies]]
    spp_map[pixels[copies]] = 0
    return half_a, half_b, spp_map, len(render) * b * b * spp


def _preview_only(render_pixels, shape, spp: int, seeds, alpha2: float, n0: int) -> AdaptiveFilm:
    """A film all of whose pixels are a preview (``render``): its blocks, nothing estimated."""
    h, w = shape
    half, _, spp_map, samples = _preview_blocks(render_pixels, np.ones(shape, bool), spp, seeds)
    film, spp_map = half.reshape(h, w, -1), spp_map.reshape(h, w)
    record = {"alpha2": alpha2, "base_pass_spp": n0, "pixels": int(h * w), "tiers_spp": [], "cap_spp": [],
              "spp_mean": float(samples / (h * w)), "spp_max": int(spp_map.max()), "samples": int(samples),
              "pilot_samples": 0, "fraction_met": float("nan"), "worst_ratio": float("nan"), "hit_max_unmet": 0,
              "unmet_ratio_median": 0.0, "ratio_median": float("nan"), "preview_pixels": int(h * w),
              "preview_spp": int(spp)}
    return AdaptiveFilm(film, film, film, spp_map, np.full((h, w), np.nan, np.float32), record)
